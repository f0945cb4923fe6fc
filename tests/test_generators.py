"""Generator invariants: obstacles never on start or goal, density within sampling error, seeded reproducibility,
and the scenario independent of the law (common random numbers)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tasks.generators import GENERATORS, generate, make_params
from uav_mj.errors import ValidationError

SEEDS = range(40)


@pytest.mark.parametrize("kind", sorted(GENERATORS))
def test_no_obstacle_on_start_or_goal(kind: str) -> None:
    for seed in SEEDS:
        s = generate(kind, {}, seed)
        for o in s.obstacles:  # the scenario validated itself; check the geometry directly as well
            assert math.dist(o.position, s.uav.start) > o.radius + s.uav.radius
            assert math.dist(o.position, s.goal.position) > o.radius + s.uav.radius


def test_random_field_clear_zones() -> None:
    p = make_params("random_field", {"density_per_km2": 400.0, "clear_radius_m": 40.0})
    for seed in SEEDS:
        s = generate("random_field", p, seed)
        for o in s.obstacles:
            assert math.dist(o.position, s.uav.start) - o.radius > 40.0
            assert math.dist(o.position, s.goal.position) - o.radius > 40.0
            assert 0.0 <= o.position[0] <= p.length_m and abs(o.position[1]) <= p.half_width_m
            assert p.radius_min_m <= o.radius <= p.radius_max_m


def test_random_field_density_within_sampling_error() -> None:
    p = make_params("random_field", {"density_per_km2": 200.0})
    area_km2 = p.length_m * 2 * p.half_width_m * 1e-6
    counts = np.array([len(generate("random_field", p, seed).obstacles) for seed in range(300)])
    expected = 200.0 * area_km2  # Poisson: mean = variance = expected
    standard_error = math.sqrt(expected / counts.size)
    assert abs(counts.mean() - expected) < 4 * standard_error
    assert abs(counts.var(ddof=1) / expected - 1) < 0.35  # Poisson dispersion, loosely


def test_random_field_positions_uniform_outside_clear_zones() -> None:
    p = make_params("random_field", {"density_per_km2": 300.0})
    xs = np.concatenate([[o.position[0] for o in generate("random_field", p, s).obstacles] for s in range(100)])
    # Uniform along the course except the clear half-discs at both ends: the middle third holds about a third.
    middle = np.mean((xs > p.length_m / 3) & (xs < 2 * p.length_m / 3))
    assert 0.30 < middle < 0.42


@pytest.mark.parametrize("kind", sorted(GENERATORS))
def test_seeded_reproducibility(kind: str) -> None:
    assert generate(kind, {}, 7) == generate(kind, {}, 7)
    different = [generate(kind, {}, s) for s in range(5)]
    assert len({repr(s.obstacles) for s in different}) > 1


def test_gap_width_and_goal_behind_geometry() -> None:
    s = generate("gap", {"gap_m": 42.0, "radius_m": 10.0}, 3)
    a, b = s.obstacles
    assert math.isclose(math.dist(a.position, b.position) - a.radius - b.radius, 42.0)
    g = generate("goal_behind", {"standoff_m": 30.0}, 3).obstacles[0]
    assert math.isclose(300.0 - g.position[0] - g.radius, 30.0)


@pytest.mark.parametrize(
    "kind, values, field",
    [
        ("random_field", {"density_per_km2": -1.0}, "params.density_per_km2"),
        ("random_field", {"radius_min_m": 30.0}, "params.radius_min_m"),
        ("random_field", {"densty": 1.0}, "params.densty"),
        ("gap", {"gap_m": "wide"}, "params.gap_m"),
        ("head_on", {"at_min": 1.5}, "params.at_min"),
        ("paper_jitter", {"base": "three_obstacles"}, "params.base"),
    ],
)
def test_bad_generator_params_rejected(kind: str, values: dict, field: str) -> None:
    with pytest.raises(ValidationError) as info:
        make_params(kind, values)
    assert info.value.field == field
