"""The sensor-error model over lanes: each lane's errors are the same bits alone or in any batch (edge cases
included: the +-pi seam, widths clipped at 0 and pi, signed zeros, NaN), and each error does what it says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_mj.scenario import SensorSpec
from uav_mj.sensing.camera import SensorReading
from uav_mj.sensing.sensor_errors import DRAW_BLOCK, SensorErrors

SPECS = [
    SensorSpec(bearing_noise_deg=0.05, bearing_bias_deg=0.01, width_noise_deg=0.001, latency_s=0.1, dropout_prob=0.05),
    SensorSpec(bearing_noise_deg=30.0, width_noise_deg=20.0, dropout_prob=0.5),
    SensorSpec(bearing_bias_deg=10.0),
    SensorSpec(bearing_bias_deg=-10.0, width_bias_deg=-5.0),
    SensorSpec(width_bias_deg=90.0, latency_s=0.05),
    SensorSpec(width_noise_deg=1.0),
    SensorSpec(dropout_prob=0.3),
    SensorSpec(latency_s=0.15),
    SensorSpec(bearing_noise_deg=1.0, latency_s=0.05),
    SensorSpec(),  # no errors at all: neutral values in a batch with others
]
EDGE = [0.0, -0.0, math.pi, -math.pi, math.pi - 1e-12, -math.pi + 1e-12, 3.0, -3.1, 1e-300, math.nan]
PERIOD = 0.05


def _frames(n: int, count: int, rng: np.random.Generator) -> list[SensorReading]:
    frames = []
    for k in range(count):
        visible = rng.random(n) < 0.8
        bearing = rng.uniform(-math.pi, math.pi, n)
        width = rng.uniform(0.0, 0.5, n)
        if k % 5 == 0:  # edge values, now and then (NaN only in some frames)
            bearing = rng.choice(EDGE[:-1] if k % 3 else EDGE, n)
            width = rng.choice([0.0, -0.0, math.pi, 3.0, 1e-300] + ([math.nan] if k % 3 == 0 else []), n)
        truth = rng.standard_normal(n)
        frames.append(
            SensorReading(
                visible, np.where(visible, bearing, 0.0), np.where(visible, width, 0.0), truth, truth, truth, truth
            )
        )
    return frames


def _alone(spec: SensorSpec, frames: list[SensorReading], seed: int) -> list[SensorReading]:
    n = len(frames[0].visible)
    errors = SensorErrors([spec], [n], n, PERIOD, [seed])
    return [errors.apply(SensorReading(*(f[None] for f in frame))) for frame in frames]


def test_every_lane_is_bit_identical_alone_and_in_a_batch():
    rng = np.random.default_rng(11)
    counts = [1 + i % 4 for i in range(len(SPECS))]  # lanes with 1-4 obstacles, padded to 4 slots
    slots, steps = max(counts), DRAW_BLOCK + 300  # past one draw block
    lanes = [_frames(n, steps, rng) for n in counts]
    seeds = list(range(100, 100 + len(SPECS)))
    batch = SensorErrors(SPECS, counts, slots, PERIOD, seeds)
    pad = lambda a, fill: np.concatenate([a, np.full(slots - len(a), fill, dtype=a.dtype)])  # noqa: E731
    batched = []
    for k in range(steps):
        fields = [
            np.stack([pad(getattr(lanes[i][k], f), False if f == "visible" else 0.0) for i in range(len(SPECS))])
            for f in SensorReading._fields
        ]
        batched.append(batch.apply(SensorReading(*fields)))
    for i, (spec, n) in enumerate(zip(SPECS, counts)):
        alone = _alone(spec, lanes[i], seeds[i])
        for k in range(steps):
            for field in ("visible", "bearing", "width", "true_distance"):
                u, v = getattr(alone[k], field)[0], getattr(batched[k], field)[i, :n]
                assert u.dtype == v.dtype and u.shape == v.shape == (n,), (i, k, field)
                assert np.array_equal(u, v, equal_nan=True), (i, k, field, u, v)
            assert not batched[k].visible[i, n:].any()  # padding is never visible


def test_latency_delays_the_reading_by_whole_control_periods():
    frames = _frames(2, 50, np.random.default_rng(3))
    out = _alone(SensorSpec(latency_s=0.15), frames, seed=0)
    for k in range(3):
        assert not out[k].visible.any()  # still in the pipeline
    for k in range(3, 50):
        np.testing.assert_array_equal(out[k].visible[0], frames[k - 3].visible)
        np.testing.assert_array_equal(out[k].width[0], frames[k - 3].width)
        np.testing.assert_array_equal(out[k].true_distance[0], frames[k].true_distance)  # truth stays current


def test_dropout_and_noise_have_their_stated_statistics():
    n, steps = 3, 4000
    visible = SensorReading(np.ones(n, dtype=bool), np.full(n, 0.5), np.full(n, 0.2), *([np.ones(n)] * 4))
    frames = [visible] * steps
    dropped = np.array([~o.visible[0] for o in _alone(SensorSpec(dropout_prob=0.3), frames, 1)])
    assert dropped.mean() == pytest.approx(0.3, abs=0.02)
    noisy = np.array([o.bearing[0] for o in _alone(SensorSpec(bearing_noise_deg=2.0, bearing_bias_deg=1.0), frames, 2)])
    assert np.degrees(noisy.mean() - 0.5) == pytest.approx(1.0, abs=0.1)
    assert np.degrees(noisy.std()) == pytest.approx(2.0, rel=0.05)
    clipped = np.array([o.width[0] for o in _alone(SensorSpec(width_bias_deg=-20.0), frames, 3)])
    np.testing.assert_array_equal(clipped, 0.0)  # widths never go negative
