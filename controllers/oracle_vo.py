"""Oracle velocity obstacles (PRIVILEGED): true ranges and velocities, the heading nearest the goal that stays clear.

An upper bound, not a vision law: it reads the true obstacle centres, radii and velocities (uav_mj/truth.py), which
no camera gives. Velocity obstacles (Fiorini & Shiller 1998, Int. J. Robot. Res. 17:760), with the turn limits: for
each candidate heading psi_c = psi_g + k pi / K (k = -K .. K) the vehicle turns to it at the rate
w = min(turn_rate, the scenario's bank-limited rate) on a circle of radius V / w, then flies straight at its ground
speed V until the horizon T. Relative to obstacle j (moving at v_j) both legs are straight segments (the arc by its
chord, the chord's sagitta subtracted from its clearance), so the closest approach is exact per leg:

    clear_c = min_j min_{t in [0, T]} |x_uav(t) - x_j(t)| - (r_j + r_r + margin)                   [m]

It flies the safe candidate (clear_c >= 0) nearest the goal bearing (ties: `heading.tie_side`), or, none safe, the
one with the largest clearance, through the paper's damping and heading term:

    psi_ddot = -b psi_dot - k_g (psi - psi_c)(exp(-c1 d_g) + c2)                             [rad/s^2]

With the goal bearing safe it is `straight`. Recorded terms as collision_cone, the avoidance part in the slot of
the obstacle that blocks the goal heading most.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.heading import HeadingParams, compress, slot_back, steer, tie_side
from controllers.potential import clip_distance
from uav_mj.errors import ValidationError
from uav_mj.geometry import relative_segment_distance, wrap_angle
from uav_mj.observation import Observation, SteeringTerms
from uav_mj.params import param
from uav_mj.truth import Truth

NAME = "oracle_vo"
PRIVILEGED = True


@dataclass(frozen=True)
class Params(HeadingParams):
    horizon_s: float = param(20.0, "s", "look-ahead T of the velocity obstacles")
    margin_m: float = param(2.0, "m", "clearance kept beyond the UAV radius")
    turn_rate: float = param(0.5, "rad/s", "turn rate assumed to reach a candidate (capped by the bank limit)")
    headings: float = param(36.0, "", "K: candidate headings psi_g + k pi / K, k = -K .. K (a whole number >= 2)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.horizon_s <= 0:
            raise ValidationError("horizon_s", self.horizon_s, "must be > 0 s")
        if self.margin_m < 0:
            raise ValidationError("margin_m", self.margin_m, "must be >= 0 m")
        if self.turn_rate <= 0:
            raise ValidationError("turn_rate", self.turn_rate, "must be > 0 rad/s")
        if self.headings != int(self.headings) or not 2 <= self.headings <= 360:
            raise ValidationError("headings", self.headings, "must be a whole number from 2 to 360")


def clearances(p: Params, obs: Observation, truth: Truth) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(candidate offsets from the goal bearing (C,), clearance (m) of each candidate against each obstacle that can
    come within reach before the horizon (..., C, k), those obstacles' slots (..., k)); +inf for the unreachable.

    Only reachable obstacles can make a candidate unsafe (no path moves the vehicle and an obstacle apart faster
    than (V + |v_j|)), so the others are left out: the choice is the same, at a fraction of the cost."""
    keep = truth.radius + clip_distance(obs.uav_radius)[..., None] + p.margin_m  # (..., S)
    speed = np.hypot(truth.velocity[..., 0], truth.velocity[..., 1])[..., None]
    mover = np.hypot(truth.obstacle_velocity[..., 0], truth.obstacle_velocity[..., 1])
    reachable = (truth.radius > 0.0) & (truth.distance - keep <= (speed + mover) * p.horizon_s)
    order, reachable, (relative, velocity, keep) = compress(reachable, truth.relative, truth.obstacle_velocity, keep)
    k = int(p.headings)
    offsets = np.arange(-k, k + 1) * (math.pi / k)
    psi = np.asarray(wrap_angle(obs.heading))[..., None]  # (..., 1)
    heading = np.asarray(wrap_angle(obs.goal_bearing))[..., None] + offsets  # (..., C) candidates
    turn = wrap_angle(heading - psi)
    rate = np.minimum(p.turn_rate, truth.turn_rate_limit)[..., None]
    t1 = np.minimum(np.abs(turn) / rate, p.horizon_s)  # time on the arc
    swept = np.copysign(rate * t1, turn)  # heading change on the arc
    radius = speed / rate
    chord = 2.0 * radius * np.sin(np.abs(swept) / 2.0)
    mid = psi + swept / 2.0
    sagitta = radius * (1.0 - np.cos(swept / 2.0))
    # Positions relative to each obstacle (..., C, S, 2): now, at the arc's end, at the horizon.
    q0 = -relative[..., None, :, :]
    v = velocity[..., None, :, :]
    t1s, t2 = t1[..., None, None], (p.horizon_s - t1)[..., None, None]
    arc = np.stack([chord * np.cos(mid), chord * np.sin(mid)], axis=-1)[..., None, :]
    q1 = q0 + arc - v * t1s
    straight = np.stack([speed * np.cos(heading), speed * np.sin(heading)], axis=-1)[..., None, :]
    q2 = q1 + (straight - v) * t2
    approach = np.minimum(relative_segment_distance(q0, q1) - sagitta[..., None], relative_segment_distance(q1, q2))
    return offsets, np.where(reachable[..., None, :], approach - keep[..., None, :], np.inf), order


def choose(p: Params, obs: Observation, truth: Truth) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(psi_c - psi_g in rad, the slot blocking the goal heading most (-1: the goal heading is safe), safe?)."""
    offsets, clear, order = clearances(p, obs, truth)
    worst = clear.min(axis=-1)  # (..., C)
    safe = worst >= 0.0
    any_safe = safe.any(axis=-1, keepdims=True)
    # Among the safe ones (or, none safe, the clearest), the nearest the goal, then the tie side.
    score = np.where(any_safe, np.where(safe, 0.0, np.inf), -worst)
    best = score == score.min(axis=-1, keepdims=True)
    distance = np.where(best, np.abs(offsets), np.inf)
    best &= distance == distance.min(axis=-1, keepdims=True)
    side = np.asarray(tie_side(obs))[..., None]
    pick = np.argmax(np.where(best, side * offsets, -np.inf), axis=-1)
    x = offsets[pick]
    goal_column = clear[..., len(offsets) // 2, :]  # k = 0: the goal bearing
    slot = slot_back(order, np.where(x == 0.0, -1, np.argmin(goal_column, axis=-1)))
    return x, slot, np.take_along_axis(safe, pick[..., None], axis=-1)[..., 0]


def terms(p: Params, obs: Observation, truth: Truth) -> SteeringTerms:
    x, slot, _ = choose(p, obs, truth)
    target = wrap_angle(wrap_angle(obs.goal_bearing) + x)
    return steer(p, obs, wrap_angle(wrap_angle(obs.heading) - target), slot)
