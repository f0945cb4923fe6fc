"""Small planar geometry shared by the sensor, the task's collision check and the metrics."""

from __future__ import annotations

import math
from typing import overload

import numpy as np

_max = np.maximum.reduce  # ndarray.max without its Python wrapper (wrap_angle runs several times a step)


@overload
def wrap_angle(a: float) -> float: ...
@overload
def wrap_angle(a: np.ndarray) -> np.ndarray: ...
def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap to [-pi, pi), exactly odd (wrap(-a) == -wrap(a) bit for bit, except at +-pi itself).

    a - 2 pi round(a / 2 pi) is odd because round-half-to-even is; the classic (a + pi) % 2 pi - pi rounds a + pi and
    breaks mirror symmetry in the last bit for about one angle in eight.

    A 0-d array (one lane's scalar, as an environment returns it) comes back as a float, which numpy's operations
    take as a 0-d array: typed as an array, as the laws that pass one on use it.
    """
    if isinstance(a, np.ndarray) and a.ndim == 0:
        a = float(a)
    if isinstance(a, float):
        # One angle (the heading, the goal bearing: several per control step) is wrapped as a float: the same IEEE
        # operations as numpy's, without its per-call overhead. Python's round() on a float is half-to-even like
        # np.rint; math.tau == 2.0 * np.pi; + 0.0 turns -0.0 into 0.0 as numpy's rint path does. round() cannot
        # take inf or NaN, which wrap to NaN as in numpy.
        if not math.isfinite(a):
            return math.nan
        w = a - math.tau * round(a / math.tau) + 0.0
        return -math.pi if w >= math.pi else w
    x = np.asarray(a)
    if x.size and _max(np.abs(x), axis=None) < np.pi:
        # Already wrapped (the usual case: bearings from arctan2, small offsets): the reduction below would give
        # x + 0.0 exactly, so skip it.
        return x + 0.0
    wrapped = x - math.tau * np.rint(x / math.tau)  # np.rint: np.round's zero-decimals kernel, without its dispatch
    return np.where(wrapped >= np.pi, -np.pi, wrapped)


def segment_distance(a: np.ndarray, b: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Distance from each centre (..., N, 2) to the segment a-b (..., 2): exact for the straight chord flown in one
    step. Leading dims are a batch of episodes (uav_mj.batch); the arithmetic is elementwise (no BLAS dot), so an
    episode's distances are bit-identical whether computed alone or in a batch."""
    ab = b - a  # (..., 2)
    abx, aby = ab[..., None, 0], ab[..., None, 1]  # (..., 1)
    denom = abx * abx + aby * aby
    ax, ay = a[..., None, 0], a[..., None, 1]
    cx, cy = centres[..., 0], centres[..., 1]  # (..., N)
    # ndarray.clip: np.clip's kernel without its Python dispatch (this runs every control step near an obstacle).
    t = np.where(
        denom > 0.0, (((cx - ax) * abx + (cy - ay) * aby) / np.where(denom > 0.0, denom, 1.0)).clip(0.0, 1.0), 0.0
    )
    return np.hypot(cx - (ax + t * abx), cy - (ay + t * aby))


def positions_at(start_xy: np.ndarray, velocity: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Constant-velocity obstacle positions start + velocity x t: (..., N, 2) for times t of shape (...)."""
    return start_xy + velocity * np.asarray(t)[..., None, None]


def relative_segment_distance(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distance from the origin to each segment p-q, (..., 2) -> (...): the closest approach over one step when
    p and q are the UAV's position relative to an obstacle at the step's ends. Exact when both move in straight
    lines at constant speed over the step (the UAV's chord; an obstacle's constant velocity). Elementwise, so
    batched and single episodes agree bit for bit."""
    px, py = p[..., 0], p[..., 1]
    dx, dy = q[..., 0] - px, q[..., 1] - py
    denom = dx * dx + dy * dy
    t = np.where(denom > 0.0, (-(px * dx + py * dy) / np.where(denom > 0.0, denom, 1.0)).clip(0.0, 1.0), 0.0)
    return np.hypot(px + t * dx, py + t * dy)
