"""The dm_control Task: one UAV among cylinders, flying toward a goal.

Action: the yaw angular acceleration command psi_ddot (rad/s^2), clipped to the actuator's limit — or, when the Task
wraps a steering policy, an empty action and the policy computes psi_ddot from the latest observation. Both run the
same code below, so the wrapped and the open environment cannot drift apart.

Termination: goal reached or collision (discount 0); the time limit is the Environment's (discount 1). A diverged
state raises dm_control's `PhysicsError` (MuJoCo's warning counters are checked after every control step; the model
disables MuJoCo's silent auto-reset), which the episode loop reports as the outcome `physics_error`.

Reward (for RL users), per control step:
    progress = (d_g before - d_g after) / (airspeed * period)   in [-1, 1]
    reward   = progress - 1 (while inside any obstacle's safety zone) + 100 (goal reached) - 100 (collision)
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Callable

import numpy as np
from dm_control.rl import control
from dm_env import specs

from uav_mj.expansion import FiniteDifference
from uav_mj.geometry import segment_distance, wrap_angle
from uav_mj.observation import Observation, SteeringTerms, observation_spec
from uav_mj.scenario import Scenario
from uav_mj.sensors import SensorReading, geometric
from uav_mj.world import World

Policy = Callable[[Observation], SteeringTerms]

REACHED_GOAL, COLLISION, TIMEOUT, PHYSICS_ERROR = "reached_goal", "collision", "timeout", "physics_error"
OUTCOMES = (REACHED_GOAL, COLLISION, TIMEOUT, PHYSICS_ERROR)
GOAL_BONUS, COLLISION_PENALTY, SAFETY_PENALTY = 100.0, 100.0, 1.0


class UavTask(control.Task):
    def __init__(self, scenario: Scenario, world: World, policy: Policy | None = None) -> None:
        self.scenario = scenario
        self.world = world
        self.policy = policy
        self._n = len(world.obstacle_names)
        self._slots = scenario.slots
        self._goal = np.asarray(scenario.goal.position, dtype=float)
        self._limit = scenario.actuator.max_yaw_accel
        self._estimator = FiniteDifference(self._n, scenario.sim.control_period_s)
        self._assumed = np.zeros(self._slots)
        self._assumed[: self._n] = world.obstacle_assumed_radius
        self._safety_distance = world.obstacle_radius + scenario.uav.safety_radius
        self._collision_distance = world.obstacle_radius + scenario.uav.radius

    # -- what the episode loop reads after each step -------------------------------------------------------------
    outcome: str | None
    reading: SensorReading
    width_rate: np.ndarray          # (N,) estimated theta_dot
    observation: Observation
    position: np.ndarray            # (2,) m, UAV centre
    commanded: float                # psi_ddot asked for in the last step (rad/s^2)
    applied: float                  # psi_ddot applied (clipped to the actuator limit)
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
        physics.forward()
        self.outcome = None
        self.commanded = self.applied = 0.0
        self.terms = None
        self._estimator.reset()
        self.position = self._position(physics)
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
        self.applied = commanded if np.isnan(commanded) else float(np.clip(commanded, -self._limit, self._limit))
        physics.data.ctrl[self.world.actuator_yaw] = self.applied

    def after_step(self, physics) -> None:
        state = np.concatenate([physics.data.qpos, physics.data.qvel])
        if not np.all(np.isfinite(state)):
            raise control.PhysicsError("non-finite state: qpos/qvel contain NaN or Inf")
        previous, self.position = self.position, self._position(physics)
        distance = segment_distance(previous, self.position, self.world.obstacle_xy)
        goal_before = float(np.hypot(*(self._goal - previous)))
        self._sense(physics)
        u = self.scenario.uav
        period = self.scenario.sim.control_period_s
        self._reward = (goal_before - float(self.observation.goal_distance)) / (u.speed * period)
        if np.any(distance < self._safety_distance):
            self._reward -= SAFETY_PENALTY
        if np.any(distance <= self._collision_distance):
            self.outcome = COLLISION
            self._reward -= COLLISION_PENALTY
        elif segment_distance(previous, self.position, self._goal[None])[0] <= self.scenario.goal.radius:
            self.outcome = REACHED_GOAL
            self._reward += GOAL_BONUS

    def _position(self, physics) -> np.ndarray:
        return physics.data.qpos[self.world.qpos_adr[:2]].copy()

    def _sense(self, physics) -> None:
        w = self.world
        qvel = physics.data.qvel[w.dof_adr]
        self.reading = geometric(self.position, qvel[:2], w.obstacle_xy, w.obstacle_radius, self.scenario.sensor.range)
        self.width_rate = self._estimator.update(self.reading.width, self.reading.visible)
        self.observation = self._observe(physics.data.qpos[w.qpos_adr[2]], qvel[2])

    def _observe(self, heading: float, turn_rate: float) -> Observation:
        r, n, slots = self.reading, self._n, self._slots

        def slot(values: np.ndarray) -> np.ndarray:
            out = np.zeros(slots)
            out[:n] = values
            return out

        to_goal = self._goal - self.position
        return Observation(
            heading=np.array(wrap_angle(heading)), turn_rate=np.array(turn_rate),
            goal_bearing=np.array(np.arctan2(to_goal[1], to_goal[0])),
            goal_distance=np.array(np.hypot(to_goal[0], to_goal[1])),
            uav_radius=np.array(self.scenario.uav.radius),
            obstacle_visible=slot(r.visible.astype(float)), obstacle_bearing=slot(r.bearing),
            obstacle_width=slot(r.width), obstacle_width_rate=slot(self.width_rate),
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
