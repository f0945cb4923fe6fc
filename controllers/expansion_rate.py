"""The paper's law (Lei et al., eq. 7): obstacle strength from the expansion rate only.

    S_i = k_e * theta_dot_i

No size, no distance: the UAV avoids what it sees growing. eq. (7) of the seed text writes k_o twice; the second
factor is the magnification k_e.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.potential import SteeringParams, clip_rate, steering_terms
from uav_mj.observation import Observation, SteeringTerms
from uav_mj.params import param

NAME = "expansion_rate"


@dataclass(frozen=True)
class Params(SteeringParams):
    k_e: float = param(200.0, "s", "magnification of the expansion rate (Table 2)")
    clip_negative_rate: bool = param(False, "", "treat receding obstacles (theta_dot < 0) as theta_dot = 0")


def strength(p: Params, obs: Observation) -> np.ndarray:
    rate = clip_rate(obs.obstacle_width_rate)
    if p.clip_negative_rate:
        rate = np.maximum(rate, 0.0)
    return p.k_e * rate


def terms(p: Params, obs: Observation) -> SteeringTerms:
    return steering_terms(p, obs, strength(p, obs))
