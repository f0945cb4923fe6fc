"""Batched lockstep evaluation: many episodes at once, real MuJoCo physics, the same records as `run_episode`.

`run_batch(scenarios, policies)` flies every scenario under its policy and returns one `EpisodeRecord` each, equal
to what `run_episode(make_environment(scenario, policy))` records — bit for bit (tests/test_batch.py checks it over
many random scenarios). The single-episode dm_control path stays the reference and the RL-facing API; this is the
fast path for campaigns that use the geometric sensor.

How: episodes that share the model's dynamics (`world.dynamics_key`: the timestep and the actuator limit —
obstacles are visual-only), the control period, the observation's slot count and whether obstacles move are one
*group*, stepped by one
`mujoco.batch.Batch` in lockstep, one `Batch.step(nstep=substeps)` per control period (MuJoCo's thread pool, no
Python per episode). Around it, per control period and vectorised over the group's running episodes in numpy: the
geometric sensor (`sensors.geometric`), the finite-difference estimator (`expansion.FiniteDifference`), the
steering laws (their `terms` take leading batch dims), the actuator limit, the collision and goal checks
(`geometry.segment_distance`; with moving obstacles `geometry.positions_at` and `relative_segment_distance`) and
the time limit — the very functions the single path calls, on arrays with a leading episode dim. An episode that
ends (goal, collision, time limit, physics error) drops out of the running set.

Scope: the undisturbed harness. A scenario with wind, actuator lag / delay / turn limit or sensor errors is rejected
(`unsupported`) — those run through `run_episode` until the batch models them too.

Physics errors are read per episode as dm_control reads them: any MuJoCo warning counter that rose during the step
(`Batch.warning`), or a non-finite state, ends that episode as `physics_error` with dm_control's message.

Memory: the records, (7 + 2 + 9 x slots) x 8 bytes per control step of each episode, held twice at the end (the
group's buffers, which grow in blocks as the episodes run, and the returned records); batch a big campaign in chunks
of scenarios.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence, Union

import mujoco
import mujoco.batch
import numpy as np

from uav_mj import world as world_module
from uav_mj.errors import InputError
from uav_mj.expansion import FiniteDifference
from uav_mj.geometry import positions_at, relative_segment_distance, segment_distance, wrap_angle
from uav_mj.observation import Observation, SteeringTerms
from uav_mj.record import EpisodeRecord
from uav_mj.scenario import Scenario
from uav_mj.sensor_errors import active as sensor_errors_active
from uav_mj.sensors import geometric
from uav_mj.task import COLLISION, NEAR_MARGIN_M, PHYSICS_ERROR, REACHED_GOAL, TIMEOUT

Policy = Callable[[Observation], SteeringTerms]
# A policy over observations with leading batch dims, or a (law, params) pair: any object with
# `terms(params, obs) -> SteeringTerms` (controllers.registry.Law) and its parameters.
PolicySpec = Union[Policy, tuple[Any, Any]]

# dm_control's message for a step that raised MuJoCo warnings (dm_control.mujoco.engine), reproduced exactly.
_INVALID_PHYSICS_STATE = "Physics state is invalid. Warning(s) raised: {warning_names}"
_WARNING_NAMES = list(mujoco.mjtWarning.__members__)
_NON_FINITE = "non-finite state: qpos/qvel contain NaN or Inf"   # uav_mj.task's backstop message

# Padding for groups whose scenarios have fewer obstacles than slots: never visible, never hit, finite values.
_PAD_XY, _PAD_RADIUS, _PAD_THRESHOLD = 1.0e12, 0.0, -1.0

# Record buffers grow by blocks of this many control steps, time-major (step, episode, ...): each control step writes
# contiguous rows, and memory follows the steps actually flown, not the time limit.
BLOCK_STEPS = 2048
_PER_STEP = ("time", "heading", "turn_rate", "commanded", "applied", "achieved", "damping_term", "goal_term",
             "wind_east", "wind_north")
_PER_SLOT = ("visible", "bearing", "width", "width_rate", "obstacle_terms",
             "true_distance", "true_bearing", "true_width", "true_width_rate")


def run_batch(scenarios: Sequence[Scenario], policies: PolicySpec | Sequence[PolicySpec],
              nthread: int = 1) -> list[EpisodeRecord]:
    """Fly every scenario to its end under its policy; one record per scenario, in order.

    `policies`: one for all scenarios, or one per scenario. A policy is a callable `Observation -> SteeringTerms`
    that accepts leading batch dims (every law's `policy(params)` does), or a `(law, params)` pair. Episodes with
    the same policy object (or an equal `(law, params)`) are evaluated by one vectorised call per control step.
    `nthread`: threads of the MuJoCo batch (default 1; 0: all CPUs); the results do not depend on it.
    """
    scenarios = list(scenarios)
    if _is_single(policies):
        policies = [policies] * len(scenarios)
    policies = list(policies)
    if len(policies) != len(scenarios):
        raise ValueError(f"got {len(scenarios)} scenarios but {len(policies)} policies: pass one policy, or one "
                         "per scenario")
    keys, fns = [], {}
    for spec in policies:
        key, fn = _policy(spec)
        keys.append(key)
        fns.setdefault(key, fn)
    for i, s in enumerate(scenarios):
        why = unsupported(s)
        if why is not None:
            raise InputError(f"scenarios[{i}] ({s.name!r}): {why} is not modelled by the batched path "
                             "yet; fly it with run_episode (uav_mj.episode)")
    groups: dict[tuple, list[int]] = {}
    for i, s in enumerate(scenarios):
        # Moving obstacles take the relative-motion code path (as in UavTask), so they form groups of their own.
        key = (world_module.dynamics_key(s), s.sim.control_period_s, s.slots, s.moving_obstacles)
        groups.setdefault(key, []).append(i)
    records: list[EpisodeRecord | None] = [None] * len(scenarios)
    for members in groups.values():
        group = _Group([scenarios[i] for i in members], [keys[i] for i in members], fns, nthread)
        for i, record in zip(members, group.run()):
            records[i] = record
    return records  # type: ignore[return-value]


def unsupported(scenario: Scenario) -> str | None:
    """The first configured feature the batched path does not model yet (as `field = value`), or None.

    The batch models the geometric camera read every control step with the paper's finite difference, and no
    disturbance.
    """
    a, sen = scenario.actuator, scenario.sensor
    checks = [("wind", scenario.wind.active, "configured"), ("actuator.lag_s", a.lag_s > 0.0, a.lag_s),
              ("actuator.delay_s", a.delay_s > 0.0, a.delay_s),
              ("actuator.max_bank_deg", a.max_bank_deg is not None, a.max_bank_deg),
              ("sensor errors", sensor_errors_active(sen), "configured"),
              ("sensor.size_prior_error_rel", sen.size_prior_error_rel != 0.0, sen.size_prior_error_rel),
              ("sensor.mode", sen.mode != "geometric", sen.mode),
              ("sensor.rate_hz", sen.rate_hz is not None, sen.rate_hz),
              ("sensor.estimator", sen.effective_estimator != "finite_difference", sen.effective_estimator)]
    for name, on, value in checks:
        if on:
            return f"{name} = {value}"
    return None


def _is_single(policies: Any) -> bool:
    if callable(policies):
        return True
    return isinstance(policies, tuple) and len(policies) == 2 and hasattr(policies[0], "terms")


def _policy(spec: PolicySpec) -> tuple[Any, Policy]:
    if callable(spec):
        return ("policy", id(spec)), spec
    if isinstance(spec, tuple) and len(spec) == 2 and hasattr(spec[0], "terms"):
        law, params = spec
        try:
            hash(params)
            key = ("law", law.terms, params)
        except TypeError:                       # unhashable parameters: this pair alone
            key = ("law", law.terms, id(params))
        return key, lambda obs, _terms=law.terms, _params=params: _terms(_params, obs)
    raise TypeError(f"a policy must be a callable Observation -> SteeringTerms or a (law, params) pair, got {spec!r}")


@dataclass
class _Lanes:
    """Per-episode constants of a group, (M, ...) arrays, re-sliced to the running episodes when one ends."""

    obstacle_xy: np.ndarray        # (M, S, 2) m, padded: the centres at t = 0
    velocity: np.ndarray           # (M, S, 2) m/s, constant (0 for standing obstacles and in padding)
    near_margin: np.ndarray        # (M,) m: UavTask's margin of the near test (NEAR_MARGIN_M + obstacle step)
    radius: np.ndarray             # (M, S) m, true (0 in padding)
    assumed: np.ndarray            # (M, S) m, size priors (0 in padding: the observation's empty slots)
    range_m: np.ndarray            # (M, S) m, sensing range (-1 in padding: never visible)
    collision: np.ndarray          # (M, S) m, obstacle radius + UAV radius (-1 in padding)
    goal: np.ndarray               # (M, 2) m
    goal_radius: np.ndarray        # (M,) m
    uav_radius: np.ndarray         # (M,) m
    limit: np.ndarray              # (M,) rad/s^2
    step_limit: np.ndarray         # (M,) control steps: dm_control's time_limit / control_timestep

    def take(self, rows: np.ndarray) -> _Lanes:
        return _Lanes(**{k: v[rows] for k, v in vars(self).items()})


class _Group:
    """Episodes sharing dynamics, control period and slot count: one Batch, stepped in lockstep."""

    def __init__(self, scenarios: list[Scenario], keys: list[Any], fns: dict[Any, Policy], nthread: int) -> None:
        self.scenarios = scenarios
        self.keys = keys
        self.fns = fns
        m = len(scenarios)
        first = scenarios[0]
        self.slots = first.slots
        self.substeps = first.substeps
        # The dynamics model: the first scenario without its (visual-only) obstacles.
        self.world = world_module.build(replace(first, obstacles=(), sensor=replace(first.sensor, slots=None)))
        self.batch = mujoco.batch.Batch(self.world.model, nsim=m, nthread=nthread)
        timestep = self.world.model.opt.timestep
        period = self.substeps * timestep           # dm_control's control_timestep()
        self.period = first.sim.control_period_s
        # dm_control.rl.control.Environment: the episode ends once step_count >= time_limit / control_timestep.
        self.step_limit = np.array([s.time_limit_s / period for s in scenarios])
        self.moving = first.moving_obstacles
        self.lanes = self._lanes(scenarios)

    def _lanes(self, scenarios: list[Scenario]) -> _Lanes:
        m, slots = len(scenarios), self.slots
        xy = np.full((m, slots, 2), _PAD_XY)
        velocity = np.zeros((m, slots, 2))
        radius = np.full((m, slots), _PAD_RADIUS)
        assumed = np.zeros((m, slots))
        range_m = np.full((m, slots), _PAD_THRESHOLD)
        collision = np.full((m, slots), _PAD_THRESHOLD)
        for i, s in enumerate(scenarios):
            n = len(s.obstacles)
            if n:
                xy[i, :n] = [o.position for o in s.obstacles]
                velocity[i, :n] = [o.velocity for o in s.obstacles]
                radius[i, :n] = [o.radius for o in s.obstacles]
                assumed[i, :n] = [o.assumed_radius for o in s.obstacles]
                range_m[i, :n] = s.sensor.range
                collision[i, :n] = radius[i, :n] + s.uav.radius
        speed = np.hypot(velocity[..., 0], velocity[..., 1]).max(axis=1, initial=0.0)
        near_margin = NEAR_MARGIN_M + speed * self.period
        return _Lanes(obstacle_xy=xy, velocity=velocity, near_margin=near_margin, radius=radius, assumed=assumed,
                      range_m=range_m, collision=collision,
                      goal=np.array([s.goal.position for s in scenarios], dtype=float),
                      goal_radius=np.array([s.goal.radius for s in scenarios]),
                      uav_radius=np.array([s.uav.radius for s in scenarios]),
                      limit=np.array([s.actuator.max_yaw_accel for s in scenarios]),
                      step_limit=self.step_limit)

    # ---------------------------------------------------------------------------------------------------------
    def run(self) -> list[EpisodeRecord]:
        m, slots, w, b = len(self.scenarios), self.slots, self.world, self.batch
        self.blocks: list[dict[str, np.ndarray]] = []
        self.rows = np.zeros(m, dtype=int)
        self.outcome: list[str | None] = [None] * m
        self.error: list[str | None] = [None] * m

        qpos, qvel, ctrl, time = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl"), b.bind("time")
        warning = b.warning[..., 1]                  # (M, mjNWARNING) counters (mjWarningStat.number)
        ix, iy, iyaw = w.qpos_adr
        vx, vy, vyaw = w.dof_adr
        # UavTask.initialize_episode: start pose, velocity along the heading, servo targets; the rest as reset.
        heading = np.deg2rad([s.uav.heading_deg for s in self.scenarios])
        speed = np.array([s.uav.speed for s in self.scenarios])
        qpos[:, ix] = [s.uav.start[0] for s in self.scenarios]
        qpos[:, iy] = [s.uav.start[1] for s in self.scenarios]
        qpos[:, iyaw] = heading
        qvel[:, vx] = speed * np.cos(heading)
        qvel[:, vy] = speed * np.sin(heading)
        qvel[:, vyaw] = 0.0
        ctrl[:, w.actuator_airspeed] = speed
        ctrl[:, w.actuator_sideslip] = 0.0
        ctrl[:, w.actuator_yaw] = 0.0
        time[:] = 0.0

        active = np.arange(m)                        # running episodes, ascending
        cols = slice(None)                           # `active` as an index: a plain slice while all are running
        lanes = self.lanes
        estimator = FiniteDifference((m, slots), self.period)
        groups = self._policy_groups(active)
        position, observation, _, centres = self._sense(cols, lanes, estimator, qpos, qvel, time, k=0)
        k = 0
        while len(active):
            # -- steer (UavTask.before_step), one vectorised call per policy group
            if len(groups) == 1:
                terms = self.fns[groups[0][0]](observation)
                commanded, damping, goal_term = terms.total, terms.damping, terms.goal
                obstacle_terms = terms.obstacles
            else:
                commanded = np.empty(len(active))
                damping, goal_term = np.empty(len(active)), np.empty(len(active))
                obstacle_terms = np.empty((len(active), slots))
                for key, rows in groups:
                    terms = self.fns[key](_take(observation, rows))
                    commanded[rows], damping[rows], goal_term[rows] = terms.total, terms.damping, terms.goal
                    obstacle_terms[rows] = terms.obstacles
            # NaN passes through unclipped (MuJoCo flags it), as in the single path.
            applied = np.clip(commanded, -lanes.limit, lanes.limit)
            rec, r = self._row(k)
            rec["commanded"][r, cols] = commanded
            rec["applied"][r, cols] = applied
            rec["damping_term"][r, cols] = damping
            rec["goal_term"][r, cols] = goal_term
            rec["obstacle_terms"][r, cols] = obstacle_terms
            ctrl[cols, w.actuator_yaw] = applied
            rec["wind_east"][r, cols] = 0.0           # no wind (unsupported() rejects it)
            rec["wind_north"][r, cols] = 0.0
            turn_rate_before = qvel[cols, w.dof_adr[2]].copy()   # (a view while cols is a slice)

            # -- physics: one Batch call for the control period
            try:
                b.step(ids=None if isinstance(cols, slice) else active, nstep=self.substeps)
                errors = None
            except mujoco.batch.SimulationError as exc:
                errors = exc
            failed = self._failures(active, cols, errors, qpos, qvel, warning)
            if failed is None:   # UavTask.after_step: the mean psi_ddot flown (NaN when the step itself failed)
                rec["achieved"][r, cols] = (qvel[cols, w.dof_adr[2]] - turn_rate_before) / self.period
            else:
                ran = ~failed | self._non_finite     # a non-finite state fails in after_step, after `achieved`
                idx = active[ran]
                rec["achieved"][r, idx] = (qvel[idx, w.dof_adr[2]] - turn_rate_before[ran]) / self.period
            if failed is not None:
                for i in active[failed]:
                    self.outcome[i] = PHYSICS_ERROR
                    self.rows[i] = k + 1             # the command row of the failed step, no new state
                keep = ~failed
                active, lanes, position, centres = active[keep], lanes.take(keep), position[keep], centres[keep]
                cols = active
                estimator.select(np.flatnonzero(keep))
                groups = self._policy_groups(active)
                if not len(active):
                    break

            # -- sense the new state, then the Task's checks (UavTask.after_step) and the time limit
            previous, previous_centres = position, centres
            position, observation, distance_now, centres = self._sense(cols, lanes, estimator, qpos, qvel, time,
                                                                       k=k + 1)
            # The chord flown passes no closer to a centre than (distance at its end) - (its length): exact chord
            # distances only where that bound comes within NEAR_MARGIN_M of a threshold, as UavTask.after_step.
            chord = position - previous
            reach = np.hypot(chord[:, 0], chord[:, 1]) + lanes.near_margin
            collided = np.zeros(len(active), dtype=bool)
            near = np.flatnonzero((distance_now - lanes.collision <= reach[:, None]).any(axis=1))
            if len(near):
                if self.moving:
                    distance = relative_segment_distance(previous[near, None, :] - previous_centres[near],
                                                         position[near, None, :] - centres[near])
                else:
                    distance = segment_distance(previous[near], position[near], lanes.obstacle_xy[near])
                collided[near] = (distance <= lanes.collision[near]).any(axis=1)
            reached = np.zeros(len(active), dtype=bool)
            near = np.flatnonzero(~collided & (observation.goal_distance - lanes.goal_radius <= reach))
            if len(near):
                goal = segment_distance(previous[near], position[near], lanes.goal[near, None, :])[:, 0]
                reached[near] = goal <= lanes.goal_radius[near]
            done = collided | reached | ((k + 1) >= lanes.step_limit)
            k += 1
            if done.any():
                for j in np.flatnonzero(done):
                    i = active[j]
                    self.outcome[i] = COLLISION if collided[j] else REACHED_GOAL if reached[j] else TIMEOUT
                    self.rows[i] = k + 1
                keep = ~done
                active, lanes, position, centres = active[keep], lanes.take(keep), position[keep], centres[keep]
                observation = _take(observation, keep)
                cols = active
                estimator.select(np.flatnonzero(keep))
                groups = self._policy_groups(active)
        return [self._record(i) for i in range(m)]

    def _row(self, k: int) -> tuple[dict[str, np.ndarray], int]:
        """The record buffers holding control step k, and its row there (blocks are added as the episodes run)."""
        block, r = divmod(k, BLOCK_STEPS)
        if block == len(self.blocks):
            m, slots = len(self.scenarios), self.slots
            blk = {f: np.full((BLOCK_STEPS, m), np.nan) for f in _PER_STEP}
            blk.update({f: np.full((BLOCK_STEPS, m, slots), np.nan) for f in _PER_SLOT})
            blk["xy"] = np.full((BLOCK_STEPS, m, 2), np.nan)
            self.blocks.append(blk)
        return self.blocks[block], r

    def _failures(self, active, cols, errors, qpos, qvel, warning) -> np.ndarray | None:
        """Which running episodes the last step broke (None: none), with dm_control's / UavTask's messages.

        In order of precedence: a MuJoCo error (the Batch call raised), a MuJoCo warning counter that rose
        (dm_control's check_invalid_state; an episode runs only while all its counters are 0), a non-finite state.
        """
        warned = warning[cols]
        if errors is None and not warned.any() and np.isfinite(qpos[cols]).all() and np.isfinite(qvel[cols]).all():
            return None
        failed = np.zeros(len(active), dtype=bool)
        if errors is not None:
            failed |= np.isin(active, errors.ids)
            for i in active[failed]:
                self.error[i] = self.batch.error(int(i)) or str(errors)
        new = warned.any(axis=1) & ~failed
        for i in active[new]:
            names = np.compress(warning[i] > 0, _WARNING_NAMES[: warning.shape[1]])
            self.error[i] = _INVALID_PHYSICS_STATE.format(warning_names=", ".join(names))
        failed |= new
        non_finite = ~(np.isfinite(qpos[cols]).all(axis=1) & np.isfinite(qvel[cols]).all(axis=1)) & ~failed
        for i in active[non_finite]:
            self.error[i] = _NON_FINITE
        failed |= non_finite
        self._non_finite = non_finite
        return failed if failed.any() else None

    def _policy_groups(self, active: np.ndarray) -> list[tuple[Any, np.ndarray | None]]:
        """(policy key, rows of `active` it steers) per policy; rows None when one policy steers them all."""
        keys = [self.keys[i] for i in active]
        unique = list(dict.fromkeys(keys))
        if len(unique) == 1:
            return [(unique[0], None)]
        return [(key, np.array([j for j, k in enumerate(keys) if k == key], dtype=int)) for key in unique]

    def _sense(self, cols, lanes: _Lanes, estimator: FiniteDifference, qpos, qvel, time, k: int):
        """UavTask._sense + _observe for the running episodes (`cols`), and their state row k of the records."""
        w = self.world
        q, v = qpos[cols], qvel[cols]
        position = q[:, w.qpos_adr[:2]]
        if self.moving:
            centres = positions_at(lanes.obstacle_xy, lanes.velocity, time[cols])
            reading = geometric(position, v[:, w.dof_adr[:2]], centres, lanes.radius, lanes.range_m, lanes.velocity)
        else:
            centres = lanes.obstacle_xy
            reading = geometric(position, v[:, w.dof_adr[:2]], centres, lanes.radius, lanes.range_m)
        width_rate = estimator.update(reading.width, reading.visible)
        heading, turn_rate = q[:, w.qpos_adr[2]], v[:, w.dof_adr[2]].copy()   # q, v are views of the live state
        to_goal = lanes.goal - position
        observation = Observation(
            heading=wrap_angle(heading), turn_rate=turn_rate,
            goal_bearing=np.arctan2(to_goal[:, 1], to_goal[:, 0]),
            goal_distance=np.hypot(to_goal[:, 0], to_goal[:, 1]),
            uav_radius=lanes.uav_radius,
            obstacle_visible=reading.visible.astype(float), obstacle_bearing=reading.bearing,
            obstacle_width=reading.width, obstacle_width_rate=width_rate,
            obstacle_assumed_radius=lanes.assumed)
        rec, r = self._row(k)
        rec["time"][r, cols] = time[cols]
        rec["xy"][r, cols] = position
        rec["heading"][r, cols] = observation.heading
        rec["turn_rate"][r, cols] = turn_rate
        rec["visible"][r, cols] = reading.visible
        rec["bearing"][r, cols] = reading.bearing
        rec["width"][r, cols] = reading.width
        rec["width_rate"][r, cols] = width_rate
        rec["true_distance"][r, cols] = reading.true_distance
        rec["true_bearing"][r, cols] = reading.true_bearing
        rec["true_width"][r, cols] = reading.true_width
        rec["true_width_rate"][r, cols] = reading.true_width_rate
        return position, observation, reading.true_distance, centres

    def _record(self, i: int) -> EpisodeRecord:
        s, rows, n = self.scenarios[i], int(self.rows[i]), len(self.scenarios[i].obstacles)
        blocks = self.blocks[: (rows + BLOCK_STEPS - 1) // BLOCK_STEPS]
        cut = {k: np.concatenate([blk[k][:, i] for blk in blocks])[:rows] for k in (*_PER_STEP, "xy")}
        cut.update({k: np.concatenate([blk[k][:, i, :n] for blk in blocks])[:rows] for k in _PER_SLOT})
        cut["visible"] = cut["visible"] > 0.5
        # The geometric camera takes a frame every control step and renders no panorama (as in the single path).
        return EpisodeRecord(scenario=s, outcome=self.outcome[i], error=self.error[i], **cut,
                             sensed=np.ones(rows, dtype=bool), camera_time=np.array([]),
                             camera=np.zeros((0, 0, 0), dtype=np.uint8))


def _take(obs: Observation, rows: np.ndarray) -> Observation:
    return Observation(**{k: v[rows] for k, v in vars(obs).items()})
