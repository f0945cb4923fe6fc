"""Expansion-rate estimators on synthetic width sequences with known theta_dot.

A 20 m cylinder approached (or left) in a straight line at constant speed, frames at 5 Hz, widths with Gaussian
noise of 0.41 px at the default resolution (the quantisation noise of the rendered camera, 256 px per face: a pixel
is 2/256 rad at a face centre). The bounds are the ones documented in uav_mj/sensing/estimators.py and docs/camera.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from uav_mj.scenario import ESTIMATORS as SCENARIO_ESTIMATORS
from uav_mj.sensing.estimators import ESTIMATORS, FiniteDifference, Kalman, LeastSquares, make_estimator

R = 256
SIGMA = 0.41 * 2.0 / R  # rad
RATE_HZ = 5.0
RADIUS = 20.0
SEEDS = 20
SETTINGS = {
    "finite_difference": {},
    "least_squares": {"window_s": 10.0},
    "kalman": {"process_noise": 1e-9, "width_noise_rad": 1.0 / R},
}
# name -> (max |bias|, max RMSE) in deg/s at the paper's 0.9 m/s, 60-400 m (true rates 0.01-0.15 deg/s)
BOUNDS_DEG_S = {"finite_difference": (0.01, 1.4), "least_squares": (0.002, 0.015), "kalman": (0.001, 0.005)}


def approach(d0: float, speed: float, duration: float, seed: int | None):
    """Times, distances, true widths, true rates, measured widths of a straight pass (speed < 0: receding)."""
    t = np.arange(0.0, duration, 1.0 / RATE_HZ)
    d = d0 - speed * t
    width = 2.0 * np.arcsin(RADIUS / d)
    rate = 2.0 * RADIUS * speed / (d**2 * np.sqrt(1.0 - (RADIUS / d) ** 2))
    noise = 0.0 if seed is None else np.random.default_rng(seed).normal(0.0, SIGMA, len(t))
    return t, d, width, rate, width + noise


def run(name: str, measured: np.ndarray, visible: np.ndarray | None = None) -> np.ndarray:
    est = make_estimator(name, 1, 1.0 / RATE_HZ, **SETTINGS[name])
    visible = np.ones(len(measured), dtype=bool) if visible is None else visible
    return np.array([est.update(np.array([z]), np.array([v]))[0] for z, v in zip(measured, visible)])


def errors(name: str, d0: float, speed: float, duration: float) -> np.ndarray:
    out = []
    for seed in range(SEEDS):
        t, d, _, rate, measured = approach(d0, speed, duration, seed)
        keep = (t > 20.0) & (d > 60.0)  # after the window has filled; before contact
        out.append(run(name, measured)[keep] - rate[keep])
    return np.degrees(np.concatenate(out))


def test_the_scenario_lists_every_estimator():
    assert SCENARIO_ESTIMATORS == ESTIMATORS
    for name in ESTIMATORS:
        assert make_estimator(name, 2, 0.2).name == name


@pytest.mark.parametrize("name", ESTIMATORS)
def test_noisy_approach_bias_and_rmse_within_documented_bounds(name):
    e = errors(name, 400.0, 0.9, 350.0 / 0.9)
    max_bias, max_rmse = BOUNDS_DEG_S[name]
    assert abs(e.mean()) <= max_bias, e.mean()
    assert np.sqrt(np.mean(e**2)) <= max_rmse, np.sqrt(np.mean(e**2))


@pytest.mark.parametrize("name", ESTIMATORS)
def test_receding_obstacle_gives_negative_rates(name):
    t, d, _, rate, measured = approach(100.0, -0.9, 300.0, seed=None)
    est = run(name, measured)
    keep = t > 20.0
    assert np.all(est[keep] < 0.0) and np.all(rate[keep] < 0.0)
    e = errors(name, 100.0, -0.9, 300.0)
    max_bias, max_rmse = BOUNDS_DEG_S[name]
    assert abs(e.mean()) <= max_bias and np.sqrt(np.mean(e**2)) <= max_rmse
    if name != "finite_difference":  # the filtered ones: each noisy estimate has the right sign too
        for seed in range(3):
            t, d, _, rate, measured = approach(100.0, -0.9, 300.0, seed)
            assert np.mean(run(name, measured)[t > 20.0] < 0.0) > 0.99


@pytest.mark.parametrize("name", ESTIMATORS)
def test_noise_free_approach_is_tracked(name):
    """Without noise every estimator follows the true rate closely: the lag compensation (least squares) and the
    constant-closing-speed model (Kalman) remove the delay a plain window would have."""
    t, d, _, rate, measured = approach(400.0, 0.9, 350.0 / 0.9, seed=None)
    keep = (t > 20.0) & (d > 60.0)
    err = run(name, measured)[keep] - rate[keep]
    assert np.max(np.abs(err)) <= 0.01 * np.max(rate[keep])  # 1 % (half a frame for the finite difference)


def test_lag_compensation_removes_the_window_delay():
    t, d, _, rate, measured = approach(400.0, 0.9, 350.0 / 0.9, seed=None)
    keep = (t > 20.0) & (d > 60.0)
    plain = LeastSquares(1, 1.0 / RATE_HZ, window_s=10.0, lag_compensation=False)
    comp = LeastSquares(1, 1.0 / RATE_HZ, window_s=10.0)
    e_plain = np.array([plain.update(np.array([z]), np.array([True]))[0] for z in measured])[keep] - rate[keep]
    e_comp = np.array([comp.update(np.array([z]), np.array([True]))[0] for z in measured])[keep] - rate[keep]
    assert np.all(e_plain < 0.0)  # a plain window lags behind a growing rate
    assert np.max(np.abs(e_comp)) < 0.05 * np.max(np.abs(e_plain))


@pytest.mark.parametrize("cls", [FiniteDifference, LeastSquares, Kalman])
def test_a_hidden_frame_restarts_the_estimate(cls):
    est = cls(2, 0.2)
    w = np.array([0.1, 0.2])
    first = est.update(w, np.array([True, True]))
    np.testing.assert_array_equal(first, 0.0)
    est.update(w * 1.01, np.array([True, True]))
    hidden = est.update(w * 1.02, np.array([True, False]))
    assert hidden[1] == 0.0 and hidden[0] > 0.0
    again = est.update(w * 5.0, np.array([True, True]))  # a jump while hidden is not a rate
    assert again[1] == 0.0
    est.reset()
    np.testing.assert_array_equal(est.update(w, np.array([True, True])), 0.0)
