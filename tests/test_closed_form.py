"""The harness against theory: each closed form (uav_mj/closed_form.py) flown as a small seeded Monte Carlo
(tasks/checks.py), and passing within its stated sampling error. The report runs the same checks larger.

Sampling error: a fraction p estimated from n independent episodes has standard deviation sqrt(p (1 - p) / n); the
survival checks accept |p_hat - p| <= 3.29 of those (two-sided 99.9 %) at each of five points. They are seeded, so
the outcome is fixed; the bound says how far chance alone could have taken them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tasks import checks
from uav_mj.closed_form import last_moment_distance, mean_relative_speed, no_contact_probability, optical_tau_ratio

Z = 3.29  # two-sided 99.9 % normal quantile


def within_sampling_error(check: checks.Check) -> None:
    for p in check.points:
        bound = Z * math.sqrt(p.expected * (1.0 - p.expected) / p.n)
        assert abs(p.observed.estimate - p.expected) <= bound, (check.name, p.x, p.observed.estimate, p.expected)


def test_straight_flight_through_a_poisson_field_survives_with_the_linear_contact_distribution():
    check = checks.poisson_check(400, seed_start=1000)
    within_sampling_error(check)
    assert 0.3 < check.points[-1].expected < 0.7  # the formula is tested where it is informative


def test_moving_cylinders_of_random_heading_are_met_at_the_kinetic_rate():
    check = checks.kinetic_check(400, seed_start=2000)
    within_sampling_error(check)
    assert 0.3 < check.points[-1].expected < 0.8


def test_tau_saccade_clears_a_cylinder_dead_ahead_iff_the_last_moment_formula_says_so():
    """Deterministic per case: the distance at which the saccade starts is read at control steps (V dt = 0.15 m)
    and the turn-rate servo's exponential lag differs from the pure delay 1/b by R_t (w_s / b)^2 < 0.05 m, so every
    case predicted more than 0.3 m from the threshold must go the formula's way."""
    rng = np.random.default_rng(np.random.SeedSequence(3, spawn_key=(0x1A57,)))
    cases = [checks.last_moment_case(rng) for _ in range(24)]
    records = checks.fly([c[0] for c in cases], [c[1] for c in cases], "", False)
    decided = 0
    for record, (_, (_law, params), a, r_turn) in zip(records, cases):
        margin, cleared = checks.saccade_outcome(record, a, r_turn, params.b)
        if abs(margin) > 0.3:
            assert cleared == (margin > 0), (margin, a, r_turn)
            decided += 1
    assert decided >= 20 and 4 <= sum(r.outcome == "collision" for r in records) <= 20  # both ways, often


def test_theta_over_theta_dot_tends_to_range_over_closing_speed_on_every_estimator():
    """Noise-free widths, so no sampling error: below 0.1 rad each estimator's theta / theta_dot is within 2e-3 of
    (d / -d_dot) (theta/2) cot(theta/2) (the finite difference lags half a frame: ~V dt / d), and within 1e-3 of
    d / -d_dot itself at the smallest widths."""
    for check in checks.optical_check(2, seed_start=7, noise_deg=0.0, speed=10.0, start_m=1000.0):
        small = [p for p in check.points if p.x <= 0.1]
        assert len(small) >= 3, check.series
        for p in small:
            assert abs(p.observed.estimate - p.expected) <= 2e-3, (check.series, p.x, p.observed.estimate)
        assert abs(small[0].observed.estimate - 1.0) <= 1e-3, check.series


def test_the_closed_forms_themselves():
    from scipy.special import ellipe

    for v, u in ((10.0, 0.0), (10.0, 5.0), (3.0, 3.0), (1.0, 4.0)):
        k2 = 4 * v * u / (v + u) ** 2
        assert mean_relative_speed(v, u) == pytest.approx(2 / math.pi * (v + u) * ellipe(k2), rel=1e-9)
    assert float(no_contact_probability(1e-4, 10.0, 500.0)) == pytest.approx(math.exp(-1.0))
    assert last_moment_distance(3.0, 0.0) == 3.0 and last_moment_distance(3.0, 8.0) == pytest.approx(math.sqrt(57))
    theta = np.array([1e-6, 0.1, 1.0])
    np.testing.assert_allclose(optical_tau_ratio(theta), (theta / 2) / np.tan(theta / 2), rtol=1e-15)
    # and the ratio is exact on a circle: tau = asin(s) sqrt(1 - s^2) d^2 / (r V) with s = r/d
    r, d, speed = 10.0, 37.0, 3.0
    theta = 2 * math.asin(r / d)
    rate = 2 * r * speed / (d * d * math.sqrt(1 - (r / d) ** 2))
    assert theta / rate == pytest.approx(d / speed * float(optical_tau_ratio(theta)), rel=1e-13)
