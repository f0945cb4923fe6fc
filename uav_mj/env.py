"""Environment factory: a scenario becomes a dm_control `control.Environment`.

`make_environment(scenario)` is the open environment (action = psi_ddot, for your own agent);
`make_environment(scenario, policy)` wraps a steering policy inside the Task (empty action). Same Task, same code.
`random` (dm_control's task seed: an int or a `numpy.random.RandomState`) makes each reset draw a new episode seed,
so turbulence, sensor noise and dropout are new every episode and reproducible from `random`; without it every
episode flies `scenario.seed` (docs/rl.md).
"""

from __future__ import annotations

import numpy as np
from dm_control.rl import control

from uav_mj import world as world_module
from uav_mj.scenario import Scenario
from uav_mj.task import Policy, UavTask


def make_environment(
    scenario: Scenario, policy: Policy | None = None, random: int | np.random.RandomState | None = None
) -> control.Environment:
    world = world_module.build(scenario)
    task = UavTask(scenario, world, policy, random)
    return control.Environment(world.physics(), task, time_limit=scenario.time_limit_s, n_sub_steps=scenario.substeps)
