"""`run_episode`: fly one dm_control environment to its end (the reference front of the step kernel)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from dm_control.rl import control

from uav_mj.observation import Observation
from uav_mj.outputs.record import EpisodeRecord, LaneView
from uav_mj.task import PHYSICS_ERROR, TIMEOUT, UavTask

Agent = Callable[[Observation], float]
StepHook = Callable[[LaneView], None]

_NO_ACTION = np.zeros(0)


def run_episode(env: control.Environment, agent: Agent | None = None, on_step: StepHook | None = None) -> EpisodeRecord:
    """Fly one episode to its end: goal, collision, time limit or physics error.

    `agent` maps an observation to psi_ddot (rad/s^2) for the open environment; leave it None when the Task wraps a
    policy. `on_step` sees the record as it grows (live streaming); it must not touch the simulation.
    """
    task: UavTask = env.task
    if (agent is None) == (task.policy is None):
        raise ValueError("pass an agent for the open environment, and none when the Task wraps a policy")
    env.reset()
    view = task.kernel.record.view(0)
    error = None
    while True:
        action = _NO_ACTION if agent is None else np.array([agent(task.observation)], dtype=float).reshape(-1)
        try:
            timestep = env.step(action)
        except control.PhysicsError as exc:
            error = str(exc)
            break
        if on_step is not None:
            on_step(view)
        if timestep.last():
            break
    outcome = PHYSICS_ERROR if error is not None else (task.outcome or TIMEOUT)
    return task.kernel.finish(0, outcome, error)
