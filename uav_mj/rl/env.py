"""The Gymnasium environment: the dm_control environment (uav_mj.env, the step kernel with one lane) under
Gymnasium's API. One implementation: it steps the same Task, so its episodes are those of `run_episode` and
`run_batch` for the same scenario and seed, bit for bit.

`UavEnv(scenario, slots=None, normalize_action=True, flatten=False, render_mode=None)`:
- `scenario`: a `Scenario`, a scenario file path, or a callable `episode seed -> Scenario` (a new world every reset;
  `slots` then required). Episode seeds: uav_mj.rl.episodes (`reset(seed=s)` flies episode seed s; `reset()` draws the
  next from `np_random`).
- spaces: uav_mj.rl.spaces (bounded float32; a Dict of shape-(1,) and shape-(slots,) arrays, or flat).
- reward: the Task's (`Kernel.judge`). `terminated`: goal reached, collision, or a physics error (MuJoCo's warning;
  reward 0, the last observation); `truncated`: the scenario's time limit (dm_control's rule).
- info: on reset `episode_seed` and `scenario` (the one flown); at an episode's end also `outcome`, `error`,
  `metrics` (uav_mj.outputs.metrics.evaluate) and `record` (the EpisodeRecord).
- `render_mode="rgb_array"`: a top-down map of the episode so far (uav_mj.rl.topdown).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from dm_control.rl import control

from uav_mj.env import make_environment
from uav_mj.errors import ValidationError
from uav_mj.kernel import PHYSICS_ERROR, TIMEOUT
from uav_mj.outputs.metrics import evaluate
from uav_mj.rl.episodes import Episodes, Source, check_seed
from uav_mj.rl.spaces import Converter, action_space, observation_space
from uav_mj.rl.topdown import draw
from uav_mj.scenario import Scenario, load_scenario

RENDER_MODES = ("rgb_array",)
RENDER_SIZE = (400, 600)  # px (height, width)


def check_options(options: dict[str, Any] | None, allowed: tuple[str, ...] = ()) -> dict[str, Any]:
    options = {} if options is None else options
    if not isinstance(options, dict):
        raise ValidationError("options", options, "must be a dict or None")
    for key in options:
        if key not in allowed:
            raise ValidationError(
                f"options.{key}",
                options[key],
                "unknown reset option; allowed: " + (", ".join(allowed) if allowed else "(none)"),
            )
    return options


def resolve(scenario: Source | str | Path) -> Source:
    return load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario


class UavEnv(gymnasium.Env):
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 20}

    def __init__(
        self,
        scenario: Source | str | Path,
        slots: int | None = None,
        normalize_action: bool = True,
        flatten: bool = False,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValidationError("render_mode", render_mode, "must be None or 'rgb_array'")
        for name, value in (("normalize_action", normalize_action), ("flatten", flatten)):
            if not isinstance(value, bool):
                raise ValidationError(name, value, "must be true or false")
        self.episodes = Episodes(resolve(scenario), slots)
        first = self.episodes.first
        self.render_mode = render_mode
        self.normalize_action = normalize_action
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / first.sim.control_period_s}
        self.observation_space = observation_space(self.episodes.slots, flatten)
        self.action_space = action_space(first.actuator.max_yaw_accel, normalize_action)
        self._convert = Converter(self.episodes.slots, flatten)
        self._env: control.Environment | None = None
        self._world: Scenario | None = None  # the scenario the dm_control environment was built for
        self._ended = True

    # -- Gymnasium API ------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        check_options(options)
        seed = None if seed is None else check_seed(seed)
        super().reset(seed=seed)
        scenario = self.episodes.draw(self.np_random, seed)
        if self._env is None or not self.episodes.fixed:  # a generated world is a new model
            self.close()
            self._env = make_environment(scenario)
        self._env.task.next_seed(scenario.seed)
        self._env.reset()
        self.scenario = scenario
        self._limit = scenario.actuator.max_yaw_accel
        self._ended, self._error = False, None
        self._track = [self._env.task.position.copy()]
        return self._observation(), {"episode_seed": scenario.seed, "scenario": scenario}

    def step(self, action):
        if self._ended:
            raise RuntimeError("step() after the episode ended (or before the first reset): call reset()")
        action = np.asarray(action, dtype=np.float64)
        if action.shape not in ((1,), ()):
            raise ValidationError(
                "action",
                action.tolist(),
                "must have shape (1,): psi_ddot, "
                + ("normalised to [-1, 1]" if self.normalize_action else "in rad/s^2"),
            )
        commanded = action.reshape(1) * self._limit if self.normalize_action else action.reshape(1)
        task = self._env.task
        try:
            timestep = self._env.step(commanded)
        except control.PhysicsError as exc:
            self._error = str(exc)
            self._ended = True
            return self._observation(), 0.0, True, False, self._final_info(PHYSICS_ERROR)
        self._track.append(task.position.copy())
        terminated = task.outcome is not None
        truncated = timestep.last() and not terminated
        self._ended = terminated or truncated
        info = self._final_info(task.outcome or TIMEOUT) if self._ended else {}
        return self._observation(), float(timestep.reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if self._env is None:
            raise RuntimeError("render() before the first reset(): there is no episode to draw")
        task = self._env.task
        return draw(
            self.scenario, np.array(self._track), float(task.observation.heading), task.obstacle_xy, RENDER_SIZE
        )

    def close(self) -> None:
        if self._env is not None:
            self._env.task.kernel.close()  # the rendered camera's GL context
            self._env.close()
            self._env = None

    # -- helpers ----------------------------------------------------------------------------------------------
    def _observation(self):
        return self._convert.space_value(self._convert.flat(self._env.task.kernel.observation)[0])

    def _final_info(self, outcome: str) -> dict[str, Any]:
        assert self._env is not None  # only called during an episode
        record = self._env.task.kernel.finish(0, outcome, self._error)
        return {
            "episode_seed": self.scenario.seed,
            "outcome": outcome,
            "error": self._error,
            "metrics": evaluate(record),
            "record": record,
        }
