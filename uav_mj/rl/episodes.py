"""Where the episodes of a Gymnasium environment come from, and the seed of each.

A source is one scenario (every episode flies its world, each with a new episode seed) or a generator, a callable
`episode seed -> Scenario` (a new world every episode, e.g. tasks.generators.generate). An episode seed becomes the
scenario's `seed`, so every random source (turbulence, sensor noise, dropout, and the generated world) draws its own
stream from it (uav_mj.randomness): the episode is the one any front flies for that scenario and seed, under any
law (common random numbers).

`reset(seed=s)` flies episode seed s; a `reset()` without a seed draws the next episode seed from the environment's
`np_random` (seeded by the last `reset(seed=...)`), so the sequence of episodes is reproducible and each is new.
A generated world with more obstacles than the observation's `slots` is redrawn with the next seed from `np_random`
(the obstacle count is then truncated at `slots`); `info["episode_seed"]` is always the seed flown.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from uav_mj.errors import InputError, ValidationError
from uav_mj.randomness import SEEDS, episode_seed
from uav_mj.scenario import Scenario

Generator = Callable[[int], Scenario]
Source = Scenario | Generator
REDRAWS = 1000  # generated worlds tried per reset before giving up (each over `slots` obstacles)


def check_seed(seed: object, field: str = "seed") -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < SEEDS:
        raise ValidationError(field, seed, "must be an integer in [0, 2**63 - 1)")
    return int(seed)


def with_slots(scenario: Scenario, slots: int) -> Scenario:
    return (
        scenario if scenario.sensor.slots == slots else replace(scenario, sensor=replace(scenario.sensor, slots=slots))
    )


class Episodes:
    """Episodes of one source, with `slots` obstacle slots in every observation (default: the fixed scenario's)."""

    def __init__(self, source: Source, slots: int | None = None) -> None:
        if slots is not None and (isinstance(slots, bool) or not isinstance(slots, int) or slots < 1):
            raise ValidationError("slots", slots, "must be an integer >= 1 (obstacle slots in the observation)")
        if isinstance(source, Scenario):
            self.fixed = True
            self.slots = slots if slots is not None else source.slots
            self._scenario = with_slots(source, self.slots)  # raises when slots < its obstacles
            self.first = self._scenario
        elif callable(source):
            if slots is None:
                raise ValidationError(
                    "slots", None, "required for generated worlds: the observation has a fixed number of obstacle slots"
                )
            self.fixed = False
            self.slots = slots
            self._generate = source
            self.first = self.draw(np.random.default_rng(0), 0)  # the spaces and the model of every episode
        else:
            raise ValidationError(
                "scenario", source, "must be a Scenario, a scenario file path, or a callable seed -> Scenario"
            )

    def draw(self, rng: np.random.Generator, seed: int | None) -> Scenario:
        """The next episode: episode seed `seed` when given, else one drawn from `rng`."""
        seed = check_seed(seed) if seed is not None else episode_seed(rng)
        if self.fixed:
            return self._scenario if self._scenario.seed == seed else replace(self._scenario, seed=seed)
        for _ in range(REDRAWS):
            scenario = self._generate(seed)
            if len(scenario.obstacles) <= self.slots:
                return replace(with_slots(scenario, self.slots), seed=seed)
            seed = episode_seed(rng)
        raise InputError(
            f"slots = {self.slots}: {REDRAWS} generated worlds in a row had more obstacles than that; raise slots"
        )
