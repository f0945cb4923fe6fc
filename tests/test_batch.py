"""Oracle: batched lockstep evaluation (uav_mj.batch.run_batch) against the single-episode path (run_episode).

Random scenarios from a seeded generator — obstacle fields of 0-4 cylinders (true and assumed radii, standing or
moving), start, goal, heading, speed, sensor range, spare observation slots, actuator limit, timestep and control
period, time limit, and every disturbance (mean wind, shear, gusts, Dryden turbulence, actuator lag, delay and bank
limit, sensor noise, bias, latency, dropout and size-prior error, sensor rates, all three estimators; and a third of
them fixed wings, with random roll time constants, bank and roll-rate limits and either camera reading) — under
random laws and parameters, all flown in one `run_batch` call (so heterogeneous lanes in one batch, groups of
different dynamics, and episodes that end at different steps are all exercised) and one by one through the
dm_control environment. Every field of every record must be bit-identical, outcome and error message included. A
rendered case flies rendered and geometric lanes in one batch, another rendered fixed wings, naive and compensated.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np
import pytest

from controllers.registry import LAWS
from uav_mj.batch import run_batch
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.errors import ValidationError
from uav_mj.observation import SteeringTerms
from uav_mj.outputs.record import BLOCK_STEPS, EpisodeRecord
from uav_mj.scenario import ESTIMATORS, Actuator, Goal, Gust, Obstacle, Scenario, SensorSpec, Sim, Uav, Wind

SEED = 20261213
CASES = 32
# law_wall_s is a measured wall time (different on every run): it is no part of the bit-identity contract.
RECORD_FIELDS = [f.name for f in fields(EpisodeRecord) if f.name not in ("scenario", "law_wall_s")]


def random_scenario(rng: np.random.Generator, index: int) -> Scenario:
    """One valid scenario: obstacles scattered around the start-goal line, so that they matter."""
    motion = np.random.default_rng([index, 0x30E])  # its own stream: the other draws stay as they were
    while True:
        start = tuple(rng.uniform(-50.0, 50.0, 2))
        bearing = rng.uniform(-math.pi, math.pi)
        length = rng.uniform(60.0, 250.0)
        goal = (start[0] + length * math.cos(bearing), start[1] + length * math.sin(bearing))
        speed = float(rng.choice([0.9, rng.uniform(2.0, 20.0)]))
        timestep = float(rng.choice([0.01, 0.005]))
        period = timestep * int(rng.choice([1, 5, 10]))
        obstacles = []
        moving = motion.random() < 0.4  # some scenarios have moving cylinders (and some standing ones)
        for _ in range(int(rng.integers(0, 5))):
            along, across = rng.uniform(0.2, 0.9) * length, rng.normal(0.0, 15.0)
            radius = float(rng.uniform(3.0, 25.0))
            position = (
                start[0] + along * math.cos(bearing) - across * math.sin(bearing),
                start[1] + along * math.sin(bearing) + across * math.cos(bearing),
            )
            prior = None if rng.random() < 0.5 else float(radius * rng.uniform(0.25, 2.0))
            velocity = (
                tuple(map(float, motion.normal(0.0, 0.5 * speed, 2)))
                if moving and motion.random() < 0.8
                else (0.0, 0.0)
            )
            obstacles.append(Obstacle(position=position, radius=radius, estimated_radius=prior, velocity=velocity))
        try:
            return Scenario(
                name=f"random_{index}",
                goal=Goal(position=goal, radius=float(rng.uniform(0.5, 5.0))),
                uav=Uav(
                    start=start,
                    heading_deg=float(rng.uniform(-180.0, 180.0))
                    if rng.random() < 0.3
                    else math.degrees(bearing) + float(rng.normal(0.0, 10.0)),
                    speed=speed,
                    radius=float(rng.uniform(1.0, 6.0)),
                    safety_radius=15.0,
                ),
                obstacles=tuple(obstacles),
                sensor=SensorSpec(
                    range=float(rng.choice([1500.0, rng.uniform(20.0, 200.0)])),
                    slots=None if rng.random() < 0.6 else max(1, len(obstacles)) + int(rng.integers(0, 3)),
                ),
                actuator=Actuator(max_yaw_accel=float(rng.choice([10.0, rng.uniform(0.2, 3.0)]))),
                sim=Sim(
                    timestep_s=timestep,
                    control_period_s=period,
                    time_limit_s=float(min(1.5 * length / speed, rng.uniform(5.0, 30.0))),
                ),
            )
        except ValidationError:
            continue  # an obstacle on the start or the goal: draw again


def disturbed(scenario: Scenario, index: int) -> Scenario:
    """The scenario with random disturbances and camera settings, from its own stream (a third stay clean)."""
    d = np.random.default_rng([index, 0xD157])
    if d.random() < 0.3:
        return scenario
    speed, dt, period = scenario.uav.speed, scenario.sim.timestep_s, scenario.sim.control_period_s
    on = lambda p: d.random() < p  # noqa: E731
    turbulence = str(d.choice(["none", "light", "custom"]))
    wind = Wind(
        mean=tuple(map(float, d.normal(0.0, 0.2 * speed, 2))) if on(0.6) else (0.0, 0.0),
        turbulence=turbulence,
        sigma_mps=tuple(map(float, d.uniform(0.05, 0.3, 2) * speed)) if turbulence == "custom" else None,
        length_m=tuple(map(float, d.uniform(20.0, 300.0, 2))) if turbulence == "custom" else None,
        shear_per_s=(tuple(map(float, d.normal(0.0, 1e-3, 2))), tuple(map(float, d.normal(0.0, 1e-3, 2))))
        if on(0.3)
        else None,
        gusts=tuple(
            Gust(
                start_s=float(d.uniform(0.0, 8.0)),
                duration_s=float(d.uniform(0.5, 5.0)),
                amplitude=tuple(map(float, d.normal(0.0, 0.3 * speed, 2))),
                shape=str(d.choice(["one_minus_cos", "step", "ramp"])),
            )
            for _ in range(int(d.integers(0, 3)))
        ),
    )
    actuator = replace(
        scenario.actuator,
        lag_s=float(d.uniform(0.05, 0.5)) if on(0.4) else 0.0,
        delay_s=dt * int(d.integers(1, 8)) if on(0.3) else 0.0,
        max_bank_deg=float(d.uniform(2.0, 45.0)) if on(0.4) else None,
    )
    sensor = replace(
        scenario.sensor,
        bearing_noise_deg=float(d.uniform(0.0, 2.0)) if on(0.4) else 0.0,
        bearing_bias_deg=float(d.normal(0.0, 1.0)) if on(0.2) else 0.0,
        width_noise_deg=float(d.uniform(0.0, 0.2)) if on(0.4) else 0.0,
        width_bias_deg=float(d.normal(0.0, 0.1)) if on(0.2) else 0.0,
        latency_s=period * int(d.integers(1, 4)) if on(0.3) else 0.0,
        dropout_prob=float(d.uniform(0.0, 0.3)) if on(0.3) else 0.0,
        size_prior_error_rel=float(d.uniform(-0.5, 0.5)) if on(0.2) else 0.0,
        rate_hz=1.0 / (period * int(d.integers(1, 5))) if on(0.4) else None,
        estimator=str(d.choice(ESTIMATORS)) if on(0.5) else None,
        estimator_window_s=float(d.uniform(0.5, 5.0)),
    )
    return replace(scenario, wind=wind, actuator=actuator, sensor=sensor, seed=int(d.integers(0, 2**31)))


def vehicle(scenario: Scenario, index: int) -> Scenario:
    """A third of the cases fly a fixed wing (from their own stream, so the other draws stay as they were): random
    roll time constant (0 too), bank and roll-rate limits, roll compensation on or off. The fixed wing has no yaw
    lag and no turn-rate clamp of its own (its bank is the state those stood for)."""
    v = np.random.default_rng([index, 0xF1C])
    if v.random() >= 0.35:
        return scenario
    uav = replace(
        scenario.uav,
        model="fixed_wing",
        roll_time_constant_s=float(v.choice([0.0, v.uniform(0.05, 2.0)])),
        max_bank_deg=float(v.uniform(10.0, 60.0)) if v.random() < 0.8 else None,
        max_roll_rate_deg_s=float(v.uniform(10.0, 200.0)) if v.random() < 0.7 else None,
    )
    return replace(
        scenario,
        uav=uav,
        actuator=replace(scenario.actuator, lag_s=0.0, max_bank_deg=None),
        sensor=replace(scenario.sensor, roll_compensation=bool(v.random() < 0.5)),
    )


def random_law(rng: np.random.Generator, i: int):
    """Case i's law: every registered law in turn (the privileged oracle too), with random parameters."""
    law = LAWS[sorted(LAWS)[i % len(LAWS)]]
    kwargs = {"b": float(rng.uniform(1.0, 8.0)), "k_g": float(rng.uniform(1.0, 5.0))}
    if law.name in ("expansion_rate", "angular_width", "distance"):
        kwargs.update(k_o=float(rng.uniform(2.0, 30.0)), c3=float(rng.uniform(1.0, 5.0)))
    if law.name == "expansion_rate":
        kwargs.update(k_e=float(rng.uniform(50.0, 2000.0)), clip_negative_rate=bool(rng.random() < 0.5))
    elif law.name == "angular_width":
        kwargs.update(
            c5_variant=str(rng.choice(["asin", "arctan"])),
            min_radius=None if rng.random() < 0.5 else float(rng.uniform(2.0, 20.0)),
        )
    elif law.name == "distance":
        kwargs.update(c4=float(rng.uniform(0.005, 0.1)))
    elif law.name == "tau_saccade":
        kwargs.update(
            tau_c=float(rng.uniform(5.0, 30.0)),
            ahead_deg=float(rng.uniform(5.0, 60.0)),
            saccade_rate=float(rng.uniform(0.3, 2.0)),
        )
    elif law.name in ("collision_cone", "follow_gap"):
        kwargs.update(margin_m=float(rng.uniform(0.0, 10.0)), horizon_m=float(rng.uniform(30.0, 500.0)))
        if law.name == "follow_gap":
            kwargs.update(alpha_m=float(rng.uniform(5.0, 100.0)), fov_deg=float(rng.uniform(90.0, 360.0)))
    elif law.name == "oracle_vo":
        kwargs.update(
            horizon_s=float(rng.uniform(5.0, 30.0)),
            turn_rate=float(rng.uniform(0.2, 1.5)),
            headings=float(rng.integers(4, 24)),
            margin_m=float(rng.uniform(0.0, 5.0)),
        )
    return law, law.Params(**kwargs)


def assert_records_identical(batched: EpisodeRecord, single: EpisodeRecord) -> None:
    assert batched.scenario == single.scenario
    for name in RECORD_FIELDS:
        got, want = getattr(batched, name), getattr(single, name)
        if isinstance(want, np.ndarray):
            assert got.shape == want.shape and got.dtype == want.dtype, (name, got.shape, want.shape)
            assert np.array_equal(got, want, equal_nan=True), (
                name,
                float(np.nanmax(np.abs(got.astype(float) - want.astype(float)))),
            )
        else:
            assert got == want, (name, got, want)


@pytest.fixture(scope="module")
def random_cases():
    rng = np.random.default_rng(SEED)
    scenarios = [vehicle(disturbed(random_scenario(rng, i), i), i) for i in range(CASES)]
    policies = [random_law(rng, i) for i in range(CASES)]
    return scenarios, policies, run_batch(scenarios, policies)


def test_batch_matches_single_episodes_bit_for_bit(random_cases):
    scenarios, policies, batched = random_cases
    assert len(batched) == len(scenarios)
    for scenario, (law, params), record in zip(scenarios, policies, batched):
        single = run_episode(make_environment(scenario, law.policy(params)))
        assert_records_identical(record, single)


def test_the_random_cases_are_not_vacuous(random_cases):
    """The cases must end every way but physics_error (tested below) and at many different steps."""
    scenarios, policies, batched = random_cases
    outcomes = {r.outcome for r in batched}
    assert {"reached_goal", "collision", "timeout"} <= outcomes, outcomes
    assert len({len(r.time) for r in batched}) > CASES // 2
    assert max(len(r.time) for r in batched) > BLOCK_STEPS  # records spanning several buffer blocks
    assert len({(s.sim.timestep_s, s.sim.control_period_s, s.slots) for s in scenarios}) >= 4
    assert {law.name for law, _ in policies} == set(LAWS)
    assert any(r.visible.any() and (~r.visible).any() for r in batched)  # obstacles entering and leaving range
    assert sum(s.moving_obstacles for s in scenarios) >= 4  # moving cylinders (test_moving.py has hits on them)
    # every disturbance and camera setting, in lanes of the same batch groups as clean ones
    a, c, w = ([getattr(s, part) for s in scenarios] for part in ("actuator", "sensor", "wind"))
    assert sum(x.lag_s > 0 for x in a) >= 3 and sum(x.delay_s > 0 for x in a) >= 3
    assert sum(x.max_bank_deg is not None for x in a) >= 3
    assert {x.turbulence for x in w} == {"none", "light", "custom"}
    assert sum(bool(x.gusts) for x in w) >= 3 and sum(x.shear_per_s is not None for x in w) >= 3
    assert sum(x.latency_s > 0 for x in c) >= 3 and sum(x.dropout_prob > 0 for x in c) >= 3
    assert sum(x.bearing_noise_deg > 0 for x in c) >= 3 and sum(x.size_prior_error_rel != 0 for x in c) >= 2
    assert sum(x.rate_hz is not None for x in c) >= 3
    assert {x.effective_estimator for x in c} == set(ESTIMATORS)
    assert sum(not (s.wind.active or s.actuator.lag_s or s.sensor.latency_s) for s in scenarios) >= 5
    # fixed wings (a group of their own), banking, both camera readings, a roll without lag, delays and errors too
    fw = [(s, r) for s, r in zip(scenarios, batched) if s.uav.fixed_wing]
    assert len(fw) >= 6 and {s.sensor.roll_compensation for s, _ in fw} == {True, False}
    assert any(s.uav.roll_time_constant == 0.0 for s, _ in fw) and any(s.actuator.delay_s > 0 for s, _ in fw)
    assert sum(np.nanmax(np.abs(r.bank)) > math.radians(5.0) for _, r in fw) >= 3
    assert all(np.isnan(r.bank).all() for s, r in zip(scenarios, batched) if not s.uav.fixed_wing)


def nan_after(law, params, goal_distance_m: float):
    """A law that commands NaN once within `goal_distance_m` of the goal (per episode, batch-capable)."""

    def policy(obs):
        terms = law.terms(params, obs)
        bad = np.asarray(obs.goal_distance) < goal_distance_m
        return SteeringTerms(damping=np.where(bad, np.nan, terms.damping), goal=terms.goal, obstacles=terms.obstacles)

    return policy


def test_physics_errors_drop_out_with_the_single_path_record():
    """Some episodes of one batch command NaN mid-flight (MuJoCo's BADCTRL): each ends as physics_error, with
    dm_control's message, at the same step as run_episode; the others run on unaffected."""
    rng = np.random.default_rng(SEED + 1)
    scenarios = [random_scenario(rng, i) for i in range(8)]
    law = LAWS["expansion_rate"]
    policy = nan_after(law, law.Params(), goal_distance_m=40.0)
    batched = run_batch(scenarios, policy)
    singles = [run_episode(make_environment(s, policy)) for s in scenarios]
    assert any(r.outcome == "physics_error" for r in singles)
    assert any(r.outcome != "physics_error" for r in singles)
    for b, s in zip(batched, singles):
        assert_records_identical(b, s)
        if s.outcome == "physics_error":
            assert "BADCTRL" in b.error


def test_lanes_that_take_the_next_episode_give_the_same_records(random_cases, monkeypatch):
    """With fewer simulations than episodes, each lane flies one episode after another (a lane whose episode ends
    takes the next, mid-flight of the others): every record is still the one it has alone."""
    import uav_mj.batch

    scenarios, policies, batched = random_cases
    monkeypatch.setattr(uav_mj.batch, "MAX_LANES", 3)
    refilled = run_batch(scenarios, policies)
    for record, reference in zip(refilled, batched):
        assert_records_identical(record, reference)


def test_a_disturbance_that_only_later_episodes_have_joins_after_lanes_ended(monkeypatch):
    """Sensor errors and wind that the first episodes lack join with the later ones, after some lanes have ended
    (the running kernel gets neutral components for its running lanes only)."""
    import uav_mj.batch

    monkeypatch.setattr(uav_mj.batch, "MAX_LANES", 2)
    law = LAWS["expansion_rate"]
    base = Scenario(
        goal=Goal(position=(60.0, 0.0), radius=3.0),
        uav=Uav(speed=3.0),
        obstacles=(Obstacle(position=(30.0, 2.0), radius=5.0),),
        sensor=SensorSpec(slots=3),
    )
    short = replace(base, goal=Goal(position=(20.0, 0.0), radius=3.0), obstacles=())
    noisy = replace(base, sensor=replace(base.sensor, bearing_noise_deg=1.0), seed=5)
    windy = replace(base, wind=Wind(turbulence="custom", sigma_mps=(0.3, 0.3), length_m=(50.0, 50.0)), seed=6)
    scenarios = [short, base, noisy, windy, short, noisy]
    for record, s in zip(run_batch(scenarios, (law, law.Params())), scenarios):
        assert_records_identical(record, run_episode(make_environment(s, law.policy(law.Params()))))


def test_results_do_not_depend_on_threads_or_on_the_batch(random_cases):
    scenarios, policies, batched = random_cases
    pick = list(range(0, CASES, 5))
    alone = run_batch([scenarios[i] for i in pick], [policies[i] for i in pick], nthread=2)
    for i, record in zip(pick, alone):
        assert_records_identical(record, batched[i])


def test_one_policy_for_all_and_law_params_pairs_are_equivalent():
    rng = np.random.default_rng(SEED + 2)
    scenarios = [random_scenario(rng, i) for i in range(4)]
    law = LAWS["angular_width"]
    params = law.Params()
    by_pair = run_batch(scenarios, (law, params))
    by_policy = run_batch(scenarios, law.policy(params))
    for a, b in zip(by_pair, by_policy):
        assert_records_identical(a, b)


def test_bad_arguments_are_rejected():
    rng = np.random.default_rng(SEED + 3)
    scenarios = [random_scenario(rng, i) for i in range(2)]
    law = LAWS["distance"]
    with pytest.raises(ValueError, match="2 scenarios but 3 policies"):
        run_batch(scenarios, [(law, law.Params())] * 3)
    with pytest.raises(TypeError, match="policy must be"):
        run_batch(scenarios, ["not a policy", "either"])
    assert run_batch([], (law, law.Params())) == []


def test_rendered_and_geometric_lanes_share_a_batch():
    """The rendered camera in the batch: each rendered lane renders its own world, one lane at a time."""
    rng = np.random.default_rng(SEED + 4)
    scenarios = []
    for i in range(3):
        s = random_scenario(rng, 100 + i)
        s = replace(s, sim=replace(s.sim, time_limit_s=min(s.time_limit_s, 8.0)))
        if i < 2:
            s = replace(s, sensor=replace(s.sensor, mode="rendered", resolution=32, rate_hz=None))
        scenarios.append(s)
    policies = [random_law(rng, int(rng.integers(len(LAWS)))) for _ in scenarios]
    batched = run_batch(scenarios, policies)
    for scenario, (law, params), record in zip(scenarios, policies, batched):
        assert_records_identical(record, run_episode(make_environment(scenario, law.policy(params))))
    assert batched[0].camera.shape[0] >= 2 and batched[2].camera.shape[0] == 0  # panoramas of rendered lanes


def test_rendered_fixed_wing_lanes_share_a_batch():
    """The rolled cubemap in the batch: rendered fixed wings reading naively and with roll compensation, beside a
    geometric one, bit for bit as alone."""
    base = Scenario(
        goal=Goal(position=(200.0, 0.0)),
        uav=Uav(speed=15.0, model="fixed_wing"),
        obstacles=(Obstacle(position=(100.0, 12.0), radius=15.0),),
        sim=Sim(time_limit_s=5.0),
    )
    rendered = replace(base.sensor, mode="rendered", resolution=32, rate_hz=None)
    scenarios = [
        replace(base, sensor=replace(rendered, roll_compensation=False)),
        replace(base, sensor=replace(rendered, roll_compensation=True)),
        replace(base, sensor=replace(base.sensor, roll_compensation=False)),
    ]
    law = LAWS["expansion_rate"]
    batched = run_batch(scenarios, (law, law.Params()))
    for scenario, record in zip(scenarios, batched):
        assert_records_identical(record, run_episode(make_environment(scenario, law.policy(law.Params()))))
    assert np.nanmax(np.abs(batched[0].bank)) > math.radians(5.0)
    assert not np.array_equal(batched[0].width, batched[1].width)  # the two readings differ


def test_a_huge_time_limit_costs_memory_only_for_the_steps_flown():
    """Record buffers grow with the episode: a 1e9 s limit on a reachable goal flies (it once preallocated 149 GiB)."""
    import resource

    rng = np.random.default_rng(SEED + 6)
    scenario = random_scenario(rng, 7)
    scenario = replace(scenario, obstacles=(), sim=replace(scenario.sim, time_limit_s=1e9))
    law = LAWS["expansion_rate"]
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    single = run_episode(make_environment(scenario, law.policy(law.Params())))
    [batched] = run_batch([scenario], (law, law.Params()))
    assert single.outcome == "reached_goal"
    assert_records_identical(batched, single)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200 * 1024  # KiB: well under 200 MB
