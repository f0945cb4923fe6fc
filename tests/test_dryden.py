"""The Dryden generator alone, over long records: variance, correlation, spectrum, step-size independence, seeds.

Sampling error: a record of length T (m) estimates sigma^2 with relative standard error about sqrt(2 L / T) and a
correlation R(xi) with absolute error about sigma^2 sqrt(L / T); bounds below are 4 of those.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch

from uav_mj.disturbances.dryden import (
    Dryden,
    DrydenParams,
    longitudinal_correlation,
    longitudinal_psd,
    low_altitude,
    transverse_correlation,
    transverse_psd,
)
from uav_mj.randomness import stream

L = 100.0
SIGMA = (1.0, 0.7, 0.5)
PARAMS = DrydenParams(sigma_u=SIGMA[0], sigma_v=SIGMA[1], sigma_w=SIGMA[2], length_u=L, length_v=L, length_w=L)
RECORD_L = 40_000  # record length in units of L


def record(ds: float, seed: int = 0, length_l: float = RECORD_L) -> np.ndarray:
    return Dryden(PARAMS, ds, stream(seed, "turbulence")).next_block(int(length_l * L / ds))


@pytest.fixture(scope="module")
def fine() -> np.ndarray:
    return record(L / 10)


@pytest.fixture(scope="module")
def coarse() -> np.ndarray:
    return record(L / 2)


def correlation(x: np.ndarray, lag: int) -> float:
    return float(np.mean(x[: len(x) - lag] * x[lag:])) if lag else float(np.mean(x * x))


@pytest.mark.parametrize("name", ["fine", "coarse"])
def test_variance_within_sampling_error(name, request):
    x = request.getfixturevalue(name)
    bound = 4 * math.sqrt(2 / RECORD_L)
    for i, sigma in enumerate(SIGMA):
        assert abs(x[:, i].var() / sigma**2 - 1.0) < bound, (i, x[:, i].var())


@pytest.mark.parametrize("name,ds", [("fine", L / 10), ("coarse", L / 2)])
def test_correlation_at_several_lags(name, ds, request):
    """Same statistics at two steps (ds = V dt), each against R_u and R_v, including the transverse dip at 3 L."""
    x = request.getfixturevalue(name)
    tol = 4 * math.sqrt(1 / RECORD_L)
    for xi in (0.5 * L, L, 2 * L, 3 * L, 5 * L):
        lag = round(xi / ds)
        assert abs(correlation(x[:, 0], lag) - longitudinal_correlation(xi, SIGMA[0], L)) < tol * SIGMA[0] ** 2
        for i in (1, 2):
            assert abs(correlation(x[:, i], lag) - transverse_correlation(xi, SIGMA[i], L)) < tol * SIGMA[i] ** 2
    # The dip itself: R_v(3L) = -0.5 e^-3 sigma^2 < 0, where a first-order (exponential) shortcut gives +e^-3.
    lag = round(3 * L / ds)
    assert transverse_correlation(3 * L, 1.0, L) == pytest.approx(-0.5 * math.exp(-3))
    assert correlation(x[:, 1], lag) / SIGMA[1] ** 2 < -0.01


def test_psd_in_bands(fine):
    ds = L / 10
    f, s = welch(fine, fs=1 / ds, nperseg=4096, axis=0)  # one-sided, per (cycle/m)
    omega, phi = 2 * np.pi * f, s / (2 * np.pi)  # per (rad/m): integral over omega is sigma^2
    for lo, hi in ((0.1, 0.3), (0.3, 0.6), (0.6, 1.0), (1.0, 2.0), (2.0, 5.0)):
        band = (omega >= lo / L) & (omega < hi / L)
        assert band.sum() >= 3
        for i, theory in ((0, longitudinal_psd), (1, transverse_psd), (2, transverse_psd)):
            expected = theory(omega[band], SIGMA[i], L).mean()
            assert phi[band, i].mean() == pytest.approx(expected, rel=0.1), (lo, hi, i)


def test_same_seed_bit_identical_and_block_size_free():
    a = record(7.0, seed=3, length_l=50)
    b = Dryden(PARAMS, 7.0, stream(3, "turbulence"))
    np.testing.assert_array_equal(a, np.vstack([b.next_block(100), b.next_block(1), b.next_block(613)]))
    assert not np.array_equal(a, record(7.0, seed=4, length_l=50))


def test_starts_stationary_over_many_seeds():
    """The first sample of each seed is already N(0, sigma^2): no warm-up transient."""
    first = np.array([Dryden(PARAMS, 5.0, stream(seed, "turbulence")).next_block(1)[0] for seed in range(2000)])
    for i, sigma in enumerate(SIGMA):
        assert abs(first[:, i].var() / sigma**2 - 1) < 4 * math.sqrt(2 / 2000)


def test_low_altitude_scales_match_mil_f_8785c():
    p = low_altitude("light", 100.0)
    assert p.length_u == pytest.approx(263, abs=1) and p.length_v == p.length_u and p.length_w == pytest.approx(100)
    assert p.sigma_u / p.sigma_w == pytest.approx(1.38, abs=0.01)
    assert p.sigma_w == pytest.approx(0.1 * 15 * 0.514444)
    assert low_altitude("severe", 100.0).sigma_w == pytest.approx(3 * p.sigma_w)
