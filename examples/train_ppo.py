"""Train PPO on a short task, then compare it with the three steering laws on the same seeds.

    pip install -e '.[rl]'      # stable-baselines3 and torch (pyproject.toml: install torch's CPU wheel)
    python examples/train_ppo.py [--task two_obstacles_short_disturbed] [--steps 300000] [--envs 8]
                                 [--engine vector|single] [--eval-seeds 32] [--out logs/ppo] [--seed 0]
                                 [--threads 1]

Training: stable-baselines3's PPO (MlpPolicy, 2 x 64) on `--envs` lanes of the task's Gymnasium environment (flat
observation, normalised action), the observations and rewards normalised by `VecNormalize`. `--engine vector` (the
default) steps the lanes on the batched engine (uav_mj.rl.vector_env, one mujoco.batch lockstep) through a small
adapter to SB3's VecEnv API; `--engine single` uses SB3's DummyVecEnv of single environments. Both fly the same
episodes for the same seeds. Every reset of a lane draws a new episode seed, so a disturbed task shows the agent a
new realisation each time.

Evaluation: episode seeds EVAL_SEED0 .. EVAL_SEED0 + eval_seeds - 1 (never drawn in training, whose seeds are
63-bit random numbers), the same for every policy: PPO acts deterministically in `UavEnv` (reset(seed=k)), the laws
fly `run_batch` with `Scenario.seed = k` (the same episode: uav_mj.rl.episodes). Each episode's record becomes a row
of the campaign's metric columns (`tasks.campaign.episode.metrics_row`), and the rows are summarised as a campaign
table is (`tasks.campaign.summarize`: rates with Wilson intervals, clearance, path excess, paired differences against
the expansion-rate law on the same seeds).

Writes OUT/ppo_<task>.zip and OUT/vecnormalize_<task>.pkl (the policy and its normaliser), OUT/comparison.csv (one
row per policy and seed) and OUT/comparison.md (the table, the training time and steps), and prints the table.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from anywhere in a checkout
    sys.path.insert(0, str(ROOT))

import tasks.gym_envs  # noqa: E402  (registers the ids)
from controllers.registry import LAWS, PAPER_LAWS  # noqa: E402
from tasks.campaign.episode import metrics_row  # noqa: E402
from tasks.campaign.results import _cell  # noqa: E402
from tasks.campaign.summarize import render, summarize  # noqa: E402
from tasks.registry import LEARNING, get_task  # noqa: E402
from uav_mj.batch import run_batch  # noqa: E402
from uav_mj.rl.env import UavEnv  # noqa: E402

EVAL_SEED0 = 10_000


def parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="examples/train_ppo.py", description=__doc__.splitlines()[0])
    p.add_argument(
        "--task",
        default="two_obstacles_short_disturbed",
        choices=sorted(LEARNING),
        help="a short task for learning (tasks/learning.py)",
    )
    p.add_argument("--steps", type=int, default=300_000, help="training environment steps")
    p.add_argument("--envs", type=int, default=8, help="training environments (lanes)")
    p.add_argument(
        "--engine",
        choices=("vector", "single"),
        default="vector",
        help="vector: the batched vector environment; single: DummyVecEnv of single environments",
    )
    p.add_argument("--eval-seeds", type=int, default=32, help="evaluation episodes per policy")
    p.add_argument("--seed", type=int, default=0, help="seed of PPO and of the training environments")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--out", type=Path, default=Path("logs/ppo"), help="output folder")
    args = p.parse_args(argv)
    for name in ("steps", "envs", "eval_seeds", "threads"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} = {getattr(args, name)} is invalid: must be >= 1")
    return args


def lockstep_vec_env(env_id: str, n: int):
    """The batched vector environment under SB3's VecEnv API. SB3 resets a lane in the step its episode ends (the
    last observation in its info), so the ended lanes are reset at once with `reset_mask`: each draws its next
    episode from its own np_random, as the next-step autoreset would."""
    from stable_baselines3.common.vec_env import VecEnv

    class LockstepVecEnv(VecEnv):
        def __init__(self) -> None:
            self.env = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", flatten=True)
            super().__init__(n, self.env.single_observation_space, self.env.single_action_space)

        def reset(self):
            obs, _ = self.env.reset(seed=None if all(s is None for s in self._seeds) else list(self._seeds))
            self._reset_seeds()
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.asarray(actions, dtype=np.float32).reshape(n, 1)

        def step_wait(self):
            obs, rewards, terminated, truncated, _ = self.env.step(self._actions)
            done = terminated | truncated
            infos: list[dict[str, Any]] = [{} for _ in range(n)]
            if done.any():
                for i in np.flatnonzero(done):
                    infos[i] = {
                        "terminal_observation": obs[i].copy(),
                        "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                    }
                fresh, _ = self.env.reset(options={"reset_mask": done})
                obs[done] = fresh[done]
            return obs, rewards.astype(np.float32), done, infos

        def close(self) -> None:
            self.env.close()

        def get_attr(self, attr_name, indices=None):
            return [getattr(self.env, attr_name)] * len(list(self._get_indices(indices)))

        def set_attr(self, attr_name, value, indices=None) -> None:
            setattr(self.env, attr_name, value)

        def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
            raise NotImplementedError(f"{method_name}: the lanes are one environment")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(list(self._get_indices(indices)))

    return LockstepVecEnv()


def train(args: argparse.Namespace):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(args.threads)
    env_id = tasks.gym_envs.env_id(args.task)
    if args.engine == "vector":
        lanes = lockstep_vec_env(env_id, args.envs)
        lanes.seed(args.seed)
    else:
        lanes = make_vec_env(lambda: gymnasium.make(env_id, flatten=True), n_envs=args.envs, seed=args.seed)
    venv = VecNormalize(lanes, norm_obs=True, norm_reward=True, gamma=0.99)
    n_steps = max(16, min(256, args.steps // args.envs))
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=min(256, n_steps * args.envs),
        n_epochs=10,
        learning_rate=3e-4,
        gamma=0.99,
        gae_lambda=0.95,
        clip_range=0.2,
        ent_coef=0.0,
        policy_kwargs=dict(net_arch=[64, 64], log_std_init=-1.0),
        seed=args.seed,
        verbose=0,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    elapsed = time.perf_counter() - start
    venv.training = False  # freeze the normaliser for evaluation
    return model, venv, elapsed


def ppo_records(model, venv, task: str, seeds: list[int]) -> list:
    env = UavEnv(get_task(task), flatten=True)
    records = []
    for k in seeds:
        obs, _ = env.reset(seed=k)
        while True:
            action, _ = model.predict(venv.normalize_obs(obs[None]), deterministic=True)
            obs, _, terminated, truncated, info = env.step(action[0])
            if terminated or truncated:
                records.append(info["record"])
                break
    env.close()
    return records


def law_records(task: str, seeds: list[int]) -> dict[str, list]:
    scenario = get_task(task)
    return {
        name: run_batch([replace(scenario, seed=k) for k in seeds], (law, law.Params()))
        for name, law in ((n, LAWS[n]) for n in PAPER_LAWS)
    }  # the paper's three laws


def rows_of(policy: str, task: str, seeds: list[int], records: list) -> list[dict[str, str]]:
    return [
        {
            "generator": task,
            "level": "as-is",
            "law": policy,
            "seed": str(k),
            **{c: _cell(v) for c, v in metrics_row(r).items()},
        }
        for k, r in zip(seeds, records)
    ]


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    model, venv, elapsed = train(args)
    model.save(args.out / f"ppo_{args.task}.zip")
    venv.save(str(args.out / f"vecnormalize_{args.task}.pkl"))
    seeds = list(range(EVAL_SEED0, EVAL_SEED0 + args.eval_seeds))
    rows = rows_of("ppo", args.task, seeds, ppo_records(model, venv, args.task, seeds))
    for name, records in law_records(args.task, seeds).items():
        rows += rows_of(name, args.task, seeds, records)
    with open(args.out / "comparison.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    table = render(summarize(rows), markdown=True)
    text = (
        f"# PPO against the steering laws on {args.task}\n\nPPO trained {args.steps} steps on {args.envs} "
        f"{'lanes of the vector environment' if args.engine == 'vector' else 'single environments'} in "
        f"{elapsed:.0f} s ({args.steps / elapsed:.0f} steps/s, {args.threads} torch thread(s)); "
        f"evaluated with the laws on episode seeds {seeds[0]}..{seeds[-1]}.\n\n{table}\n"
    )
    (args.out / "comparison.md").write_text(text, encoding="utf-8")
    print(text)
    success = {
        law: float(np.mean([r["success"] == "true" for r in rows if r["law"] == law])) for law in ("ppo", *PAPER_LAWS)
    }
    return {"out": args.out, "train_s": elapsed, "success": success, "rows": rows}


if __name__ == "__main__":
    main()
