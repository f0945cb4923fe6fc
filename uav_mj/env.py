"""Environment factory: a scenario becomes a dm_control `control.Environment`.

`make_environment(scenario)` is the open environment (action = psi_ddot, for your own agent);
`make_environment(scenario, policy)` wraps a steering policy inside the Task (empty action). Same Task, same code.
"""

from __future__ import annotations

from dm_control.rl import control

from uav_mj import world as world_module
from uav_mj.scenario import Scenario
from uav_mj.task import Policy, UavTask


def make_environment(scenario: Scenario, policy: Policy | None = None) -> control.Environment:
    world = world_module.build(scenario)
    task = UavTask(scenario, world, policy)
    return control.Environment(world.physics(), task, time_limit=scenario.time_limit_s,
                               n_sub_steps=scenario.substeps)
