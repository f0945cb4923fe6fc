"""Metrics: pure functions of a finished episode record (definitions and units: docs/metrics.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_mj.geometry import path_min_distance, wrap_angle
from uav_mj.record import EpisodeRecord

# Near-miss threshold on the surface clearance (UAV centre to obstacle surface), m: the default UAV radius (5 m) plus
# 5 m, i.e. the two bodies within 5 m of touching. `evaluate(record, near_miss_m=...)` sets another.
NEAR_MISS_M = 10.0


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
    min_distance_m: float   # centre to centre, as the paper's "minimum distance"
    min_clearance_m: float  # UAV centre to the obstacle surface: min_distance_m - radius
    passed_on: str          # "left"/"right": the obstacle's side of the UAV's relative track at closest approach
    perception: Perception


@dataclass(frozen=True)
class VehicleMetrics:
    """The fixed wing's roll over the episode (docs/fixed_wing.md); None for the unicycle, which does not bank."""

    model: str
    max_bank_deg: float                  # the bank limit in force
    roll_time_constant_s: float
    max_roll_rate_deg_s: float           # the roll-rate limit in force
    peak_bank_deg: float                 # max |achieved bank|
    peak_bank_command_deg: float         # max |bank command|
    peak_roll_rate_deg_s: float          # max |roll rate|
    peak_turn_rate_deg_s: float          # max |turn rate|
    time_at_bank_limit_s: float          # time with the bank command saturated (|command| within 1e-6 of the limit)
    bank_tracking_rms_deg: float         # RMS of (bank command - achieved bank): the roll response's lag


@dataclass(frozen=True)
class EpisodeMetrics:
    outcome: str
    time_s: float
    path_length_m: float
    max_heading_deviation_deg: float  # from the start-to-goal bearing
    safety_violated: bool             # some clearance < the UAV's safety radius
    heading_effort_rad2_s3: float     # integral of applied psi_ddot^2 dt
    obstacles: tuple[ObstacleMetrics, ...]
    min_ttc_s: float | None           # min over steps and obstacles of gap to contact / closing speed (closing only)
    min_tau_s: float | None           # min of the camera's theta / theta_dot (visible, expanding)
    near_miss_threshold_m: float      # surface clearance below which an approach is a near miss
    near_misses: int                  # approaches below the threshold (per obstacle, not those ending in collision)
    near_miss_time_s: float           # time with some obstacle below the threshold
    mean_curvature_per_m: float       # total absolute turning of the track / path length
    max_curvature_per_m: float        # largest turning per unit length between two consecutive chords
    jerk_effort_rad2_s5: float        # integral of psi_dddot^2 dt (finite differences of the applied psi_ddot)
    time_at_limit_s: float            # time commanding at the actuator limit (|applied| = max_yaw_accel)
    law_time_per_decision_s: float | None   # wall time of the law per control step (measured, not reproducible)
    vehicle: VehicleMetrics | None = None   # the fixed wing's roll (None: the unicycle)


def perception(record: EpisodeRecord, i: int) -> Perception:
    rows = record.sensed & record.visible[:, i]
    n = int(rows.sum())
    if n == 0:
        return Perception(0, None, None, None, None, None)
    width = np.degrees(record.width[rows, i] - record.true_width[rows, i])
    bearing = np.degrees(wrap_angle(record.bearing[rows, i] - record.true_bearing[rows, i]))
    rate = np.degrees(record.width_rate[rows, i] - record.true_width_rate[rows, i])
    return Perception(n, float(width.mean()), float(width.std()), float(bearing.mean()), float(bearing.std()),
                      float(np.sqrt(np.mean(rate ** 2))))


def time_to_collision(record: EpisodeRecord) -> np.ndarray:
    """(T-1, N) s: at each step, the gap to contact |x_uav - x_i| - (r_i + r_uav) over the closing speed along the
    line of centres (the step's chord velocity relative to the obstacle's), where closing; inf elsewhere, 0 once in
    contact."""
    s = record.scenario
    if len(record.time) < 2 or not s.obstacles:
        return np.zeros((0, len(s.obstacles)))
    centres = record.obstacle_xy
    rel = record.xy[:-1, None, :] - centres[:-1]                            # obstacle -> UAV
    dt = np.diff(record.time)[:, None, None]
    velocity = (np.diff(record.xy, axis=0)[:, None, :] - np.diff(centres, axis=0)) / dt
    distance = np.hypot(rel[..., 0], rel[..., 1])
    closing = -(rel[..., 0] * velocity[..., 0] + rel[..., 1] * velocity[..., 1]) / np.maximum(distance, 1e-12)
    gap = distance - (np.array([o.radius for o in s.obstacles]) + s.uav.radius)
    return np.where(gap <= 0.0, 0.0, np.where(closing > 0.0, gap / np.where(closing > 0.0, closing, 1.0), np.inf))


def camera_tau(record: EpisodeRecord) -> np.ndarray:
    """(T, N) s: theta / theta_dot of the camera's measurements, where visible and expanding; inf elsewhere."""
    expanding = record.visible & (record.width_rate > 0.0)
    return np.where(expanding, record.width / np.where(expanding, record.width_rate, 1.0), np.inf)


def near_misses(record: EpisodeRecord, clearance: np.ndarray, threshold_m: float) -> tuple[int, float]:
    """(approaches below the threshold, seconds with some obstacle below it) from the per-row surface clearance
    (T, N). An approach is a run of rows below the threshold; the one ending in the episode's collision is no miss."""
    if clearance.size == 0:
        return 0, 0.0
    below = clearance < threshold_m
    entries = below & ~np.vstack([np.zeros((1, below.shape[1]), dtype=bool), below[:-1]])
    count = int(entries.sum())
    if record.outcome == "collision":
        count -= int(below[-1].any())       # the final approach hit
    dt = record.scenario.sim.control_period_s
    return count, float(below.any(axis=1)[:-1].sum() * dt)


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
    peak = lambda v: float(np.degrees(np.max(np.abs(v)))) if len(v) else 0.0  # noqa: E731
    return VehicleMetrics(
        model=u.model, max_bank_deg=u.bank_limit_deg, roll_time_constant_s=u.roll_time_constant,
        max_roll_rate_deg_s=u.roll_rate_limit_deg_s, peak_bank_deg=peak(record.bank),
        peak_bank_command_deg=peak(record.bank_command), peak_roll_rate_deg_s=peak(record.roll_rate),
        peak_turn_rate_deg_s=peak(record.turn_rate),
        time_at_bank_limit_s=float(np.sum(np.abs(record.bank_command[:-1]) >= limit - 1e-6) * dt),
        bank_tracking_rms_deg=float(np.degrees(np.sqrt(np.mean((record.bank_command - record.bank) ** 2))))
        if len(record.bank) else 0.0)


def evaluate(record: EpisodeRecord, near_miss_m: float = NEAR_MISS_M) -> EpisodeMetrics:
    s = record.scenario
    centres = record.obstacle_xy                                  # (T, N, 2): moving obstacles move
    radii = np.array([o.radius for o in s.obstacles], dtype=float)
    # Segment-wise minimum of the relative motion: exact on each step's chord, so no pass between samples is missed.
    min_distance = path_min_distance(record.xy, centres) if len(radii) else np.zeros(0)
    clearance = min_distance - radii
    line = math.atan2(s.goal.position[1] - s.uav.start[1], s.goal.position[0] - s.uav.start[0])
    deviation = np.abs(wrap_angle(record.heading - line))
    dt = s.sim.control_period_s
    applied = record.applied[np.isfinite(record.applied)]
    ttc, tau = time_to_collision(record), camera_tau(record)
    rows_clearance = record.true_distance - radii if len(radii) else np.zeros((len(record.time), 0))
    misses, miss_time = near_misses(record, rows_clearance, near_miss_m)
    mean_k, max_k = curvature(record.xy)
    decisions = len(record.time) - 1
    # The side is judged in each obstacle's own frame: which way the UAV's relative track went round it.
    rel = record.xy[:, None, :] - centres                         # (T, N, 2)
    closest = np.hypot(rel[..., 0], rel[..., 1]).argmin(axis=0)
    last = len(record.xy) - 1
    sides = []
    for i, k in enumerate(closest):
        step = rel[min(k + 1, last), i] - rel[max(k - 1, 0), i]
        to_centre = -rel[k, i]
        sides.append("left" if step[0] * to_centre[1] - step[1] * to_centre[0] > 0 else "right")
    return EpisodeMetrics(
        outcome=record.outcome,
        time_s=float(record.time[-1]),
        path_length_m=float(np.hypot(*np.diff(record.xy, axis=0).T).sum()),
        max_heading_deviation_deg=float(np.degrees(deviation.max())),
        safety_violated=bool(np.any(clearance < s.uav.safety_radius)),
        heading_effort_rad2_s3=float(np.sum(applied**2) * dt),
        obstacles=tuple(ObstacleMetrics(o.name, float(d), float(c), side, perception(record, i))
                        for i, (o, d, c, side) in enumerate(zip(s.obstacles, min_distance, clearance, sides))),
        min_ttc_s=_finite_min(ttc), min_tau_s=_finite_min(tau), near_miss_threshold_m=float(near_miss_m),
        near_misses=misses, near_miss_time_s=miss_time, mean_curvature_per_m=mean_k, max_curvature_per_m=max_k,
        jerk_effort_rad2_s5=float(np.sum((np.diff(applied) / dt) ** 2) * dt),
        time_at_limit_s=float(np.sum(np.abs(applied) >= s.actuator.max_yaw_accel) * dt),
        law_time_per_decision_s=(record.law_wall_s / decisions
                                 if decisions > 0 and math.isfinite(record.law_wall_s) else None),
        vehicle=vehicle_metrics(record),
    )


def _finite_min(values: np.ndarray) -> float | None:
    """The smallest finite value, None when there is none (the JSON null)."""
    finite = values[np.isfinite(values)]
    return float(finite.min()) if finite.size else None
