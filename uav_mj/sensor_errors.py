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


class SensorErrors:
    def __init__(self, spec: SensorSpec, n_obstacles: int, control_period_s: float) -> None:
        self._n = n_obstacles
        self._lag = round(spec.latency_s / control_period_s)
        self._bearing = (math.radians(spec.bearing_bias_deg), math.radians(spec.bearing_noise_deg))
        self._width = (math.radians(spec.width_bias_deg), math.radians(spec.width_noise_deg))
        self._dropout = spec.dropout_prob
        self._queue: deque[SensorReading] = deque()

    def reset(self, seed: int) -> None:
        self._queue.clear()
        # Only the sources that are on draw; each has its own stream, so that never shifts another's numbers.
        (b_bias, b_std), (w_bias, w_std), p = self._bearing, self._width, self._dropout
        # Each block is turned into what a frame needs (bias + std * z, or the kept mask) once, not per frame.
        self._draws = tuple(_Draws(stream(seed, name), kind, self._n, f) if on else None for name, kind, on, f in (
            ("bearing_noise", "normal", b_std > 0.0, lambda z: b_bias + b_std * z),
            ("width_noise", "normal", w_std > 0.0, lambda z: w_bias + w_std * z),
            ("dropout", "uniform", p > 0.0, lambda u: u >= p)))

    def apply(self, truth: SensorReading) -> SensorReading:
        eb, ew, kept = (None if d is None else d.next() for d in self._draws)
        queue = self._queue
        queue.append(truth)
        if len(queue) <= self._lag:  # the first measurement is still in the pipeline
            zero = np.zeros(self._n)
            return SensorReading(zero.astype(bool), zero, zero, truth.true_distance, truth.true_bearing,
                                 truth.true_width, truth.true_width_rate)
        old = queue.popleft()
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
        # Measurements from the past, truth of the present (metrics and the viewer compare the two).
        return SensorReading(visible, bearing, width, truth.true_distance, truth.true_bearing, truth.true_width,
                             truth.true_width_rate)


class _Draws:
    """One stream's numbers, n per frame, drawn in blocks (the same numbers as one draw per frame, cheaper)."""

    BLOCK = 1024

    def __init__(self, rng: np.random.Generator, kind: str, n: int,
                 transform: Callable[[np.ndarray], np.ndarray]) -> None:
        self._rng, self._kind, self._n, self._transform = rng, kind, n, transform
        self._block, self._i = np.zeros((0, n)), 0

    def next(self) -> np.ndarray:
        if self._i == len(self._block):
            size = (self.BLOCK, self._n)
            draws = self._rng.standard_normal(size) if self._kind == "normal" else self._rng.random(size)
            self._block = self._transform(draws)
            self._i = 0
        self._i += 1
        return self._block[self._i - 1]
