"""Simulations in lockstep on one `mujoco.batch.Batch`, each flying one episode at a time: the physics side that the
many-lane fronts share (`uav_mj.batch.run_batch`, which flies a queue of episodes, and `uav_mj.rl.vector_env`, the
Gymnasium vector environment, which auto-resets its lanes).

A `Lockstep` owns the Batch of one model structure and control period (`group_key`), the per-simulation model fields
of the episode each simulation flies (the actuator limit, the lag's time constant; the fixed wing's turn-rate
saturation) and that episode's step limit and turn-rate limit (the fixed wing: its inner-loop constants, run before
every physics step). `begin` resets simulations and starts a kernel of new episodes on them (to `Kernel.extend` a
running kernel with); `step` flies one control period; `failures` reads MuJoCo's warnings per simulation as
dm_control reads them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import mujoco
import mujoco.batch
import numpy as np

from uav_mj import world as world_module
from uav_mj.fixed_wing import Autopilot
from uav_mj.kernel import NON_FINITE, Kernel, step_limit
from uav_mj.scenario import Scenario

# dm_control's message for a step that raised MuJoCo warnings (dm_control.mujoco.engine), reproduced exactly.
_INVALID_PHYSICS_STATE = "Physics state is invalid. Warning(s) raised: {warning_names}"
_WARNING_NAMES = list(mujoco.mjtWarning.__members__)


def group_key(scenario: Scenario) -> tuple:
    """Episodes with equal keys share one Batch (lockstep needs one model structure and one control period)."""
    return (world_module.dynamics_key(scenario), scenario.sim.control_period_s, scenario.substeps)


class Lockstep:
    """`nsim` simulations of the model structure of `first` (its group key), obstacles padded to `slots`."""

    def __init__(self, first: Scenario, nsim: int, slots: int, nthread: int = 1) -> None:
        self.key = group_key(first)
        self.substeps = first.substeps
        self.period = first.sim.control_period_s
        self.slots = slots
        # The dynamics model: the first scenario without its (visual-only) obstacles.
        self.world = w = world_module.build(
            replace(first, obstacles=(), sensor=replace(first.sensor, slots=None, mode="geometric"))
        )
        self.nsim = nsim
        self.batch = b = mujoco.batch.Batch(w.model, nsim=nsim, nthread=nthread)
        # Per-simulation model fields, set for each episode a simulation flies.
        self._ctrlrange = b.expand("actuator_ctrlrange")
        self._dynprm = b.expand("actuator_dynprm") if first.actuator.lag_s > 0.0 else None
        self.timestep = w.model.opt.timestep
        # Of the episode each simulation flies: dm_control's step limit, the turn-rate limit, and the most psi_dot can
        # change in one physics step.
        self.step_limit, self.turn_limit, self.max_change = np.zeros(nsim), np.zeros(nsim), np.zeros(nsim)
        self.qpos, self.qvel, self.ctrl, self.time = (b.bind(f) for f in ("qpos", "qvel", "ctrl", "time"))
        self.warning = b.warning[..., 1]  # (nsim, mjNWARNING) counters (mjWarningStat.number)
        self.yaw = w.dof_adr[2]
        # The fixed wing (its model is a group of its own): the activations hold the turn-rate command, the inner
        # loop's constants and the command's saturation (actrange, the bank limit's rate) are per simulation.
        self.layout = w.layout
        self.fixed_wing = w.layout.fixed_wing
        self.act = b.bind("act") if self.fixed_wing else None
        if self.fixed_wing:
            self._actrange = b.expand("actuator_actrange")
            self.autopilot = Autopilot(np.ones(nsim), np.zeros(nsim), np.zeros(nsim))

    def begin(self, scenarios: Sequence[Scenario], sims: np.ndarray, seeds: Sequence[int] | None = None) -> Kernel:
        """A kernel of these episodes, started and sensed on these simulations (ascending ids), which are reset
        first. `seeds`: the episodes' seeds when they are not their scenarios' (Kernel.reseed)."""
        for s in scenarios:
            if group_key(s) != self.key:
                raise ValueError(
                    f"scenario {s.name!r} cannot join this batch: its timestep, actuator lag or delay, "
                    f"or control period differ (world.dynamics_key {group_key(s)} != {self.key})"
                )
        b, w = self.batch, self.world
        b.reset(ids=sims)
        limit = np.array([s.actuator.max_yaw_accel for s in scenarios], dtype=float)
        self._ctrlrange[sims, w.actuator_yaw] = np.stack([-limit, limit], axis=1)
        if self._dynprm is not None:
            self._dynprm[sims, w.actuator_yaw, 0] = [s.actuator.lag_s for s in scenarios]
        self.step_limit[sims] = [step_limit(s, self.substeps * self.timestep) for s in scenarios]
        self.turn_limit[sims] = [world_module.turn_rate_limit(s) for s in scenarios]
        self.max_change[sims] = limit * self.timestep
        if self.fixed_wing:
            rate = np.array([world_module.turn_rate_limit(s) for s in scenarios], dtype=float)
            self._actrange[sims, w.actuator_yaw] = np.stack([-rate, rate], axis=1)
            fresh = Autopilot.of([s.uav for s in scenarios], self.timestep)
            for name in ("speed", "gain", "max_roll_rate"):
                getattr(self.autopilot, name)[sims] = getattr(fresh, name)
        # A rendered lane's camera renders the lane's own world (with its obstacles) at the lane's state.
        worlds = [world_module.build(s) if s.sensor.rendered else None for s in scenarios]
        kernel = Kernel(scenarios, self.slots, self.period, w.layout, worlds)
        if seeds is not None:
            kernel.reseed(seeds)
        qpos, qvel, ctrl, time = self.qpos, self.qvel, self.ctrl, self.time
        q, v, c = qpos[sims], qvel[sims], ctrl[sims]
        kernel.start(q, v, c)
        qpos[sims], qvel[sims], ctrl[sims], time[sims] = q, v, c, 0.0
        kernel.sense(q, v, time[sims], self.activations(sims))
        return kernel

    def activations(self, sims: np.ndarray) -> np.ndarray | None:
        """The rows of these simulations' actuator activations, for `Kernel.sense` (None: the unicycle needs none)."""
        return None if self.act is None else self.act[sims]

    def step(self, ids: np.ndarray | None, cols: slice | np.ndarray) -> mujoco.batch.SimulationError | None:
        """One control period of physics for the simulations `cols` (kernel lane order; `ids` the same ascending,
        None: all); substep by substep, the turn rate clamped, while a bank limit may bind (the same sequence as
        world.UavPhysics.step). A MuJoCo error is returned, not raised (`failures` reads it)."""
        b, qvel, yaw = self.batch, self.qvel, self.yaw
        if self.fixed_wing:
            return self._step_fixed_wing(ids, cols)
        turn_limit, max_change = self.turn_limit[cols], self.max_change[cols]
        try:
            if not world_module.may_reach_turn_limit(qvel[cols, yaw], turn_limit, max_change, self.substeps):
                b.step(ids=ids, nstep=self.substeps)
                return None
            for _ in range(self.substeps):
                b.step(ids=ids, nstep=1)
                qvel[cols, yaw] = world_module.clamp_turn_rate(qvel[cols, yaw], turn_limit)
        except mujoco.batch.SimulationError as exc:
            return exc
        return None

    def _step_fixed_wing(self, ids: np.ndarray | None, cols: slice | np.ndarray) -> mujoco.batch.SimulationError | None:
        """The fixed wing: its inner loop sets the servo targets before every physics step (world.autopilot_step,
        the sequence of world.UavPhysics)."""
        b, qpos, act, ctrl = self.batch, self.qpos, self.act, self.ctrl
        assert act is not None  # a fixed wing binds its activations
        autopilot = self.autopilot.take(cols)
        try:
            for _ in range(self.substeps):
                c = ctrl[cols]
                world_module.autopilot_step(self.layout, autopilot, qpos[cols], act[cols], c)
                ctrl[cols] = c
                b.step(ids=ids, nstep=1)
        except mujoco.batch.SimulationError as exc:
            return exc
        return None

    def failures(
        self, sims: np.ndarray, cols: slice | np.ndarray, errors: mujoco.batch.SimulationError | None
    ) -> tuple[np.ndarray | None, np.ndarray, list]:
        """Which lanes the last step broke (None: none), which of them by a non-finite state, and each lane's
        message (dm_control's, or the Task's for a non-finite state).

        In order of precedence: a MuJoCo error (the Batch call raised), a MuJoCo warning counter that rose
        (dm_control's check_invalid_state; an episode runs only while all its counters are 0), a non-finite state.
        """
        warning = self.warning
        warned = warning[cols]
        bad = Kernel.non_finite(self.qpos[cols], self.qvel[cols])
        if errors is None and not warned.any() and not bad.any():
            return None, bad, []
        messages: list[str | None] = [None] * len(sims)
        failed = np.zeros(len(sims), dtype=bool)
        if errors is not None:
            failed |= np.isin(sims, errors.ids)
            for j in np.flatnonzero(failed):
                messages[j] = self.batch.error(int(sims[j])) or str(errors)
        new = warned.any(axis=1) & ~failed
        for j in np.flatnonzero(new):
            names = np.compress(warned[j] > 0, _WARNING_NAMES[: warning.shape[1]])
            messages[j] = _INVALID_PHYSICS_STATE.format(warning_names=", ".join(names))
        failed |= new
        non_finite = bad & ~failed
        for j in np.flatnonzero(non_finite):
            messages[j] = NON_FINITE
        failed |= non_finite
        return (failed if failed.any() else None), non_finite, messages
