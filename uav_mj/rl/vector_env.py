"""The Gymnasium vector environment on the batched engine: N lanes of the step kernel on one `mujoco.batch.Batch`
(uav_mj.lockstep), stepped in lockstep, with Gymnasium's default autoreset mode, next-step
(`metadata["autoreset_mode"] = AutoresetMode.NEXT_STEP`).

Lane i is sub-environment i, and its episodes are those of a `UavEnv` (uav_mj.rl.env) given the same seeds and
actions, bit for bit (tests/test_vector_env.py): `reset(seed=s)` seeds lane i with s + i (a list: one seed per
lane), and each lane draws its next episodes from its own `np_random`, exactly as `SyncVectorEnv` of N `UavEnv`s.

Next-step autoreset: the step on which a lane's episode ends returns its last observation with terminated or
truncated and the episode's info (`outcome`, `metrics`, `record`, ...); on the following `step` that lane ignores
its action and starts a new episode — its simulation is reset and a new kernel lane joins the running ones
(`Kernel.extend`, as the batched runner refills lanes) — returning the new episode's first observation, reward 0,
terminated and truncated False, and the reset info (`episode_seed`, `scenario`). `reset(options={"reset_mask": m})`
resets only the lanes in the boolean mask m. `max_episode_steps` (what `gymnasium.make_vec` passes on) truncates
as Gymnasium's `TimeLimit` does around a single environment.

Lanes must share a model structure and control period (`uav_mj.lockstep.group_key`); a generated world never
changes them (its obstacles are not part of the dynamics model).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from uav_mj.errors import ValidationError
from uav_mj.kernel import COLLISION, PHYSICS_ERROR, REACHED_GOAL, TIMEOUT, Kernel
from uav_mj.lockstep import Lockstep
from uav_mj.outputs.metrics import evaluate
from uav_mj.rl.env import RENDER_MODES, RENDER_SIZE, check_options, resolve
from uav_mj.rl.episodes import Episodes, Source, check_seed
from uav_mj.rl.spaces import Converter, action_space, observation_space, sizes
from uav_mj.rl.topdown import draw
from uav_mj.scenario import Scenario


class UavVectorEnv(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": list(RENDER_MODES), "render_fps": 20}

    def __init__(
        self,
        num_envs: int,
        scenario: Source | str | Path,
        slots: int | None = None,
        normalize_action: bool = True,
        flatten: bool = False,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        nthread: int = 1,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValidationError("num_envs", num_envs, "must be an integer >= 1")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValidationError("render_mode", render_mode, "must be None or 'rgb_array'")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) or max_episode_steps < 1
        ):
            raise ValidationError("max_episode_steps", max_episode_steps, "must be None or an integer >= 1")
        for name, value in (("normalize_action", normalize_action), ("flatten", flatten)):
            if not isinstance(value, bool):
                raise ValidationError(name, value, "must be true or false")
        self.episodes = Episodes(resolve(scenario), slots)
        first = self.episodes.first
        self.num_envs = n = num_envs
        self.render_mode = render_mode
        self.normalize_action = normalize_action
        self.max_episode_steps = max_episode_steps
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / first.sim.control_period_s}
        self.single_observation_space = observation_space(self.episodes.slots, flatten)
        self.single_action_space = action_space(first.actuator.max_yaw_accel, normalize_action)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._convert = Converter(self.episodes.slots, flatten)
        self._lockstep = Lockstep(first, n, self.episodes.slots, nthread)
        self._rngs: list[np.random.Generator | None] = [None] * n  # each lane's np_random, as a single env's
        self._kernel: Kernel | None = None
        self._sims = np.zeros(0, dtype=int)  # the sub-environment (= simulation) of each kernel lane
        # The latest observation of every sub-environment, flat.
        self._flat = np.zeros((n, sum(sizes(self.episodes.slots))), dtype=np.float32)
        self._scenarios: list[Scenario | None] = [None] * n
        self._limit = np.zeros(n)
        self._autoreset = np.zeros(n, dtype=bool)
        self._tracks: list[list[np.ndarray]] = [[] for _ in range(n)]

    # -- Gymnasium API ------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        options = check_options(options, ("reset_mask",))
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, (list, tuple)) and len(seed) == n:
            seeds = list(seed)
        else:
            raise ValidationError("seed", seed, f"must be None, an integer, or a list of {n} seeds (None or int)")
        seeds = [None if s is None else check_seed(s, f"seed[{i}]") for i, s in enumerate(seeds)]
        mask = options.get("reset_mask")
        if mask is None:
            mask = np.ones(n, dtype=bool)
        elif not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,) and mask.any()):
            raise ValidationError(
                "options.reset_mask", mask, f"must be a numpy bool array of shape ({n},) with at least one True"
            )
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        envs = np.flatnonzero(mask)
        if mask.all():
            self.close_extras()
        elif self._kernel is not None:
            self._drop(np.isin(self._sims, envs))
        infos = self._start(envs, [seeds[i] for i in envs], {})
        self._autoreset[envs] = False
        return self._convert.space_value(self._flat), infos

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._kernel is None:
            raise RuntimeError("step() before reset(): call reset() first")
        n, kernel, lockstep = self.num_envs, self._kernel, self._lockstep
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape not in ((n, 1), (n,)):
            raise ValidationError(
                "actions", list(actions.shape), f"must have shape ({n}, 1): one psi_ddot per sub-environment"
            )
        commanded = actions.reshape(n) * self._limit if self.normalize_action else actions.reshape(n)
        rewards = np.zeros(n)
        terminated, truncated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        restart = np.flatnonzero(self._autoreset)
        infos: dict[str, Any] = {}
        sims = self._sims
        if len(sims):
            qpos, qvel, ctrl, time = lockstep.qpos, lockstep.qvel, lockstep.ctrl, lockstep.time
            whole = len(sims) == n and bool((sims == np.arange(n)).all())
            cols: slice | np.ndarray = slice(None) if whole else sims
            c = ctrl[cols]
            kernel.command(commanded[sims], None, qvel[cols], c)
            ctrl[cols] = c
            errors = lockstep.step(None if whole else np.sort(sims), cols)
            failed, non_finite, messages = lockstep.failures(sims, cols, errors)
            kernel.finish_step(qvel[cols], None if failed is None else ~failed | non_finite)
            if failed is not None:  # a physics error: reward 0, the last observation (as the single env)
                terminated[sims[failed]] = True
                self._end(
                    np.flatnonzero(failed),
                    [PHYSICS_ERROR] * int(failed.sum()),
                    [messages[j] for j in np.flatnonzero(failed)],
                    infos,
                )
                sims = self._sims
            if len(sims):
                kernel.sense(qpos[sims], qvel[sims], time[sims], lockstep.activations(sims))
                collided, reached, reward = kernel.judge()
                rewards[sims] = reward
                observation, position = kernel.observation, kernel.position
                assert observation is not None and position is not None  # sense() set them
                self._flat[sims] = self._convert.flat(observation)
                if self.render_mode is not None:
                    for j, i in enumerate(sims):
                        self._tracks[i].append(position[j].copy())
                ended = collided | reached
                timeout = ~ended & (kernel.k >= lockstep.step_limit[sims])
                terminated[sims], truncated[sims] = ended, timeout
                if self.max_episode_steps is not None:  # gymnasium's TimeLimit: truncated even when terminated
                    truncated[sims] |= kernel.k >= self.max_episode_steps
                done = ended | truncated[sims]
                if done.any():
                    rows = np.flatnonzero(done)
                    self._end(
                        rows,
                        [COLLISION if collided[j] else REACHED_GOAL if reached[j] else TIMEOUT for j in rows],
                        [None] * len(rows),
                        infos,
                    )
        if len(restart):  # next-step autoreset: these lanes start their next episodes now
            infos = self._start(restart, [None] * len(restart), infos)
        self._autoreset = terminated | truncated
        return self._convert.space_value(self._flat), rewards, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            return None
        if self._kernel is None:
            raise RuntimeError("render() before the first reset(): there is no episode to draw")
        frames = []
        for i in range(self.num_envs):
            s, track = self._scenarios[i], np.array(self._tracks[i])
            assert s is not None  # every lane has an episode after reset()
            centres = np.array([o.position for o in s.obstacles], dtype=float).reshape(-1, 2)
            velocity = np.array([o.velocity for o in s.obstacles], dtype=float).reshape(-1, 2)
            centres = centres + velocity * (len(track) - 1) * s.sim.control_period_s
            heading = float(self._flat[i, 0])
            frames.append(draw(s, track, heading, centres, RENDER_SIZE))
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        if self._kernel is not None:
            self._kernel.close()
            self._kernel = None

    # -- lanes ------------------------------------------------------------------------------------------------
    def _start(self, envs: np.ndarray, seeds: list[int | None], infos: dict[str, Any]) -> dict[str, Any]:
        """New episodes on these sub-environments (ascending), drawn as a single env's reset draws them."""
        scenarios = []
        for i, seed in zip(envs.tolist(), seeds):
            if seed is not None or self._rngs[i] is None:
                self._rngs[i] = seeding.np_random(seed)[0]
            scenario = self.episodes.draw(self._rngs[i], seed)
            self._scenarios[i], self._limit[i] = scenario, scenario.actuator.max_yaw_accel
            scenarios.append(scenario)
            infos = self._add_info(infos, {"episode_seed": scenario.seed, "scenario": scenario}, i)
        fresh = self._lockstep.begin(scenarios, envs)
        observation, position = fresh.observation, fresh.position
        assert observation is not None and position is not None  # begin() senses the new lanes
        self._flat[envs] = self._convert.flat(observation)
        if self.render_mode is not None:
            for j, i in enumerate(envs):
                self._tracks[i] = [position[j].copy()]
        if self._kernel is None:
            self._kernel, self._sims = fresh, envs.copy()
        else:
            self._kernel.extend(fresh)
            self._sims = np.concatenate([self._sims, envs])
        return infos

    def _end(self, rows: np.ndarray, outcomes: list[str], errors: list[str | None], infos: dict[str, Any]) -> None:
        """The episodes of these kernel lanes ended: their final infos, and the lanes leave the kernel."""
        kernel = self._kernel
        assert kernel is not None  # lanes end only while episodes run
        for j, outcome, error in zip(rows.tolist(), outcomes, errors):
            i = int(self._sims[j])
            scenario = self._scenarios[i]
            assert scenario is not None
            record = kernel.finish(int(kernel.ids[j]), outcome, error)
            self._add_info(
                infos,
                {
                    "episode_seed": scenario.seed,
                    "outcome": outcome,
                    "error": error,
                    "metrics": evaluate(record),
                    "record": record,
                },
                i,
            )
        keep = np.ones(len(self._sims), dtype=bool)
        keep[rows] = False
        self._drop(~keep)

    def _drop(self, leaving: np.ndarray) -> None:
        """These kernel lanes (a mask) leave: their episodes are forgotten."""
        if not leaving.any():
            return
        kernel = self._kernel
        assert kernel is not None  # only running lanes leave
        gone = kernel.ids[leaving]
        kernel.select(~leaving)
        kernel.forget(gone.tolist())
        self._sims = self._sims[~leaving]
