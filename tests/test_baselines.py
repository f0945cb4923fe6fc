"""The five baseline laws, each held to its defining property; the privileged interface; the law's wall time.

straight ignores every obstacle; tau_saccade turns exactly when tau = theta/theta_dot crosses tau_c, toward the
side with more free angle; collision_cone never picks a blocked heading while a free one exists (and picks the free
one nearest the goal); follow_gap flies the widest gap's centre blended with the goal; oracle_vo's heading keeps
its velocity-obstacle clearance (checked on the true arc, finely sampled) and nothing nearer the goal does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import collision_cone, follow_gap, oracle_vo, straight, tau_saccade
from controllers.heading import cones
from controllers.registry import LAWS
from tasks.generators import generate
from tests.test_laws import make_obs, realistic_obs
from uav_mj.batch import run_batch
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.kernel import Steering
from uav_mj.outputs.metrics import evaluate
from uav_mj.truth import Truth

PI = math.pi


def wrap(a):
    return (np.asarray(a) + PI) % (2 * PI) - PI


# ------------------------------------------------------------------------------------------------- straight


@settings(max_examples=60, deadline=None)
@given(obs=realistic_obs())
def test_straight_is_the_paper_law_without_its_obstacle_term(obs):
    """Goal term and damping only: the potential field with k_o = 0, bit for bit, whatever the obstacles do."""
    t = straight.terms(straight.Params(), obs)
    assert np.all(t.obstacles == 0.0)
    blind = LAWS["expansion_rate"].terms(LAWS["expansion_rate"].Params(k_o=0.0), obs)
    assert float(t.total) == float(blind.total) and float(t.goal) == float(blind.goal)
    hidden = straight.terms(straight.Params(), obs._replace(obstacle_visible=np.zeros_like(obs.obstacle_visible)))
    assert float(t.total) == float(hidden.total)


# ------------------------------------------------------------------------------------------------- tau_saccade


def ahead(width_rate, bearing=0.05, width=0.2, turn_rate=0.0, **kw):
    return make_obs(
        heading=0.0,
        goal_bearing=0.0,
        turn_rate=turn_rate,
        visible=(1.0,),
        bearing=(bearing,),
        width=(width,),
        width_rate=(width_rate,),
        assumed_radius=(10.0,),
        **kw,
    )


def straddling_rates(width: float, tau_c: float) -> tuple[float, float]:
    """Adjacent floats r_lo < r_hi with width / r_lo >= tau_c > width / r_hi: tau crosses tau_c between them."""
    r = width / tau_c
    while width / r < tau_c:
        r = np.nextafter(r, 0.0)
    while width / np.nextafter(r, np.inf) >= tau_c:
        r = np.nextafter(r, np.inf)
    return float(r), float(np.nextafter(r, np.inf))


@pytest.mark.parametrize("tau_c", [3.0, 20.0, 57.3])
def test_tau_saccade_turns_exactly_when_tau_crosses_tau_c(tau_c):
    p = tau_saccade.Params(tau_c=tau_c)
    lo, hi = straddling_rates(0.2, tau_c)
    before, after = tau_saccade.terms(p, ahead(lo)), tau_saccade.terms(p, ahead(hi))
    goal_only = straight.terms(straight.Params(), ahead(lo))
    assert float(before.total) == float(goal_only.total) and np.all(before.obstacles == 0.0)
    # One ulp later: a saccade at w_s, away from the obstacle (it sits left of the heading: turn right).
    assert float(after.goal) == 0.0
    assert float(after.total) == pytest.approx(-p.b * p.saccade_rate, rel=1e-12)


def test_tau_saccade_turns_toward_the_side_with_more_free_angle():
    p = tau_saccade.Params()
    rate = 0.2 / 5.0  # tau = 5 s < tau_c
    assert float(tau_saccade.terms(p, ahead(rate, bearing=0.05)).total) < 0  # obstacle left of the heading: right
    assert float(tau_saccade.terms(p, ahead(rate, bearing=-0.05)).total) > 0  # and the mirror image: left
    # The same obstacle, with a wide one filling the right quadrant: the left has more free angle.
    crowded = make_obs(
        visible=(1.0, 1.0), bearing=(0.05, -0.6), width=(0.2, 0.6), width_rate=(rate, 0.0), assumed_radius=(10.0, 10.0)
    )
    assert float(tau_saccade.terms(p, crowded).total) > 0
    # A saccade under way goes on while the obstacle stays ahead, however large tau has grown.
    going = ahead(1e-6, bearing=-0.3, turn_rate=-0.9)
    assert float(tau_saccade.terms(p, going).total) == pytest.approx(p.b * (-p.saccade_rate + 0.9))


def test_tau_saccade_starts_on_the_step_tau_drops_below_tau_c_in_flight():
    """Closed loop (head_on, the geometric camera): the first saccade command is on the first row whose measured
    theta / theta_dot is below tau_c; every row before it is the straight law's command."""
    p = tau_saccade.Params()
    scenario = generate("head_on", {}, 3)
    record = run_batch([scenario], (LAWS["tau_saccade"], p))[0]
    tau = np.where(
        record.width_rate[:, 0] > 0,
        record.width[:, 0] / np.where(record.width_rate[:, 0] > 0, record.width_rate[:, 0], 1.0),
        np.inf,
    )
    first = int(np.flatnonzero(record.obstacle_terms[:, 0] != 0.0)[0])
    assert first == int(np.flatnonzero(tau < p.tau_c)[0]) and first > 10
    assert np.all(np.isfinite(record.goal_term[:first])) and record.goal_term[first] == 0.0


# ------------------------------------------------------------------------------------------------- collision_cone


def blocked(p, obs, heading: np.ndarray) -> np.ndarray:
    """Whether each heading (K,) lies strictly inside some active cone, computed here from the definition."""
    half, active, _ = cones(p, obs)
    inside = np.abs(wrap(heading[:, None] - obs.obstacle_bearing[None, :])) < half[None, :] - 1e-9
    return (inside & active[None, :]).any(axis=1)


@settings(max_examples=150, deadline=None)
@given(obs=realistic_obs(max_slots=5), margin=st.floats(0.0, 10.0))
def test_collision_cone_never_picks_a_blocked_heading_while_a_free_one_exists(obs, margin):
    p = collision_cone.Params(margin_m=margin, horizon_m=1e6)
    x, _, found = collision_cone.choose(p, obs)
    grid = np.linspace(-PI, PI, 7201)[:-1]
    free = ~blocked(p, obs, grid)
    if free.any():
        assert found
        nearest = np.abs(wrap(grid[free] - obs.goal_bearing)).min()
        assert abs(float(x)) <= nearest + 1e-9  # no free heading nearer the goal
    if found:
        assert not blocked(p, obs, np.array([float(obs.goal_bearing) + float(x)]))[0]


def test_collision_cone_with_the_goal_free_is_straight():
    obs = make_obs(
        goal_bearing=0.3,
        heading=-0.2,
        turn_rate=0.1,
        visible=(1.0,),
        bearing=(2.0,),
        width=(0.3,),
        width_rate=(0.01,),
        assumed_radius=(10.0,),
    )
    p = collision_cone.Params()
    a, b = collision_cone.terms(p, obs), straight.terms(straight.Params(k_g=p.k_g), obs)
    assert float(a.total) == float(b.total) and np.all(a.obstacles == 0.0)
    # Blocked dead ahead: it flies the nearer edge of the grown cone (the obstacle slightly right: the left edge).
    x, slot, found = collision_cone.choose(
        p, make_obs(visible=(1.0,), bearing=(-0.05,), width=(0.4,), width_rate=(0.0,), assumed_radius=(20.0,))
    )
    d = 20.0 / math.sin(0.2)
    assert found and int(slot) == 0 and float(x) == pytest.approx(-0.05 + 0.2 + math.asin(10.0 / d), abs=1e-12)


# ------------------------------------------------------------------------------------------------- follow_gap


def widest_gap_centre(p, obs, samples: int = 36001) -> float:
    """The centre of the longest run of free directions within the field of view, by brute force."""
    edge = math.radians(p.fov_deg) / 2
    rel = np.linspace(-edge, edge, samples)
    half, active, _ = cones(p, obs)
    off = wrap(obs.obstacle_bearing - obs.heading)
    inside = (np.abs(wrap(rel[:, None] - off[None, :])) < half[None, :]) & active[None, :]
    free = ~inside.any(axis=1)
    best, run, start, best_span = -1, 0, 0, (0, 0)
    for i, f in enumerate(np.append(free, False)):
        if f:
            run += 1
            if run == 1:
                start = i
        else:
            if run > best:
                best, best_span = run, (start, i - 1)
            run = 0
    return 0.5 * (rel[best_span[0]] + rel[best_span[1]])


def test_follow_gap_flies_the_widest_gap_centre_blended_with_the_goal():
    rng = np.random.default_rng(14)
    checked = 0
    for _ in range(60):
        n = int(rng.integers(1, 5))
        obs = make_obs(
            heading=float(rng.uniform(-PI, PI)),
            goal_distance=500.0,
            visible=(1.0,) * n,
            bearing=tuple(rng.uniform(-PI, PI, n)),
            width=tuple(rng.uniform(0.05, 0.6, n)),
            width_rate=(0.0,) * n,
            assumed_radius=tuple(rng.uniform(5.0, 20.0, n)),
        )
        obs = obs._replace(goal_bearing=obs.heading + float(rng.uniform(-1.0, 1.0)))
        gap_only = follow_gap.Params(alpha_m=1e12, horizon_m=1e6)
        phi, slot = follow_gap.choose(gap_only, obs)
        if int(slot) < 0:
            continue  # nothing in view: the goal alone
        assert float(phi) == pytest.approx(widest_gap_centre(gap_only, obs), abs=2e-4)
        checked += 1
    assert checked > 30
    # The blend (Sezer & Gokasan eq. 6) by hand: one obstacle dead ahead, the goal 0.4 rad left.
    p = follow_gap.Params()
    obs = make_obs(
        goal_bearing=0.4, visible=(1.0,), bearing=(0.0,), width=(0.4,), width_rate=(0.0,), assumed_radius=(20.0,)
    )
    d_hat = 20.0 / math.sin(0.2)
    half = 0.2 + math.asin(10.0 / d_hat)
    phi_gap = 0.5 * (half + PI / 2)  # the left gap [half, 90 deg] (nearer the goal)
    w = p.alpha_m / (d_hat - 20.0)
    phi, slot = follow_gap.choose(p, obs)
    assert int(slot) == 0 and float(phi) == pytest.approx((w * phi_gap + 0.4) / (w + 1.0), rel=1e-12)
    assert float(follow_gap.choose(follow_gap.Params(alpha_m=0.0), obs)[0]) == pytest.approx(0.4, abs=1e-15)


# ------------------------------------------------------------------------------------------------- oracle_vo


def random_truth(rng: np.random.Generator, n: int, speed: float = 3.0) -> tuple:
    heading = float(rng.uniform(-PI, PI))
    rel = rng.uniform(-60.0, 60.0, (n, 2))
    radius = rng.uniform(3.0, 12.0, n)
    keep = np.hypot(*rel.T) > radius + 8.0  # nothing overlapping the vehicle already
    rel, radius = rel[keep], radius[keep]
    n = len(radius)
    velocity = rng.uniform(-1.5, 1.5, (n, 2)) * (rng.random((n, 1)) < 0.5)
    truth = Truth(
        distance=np.hypot(*rel.T),
        relative=rel,
        radius=radius,
        obstacle_velocity=velocity,
        velocity=speed * np.array([math.cos(heading), math.sin(heading)]),
        turn_rate_limit=np.array(np.inf),
    )
    obs = make_obs(
        heading=heading,
        goal_bearing=float(rng.uniform(-PI, PI)),
        goal_distance=300.0,
        visible=(1.0,) * max(n, 1),
        bearing=tuple(np.arctan2(rel[:, 1], rel[:, 0])) or (0.0,),
        width=tuple(2 * np.arcsin(radius / np.hypot(*rel.T))) or (0.0,),
        width_rate=(0.0,) * max(n, 1),
        assumed_radius=tuple(radius) or (0.0,),
    )
    return obs, truth


def flown_clearance(p, obs, truth, heading: float, samples: int = 4000) -> float:
    """The clearance of turning to `heading` on the true arc at the assumed rate, then straight, to the horizon."""
    psi, v = float(obs.heading), float(np.hypot(*truth.velocity))
    rate = min(p.turn_rate, float(truth.turn_rate_limit))
    turn = float(wrap(heading - psi))
    t = np.linspace(0.0, p.horizon_s, samples)
    t1 = min(abs(turn) / rate, p.horizon_s)
    on_arc = np.minimum(t, t1)
    angle = psi + np.sign(turn) * rate * on_arc
    if turn != 0.0:
        arc = (v / rate) * np.sign(turn) * np.stack([np.sin(angle) - math.sin(psi), math.cos(psi) - np.cos(angle)], 1)
    else:
        arc = v * on_arc[:, None] * np.array([math.cos(psi), math.sin(psi)])
    path = arc + v * (t - on_arc)[:, None] * np.array([math.cos(angle[-1]), math.sin(angle[-1])])
    centres = truth.relative[None] + truth.obstacle_velocity[None] * t[:, None, None]
    gap = np.hypot(*(path[:, None, :] - centres).transpose(2, 0, 1)) - (truth.radius + 5.0 + p.margin_m)
    return float(gap.min()) if gap.size else math.inf


def test_oracle_vo_keeps_its_clearance_and_nothing_nearer_the_goal_does():
    rng = np.random.default_rng(2014)
    p = oracle_vo.Params()
    detours = 0
    for _ in range(40):
        obs, truth = random_truth(rng, int(rng.integers(1, 6)))
        x, _, safe = oracle_vo.choose(p, obs, truth)
        offsets, clear, _ = oracle_vo.clearances(p, obs, truth)
        if safe:
            assert flown_clearance(p, obs, truth, float(obs.goal_bearing) + float(x)) >= -1e-6
            nearer = np.abs(offsets) < abs(float(x)) - 1e-12
            assert np.all(clear[nearer].min(axis=-1) < 0.0)  # every heading nearer the goal is unsafe
            detours += float(x) != 0.0
    assert detours >= 5


def test_oracle_vo_is_privileged_everywhere():
    law = LAWS["oracle_vo"]
    assert law.privileged and law.label == "oracle_vo (privileged)"
    assert [n for n, law_ in LAWS.items() if law_.privileged] == ["oracle_vo"]
    policy = law.policy(law.Params())
    assert policy.privileged
    with pytest.raises(ValueError, match="privileged"):
        Steering([policy])(make_obs())


def test_oracle_vo_flies_clear_of_movers_that_straight_flight_hits():
    """Closed loop on both fronts: every mover on a collision course and the head-on cylinder are passed with the
    clearance kept (straight flight hits them all), and the Task's privileged lane equals the batch's bit for bit."""
    scenarios = [generate(kind, {}, seed) for kind in ("head_on", "moving_cylinders") for seed in range(2)]
    law = LAWS["oracle_vo"]
    records = run_batch(scenarios, (law, law.Params()))
    blind = run_batch(scenarios, (LAWS["straight"], LAWS["straight"].Params()))
    for r, b in zip(records, blind):
        assert r.outcome == "reached_goal" and b.outcome == "collision"
        assert min(o.min_clearance_m for o in evaluate(r).obstacles) >= r.scenario.uav.radius + 1.0
    single = run_episode(make_environment(scenarios[3], law.policy(law.Params())))
    for name in ("xy", "commanded", "goal_term", "obstacle_terms"):
        assert np.array_equal(getattr(single, name), getattr(records[3], name), equal_nan=True), name


# ------------------------------------------------------------------------------------------------- wall time


def test_the_law_wall_time_is_measured_per_episode_and_agents_are_untimed():
    scenario = generate(
        "head_on", {"length_m": 60.0, "speed": 6.0, "at_min": 0.5, "at_max": 0.6, "radius_max_m": 10.0}, 0
    )
    law = LAWS["collision_cone"]
    batched = run_batch([scenario] * 2, [(law, law.Params()), (LAWS["straight"], LAWS["straight"].Params())])
    single = run_episode(make_environment(scenario, law.policy(law.Params())))
    for r in (*batched, single):
        assert math.isfinite(r.law_wall_s) and r.law_wall_s > 0.0
    agent = run_episode(make_environment(scenario), agent=lambda obs: 0.0)
    assert math.isnan(agent.law_wall_s)
