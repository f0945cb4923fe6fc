"""Fajen & Warren (2003): obstacle strength decays with distance.

    S_i = exp(-c4 * d_i),   d_i = r_hat_i / sin(theta_i / 2)

A monocular camera has no range, so the distance is inferred from the width and the size prior r_hat (which may be
wrong, as in the paper's scenario 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.potential import SteeringParams, clip_distance, clip_width, steering_terms
from uav_mj.observation import Observation, SteeringTerms
from uav_mj.params import param

NAME = "distance"


@dataclass(frozen=True)
class Params(SteeringParams):
    c4: float = param(0.025, "1/m", "decay of the obstacle term with obstacle distance")


def estimated_distance(obs: Observation) -> np.ndarray:
    half_sine = np.maximum(np.sin(clip_width(obs.obstacle_width) / 2.0), 1e-12)
    return clip_distance(obs.obstacle_assumed_radius) / half_sine


def strength(p: Params, obs: Observation) -> np.ndarray:
    return np.exp(-p.c4 * estimated_distance(obs))


def terms(p: Params, obs: Observation) -> SteeringTerms:
    return steering_terms(p, obs, strength(p, obs))
