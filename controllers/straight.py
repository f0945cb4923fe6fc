"""Straight to the goal: the goal term and damping only, blind to every obstacle (the lower bound).

    psi_ddot = -b psi_dot - k_g (psi - psi_g)(exp(-c1 d_g) + c2)        [rad/s^2]

Eq. (3) of the seed paper (Lei et al.) with no obstacle term, Table 1 gains. Whatever a law achieves beyond this is
what its obstacle cue buys. It is also the flight of the closed-form checks: started on the goal bearing it flies a
straight line (the goal term stays exactly 0), the path of the Boolean-model formulas (docs/difficulty.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.potential import GoalParams, damping, goal_gain, goal_offset
from uav_mj.observation import Observation, SteeringTerms

NAME = "straight"


@dataclass(frozen=True)
class Params(GoalParams):
    pass


def terms(p: Params, obs: Observation) -> SteeringTerms:
    return SteeringTerms(
        damping=damping(p, obs),
        goal=-goal_gain(p, obs) * goal_offset(obs),
        obstacles=np.zeros(np.shape(obs.obstacle_width)),
    )
