"""Follow the gap (Sezer & Gokasan 2012, Robot. Auton. Syst. 60:1123): the widest gap's centre, blended with the goal.

Within the field of view (`fov_deg`, centred on the heading psi) every obstacle blocks its cone grown by the
vehicle's radius, [beta_i - theta_i/2 - delta_i, beta_i + theta_i/2 + delta_i], delta_i = asin(rho / d_hat_i),
d_hat_i = r_hat_i / sin(theta_i / 2) from the size prior, rho = r_r + margin (as collision_cone). The gaps are the
free arcs between the blocked ones; phi_gap is the angular centre of the widest (ties: the one nearer the goal,
then `heading.tie_side`). Sezer & Gokasan's eq. (6) blends it with the goal direction phi_goal, both relative to psi:

    phi* = (alpha / d_min * phi_gap + beta * phi_goal) / (alpha / d_min + beta),   beta = 1
    psi_ddot = -b psi_dot - k_g (psi - (psi + phi*))(exp(-c1 d_g) + c2)                      [rad/s^2]

d_min (m) is the estimated surface distance of the nearest blocking obstacle (d_hat - r_hat); with none in view
phi* = phi_goal and the law is `straight`. The paper's gap centre comes from the law of cosines on the two border
ranges; the angular bisector used here coincides with it when both borders are equally far. The paper's alpha = 5
suits a small robot; `alpha_m` scales it to this course (gap and goal weigh equally at d_min = alpha_m). The
field of view fully blocked: it turns away from the nearest obstacle. Recorded terms as collision_cone, the
avoidance part in the nearest obstacle's slot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.heading import ConeParams, compress, cones, relative_bearings, slot_back, steer, tie_side
from controllers.potential import clip_distance, goal_offset
from uav_mj.errors import ValidationError
from uav_mj.observation import Observation, SteeringTerms
from uav_mj.params import param

NAME = "follow_gap"


@dataclass(frozen=True)
class Params(ConeParams):
    alpha_m: float = param(50.0, "m", "gap weight alpha: gap centre and goal weigh equally at this obstacle distance")
    fov_deg: float = param(180.0, "deg", "field of view searched for gaps, centred on the heading")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.alpha_m < 0:
            raise ValidationError("alpha_m", self.alpha_m, "must be >= 0 m")
        if not 0.0 < self.fov_deg <= 360.0:
            raise ValidationError("fov_deg", self.fov_deg, "must be in (0, 360] deg")


def gaps(lo: np.ndarray, hi: np.ndarray, active: np.ndarray, edge: float) -> tuple[np.ndarray, np.ndarray]:
    """The free arcs [start, end] (..., S + 1) of [-edge, edge] outside the active intervals [lo, hi] (..., S)
    (clipped to it), by a sweep over the intervals sorted by their lower ends; empty arcs have end <= start."""
    a = np.where(active, lo, edge)
    b = np.where(active, hi, edge)
    order = np.argsort(a, axis=-1, kind="stable")
    a, b = np.take_along_axis(a, order, axis=-1), np.take_along_axis(b, order, axis=-1)
    reach = np.maximum.accumulate(b, axis=-1)
    first = np.full(a.shape[:-1] + (1,), -edge)
    start = np.concatenate(
        [np.maximum(np.concatenate([first, reach[..., :-1]], axis=-1), -edge), np.maximum(reach[..., -1:], -edge)],
        axis=-1,
    )
    end = np.concatenate([a, np.full(a.shape[:-1] + (1,), edge)], axis=-1)
    return start, end


def choose(p: Params, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """(phi* in rad relative to the heading, the slot of the nearest blocking obstacle (-1: none))."""
    edge = math.radians(p.fov_deg) / 2.0
    off = relative_bearings(obs, obs.heading)
    half, active, d = cones(p, obs)
    active = active & (off + half > -edge) & (off - half < edge)
    order, active, (off, half, d, prior) = compress(active, off, half, d, clip_distance(obs.obstacle_assumed_radius))
    start, end = gaps((off - half).clip(-edge, edge), (off + half).clip(-edge, edge), active, edge)
    width = np.maximum(end - start, 0.0)
    centre = 0.5 * (start + end)
    goal = -goal_offset(obs)  # phi_goal: the goal's bearing seen from the heading
    widest = width == width.max(axis=-1, keepdims=True)
    distance = np.where(widest, np.abs(centre - np.asarray(goal)[..., None]), np.inf)
    nearest = widest & (distance == distance.min(axis=-1, keepdims=True))
    side = np.asarray(tie_side(obs))[..., None]
    pick = np.argmax(np.where(nearest, side * (centre - np.asarray(goal)[..., None]), -np.inf), axis=-1)
    phi_gap = np.take_along_axis(centre, pick[..., None], axis=-1)[..., 0]
    surface = np.where(active, np.maximum(d - prior, 1e-3), np.inf)
    slot = np.argmin(surface, axis=-1)
    d_min = np.take_along_axis(surface, slot[..., None], axis=-1)[..., 0]
    any_active = active.any(axis=-1)
    near = np.take_along_axis(off, slot[..., None], axis=-1)[..., 0]
    # The whole field of view blocked: away from the nearest obstacle (its opposite direction, mirror-exact).
    phi_gap = np.where(width.max(axis=-1) > 0.0, phi_gap, near - np.copysign(math.pi, near))
    weight = p.alpha_m / d_min
    phi = np.where(any_active, (weight * phi_gap + goal) / (weight + 1.0), goal)
    return phi, slot_back(order, np.where(any_active, slot, -1))


def terms(p: Params, obs: Observation) -> SteeringTerms:
    phi, slot = choose(p, obs)
    return steer(p, obs, -phi, slot)
