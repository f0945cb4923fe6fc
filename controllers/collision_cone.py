"""Collision cones (Chakravarthy & Ghose 1998, IEEE T-SMC-A 28:562): fly the free heading closest to the goal.

With the size prior r_hat, obstacle i at bearing beta_i and angular width theta_i lies at d_hat_i =
r_hat_i / sin(theta_i / 2) and blocks the headings

    [beta_i - theta_i/2 - delta_i,  beta_i + theta_i/2 + delta_i],   delta_i = asin(rho / d_hat_i),   rho = r_r + margin

(its cone grown by the vehicle's radius and a margin; obstacles beyond `horizon_m` block nothing). The law picks
psi*, the unblocked heading nearest the goal bearing psi_g (psi_g itself when free; else the nearer cone edge on the
left or the right, ties by `heading.tie_side`), and flies to it through the paper's damping and heading term:

    psi_ddot = -b psi_dot - k_g (psi - psi*)(exp(-c1 d_g) + c2)                             [rad/s^2]

Every heading blocked (inside a ring of cones): it turns away from the widest cone. Recorded terms: damping, the
goal attraction, and the avoidance part in the slot of the obstacle whose cone edge it flies (controllers/heading.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.heading import (
    PI,
    ConeParams,
    compress,
    cones,
    nearest_free,
    relative_bearings,
    slot_back,
    steer,
    tie_side,
)
from uav_mj.geometry import wrap_angle
from uav_mj.observation import Observation, SteeringTerms

NAME = "collision_cone"


@dataclass(frozen=True)
class Params(ConeParams):
    pass


def choose(p: Params, obs: Observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(psi* - psi_g in rad, the slot whose cone edge it is (-1: the goal is free), whether psi* is free)."""
    half, active, _ = cones(p, obs)
    order, active, (off, half) = compress(active, relative_bearings(obs, obs.goal_bearing), half)
    left, left_slot = nearest_free(off - half, off + half, active)  # cone centres seen from the goal
    right, right_slot = nearest_free(-(off + half), -(off - half), active)  # the mirror image: the right side
    side = np.where(left < right, 1.0, np.where(right < left, -1.0, tie_side(obs)))
    x = np.where(side > 0, left, -right)
    slot = np.where(side > 0, left_slot, right_slot)
    free = np.isfinite(x)
    # Blocked all round: away from the widest cone (its opposite direction, mirror-exact).
    widest = np.argmax(np.where(active, half, -1.0), axis=-1)
    away = np.take_along_axis(off, widest[..., None], axis=-1)[..., 0]
    x = np.where(free, x, away - np.copysign(PI, away))
    return x, slot_back(order, np.where(free, slot, widest)), free


def terms(p: Params, obs: Observation) -> SteeringTerms:
    x, slot, _ = choose(p, obs)
    target = wrap_angle(wrap_angle(obs.goal_bearing) + x)
    return steer(p, obs, wrap_angle(wrap_angle(obs.heading) - target), slot)
