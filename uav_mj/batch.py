"""Batched lockstep evaluation: many episodes at once on real MuJoCo physics, the step kernel over many lanes.

`run_batch(scenarios, policies)` flies every scenario under its policy and returns one `EpisodeRecord` each, equal
to what `run_episode(make_environment(scenario, policy))` records — bit for bit, for every feature: wind, sensor
errors, actuator lag, delay and bank limit, sensor rates and estimators, moving cylinders, the rendered camera, the
fixed wing and its rolled camera (tests/test_batch.py checks it over many random scenarios). Both fronts run the
same kernel (uav_mj.kernel); this one adds only what dm_control does for the single path: stepping the physics,
reading MuJoCo's warnings, and the time limit.

Groups: episodes whose models differ in structure or shared options (`world.dynamics_key`: the timestep, whether
the yaw actuator lags, its delay buffer) or in control period are stepped by separate `mujoco.batch.Batch`es.
Everything else shares one: laws and their parameters, obstacle counts (padded slots), standing and moving
obstacles, disturbances, cameras; the actuator limit and the lag's time constant are per-simulation model fields.
One `Batch.step(nstep=substeps)` per control period (MuJoCo's thread pool, no Python per episode); one substep at a
time, clamping the turn rate in between, only while a bank limit may bind. An episode that ends drops out, and its
lane takes the group's next episode (up to MAX_LANES simulations in flight).

The physics side (the Batch, per-simulation fields, stepping, MuJoCo's warnings) is `uav_mj.lockstep.Lockstep`,
shared with the Gymnasium vector environment. Physics errors are read per episode as dm_control reads them: any
MuJoCo warning counter that rose during the step (`Batch.warning`), or a non-finite state, ends that episode as
`physics_error` with dm_control's message.

Memory: the records of the episodes in flight, (17 + 9 x obstacles) x 8 bytes per control step of each (a big
world's: 17 x 8 plus 73 bytes per obstacle in range), in blocks that grow as the episodes run
(uav_mj.outputs.record); `iter_batch` hands each record over as its episode ends.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import cast

import numpy as np

from uav_mj.kernel import COLLISION, PHYSICS_ERROR, REACHED_GOAL, TIMEOUT, PolicySpec, Steering, is_single_policy
from uav_mj.lockstep import Lockstep, group_key
from uav_mj.outputs.record import EpisodeRecord
from uav_mj.scenario import Scenario

__all__ = ["run_batch", "iter_batch", "group_key"]


def run_batch(
    scenarios: Sequence[Scenario], policies: PolicySpec | Sequence[PolicySpec], nthread: int = 1
) -> list[EpisodeRecord]:
    """Fly every scenario to its end under its policy; one record per scenario, in order.

    `policies`: one for all scenarios, or one per scenario. A policy is a callable `Observation -> SteeringTerms`
    that accepts leading batch dims (every law's `policy(params)` does), or a `(law, params)` pair. Episodes with
    the same policy object (or an equal `(law, params)`) are evaluated by one vectorised call per control step.
    `nthread`: threads of the MuJoCo batch (default 1; 0: all CPUs); the results do not depend on it.
    """
    records: list[EpisodeRecord | None] = [None] * len(scenarios)
    for i, record in iter_batch(scenarios, policies, nthread):
        records[i] = record
    return records  # type: ignore[return-value]


def iter_batch(
    scenarios: Sequence[Scenario], policies: PolicySpec | Sequence[PolicySpec], nthread: int = 1
) -> Iterator[tuple[int, EpisodeRecord]]:
    """`run_batch`, yielding (index, record) of each episode as it ends, so a caller that keeps only what it needs
    of each record (a campaign keeps a row) holds memory for the episodes in flight only."""
    scenarios = list(scenarios)
    if is_single_policy(policies):
        policies = [policies] * len(scenarios)
    policies = list(cast(Sequence[PolicySpec], policies))  # one per scenario (a single one was repeated above)
    if len(policies) != len(scenarios):
        raise ValueError(
            f"got {len(scenarios)} scenarios but {len(policies)} policies: pass one policy, or one per scenario"
        )
    Steering(policies)  # every policy checked before anything flies
    groups: dict[tuple, list[int]] = {}
    for i, s in enumerate(scenarios):
        groups.setdefault(group_key(s), []).append(i)
    for members in groups.values():
        group = _Group([scenarios[i] for i in members], [policies[i] for i in members], nthread)
        for j, record in group.run():
            yield members[j], record


MAX_LANES = 64  # simulations in flight per group; a lane whose episode ends takes the group's next episode


class _Group:
    """Episodes sharing a model structure and a control period: one Lockstep of up to MAX_LANES simulations, each
    lane flying the group's episodes one after another (a lane that ends takes the next)."""

    def __init__(self, scenarios: list[Scenario], policies: list[PolicySpec], nthread: int) -> None:
        self.scenarios, self.policies = scenarios, policies
        self.lockstep = Lockstep(scenarios[0], min(len(scenarios), MAX_LANES), max(s.slots for s in scenarios), nthread)

    def run(self) -> Iterator[tuple[int, EpisodeRecord]]:
        """(episode, record) of each episode of the group as it ends."""
        e, sim = len(self.scenarios), self.lockstep
        qpos, qvel, ctrl, time = sim.qpos, sim.qvel, sim.ctrl, sim.time
        sims = np.arange(sim.nsim)  # each lane's simulation
        kernel = sim.begin(self.scenarios[: sim.nsim], sims)  # episodes 0 .. nsim-1 (numbered as the group's)
        steering = Steering(self.policies[: sim.nsim])
        waiting = sim.nsim  # the next episode to start
        cols: slice | np.ndarray = slice(None)  # `sims` as an index: a plain slice while it is 0 .. nsim-1
        try:
            while len(sims):
                episodes = kernel.ids
                terms = steering(kernel.observation, kernel.truth() if steering.privileged else None)
                c = ctrl[cols]
                kernel.command(terms.total, terms, qvel[cols], c, steering.seconds)
                ctrl[cols] = c
                errors = sim.step(None if isinstance(cols, slice) else np.sort(sims), cols)
                failed, non_finite, messages = sim.failures(sims, cols, errors)
                # A non-finite state fails after the step's achieved psi_ddot is known (as the Task's check).
                kernel.finish_step(qvel[cols], None if failed is None else ~failed | non_finite)
                ended = np.zeros(len(sims), dtype=bool) if failed is None else failed
                for j in np.flatnonzero(ended):
                    yield episodes[j], kernel.finish(episodes[j], PHYSICS_ERROR, messages[j])
                survivors = np.flatnonzero(~ended)
                if len(survivors) < len(sims):  # the failed lanes take no new state
                    kernel.select(~ended)
                    steering.select(survivors)
                    free, sims = sims[ended], sims[~ended]
                else:
                    free = sims[:0]
                if len(sims):
                    kernel.sense(qpos[sims], qvel[sims], time[sims], sim.activations(sims))
                    collided, reached, _ = kernel.judge()
                    done = collided | reached | (kernel.k >= sim.step_limit[sims])
                    if done.any():
                        for j in np.flatnonzero(done):
                            outcome = COLLISION if collided[j] else REACHED_GOAL if reached[j] else TIMEOUT
                            yield kernel.ids[j], kernel.finish(kernel.ids[j], outcome)
                        kernel.select(~done)
                        steering.select(np.flatnonzero(~done))
                        free, sims = np.concatenate([free, sims[done]]), sims[~done]
                cols = sims
                if len(free) and waiting < e:  # the freed simulations start the group's next episodes
                    new = np.arange(waiting, min(e, waiting + len(free)))
                    free = np.sort(free)  # mujoco.batch takes sorted ids
                    kernel.extend(sim.begin([self.scenarios[i] for i in new], free[: len(new)]))
                    steering.extend([self.policies[i] for i in new])
                    sims = cols = np.concatenate([sims, free[: len(new)]])
                    waiting += len(new)
        finally:
            kernel.close()
