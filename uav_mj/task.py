"""The dm_control Task: one UAV among cylinders, flying toward a goal — the step kernel with one lane.

Action: the yaw angular acceleration command psi_ddot (rad/s^2), clipped to the actuator's limit — or, when the Task
wraps a steering policy, an empty action and the policy computes psi_ddot from the latest observation. Both run the
same kernel (uav_mj/kernel.py), as does the batched runner, so no front can drift from another.

dm_control's part: it steps the physics (`n_sub_steps` per control step), checks MuJoCo's warning counters after
every step (the model disables MuJoCo's silent auto-reset) and raises `PhysicsError`, which the episode loop reports
as the outcome `physics_error`, and owns the time limit (discount 1). Goal reached or collision end the episode
with discount 0. The reward is the kernel's (`Kernel.judge`).

Episode seeds (every random source of an episode draws from its seed, uav_mj.randomness): with `random=None` every
episode flies the scenario's own `seed` (the evaluation default: `run_episode` and `run_batch` fly the same episode);
with `random` an int or a `numpy.random.RandomState` (dm_control's convention, `Task.random`), each reset draws a
new episode seed from it. `next_seed(seed)` fixes the seed of the next reset (what the Gymnasium front uses).
"""

from __future__ import annotations

from collections import OrderedDict

import mujoco
import numpy as np
from dm_control.rl import control
from dm_env import specs

from uav_mj.kernel import (
    COLLISION,
    NON_FINITE,
    OUTCOMES,
    PHYSICS_ERROR,
    REACHED_GOAL,
    TIMEOUT,
    Kernel,
    Policy,
    Steering,
)
from uav_mj.observation import Observation, SteeringTerms, observation_spec
from uav_mj.randomness import episode_seed
from uav_mj.scenario import Scenario
from uav_mj.world import World

__all__ = ["UavTask", "Policy", "OUTCOMES", "REACHED_GOAL", "COLLISION", "TIMEOUT", "PHYSICS_ERROR"]


class UavTask(control.Task):
    def __init__(
        self,
        scenario: Scenario,
        world: World,
        policy: Policy | None = None,
        random: int | np.random.RandomState | None = None,
    ) -> None:
        self.scenario = scenario
        self.world = world
        self.policy = policy
        self._limit = scenario.actuator.max_yaw_accel
        # The rendered camera starts OpenGL here (GLUnavailableError).
        self.kernel = Kernel([scenario], scenario.slots, scenario.sim.control_period_s, world.layout, [world])
        self._steering = Steering([policy]) if policy is not None else None
        self._mocap_rows = np.flatnonzero(world.obstacle_mocap >= 0)
        self._mocap_ids = world.obstacle_mocap[self._mocap_rows]
        self._random = (
            random if random is None or isinstance(random, np.random.RandomState) else np.random.RandomState(random)
        )
        self._next_seed: int | None = None

    @property
    def random(self) -> np.random.RandomState | None:
        """dm_control's task generator: the episode seeds are drawn from it (None: the scenario's seed each time)."""
        return self._random

    def next_seed(self, seed: int) -> None:
        """The next reset flies this episode seed (then the rule above applies again)."""
        self._next_seed = seed

    # -- what the episode loop and users read after each step ----------------------------------------------------
    outcome: str | None
    observation: Observation  # the latest observation (what get_observation returns)
    terms: SteeringTerms | None  # the wrapped policy's terms for the last step (lane axis of one)

    @property
    def obstacle_xy(self) -> np.ndarray:
        """(N, 2) m: the obstacles' centres now."""
        return self.kernel.centres[0, : len(self.scenario.obstacles)]

    @property
    def position(self) -> np.ndarray:
        return self.kernel.position[0]

    def initialize_episode(self, physics) -> None:
        seed = (
            self._next_seed
            if self._next_seed is not None
            else (self.scenario.seed if self._random is None else episode_seed(self._random))
        )
        self._next_seed = None
        self.kernel.reseed([seed])
        d = physics.data
        # (1, n) views of the simulation's arrays: the kernel's one lane.
        self._qpos, self._qvel, self._ctrl, self._act = d.qpos[None], d.qvel[None], d.ctrl[None], d.act[None]
        self.kernel.start(self._qpos, self._qvel, self._ctrl)
        physics.forward()
        self.outcome = None
        self.terms = None
        self._reward = 0.0
        self._sense(physics)

    def before_step(self, action, physics) -> None:
        if self._steering is not None:
            # The policy sees what the environment returns (scalars as 0-d arrays): the laws' scalar fast paths
            # give the same bits as their array paths on a batch of lanes.
            truth = self.kernel.truth().lane(0) if self._steering.privileged else None
            self.terms = self._steering(self.observation, truth)
            commanded = np.reshape(self.terms.total, 1)
        else:
            action = np.asarray(action, dtype=float).reshape(-1)
            if action.shape != (1,):
                raise ValueError(f"action must have shape (1,) (psi_ddot in rad/s^2), got {action.shape}")
            commanded = action
        seconds = self._steering.seconds if self._steering is not None else None
        self.kernel.command(commanded, self.terms, self._qvel, self._ctrl, seconds)

    def after_step(self, physics) -> None:
        self.kernel.finish_step(self._qvel)
        # A backstop: dm_control's own check (MuJoCo's warnings) normally raises first, inside Physics.step.
        if self.kernel.non_finite(self._qpos, self._qvel)[0]:
            raise control.PhysicsError(NON_FINITE)
        self._sense(physics)
        _, _, reward = self.kernel.judge()
        self._reward = float(reward[0])
        self.outcome = self.kernel.outcome[0]

    def _sense(self, physics) -> None:
        self.kernel.sense(self._qpos, self._qvel, np.array([physics.data.time]), self._act)
        self.observation = self.kernel.observation.lane(0)
        if len(self._mocap_ids):
            # The moving obstacles' mocap bodies follow the kernel's centres, and the body poses at once (same qpos:
            # the vehicle's are recomputed bit for bit), so the MuJoCo state shows them where the sensor sees them.
            physics.data.mocap_pos[self._mocap_ids, :2] = self.kernel.centres[0, self._mocap_rows]
            mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)

    # -- dm_control interface --------------------------------------------------------------------------------------
    def action_spec(self, physics) -> specs.BoundedArray:
        shape = (0,) if self.policy is not None else (1,)
        return specs.BoundedArray(
            shape=shape, dtype=np.float64, minimum=-self._limit, maximum=self._limit, name="yaw_accel"
        )

    def observation_spec(self, physics) -> OrderedDict[str, specs.Array]:
        return observation_spec(self.scenario.slots)

    def get_observation(self, physics) -> OrderedDict[str, np.ndarray]:
        return self.observation.as_dict()

    def get_reward(self, physics) -> float:
        return self._reward

    def get_termination(self, physics) -> float | None:
        return 0.0 if self.outcome is not None else None
