"""The Gymnasium spaces of the UAV environments, and the kernel's observation converted into them.

Observation: the fields of `uav_mj.observation.OBSERVATION_FIELDS`, float32, each clipped to the bounds below (the
laws, the record and the metrics see the unclipped values):

    heading, goal_bearing, obstacle_bearing   [-pi, pi] rad
    turn_rate, obstacle_width_rate            [-10, 10] rad/s   (RATE_LIMIT; unbounded in the model)
    goal_distance, uav_radius,
    obstacle_assumed_radius                   [0, 10 000] m     (DISTANCE_LIMIT_M)
    obstacle_visible                          [0, 1]
    obstacle_width                            [0, pi] rad

A `Dict` of shape-(1,) scalars and shape-(slots,) obstacle arrays (stable-baselines3 rejects 0-d arrays), or with
`flatten` one `Box` of the same numbers in that order: the five scalars, then each obstacle field's slots.
Action: psi_ddot as a shape-(1,) float32 `Box`, normalised to [-1, 1] (x the actuator limit) or in rad/s^2.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from uav_mj.observation import OBSERVATION_FIELDS, Observation

RATE_LIMIT = 10.0  # rad/s
DISTANCE_LIMIT_M = 1.0e4  # m
DTYPE = np.float32

BOUNDS: dict[str, tuple[float, float]] = {
    "heading": (-math.pi, math.pi),
    "turn_rate": (-RATE_LIMIT, RATE_LIMIT),
    "goal_bearing": (-math.pi, math.pi),
    "goal_distance": (0.0, DISTANCE_LIMIT_M),
    "uav_radius": (0.0, DISTANCE_LIMIT_M),
    "obstacle_visible": (0.0, 1.0),
    "obstacle_bearing": (-math.pi, math.pi),
    "obstacle_width": (0.0, math.pi),
    "obstacle_width_rate": (-RATE_LIMIT, RATE_LIMIT),
    "obstacle_assumed_radius": (0.0, DISTANCE_LIMIT_M),
}
assert list(BOUNDS) == list(OBSERVATION_FIELDS)


def sizes(slots: int) -> list[int]:
    return [slots if per_slot else 1 for per_slot, _, _ in OBSERVATION_FIELDS.values()]


def _bounds(slots: int) -> tuple[np.ndarray, np.ndarray]:
    n = sizes(slots)
    low = np.concatenate([np.full(k, BOUNDS[f][0]) for f, k in zip(OBSERVATION_FIELDS, n)])
    high = np.concatenate([np.full(k, BOUNDS[f][1]) for f, k in zip(OBSERVATION_FIELDS, n)])
    return low, high


def observation_space(slots: int, flatten: bool) -> spaces.Space:
    low, high = _bounds(slots)
    # Bounds cast to float32 first (rounding pi outward is harmless; Box would warn about the cast).
    if flatten:
        return spaces.Box(low.astype(DTYPE), high.astype(DTYPE), dtype=DTYPE)
    return spaces.Dict(
        {
            f: spaces.Box(np.float32(BOUNDS[f][0]), np.float32(BOUNDS[f][1]), shape=(k,), dtype=DTYPE)
            for f, k in zip(OBSERVATION_FIELDS, sizes(slots))
        }
    )


def action_space(limit: float, normalize: bool) -> spaces.Box:
    bound = 1.0 if normalize else limit
    return spaces.Box(np.float32(-bound), np.float32(bound), shape=(1,), dtype=DTYPE)


class Converter:
    """Kernel observations (a leading lane axis) -> the space's arrays, elementwise, so one lane converts to the
    same bits alone (uav_mj.rl.env) or among many (uav_mj.rl.vector_env)."""

    def __init__(self, slots: int, flatten: bool) -> None:
        self.flatten = flatten
        self._low, self._high = _bounds(slots)
        edges = np.cumsum([0, *sizes(slots)])
        self._cuts = {f: (int(a), int(b)) for f, a, b in zip(OBSERVATION_FIELDS, edges[:-1], edges[1:])}

    def flat(self, observation: Observation) -> np.ndarray:
        """(M, F) float32: every field of every lane, clipped."""
        m = observation.heading.shape[0]
        raw = np.concatenate([np.reshape(v, (m, -1)) for v in observation], axis=1)
        return np.clip(raw, self._low, self._high).astype(DTYPE)

    def space_value(self, flat: np.ndarray):
        """A (..., F) block as the space's value: the array itself, or a dict of (..., k) arrays (fresh copies)."""
        if self.flatten:
            return flat.copy()
        return {f: flat[..., a:b].copy() for f, (a, b) in self._cuts.items()}
