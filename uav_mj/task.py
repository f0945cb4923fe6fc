"""The dm_control Task: one UAV among cylinders, flying toward a goal.

Action: the yaw angular acceleration command psi_ddot (rad/s^2), clipped to the actuator's limit — or, when the Task
wraps a steering policy, an empty action and the policy computes psi_ddot from the latest observation. Both run the
same code below, so the wrapped and the open environment cannot drift apart.

Disturbances (only when the scenario configures them): the wind is added, in the body frame, to the airspeed and
sideslip servo targets each control step (uav_mj/wind.py); sensor errors act on the camera's reading before the
estimator and the observation (uav_mj/sensor_errors.py); the yaw actuator chain lives in the model (world.py).

Termination: goal reached or collision (discount 0); the time limit is the Environment's (discount 1). A diverged
state raises dm_control's `PhysicsError` (MuJoCo's warning counters are checked after every control step; the model
disables MuJoCo's silent auto-reset), which the episode loop reports as the outcome `physics_error`.

Reward (for RL users), per control step:
    progress = (d_g before - d_g after) / (airspeed * period)   in [-1, 1]
    reward   = progress - 1 (while inside any obstacle's safety zone) + 100 (goal reached) - 100 (collision)
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Callable

import mujoco
import numpy as np
from dm_control.rl import control
from dm_env import specs

from uav_mj.expansion import make_estimator
from uav_mj.geometry import positions_at, relative_segment_distance, segment_distance, wrap_angle
from uav_mj.observation import Observation, SteeringTerms, observation_spec
from uav_mj.scenario import Scenario
from uav_mj.sensor_errors import SensorErrors, active as sensor_errors_active
from uav_mj.sensors import Camera, SensorReading
from uav_mj.wind import WindField
from uav_mj.world import World

Policy = Callable[[Observation], SteeringTerms]

REACHED_GOAL, COLLISION, TIMEOUT, PHYSICS_ERROR = "reached_goal", "collision", "timeout", "physics_error"
OUTCOMES = (REACHED_GOAL, COLLISION, TIMEOUT, PHYSICS_ERROR)
GOAL_BONUS, COLLISION_PENALTY, SAFETY_PENALTY = 100.0, 100.0, 1.0
# The chord flown in one step passes no closer to a centre than (distance from its end) - (its length); the exact
# chord distance is computed only when that bound comes within this margin (m) of a threshold. The margin dwarfs
# rounding, so the decisions are exactly those of computing it every step.
NEAR_MARGIN_M = 1.0


class UavTask(control.Task):
    def __init__(self, scenario: Scenario, world: World, policy: Policy | None = None) -> None:
        self.scenario = scenario
        self.world = world
        self.policy = policy
        self._n = len(world.obstacle_names)
        self._slots = scenario.slots
        self._goal = np.asarray(scenario.goal.position, dtype=float)
        self._goal_row = self._goal[None]   # (1, 2): the goal as the one centre of `segment_distance`
        self._goal_radius = scenario.goal.radius
        self._limit = scenario.actuator.max_yaw_accel
        self._range = scenario.sensor.range
        self._uav_radius = scenario.uav.radius
        self.camera = Camera(scenario, world)   # the rendered backend starts OpenGL here (GLUnavailableError)
        c = scenario.sensor
        self._estimator = make_estimator(c.effective_estimator, self._n, self.camera.period_s,
                                         window_s=c.estimator_window_s, process_noise=c.estimator_process_noise,
                                         width_noise_rad=c.effective_width_noise_rad)
        self._assumed = np.zeros(self._slots)
        self._assumed[: self._n] = world.obstacle_assumed_radius
        if scenario.sensor.size_prior_error_rel != 0.0:
            self._assumed[: self._n] *= 1.0 + scenario.sensor.size_prior_error_rel
        period = scenario.sim.control_period_s
        # Disturbances exist only when configured, so an undisturbed episode runs exactly the code it always did.
        self._wind = WindField(scenario.wind, scenario.uav.speed, period) if scenario.wind.active else None
        self._period, self._airspeed = period, scenario.uav.speed
        self._errors = (SensorErrors(scenario.sensor, self._n, period)
                        if sensor_errors_active(scenario.sensor) else None)
        self._safety_distance = world.obstacle_radius + scenario.uav.safety_radius
        self._collision_distance = world.obstacle_radius + scenario.uav.radius
        self._step_at_airspeed = scenario.uav.speed * scenario.sim.control_period_s   # m per control step
        # Moving obstacles: their centres follow positions_at(start, velocity, t), their mocap bodies follow them,
        # and the near test allows for how far they move in a step.
        self._moving = world.moving
        self._mocap_rows = np.flatnonzero(world.obstacle_mocap >= 0)
        self._mocap_ids = world.obstacle_mocap[self._mocap_rows]
        speeds = np.hypot(world.obstacle_velocity[:, 0], world.obstacle_velocity[:, 1])
        self._near_margin = NEAR_MARGIN_M + float(speeds.max(initial=0.0)) * period
        self._yaw_dof = int(world.dof_adr[2])
        # x, y, yaw, x_dot, y_dot, yaw_rate: where they sit in [qpos, qvel]
        self._uav_state = np.concatenate([world.qpos_adr, world.model.nq + world.dof_adr])

    # -- what the episode loop reads after each step -------------------------------------------------------------
    outcome: str | None
    reading: SensorReading
    width_rate: np.ndarray          # (N,) estimated theta_dot
    sensed: bool                    # the reading is a new camera frame (else the last one, held)
    observation: Observation
    position: np.ndarray            # (2,) m, UAV centre
    obstacle_xy: np.ndarray         # (N, 2) m, the obstacles' centres now
    commanded: float                # psi_ddot asked for in the last step (rad/s^2)
    applied: float                  # psi_ddot applied (clipped to the actuator limit)
    achieved: float                 # mean psi_ddot actually flown over the last step (after lag, delay, turn limit)
    wind_velocity: tuple[float, float]  # m/s, world: the wind applied over the last (or, after reset, next) step
    terms: SteeringTerms | None     # the wrapped policy's terms for the last step

    def initialize_episode(self, physics) -> None:
        u = self.scenario.uav
        heading = np.deg2rad(u.heading_deg)
        w = self.world
        physics.data.qpos[w.qpos_adr] = [u.start[0], u.start[1], heading]
        physics.data.qvel[w.dof_adr] = [u.speed * np.cos(heading), u.speed * np.sin(heading), 0.0]
        physics.data.ctrl[w.actuator_airspeed] = u.speed
        physics.data.ctrl[w.actuator_sideslip] = 0.0
        physics.data.ctrl[w.actuator_yaw] = 0.0
        self._k = 0
        self.wind_velocity = (0.0, 0.0)
        if self._wind is not None:
            self._wind.reset(self.scenario.seed)
            self._apply_wind(physics, float(heading), np.asarray(u.start, dtype=float))
            # Start in equilibrium with the air mass: ground velocity = air velocity + wind.
            physics.data.qvel[w.dof_adr[:2]] += self.wind_velocity
        if self._errors is not None:
            self._errors.reset(self.scenario.seed)
        physics.forward()
        self.outcome = None
        self.commanded = self.applied = self.achieved = 0.0
        self.terms = None
        self._estimator.reset()
        self.camera.reset()
        self.width_rate = np.zeros(self._n)
        self._reward = 0.0
        self._sense(physics)

    def before_step(self, action, physics) -> None:
        if self.policy is not None:
            self.terms = self.policy(self.observation)
            commanded = float(self.terms.total)
        else:
            action = np.asarray(action, dtype=float).reshape(-1)
            if action.shape != (1,):
                raise ValueError(f"action must have shape (1,) (psi_ddot in rad/s^2), got {action.shape}")
            commanded = float(action[0])
        self.commanded = commanded
        # NaN passes through unclipped: MuJoCo flags it (mjWARN_BADCTRL) and the episode ends in physics_error.
        self.applied = commanded if math.isnan(commanded) else min(max(commanded, -self._limit), self._limit)
        physics.data.ctrl[self.world.actuator_yaw] = self.applied
        self.achieved = math.nan
        self._turn_rate_before = float(physics.data.qvel[self._yaw_dof])
        if self._wind is not None:
            self._apply_wind(physics, float(self.observation.heading), self.position)

    def _apply_wind(self, physics, heading: float, position: np.ndarray) -> None:
        """Servo targets = airspeed + wind in the body frame, so the ground track is air velocity + wind."""
        w = self.world
        c, s = math.cos(heading), math.sin(heading)
        wx, wy = self._wind.velocity(self._k, self._k * self._period, position, c, s)
        ctrl = physics.data.ctrl
        ctrl[w.actuator_airspeed] = self._airspeed + c * wx + s * wy
        ctrl[w.actuator_sideslip] = -s * wx + c * wy
        self.wind_velocity = (wx, wy)

    def after_step(self, physics) -> None:
        # The previous observation's goal distance is d_g at the start of this step.
        previous, previous_xy = self.position, self.obstacle_xy
        goal_before = float(self.observation.goal_distance)
        self._k += 1
        self.achieved = (float(physics.data.qvel[self._yaw_dof]) - self._turn_rate_before) / self._period
        self._sense(physics)
        goal_after = float(self.observation.goal_distance)
        self._reward = (goal_before - goal_after) / self._step_at_airspeed
        chord = self.position - previous
        reach = math.hypot(chord[0], chord[1]) + self._near_margin
        if (self.reading.true_distance - self._safety_distance <= reach).any():
            # Near an obstacle's safety zone (which contains its collision zone): the exact chord distance, of the
            # motion relative to each obstacle when they move.
            distance = (relative_segment_distance(previous - previous_xy, self.position - self.obstacle_xy)
                        if self._moving else segment_distance(previous, self.position, self.obstacle_xy))
            if (distance < self._safety_distance).any():
                self._reward -= SAFETY_PENALTY
            if (distance <= self._collision_distance).any():
                self.outcome = COLLISION
                self._reward -= COLLISION_PENALTY
                return
        if (goal_after - self._goal_radius <= reach
                and segment_distance(previous, self.position, self._goal_row)[0] <= self._goal_radius):
            self.outcome = REACHED_GOAL
            self._reward += GOAL_BONUS

    def _sense(self, physics) -> None:
        state = np.concatenate((physics.data.qpos, physics.data.qvel))
        # A backstop: dm_control's own check (MuJoCo's warnings) normally raises first, inside Physics.step.
        if not np.isfinite(state).all():
            raise control.PhysicsError("non-finite state: qpos/qvel contain NaN or Inf")
        uav = state.take(self._uav_state)   # a fresh copy: x, y, yaw, x_dot, y_dot, yaw_rate
        self.position = uav[:2]
        if self._moving:
            self.obstacle_xy = positions_at(self.world.obstacle_xy, self.world.obstacle_velocity, physics.data.time)
            physics.data.mocap_pos[self._mocap_ids, :2] = self.obstacle_xy[self._mocap_rows]
            # The body poses follow at once (same qpos: the vehicle's are recomputed bit for bit), so the MuJoCo
            # state shows the obstacles where the sensor sees them.
            mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)
        else:
            self.obstacle_xy = self.world.obstacle_xy
        self.reading, self.sensed = self.camera.read(physics.data, self.position, uav[3:5], float(uav[2]),
                                                     self.obstacle_xy)
        if self._errors is not None:  # every control step, on the camera's (possibly held) frame
            self.reading = self._errors.apply(self.reading)
        # The estimate changes with each new frame and is held (as a fresh array) in between.
        self.width_rate = (self._estimator.update(self.reading.width, self.reading.visible) if self.sensed
                           else self.width_rate.copy())
        self.observation = self._observe(float(uav[2]), uav[5])

    def _slots_of(self, values: np.ndarray) -> np.ndarray:
        """Per-obstacle values (fresh each step) in the observation's fixed slots, zero-padded."""
        if self._slots == self._n:
            return values
        out = np.zeros(self._slots)
        out[: self._n] = values
        return out

    def _observe(self, heading: float, turn_rate: float) -> Observation:
        r = self.reading
        dx, dy = self._goal - self.position
        return Observation(
            heading=np.array(wrap_angle(heading)), turn_rate=np.array(turn_rate),
            goal_bearing=np.array(np.arctan2(dy, dx)), goal_distance=np.array(np.hypot(dx, dy)),
            uav_radius=np.array(self._uav_radius),
            obstacle_visible=self._slots_of(r.visible.astype(float)), obstacle_bearing=self._slots_of(r.bearing),
            obstacle_width=self._slots_of(r.width), obstacle_width_rate=self._slots_of(self.width_rate),
            obstacle_assumed_radius=self._assumed.copy())

    # -- dm_control interface --------------------------------------------------------------------------------------
    def action_spec(self, physics) -> specs.BoundedArray:
        shape = (0,) if self.policy is not None else (1,)
        return specs.BoundedArray(shape=shape, dtype=np.float64, minimum=-self._limit, maximum=self._limit,
                                  name="yaw_accel")

    def observation_spec(self, physics) -> OrderedDict[str, specs.Array]:
        return observation_spec(self._slots)

    def get_observation(self, physics) -> OrderedDict[str, np.ndarray]:
        return self.observation.as_dict()

    def get_reward(self, physics) -> float:
        return self._reward

    def get_termination(self, physics) -> float | None:
        return 0.0 if self.outcome is not None else None
