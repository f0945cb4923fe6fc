"""Every named task, by name. A task is a `Scenario` declared as data; `--list` shows them all.

`TASKS` is the clean paper suite (the task x law invariant tests fly every one of them, and hold its idealised
invariants, e.g. ground speed = airspeed); `GALLERY` holds what goes beyond it, the disturbed variants, the
moving obstacles and the fixed wing, which have their own tests; `LEARNING` the short tasks for reinforcement learning
(tasks/learning.py).
"""

from __future__ import annotations

from tasks import disturbed, fixed_wing, learning, moving, paper
from uav_mj.errors import unknown_choice
from uav_mj.scenario import Scenario

TASKS: dict[str, Scenario] = {s.name: s for s in (*paper.SCENARIOS, *paper.AS_FLOWN)}

DESCRIPTIONS: dict[str, str] = {
    "single_obstacle": "paper scenario 1: one r = 20 m cylinder at (500, 0.5)",
    "two_obstacles": "paper scenario 2: r = 20 m at (400, 20) and r = 10 m at (600, -55)",
    "size_error": "paper scenario 3: r = 20 m at (500, 0.5), size prior 5 m",
    "single_obstacle_as_flown": "scenario 1 as the paper's numbers were produced: r = 20 m at (400, 20)",
    "size_error_as_flown": "scenario 3 as the paper's numbers were produced: r = 20 m at (400, 20), prior 5 m",
    **disturbed.DESCRIPTIONS,
    **moving.DESCRIPTIONS,
    **fixed_wing.DESCRIPTIONS,
    **learning.DESCRIPTIONS,
}

GALLERY: dict[str, Scenario] = {s.name: s for s in (*disturbed.GALLERY, *moving.GALLERY, *fixed_wing.GALLERY)}
LEARNING: dict[str, Scenario] = {s.name: s for s in learning.LEARNING}
ALL_TASKS: dict[str, Scenario] = {**TASKS, **GALLERY, **LEARNING}


def get_task(name: str) -> Scenario:
    if name not in ALL_TASKS:
        raise unknown_choice("--task", name, ALL_TASKS)
    return ALL_TASKS[name]
