"""Gymnasium ids of every task, a scenario file and the generators: importing this module registers them.

    import gymnasium, tasks.gym_envs
    env = gymnasium.make("uav_mj/TwoObstaclesShort-v0")                      # a named task (CamelCase of its name)
    env = gymnasium.make("uav_mj/Scenario-v0", scenario="my.toml")            # a scenario file or a Scenario
    env = gymnasium.make("uav_mj/RandomField-v0", density_per_km2=150.0)      # a new random world every reset
    env = gymnasium.make("uav_mj/Generator-v0", kind="gap", gap_m=40.0)       # any generator
    envs = gymnasium.make_vec("uav_mj/TwoObstaclesShort-v0", num_envs=64, vectorization_mode="vector_entry_point")

(`gymnasium.make("tasks.gym_envs:uav_mj/...")` imports it on the fly.) Every id takes the environment's options:
`normalize_action` (default True: action in [-1, 1]), `flatten` (default False: a Dict observation),
`render_mode` ("rgb_array"), and for generated worlds `slots` (default 24); the vector entry point also `nthread`
and `max_episode_steps`. The rest of a generator id's keywords are the generator's parameters (tasks/generators.py,
`python -m tasks.run --list`), checked as in campaign files. Details: docs/rl.md.
"""

from __future__ import annotations

from typing import Any

import gymnasium

from tasks.generators import generate, get_generator, make_params
from tasks.registry import ALL_TASKS, get_task
from uav_mj.rl.env import UavEnv
from uav_mj.rl.episodes import Generator
from uav_mj.rl.vector_env import UavVectorEnv

NAMESPACE = "uav_mj"
GENERATED_SLOTS = 24  # random_field's defaults: Poisson(9) obstacles, more than 24 about once in 100 000 worlds
ENV_OPTIONS = ("slots", "normalize_action", "flatten", "render_mode")
VECTOR_OPTIONS = (*ENV_OPTIONS, "nthread", "max_episode_steps")


def env_id(task: str) -> str:
    """`two_obstacles_short` -> `uav_mj/TwoObstaclesShort-v0`."""
    return f"{NAMESPACE}/{''.join(part.capitalize() for part in task.split('_'))}-v0"


def task_env(task: str, **options: Any) -> UavEnv:
    return UavEnv(get_task(task), **options)


def task_vector_env(num_envs: int, task: str, **options: Any) -> UavVectorEnv:
    return UavVectorEnv(num_envs, get_task(task), **options)


def _generator(kind: str, values: dict[str, Any]) -> Generator:
    params = make_params(kind, values)  # every key and value checked now, not at the first reset
    return lambda seed: generate(kind, params, seed)


def _split(kwargs: dict[str, Any], options: tuple[str, ...]) -> tuple[dict[str, Any], dict[str, Any]]:
    mine = {k: v for k, v in kwargs.items() if k in options}
    mine.setdefault("slots", GENERATED_SLOTS)
    return mine, {k: v for k, v in kwargs.items() if k not in options}


def generator_env(kind: str, **kwargs: Any) -> UavEnv:
    get_generator(kind)
    options, params = _split(kwargs, ENV_OPTIONS)
    return UavEnv(_generator(kind, params), **options)


def generator_vector_env(num_envs: int, kind: str, **kwargs: Any) -> UavVectorEnv:
    get_generator(kind)
    options, params = _split(kwargs, VECTOR_OPTIONS)
    return UavVectorEnv(num_envs, _generator(kind, params), **options)


def random_field_env(**kwargs: Any) -> UavEnv:
    return generator_env("random_field", **kwargs)


def random_field_vector_env(num_envs: int, **kwargs: Any) -> UavVectorEnv:
    return generator_vector_env(num_envs, "random_field", **kwargs)


def register() -> list[str]:
    """Register every id (again: harmless); returns them."""
    here = __name__
    ids = []

    def add(id_: str, entry: str, vector: str, **kwargs: Any) -> None:
        if id_ in gymnasium.registry:
            del gymnasium.registry[id_]
        gymnasium.register(
            id=id_, entry_point=entry, vector_entry_point=vector, kwargs=kwargs, disable_env_checker=False
        )
        ids.append(id_)

    for name in ALL_TASKS:
        add(env_id(name), f"{here}:task_env", f"{here}:task_vector_env", task=name)
    add(f"{NAMESPACE}/Scenario-v0", "uav_mj.rl.env:UavEnv", "uav_mj.rl.vector_env:UavVectorEnv")
    add(f"{NAMESPACE}/RandomField-v0", f"{here}:random_field_env", f"{here}:random_field_vector_env")
    add(f"{NAMESPACE}/Generator-v0", f"{here}:generator_env", f"{here}:generator_vector_env")
    return ids


IDS = register()
