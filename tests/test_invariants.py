"""Suite-wide invariants over every registered task x every registered law (dm_control-suite style).

For each pair: the observation spec holds for every observation (a few hundred manual env.step calls, validated one
by one, plus a sample of the full paper episode's observations), observations and records are finite, the action
spec is right for the wrapped and the open environment, and two runs are bit-identical.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np
import pytest

from controllers.registry import LAWS, PAPER_LAWS
from tasks.registry import TASKS
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.observation import OBSERVATION_FIELDS
from uav_mj.outputs.record import EpisodeRecord
from uav_mj.task import OUTCOMES, PHYSICS_ERROR

PAIRS = [(task, law) for task in sorted(TASKS) for law in sorted(PAPER_LAWS)]
# The baselines (issue 14) hold the step-by-step invariants on one task; their full episodes, on both fronts and
# bit for bit, are test_batch's random cases (every law in turn) and test_baselines' closed loops.
STEP_PAIRS = PAIRS + [("two_obstacles", law) for law in sorted(set(LAWS) - set(PAPER_LAWS))]
MANUAL_STEPS = 300
SHORT_LIMIT_S = 60.0
# law_wall_s is measured wall time, not part of the record's bit-identity.
ARRAY_FIELDS = [f.name for f in fields(EpisodeRecord) if f.name not in ("scenario", "outcome", "error", "law_wall_s")]
PER_ROW_FIELDS = [name for name in ARRAY_FIELDS if name not in ("camera_time", "camera")]  # camera: per panorama


def wrapped_env(task: str, law: str, **sim):
    scenario = TASKS[task] if not sim else replace(TASKS[task], sim=replace(TASKS[task].sim, **sim))
    return make_environment(scenario, LAWS[law].policy(LAWS[law].Params()))


def assert_observation_conforms(spec, observation, slots: int) -> None:
    assert list(observation) == list(spec) == list(OBSERVATION_FIELDS)
    for name, array_spec in spec.items():
        value = observation[name]
        array_spec.validate(value)  # shape and dtype, raises on mismatch
        assert np.asarray(value).dtype == np.float64
        assert np.asarray(value).shape == ((slots,) if OBSERVATION_FIELDS[name][0] else ())
        assert np.all(np.isfinite(value)), name
    visible = np.asarray(observation["obstacle_visible"])
    assert set(np.unique(visible)) <= {0.0, 1.0}
    assert -math.pi <= float(observation["heading"]) < math.pi
    assert float(observation["goal_distance"]) >= 0.0
    width = np.asarray(observation["obstacle_width"])
    assert np.all((width >= 0.0) & (width <= math.pi))
    hidden = visible == 0.0  # masked slots carry no measurement
    for name in ("obstacle_bearing", "obstacle_width", "obstacle_width_rate"):
        assert np.all(np.asarray(observation[name])[hidden] == 0.0), name


@pytest.mark.parametrize(("task", "law"), STEP_PAIRS)
def test_observation_spec_holds_step_by_step(task, law):
    env = wrapped_env(task, law)
    spec = env.observation_spec()
    slots = TASKS[task].slots
    timestep = env.reset()
    assert timestep.first()
    assert_observation_conforms(spec, timestep.observation, slots)
    for _ in range(MANUAL_STEPS):
        timestep = env.step(np.zeros(0))
        assert_observation_conforms(spec, timestep.observation, slots)
        assert np.isfinite(timestep.reward)
        assert timestep.discount in (0.0, 1.0)
        assert timestep.mid()
    # the observation dm_control returns is the task's, field by field
    for name, value in env.task.observation.as_dict().items():
        np.testing.assert_array_equal(timestep.observation[name], value)


@pytest.mark.parametrize(("task", "law"), PAIRS)
def test_full_episode_observations_and_record(paper_runs, task, law):
    run = paper_runs[task, law]
    spec, slots, rec = run.env.observation_spec(), TASKS[task].slots, run.record
    assert len(run.observations) > 100
    for observation in run.observations:
        assert_observation_conforms(spec, observation, slots)

    assert rec.outcome in OUTCOMES and rec.outcome != PHYSICS_ERROR and rec.error is None
    n_rows, n_obstacles = len(rec.time), len(TASKS[task].obstacles)
    for name in PER_ROW_FIELDS:
        value = getattr(rec, name)
        assert value.shape[0] == n_rows, name
        assert value.shape[1:] == {"xy": (2,)}.get(name, (n_obstacles,) if value.ndim == 2 else ()), name
    assert rec.visible.dtype == bool
    assert rec.sensed.dtype == bool and rec.sensed.all()  # the geometric camera: a frame every step
    assert rec.camera.shape[0] == len(rec.camera_time) == 0  # no panoramas without the rendered camera
    # every state row finite; every command row finite except the last (no step followed it)
    for name in (
        "time",
        "xy",
        "heading",
        "turn_rate",
        "bearing",
        "width",
        "width_rate",
        "true_distance",
        "true_bearing",
        "true_width",
        "true_width_rate",
    ):
        assert np.all(np.isfinite(getattr(rec, name))), name
    for name in ("commanded", "applied", "damping_term", "goal_term", "obstacle_terms"):
        value = getattr(rec, name)
        assert np.all(np.isfinite(value[:-1])), name
        assert np.all(np.isnan(value[-1])), name
    period = TASKS[task].sim.control_period_s
    np.testing.assert_allclose(np.diff(rec.time), period, rtol=1e-6)
    assert rec.time[0] == 0.0
    # the command is the sum of its recorded terms, and the applied command respects the actuator limit
    total = rec.damping_term + rec.goal_term + rec.obstacle_terms.sum(axis=1)
    np.testing.assert_allclose(rec.commanded[:-1], total[:-1], rtol=1e-12, atol=1e-15)
    limit = TASKS[task].actuator.max_yaw_accel
    np.testing.assert_array_equal(rec.applied[:-1], np.clip(rec.commanded[:-1], -limit, limit))
    # the vehicle flies at its airspeed: each control step covers V h (a chord of the arc, so a hair less). The first
    # step is left to test_oracle.py::test_first_control_step_flies_exactly_v_times_h (a known bug, marked there).
    step = np.hypot(*np.diff(rec.xy, axis=0).T)[1:]
    speed = TASKS[task].uav.speed
    assert np.all(step <= speed * period * (1 + 1e-6))
    assert np.all(step >= speed * period * (1 - 1e-4))
    # the measured geometry of the ideal camera is the truth where visible
    np.testing.assert_array_equal(rec.bearing[rec.visible], rec.true_bearing[rec.visible])
    np.testing.assert_array_equal(rec.width[rec.visible], rec.true_width[rec.visible])
    # outcome consistent with the geometry at the last row
    radii = np.array([o.radius for o in TASKS[task].obstacles])
    if rec.outcome == "collision":
        assert np.any(rec.true_distance[-1] <= radii + TASKS[task].uav.radius + speed * period)
    if rec.outcome == "reached_goal":
        goal = np.asarray(TASKS[task].goal.position)
        assert np.hypot(*(rec.xy[-1] - goal)) <= TASKS[task].goal.radius + speed * period


@pytest.mark.parametrize(("task", "law"), STEP_PAIRS)
def test_action_specs(task, law):
    scenario = TASKS[task]
    limit = scenario.actuator.max_yaw_accel
    wrapped = wrapped_env(task, law).action_spec()
    assert wrapped.shape == (0,) and wrapped.dtype == np.float64
    wrapped.validate(np.zeros(0))
    with pytest.raises(ValueError):
        wrapped.validate(np.zeros(1))
    open_spec = make_environment(scenario).action_spec()
    assert open_spec.shape == (1,) and open_spec.dtype == np.float64
    np.testing.assert_array_equal(open_spec.minimum, -limit)
    np.testing.assert_array_equal(open_spec.maximum, limit)
    open_spec.validate(np.array([limit]))
    open_spec.validate(np.array([-limit]))
    with pytest.raises(ValueError):
        open_spec.validate(np.array([limit * 1.001]))
    with pytest.raises(ValueError):
        open_spec.validate(np.zeros(2))


def test_open_environment_clips_to_the_actuator_limit_and_masks_spare_slots():
    """Open env on a scenario with more slots than obstacles: spare slots stay invisible and zero; a command
    beyond the limit is applied at the limit."""
    base = TASKS["two_obstacles"]
    scenario = replace(base, sensor=replace(base.sensor, slots=5), sim=replace(base.sim, time_limit_s=5.0))
    env = make_environment(scenario)
    spec = env.observation_spec()
    assert spec["obstacle_width"].shape == (5,) and spec["heading"].shape == ()
    rec = run_episode(env, agent=lambda obs: 1e6)
    assert rec.outcome == "timeout"
    np.testing.assert_array_equal(rec.applied[:-1], scenario.actuator.max_yaw_accel)
    np.testing.assert_array_equal(rec.commanded[:-1], 1e6)
    assert np.all(np.isnan(rec.damping_term))  # not a potential-field agent
    observation = env.task.observation
    assert_observation_conforms(spec, observation.as_dict(), 5)
    assert np.all(observation.obstacle_visible[2:] == 0.0) and np.all(observation.obstacle_assumed_radius[2:] == 0.0)
    np.testing.assert_array_equal(observation.obstacle_assumed_radius[:2], [20.0, 10.0])


def assert_records_identical(a: EpisodeRecord, b: EpisodeRecord, rows: int | None = None) -> None:
    assert a.outcome == b.outcome and a.error == b.error
    for name in ARRAY_FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        if rows is not None and name in PER_ROW_FIELDS:
            x, y = x[:rows], y[:rows]
        assert x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)  # bit-identical; NaN == NaN


@pytest.mark.parametrize(("task", "law"), PAIRS)
def test_two_runs_are_bit_identical(paper_runs, task, law):
    """A new environment with a shorter time limit, flown twice: the second run (after reset) equals the first bit
    for bit, and both equal the first rows of the shared full-length episode (another environment, another limit)."""
    env = wrapped_env(task, law, time_limit_s=SHORT_LIMIT_S)
    first = run_episode(env)
    second = run_episode(env)
    assert first.outcome == "timeout"
    assert len(first.time) == round(SHORT_LIMIT_S / TASKS[task].sim.control_period_s) + 1
    assert_records_identical(first, second)
    full = paper_runs[task, law].record
    assert_records_identical(replace(full, outcome="timeout"), first, rows=len(first.time) - 1)
    np.testing.assert_array_equal(full.xy[len(first.time) - 1], first.xy[-1])


# Full-length reruns are costly (~3 s each): two pairs whose episodes end by termination (collision, goal), so that a
# reset after a terminated episode is covered too.
FULL_RERUN = [("single_obstacle", "distance"), ("two_obstacles", "expansion_rate")]


@pytest.mark.parametrize(("task", "law"), FULL_RERUN)
def test_rerun_after_a_terminated_episode_is_bit_identical(paper_runs, task, law):
    run = paper_runs[task, law]
    assert run.record.outcome in ("collision", "reached_goal")
    again = run_episode(run.env)
    assert_records_identical(run.record, again)
