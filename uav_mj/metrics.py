"""Metrics: pure functions of a finished episode record."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_mj.geometry import path_min_distance, wrap_angle
from uav_mj.record import EpisodeRecord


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
class EpisodeMetrics:
    outcome: str
    time_s: float
    path_length_m: float
    max_heading_deviation_deg: float  # from the start-to-goal bearing
    safety_violated: bool             # some clearance < the UAV's safety radius
    heading_effort_rad2_s3: float     # integral of applied psi_ddot^2 dt
    obstacles: tuple[ObstacleMetrics, ...]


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


def evaluate(record: EpisodeRecord) -> EpisodeMetrics:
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
    )
