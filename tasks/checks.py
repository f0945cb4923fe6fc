"""The harness checked against theory: four closed forms (uav_mj/closed_form.py), each a seeded Monte Carlo.

Each `*_check(n, seed_start, progress)` flies its episodes on the batched engine and returns a `Check`: points
(x, the Monte Carlo estimate with its 95 % interval, the formula's value) and the formula's curve. The tests run them
small (tests/test_closed_form.py), the report large (`python -m tasks.report`, one figure each; docs/difficulty.md).

- `poisson`: the straight law through a Boolean field (no cleared zones): the fraction still untouched after a
  distance L against exp(-2 lambda A L), Wilson intervals.
- `kinetic`: the straight law among cylinders moving in random directions: the fraction untouched after a time t
  against exp(-2 lambda A E|V - U| t).
- `last_moment`: tau_saccade against a cylinder dead ahead: cleared or not against the sign of the predicted margin
  d - V delay - sqrt(A^2 + 2 R_t A), d the distance when the saccade starts, delay = 1/b (its turn-rate servo).
- `optical`: theta / theta_dot of each estimator over d / -d_dot on a straight approach, per width bin (mean of
  per-seed means with a 95 % t interval), against (theta/2) cot(theta/2) -> 1; the geometric camera's exact widths,
  so what departs from the formula is the estimator's own lag.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from controllers.registry import LAWS
from tasks.generators import generate, make_params
from uav_mj.closed_form import kinetic_rate, last_moment_distance, no_contact_probability, optical_tau_ratio
from uav_mj.scenario import Goal, Obstacle, Scenario, SensorSpec, Sim, Uav
from uav_mj.stats import Interval, paired_t, wilson

# Sizes: the tests' (small, seconds) and the report's defaults (larger: tighter intervals).
REPORT_EPISODES = {"poisson": 2000, "kinetic": 2000, "last_moment": 300, "optical": 24}
CHUNK = 64  # episodes per batch (the batched engine's lanes)


@dataclass(frozen=True)
class Point:
    x: float
    observed: Interval  # Monte Carlo estimate and its 95 % interval
    expected: float  # the closed form
    n: int  # episodes (or seeds) behind the estimate

    @property
    def covered(self) -> bool:
        return self.observed.low <= self.expected <= self.observed.high


@dataclass(frozen=True)
class Check:
    name: str
    title: str
    xlabel: str
    ylabel: str
    points: tuple[Point, ...]
    curve: tuple[np.ndarray, np.ndarray]  # the formula, densely
    note: str  # parameters and what the interval is
    series: str = ""  # the points' group (the optical check: one estimator per series)


def fly(scenarios: Sequence[Scenario], policy: Any, desc: str, progress: bool) -> list:
    """Records of `scenarios` on the batched engine, CHUNK at a time (a tqdm bar on stderr when `progress`)."""
    from uav_mj.batch import run_batch

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(scenarios), unit="ep", desc=desc, file=sys.stderr, dynamic_ncols=True)
    records = []
    try:
        for i in range(0, len(scenarios), CHUNK):
            part = scenarios[i : i + CHUNK]
            records += run_batch(part, policy if not isinstance(policy, list) else policy[i : i + CHUNK])
            if bar is not None:
                bar.update(len(part))
    finally:
        if bar is not None:
            bar.close()
    return records


def _straight():
    law = LAWS["straight"]
    return law, law.Params()


def _survival(events: np.ndarray, grid: np.ndarray, expected: Callable[[np.ndarray], np.ndarray]) -> list[Point]:
    n = len(events)
    return [Point(float(x), wilson(int((events > x).sum()), n), float(expected(x)), n) for x in grid]


# ------------------------------------------------------------------------------------------------- Boolean model

POISSON = {
    "field_m": 150.0,
    "speed": 10.0,
    "density_per_km2": 250.0,
    "radius_min_m": 2.0,
    "radius_max_m": 8.0,
    "half_width_m": 13.0,
}


def _fly_field(kind: str, defaults: dict, params: dict, n: int, seed_start: int, title: str, progress: bool) -> tuple:
    """A Poisson field's parameters, its intensity lambda (1/m^2), the contact radius A (mean cylinder radius + the
    UAV's) and the straight flights through `n` of its maps."""
    p = make_params(kind, {**defaults, **params})
    lam, a = p.density_per_km2 * 1e-6, 0.5 * (p.radius_min_m + p.radius_max_m) + Uav().radius
    records = fly([generate(kind, p, seed_start + i) for i in range(n)], _straight(), title, progress)
    return p, lam, a, records


def poisson_check(n: int, seed_start: int = 0, progress: bool = False, **params: float) -> Check:
    p, lam, a, records = _fly_field("boolean_field", POISSON, params, n, seed_start, "check: Poisson field", progress)
    for r in records:  # the straight law started on the goal bearing flies the x axis exactly: the formula's line
        assert np.all(r.xy[:, 1] == 0.0), "the straight flight left the line"
    # Distance flown to first contact (the step's end: within V dt of it); untouched: beyond the field.
    contact = np.array([r.xy[-1, 0] if r.outcome == "collision" else np.inf for r in records])
    grid = np.linspace(0.2, 1.0, 5) * p.field_m
    xs = np.linspace(0.0, p.field_m, 200)
    return Check(
        "poisson",
        "Straight flight through a Poisson field",
        "distance flown L (m)",
        "P(no collision over L)",
        tuple(_survival(contact, grid, lambda x: no_contact_probability(lam, a, x))),
        (xs, no_contact_probability(lam, a, xs)),
        f"Boolean field, lambda = {p.density_per_km2:g}/km^2, radii U({p.radius_min_m:g}, "
        f"{p.radius_max_m:g}) m + UAV {Uav().radius:g} m (A = {a:g} m), {n} maps; curve exp(-2 lambda A L); "
        "95 % Wilson intervals",
    )


# ------------------------------------------------------------------------------------------------- kinetic rate

KINETIC = {
    "window_s": 15.0,
    "speed": 10.0,
    "density_per_km2": 150.0,
    "radius_min_m": 2.0,
    "radius_max_m": 8.0,
    "mover_speed_mps": 5.0,
}


def kinetic_check(n: int, seed_start: int = 0, progress: bool = False, **params: float) -> Check:
    p, lam, a, records = _fly_field("moving_field", KINETIC, params, n, seed_start, "check: moving cylinders", progress)
    rate = kinetic_rate(lam, a, p.speed, p.mover_speed_mps)
    contact = np.array([r.time[-1] if r.outcome == "collision" else np.inf for r in records])
    grid = np.linspace(0.2, 1.0, 5) * p.window_s
    xs = np.linspace(0.0, p.window_s, 200)
    return Check(
        "kinetic",
        "Straight flight among moving cylinders of random heading",
        "time flown t (s)",
        "P(no collision over t)",
        tuple(_survival(contact, grid, lambda t: np.exp(-rate * t))),
        (xs, np.exp(-rate * xs)),
        f"lambda = {p.density_per_km2:g}/km^2, A = {a:g} m, V = {p.speed:g} m/s, "
        f"U = {p.mover_speed_mps:g} m/s "
        f"in uniform directions, {n} maps; curve exp(-2 lambda A E|V-U| t), rate {rate:.4g}/s; 95 % Wilson "
        "intervals",
    )


# ------------------------------------------------------------------------------------------------- last-moment turn


def last_moment_case(rng: np.random.Generator, speed: float = 3.0) -> tuple[Scenario, Any, float, float]:
    """(scenario, (law, params), combined radius A, turn radius R_t): a cylinder dead ahead and a tau_saccade whose
    trigger distance lands within +-8 m of the predicted critical distance."""
    law = LAWS["tau_saccade"]
    radius = float(rng.uniform(5.0, 20.0))
    rate = float(rng.uniform(0.2, 1.0))
    a, r_turn = radius + Uav().radius, speed / rate
    p = law.Params(ahead_deg=90.0, saccade_rate=rate)
    critical = last_moment_distance(a, r_turn) + speed / p.b
    target = critical + float(rng.uniform(-8.0, 8.0))
    theta = 2.0 * math.asin(radius / target)
    params = replace(p, tau_c=float(target / speed * optical_tau_ratio(theta)))
    at = target + 60.0
    scenario = Scenario(
        name="last_moment",
        goal=Goal(position=(at + 400.0, 0.0), radius=5.0),
        uav=Uav(speed=speed),
        obstacles=(Obstacle(position=(at, 1e-3), radius=radius, name="ahead"),),
        sim=Sim(time_limit_s=(at + 2 * a) / speed),
    )
    return scenario, (law, params), a, r_turn


def saccade_outcome(record, a: float, r_turn: float, b: float) -> tuple[float, bool] | None:
    """(predicted margin m, cleared) of one episode: the distance when the saccade starts, less V/b and
    sqrt(A^2 + 2 R_t A); cleared unless it hit the cylinder before the saccade ended. None: no saccade."""
    on = np.flatnonzero(record.obstacle_terms[:, 0] != 0.0)
    if not len(on):
        return None
    start = int(on[0])
    stops = np.flatnonzero(record.obstacle_terms[start:, 0] == 0.0)
    end = start + int(stops[0]) if len(stops) else len(record.time)
    hit = record.outcome == "collision" and len(record.time) - 1 <= end
    speed = record.scenario.uav.speed
    margin = float(record.true_distance[start, 0]) - speed / b - last_moment_distance(a, r_turn)
    return margin, not hit


def last_moment_check(n: int, seed_start: int = 0, progress: bool = False) -> Check:
    rng = np.random.default_rng(np.random.SeedSequence(seed_start, spawn_key=(0x1A57,)))
    cases = [last_moment_case(rng) for _ in range(n)]
    records = fly([c[0] for c in cases], [c[1] for c in cases], "check: last-moment turn", progress)
    outcomes = [saccade_outcome(r, a, rt, law[1].b) for r, (_, law, a, rt) in zip(records, cases)]
    margins = np.array([o[0] for o in outcomes if o is not None])
    cleared = np.array([o[1] for o in outcomes if o is not None])
    edges = np.array([-8.0, -4.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 4.0, 8.0])
    points = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (margins >= lo) & (margins < hi)
        if sel.any():
            x = 0.5 * (lo + hi)
            points.append(
                Point(x, wilson(int(cleared[sel].sum()), int(sel.sum())), 1.0 if x > 0 else 0.0, int(sel.sum()))
            )
    xs = np.linspace(edges[0], edges[-1], 401)
    return Check(
        "last_moment",
        "The last-moment turn (tau_saccade, a cylinder dead ahead)",
        "d - V/b - sqrt(A^2 + 2 R_t A) when the saccade starts (m)",
        "fraction that clears the cylinder",
        tuple(points),
        (xs, (xs > 0).astype(float)),
        f"{len(margins)} episodes, r in U(5, 20) m, R_t = V / w_s with w_s in U(0.2, 1) rad/s, V = 3 m/s, "
        "delay 1/b (the saccade's turn-rate servo); the formula: clears iff the margin >= 0; 95 % Wilson "
        "intervals per margin bin",
    )


# ------------------------------------------------------------------------------------------------- optical identity

OPTICAL_BINS = np.geomspace(0.01, 0.6, 9)  # width bin edges (rad)


def optical_scenario(
    seed: int, estimator: str, noise_deg: float, speed: float = 3.0, start_m: float = 1000.0
) -> Scenario:
    """A straight approach past a cylinder (r = 10 m, 20-40 m to the side of the line) from start_m away, flown
    until abreast of it."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x0471,)))
    side = float(rng.uniform(20.0, 40.0))
    return Scenario(
        name=f"optical_{estimator}",
        goal=Goal(position=(start_m + 400.0, 0.0), radius=5.0),
        uav=Uav(speed=speed),
        obstacles=(Obstacle(position=(start_m, side), radius=10.0, name="c"),),
        sensor=SensorSpec(estimator=estimator, width_noise_deg=noise_deg, estimator_window_s=2.0),
        sim=Sim(time_limit_s=start_m / speed),
        seed=seed,
    )


def optical_ratios(record) -> tuple[np.ndarray, np.ndarray]:
    """(measured width, (theta / theta_dot) / (d / -d_dot)) on the rows where the estimate expands."""
    rel = record.obstacle_xy[:, 0, :] - record.xy  # UAV -> centre
    d = np.hypot(rel[:, 0], rel[:, 1])
    heading = record.heading
    closing = (rel[:, 0] * np.cos(heading) + rel[:, 1] * np.sin(heading)) * record.scenario.uav.speed / d
    ok = record.visible[:, 0] & (record.width_rate[:, 0] > 0) & (closing > 0)
    ok[:5] = False  # estimators warming up
    tau = record.width[ok, 0] / record.width_rate[ok, 0]
    return record.width[ok, 0], tau / (d[ok] / closing[ok])


def optical_check(
    n: int,
    seed_start: int = 0,
    progress: bool = False,
    noise_deg: float = 0.0,
    estimators: Sequence[str] = ("finite_difference", "least_squares", "kalman"),
    speed: float = 3.0,
    start_m: float = 1000.0,
) -> list[Check]:
    """One Check per estimator: per width bin, the mean over seeds of the mean ratio, with a 95 % t interval. The
    seeds vary the geometry (how far abreast the cylinder passes); `noise_deg` adds width noise (the finite
    difference then drowns at small widths, where theta_dot is tiny: the estimators' business, not the identity's)."""
    out = []
    centres = np.sqrt(OPTICAL_BINS[:-1] * OPTICAL_BINS[1:])
    for estimator in estimators:
        records = fly(
            [optical_scenario(seed_start + i, estimator, noise_deg, speed, start_m) for i in range(n)],
            _straight(),
            f"check: optical identity ({estimator})",
            progress,
        )
        per_seed = np.full((n, len(centres)), np.nan)
        for i, r in enumerate(records):
            width, ratio = optical_ratios(r)
            which = np.digitize(width, OPTICAL_BINS) - 1
            for j in range(len(centres)):
                if (which == j).any():
                    per_seed[i, j] = ratio[which == j].mean()
        points = []
        for j, c in enumerate(centres):
            col = per_seed[:, j][np.isfinite(per_seed[:, j])]
            if len(col) >= 2:
                iv = paired_t(col - optical_tau_ratio(c))  # the mean deviation from the formula at the centre
                expected = float(optical_tau_ratio(c))
                points.append(
                    Point(
                        float(c),
                        Interval(iv.estimate + expected, iv.low + expected, iv.high + expected),
                        expected,
                        len(col),
                    )
                )
        xs = np.geomspace(OPTICAL_BINS[0], OPTICAL_BINS[-1], 200)
        out.append(
            Check(
                "optical",
                "The optical identity theta/theta_dot -> d/(-d_dot)",
                "angular width theta (rad)",
                "(theta/theta_dot) / (d/(-d_dot))",
                tuple(points),
                (xs, optical_tau_ratio(xs)),
                f"straight approach at {speed:g} m/s past an r = 10 m cylinder, width noise "
                f"{noise_deg:g} deg, "
                f"{n} seeds per estimator; curve (theta/2) cot(theta/2); 95 % t intervals over seeds",
                series=estimator,
            )
        )
    return out


def run_all(sizes: dict[str, int] | None = None, progress: bool = False) -> list[Check]:
    sizes = {**REPORT_EPISODES, **(sizes or {})}
    return [
        poisson_check(sizes["poisson"], progress=progress),
        kinetic_check(sizes["kinetic"], progress=progress),
        last_moment_check(sizes["last_moment"], progress=progress),
        *optical_check(sizes["optical"], progress=progress),
    ]
