"""What the heading-selecting baselines share: angular intervals blocked by obstacles, and steering to a heading.

A heading-selecting law (collision_cone, follow_gap, oracle_vo) picks a heading psi* and flies to it through the
same damping and heading term as the paper's laws, with psi* in place of the goal bearing psi_g (k_g = 5 by default,
`HeadingParams`):

    psi_ddot = -b psi_dot - k_g (psi - psi*)(exp(-c1 d_g) + c2)                             [rad/s^2]

When psi* = psi_g (the goal is free) this is the `straight` law bit for bit. The terms are recorded as the paper's
are: `damping` = -b psi_dot, `goal` = the attraction to the goal bearing, and the difference the avoidance makes,
-k_g (...)((psi - psi*) - (psi - psi_g)), in the obstacle slot the law steers around (every other slot 0).

Everything is elementwise over the leading lane dims; reductions along the slot axis are min/argmin/any, sorts and
cumulative sums that trailing invisible padding cannot change, so a lane's command has the same bits alone or in a
batch. Symmetric choices go through `tie_side`, so a mirrored scene gives the mirrored command exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.potential import GoalParams, clip_distance, clip_rate, clip_width, damping, goal_gain, goal_offset
from uav_mj.errors import ValidationError
from uav_mj.geometry import wrap_angle
from uav_mj.observation import Observation, SteeringTerms
from uav_mj.params import param

PI, TAU = math.pi, math.tau


@dataclass(frozen=True)
class HeadingParams(GoalParams):
    """The paper's damping and heading term, stiffer: a chosen heading must be reached before the obstacle is."""

    k_g: float = param(
        5.0,
        "1/s^2",
        "strength of the heading term (the paper's goal term: 2; 5 reaches psi* in ~3 s, still overdamped)",
    )


@dataclass(frozen=True)
class ConeParams(HeadingParams):
    """The blocked-heading geometry of collision_cone and follow_gap (from the size prior)."""

    margin_m: float = param(5.0, "m", "clearance kept beyond the UAV radius: rho = r_uav + margin_m")
    horizon_m: float = param(150.0, "m", "obstacles estimated farther than this (from the size prior) block nothing")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.margin_m < 0:
            raise ValidationError("margin_m", self.margin_m, "must be >= 0 m")
        if self.horizon_m <= 0:
            raise ValidationError("horizon_m", self.horizon_m, "must be > 0 m")


def estimated_distance(obs: Observation) -> np.ndarray:
    """d_hat = r_hat / sin(theta / 2) (m, per slot): the centre distance the size prior implies."""
    half_sine = np.maximum(np.sin(clip_width(obs.obstacle_width) / 2.0), 1e-12)
    return clip_distance(obs.obstacle_assumed_radius) / half_sine


def cones(p: ConeParams, obs: Observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per slot: the half-angle theta/2 + delta of the headings an obstacle blocks (rad), delta = asin(rho / d_hat)
    (Chakravarthy & Ghose 1998: the cone of a circle grown by the vehicle's radius), whether it blocks at all
    (visible and within the horizon), and d_hat (m)."""
    d = estimated_distance(obs)
    rho = clip_distance(obs.uav_radius)[..., None] + p.margin_m
    delta = np.arcsin(np.minimum(rho / np.maximum(d, 1e-12), 1.0))
    half = clip_width(obs.obstacle_width) / 2.0 + delta
    return half, obs.visible & (d <= p.horizon_m), d


def relative_bearings(obs: Observation, reference: np.ndarray) -> np.ndarray:
    """wrap(psi_o - reference) per slot (rad): obstacle bearings seen from a reference direction, left > 0."""
    return wrap_angle(wrap_angle(obs.obstacle_bearing) - np.asarray(wrap_angle(reference))[..., None])


def tie_side(obs: Observation) -> np.ndarray:
    """+1 (left) or -1 (right) for a choice the scene leaves symmetric: the side the heading already points to
    (relative to the goal), else the side it is turning to, else left. Mirrored scenes get the mirrored side
    (except the last resort)."""
    eg, rate = goal_offset(obs), clip_rate(obs.turn_rate)
    return np.where(eg > 0, 1.0, np.where(eg < 0, -1.0, np.where(rate < 0, -1.0, 1.0)))


def nearest_free(lo: np.ndarray, hi: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smallest angle x in [0, pi] inside no active open interval (lo, hi) (..., S), and the slot whose upper
    edge it is (-1 for x = 0); x = inf when all of [0, pi] is blocked.

    The free angle nearest to 0 is 0 itself or some interval's upper edge. Intervals are also taken one turn up
    (+2 pi): one reaching below -pi blocks just below +pi as well.
    """
    s = lo.shape[-1]
    lo2, hi2 = np.concatenate([lo, lo + TAU], axis=-1), np.concatenate([hi, hi + TAU], axis=-1)
    on = np.concatenate([active, active], axis=-1)
    candidate = np.concatenate([np.zeros(lo.shape[:-1] + (1,)), hi2], axis=-1)  # (..., 2S + 1)
    usable = np.concatenate([np.ones(lo.shape[:-1] + (1,), dtype=bool), on & (hi2 >= 0.0) & (hi2 <= PI)], axis=-1)
    c = candidate[..., :, None]
    blocked = (on[..., None, :] & (lo2[..., None, :] < c) & (c < hi2[..., None, :])).any(axis=-1)
    x = np.where(usable & ~blocked, candidate, np.inf)
    k = np.argmin(x, axis=-1)
    best = np.take_along_axis(x, k[..., None], axis=-1)[..., 0]
    return best, np.where(k == 0, -1, (k - 1) % s)


def covered(lo: np.ndarray, hi: np.ndarray, active: np.ndarray, upper: float) -> np.ndarray:
    """The measure (rad) of the union of the active intervals [lo, hi] (..., S) within [0, upper]."""
    a = np.where(active, lo.clip(0.0, upper), upper)
    b = np.where(active, hi.clip(0.0, upper), upper)
    order = np.argsort(a, axis=-1, kind="stable")
    a, b = np.take_along_axis(a, order, axis=-1), np.take_along_axis(b, order, axis=-1)
    reach = np.maximum.accumulate(b, axis=-1)
    before = np.concatenate([np.zeros(a.shape[:-1] + (1,)), reach[..., :-1]], axis=-1)
    return np.cumsum(np.maximum(b - np.maximum(a, before), 0.0), axis=-1)[..., -1]


def compress(active: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """The active slots first, in slot order, cut to the most any lane has (at least one): (order (..., k), active
    (..., k), each array (..., S, ...) taken the same way). Inactive slots block nothing, and the active ones keep
    their order, so a law's choice is the same on the cut arrays, whatever else shares the batch; `order` maps a
    cut slot back. It spares the batch its padding: a lane of 2 obstacles among lanes of 40."""
    k = max(1, int(np.max(np.sum(active, axis=-1))))
    order = np.argsort(~active, axis=-1, kind="stable")[..., :k]
    taken = [
        np.take_along_axis(a, order.reshape(order.shape + (1,) * (a.ndim - order.ndim)), axis=order.ndim - 1)
        for a in arrays
    ]
    return order, np.take_along_axis(active, order, axis=-1), taken


def slot_back(order: np.ndarray, slot: np.ndarray) -> np.ndarray:
    """A slot of compressed arrays (-1: none) as a slot of the full ones."""
    slot = np.asarray(slot)
    full = np.take_along_axis(order, np.maximum(slot, 0)[..., None], axis=-1)[..., 0]
    return np.where(slot < 0, -1, full)


def one_hot(slot: np.ndarray, slots: int) -> np.ndarray:
    """(..., slots) booleans: True in `slot` (none when slot = -1)."""
    return np.arange(slots) == np.asarray(slot)[..., None]


def steer(p: GoalParams, obs: Observation, offset: np.ndarray, slot: np.ndarray) -> SteeringTerms:
    """Fly to the heading psi* with psi - psi* = `offset` (rad, wrapped); the avoidance part goes to `slot` (to the
    goal term when slot = -1, so no part of the command is ever dropped)."""
    eg, gain = goal_offset(obs), goal_gain(p, obs)
    # A target dead astern is as far either way: turn to the tie side (mirror-exact, unlike the wrap's -pi).
    offset = np.where((np.asarray(slot) >= 0) & (np.abs(offset) == PI), -PI * tie_side(obs), offset)
    correction = -gain * (offset - eg)
    slots = np.shape(obs.obstacle_width)[-1]
    return SteeringTerms(
        damping=damping(p, obs),
        goal=-gain * eg + np.where(np.asarray(slot) < 0, correction, 0.0),
        obstacles=np.where(one_hot(slot, slots), np.asarray(correction)[..., None], 0.0),
    )
