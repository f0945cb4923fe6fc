"""Wilson intervals against published values (Newcombe 1998, Table I; Wilson 1927) and paired intervals."""

from __future__ import annotations

import numpy as np
import pytest

from uav_mj.stats import _t_quantile, paired_bootstrap, paired_t, wilson


@pytest.mark.parametrize(
    "k, n, low, high",
    [
        (81, 263, 0.2553, 0.3662),  # Newcombe 1998 example (a)
        (15, 148, 0.0624, 0.1605),  # example (b)
        (0, 20, 0.0, 0.1611),  # example (c)
        (1, 29, 0.0061, 0.1718),  # example (d)
        (5, 10, 0.2366, 0.7634),
    ],
)
def test_wilson_known_values(k: int, n: int, low: float, high: float) -> None:
    iv = wilson(k, n)
    assert iv.estimate == pytest.approx(k / n)
    assert iv.low == pytest.approx(low, abs=5e-5) and iv.high == pytest.approx(high, abs=5e-5)


def test_wilson_edges_and_rejection() -> None:
    assert wilson(10, 10).high == 1.0 and wilson(0, 10).low == 0.0
    assert np.isnan(wilson(0, 0).estimate)
    with pytest.raises(ValueError):
        wilson(11, 10)


def test_t_quantiles() -> None:
    assert _t_quantile(0.975, 1) == pytest.approx(12.7062, abs=1e-3)
    assert _t_quantile(0.975, 9) == pytest.approx(2.2622, abs=1e-4)
    assert _t_quantile(0.975, 100) == pytest.approx(1.9840, abs=1e-4)


def test_paired_intervals_cover_the_mean() -> None:
    d = np.random.default_rng(1).normal(0.3, 1.0, 400)
    for iv in (paired_t(d), paired_bootstrap(d)):
        assert iv.low < 0.3 < iv.high and iv.low < iv.estimate < iv.high
    assert paired_bootstrap(d).estimate == pytest.approx(d.mean())
