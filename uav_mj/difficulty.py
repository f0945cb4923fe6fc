"""Scene difficulty: numbers of a scenario alone (no flight, no law), for the campaign table and the report's x-axes.

Definitions, units and sources: docs/difficulty.md. Standing obstacles set the static measures, over the corridor:
the rectangle from the start to the goal, `CORRIDOR_M` either side of the line (where the vehicle flies); moving
ones set survivability.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_mj.fixed_wing import GRAVITY
from uav_mj.scenario import Scenario

CORRIDOR_M = 50.0  # half-width of the corridor the static measures look at (m)
NOMINAL_BANK_DEG = 30.0  # bank limit assumed for the minimum turn radius when a scenario sets none
TRAVERSABILITY_STEP_M = 5.0  # grid spacing of the traversability probe points (m)
TRAVERSABILITY_RAYS = 8  # ray directions per probe point (AvoidBench: 8)
TRAVERSABILITY_CHUNK = 1 << 21  # most (point, ray, cylinder) entries built at once (bounds the memory, not the result)
SURVIVAL_POINTS = 11  # static vehicles along the course for survivability: start, every 10 %, goal


@dataclass(frozen=True)
class Difficulty:
    density_per_km2: float  # lambda: standing obstacle centres in the corridor per km^2
    mean_radius_m: float  # A = mean radius of those obstacles + the UAV radius
    coverage: float  # eta = lambda pi A^2 (the Boolean model's intensity of covered area)
    mean_free_path_m: float  # 1 / (2 lambda A): mean straight flight to first contact
    min_turn_radius_m: float  # V^2 / (g tan(bank)), bank = the bank limit (Scenario.bank_limit_deg) or NOMINAL_BANK_DEG
    free_path_ratio: float  # mean free path over the minimum turn radius
    traversability: float  # AvoidBench: mean free ray length over the probe grid / UAV diameter
    relative_gap_size: float  # AvoidBench: (mean nearest-neighbour spacing - mean obstacle width) / UAV diameter
    survivability_s: float  # mean survival time of static vehicles along the course (movers only; NaN: none)
    survival_at_start_s: float  # survival time of a vehicle standing at the start (NaN: no movers)


def corridor_frame(s: Scenario, xy: np.ndarray) -> np.ndarray:
    """Points (..., 2) in the course frame: (along the line from the start, to its left)."""
    start, goal = np.asarray(s.uav.start, dtype=float), np.asarray(s.goal.position, dtype=float)
    u = (goal - start) / s.straight_line_m
    rel = xy - start
    return np.stack([rel[..., 0] * u[0] + rel[..., 1] * u[1], -rel[..., 0] * u[1] + rel[..., 1] * u[0]], axis=-1)


def min_turn_radius(s: Scenario) -> float:
    bank = s.bank_limit_deg if s.bank_limit_deg is not None else NOMINAL_BANK_DEG  # the fixed wing's, or the clamp
    return s.uav.speed**2 / (GRAVITY * math.tan(math.radians(bank)))


def traversability(s: Scenario, centres: np.ndarray, radii: np.ndarray) -> float:
    """AvoidBench's traversability (avoidmetrics Environment::getTraversability): over a grid of probe points in the
    corridor, the mean over TRAVERSABILITY_RAYS directions of the free length of a ray to the first obstacle surface
    or the corridor's edge (0 for a point inside an obstacle), averaged over the points and divided by the vehicle's
    size (AvoidBench: the drone's diagonal; here the UAV's diameter). Rays are cut exactly, not stepped."""
    length = s.straight_line_m
    xs = np.arange(TRAVERSABILITY_STEP_M / 2, length, TRAVERSABILITY_STEP_M)
    ys = np.arange(-CORRIDOR_M + TRAVERSABILITY_STEP_M / 2, CORRIDOR_M, TRAVERSABILITY_STEP_M)
    px, py = (a.ravel() for a in np.meshgrid(xs, ys))
    angles = 2 * math.pi * np.arange(TRAVERSABILITY_RAYS) / TRAVERSABILITY_RAYS
    dx, dy = np.cos(angles), np.sin(angles)
    # Distance to the corridor's edge along each ray (the probe points are inside it).
    with np.errstate(divide="ignore"):
        tx = np.where(
            dx[None] > 0, (length - px[:, None]) / dx[None], np.where(dx[None] < 0, -px[:, None] / dx[None], np.inf)
        )
        ty = np.where(
            dy[None] > 0,
            (CORRIDOR_M - py[:, None]) / dy[None],
            np.where(dy[None] < 0, (-CORRIDOR_M - py[:, None]) / dy[None], np.inf),
        )
    free = np.minimum(tx, ty)  # (P, R)
    inside = np.zeros(len(px), dtype=bool)
    # Only cylinders that reach into the corridor can cut a ray before its edge or hold a probe point (a ray from
    # inside the convex corridor leaves it before it meets a disk that lies wholly outside), so the others are
    # left out: the same minima, in memory and time that follow the corridor, not the world. The (P, R, N) arrays
    # are built for a bounded number of cylinders at a time (a minimum is the same whatever the grouping).
    near = (centres[:, 0] >= -radii) & (centres[:, 0] <= length + radii) & (np.abs(centres[:, 1]) <= CORRIDOR_M + radii)
    centres, radii = centres[near], radii[near]
    chunk = max(1, TRAVERSABILITY_CHUNK // max(1, len(px) * TRAVERSABILITY_RAYS))
    for j in range(0, len(radii), chunk):
        cx, cy, r = centres[j : j + chunk, 0], centres[j : j + chunk, 1], radii[j : j + chunk]
        ox, oy = cx[None, :] - px[:, None], cy[None, :] - py[:, None]  # (P, n)
        inside |= (np.hypot(ox, oy) < r[None, :]).any(axis=1)
        proj = ox[:, None, :] * dx[None, :, None] + oy[:, None, :] * dy[None, :, None]  # (P, R, n)
        miss2 = (ox**2 + oy**2)[:, None, :] - proj**2
        hit = (proj > 0) & (miss2 < r[None, None, :] ** 2)
        entry = proj - np.sqrt(np.maximum(r[None, None, :] ** 2 - miss2, 0.0))
        free = np.minimum(free, np.where(hit, entry, np.inf).min(axis=2))
    per_point = np.where(inside, 0.0, free.mean(axis=1))
    return float(per_point.mean() / (2.0 * s.uav.radius))


def survival_time(s: Scenario, at: np.ndarray) -> float:
    """When a vehicle standing at `at` (2,) is first touched by a moving obstacle (s), capped at the time limit."""
    limit = s.time_limit_s
    first = limit
    for o in s.obstacles:
        if not o.moving:
            continue
        p, v = np.asarray(o.position, dtype=float) - at, np.asarray(o.velocity, dtype=float)
        reach = o.radius + s.uav.radius
        # |p + v t| = reach: a t^2 + 2 b t + c = 0
        a, b, c = v @ v, p @ v, p @ p - reach**2
        if c <= 0.0:
            return 0.0
        disc = b * b - a * c
        if a > 0.0 and disc >= 0.0 and b < 0.0:
            first = min(first, (-b - math.sqrt(disc)) / a)
    return float(min(first, limit))


def difficulty(s: Scenario) -> Difficulty:
    standing = [o for o in s.obstacles if not o.moving]
    centres = corridor_frame(s, np.array([o.position for o in standing], dtype=float).reshape(-1, 2))
    radii = np.array([o.radius for o in standing], dtype=float)
    in_corridor = (centres[:, 0] >= 0) & (centres[:, 0] <= s.straight_line_m) & (np.abs(centres[:, 1]) <= CORRIDOR_M)
    area = s.straight_line_m * 2 * CORRIDOR_M
    lam = float(in_corridor.sum()) / area  # 1/m^2
    mean_a = (float(radii[in_corridor].mean()) if in_corridor.any() else 0.0) + s.uav.radius
    free_path = 1.0 / (2.0 * lam * mean_a) if lam > 0 else math.inf
    r_turn = min_turn_radius(s)
    gap = math.nan
    if in_corridor.any() and len(radii) >= 2:
        d = np.hypot(*(centres[in_corridor, None, :] - centres[None, :, :]).transpose(2, 0, 1))
        d[np.arange(len(d)), np.flatnonzero(in_corridor)] = np.inf  # not itself
        gap = float((d.min(axis=1).mean() - 2.0 * radii[in_corridor].mean()) / (2.0 * s.uav.radius))
    movers = any(o.moving for o in s.obstacles)
    start, goal = np.asarray(s.uav.start, dtype=float), np.asarray(s.goal.position, dtype=float)
    points = start + np.linspace(0.0, 1.0, SURVIVAL_POINTS)[:, None] * (goal - start)
    return Difficulty(
        density_per_km2=lam * 1e6,
        mean_radius_m=mean_a,
        coverage=lam * math.pi * mean_a**2,
        mean_free_path_m=free_path,
        min_turn_radius_m=r_turn,
        free_path_ratio=free_path / r_turn,
        traversability=traversability(s, centres, radii),
        relative_gap_size=gap,
        survivability_s=float(np.mean([survival_time(s, p) for p in points])) if movers else math.nan,
        survival_at_start_s=survival_time(s, start) if movers else math.nan,
    )
