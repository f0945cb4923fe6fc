"""Time-to-contact saccades: turn hard away when tau = theta / theta_dot of an obstacle ahead drops below tau_c.

    tau_i = theta_i / theta_dot_i   [s]   (Lee 1976, Perception 5:437: the optical time to contact, size-free)

An obstacle is ahead when its silhouette [psi_o - theta/2, psi_o + theta/2] comes within `ahead_deg` of the
heading psi. When some approaching obstacle ahead has tau_i < tau_c, the law starts a saccade (Tammero & Dickinson
2002, J. Exp. Biol. 205:327: flies turn away from expansion in fast, stereotyped turns): a turn at the rate w_s
toward the side with more free angle,

    psi_ddot = b (s w_s - psi_dot),   s = +1 (left) when the left forward quadrant [0, 90 deg] holds less obstacle
                                      silhouette (measure of the union) than the right one, else -1   [rad/s^2]

and keeps turning, whatever tau does, while it is turning that way at >= w_s / 2, an approaching obstacle is still
ahead and the heading is less than 90 deg off the goal: a saccade ends once the obstacle has left the frontal window
or stopped closing (or the turn has gone a quarter turn past the goal, so it never circles). Otherwise it heads for
the goal with the straight law, psi_ddot = -b psi_dot - k_g (psi - psi_g)(exp(-c1 d_g) + c2).

No state: the saccade's memory is the vehicle's own turn rate psi_dot, which the observation carries (a saccade is
ballistic), and its direction a function of the current image. At a steady saccade the vehicle flies a circle of
radius V / w_s: the last-moment-turn check (docs/difficulty.md) compares its clearances with sqrt(A^2 + 2 R_t A).
Recorded terms: damping; the goal term (0 during a saccade); the saccade's b s w_s in the slot of the obstacle
that triggered it (the smallest tau; a continuing saccade: the nearest ahead by width).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.heading import PI, covered, one_hot, relative_bearings, tie_side
from controllers.potential import GoalParams, clip_rate, clip_width, damping, goal_gain, goal_offset
from uav_mj.errors import ValidationError
from uav_mj.observation import Observation, SteeringTerms
from uav_mj.params import param

NAME = "tau_saccade"


@dataclass(frozen=True)
class Params(GoalParams):
    tau_c: float = param(20.0, "s", "saccade threshold: an obstacle ahead with tau = theta/theta_dot below this")
    ahead_deg: float = param(45.0, "deg", "an obstacle is ahead when its silhouette comes within this of the heading")
    saccade_rate: float = param(1.0, "rad/s", "turn rate w_s of a saccade (turn radius V / w_s)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.tau_c <= 0:
            raise ValidationError("tau_c", self.tau_c, "must be > 0 s")
        if not 0.0 <= self.ahead_deg <= 90.0:
            raise ValidationError("ahead_deg", self.ahead_deg, "must be in [0, 90] deg")
        if self.saccade_rate <= 0:
            raise ValidationError("saccade_rate", self.saccade_rate, "must be > 0 rad/s")


def time_to_contact(obs: Observation) -> np.ndarray:
    """tau = theta / theta_dot (s) per slot; inf where not visible or not expanding."""
    width, rate = clip_width(obs.obstacle_width), clip_rate(obs.obstacle_width_rate)
    approaching = obs.visible & (rate > 0.0)
    with np.errstate(over="ignore"):  # a subnormal rate gives tau = inf, which is right
        return np.where(approaching, width / np.where(approaching, rate, 1.0), np.inf)


def saccade(p: Params, obs: Observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(saccading, the side s = +-1 of the turn, the slot of the obstacle it turns from)."""
    tau = time_to_contact(obs)
    off = relative_bearings(obs, obs.heading)  # obstacle bearings seen from the heading, left > 0
    width = clip_width(obs.obstacle_width)
    half = width / 2.0
    ahead = obs.visible & (np.abs(off) - half < math.radians(p.ahead_deg))
    threat = ahead & (tau < p.tau_c)
    left = covered(off - half, off + half, obs.visible, PI / 2)
    right = covered(-(off + half), -(off - half), obs.visible, PI / 2)  # the mirror image: the right side
    fresh = np.where(left < right, 1.0, np.where(right < left, -1.0, tie_side(obs)))
    rate = clip_rate(obs.turn_rate)
    # A saccade under way goes on: turning fast, an approaching obstacle still ahead, less than 90 deg off the goal.
    going = (
        (ahead & (tau < np.inf)).any(axis=-1)
        & (np.abs(rate) >= 0.5 * p.saccade_rate)
        & (np.abs(goal_offset(obs)) < PI / 2)
    )
    side = np.where(going, np.where(rate < 0, -1.0, 1.0), fresh)
    slot = np.where(
        threat.any(axis=-1),
        np.argmin(np.where(threat, tau, np.inf), axis=-1),
        np.argmax(np.where(ahead, width, -1.0), axis=-1),
    )
    return threat.any(axis=-1) | going, side, slot


def terms(p: Params, obs: Observation) -> SteeringTerms:
    on, side, slot = saccade(p, obs)
    turn = p.b * p.saccade_rate * side
    slots = np.shape(obs.obstacle_width)[-1]
    return SteeringTerms(
        damping=damping(p, obs),
        goal=np.where(on, 0.0, -goal_gain(p, obs) * goal_offset(obs)),
        obstacles=np.where(one_hot(slot, slots) & np.asarray(on)[..., None], np.asarray(turn)[..., None], 0.0),
    )
