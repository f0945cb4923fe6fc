"""Expansion-rate (theta_dot) estimators: turn a sequence of measured widths into a rate.

An estimator is a small object with explicit state, reset per episode; `update` takes one frame and returns the
rate per obstacle (rad/s, 0 while not visible or before a second frame).
"""

from __future__ import annotations

import numpy as np


class FiniteDifference:
    """The paper's estimate: theta_dot_k = (theta_k - theta_{k-1}) / dt over two consecutive visible frames."""

    name = "finite_difference"

    def __init__(self, n_obstacles: int, dt: float) -> None:
        self._dt = dt
        self._n = n_obstacles
        self.reset()

    def reset(self) -> None:
        self._previous = np.zeros(self._n)
        self._had_previous = np.zeros(self._n, dtype=bool)

    def update(self, width: np.ndarray, visible: np.ndarray) -> np.ndarray:
        both = visible & self._had_previous
        rate = np.where(both, (width - self._previous) / self._dt, 0.0)
        # Entries not visible now are never read back (the next rate needs this frame visible), so keep the frame.
        self._previous = width.copy()
        self._had_previous = visible.copy()
        return rate
