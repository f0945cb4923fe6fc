"""Metrics: pure functions of a finished episode record (definitions and units: docs/metrics.md)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from uav_mj.geometry import relative_segment_distance, wrap_angle
from uav_mj.outputs.record import EpisodeRecord

# Near-miss threshold on the surface clearance (UAV centre to obstacle surface), m: the default UAV radius (5 m) plus
# 5 m, i.e. the two bodies within 5 m of touching. `evaluate(record, near_miss_m=...)` sets another.
NEAR_MISS_M = 10.0
# A world of more than LIST_ALL obstacles is summed up by its LISTED closest (the console, a recording's summary
# and its per-obstacle plots): `listed`.
LIST_ALL, LISTED = 20, 10


def listed(clearances: Sequence[float]) -> list[int]:
    """The obstacles to name, by index: all of a world of up to LIST_ALL, in their order; else the LISTED with the
    smallest surface clearance, closest first."""
    n = len(clearances)
    if n <= LIST_ALL:
        return list(range(n))
    return sorted(range(n), key=lambda i: (clearances[i], i))[:LISTED]


@dataclass(frozen=True)
class Perception:
    """Measured minus true, over the camera frames in which the obstacle was visible (None: never visible).

    Widths and bearings are the camera's (rendered: quantised, occluded); the expansion rate is the estimator's
    output against the exact theta_dot at the frame time.
    """

    frames: int
    width_bias_deg: float | None
    width_std_deg: float | None
    bearing_bias_deg: float | None
    bearing_std_deg: float | None
    expansion_rate_rmse_deg_s: float | None


@dataclass(frozen=True)
class ObstacleMetrics:
    name: str
    min_distance_m: float  # centre to centre, as the paper's "minimum distance"
    min_clearance_m: float  # UAV centre to the obstacle surface: min_distance_m - radius
    passed_on: str  # "left"/"right": the obstacle's side of the UAV's relative track at closest approach
    perception: Perception


@dataclass(frozen=True)
class VehicleMetrics:
    """The fixed wing's roll over the episode (docs/fixed_wing.md); None for the unicycle, which does not bank."""

    model: str
    max_bank_deg: float  # the bank limit in force
    roll_time_constant_s: float
    max_roll_rate_deg_s: float  # the roll-rate limit in force
    peak_bank_deg: float  # max |achieved bank|
    peak_bank_command_deg: float  # max |bank command|
    peak_roll_rate_deg_s: float  # max |roll rate|
    peak_turn_rate_deg_s: float  # max |turn rate|
    time_at_bank_limit_s: float  # time with the bank command saturated (|command| within 1e-6 of the limit)
    bank_tracking_rms_deg: float  # RMS of (bank command - achieved bank): the roll response's lag


@dataclass(frozen=True)
class EpisodeMetrics:
    outcome: str
    time_s: float
    path_length_m: float
    max_heading_deviation_deg: float  # from the start-to-goal bearing
    safety_violated: bool  # some clearance < the UAV's safety radius
    heading_effort_rad2_s3: float  # integral of applied psi_ddot^2 dt
    obstacles: tuple[ObstacleMetrics, ...]
    min_ttc_s: float | None  # min over steps and obstacles of gap to contact / closing speed (closing only)
    min_tau_s: float | None  # min of the camera's theta / theta_dot (visible, expanding)
    near_miss_threshold_m: float  # surface clearance below which an approach is a near miss
    near_misses: int  # approaches below the threshold (per obstacle, not those ending in collision)
    near_miss_time_s: float  # time with some obstacle below the threshold
    mean_curvature_per_m: float  # total absolute turning of the track / path length
    max_curvature_per_m: float  # largest turning per unit length between two consecutive chords
    jerk_effort_rad2_s5: float  # integral of psi_dddot^2 dt (finite differences of the applied psi_ddot)
    time_at_limit_s: float  # time commanding at the actuator limit (|applied| = max_yaw_accel)
    law_time_per_decision_s: float | None  # wall time of the law per control step (measured, not reproducible)
    vehicle: VehicleMetrics | None = None  # the fixed wing's roll (None: the unicycle)

    @property
    def min_clearance_m(self) -> float:
        """The smallest surface clearance to any obstacle (nan without obstacles)."""
        return min((o.min_clearance_m for o in self.obstacles), default=math.nan)


def perception(record: EpisodeRecord, i: int) -> Perception:
    rows, v = record.entries(
        i, ("visible", "width", "true_width", "bearing", "true_bearing", "width_rate", "true_width_rate")
    )
    seen = record.sensed[rows] & v["visible"]
    n = int(seen.sum())
    if n == 0:
        return Perception(0, None, None, None, None, None)
    width = np.degrees(v["width"][seen] - v["true_width"][seen])
    bearing = np.degrees(wrap_angle(v["bearing"][seen] - v["true_bearing"][seen]))
    rate = np.degrees(v["width_rate"][seen] - v["true_width_rate"][seen])
    return Perception(
        n,
        float(width.mean()),
        float(width.std()),
        float(bearing.mean()),
        float(bearing.std()),
        float(np.sqrt(np.mean(rate**2))),
    )


def time_to_collision(
    rel: np.ndarray, xy: np.ndarray, time: np.ndarray, centres: np.ndarray, contact: np.ndarray
) -> np.ndarray:
    """(R-1, N) s over R consecutive rows: at each step, the gap to contact |x_uav - x_i| - (r_i + r_uav) over the
    closing speed along the line of centres (the step's chord velocity relative to the obstacle's), where closing;
    inf elsewhere, 0 once in contact. rel (R, N, 2): the UAV seen from each centre (xy - centres); xy (R, 2);
    time (R,); centres (R, N, 2); contact (N,) = r_i + r_uav."""
    rel = rel[:-1]
    dt = np.diff(time)[:, None, None]
    velocity = (np.diff(xy, axis=0)[:, None, :] - np.diff(centres, axis=0)) / dt
    distance = np.hypot(rel[..., 0], rel[..., 1])
    closing = -(rel[..., 0] * velocity[..., 0] + rel[..., 1] * velocity[..., 1]) / np.maximum(distance, 1e-12)
    gap = distance - contact
    return np.where(gap <= 0.0, 0.0, np.where(closing > 0.0, gap / np.where(closing > 0.0, closing, 1.0), np.inf))


def camera_tau(record: EpisodeRecord, i: int) -> np.ndarray:
    """Obstacle i's theta / theta_dot as the camera measured and the estimator estimated them, at the rows where
    it was visible and expanding."""
    _, v = record.entries(i, ("visible", "width", "width_rate"))
    expanding = v["visible"] & (v["width_rate"] > 0.0)
    return v["width"][expanding] / v["width_rate"][expanding]


# Rows x obstacles per pass of the path geometry: memory follows this, not the episode times the world.
GEOMETRY_CHUNK = 1 << 18
# A path longer than one such pass is cut into blocks of this many rows, and each block looks only at the obstacles
# that may matter there (`path_geometry`).
PRUNED_ROWS = 128
SAMPLE_ROWS = 16  # the closest approach's upper bound comes from every this-many-th row
_PRUNE_MARGIN_M = 1.0  # every bound is loosened by this much: far more than any rounding in it


@dataclass(frozen=True)
class PathGeometry:
    min_distance: np.ndarray  # (N,) m, exact on each step's chord
    closest: np.ndarray  # (N,) the row of each obstacle's closest sampled approach (the first, on ties)
    min_ttc: float | None
    near_misses: int
    near_miss_time_s: float
    nearest: np.ndarray | None  # (T,) m: each row's clearance to the nearest surface (`nearest=True`), inf without


def _box_distance(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) distance from each point (N, 2) to the box [lo, hi]."""
    gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return np.hypot(gap[:, 0], gap[:, 1])


def path_geometry(record: EpisodeRecord, near_miss_m: float = NEAR_MISS_M, nearest: bool = False) -> PathGeometry:
    """What the flown path and the scenario decide for every obstacle: each one's closest approach (exact on the
    chords) and the row of its closest sampled approach, the minimum time to collision, near misses, and with
    `nearest` each row's clearance to the nearest surface.

    Near misses: runs of rows with some obstacle's surface clearance < near_miss_m, per obstacle (the run that
    ends in the episode's collision is no miss), and the time with some obstacle below it (rows with a step after
    them). The clearance of a row is |x_uav - x_i| - r_i, the camera's true distance (the same formula and
    numbers), so a big world's record needs no stored distances for it.

    The numbers are those of one pass over the whole (T, N) arrays (a minimum, a first minimiser and a count do not
    depend on how the rows are grouped, nor on entries that cannot attain them). A path of more than
    GEOMETRY_CHUNK rows x obstacles is taken in blocks of PRUNED_ROWS rows, and a block computes only the obstacles
    that may matter in it, from a lower bound on their distance there (to the box around the block's path, less
    how far the obstacle moves in it): those that may come closer than their distance at every SAMPLE_ROWS-th row,
    within the near-miss threshold or the nearest surface's reach; then, for the time to collision, those whose gap
    over the fastest relative speed may beat the smallest found. Memory and time follow the obstacles near the
    path, not the world."""
    s = record.scenario
    xy, time = record.xy, record.time
    t, n = len(time), len(s.obstacles)
    radii = np.array([o.radius for o in s.obstacles], dtype=float)
    contact = radii + s.uav.radius
    start = np.array([o.position for o in s.obstacles], dtype=float).reshape(-1, 2)
    velocity = np.array([o.velocity for o in s.obstacles], dtype=float).reshape(-1, 2)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    state: dict[str, Any] = dict(
        min_distance=np.full(n, np.inf),
        best=np.full(n, np.inf),
        closest=np.zeros(n, dtype=int),
        min_ttc=np.inf,
        misses=0,
        below_rows=0,
        previous=np.zeros(n, dtype=bool),
    )
    out_nearest = np.full(t, np.inf) if nearest else None
    if t == 1 or t * n <= GEOMETRY_CHUNK:
        step = max(1, GEOMETRY_CHUNK // max(n, 1))
        for a in range(0, t, step):
            _block(record, a, min(a + step, t), None, contact, radii, near_miss_m, state, out_nearest)
    else:
        # An upper bound on each obstacle's closest approach: its distance at every SAMPLE_ROWS-th row (and the last).
        sample = np.unique(np.append(np.arange(0, t, SAMPLE_ROWS), t - 1))
        upper, per = np.full(n, np.inf), max(1, GEOMETRY_CHUNK // n)
        for j in range(0, len(sample), per):
            picked = sample[j : j + per]
            rel = xy[picked, None, :] - record.centres_at(picked)
            upper = np.minimum(upper, np.hypot(rel[..., 0], rel[..., 1]).min(axis=0))
        later = []
        for a in range(0, t, PRUNED_ROWS):
            e = min(a + PRUNED_ROWS, t)
            rows = slice(a, min(e + 1, t))  # the block's points and the chords that start there
            moved = speed * (time[rows][-1] - time[a])
            at_a = start + velocity * time[a]
            # <= |x_uav - x_i| at every row of the block and on its chords
            bound = np.maximum(_box_distance(at_a, xy[rows].min(axis=0), xy[rows].max(axis=0)) - moved, 0.0)
            wanted = (bound <= upper + _PRUNE_MARGIN_M) | (bound - radii < near_miss_m + _PRUNE_MARGIN_M)
            chords = np.diff(xy[rows], axis=0)
            length = np.hypot(chords[:, 0], chords[:, 1])
            if nearest:  # the nearest surface at any row of the block is no farther than this
                rel = xy[a] - at_a
                reach = (
                    float(np.min(np.hypot(rel[:, 0], rel[:, 1]) - radii))
                    + float(length.sum())
                    + float(moved.max(initial=0.0))
                )
                wanted |= bound - radii <= reach + _PRUNE_MARGIN_M
            chosen = np.flatnonzero(wanted)
            _block(record, a, e, chosen, contact, radii, near_miss_m, state, out_nearest)
            fastest = float(np.max(length / np.diff(time[rows]), initial=0.0))
            later.append((a, e, bound, chosen, fastest))
        # The others' time to collision, where it may beat the smallest found: it is at least the gap over the
        # fastest relative speed (the UAV's chord speed plus the obstacle's).
        for a, e, bound, chosen, fastest in later:
            may = (bound - contact) <= state["min_ttc"] * (fastest + speed) + _PRUNE_MARGIN_M
            may[chosen] = False
            if may.any():
                _ttc_block(record, a, e, np.flatnonzero(may), contact, state)
    if record.outcome == "collision" and n:
        state["misses"] -= int(state["previous"].any())  # the final approach hit
    min_ttc = state["min_ttc"]
    return PathGeometry(
        state["min_distance"],
        state["closest"],
        None if math.isinf(min_ttc) else min_ttc,
        state["misses"],
        float(state["below_rows"] * s.sim.control_period_s),
        out_nearest,
    )


def _ttc_block(record: EpisodeRecord, a: int, e: int, chosen: np.ndarray, contact: np.ndarray, state: dict) -> None:
    rows = slice(a, min(e + 1, len(record.time)))
    if rows.stop - rows.start < 2:
        return
    centres = record.centres_at(rows, chosen)
    rel = record.xy[rows, None, :] - centres
    ttc = time_to_collision(rel, record.xy[rows], record.time[rows], centres, contact[chosen])
    ttc = ttc[np.isfinite(ttc)]
    if ttc.size:
        state["min_ttc"] = min(state["min_ttc"], float(ttc.min()))


def _block(
    record: EpisodeRecord,
    a: int,
    e: int,
    chosen: np.ndarray | None,
    contact: np.ndarray,
    radii: np.ndarray,
    near_miss_m: float,
    state: dict,
    nearest: np.ndarray | None,
) -> None:
    """Rows a..e-1 (and the chords from them) of the obstacles `chosen` (None: all): the only ones that may change
    a result there."""
    t = len(record.time)
    rows = slice(a, min(e + 1, t))
    every = chosen is None
    if chosen is None:
        chosen = np.arange(len(radii))
    m = len(chosen)
    centres = record.centres_at(rows, slice(None) if every else chosen)
    rel = record.xy[rows, None, :] - centres  # (R, m, 2): the UAV seen from each centre
    if t == 1:
        state["min_distance"][chosen] = np.hypot(rel[0, :, 0], rel[0, :, 1])
    elif len(rel) > 1:
        state["min_distance"][chosen] = np.minimum(
            state["min_distance"][chosen], relative_segment_distance(rel[:-1], rel[1:]).min(axis=0)
        )
        ttc = time_to_collision(rel, record.xy[rows], record.time[rows], centres, contact if every else contact[chosen])
        ttc = ttc[np.isfinite(ttc)]
        if ttc.size:
            state["min_ttc"] = min(state["min_ttc"], float(ttc.min()))
    points = np.hypot(rel[: e - a, :, 0], rel[: e - a, :, 1])  # (e - a, m)
    if m:
        k = points.argmin(axis=0)
        d = points[k, np.arange(m)]
        best, closest = state["best"], state["closest"]
        better = d < best[chosen]
        best[chosen[better]], closest[chosen[better]] = d[better], k[better] + a
    clearance = points - (radii if every else radii[chosen])
    below = clearance < near_miss_m
    previous = state["previous"]
    state["misses"] += int((below & ~np.vstack([previous[chosen][None], below[:-1]])).sum())
    some = below.any(axis=1)
    state["below_rows"] += int(some[: (e - a) - (e == t)].sum())  # the last row has no step after it
    previous[:] = False  # an obstacle not chosen is not below the threshold here
    previous[chosen] = below[-1]
    if nearest is not None and m:
        nearest[a:e] = clearance.min(axis=1)


def nearest_clearance(record: EpisodeRecord) -> np.ndarray:
    """(T,) m: at each row, the UAV centre's distance to the nearest obstacle surface (the camera's true distances
    minus the radii, from the path: every obstacle, in a big world too); inf without obstacles."""
    nearest = path_geometry(record, nearest=True).nearest
    assert nearest is not None  # asked for
    return nearest


def _sides(record: EpisodeRecord, closest: np.ndarray) -> list[str]:
    """Which way the UAV's relative track went round each obstacle at its closest approach (in its own frame)."""
    n, last = len(closest), len(record.time) - 1
    if not n:
        return []

    def rel(rows: np.ndarray) -> np.ndarray:  # (N, 2): the UAV seen from obstacle i at row rows[i]
        start = np.array([o.position for o in record.scenario.obstacles], dtype=float)
        velocity = np.array([o.velocity for o in record.scenario.obstacles], dtype=float)
        return record.xy[rows] - (start + velocity * record.time[rows][:, None])

    step = rel(np.minimum(closest + 1, last)) - rel(np.maximum(closest - 1, 0))
    to_centre = -rel(closest)
    return ["left" if x > 0 else "right" for x in step[:, 0] * to_centre[:, 1] - step[:, 1] * to_centre[:, 0]]


def curvature(xy: np.ndarray) -> tuple[float, float]:
    """(mean, max) curvature of the track (1/m): the turning between consecutive chords over their mean length;
    the mean is the total absolute turning over the path length."""
    chords = np.diff(xy, axis=0)
    length = np.hypot(chords[:, 0], chords[:, 1])
    moving = length > 1e-9
    chords, length = chords[moving], length[moving]
    if len(chords) < 2:
        return 0.0, 0.0
    turn = np.abs(wrap_angle(np.diff(np.arctan2(chords[:, 1], chords[:, 0]))))
    local = turn / (0.5 * (length[:-1] + length[1:]))
    return float(turn.sum() / length.sum()), float(local.max())


def vehicle_metrics(record: EpisodeRecord) -> VehicleMetrics | None:
    u = record.scenario.uav
    if not u.fixed_wing:
        return None
    dt = record.scenario.sim.control_period_s
    limit = math.radians(u.bank_limit_deg)

    def peak(v: np.ndarray) -> float:
        return float(np.degrees(np.max(np.abs(v)))) if len(v) else 0.0

    return VehicleMetrics(
        model=u.model,
        max_bank_deg=u.bank_limit_deg,
        roll_time_constant_s=u.roll_time_constant,
        max_roll_rate_deg_s=u.roll_rate_limit_deg_s,
        peak_bank_deg=peak(record.bank),
        peak_bank_command_deg=peak(record.bank_command),
        peak_roll_rate_deg_s=peak(record.roll_rate),
        peak_turn_rate_deg_s=peak(record.turn_rate),
        time_at_bank_limit_s=float(np.sum(np.abs(record.bank_command[:-1]) >= limit - 1e-6) * dt),
        bank_tracking_rms_deg=float(np.degrees(np.sqrt(np.mean((record.bank_command - record.bank) ** 2))))
        if len(record.bank)
        else 0.0,
    )


def evaluate(record: EpisodeRecord, near_miss_m: float = NEAR_MISS_M) -> EpisodeMetrics:
    s = record.scenario
    radii = np.array([o.radius for o in s.obstacles], dtype=float)
    # Segment-wise minimum of the relative motion: exact on each step's chord, so no pass between samples is missed.
    path = path_geometry(record, near_miss_m)
    clearance = path.min_distance - radii
    line = math.atan2(s.goal.position[1] - s.uav.start[1], s.goal.position[0] - s.uav.start[0])
    deviation = np.abs(wrap_angle(record.heading - line))
    dt = s.sim.control_period_s
    applied = record.applied[np.isfinite(record.applied)]
    tau = [camera_tau(record, i) for i in range(len(radii))]
    mean_k, max_k = curvature(record.xy)
    decisions = len(record.time) - 1
    sides = _sides(record, path.closest)
    return EpisodeMetrics(
        outcome=record.outcome,
        time_s=float(record.time[-1]),
        path_length_m=float(np.hypot(*np.diff(record.xy, axis=0).T).sum()),
        max_heading_deviation_deg=float(np.degrees(deviation.max())),
        safety_violated=bool(np.any(clearance < s.uav.safety_radius)),
        heading_effort_rad2_s3=float(np.sum(applied**2) * dt),
        obstacles=tuple(
            ObstacleMetrics(name, float(d), float(c), side, perception(record, i))
            for i, (name, d, c, side) in enumerate(zip(s.obstacle_names, path.min_distance, clearance, sides))
        ),
        min_ttc_s=path.min_ttc,
        min_tau_s=_finite_min(np.concatenate([np.zeros(0), *tau])),
        near_miss_threshold_m=float(near_miss_m),
        near_misses=path.near_misses,
        near_miss_time_s=path.near_miss_time_s,
        mean_curvature_per_m=mean_k,
        max_curvature_per_m=max_k,
        jerk_effort_rad2_s5=float(np.sum((np.diff(applied) / dt) ** 2) * dt),
        time_at_limit_s=float(np.sum(np.abs(applied) >= s.actuator.max_yaw_accel) * dt),
        law_time_per_decision_s=(
            record.law_wall_s / decisions if decisions > 0 and math.isfinite(record.law_wall_s) else None
        ),
        vehicle=vehicle_metrics(record),
    )


def _finite_min(values: np.ndarray) -> float | None:
    """The smallest finite value, None when there is none (the JSON null)."""
    finite = values[np.isfinite(values)]
    return float(finite.min()) if finite.size else None
