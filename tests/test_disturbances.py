"""Disturbances in the simulation: wind coupling, the yaw actuator chain, sensor errors, and seeded determinism."""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from controllers.registry import LAWS
from tasks.disturbed import GALLERY
from uav_mj import world as world_module
from uav_mj.disturbances.wind import gust_velocity
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.scenario import Actuator, Goal, Gust, Obstacle, Scenario, SensorSpec, Sim, Uav, Wind

# Fast: 20 m/s over 2 km, so every episode here is a few hundred control steps.
BASE = Scenario(
    name="fast",
    goal=Goal(position=(2000.0, 0.0)),
    uav=Uav(speed=20.0),
    obstacles=(Obstacle(position=(800.0, 30.0), radius=40.0),),
    sim=Sim(time_limit_s=60.0),
)
TURBULENT = replace(BASE, wind=Wind(turbulence="custom", sigma_mps=(2.0, 2.0), length_m=(100.0, 100.0)), seed=7)


def fly(scenario: Scenario, law: str | None = "expansion_rate", agent=None):
    if law is None:
        return run_episode(make_environment(scenario), agent=agent or (lambda obs: 0.0))
    spec = LAWS[law]
    return run_episode(make_environment(scenario, spec.policy(spec.Params())))


def records_equal(a, b) -> None:
    for name in (
        "time",
        "xy",
        "heading",
        "turn_rate",
        "commanded",
        "applied",
        "achieved",
        "wind_east",
        "wind_north",
        "bearing",
        "width",
        "width_rate",
        "visible",
    ):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


# ---------------------------------------------------------------------------------------------------- wind


@pytest.mark.parametrize("heading_deg", [0.0, 37.0])
def test_crosswind_ground_velocity_is_air_velocity_plus_wind(heading_deg):
    wind = (3.0, -4.5)
    s = replace(
        BASE,
        obstacles=(),
        uav=replace(BASE.uav, heading_deg=heading_deg),
        wind=Wind(mean=wind),
        sim=Sim(time_limit_s=20.0),
    )
    rec = fly(s, law=None)
    ground = np.diff(rec.xy, axis=0) / s.sim.control_period_s
    psi = math.radians(heading_deg)
    expected = 20.0 * np.array([math.cos(psi), math.sin(psi)]) + wind
    np.testing.assert_allclose(ground, np.broadcast_to(expected, ground.shape), rtol=1e-9, atol=0)
    np.testing.assert_array_equal(rec.wind_east[:-1], wind[0])


def test_shear_and_gust_add_to_the_mean():
    s = replace(
        BASE,
        obstacles=(),
        wind=Wind(
            mean=(1.0, 0.0),
            shear_per_s=((0.0, 0.0), (0.001, 0.0)),
            gusts=(Gust(start_s=5.0, duration_s=4.0, amplitude=(0.0, 2.0), shape="step"),),
        ),
    )
    rec = fly(s, law=None)
    t = np.arange(len(rec.time)) * s.sim.control_period_s  # gusts run on the control clock k * period
    gust = np.where((t >= 5.0) & (t < 9.0), 2.0, 0.0)
    ok = np.isfinite(rec.wind_north)
    np.testing.assert_allclose(rec.wind_north[ok], (0.001 * rec.xy[:, 0] + gust)[ok], rtol=1e-12, atol=1e-12)


def test_gust_shapes():
    g = Gust(start_s=10.0, duration_s=4.0, amplitude=(2.0, -1.0))
    assert gust_velocity(g, 9.9) == (0.0, 0.0) and gust_velocity(g, 14.1) == (0.0, 0.0)
    assert gust_velocity(g, 12.0) == pytest.approx((2.0, -1.0))  # 1-cos peaks mid-way
    assert gust_velocity(g, 11.0) == pytest.approx((1.0, -0.5))
    ramp = replace(g, shape="ramp")
    assert gust_velocity(ramp, 11.0) == pytest.approx((0.5, -0.25)) and gust_velocity(ramp, 99.0) == (2.0, -1.0)
    step = replace(g, shape="step")
    assert gust_velocity(step, 10.0) == (2.0, -1.0) and gust_velocity(step, 14.0) == (0.0, 0.0)


# ---------------------------------------------------------------------------------------------------- actuator


def _yaw_physics(actuator: Actuator, timestep: float = 0.01):
    s = replace(BASE, actuator=actuator, sim=Sim(timestep_s=timestep, control_period_s=timestep))
    w = world_module.build(s)
    physics = w.physics()
    physics.reset()
    gain = w.model.actuator_gainprm[w.actuator_yaw, 0]
    return w, physics, gain


@pytest.mark.parametrize("timestep", [0.01, 0.002])
def test_lag_step_response_reaches_63_percent_at_tau(timestep):
    tau = 0.4
    w, physics, gain = _yaw_physics(Actuator(lag_s=tau), timestep)
    physics.data.ctrl[w.actuator_yaw] = 2.0
    physics.step(round(tau / timestep))
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
    achieved = physics.data.actuator_force[w.actuator_yaw] / gain
    assert achieved / 2.0 == pytest.approx(1.0 - math.exp(-1.0), abs=1e-6)


def test_delay_shifts_the_command_by_exactly_its_value():
    delay, dt = 0.13, 0.01
    w, physics, gain = _yaw_physics(Actuator(delay_s=delay), dt)
    rng = np.random.default_rng(0)
    commands = rng.uniform(-5, 5, 100)
    rates = [physics.data.qvel[w.dof_adr[2]]]
    for c in commands:
        physics.data.ctrl[w.actuator_yaw] = c
        physics.step()
        rates.append(physics.data.qvel[w.dof_adr[2]])
    achieved = np.diff(rates) / dt
    shift = round(delay / dt)
    np.testing.assert_allclose(achieved[shift:], commands[:-shift], rtol=0, atol=1e-9)
    np.testing.assert_allclose(achieved[:shift], 0.0, atol=1e-12)


def test_delay_and_lag_in_an_episode_record_commanded_and_achieved():
    s = replace(BASE, actuator=Actuator(delay_s=0.2), obstacles=())
    rng = np.random.default_rng(1)
    rec = fly(s, law=None, agent=lambda obs: float(rng.uniform(-1, 1)))
    k = round(0.2 / s.sim.control_period_s)
    np.testing.assert_allclose(rec.achieved[k:-1], rec.applied[: -1 - k], atol=1e-9)
    lagged = fly(replace(s, actuator=Actuator(lag_s=0.3)), law=None, agent=lambda obs: 1.0)
    assert np.all(np.diff(lagged.achieved[:-1]) > -1e-9) and lagged.achieved[0] < 0.2  # rises, never jumps


def test_turn_limit_is_never_exceeded():
    bank = 30.0
    s = replace(BASE, obstacles=(), actuator=Actuator(max_bank_deg=bank))
    limit = 9.80665 * math.tan(math.radians(bank)) / 20.0
    rec = fly(s, law=None, agent=lambda obs: 10.0 if obs.heading < 2.0 else -10.0)
    assert np.max(np.abs(rec.turn_rate)) <= limit * (1 + 1e-12)
    assert np.max(np.abs(rec.turn_rate)) == pytest.approx(limit)  # and it binds
    # ... at every physics step, not only at the control steps
    w = world_module.build(s)
    physics = w.physics()
    physics.reset()
    physics.data.ctrl[w.actuator_yaw] = 10.0
    for _ in range(200):
        physics.step()
        assert abs(physics.data.qvel[w.dof_adr[2]]) <= limit * (1 + 1e-12)


# ---------------------------------------------------------------------------------------------------- sensor errors


def test_sensor_bias_latency_dropout_noise_and_size_prior():
    obstacle = (Obstacle(position=(1200.0, 400.0), radius=40.0),)  # always visible, never reached
    s = replace(BASE, obstacles=obstacle, sim=Sim(time_limit_s=30.0))
    clean = fly(s, law=None)
    biased = fly(replace(s, sensor=SensorSpec(bearing_bias_deg=1.0, width_bias_deg=0.1, latency_s=0.1)), law=None)
    k = 2  # 0.1 s latency at 0.05 s
    assert not biased.visible[:k].any()
    np.testing.assert_allclose(biased.bearing[k:, 0], clean.bearing[:-k, 0] + math.radians(1.0), atol=1e-12)
    np.testing.assert_allclose(biased.width[k:, 0], clean.width[:-k, 0] + math.radians(0.1), atol=1e-12)
    np.testing.assert_array_equal(biased.true_width, clean.true_width)  # truth stays exact
    noisy = fly(replace(s, sensor=SensorSpec(bearing_noise_deg=0.5, dropout_prob=0.3)), law=None)
    seen = noisy.visible[:, 0]
    assert abs(1 - seen.mean() - 0.3) < 4 * math.sqrt(0.3 * 0.7 / len(seen))
    err = np.degrees(noisy.bearing[seen, 0] - clean.bearing[seen, 0])
    assert abs(err.std() / 0.5 - 1) < 4 * math.sqrt(0.5 / seen.sum())
    env = make_environment(replace(s, sensor=SensorSpec(size_prior_error_rel=-0.75)))
    env.reset()
    assert env.task.observation.obstacle_assumed_radius[0] == pytest.approx(10.0)


# ---------------------------------------------------------------------------------------------------- determinism


def test_same_seed_reproduces_an_episode_with_turbulence_bit_identically():
    s = replace(TURBULENT, sensor=SensorSpec(bearing_noise_deg=0.2, dropout_prob=0.1))
    a, b = fly(s), fly(s)
    records_equal(a, b)
    env = make_environment(s, LAWS["expansion_rate"].policy(LAWS["expansion_rate"].Params()))
    records_equal(run_episode(env), run_episode(env))  # reset replays the same realisation
    c = fly(replace(s, seed=8))
    assert not np.array_equal(a.wind_east, c.wind_east) and not np.array_equal(a.xy, c.xy)


def _body_wind(rec):
    """The turbulence in the air-path frame (u along the body, v across): what the frozen field hands out."""
    c, s = np.cos(rec.heading), np.sin(rec.heading)
    return np.column_stack([c * rec.wind_east + s * rec.wind_north, -s * rec.wind_east + c * rec.wind_north])[:-1]


def test_switching_the_law_keeps_the_disturbance_realisation():
    s = replace(TURBULENT, sensor=SensorSpec(bearing_noise_deg=0.2))
    runs = {law: fly(s, law) for law in ("expansion_rate", "distance")}
    a, b = runs.values()
    assert not np.array_equal(a.heading, b.heading)  # the laws fly differently ...
    n = min(len(a.time), len(b.time)) - 1
    np.testing.assert_allclose(_body_wind(a)[:n], _body_wind(b)[:n], rtol=0, atol=1e-12)  # ... in the same air
    seen = a.visible[:n, 0] & b.visible[:n, 0]
    noise = lambda r: (r.bearing[:n, 0] - r.true_bearing[:n, 0])[seen]  # noqa: E731
    np.testing.assert_allclose(noise(a), noise(b), atol=1e-12)


def test_adding_a_disturbance_leaves_the_others_realisation_unchanged():
    base = fly(TURBULENT, law=None)
    more = fly(replace(TURBULENT, sensor=SensorSpec(width_noise_deg=0.5, dropout_prob=0.5)), law=None)
    np.testing.assert_array_equal(base.wind_east, more.wind_east)
    np.testing.assert_array_equal(base.xy, more.xy)
    bearing = fly(replace(TURBULENT, sensor=SensorSpec(bearing_noise_deg=0.3)), law=None)
    both = fly(replace(TURBULENT, sensor=SensorSpec(bearing_noise_deg=0.3, width_noise_deg=0.5)), law=None)
    np.testing.assert_array_equal(bearing.bearing, both.bearing)


def test_no_disturbance_means_no_wind_and_ideal_actuator():
    rec = fly(BASE)
    assert np.all(rec.wind_east[:-1] == 0.0) and np.all(rec.wind_north[:-1] == 0.0)
    np.testing.assert_allclose(rec.achieved[:-1], rec.applied[:-1], atol=1e-9)


@pytest.mark.parametrize("scenario", GALLERY, ids=[s.name for s in GALLERY])
def test_gallery_tasks_build_and_fly(scenario):
    rec = fly(replace(scenario, sim=replace(scenario.sim, time_limit_s=20.0)))
    assert rec.outcome == "timeout" and np.all(np.isfinite(rec.xy))
