"""The measures. Add one: write a function `(bench: Bench) -> (value, explanation)` and decorate it with
`@measure("ID", ">=target")` (or `"<=target"`); `python -m bench` runs every registered measure in order.

`Bench` holds what measures share — the scenario, the environment and its compiled model, and timings that more
than one measure needs (cached, so P1 and P2 read the very same episode timing). A measure with timings of its own
can time them with `bench.timing.side_by_side` against `Bench.core` entries, or add a cached property here.
"""

from __future__ import annotations

import dataclasses
import operator
from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import mujoco
import numpy as np

from bench import baseline
from bench.timing import side_by_side
from controllers.registry import LAWS
from tasks.registry import TASKS
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.record import EpisodeRecord

TASK, LAW = "two_obstacles", "expansion_rate"
QUICK_TIME_LIMIT_S = 500.0  # --quick: the first 500 s of the 1126 s episode (past the first obstacle, x = 400 m)


@dataclass(frozen=True)
class Measure:
    id: str
    target: str                  # ">=0.5" or "<=2.0"
    fn: Callable[[Bench], tuple[float, str]]

    def met(self, value: float) -> bool:
        compare = operator.ge if self.target.startswith(">=") else operator.le
        return compare(value, float(self.target[2:]))


MEASURES: list[Measure] = []


def measure(id: str, target: str) -> Callable:
    if not (target.startswith(">=") or target.startswith("<=")):
        raise ValueError(f"target must read '>=x' or '<=x', got {target!r}")

    def register(fn: Callable[[Bench], tuple[float, str]]) -> Callable[[Bench], tuple[float, str]]:
        MEASURES.append(Measure(id, target, fn))
        return fn
    return register


class Bench:
    """Shared set-up and timings, computed on first use."""

    def __init__(self, quick: bool = False, repeats: int | None = None) -> None:
        self.quick = quick
        self.repeats = repeats if repeats is not None else (3 if quick else 5)
        scenario = TASKS[TASK]
        if quick:
            scenario = dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim,
                                                                             time_limit_s=QUICK_TIME_LIMIT_S))
        self.scenario = scenario
        self.law = LAWS[LAW]

    @cached_property
    def env(self):
        return make_environment(self.scenario, self.law.policy(self.law.Params()))

    @cached_property
    def _reference_steps(self) -> int:
        """Physics steps of one episode (one untimed run): the raw loop steps as many."""
        return self.physics_steps_of(run_episode(self.env))

    def physics_steps_of(self, record: EpisodeRecord) -> int:
        return (len(record.time) - 1) * self.scenario.substeps

    def _raw_loop(self) -> int:
        """`mujoco.mj_step` in a plain Python loop on the environment's compiled model, as many steps as an episode."""
        model, n = self.env.physics.model.ptr, self._reference_steps
        data = mujoco.MjData(model)
        data.qvel[0] = self.scenario.uav.speed  # flying, as in the episode
        data.ctrl[0] = self.scenario.uav.speed
        for _ in range(n):
            mujoco.mj_step(model, data)
        return n

    @cached_property
    def core(self) -> dict[str, tuple[float, object]]:
        """The episode, the raw mj_step loop and the plain-Python baseline, timed side by side (best of repeats)."""
        return side_by_side(self.repeats,
                            episode=lambda: run_episode(self.env),
                            raw=self._raw_loop,
                            baseline=lambda: baseline.fly(self.scenario, self.law.Params()))


@measure("P1", ">=0.5")
def physics_throughput(b: Bench) -> tuple[float, str]:
    wall, record = b.core["episode"]
    raw_wall, raw_steps = b.core["raw"]
    steps = b.physics_steps_of(record)
    episode_rate, raw_rate = steps / wall, raw_steps / raw_wall
    per_control_step_us = wall / (len(record.time) - 1) * 1e6
    return episode_rate / raw_rate, (
        f"run_episode({TASK}, {LAW}) steps physics at {episode_rate / 1e3:.1f} k steps/s ({steps} steps in "
        f"{wall:.3f} s, {per_control_step_us:.1f} us per control step of {b.scenario.substeps} physics steps); "
        f"a raw mj_step loop on the same model: {raw_rate / 1e3:.0f} k steps/s ({raw_wall / raw_steps * 1e6:.2f} us "
        f"per step)")


@measure("P2", "<=2.0")
def versus_plain_python(b: Bench) -> tuple[float, str]:
    wall, record = b.core["episode"]
    base_wall, path = b.core["baseline"]
    # Sanity: the baseline flies the same ODE, so the two tracks agree (Euler vs implicitfast at 0.01 s).
    n = min(len(path), len(record.time))
    gap = float(np.max(np.hypot(*(path[:n, 1:3] - record.xy[:n]).T)))
    return wall / base_wall, (
        f"episode {wall:.3f} s ({len(record.time)} control steps, {record.outcome}) vs plain numpy Euler loop "
        f"{base_wall:.3f} s ({len(path)} control steps, bench/baseline.py); max track gap {gap * 1e3:.1f} mm")
