"""The sensor-error model's two implementations (Python floats for a few obstacles, numpy arrays for many) give the
same bits on the same inputs, edge cases included: the +-pi seam, widths clipped at 0 and pi, signed zeros, NaN."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from uav_mj.scenario import SensorSpec
from uav_mj.sensor_errors import FLOAT_PATH_MAX_OBSTACLES, SensorErrors
from uav_mj.sensors import SensorReading

SPECS = [
    SensorSpec(bearing_noise_deg=0.05, bearing_bias_deg=0.01, width_noise_deg=0.001, latency_s=0.1,
               dropout_prob=0.05),
    SensorSpec(bearing_noise_deg=30.0, width_noise_deg=20.0, dropout_prob=0.5),
    SensorSpec(bearing_bias_deg=10.0),
    SensorSpec(bearing_bias_deg=-10.0, width_bias_deg=-5.0),
    SensorSpec(width_bias_deg=90.0, latency_s=0.05),
    SensorSpec(width_noise_deg=1.0),
    SensorSpec(dropout_prob=0.3),
    SensorSpec(latency_s=0.15),
    SensorSpec(bearing_noise_deg=1.0, latency_s=0.05),
]
EDGE = [0.0, -0.0, math.pi, -math.pi, math.pi - 1e-12, -math.pi + 1e-12, 3.0, -3.1, 1e-300, math.nan]


def _frames(n: int, count: int, rng: np.random.Generator) -> list[SensorReading]:
    frames = []
    for k in range(count):
        visible = rng.random(n) < 0.8
        bearing = rng.uniform(-math.pi, math.pi, n)
        width = rng.uniform(0.0, 0.5, n)
        if k % 5 == 0:   # edge values, now and then (NaN only in some frames)
            bearing = rng.choice(EDGE[:-1] if k % 3 else EDGE, n)
            width = rng.choice([0.0, -0.0, math.pi, 3.0, 1e-300] + ([math.nan] if k % 3 == 0 else []), n)
        truth = rng.standard_normal(n)
        frames.append(SensorReading(visible, np.where(visible, bearing, 0.0) if k % 7 else bearing,
                                    np.where(visible, width, 0.0) if k % 7 else width, truth, truth, truth, truth))
    return frames


def _run(spec: SensorSpec, n: int, frames: list[SensorReading], floats: bool, seed: int) -> list[SensorReading]:
    errors = SensorErrors(spec, n, 0.05)
    errors._floats = floats
    errors.reset(seed)
    return [errors.apply(f) for f in frames]


@pytest.mark.parametrize("spec_index, n", list(itertools.product(range(len(SPECS)), (1, 2, 3, 12))))
def test_float_and_array_paths_are_bit_identical(spec_index, n):
    spec = SPECS[spec_index]
    frames = _frames(n, 2500, np.random.default_rng(100 + spec_index + n))   # > one draw block of 1024 frames
    a, b = _run(spec, n, frames, True, 5), _run(spec, n, frames, False, 5)
    for k, (x, y) in enumerate(zip(a, b)):
        for field in ("visible", "bearing", "width", "true_distance"):
            u, v = getattr(x, field), getattr(y, field)
            assert u.dtype == v.dtype and u.shape == v.shape == (n,), (k, field)
            assert u.tobytes() == v.tobytes(), (k, field, u, v)


def test_the_path_follows_the_obstacle_count():
    assert SensorErrors(SPECS[0], FLOAT_PATH_MAX_OBSTACLES, 0.05)._floats
    assert not SensorErrors(SPECS[0], FLOAT_PATH_MAX_OBSTACLES + 1, 0.05)._floats
