"""The Gymnasium environments (uav_mj.rl.env, tasks.gym_envs): Gymnasium's and stable-baselines3's checkers pass
with no warning on every registered id, the spaces hold what they say, the episode ends as the Task says
(terminated, truncated, info), the map is a real picture, bad input names the field, and the short learning tasks
are flyable by the three laws."""

from __future__ import annotations

import warnings
from dataclasses import replace

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tasks.gym_envs
from controllers.registry import LAWS
from tasks.learning import two_obstacles_short
from tasks.registry import LEARNING
from uav_mj.batch import run_batch
from uav_mj.errors import InputError, ValidationError
from uav_mj.outputs.metrics import EpisodeMetrics
from uav_mj.rl.env import UavEnv
from uav_mj.rl.topdown import GOAL, OBSTACLE, TRACK

SHORT = "uav_mj/TwoObstaclesShort-v0"
# Small worlds keep the generated ids' checks quick.
FIELD = dict(length_m=150.0, half_width_m=60.0, clear_radius_m=20.0, density_per_km2=400.0, slots=12)


def strict_check(env_id: str, **kwargs) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gymnasium.make(env_id, **kwargs)
        check_env(env.unwrapped)
        env.close()


@pytest.mark.parametrize(
    "env_id",
    sorted(i for i in tasks.gym_envs.IDS if i.split("/")[1] not in ("Scenario-v0", "RandomField-v0", "Generator-v0")),
)
def test_gymnasium_check_env_passes_with_no_warning_on_every_task(env_id):
    strict_check(env_id)


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("uav_mj/Scenario-v0", {"scenario": "tasks/scenarios/example.toml"}),
        ("uav_mj/Scenario-v0", {"scenario": two_obstacles_short, "flatten": True, "render_mode": "rgb_array"}),
        ("uav_mj/RandomField-v0", FIELD),
        ("uav_mj/Generator-v0", {"kind": "moving_cylinders", "count": 2.0, "slots": 2}),
    ],
)
def test_gymnasium_check_env_passes_on_files_and_generators(env_id, kwargs):
    strict_check(env_id, **kwargs)


@pytest.mark.parametrize("flatten", [False, True])
def test_stable_baselines3_check_env_passes_with_no_warning(flatten):
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    for env_id, kwargs in ((SHORT, {}), ("uav_mj/RandomField-v0", FIELD)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            env = gymnasium.make(env_id, flatten=flatten, **kwargs)
            sb3.check_env(env.unwrapped, warn=True)


def test_spaces_are_bounded_and_shaped_for_sb3():
    env = gymnasium.make(SHORT)
    space = env.observation_space
    assert set(space.spaces) == {
        "heading",
        "turn_rate",
        "goal_bearing",
        "goal_distance",
        "uav_radius",
        "obstacle_visible",
        "obstacle_bearing",
        "obstacle_width",
        "obstacle_width_rate",
        "obstacle_assumed_radius",
    }
    assert space["heading"].shape == (1,) and space["obstacle_width"].shape == (2,)
    assert all(np.isfinite(s.low).all() and np.isfinite(s.high).all() for s in space.spaces.values())
    assert env.action_space.low.tolist() == [-1.0] and env.action_space.high.tolist() == [1.0]
    raw = gymnasium.make(SHORT, normalize_action=False)
    assert raw.action_space.high.tolist() == [two_obstacles_short.actuator.max_yaw_accel]
    flat = gymnasium.make(SHORT, flatten=True)
    assert flat.observation_space.shape == (5 + 5 * 2,)


def test_the_normalised_action_is_the_limit_times_it():
    a, b = gymnasium.make(SHORT), gymnasium.make(SHORT, normalize_action=False, flatten=True)
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=1)
    for _ in range(40):
        oa, ra, *_ = a.step(np.array([0.25], np.float32))
        ob, rb, *_ = b.step(np.array([2.5], np.float32))
        assert ra == rb and np.array_equal(np.concatenate(list(oa.values())), ob)


def test_a_collision_terminates_with_the_outcome_and_metrics():
    env = gymnasium.make(SHORT)
    env.reset(seed=0)
    total, steps = 0.0, 0
    while True:  # straight ahead: the first cylinder is on the line
        obs, reward, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        total, steps = total + reward, steps + 1
        if terminated or truncated:
            break
    assert terminated and not truncated and info["outcome"] == "collision"
    assert isinstance(info["metrics"], EpisodeMetrics) and info["metrics"].outcome == "collision"
    assert len(info["record"].time) == steps + 1 and info["episode_seed"] == 0
    assert reward < -90.0  # the Task's -100 for the collision
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, np.float32))


def test_the_time_limit_truncates():
    short = replace(two_obstacles_short, sim=replace(two_obstacles_short.sim, time_limit_s=2.0))
    env = UavEnv(short)
    env.reset(seed=0)
    ends = [env.step(np.zeros(1, np.float32))[2:4] for _ in range(10)]
    assert ends == [(False, False)] * 9 + [(False, True)]


def test_the_map_is_a_picture_of_the_episode():
    env = gymnasium.make(SHORT, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(60):
        env.step(np.array([0.05], np.float32))
    image = env.render()
    assert image.shape == (400, 600, 3) and image.dtype == np.uint8
    colours = {tuple(c) for c in image.reshape(-1, 3)}
    assert {OBSTACLE, GOAL, TRACK} <= colours
    # The two cylinders: radius 20 m twice the area of radius 10 m, and more red than goal green.
    red = (image == OBSTACLE).all(axis=2)
    assert red.sum() > 4 * (image == GOAL).all(axis=2).sum()


def test_bad_input_names_the_field():
    with pytest.raises(ValidationError, match="render_mode"):
        gymnasium.make(SHORT, render_mode="human")
    with pytest.raises(ValidationError, match="slots"):
        gymnasium.make(SHORT, slots=1)  # two obstacles
    with pytest.raises(ValidationError, match="density_per_km2"):
        gymnasium.make("uav_mj/RandomField-v0", density_per_km2="many")
    with pytest.raises(ValidationError, match="no_such_param"):
        gymnasium.make("uav_mj/RandomField-v0", no_such_param=1.0)
    with pytest.raises(ValidationError, match="generator"):
        gymnasium.make("uav_mj/Generator-v0", kind="maze")
    with pytest.raises(InputError, match="does not exist"):
        gymnasium.make("uav_mj/Scenario-v0", scenario="no/such.toml")
    env = gymnasium.make(SHORT)
    with pytest.raises(ValidationError, match="options.start"):
        env.reset(options={"start": 1})
    with pytest.raises(ValidationError, match="seed"):
        env.reset(seed=-1)
    env.reset(seed=0)
    with pytest.raises(ValidationError, match="action"):
        env.step(np.zeros(2, np.float32))


def test_the_learning_tasks_are_flown_by_the_paper_laws():
    from controllers.registry import PAPER_LAWS

    for scenario in LEARNING.values():
        for law in (LAWS[name] for name in PAPER_LAWS):
            (record,) = run_batch([scenario], (law, law.Params()))
            assert record.outcome == "reached_goal", (scenario.name, law.name)
            assert 500 <= len(record.time) - 1 <= 650 < scenario.time_limit_s / scenario.sim.control_period_s
