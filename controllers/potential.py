"""The parts every potential-field steering law shares (paper eqs. 3-6, Table 1).

    psi_ddot = -b psi_dot - k_g (psi - psi_g)(exp(-c1 d_g) + c2) + sum_i k_o (psi - psi_oi) exp(-c3 |psi - psi_oi|) S_i

The laws differ only in the obstacle strength S_i. Everything here is a pure function over numpy arrays, so it
works on one observation or on a batch (leading dimensions broadcast).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_mj.errors import ValidationError
from uav_mj.geometry import wrap_angle
from uav_mj.observation import Observation, SteeringTerms
from uav_mj.params import finite_fields, param


@dataclass(frozen=True)
class GoalParams:
    """The goal attraction and the damping of eq. (3), shared by every law (Table 1)."""

    b: float = param(5.5, "1/s", "damping on the turn rate")
    k_g: float = param(2.0, "1/s^2", "strength of the goal term")
    c1: float = param(0.4, "1/m", "decay of the goal term with goal distance")
    c2: float = param(0.4, "1", "minimum goal attraction toward a distant goal")

    def __post_init__(self) -> None:
        finite_fields(self)


@dataclass(frozen=True)
class SteeringParams(GoalParams):
    """Shared terms of the potential-field laws, Table 1 of the paper."""

    k_o: float = param(9.0, "1/s^2", "strength of the obstacle term")
    c3: float = param(3.0, "1/rad", "decay of the obstacle term with obstacle angle")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.c3 <= 0:
            raise ValidationError("c3", self.c3, "must be > 0 (1/rad): it divides the potential")


# Physical domain of each observation; clipping to it keeps every finite input finite on output and never binds
# in a real episode (rates of 1e6 rad/s do not occur). Each term clips the fields it reads, where it reads them,
# so a law pays only for its own inputs (this runs every control step).
_MAX_RATE = 1e6
_MAX_DISTANCE = 1e9


# The clips below call ndarray.clip: np.clip's own kernel without its two Python dispatch layers (half the cost on
# tiny arrays, and a law clips two or three fields every control step).
def clip_rate(x: np.ndarray) -> np.ndarray:
    """A turn rate or expansion rate (rad/s), clipped to +-1e6."""
    return np.asarray(x).clip(-_MAX_RATE, _MAX_RATE)


def clip_distance(x: np.ndarray) -> np.ndarray:
    """A distance or radius (m), clipped to [0, 1e9]."""
    return np.asarray(x).clip(0.0, _MAX_DISTANCE)


def clip_width(x: np.ndarray) -> np.ndarray:
    """An angular width (rad), clipped to [0, pi]."""
    return np.asarray(x).clip(0.0, np.pi)


def sanitize(obs: Observation) -> Observation:
    """The whole observation clipped to its physical domain (the laws clip just what they read, with these bounds)."""
    return obs._replace(
        turn_rate=clip_rate(obs.turn_rate),
        goal_distance=clip_distance(obs.goal_distance),
        obstacle_width=clip_width(obs.obstacle_width),
        obstacle_width_rate=clip_rate(obs.obstacle_width_rate),
        obstacle_assumed_radius=clip_distance(obs.obstacle_assumed_radius),
        uav_radius=clip_distance(obs.uav_radius),
    )


def offsets(obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """psi - psi_g (...) and psi - psi_o per slot (..., slots), wrapped to [-pi, pi).

    Each angle is wrapped before the difference, so finite angles of any size cannot overflow to inf; the heading is
    wrapped once for the goal and every obstacle.
    """
    psi = wrap_angle(obs.heading)
    goal = wrap_angle(psi - wrap_angle(obs.goal_bearing))
    obstacles = wrap_angle(np.asarray(psi)[..., None] - wrap_angle(obs.obstacle_bearing))
    return goal, obstacles


def goal_offset(obs: Observation) -> np.ndarray:
    """psi - psi_g (...), wrapped to [-pi, pi): the same bits as `offsets(obs)[0]`."""
    return wrap_angle(wrap_angle(obs.heading) - wrap_angle(obs.goal_bearing))


def goal_gain(p: GoalParams, obs: Observation) -> np.ndarray:
    return p.k_g * (np.exp(-p.c1 * clip_distance(obs.goal_distance)) + p.c2)


def steering_terms(p: SteeringParams, obs: Observation, strength: np.ndarray) -> SteeringTerms:
    """Eq. (3) with the law's obstacle strength S (..., slots); invisible slots contribute nothing."""
    eg, e = offsets(obs)
    angular = p.k_o * e * np.exp(-p.c3 * np.abs(e))
    obstacles = np.where(obs.visible, angular * strength, 0.0)
    return SteeringTerms(damping=damping(p, obs), goal=-goal_gain(p, obs) * eg, obstacles=obstacles)


def damping(p: GoalParams, obs: Observation) -> np.ndarray:
    """-b psi_dot (rad/s^2)."""
    return -p.b * clip_rate(obs.turn_rate)


def potential(p: SteeringParams, obs: Observation, strength: np.ndarray) -> np.ndarray:
    """The heading potential Phi = Phi_g + sum Phi_o of eqs. (5)-(7), with c3^2 (erratum of eq. 6).

    -dPhi/dpsi is the goal term plus the obstacle terms of `steering_terms` (checked by the tests).
    """
    eg, e = offsets(obs)
    e = np.abs(e)
    phi_o = p.k_o * (p.c3 * e + 1.0) / p.c3**2 * np.exp(-p.c3 * e) * strength
    return 0.5 * goal_gain(p, obs) * eg**2 + np.where(obs.visible, phi_o, 0.0).sum(axis=-1)
