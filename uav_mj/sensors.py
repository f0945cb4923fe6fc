"""The spherical camera: per obstacle, visible or not, its bearing and its angular width.

Backends return one type, `SensorReading`, so steering laws cannot tell which one ran. The truth fields are kept
for logging and metrics and never reach a controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorReading:
    """One frame, one entry per scenario obstacle (not per slot); a batch of frames has leading dims (..., N)."""

    visible: np.ndarray          # (N,) bool
    bearing: np.ndarray          # (N,) rad, world frame: the measured bearing (0 where not visible)
    width: np.ndarray            # (N,) rad: the measured angular width (0 where not visible)
    true_distance: np.ndarray    # (N,) m, centre to centre
    true_bearing: np.ndarray     # (N,) rad
    true_width: np.ndarray       # (N,) rad, 2 asin(r / d)
    true_width_rate: np.ndarray  # (N,) rad/s, d/dt of true_width along the current velocity


def true_geometry(position: np.ndarray, velocity: np.ndarray, obstacle_xy: np.ndarray,
                  radius: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact distance, bearing, width theta = 2 asin(r/d) (erratum of eq. 2) and its rate, per obstacle.

    Shapes: position, velocity (..., 2); obstacle_xy (..., N, 2); radius (..., N) -> each (..., N). Leading dims
    are a batch of episodes (uav_mj.batch); one episode has none. Every operation is elementwise (no BLAS dot), so
    an episode's values are bit-identical whether computed alone or in a batch.
    """
    rel = obstacle_xy - position[..., None, :]        # (..., N, 2)
    rx, ry = rel[..., 0], rel[..., 1]
    distance = np.hypot(rx, ry)
    bearing = np.arctan2(ry, rx)
    guarded = np.maximum(distance, 1e-12)             # one guard against d = 0 for the three divisions below
    ratio = np.minimum(radius / guarded, 1.0)
    width = 2.0 * np.arcsin(ratio)
    # Closing speed -d(dist)/dt = (rel . v)/d ; d(theta)/dt = 2 r (-d_dot) / (d^2 sqrt(1 - r^2/d^2)); zero once inside.
    inside = ratio >= 1.0
    closing = (rx * velocity[..., None, 0] + ry * velocity[..., None, 1]) / guarded
    root = np.sqrt(np.where(inside, 1.0, 1.0 - ratio * ratio))
    rate = np.where(inside, 0.0, 2.0 * radius * closing / (guarded ** 2 * root))
    return distance, bearing, width, rate


def geometric(position: np.ndarray, velocity: np.ndarray, obstacle_xy: np.ndarray, radius: np.ndarray,
              range_m: float | np.ndarray) -> SensorReading:
    """The paper's ideal camera: exact bearing and width of every obstacle within range, no occlusion.

    Shapes as `true_geometry`; `range_m` (m) broadcasts against (..., N) (a batch passes one range per obstacle).
    """
    distance, bearing, width, rate = true_geometry(position, velocity, obstacle_xy, radius)
    visible = distance <= range_m
    return SensorReading(visible=visible, bearing=np.where(visible, bearing, 0.0),
                         width=np.where(visible, width, 0.0), true_distance=distance, true_bearing=bearing,
                         true_width=width, true_width_rate=rate)
