"""Sensor errors applied to the ideal camera's reading: latency, dropout, Gaussian noise and bias.

Order per frame: the reading from `latency` control periods ago is taken (nothing is visible before the first one
arrives), then each visible obstacle is dropped with `dropout_prob`, then bias and noise are added to bearing and
width (width clipped to [0, pi]). Every source that is on has its own stream (randomness.py) and draws one number
per obstacle per frame, visible or not, so each realisation is aligned with time and independent of the others.
Truth fields stay exact. The size-prior error is static and lives in the task (it scales the assumed radii).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Callable

import numpy as np

from uav_mj.geometry import wrap_angle
from uav_mj.randomness import stream
from uav_mj.scenario import SensorSpec
from uav_mj.sensors import SensorReading


def active(spec: SensorSpec) -> bool:
    return any((spec.bearing_noise_deg, spec.bearing_bias_deg, spec.width_noise_deg, spec.width_bias_deg,
                spec.latency_s, spec.dropout_prob))


# Up to this many obstacles a frame's errors are applied on Python floats: numpy's per-call overhead (about ten
# ufunc calls per frame on arrays of two or three numbers) costs more than the arithmetic. Beyond it the array path
# runs. Both do the same IEEE operations in the same order, so they give the same bits (tests/test_sensor_errors.py).
FLOAT_PATH_MAX_OBSTACLES = 8


class SensorErrors:
    def __init__(self, spec: SensorSpec, n_obstacles: int, control_period_s: float) -> None:
        self._n = n_obstacles
        self._lag = round(spec.latency_s / control_period_s)
        self._bearing = (math.radians(spec.bearing_bias_deg), math.radians(spec.bearing_noise_deg))
        self._width = (math.radians(spec.width_bias_deg), math.radians(spec.width_noise_deg))
        self._dropout = spec.dropout_prob
        self._queue: deque[SensorReading] = deque()
        self._floats = n_obstacles <= FLOAT_PATH_MAX_OBSTACLES

    def reset(self, seed: int) -> None:
        self._queue.clear()
        # Only the sources that are on draw; each has its own stream, so that never shifts another's numbers.
        (b_bias, b_std), (w_bias, w_std), p = self._bearing, self._width, self._dropout
        # Each block is turned into what a frame needs (bias + std * z, or the kept mask) once, not per frame.
        self._draws = tuple(_Draws(stream(seed, name), kind, self._n, f) if on else None for name, kind, on, f in (
            ("bearing_noise", "normal", b_std > 0.0, lambda z: b_bias + b_std * z),
            ("width_noise", "normal", w_std > 0.0, lambda z: w_bias + w_std * z),
            ("dropout", "uniform", p > 0.0, lambda u: u >= p)))
        # Every stream gives one row per frame, so all refill together: one frame index for all.
        self._blocks: tuple = (None, None, None)
        self._i = self._rows = 0

    def _refill(self) -> None:
        blocks = tuple(None if d is None else d.block() for d in self._draws)
        # The float path reads each frame's numbers from one flat Python list per stream (the block converted once,
        # not per frame; flat, so the garbage collector tracks one object per block, not one per frame).
        self._blocks = tuple(None if b is None else b.ravel().tolist() for b in blocks) if self._floats else blocks
        self._i, self._rows = 0, _Draws.BLOCK

    def apply(self, truth: SensorReading) -> SensorReading:
        if self._i == self._rows:
            self._refill()
        i = self._i
        self._i = i + 1
        if self._lag:
            queue = self._queue
            queue.append(truth)
            if len(queue) <= self._lag:  # the first measurement is still in the pipeline
                zero = np.zeros(self._n)
                return SensorReading(zero.astype(bool), zero, zero, truth.true_distance, truth.true_bearing,
                                     truth.true_width, truth.true_width_rate)
            old = queue.popleft()
        else:
            old = truth
        eb, ew, kept = self._blocks
        if self._floats:
            visible, bearing, width = self._errors_floats(old, eb, ew, kept, i * self._n)
        else:
            visible, bearing, width = self._errors_arrays(old, None if eb is None else eb[i],
                                                          None if ew is None else ew[i],
                                                          None if kept is None else kept[i])
        # Measurements from the past, truth of the present (metrics and the viewer compare the two).
        return SensorReading(visible, bearing, width, truth.true_distance, truth.true_bearing, truth.true_width,
                             truth.true_width_rate)

    def _errors_arrays(self, old: SensorReading, eb: np.ndarray | None, ew: np.ndarray | None,
                       kept: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        visible = old.visible if kept is None else old.visible & kept
        bearing, width = old.bearing, old.width
        b_bias, w_bias = self._bearing[0], self._width[0]
        if eb is not None:
            bearing = bearing + eb
        elif b_bias != 0.0:
            bearing = bearing + b_bias
        if bearing is not old.bearing and np.abs(bearing).max() >= math.pi:  # rare: only near the +-pi seam
            bearing = wrap_angle(bearing)
        if ew is not None:
            width = np.minimum(np.maximum(width + ew, 0.0), math.pi)
        elif w_bias != 0.0:
            width = np.minimum(np.maximum(width + w_bias, 0.0), math.pi)
        if visible is not old.visible or bearing is not old.bearing:
            bearing = np.where(visible, bearing, 0.0)   # 0 where not visible, as the ideal camera reports
        if visible is not old.visible or width is not old.width:
            width = np.where(visible, width, 0.0)
        return visible, bearing, width

    def _errors_floats(self, old: SensorReading, eb: list[float] | None, ew: list[float] | None,
                       kept: list[bool] | None, at: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`_errors_arrays` element by element on Python floats: the same IEEE operations, the same results.

        eb, ew, kept: the streams' flat blocks (or None), this frame's numbers from index `at` on.

        np.maximum(w, 0.0) and np.minimum(w, pi) give the constant on a tie and NaN for NaN; the array path wraps
        (every element) only when max |bearing| >= pi, which a NaN hides (numpy's max is then NaN); the float
        `wrap_angle` equals the array one element by element. An unchanged field stays the very same array.
        """
        b_bias, w_bias = self._bearing[0], self._width[0]
        b_on, w_on, k_on = eb is not None or b_bias != 0.0, ew is not None or w_bias != 0.0, kept is not None
        vis = old.visible.tolist()
        bs = old.bearing.tolist() if b_on or k_on else None
        ws = old.width.tolist() if w_on or k_on else None
        pi = math.pi
        wrap = nan = False
        for j in range(self._n):
            if k_on:
                vis[j] = vis[j] and kept[at + j]
            if b_on:
                x = bs[j] = bs[j] + (b_bias if eb is None else eb[at + j])
                if x != x:
                    nan = True
                elif x >= pi or x <= -pi:
                    wrap = True
            if w_on:
                x = ws[j] + (w_bias if ew is None else ew[at + j])
                x = x if x > 0.0 else (0.0 if x == x else x)     # np.maximum(x, 0.0)
                ws[j] = x if x < pi else (pi if x == x else x)  # np.minimum(x, pi)
        if wrap and not nan:  # rare: only near the +-pi seam
            bs = [wrap_angle(x) for x in bs]
        # 0 where not visible, as the ideal camera reports
        bearing = old.bearing if bs is None else np.array([x if v else 0.0 for x, v in zip(bs, vis)])
        width = old.width if ws is None else np.array([x if v else 0.0 for x, v in zip(ws, vis)])
        visible = np.array(vis, dtype=bool) if k_on else old.visible
        return visible, bearing, width


class _Draws:
    """One stream's numbers, n per frame, drawn in blocks (the same numbers as one draw per frame, cheaper)."""

    BLOCK = 1024

    def __init__(self, rng: np.random.Generator, kind: str, n: int,
                 transform: Callable[[np.ndarray], np.ndarray]) -> None:
        self._rng, self._kind, self._n, self._transform = rng, kind, n, transform

    def block(self) -> np.ndarray:
        """The next BLOCK frames' numbers, transformed: shape (BLOCK, n)."""
        size = (self.BLOCK, self._n)
        return self._transform(self._rng.standard_normal(size) if self._kind == "normal" else self._rng.random(size))
