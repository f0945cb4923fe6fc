"""Huang et al. (2006): obstacle strength grows with the angular width, to infinity at contact.

    S_i = tan(theta_i + c5) - tan(c5),   c5 = pi/2 - 2 asin(r_min / (r_min + r_r))

S_i diverges when theta_i reaches the width of the smallest obstacle at contact. The seed text (eq. 8) writes
tan^-1(r_o / (r_o + r_o)); the second r_o is the robot radius r_r, and a circle's width at contact is 2 asin(...):
asin is the default, arctan (as printed) selectable. r_min is the smallest size prior among the scenario's
obstacles, as the paper does ("conservatively set using the radius of the smallest obstacle").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from controllers.potential import SteeringParams, clip_distance, clip_width, steering_terms
from uav_mj.errors import ValidationError
from uav_mj.observation import Observation, SteeringTerms
from uav_mj.params import param

NAME = "angular_width"
C5_VARIANTS = ("asin", "arctan")
# theta + c5 is capped just below pi/2, so S stays finite (~1e6) at and beyond contact width.
_CAP = np.pi / 2 - 1e-6


@dataclass(frozen=True)
class Params(SteeringParams):
    c5_variant: str = param(
        "asin", "", "c5 from 2 asin (geometry, default) or 2 arctan (as printed in eq. 8)", choices=C5_VARIANTS
    )
    min_radius: float | None = param(None, "m", "r_min in c5 (default: smallest assumed obstacle radius)", kind="float")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.min_radius is not None and not (np.isfinite(self.min_radius) and self.min_radius > 0):
            raise ValidationError("min_radius", self.min_radius, "must be a finite radius > 0 m, or none")


def resolve(p: Params, assumed_radii: Sequence[float]) -> Params:
    """The parameters as flown among obstacles with these size priors: r_min filled in (what summaries record)."""
    if p.min_radius is not None or not len(assumed_radii):
        return p
    return replace(p, min_radius=float(min(assumed_radii)))


def c5(p: Params, obs: Observation) -> np.ndarray:
    assumed = clip_distance(obs.obstacle_assumed_radius)
    radii = np.where(assumed > 0, assumed, np.inf)
    r_min = np.min(radii, axis=-1) if p.min_radius is None else np.asarray(p.min_radius, dtype=float)
    r_min = np.where(np.isfinite(r_min), r_min, 0.0)  # no obstacle at all: c5 = pi/2 is never used
    ratio = r_min / np.maximum(r_min + clip_distance(obs.uav_radius), 1e-12)
    half = np.arcsin(ratio) if p.c5_variant == "asin" else np.arctan(ratio)
    return np.pi / 2 - 2.0 * half


def strength(p: Params, obs: Observation) -> np.ndarray:
    c = np.minimum(c5(p, obs)[..., None], _CAP)
    return np.tan(np.minimum(clip_width(obs.obstacle_width) + c, _CAP)) - np.tan(c)


def terms(p: Params, obs: Observation) -> SteeringTerms:
    return steering_terms(p, obs, strength(p, obs))
