"""The control step, written once, over lanes: arrays with a leading axis of episodes flown in lockstep.

    sense -> sensor errors -> estimate -> (law) -> actuator chain -> (physics) -> judge -> record row

Every front drives this one kernel, so no rule of an episode exists twice:
- the dm_control Task (`uav_mj.task`, one lane): dm_control steps the physics, checks MuJoCo's warnings and owns
  the time limit; the kernel does the rest;
- the batched runner (`uav_mj.batch`, many lanes on one `mujoco.batch.Batch`): the campaign default;
- the Gymnasium vector environment (`uav_mj.rl.vector_env`, the same Batch side, `uav_mj.lockstep`), whose lanes
  start a new episode when theirs ends (`extend`) and let the finished one go (`forget`).
A lane is one episode: its scenario's obstacles fill the first of `slots` obstacle slots, the rest is padding that
is never visible, never hit and has finite values. Every operation is elementwise over lanes (reductions run only
along the slot or window axis of one lane, in an order that trailing padding cannot change), so an episode's
numbers are bit-identical whether it flies alone or in any batch (tests/test_batch.py).

The kernel reads and writes the physics state through arrays the front passes in: qpos (M, nq), qvel (M, nv),
ctrl (M, nu) and time (M,), the rows of the running lanes. Between `command` and `finish_step` the front steps the
physics by one control period.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from time import perf_counter
from typing import Any, TypeGuard

import numpy as np

from uav_mj.disturbances.wind import WindField
from uav_mj.fixed_wing import bank_command
from uav_mj.geometry import positions_at, relative_segment_distance, wrap_angle
from uav_mj.observation import Observation, SteeringTerms
from uav_mj.outputs.record import EpisodeRecord, RecordBuffer
from uav_mj.scenario import Scenario, SensorSpec, Wind
from uav_mj.sensing.camera import Camera, SensorReading
from uav_mj.sensing.estimators import Estimators
from uav_mj.sensing.sensor_errors import SensorErrors
from uav_mj.sensing.sensor_errors import active as sensor_errors_active
from uav_mj.truth import Truth
from uav_mj.world import StateLayout, turn_rate_limit

REACHED_GOAL, COLLISION, TIMEOUT, PHYSICS_ERROR = "reached_goal", "collision", "timeout", "physics_error"
OUTCOMES = (REACHED_GOAL, COLLISION, TIMEOUT, PHYSICS_ERROR)
GOAL_BONUS, COLLISION_PENALTY, SAFETY_PENALTY = 100.0, 100.0, 1.0
# The chord flown in one step passes no closer to a centre than (distance from its end) - (its length); the exact
# chord distance is computed only when that bound comes within this margin (m) of a threshold, plus how far the
# obstacles move in a step. The margin dwarfs rounding, so the decisions are exactly those of computing it always.
NEAR_MARGIN_M = 1.0
NON_FINITE = "non-finite state: qpos/qvel contain NaN or Inf"
# Padding slots: far away (finite), radius 0, thresholds below any distance.
_PAD_XY, _PAD_THRESHOLD = 1.0e12, -1.0

Policy = Callable[[Observation], SteeringTerms]
# A policy over observations with leading lane dims, or a (law, params) pair: any object with
# `terms(params, obs) -> SteeringTerms` (controllers.registry.Law) and its parameters. A privileged policy (a
# callable with `privileged = True`, or a law with `privileged = True`) also takes the lanes' Truth:
# `policy(obs, truth)`, `law.terms(params, obs, truth)`.
PolicySpec = Policy | tuple[Any, Any]
# What `Steering` calls: a Policy, or a privileged one that also takes the lanes' Truth.
_LaneFn = Callable[..., SteeringTerms]


@dataclass
class Lanes:
    """Per-lane constants, (M, ...) arrays, re-sliced to the running lanes when one ends."""

    obstacle_xy: np.ndarray  # (M, S, 2) m, centres at t = 0
    velocity: np.ndarray  # (M, S, 2) m/s, constant (0 for standing obstacles and padding)
    radius: np.ndarray  # (M, S) m, true (0 in padding)
    assumed: np.ndarray  # (M, S) m, size priors given to laws, with the size-prior error (0 in padding)
    collision: np.ndarray  # (M, S) m, obstacle radius + UAV radius (-1 in padding)
    safety: np.ndarray  # (M, S) m, obstacle radius + safety radius (-1 in padding)
    near_margin: np.ndarray  # (M,) m
    goal: np.ndarray  # (M, 2) m
    goal_radius: np.ndarray  # (M,) m
    uav_radius: np.ndarray  # (M,) m
    limit: np.ndarray  # (M,) rad/s^2, actuator limit
    airspeed: np.ndarray  # (M,) m/s
    step_m: np.ndarray  # (M,) m, airspeed x control period: the reward's unit of progress
    start: np.ndarray  # (M, 2) m
    heading: np.ndarray  # (M,) rad, initial
    seed: np.ndarray  # (M,) episode seeds
    turn_limit: np.ndarray  # (M,) rad/s, coordinated-turn limit (inf without a bank limit): for privileged laws

    def take(self, rows: np.ndarray) -> Lanes:
        return Lanes(**{k: v[rows] for k, v in vars(self).items()})


def lanes(scenarios: Sequence[Scenario], slots: int, control_period_s: float) -> Lanes:
    m = len(scenarios)
    xy = np.full((m, slots, 2), _PAD_XY)
    velocity = np.zeros((m, slots, 2))
    radius, assumed = np.zeros((m, slots)), np.zeros((m, slots))
    collision, safety = np.full((m, slots), _PAD_THRESHOLD), np.full((m, slots), _PAD_THRESHOLD)
    for i, s in enumerate(scenarios):
        n = len(s.obstacles)
        if n:
            xy[i, :n] = [o.position for o in s.obstacles]
            velocity[i, :n] = [o.velocity for o in s.obstacles]
            radius[i, :n] = [o.radius for o in s.obstacles]
            assumed[i, :n] = [o.assumed_radius for o in s.obstacles]
            if s.sensor.size_prior_error_rel != 0.0:
                assumed[i, :n] *= 1.0 + s.sensor.size_prior_error_rel
            collision[i, :n] = radius[i, :n] + s.uav.radius
            safety[i, :n] = radius[i, :n] + s.uav.safety_radius
    speed = np.hypot(velocity[..., 0], velocity[..., 1]).max(axis=1, initial=0.0)
    return Lanes(
        obstacle_xy=xy,
        velocity=velocity,
        radius=radius,
        assumed=assumed,
        collision=collision,
        safety=safety,
        near_margin=NEAR_MARGIN_M + speed * control_period_s,
        goal=np.array([s.goal.position for s in scenarios], dtype=float).reshape(m, 2),
        goal_radius=np.array([s.goal.radius for s in scenarios], dtype=float),
        uav_radius=np.array([s.uav.radius for s in scenarios], dtype=float),
        limit=np.array([s.actuator.max_yaw_accel for s in scenarios], dtype=float),
        airspeed=np.array([s.uav.speed for s in scenarios], dtype=float),
        step_m=np.array([s.uav.speed * control_period_s for s in scenarios], dtype=float),
        start=np.array([s.uav.start for s in scenarios], dtype=float).reshape(m, 2),
        heading=np.deg2rad([s.uav.heading_deg for s in scenarios]).astype(float).reshape(m),
        seed=np.array([s.seed for s in scenarios], dtype=np.int64),
        turn_limit=np.array([turn_rate_limit(s) for s in scenarios], dtype=float).reshape(m),
    )


class Steering:
    """Which policy steers which lane: lanes with the same policy object (or an equal (law, params) pair) are
    steered by one vectorised call per control step.

    `privileged`: some running lane's policy takes the lanes' Truth; the front then passes `kernel.truth()` (built
    only then, so the other laws pay nothing). `seconds`: the wall time of each lane's law in the last call (s), a
    group's call time shared equally by its lanes: not deterministic, so it never enters the record's rows.
    """

    def __init__(self, policies: Sequence[PolicySpec]) -> None:
        self._fns: dict[Any, _LaneFn] = {}
        self._privileged: dict[Any, bool] = {}
        self._keys: list[Any] = []
        self._groups: list[tuple[Any, np.ndarray | None]] = []  # (key, its lanes; None: the only group, all lanes)
        self.seconds: np.ndarray | float = 0.0
        self.extend(policies)

    def _grouped(self) -> list[tuple[Any, np.ndarray | None]]:
        unique = list(dict.fromkeys(self._keys))
        self.privileged = any(self._privileged[key] for key in unique)
        if len(unique) == 1:
            return [(unique[0], None)]
        return [(key, np.array([j for j, k in enumerate(self._keys) if k == key], dtype=int)) for key in unique]

    def select(self, rows: np.ndarray) -> None:
        self._keys = [self._keys[i] for i in rows]
        self._groups = self._grouped() if self._keys else []

    def extend(self, policies: Sequence[PolicySpec]) -> None:
        """Append lanes steered by these policies."""
        for spec in policies:
            key, fn, privileged = _policy(spec)
            self._keys.append(key)
            self._fns.setdefault(key, fn)
            self._privileged.setdefault(key, privileged)
        self._groups = self._grouped()

    def __call__(self, observation: Observation, truth: Truth | None = None) -> SteeringTerms:
        if self.privileged and truth is None:
            raise ValueError("a privileged policy steers some lane: pass the lanes' truth (Kernel.truth())")
        if len(self._groups) == 1:
            key = self._groups[0][0]
            fn = self._fns[key]
            start = perf_counter()
            terms = fn(observation, truth) if self._privileged[key] else fn(observation)
            self.seconds = (perf_counter() - start) / len(self._keys)
            return terms
        m, slots = observation.obstacle_width.shape
        damping, goal, obstacles = np.empty(m), np.empty(m), np.empty((m, slots))
        seconds = np.empty(m)
        for key, rows in self._groups:
            assert rows is not None  # several groups: each has its lanes
            fn, obs = self._fns[key], observation.take(rows)
            start = perf_counter()
            if self._privileged[key]:
                assert truth is not None  # checked above
                terms = fn(obs, truth.take(rows))
            else:
                terms = fn(obs)
            seconds[rows] = (perf_counter() - start) / len(rows)
            damping[rows], goal[rows], obstacles[rows] = terms.damping, terms.goal, terms.obstacles
        self.seconds = seconds
        return SteeringTerms(damping=damping, goal=goal, obstacles=obstacles)


def is_single_policy(policies: Any) -> TypeGuard[PolicySpec]:
    return callable(policies) or (isinstance(policies, tuple) and len(policies) == 2 and hasattr(policies[0], "terms"))


def _policy(spec: PolicySpec) -> tuple[Any, _LaneFn, bool]:
    """(grouping key, the policy as a function, whether it takes the truth)."""
    if callable(spec):
        return ("policy", id(spec)), spec, bool(getattr(spec, "privileged", False))
    if isinstance(spec, tuple) and len(spec) == 2 and hasattr(spec[0], "terms"):
        law, params = spec
        try:
            hash(params)
            key = ("law", law.terms, params)
        except TypeError:  # unhashable parameters: this pair alone
            key = ("law", law.terms, id(params))
        if getattr(law, "privileged", False):
            return key, lambda obs, truth, _terms=law.terms, _params=params: _terms(_params, obs, truth), True
        return key, lambda obs, _terms=law.terms, _params=params: _terms(_params, obs), False
    raise TypeError(f"a policy must be a callable Observation -> SteeringTerms or a (law, params) pair, got {spec!r}")


def step_limit(scenario: Scenario, control_timestep_s: float) -> float:
    """dm_control's rule (rl.control.Environment): an episode ends once its step count reaches this."""
    return scenario.time_limit_s / control_timestep_s


class Kernel:
    """The control step of M lanes. Call order: `start`, `sense`; then per control step `command`, (the front steps
    the physics), `finish_step`, `sense`, `judge`. `select` drops lanes whose episode ended; `extend` adds lanes of
    new episodes, which then fly on from the kernel's current step with their own step counts."""

    # The running lanes' state as last sensed (set by `sense`, which every front calls right after `start`).
    position: np.ndarray  # (M, 2) m
    velocity: np.ndarray  # (M, 2) m/s, ground velocity
    centres: np.ndarray  # (M, S, 2) m, the obstacles' centres now
    observation: Observation
    reading: SensorReading
    # (position, centres, observation) of the state before (None until a step has been flown): what `judge` compares.
    _previous: tuple[np.ndarray, np.ndarray, Observation] | None
    wind_velocity: tuple[np.ndarray, np.ndarray]  # m/s, (east, north) over the next step

    def __init__(
        self,
        scenarios: Sequence[Scenario],
        slots: int,
        control_period_s: float,
        layout: StateLayout,
        worlds: Sequence[Any] | None = None,
    ) -> None:
        """`worlds[i]`: lane i's World with its obstacles, needed for a rendered camera only."""
        self.scenarios = list(scenarios)
        self.slots = slots
        self.period = control_period_s
        self.layout = layout
        self.lanes = lanes(self.scenarios, slots, control_period_s)
        self.camera = Camera(self.scenarios, slots, control_period_s, worlds)
        specs = [s.sensor for s in self.scenarios]
        # Components exist only when some lane configures them, so an undisturbed batch runs none of their code.
        self.ids = np.arange(len(self.scenarios))  # each running lane's episode (see `start`)
        self._errors = self._sensor_errors(specs) if any(sensor_errors_active(c) for c in specs) else None
        self._wind = (
            self._wind_field([s.wind for s in self.scenarios]) if any(s.wind.active for s in self.scenarios) else None
        )
        self._estimators = Estimators(specs, slots, self.camera.period_s)
        self.moving = bool(self.lanes.velocity.any())

    def _sensor_errors(self, specs: Sequence[Any]) -> SensorErrors:
        """Sensor errors for the running lanes (one spec each)."""
        return SensorErrors(
            specs,
            [len(self.scenarios[i].obstacles) for i in self.ids],
            self.slots,
            self.period,
            self.lanes.seed.tolist(),
        )

    def _wind_field(self, winds: Sequence[Any]) -> WindField:
        return WindField(winds, self.lanes.airspeed.tolist(), self.period, self.lanes.seed.tolist())

    # -- per episode ------------------------------------------------------------------------------------------
    def reseed(self, seeds: Sequence[int]) -> None:
        """Give the lanes new episode seeds before `start`: every random source of lane i then draws from
        seeds[i] (randomness.stream), and the records carry the scenarios with these seeds. What a front that draws
        a new realisation per reset calls (uav_mj.task, uav_mj.rl.vector_env)."""
        self.scenarios = [s if s.seed == seed else replace(s, seed=int(seed)) for s, seed in zip(self.scenarios, seeds)]
        self.lanes.seed = np.array([s.seed for s in self.scenarios], dtype=np.int64)

    def start(self, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray) -> None:
        """The initial state of every lane: at its start, flying along its heading at airspeed, in equilibrium
        with the air mass (ground velocity = air velocity + wind); every component reset with the lane's seed."""
        L, c, m = self.layout, self.lanes, len(self.scenarios)
        ix, iy, iyaw = L.qpos_adr
        vx, vy, vyaw = L.dof_adr
        qpos[:, ix], qpos[:, iy], qpos[:, iyaw] = c.start[:, 0], c.start[:, 1], c.heading
        cos, sin = np.cos(c.heading), np.sin(c.heading)
        qvel[:, vx], qvel[:, vy], qvel[:, vyaw] = c.airspeed * cos, c.airspeed * sin, 0.0
        ctrl[:, L.airspeed], ctrl[:, L.sideslip], ctrl[:, L.yaw] = c.airspeed, 0.0, 0.0
        self.k = np.zeros(m, dtype=int)  # each lane's control steps since its episode started
        self.step = 0  # the kernel's control steps (the record's rows)
        self.ids = np.arange(m)  # each running lane's episode, numbered in the order they started
        self.record = RecordBuffer(self.scenarios, self.slots)
        self.outcome: list[str | None] = [None] * m
        self._previous = None
        self.wind_velocity = (np.zeros(m), np.zeros(m))
        if self._wind is not None:
            self._wind.reset(c.seed.tolist())
            self._apply_wind(ctrl, cos, sin, c.start)
            qvel[:, vx] += self.wind_velocity[0]
            qvel[:, vy] += self.wind_velocity[1]
        if self._errors is not None:
            self._errors.reset(c.seed.tolist())
        self._estimators.reset()
        self.camera.reset()

    def sense(self, qpos: np.ndarray, qvel: np.ndarray, time: np.ndarray, act: np.ndarray | None = None) -> Observation:
        """Read the camera, apply the sensor errors, estimate theta_dot, observe; the state row of step k. `act`
        (M, na): the actuators' activations, needed by the fixed wing (its turn-rate command)."""
        L, c = self.layout, self.lanes
        if self.step:  # what `judge` compares with (the first sense of an episode has no state before)
            self._previous = (self.position, self.centres, self.observation)
        q, v = qpos[:, L.qpos_adr], qvel[:, L.dof_adr]
        self.position, velocity, yaw = q[:, :2], v[:, :2], q[:, 2]
        self.velocity = velocity
        self.centres = positions_at(c.obstacle_xy, c.velocity, time) if self.moving else c.obstacle_xy
        roll = None
        if L.fixed_wing:
            if act is None:
                raise ValueError("a fixed wing's sense needs the activations (act): its turn-rate command")
            roll = L.bank(qpos)
            self._vehicle = (roll, L.roll_rate_of(qvel), L.turn_rate_command(act))
        reading, frame = self.camera.read(
            qpos, self.position, velocity, yaw, self.centres, c.radius, c.velocity if self.moving else None, roll
        )
        if self._errors is not None:  # every control step, on the camera's (possibly held) frame
            reading = self._errors.apply(reading)
        self.reading, self.sensed = reading, frame
        self.width_rate = self._estimators.update(
            None if self.camera.every_step else frame, reading.width, reading.visible
        )
        to_goal = c.goal - self.position
        self.observation = Observation(
            heading=wrap_angle(yaw),
            turn_rate=v[:, 2],
            goal_bearing=np.arctan2(to_goal[:, 1], to_goal[:, 0]),
            goal_distance=np.hypot(to_goal[:, 0], to_goal[:, 1]),
            uav_radius=c.uav_radius,
            obstacle_visible=reading.visible.astype(float),
            obstacle_bearing=reading.bearing,
            obstacle_width=reading.width,
            obstacle_width_rate=self.width_rate,
            obstacle_assumed_radius=c.assumed.copy(),
        )
        self._write_state(time)
        return self.observation

    def truth(self) -> Truth:
        """Every running lane's true geometry now, for privileged laws (built on demand from the sensed state)."""
        rel = self.centres - self.position[:, None, :]
        return Truth(
            distance=np.hypot(rel[..., 0], rel[..., 1]),
            relative=rel,
            radius=self.lanes.radius,
            obstacle_velocity=self.lanes.velocity,
            velocity=self.velocity,
            turn_rate_limit=self.lanes.turn_limit,
        )

    def command(
        self,
        commanded: np.ndarray,
        terms: SteeringTerms | None,
        qvel: np.ndarray,
        ctrl: np.ndarray,
        law_seconds: np.ndarray | float | None = None,
    ) -> None:
        """The actuator chain's inputs for the next control period: psi_ddot clipped to the actuator's limit (NaN
        passes: MuJoCo flags it and the episode ends in physics_error), the servo targets with the wind (lag,
        delay and the bank limit act in the model). The command row of step k. `law_seconds`: the wall time of
        each lane's law for this command (Steering.seconds), summed per episode outside the rows."""
        L = self.layout
        if law_seconds is not None:
            self.record.add_law_seconds(self.ids, law_seconds)
        limit = self.lanes.limit
        applied = np.minimum(np.maximum(commanded, -limit), limit)  # np.clip's operations, without its dispatch
        ctrl[:, L.yaw] = applied
        if self._wind is not None:
            heading = self.observation.heading
            self._apply_wind(ctrl, np.cos(heading), np.sin(heading), self.position)
        self._turn_rate_before = qvel[:, L.dof_adr[2]].copy()
        blk, r = self.record.row(self.step)
        cols = self.record.cols
        blk["commanded"][r, cols], blk["applied"][r, cols] = commanded, applied
        blk["wind_east"][r, cols], blk["wind_north"][r, cols] = self.wind_velocity
        if terms is not None:
            blk["damping_term"][r, cols], blk["goal_term"][r, cols] = terms.damping, terms.goal
            blk["obstacle_terms"][r, self.record.flat] = self.record.obstacle_values(terms.obstacles)
        if len(self.record.sparse_lanes):  # big worlds: their state row waited for these terms
            self.record.sparse_terms(None if terms is None else terms.obstacles)

    def _apply_wind(self, ctrl: np.ndarray, cos: np.ndarray, sin: np.ndarray, position: np.ndarray) -> None:
        """Servo targets = airspeed + wind in the body frame, so the ground track is air velocity + wind."""
        L = self.layout
        assert self._wind is not None  # called only when some lane has wind
        wx, wy = self._wind.velocity(self.k, self.k * self.period, position, cos, sin)
        ctrl[:, L.airspeed] = self.lanes.airspeed + cos * wx + sin * wy
        ctrl[:, L.sideslip] = -sin * wx + cos * wy
        self.wind_velocity = (wx, wy)

    def finish_step(self, qvel: np.ndarray, ran: np.ndarray | None = None) -> None:
        """After the physics: the mean psi_ddot flown over the step (lanes that `ran`; None: all), then step k+1."""
        achieved = (qvel[:, self.layout.dof_adr[2]] - self._turn_rate_before) / self.period
        blk, r = self.record.row(self.step)
        if ran is None:
            blk["achieved"][r, self.record.cols] = achieved
        else:
            blk["achieved"][r, self.record.columns(self.ids[ran])] = achieved[ran]
        self.k = self.k + 1
        self.step += 1

    @staticmethod
    def non_finite(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """(M,) lanes whose state diverged to NaN or Inf (a backstop: MuJoCo's warnings usually fire first)."""
        return ~np.isfinite(qpos.sum(axis=1) + qvel.sum(axis=1))  # a NaN or Inf anywhere makes the sum so

    def judge(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(collided, reached, reward) per lane for the step just sensed.

        Collision and goal are decided on the straight chord flown over the step, relative to each obstacle (exact
        for the UAV's chord and an obstacle's constant velocity). Reward (for RL users):
            progress = (d_g before - d_g after) / (airspeed * period)   in [-1, 1]
            reward   = progress - 1 (inside any safety zone) + 100 (goal reached) - 100 (collision)
        """
        c = self.lanes
        assert self._previous is not None, "judge follows a step: command, finish_step, sense"
        previous, previous_centres, previous_obs = self._previous
        position, goal_distance, true_distance = (
            self.position,
            self.observation.goal_distance,
            self.reading.true_distance,
        )
        reward = (previous_obs.goal_distance - goal_distance) / c.step_m
        chord = position - previous
        reach = np.hypot(chord[:, 0], chord[:, 1]) + c.near_margin
        # Within reach of a safety zone or the goal circle at all? (Usually not: one test for both.)
        gap = np.minimum((true_distance - c.safety).min(axis=1), goal_distance - c.goal_radius)
        m = len(position)
        collided, reached = np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
        if not (gap <= reach).any():
            return collided, reached, reward
        near = ((true_distance - c.safety) <= reach[:, None]).any(axis=1)
        if near.any():
            near = np.flatnonzero(near)
            # The motion relative to each obstacle (its centre at the step's two ends).
            distance = relative_segment_distance(
                previous[near, None, :] - previous_centres[near], position[near, None, :] - self.centres[near]
            )
            reward[near] -= SAFETY_PENALTY * (distance < c.safety[near]).any(axis=1)
            collided[near] = (distance <= c.collision[near]).any(axis=1)
            reward[collided] -= COLLISION_PENALTY
        near = ~collided & (goal_distance - c.goal_radius <= reach)
        if near.any():
            near = np.flatnonzero(near)
            goal = c.goal[near]
            reached[near] = (
                relative_segment_distance(previous[near] - goal, position[near] - goal) <= c.goal_radius[near]
            )
            reward[reached] += GOAL_BONUS
        for j in np.flatnonzero(collided | reached):
            self.outcome[self.ids[j]] = COLLISION if collided[j] else REACHED_GOAL
        return collided, reached, reward

    def select(self, keep: np.ndarray) -> None:
        """Keep only these lanes (a boolean mask over the running lanes)."""
        rows = np.flatnonzero(keep)
        self.ids, self.k = self.ids[rows], self.k[rows]
        self.record.keep(self.ids)
        self.lanes = self.lanes.take(rows)
        self.camera.select(rows)
        self._estimators.select(rows)
        if self._errors is not None:
            self._errors.select(rows)
        if self._wind is not None:
            self._wind.select(rows)
        wx, wy = self.wind_velocity
        self.wind_velocity = (wx[rows], wy[rows])
        self._turn_rate_before = self._turn_rate_before[rows]
        self.position, self.centres, self.velocity = self.position[rows], self.centres[rows], self.velocity[rows]
        self.observation = self.observation.take(rows)
        self.reading = self.reading._replace(**{f: getattr(self.reading, f)[rows] for f in self.reading._fields})
        self.sensed, self.width_rate = self.sensed[rows], self.width_rate[rows]

    def extend(self, other: Kernel) -> None:
        """Append the lanes of `other`, a kernel of new episodes (same slots, period and layout) that has just
        started and sensed them, to the running lanes: they fly on in this kernel from its current step."""
        offset = len(self.scenarios)
        self.camera.extend(other.camera)
        self._estimators.extend(other._estimators)
        # A component that one side lacks is made neutral for that side's lanes (no error, no wind).
        # (Neutral for the running lanes only: episodes that ended have no lane.)
        for name, neutral in (
            ("_errors", lambda k: k._sensor_errors([SensorSpec()] * len(k.ids))),
            ("_wind", lambda k: k._wind_field([Wind()] * len(k.ids))),
        ):
            mine, theirs = getattr(self, name), getattr(other, name)
            if mine is None and theirs is None:
                continue
            if mine is None:
                mine = neutral(self)
            mine.extend(theirs if theirs is not None else neutral(other))
            setattr(self, name, mine)
        self.scenarios += other.scenarios
        self.lanes = Lanes(**{k: np.concatenate([v, getattr(other.lanes, k)]) for k, v in vars(self.lanes).items()})
        self.moving = self.moving or other.moving
        self.record.extend(other.record, self.step)
        self.ids = np.concatenate([self.ids, other.ids + offset])
        self.record.keep(self.ids)
        self.k = np.concatenate([self.k, other.k])
        self.outcome += other.outcome
        (wx, wy), (other_wx, other_wy) = self.wind_velocity, other.wind_velocity
        self.wind_velocity = (np.concatenate((wx, other_wx)), np.concatenate((wy, other_wy)))
        self.position = np.concatenate([self.position, other.position])
        self.centres = np.concatenate([self.centres, other.centres])
        self.velocity = np.concatenate([self.velocity, other.velocity])
        self.observation = Observation(*(np.concatenate([a, b]) for a, b in zip(self.observation, other.observation)))
        self.reading = SensorReading(*(np.concatenate([a, b]) for a, b in zip(self.reading, other.reading)))
        self.sensed = np.concatenate([self.sensed, other.sensed])
        self.width_rate = np.concatenate([self.width_rate, other.width_rate])

    def finish(self, episode: int, outcome: str, error: str | None = None) -> EpisodeRecord:
        """The record of an episode (numbered in the order the episodes started)."""
        return self.record.finish(episode, outcome, error)

    def forget(self, episodes: Sequence[int]) -> None:
        """These episodes ended and their records were taken: free what they hold (a kernel that takes new
        episodes without end keeps only what the running ones need)."""
        self.record.forget(episodes)
        for e in episodes:
            self.scenarios[e] = None  # type: ignore[call-overload]

    def close(self) -> None:
        self.camera.close()

    # -- the record rows ----------------------------------------------------------------------------------------
    def _write_state(self, time: np.ndarray) -> None:
        record = self.record
        blk, r = record.row(self.step)
        cols, flat, values, reading = record.cols, record.flat, record.obstacle_values, self.reading
        blk["time"][r, cols] = time
        blk["xy"][r, cols] = self.position
        blk["heading"][r, cols] = self.observation.heading
        blk["turn_rate"][r, cols] = self.observation.turn_rate
        blk["sensed"][r, cols] = self.sensed
        if self.layout.fixed_wing:  # the unicycle has no bank: its rows stay NaN
            roll, roll_rate, turn_command = self._vehicle
            blk["bank"][r, cols], blk["roll_rate"][r, cols] = roll, roll_rate
            blk["turn_rate_command"][r, cols] = turn_command
            blk["bank_command"][r, cols] = bank_command(turn_command, self.lanes.airspeed)
        per_obstacle = {
            "visible": reading.visible,
            "bearing": reading.bearing,
            "width": reading.width,
            "width_rate": self.width_rate,
            "true_distance": reading.true_distance,
            "true_bearing": reading.true_bearing,
            "true_width": reading.true_width,
            "true_width_rate": reading.true_width_rate,
        }
        for field, value in per_obstacle.items():
            blk[field][r, flat] = values(value)
        if len(record.sparse_lanes):  # big worlds: only the obstacles that matter (uav_mj.outputs.record)
            record.sparse_state(self.k, per_obstacle)
        self.record.rows[self.ids] = self.k + 1  # row k of each episode is its k-th state
        for i, panorama in self.camera.panoramas.items():
            self.record.add_panorama(int(self.ids[i]), float(time[i]), panorama)
