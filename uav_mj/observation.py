"""What every controller sees (and nothing more), and what a steering law hands back.

Arrays, not scalars, so a law written once over numpy works on one episode or on a batch. Obstacle arrays have one
entry per slot; slots beyond the scenario's obstacles are never visible.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from dm_env import specs

# name -> (per obstacle slot?, unit, meaning)
OBSERVATION_FIELDS: dict[str, tuple[bool, str, str]] = {
    "heading": (False, "rad", "heading psi, world frame, counter-clockwise from east, wrapped to [-pi, pi)"),
    "turn_rate": (False, "rad/s", "heading rate psi_dot"),
    "goal_bearing": (False, "rad", "bearing psi_g of the goal, world frame"),
    "goal_distance": (False, "m", "distance d_g to the goal"),
    "uav_radius": (False, "m", "the vehicle's own radius r_r (known to the vehicle)"),
    "obstacle_visible": (True, "0/1", "1 when the camera sees the obstacle in this slot"),
    "obstacle_bearing": (True, "rad", "bearing psi_o of the obstacle, world frame (0 when not visible)"),
    "obstacle_width": (True, "rad", "angular width theta (0 when not visible)"),
    "obstacle_width_rate": (True, "rad/s", "expansion rate theta_dot, estimated by the harness (0 when not visible)"),
    "obstacle_assumed_radius": (True, "m", "size prior r_hat (may be wrong; 0 in empty slots)"),
}


class Observation(NamedTuple):
    """Immutable; a NamedTuple rather than a frozen dataclass because one or two are made every control step and a
    tuple is several times cheaper to build (`_replace` makes a changed copy)."""

    heading: np.ndarray
    turn_rate: np.ndarray
    goal_bearing: np.ndarray
    goal_distance: np.ndarray
    uav_radius: np.ndarray
    obstacle_visible: np.ndarray
    obstacle_bearing: np.ndarray
    obstacle_width: np.ndarray
    obstacle_width_rate: np.ndarray
    obstacle_assumed_radius: np.ndarray

    @classmethod
    def from_mapping(cls, obs: dict[str, np.ndarray]) -> Observation:
        """From a dm_control observation dict (the form an environment returns)."""
        return cls(*(np.asarray(obs[name]) for name in OBSERVATION_FIELDS))

    def as_dict(self) -> OrderedDict[str, np.ndarray]:
        return OrderedDict(zip(self._fields, self))

    @property
    def visible(self) -> np.ndarray:
        return self.obstacle_visible > 0.5

    def take(self, rows: np.ndarray) -> Observation:
        """The observation of these lanes (rows of the leading axis)."""
        return Observation(*(v[rows] for v in self))

    def lane(self, i: int) -> Observation:
        """Lane i alone, without the lane axis (scalars as 0-d arrays): what one environment returns."""
        return Observation(*(v[i, ...] for v in self))


def observation_spec(slots: int) -> OrderedDict[str, specs.Array]:
    return OrderedDict(
        (name, specs.Array(shape=(slots,) if per_slot else (), dtype=np.float64, name=name))
        for name, (per_slot, _, _) in OBSERVATION_FIELDS.items()
    )


@dataclass(frozen=True)
class SteeringTerms:
    """The additive parts of a potential-field command psi_ddot (rad/s^2), kept apart for recording."""

    damping: np.ndarray  # -b psi_dot
    goal: np.ndarray  # goal attraction
    obstacles: np.ndarray  # (..., slots) repulsion per obstacle slot (0 for invisible slots)

    @property
    def total(self) -> np.ndarray:
        # The obstacle terms summed strictly in slot order (cumsum): empty slots (+0) then change no bit, so an
        # episode's command is the same with the observation padded to any number of slots (batched lanes).
        obstacles = self.obstacles
        summed = np.cumsum(obstacles, axis=-1)[..., -1] if obstacles.shape[-1] else np.zeros(obstacles.shape[:-1])
        return self.damping + self.goal + summed
