"""A diverged simulation ends the episode as `physics_error`, with a message, where it happened; nothing escapes.

Faults are injected two ways: an open-environment agent that returns NaN, and a wrapped policy (or agent) that
writes NaN / Inf / a huge value into the MuJoCo state mid-episode through `env.physics`. MuJoCo's auto-reset must be
disabled in the compiled model, or a diverged state would be silently reset and the episode would look normal.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from controllers.registry import LAWS
from tasks.registry import TASKS
from uav_mj import world
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.scenario import Sim

FAULT_STEP = 40  # the control step (0-based call) at which the fault is injected
TIME_LIMIT_S = 10.0  # 200 control steps: the fault lies well inside the episode


def short(task: str = "two_obstacles"):
    return replace(TASKS[task], sim=Sim(time_limit_s=TIME_LIMIT_S))


def assert_ends_in_physics_error(rec, rows: int) -> None:
    assert rec.outcome == "physics_error"
    assert isinstance(rec.error, str) and rec.error.strip(), rec.error
    assert len(rec.time) == rows, "the record must end at the step that failed"
    assert np.all(np.isfinite(rec.xy)) and np.all(np.isfinite(rec.heading))  # states recorded before the fault
    np.testing.assert_allclose(rec.time[-1], (rows - 1) * 0.05, atol=1e-9)


@pytest.mark.parametrize("task", sorted(TASKS))
def test_nan_command_from_an_open_environment_agent(task):
    calls = [0]

    def agent(_obs) -> float:
        calls[0] += 1
        return np.nan if calls[0] == FAULT_STEP + 1 else 0.0

    rec = run_episode(make_environment(short(task)), agent=agent)  # must not raise
    assert_ends_in_physics_error(rec, FAULT_STEP + 1)
    assert "BADCTRL" in rec.error
    assert np.isnan(rec.commanded[-1]) and np.all(np.isfinite(rec.commanded[:-1]))
    assert calls[0] == FAULT_STEP + 1  # nothing stepped after the failure


@pytest.mark.parametrize("value", [np.nan, np.inf, 1e12])
@pytest.mark.parametrize("field", ["qvel", "qpos"])
def test_corrupted_state_from_inside_a_wrapped_policy(field, value):
    """The policy sees the env (as a user's buggy agent might) and poisons the state at one step."""
    law = LAWS["expansion_rate"]
    inner = law.policy(law.Params())
    env_box, calls = [], [0]

    def policy(obs):
        if calls[0] == FAULT_STEP:
            getattr(env_box[0].physics.data, field)[:] = value
        calls[0] += 1
        return inner(obs)

    env = make_environment(short(), policy)
    env_box.append(env)
    rec = run_episode(env)  # must not raise
    assert_ends_in_physics_error(rec, FAULT_STEP + 1)
    assert np.isfinite(rec.commanded[-1])  # the command of the failing step was computed and recorded
    assert calls[0] == FAULT_STEP + 1
    # not silently reset: the diverged state is still there, and time did not restart
    state = getattr(env.physics.data, field)
    assert not np.all(np.isfinite(state)) or np.max(np.abs(state)) >= 1e10
    assert env.physics.data.time > 0.0


def test_nan_velocity_from_an_open_environment_agent():
    env = make_environment(short("single_obstacle"))
    calls = [0]

    def agent(_obs) -> float:
        if calls[0] == FAULT_STEP:
            env.physics.data.qvel[:] = np.nan
        calls[0] += 1
        return 0.0

    rec = run_episode(env, agent=agent)
    assert_ends_in_physics_error(rec, FAULT_STEP + 1)


def test_a_physics_error_does_not_leak_into_the_next_episode():
    env = make_environment(short("single_obstacle"))
    calls = [0]

    def agent(_obs) -> float:
        calls[0] += 1
        return np.nan if calls[0] == 5 else 0.0

    assert run_episode(env, agent=agent).outcome == "physics_error"
    clean = run_episode(env, agent=lambda obs: 0.0)
    reference = run_episode(make_environment(short("single_obstacle")), agent=lambda obs: 0.0)
    assert clean.outcome == reference.outcome == "timeout"
    np.testing.assert_array_equal(clean.xy, reference.xy)
    np.testing.assert_array_equal(clean.heading, reference.heading)


@pytest.mark.parametrize("task", sorted(TASKS))
def test_autoreset_is_disabled_in_the_compiled_model(task):
    flag = int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    assert world.build(TASKS[task]).model.opt.disableflags & flag
    assert make_environment(TASKS[task]).physics.model.opt.disableflags & flag


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_infinite_command_saturates_at_the_actuator_limit(sign):
    """Current contract (uav_mj/task.py before_step): only NaN passes to MuJoCo; +-inf is clipped to the limit."""
    scenario = short("single_obstacle")
    rec = run_episode(make_environment(scenario), agent=lambda obs: sign * np.inf)
    assert rec.outcome == "timeout"
    np.testing.assert_array_equal(rec.applied[:-1], sign * scenario.actuator.max_yaw_accel)
