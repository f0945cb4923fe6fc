"""The fixed wing (uav.model = "fixed_wing", docs/fixed_wing.md) against theory.

- A steady bank turns on the coordinated-turn circle R = V^2 / (g tan(phi)), within 1 % (measured: ~0.001 %).
- The roll answers a bank-command step as a first-order lag of the configured time constant (t63 within 1 %), and
  the roll-rate limit binds where the closed form of the rate-limited response says it must (a ramp at p_max until
  the bank error is p_max tau, then the exponential), never exceeded.
- With a fast roll (tau = 0, no rate limit) and roll compensation, the fixed wing flies the unicycle's episodes: the
  paper's numbers and a random field, within 0.05 m.
- The rolled camera: the naive reading of a rolled row against ray casting through the posed MuJoCo body (an
  independent computation of the slanted chord), and the rendered cubemap, naive and compensated, against the closed
  forms at several banks.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from controllers.registry import LAWS, parse_params
from tasks.paper import AS_FLOWN_PARAMS
from tasks.registry import get_task
from uav_mj import world as world_module
from uav_mj.batch import run_batch
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.errors import ValidationError
from uav_mj.fixed_wing import GRAVITY
from uav_mj.outputs.metrics import evaluate
from uav_mj.scenario import Goal, Obstacle, Scenario, SensorSpec, Sim, Uav, scenario_from_dict
from uav_mj.sensing.camera import rolled_chord

FAST = dict(model="fixed_wing", roll_time_constant_s=0.0, max_roll_rate_deg_s=1e6)


def fixed_wing(speed: float = 15.0, **uav) -> Scenario:
    return Scenario(
        goal=Goal(position=(1e5, 0.0)), uav=Uav(speed=speed, model="fixed_wing", **uav), sim=Sim(time_limit_s=40.0)
    )


def fly_open(scenario: Scenario, accel) -> object:
    """The open environment under an agent commanding psi_ddot = accel(t) (t: the command's start time)."""
    k = [0]

    def agent(obs) -> float:
        t = k[0] * scenario.sim.control_period_s
        k[0] += 1
        return accel(t)

    return run_episode(make_environment(scenario), agent)


def circle_radius(xy: np.ndarray) -> float:
    """Least-squares circle through points (Kasa's algebraic fit)."""
    x, y = xy[:, 0], xy[:, 1]
    d, e, f = np.linalg.lstsq(np.column_stack([x, y, np.ones_like(x)]), -(x * x + y * y), rcond=None)[0]
    return math.sqrt(d * d / 4 + e * e / 4 - f)


# ---------------------------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "data, words",
    [
        ({"uav": {"model": "glider"}}, ["uav.model", "glider", "fixed_wing", "unicycle"]),
        ({"uav": {"max_bank_deg": 30.0}}, ["uav.max_bank_deg", "only for uav.model = 'fixed_wing'"]),
        ({"uav": {"roll_time_constant_s": 0.5}}, ["uav.roll_time_constant_s", "only for"]),
        ({"uav": {"model": "fixed_wing", "max_bank_deg": 90.0}}, ["uav.max_bank_deg", "(0, 90)"]),
        ({"uav": {"model": "fixed_wing", "roll_time_constant_s": -0.1}}, ["uav.roll_time_constant_s", ">= 0"]),
        ({"uav": {"model": "fixed_wing", "max_roll_rate_deg_s": 0.0}}, ["uav.max_roll_rate_deg_s", "> 0"]),
        (
            {"uav": {"model": "fixed_wing"}, "actuator": {"max_bank_deg": 20.0}},
            ["actuator.max_bank_deg", "uav.max_bank_deg"],
        ),
        ({"uav": {"model": "fixed_wing"}, "actuator": {"lag_s": 0.2}}, ["actuator.lag_s", "roll_time_constant_s"]),
        ({"sensor": {"roll_compensation": "yes"}}, ["sensor.roll_compensation", "true or false"]),
    ],
)
def test_bad_vehicle_settings_are_rejected_naming_field_value_and_rule(data, words):
    with pytest.raises(ValidationError) as err:
        scenario_from_dict({"goal": {"position": [100.0, 0.0]}, **data})
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_defaults_and_the_unicycle_are_untouched():
    u = fixed_wing().uav
    assert (u.bank_limit_deg, u.roll_time_constant, u.roll_rate_limit_deg_s) == (30.0, 0.5, 60.0)
    unicycle = get_task("two_obstacles")
    world = world_module.build(unicycle)
    assert world.model.nq == 3 and world.model.nu == 3 and not world.layout.fixed_wing
    assert world_module.dynamics_key(unicycle) != world_module.dynamics_key(
        replace(unicycle, uav=replace(unicycle.uav, model="fixed_wing"))
    )


# ---------------------------------------------------------------------------------------------- turn and roll


@pytest.mark.parametrize("speed, bank", [(15.0, 30.0), (25.0, 45.0)])
def test_a_steady_bank_flies_the_coordinated_turn_radius(speed, bank):
    """Full psi_ddot: the turn-rate command saturates at the bank limit's rate, the bank settles at the limit and
    the track is the circle V^2 / (g tan(phi_max)), within 1 %."""
    record = fly_open(fixed_wing(speed, max_bank_deg=bank), lambda t: 10.0)
    steady = record.time > 10.0  # 20 roll time constants
    expected = speed**2 / (GRAVITY * math.tan(math.radians(bank)))
    assert circle_radius(record.xy[steady]) == pytest.approx(expected, rel=0.01)
    assert np.degrees(record.bank[steady]) == pytest.approx(bank, abs=1e-3)
    assert np.degrees(record.bank_command[steady]) == pytest.approx(bank, abs=1e-9)
    assert record.turn_rate[steady] == pytest.approx(GRAVITY * math.tan(math.radians(bank)) / speed, rel=1e-4)


def test_an_unsaturated_bank_turns_at_the_commanded_rate():
    """psi_ddot = 0.05 rad/s^2 for 2 s: psi_dot_d = 0.1 rad/s, phi = atan(V psi_dot_d / g) = 8.7 deg,
    R = V/psi_dot_d."""
    record = fly_open(fixed_wing(15.0), lambda t: 0.05 if t < 2.0 - 1e-9 else 0.0)
    steady = record.time > 15.0
    phi = float(record.bank[steady].mean())
    assert record.turn_rate_command[steady] == pytest.approx(0.1, rel=1e-9)
    assert phi == pytest.approx(math.atan(15.0 * 0.1 / GRAVITY), rel=1e-4)
    assert circle_radius(record.xy[steady]) == pytest.approx(15.0**2 / (GRAVITY * math.tan(phi)), rel=0.01)
    assert circle_radius(record.xy[steady]) == pytest.approx(150.0, rel=0.01)


def roll_step(tau: float, max_rate_deg_s: float, bank_deg: float, seconds: float = 4.0):
    """The bank after a step of the bank command at t = 0 (the turn-rate command's state set directly), at every
    physics step: (t, phi, phi_dot) in s, deg, deg/s."""
    s = fixed_wing(15.0, roll_time_constant_s=tau, max_roll_rate_deg_s=max_rate_deg_s, max_bank_deg=45.0)
    world = world_module.build(s)
    physics = world.physics()
    physics.reset()
    layout = world.layout
    physics.data.act[layout.turn_command] = GRAVITY * math.tan(math.radians(bank_deg)) / 15.0
    t, phi, rate = [0.0], [0.0], [0.0]
    for _ in range(round(seconds / s.sim.timestep_s)):
        physics.step(1)
        t.append(physics.data.time)
        phi.append(physics.data.qpos[layout.roll_qpos])
        rate.append(physics.data.qvel[layout.roll_dof])
    return np.array(t), np.degrees(phi), np.degrees(rate)


@pytest.mark.parametrize("tau", [0.1, 0.5, 1.0])
def test_the_roll_step_response_has_the_time_constant(tau):
    t, phi, _ = roll_step(tau, 1e6, 20.0)
    y = phi / 20.0
    k = int(np.argmax(y >= 1.0 - math.exp(-1.0)))
    t63 = t[k - 1] + (1.0 - math.exp(-1.0) - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1])
    assert t63 == pytest.approx(tau, rel=0.01)
    assert np.max(np.abs(y - (1.0 - np.exp(-t / tau)))) < 2e-3  # the whole response, not one point
    fit = (y > 0.05) & (y < 0.95)
    assert -1.0 / np.polyfit(t[fit], np.log(1.0 - y[fit]), 1)[0] == pytest.approx(tau, rel=0.01)


def test_the_roll_rate_limit_binds_where_the_closed_form_says():
    """tau = 0.5 s, 20 deg commanded, p_max = 10 deg/s: the demanded rate 20/tau = 40 deg/s exceeds the limit, so the
    bank ramps at p_max until its error is p_max tau_d (t1 = (20 - p_max tau_d) / p_max = 1.5 s), then closes
    exponentially; tau_d = dt / (1 - e^(-dt/tau)) is the discrete loop's time constant (0.505 s)."""
    tau, p_max, dt = 0.5, 10.0, 0.01
    t, phi, rate = roll_step(tau, p_max, 20.0)
    assert rate.max() <= p_max * (1 + 1e-9)
    tau_d = dt / -math.expm1(-dt / tau)
    t1 = (20.0 - p_max * tau_d) / p_max
    ramp = (t > 0.05) & (t < t1 - 0.05)
    assert rate[ramp] == pytest.approx(p_max, rel=1e-4)
    assert np.all(rate[t > t1 + 0.05] < p_max * 0.999)
    closed = np.where(t < t1, p_max * t, 20.0 - p_max * tau_d * np.exp(-(t - t1) / tau_d))
    assert np.max(np.abs(phi - closed)) < 0.05  # deg


# ---------------------------------------------------------------------------------------------- the unicycle limit


def test_a_fast_roll_with_compensation_reproduces_the_unicycle():
    """tau = 0, no rate limit, a bank limit that never binds: the bank follows the command within one physics step,
    so the fixed wing flies the unicycle's episodes: the paper's numbers (scenarios 1 and 2 as flown, expansion rate
    and angular width) and a random field at 3 m/s, every smooth law within 0.05 m of the unicycle's minimum
    distances. (tau_saccade's on/off saccades can switch one step apart: it is not held to this.)"""
    from tasks.generators import generate, make_params

    cases = [
        ("single_obstacle_as_flown", "expansion_rate"),
        ("two_obstacles", "expansion_rate"),
        ("single_obstacle_as_flown", "angular_width"),
    ]
    scenarios, policies = [], []
    for task, law_name in cases:
        law = LAWS[law_name]
        params = parse_params(law, AS_FLOWN_PARAMS.get((task, law_name), ()))
        base = get_task(task)
        scenarios += [base, replace(base, uav=replace(base.uav, **FAST, max_bank_deg=80.0))]
        policies += [(law, params)] * 2
    field = generate("random_field", make_params("random_field", {}), 0)
    for law_name in ("expansion_rate", "angular_width", "distance", "collision_cone", "oracle_vo"):
        law = LAWS[law_name]
        scenarios += [field, replace(field, uav=replace(field.uav, **FAST, max_bank_deg=80.0))]
        policies += [(law, law.Params())] * 2
    records = run_batch(scenarios, policies)
    paper = {
        ("single_obstacle_as_flown", "expansion_rate"): (74.1,),
        ("two_obstacles", "expansion_rate"): (76.8, 52.3),
        ("single_obstacle_as_flown", "angular_width"): (95.2,),
    }
    for j in range(0, len(records), 2):
        uni, fw = evaluate(records[j]), evaluate(records[j + 1])
        assert uni.outcome == fw.outcome
        for a, b in zip(uni.obstacles, fw.obstacles):
            assert abs(a.min_distance_m - b.min_distance_m) <= 0.05, (j, a, b)
        if j // 2 < len(cases):  # and the paper's numbers, as the unicycle reproduces them (0.1 m)
            for b, reported in zip(fw.obstacles, paper[cases[j // 2]]):
                assert abs(b.min_distance_m - reported) <= 0.1, (cases[j // 2], b.min_distance_m, reported)
        assert np.isnan(records[j].bank).all() and np.isfinite(records[j + 1].bank).all()


# ---------------------------------------------------------------------------------------------- the rolled camera


def ray_cast_chord(bank: float, distance: float, bearing: float, radius: float) -> tuple[float, float]:
    """The slanted chord, independently: the posed MuJoCo airframe's horizon row (its body x-y plane) sampled every
    1e-5 rad, each ray tested against the infinitely tall cylinder (its horizontal projection passes within the
    radius of the axis, in front). Returns (covered row angle, middle of the covered arc) in rad."""
    s = fixed_wing(15.0)
    world = world_module.build(s)
    import mujoco

    data = mujoco.MjData(world.model)
    data.qpos[world.layout.roll_qpos] = bank
    mujoco.mj_kinematics(world.model, data)
    frame = data.xmat[world.model.body(world_module.AIRFRAME).id].reshape(3, 3)
    alpha = np.arange(-math.pi, math.pi, 1e-5)
    rays = np.cos(alpha)[:, None] * frame[:, 0] + np.sin(alpha)[:, None] * frame[:, 1]
    h = rays[:, :2] / np.hypot(rays[:, 0], rays[:, 1])[:, None]
    c = distance * np.array([math.cos(bearing), math.sin(bearing)])
    along, across = h @ c, h[:, 0] * c[1] - h[:, 1] * c[0]
    hit = (along > 0) & (np.abs(across) <= radius)
    covered = alpha[hit]
    return len(covered) * 1e-5, 0.5 * (covered.min() + covered.max())


@pytest.mark.parametrize("bank_deg", [10.0, 30.0, -45.0])
@pytest.mark.parametrize("distance, bearing_deg", [(50.0, 0.0), (200.0, 35.0), (80.0, -100.0), (120.0, 150.0)])
def test_the_naive_rolled_reading_is_the_slanted_chord(bank_deg, distance, bearing_deg):
    bank, bearing = math.radians(bank_deg), math.radians(bearing_deg)
    width = 2.0 * math.asin(20.0 / distance)
    chord, offset = rolled_chord(np.array([[bearing]]), np.array([[width]]), np.array([bank]))
    cast, middle = ray_cast_chord(bank, distance, bearing, 20.0)
    assert chord[0, 0] == pytest.approx(cast, abs=3e-5)
    # the row's middle, as the camera reports it, is the true bearing plus the offset (the same unwrapped branch)
    assert bearing + offset[0, 0] == pytest.approx(middle, abs=3e-5)
    # ahead the slanted chord is wider (up to 1/cos(bank)), abeam narrower (down to cos(bank))
    if bearing_deg == 0.0:
        assert chord[0, 0] > width


def test_the_geometric_camera_reads_naive_and_compensated_on_a_banked_fixed_wing():
    """In flight: with roll compensation the widths are the true ones; without, each frame's width is the slanted
    chord at the bank of that step, and its rate is corrupted by the bank's changes."""
    base = Scenario(
        goal=Goal(position=(400.0, 0.0)),
        uav=Uav(speed=15.0, model="fixed_wing"),
        obstacles=(Obstacle(position=(250.0, 30.0), radius=20.0),),
        sim=Sim(time_limit_s=8.0),
    )
    law = LAWS["expansion_rate"]
    on, off = run_batch([base, replace(base, sensor=SensorSpec(roll_compensation=False))], (law, law.Params()))
    seen = on.visible[:, 0]
    assert np.array_equal(on.width[seen, 0], on.true_width[seen, 0])
    seen = off.visible[:, 0]
    rel = (off.true_bearing[seen, 0] - off.heading[seen] + np.pi) % (2 * np.pi) - np.pi
    chord, _ = rolled_chord(rel[:, None], off.true_width[seen, :1], off.bank[seen])
    assert off.width[seen, 0] == pytest.approx(chord[:, 0], rel=1e-12)
    assert np.nanmax(np.abs(off.bank)) > math.radians(5.0)  # it did bank, so the two differ
    assert np.max(np.abs(off.width[seen, 0] - off.true_width[seen, 0])) > 1e-3


@pytest.fixture(scope="module")
def rolled_cameras():
    from uav_mj.sensing.cubemap import CubemapCamera

    cams = {}
    for compensate in (False, True):
        s = Scenario(
            goal=Goal(position=(5000.0, 0.0)),
            uav=Uav(speed=15.0, model="fixed_wing"),
            obstacles=(Obstacle(position=(100.0, 0.0), radius=20.0),),
            sensor=SensorSpec(mode="rendered", resolution=128, roll_compensation=compensate),
        )
        world = world_module.build(s)
        cams[compensate] = (CubemapCamera(world.model, world.obstacle_geoms, 128, 4, compensate_roll=compensate), world)
    yield cams
    for camera, _ in cams.values():
        camera.close()


@pytest.mark.parametrize("bank_deg", [0.0, 15.0, 30.0, -30.0])
def test_rendered_widths_on_a_banked_body_match_the_closed_forms(rolled_cameras, bank_deg):
    """128 px faces, a 20 m cylinder ahead, off to the left, to the right and behind (the cylinders stand 200 m tall
    from the ground, the UAV at 50 m: the cases keep the naive row on the cylinder). Naive: the slanted chord;
    compensated: the true width. Within 1.5 local pixels (the quantisation of both edges)."""
    from uav_mj.sensing.cubemap import pixel_size

    bank = math.radians(bank_deg)
    for distance, bearing_deg in ((60.0, 0.0), (60.0, 30.0), (150.0, -60.0), (60.0, -120.0)):
        bearing, width = math.radians(bearing_deg), 2.0 * math.asin(20.0 / distance)
        px = pixel_size(128, bearing)
        chord, offset = rolled_chord(np.array([[bearing]]), np.array([[width]]), np.array([bank]))
        for compensate, (camera, world) in rolled_cameras.items():
            world.model.geom_pos[world.obstacle_geoms[0], :2] = [
                distance * math.cos(bearing),
                distance * math.sin(bearing),
            ]
            visible, measured_bearing, measured = camera.measure(np.array([0.0, 0.0, 0.0, bank]))
            expected, expected_bearing = (width, bearing) if compensate else (chord[0, 0], bearing + offset[0, 0])
            if bank_deg < 0 and bearing_deg == -60.0 and not compensate:
                continue  # the naive row dips 26 deg on the low wing's side: at 150 m it passes under the cylinder
            assert visible[0], (bank_deg, distance, bearing_deg, compensate)
            assert abs(measured[0] - expected) <= 1.5 * px, (bank_deg, bearing_deg, compensate, measured, expected)
            assert abs(measured_bearing[0] - expected_bearing) <= 1.0 * px
        if abs(bank_deg) == 30.0 and bearing_deg == 0.0:  # ahead, the naive chord is 14 % (6 px) wider
            assert chord[0, 0] - width > 5 * px


def test_the_cli_flies_a_fixed_wing_scenario_file_and_records_its_roll(tmp_path, capsys):
    """`tasks.run --scenario tasks/scenarios/fixed_wing.toml --roll-compensation off` (cut to 60 s): the summary names
    the camera reading and the vehicle block; on the unicycle the flag warns and changes nothing."""
    import json
    from pathlib import Path

    from tasks.run import main

    scenario = tmp_path / "fw.toml"
    text = (Path(__file__).resolve().parents[1] / "tasks" / "scenarios" / "fixed_wing.toml").read_text()
    scenario.write_text(text.replace("[goal]", "[sim]\ntime_limit_s = 60.0\n\n[goal]"))
    assert (
        main(
            [
                "--scenario",
                str(scenario),
                "--roll-compensation",
                "off",
                "--no-record",
                "--summary",
                str(tmp_path / "fw.json"),
            ]
        )
        == 0
    )
    data = json.loads((tmp_path / "fw.json").read_text())
    assert data["sensor"]["roll_compensation"] is False and data["scenario"]["uav"]["model"] == "fixed_wing"
    assert data["vehicle"]["max_bank_deg"] == 30.0 and data["vehicle"]["peak_bank_deg"] > 0.0
    assert "vehicle: fixed_wing" in capsys.readouterr().out
    assert (
        main(
            [
                "--task",
                "two_obstacles_short",
                "--roll-compensation",
                "on",
                "--no-record",
                "--summary",
                str(tmp_path / "uni.json"),
            ]
        )
        == 0
    )
    assert "no effect on the unicycle" in capsys.readouterr().err
    assert "vehicle" not in json.loads((tmp_path / "uni.json").read_text())
