"""The vector environment on the batched engine (uav_mj.rl.vector_env) against Gymnasium's SyncVectorEnv of single
environments (uav_mj.rl.env) given the same seeds and actions: every observation, reward, termination and
truncation bit-identical, through next-step autoresets, TimeLimit truncations, collisions, new generated worlds,
partial resets and a physics error; and the episode records in the final infos identical field by field."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from test_batch import assert_records_identical

import tasks.gym_envs  # noqa: F401  (registers the ids)
from uav_mj.errors import ValidationError
from uav_mj.outputs.record import EXTEND_ROWS

SHORT = "uav_mj/TwoObstaclesShortDisturbed-v0"


def pair(env_id: str, n: int, max_episode_steps: int | None = None, **kwargs):
    vector = gymnasium.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        **({} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}),
        **kwargs,
    )
    sync = gymnasium.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="sync",
        **({} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}),
        **kwargs,
    )
    return vector, sync


def same(a, b) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            same(a[k], b[k])
    else:
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)


def actions_for(step: int, n: int) -> np.ndarray:
    """Lane 0 flies straight (it collides), the others turn by a seeded pattern (they wander or time out)."""
    rng = np.random.default_rng(step)
    a = rng.uniform(-0.05, 0.05, (n, 1)).astype(np.float32)
    a[0] = 0.0
    return a


def fly(vector, sync, steps: int, n: int, seed) -> dict[str, int]:
    seen = {"ends": 0, "compared": 0, "terminated": 0, "truncated": 0, "worlds": set()}
    ov, iv = vector.reset(seed=seed)
    os_, is_ = sync.reset(seed=seed)
    same(ov, os_)
    np.testing.assert_array_equal(iv["episode_seed"], is_["episode_seed"])
    for t in range(steps):
        a = actions_for(t, n)
        ov, rv, tv, uv, iv = vector.step(a)
        os_, rs, ts, us, is_ = sync.step(a)
        same(ov, os_)
        same(rv, rs), same(tv, ts), same(uv, us)
        # The vector env reports every end; a single env under Gymnasium's TimeLimit cannot see that cut.
        assert ("_record" in iv) == bool((tv | uv).any())
        if "record" in is_:
            assert (iv["_record"] >= is_["_record"]).all()
            for i in np.flatnonzero(is_["_record"]):
                assert iv["outcome"][i] == is_["outcome"][i]
                assert_records_identical(iv["record"][i], is_["record"][i])
                seen["compared"] += 1
        if "_record" in iv:
            seen["ends"] += int(iv["_record"].sum())
        if "_scenario" in iv:  # the reset info of lanes that started a new episode
            for i in np.flatnonzero(iv["_scenario"]):
                assert iv["scenario"][i] == is_["scenario"][i]
                seen["worlds"].add(tuple(o.position for o in iv["scenario"][i].obstacles))
        seen["terminated"] += int(tv.sum())
        seen["truncated"] += int(uv.sum())
    return seen


def test_vector_env_equals_single_envs_through_autoresets():
    n = 4
    vector, sync = pair(SHORT, n, max_episode_steps=200)
    seen = fly(vector, sync, 450, n, seed=7)
    assert seen["terminated"] >= 1 and seen["truncated"] >= 4 and seen["compared"] >= 1 and seen["ends"] >= 5
    # A partial reset: lanes 1 and 3 start new episodes with new seeds, the others fly on.
    mask = np.array([False, True, False, True])
    ov, iv = vector.reset(seed=[None, 11, None, 12], options={"reset_mask": mask})
    os_, is_ = sync.reset(seed=[None, 11, None, 12], options={"reset_mask": mask})
    same(ov, os_)
    for t in range(60):
        a = actions_for(1000 + t, n)
        for x, y in zip(vector.step(a)[:4], sync.step(a)[:4]):
            same(x, y)
    vector.close(), sync.close()


def test_vector_env_equals_single_envs_on_new_random_worlds():
    n = 3
    vector, sync = pair(
        "uav_mj/RandomField-v0",
        n,
        max_episode_steps=80,
        flatten=True,
        length_m=150.0,
        half_width_m=60.0,
        clear_radius_m=20.0,
        density_per_km2=600.0,
        slots=16,
    )
    seen = fly(vector, sync, 250, n, seed=[5, 6, 9])
    assert seen["ends"] >= 6 and len(seen["worlds"]) >= 6  # every autoreset flies a new world
    vector.close(), sync.close()


def test_a_physics_error_ends_only_its_lane_as_in_a_single_env():
    n = 3
    vector, sync = pair(SHORT, n)
    vector.reset(seed=0), sync.reset(seed=0)
    a = np.zeros((n, 1), dtype=np.float32)
    a[1] = np.nan  # MuJoCo rejects the control: physics_error
    outs = vector.step(a), sync.step(a)
    for x, y in zip(outs[0][:4], outs[1][:4]):
        same(x, y)
    assert outs[0][2].tolist() == [False, True, False] and outs[0][1][1] == 0.0
    assert outs[0][4]["outcome"][1] == "physics_error" and "BADCTRL" in outs[0][4]["error"][1]
    for _t in range(3):  # lane 1 restarts on the next step, the others fly on
        for x, y in zip(vector.step(np.zeros((n, 1), np.float32))[:4], sync.step(np.zeros((n, 1), np.float32))[:4]):
            same(x, y)
    vector.close(), sync.close()


def test_vector_env_metadata_and_bad_input():
    vector = gymnasium.make_vec(SHORT, num_envs=2, vectorization_mode="vector_entry_point")
    assert vector.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    vector.reset(seed=0)
    with pytest.raises(ValidationError, match="actions"):
        vector.step(np.zeros((3, 1), np.float32))
    with pytest.raises(ValidationError, match="reset_mask"):
        vector.reset(options={"reset_mask": [True, False]})
    with pytest.raises(ValidationError, match="num_envs"):
        gymnasium.make_vec(SHORT, num_envs=0, vectorization_mode="vector_entry_point")
    vector.close()


def test_memory_follows_the_running_lanes_not_the_episodes_flown():
    """Many short episodes per lane: the record keeps only blocks the running episodes share, and every finished
    episode's scenario is let go (the vector env runs without end)."""
    n = 8
    vector = gymnasium.make_vec(SHORT, num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=15)
    vector.reset(seed=0)
    ends = 0
    for t in range(600):
        *_, infos = vector.step(actions_for(t, n))
        ends += int(infos.get("_record", np.zeros(n, bool)).sum())
    kernel = vector.unwrapped._kernel
    assert ends >= 250
    assert len(kernel.record.blocks) <= 2 * n + 2
    rows = sum(b.arrays["time"].size for b in kernel.record.blocks)  # allocated (step, lane) rows
    assert rows <= (15 + 1 + EXTEND_ROWS) * n  # the running episodes' rows and one short block
    assert sum(s is not None for s in kernel.scenarios) == n
    vector.close()


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("uav_mj/CrossingCylinder-v0", {}),  # a moving cylinder
        ("uav_mj/TwoObstaclesLag-v0", {}),  # lag, delay and a bank limit that binds
        ("uav_mj/Scenario-v0", {"scenario": "rendered"}),  # the rendered camera, lane by lane
        ("uav_mj/Scenario-v0", {"scenario": "fixed_wing"}),  # a banking fixed wing, its camera naive
    ],
)
def test_vector_env_equals_single_envs_on_every_feature(env_id, kwargs):
    if kwargs.get("scenario") in ("rendered", "fixed_wing"):
        from dataclasses import replace

        from tasks.learning import two_obstacles_short
        from uav_mj.scenario import SensorSpec

        if kwargs["scenario"] == "rendered":
            kwargs = {"scenario": replace(two_obstacles_short, sensor=SensorSpec(mode="rendered", resolution=32))}
        else:
            kwargs = {
                "scenario": replace(
                    two_obstacles_short,
                    sensor=SensorSpec(roll_compensation=False),
                    uav=replace(
                        two_obstacles_short.uav, model="fixed_wing", roll_time_constant_s=0.3, max_bank_deg=20.0
                    ),
                )
            }
    vector, sync = pair(env_id, 2, **kwargs)
    same(vector.reset(seed=3)[0], sync.reset(seed=3)[0])
    rng = np.random.default_rng(0)
    for _ in range(150):
        a = rng.uniform(-1.0, 1.0, (2, 1)).astype(np.float32)  # full turns: the bank limit binds
        for x, y in zip(vector.step(a)[:4], sync.step(a)[:4]):
            same(x, y)
    vector.close(), sync.close()
