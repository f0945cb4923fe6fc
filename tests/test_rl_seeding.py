"""Seeding for learning: `reset(seed=s)` reproduces an episode, every `reset()` draws a new realisation of every
random source (turbulence, sensor noise, dropout, the generated world), the episode seed is the scenario's seed of
every other front (common random numbers), and the dm_control environment does the same through its task seed
(`make_environment(..., random=...)`), with dm_env's own conformance tests passing on it."""

from __future__ import annotations

from dataclasses import replace

import gymnasium
import numpy as np
from absl.testing import absltest
from dm_env import test_utils
from test_batch import assert_records_identical

import tasks.gym_envs  # noqa: F401
from tasks.generators import generate, make_params
from tasks.learning import two_obstacles_short, two_obstacles_short_disturbed
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.rl.env import UavEnv

DISTURBED = "uav_mj/TwoObstaclesShortDisturbed-v0"
STEPS = 80


def fly(env, steps: int = STEPS):
    """Observations and the record of the first `steps` steps under a fixed turn."""
    observations = []
    for _ in range(steps):
        obs, *_ = env.step(np.array([0.02], np.float32))
        observations.append(np.concatenate([np.ravel(v) for v in obs.values()]))
    record = env.unwrapped._env.task.kernel.finish(0, "timeout")
    return np.array(observations), record


def test_reset_with_a_seed_reproduces_and_plain_resets_are_new():
    env = gymnasium.make(DISTURBED)
    seeds, runs = [], []
    for seed in (5, None, None, 5, None, None):
        _, info = env.reset(seed=seed)
        seeds.append(info["episode_seed"])
        runs.append(fly(env))
    assert seeds[0] == seeds[3] == 5 and seeds[1:3] == seeds[4:6]  # the sequence replays
    assert len(set(seeds[:3])) == 3  # each plain reset is a new episode
    for a, b in ((0, 3), (1, 4), (2, 5)):
        np.testing.assert_array_equal(runs[a][0], runs[b][0])
        assert_records_identical(runs[a][1], runs[b][1])
    for a, b in ((0, 1), (1, 2), (0, 2)):  # every source differs: turbulence, noise and dropout
        ra, rb = runs[a][1], runs[b][1]
        assert not np.array_equal(ra.wind_east, rb.wind_east)
        assert not np.array_equal(ra.bearing - ra.true_bearing, rb.bearing - rb.true_bearing)
        assert not np.array_equal(ra.visible, rb.visible)


def test_the_episode_seed_is_the_scenarios_seed_everywhere():
    """Episode seed k in Gymnasium is `Scenario.seed = k` in run_episode (and so in run_batch and campaigns)."""
    env = gymnasium.make(DISTURBED)
    env.reset(seed=123)
    env.reset()
    _, info = env.reset()
    k = info["episode_seed"]
    _, gym_record = fly(env, 60)
    reference = make_environment(replace(two_obstacles_short_disturbed, seed=k))
    steps = iter(range(60))
    turn = float(np.float32(0.02)) * two_obstacles_short_disturbed.actuator.max_yaw_accel  # the env's action
    record = run_episode(reference, agent=lambda obs: turn if next(steps, None) is not None else 0.0)
    assert record.scenario.seed == gym_record.scenario.seed == k
    np.testing.assert_array_equal(record.xy[:61], gym_record.xy)
    np.testing.assert_array_equal(record.wind_east[:60], gym_record.wind_east[:60])
    np.testing.assert_array_equal(record.bearing[:61], gym_record.bearing)


def test_random_field_draws_a_new_world_every_reset_and_the_campaigns_world_for_a_seed():
    values = dict(length_m=150.0, half_width_m=60.0, clear_radius_m=20.0, density_per_km2=400.0)
    env = gymnasium.make("uav_mj/RandomField-v0", slots=12, **values)
    worlds = []
    for seed in (3, None, None):
        _, info = env.reset(seed=seed)
        worlds.append(info["scenario"])
    assert len({tuple(o.position for o in w.obstacles) for w in worlds}) == 3
    campaign = generate("random_field", make_params("random_field", values), 3)
    assert worlds[0].obstacles == campaign.obstacles and worlds[0].seed == 3


def test_a_world_over_the_slots_is_redrawn():
    values = dict(length_m=150.0, half_width_m=60.0, clear_radius_m=20.0, density_per_km2=200.0)  # 3.6 on average
    env = gymnasium.make("uav_mj/RandomField-v0", slots=2, **values)
    params = make_params("random_field", values)
    crowded = next(s for s in range(100) if len(generate("random_field", params, s).obstacles) > 2)
    _, info = env.reset(seed=crowded)
    flown = info["episode_seed"]
    assert flown != crowded and len(info["scenario"].obstacles) <= 2
    assert generate("random_field", params, flown).obstacles == info["scenario"].obstacles


def test_dm_control_task_seed_draws_new_episodes_reproducibly():
    def winds(random, n=3):
        env = make_environment(two_obstacles_short_disturbed, random=random)
        out = []
        for _ in range(n):
            env.reset()
            for _ in range(30):
                env.step([0.0])
            out.append(env.task.kernel.finish(0, "timeout").wind_east.copy())
        return out

    a, b, fixed = winds(42), winds(42), winds(None)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)  # the same task seed, the same episodes
    assert not np.array_equal(a[0], a[1]) and not np.array_equal(a[1], a[2])
    for x in fixed[1:]:  # no task seed: the scenario's seed every time
        np.testing.assert_array_equal(x, fixed[0])


def test_a_fixed_scenario_keeps_its_world():
    env = UavEnv(two_obstacles_short)
    first = env.reset(seed=1)[1]["scenario"]
    second = env.reset()[1]["scenario"]
    assert first.obstacles == second.obstacles and first.seed != second.seed


class SeededOpenEnvironmentTest(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's conformance tests on the open environment that draws a new episode seed every reset."""

    def make_object_under_test(self):
        return make_environment(two_obstacles_short_disturbed, random=0)

    def make_action_sequence(self):
        spec = self.environment.action_spec()
        rng = np.random.default_rng(0)
        for _ in range(200):
            yield rng.uniform(spec.minimum, spec.maximum, spec.shape)
