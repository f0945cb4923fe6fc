"""What a privileged law sees beyond the observation: the true geometry and motion of every obstacle slot.

Only a law that declares `PRIVILEGED = True` (controllers/oracle_vo.py) receives it, as `terms(params, obs, truth)`;
the kernel builds it each control step from the state it already holds (`Kernel.truth`). It is an upper-bound
device: no camera measures these, so every output of a privileged law is marked privileged (`--list`, the report,
the leaderboard, recordings).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Truth(NamedTuple):
    """Leading lane dims like the observation; padded slots have radius 0, zero velocity and lie ~1e12 m away."""

    distance: np.ndarray  # (..., S) m, UAV centre to obstacle centre
    relative: np.ndarray  # (..., S, 2) m, obstacle centre minus UAV position (x east, y north)
    radius: np.ndarray  # (..., S) m, true obstacle radius (0 in padding)
    obstacle_velocity: np.ndarray  # (..., S, 2) m/s, constant ground velocity of each obstacle
    velocity: np.ndarray  # (..., 2) m/s, the UAV's ground velocity
    turn_rate_limit: np.ndarray  # (...) rad/s, the coordinated-turn limit |psi_dot| (inf without a bank limit)

    def take(self, rows: np.ndarray) -> Truth:
        """The truth of these lanes (rows of the leading axis)."""
        return Truth(*(v[rows] for v in self))

    def lane(self, i: int) -> Truth:
        """Lane i alone, without the lane axis (what one environment's policy sees)."""
        return Truth(*(v[i, ...] for v in self))
