"""Expansion-rate (theta_dot) estimators: turn a sequence of measured widths into a rate.

An estimator is a small object with explicit state, reset per episode; `update` takes one frame and returns the
rate per obstacle (rad/s, 0 while not visible or before a second frame). The state may have leading batch dims
(`shape=(episodes, obstacles)`, as `uav_mj.batch` uses it); `select` keeps the rows of episodes still running.
"""

from __future__ import annotations

import numpy as np


class FiniteDifference:
    """The paper's estimate: theta_dot_k = (theta_k - theta_{k-1}) / dt over two consecutive visible frames."""

    name = "finite_difference"

    def __init__(self, shape: int | tuple[int, ...], dt: float) -> None:
        self._dt = dt
        self._shape = shape
        self.reset()

    def reset(self) -> None:
        self._previous = np.zeros(self._shape)
        self._had_previous = np.zeros(self._shape, dtype=bool)

    def select(self, rows: np.ndarray) -> None:
        """Keep only these rows (episodes) of a batched state, in this order."""
        self._previous = self._previous[rows]
        self._had_previous = self._had_previous[rows]
        self._shape = self._previous.shape

    def update(self, width: np.ndarray, visible: np.ndarray) -> np.ndarray:
        both = visible & self._had_previous
        rate = np.where(both, (width - self._previous) / self._dt, 0.0)
        # Entries not visible now are never read back (the next rate needs this frame visible), so keep the frame.
        self._previous = width.copy()
        self._had_previous = visible.copy()
        return rate
