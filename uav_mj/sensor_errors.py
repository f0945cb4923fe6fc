"""Sensor errors applied to the ideal camera's reading: latency, dropout, Gaussian noise and bias.

Order per frame: the reading from `latency` control periods ago is taken (nothing is visible before the first one
arrives), then each visible obstacle is dropped with `dropout_prob`, then bias and noise are added to bearing and
width (width clipped to [0, pi]). Every source has its own stream (randomness.py) and draws one number per obstacle
per frame whether or not it is used, so each realisation is aligned with time and independent of the others.
Truth fields stay exact. The size-prior error is static and lives in the task (it scales the assumed radii).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace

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
        self._rng = {name: stream(seed, name) for name in ("bearing_noise", "width_noise", "dropout")}

    def apply(self, truth: SensorReading) -> SensorReading:
        self._queue.append(truth)
        old = self._queue.popleft() if len(self._queue) > self._lag else None
        zb = self._rng["bearing_noise"].standard_normal(self._n)
        zw = self._rng["width_noise"].standard_normal(self._n)
        kept = self._rng["dropout"].random(self._n) >= self._dropout
        if old is None:  # the first measurement is still in the pipeline
            visible = np.zeros(self._n, dtype=bool)
            return replace(truth, visible=visible, bearing=np.zeros(self._n), width=np.zeros(self._n))
        visible = old.visible & kept
        bearing = wrap_angle(old.bearing + self._bearing[0] + self._bearing[1] * zb)
        width = np.clip(old.width + self._width[0] + self._width[1] * zw, 0.0, math.pi)
        # Measurements from the past, truth of the present (metrics and the viewer compare the two).
        return replace(truth, visible=visible, bearing=np.where(visible, bearing, 0.0),
                       width=np.where(visible, width, 0.0))
