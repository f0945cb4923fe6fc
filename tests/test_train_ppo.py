"""examples/train_ppo.py runs end to end on a few thousand steps (skipped without the `rl` extra): it trains, saves
the policy, flies PPO and the three laws on the same seeds and writes the comparison table."""

from __future__ import annotations

import csv
import runpy
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parents[1]


def test_train_ppo_trains_compares_and_writes(tmp_path):
    example = runpy.run_path(str(ROOT / "examples" / "train_ppo.py"), run_name="train_ppo")
    result = example["main"](
        ["--task", "two_obstacles_short", "--steps", "2048", "--envs", "2", "--eval-seeds", "2", "--out", str(tmp_path)]
    )
    assert (tmp_path / "ppo_two_obstacles_short.zip").exists()
    assert (tmp_path / "vecnormalize_two_obstacles_short.pkl").exists()
    with open(tmp_path / "comparison.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert sorted({r["law"] for r in rows}) == ["angular_width", "distance", "expansion_rate", "ppo"]
    assert all(sum(r["law"] == law for r in rows) == 2 for law in ("ppo", "distance"))
    assert {r["seed"] for r in rows} == {"10000", "10001"}
    assert all(r["outcome"] in ("reached_goal", "collision", "timeout") for r in rows)
    assert result["success"]["expansion_rate"] == 1.0  # the laws fly the short task
    table = (tmp_path / "comparison.md").read_text(encoding="utf-8")
    assert "ppo - expansion_rate" in table and "PPO trained 2048 steps on 2 lanes of the vector environment" in table


def test_the_sb3_adapter_of_the_vector_env_flies_the_single_envs_episodes():
    """SB3's DummyVecEnv of single environments and the example's adapter of the vector env: the same observations,
    rewards and dones step by step (resets in the step an episode ends, terminal observations included)."""
    import gymnasium
    from stable_baselines3.common.env_util import make_vec_env

    example = runpy.run_path(str(ROOT / "examples" / "train_ppo.py"), run_name="train_ppo")
    env_id = "uav_mj/TwoObstaclesShortDisturbed-v0"
    lanes = example["lockstep_vec_env"](env_id, 3)
    single = make_vec_env(lambda: gymnasium.make(env_id, flatten=True, max_episode_steps=None), n_envs=3)
    lanes.seed(4), single.seed(4)
    a, b = lanes.reset(), single.reset()
    assert (a == b).all()
    ends = 0
    for _t in range(420):
        actions = np.zeros((3, 1), np.float32)  # straight ahead: into the first cylinder
        (oa, ra, da, ia), (ob, rb, db, ib) = lanes.step(actions), single.step(actions)
        assert (oa == ob).all() and (ra == rb).all() and (da == db).all()
        for i in np.flatnonzero(da):
            assert (ia[i]["terminal_observation"] == ib[i]["terminal_observation"]).all()
            assert ia[i]["TimeLimit.truncated"] == ib[i]["TimeLimit.truncated"]
            ends += 1
    assert ends >= 3
