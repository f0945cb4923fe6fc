"""Soak: `python -m bench.soak [--episodes 1000] [--scenarios 1000]`.

1. Flies `--episodes` random campaign episodes (every generator kind, random parameters and seeds, every law) in
   this one process, in chunks of CHUNK on the campaign's default engine (`--engine episode`: one by one), and
   checks that none crashes and that resident memory grows < 10 % after a warm-up.
2. A hypothesis run (profile `soak`: `--scenarios` examples, no deadline) over every generator with arbitrary
   parameter values — in range or not, wrong types included — builds each scenario and its MuJoCo world; anything
   but the project's own validation errors (uav_mj.errors.UavMjError) fails.
Prints `ID value target` lines like `python -m bench`. Episodes use 100-150 m courses at 3-6 m/s to stay cheap.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

import numpy as np

WARMUP = 50
CHUNK = 25  # episodes per run_configs call, as a campaign worker receives them


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def random_config(rng: np.random.Generator, i: int) -> dict:
    from controllers.registry import LAWS
    from tasks.campaign.spec import episode_id
    from tasks.generators import GENERATORS, make_params
    from uav_mj.params import as_dict

    kind = sorted(GENERATORS)[i % len(GENERATORS)]
    course = {"speed": float(rng.uniform(3.0, 6.0))}
    values: dict[str, Any]
    if kind == "paper_jitter":
        values = {
            **course,
            "base": str(rng.choice(["single_obstacle", "two_obstacles", "size_error"])),
            "position_jitter_m": float(rng.uniform(0, 30)),
        }
    elif kind in ("boolean_field", "moving_field"):  # no length_m: a field length or a flight time instead
        values = {
            **course,
            "density_per_km2": float(rng.uniform(0, 300)),
            **(
                {"field_m": float(rng.uniform(100.0, 150.0))}
                if kind == "boolean_field"
                else {"window_s": float(rng.uniform(20.0, 40.0)), "mover_speed_mps": float(rng.uniform(0.5, 2.0))}
            ),
        }
    else:
        course["length_m"] = float(rng.uniform(100.0, 150.0))
        values = {
            "random_field": {
                "density_per_km2": float(rng.uniform(0, 300)),
                "half_width_m": 80.0,
                "radius_max_m": 15.0,
                "clear_radius_m": 20.0,
            },
            "head_on": {"offset_max_m": float(rng.uniform(0, 5))},
            "gap": {"gap_m": float(rng.uniform(10, 80))},
            "goal_behind": {"standoff_m": float(rng.uniform(10, 40))},
            "moving_cylinders": {"count": float(rng.integers(1, 4)), "clear_radius_m": 20.0},
        }[kind]
        values = {**course, **values}
    law = sorted(LAWS)[int(rng.integers(len(LAWS)))]
    config = {
        "generator": kind,
        "kind": kind,
        "gen": as_dict(make_params(kind, values)),
        "swept": [],
        "level": "nominal",
        "overrides": {},
        "seed": int(rng.integers(2**31)),
        "law": law,
        "law_params": as_dict(LAWS[law].Params()),
    }
    config["id"] = episode_id(config)
    return config


def soak_episodes(n: int, seed: int = 0, engine: str | None = None) -> tuple[float, dict[str, int], float]:
    from tasks.campaign.episode import DEFAULT_ENGINE, run_configs

    rng = np.random.default_rng(seed)
    outcomes: dict[str, int] = {}
    base = None
    start = time.perf_counter()
    configs = []
    for i in range(n):
        config = random_config(rng, i)
        if config["kind"] == "paper_jitter":  # the paper's 1000 m course: too slow at these speeds to repeat
            config["gen"]["speed"] = 20.0
        configs.append(config)
    for first in range(0, n, CHUNK):
        for result in run_configs(configs[first : first + CHUNK], engine=engine or DEFAULT_ENGINE):
            outcome = result["metrics"]["outcome"]
            outcomes[outcome] = outcomes.get(outcome, 0) + 1
        if base is None and first + CHUNK >= min(WARMUP, n):
            base = rss_mb()
    growth = (rss_mb() - base) / base if base else float("nan")
    return growth, outcomes, time.perf_counter() - start


def soak_hypothesis(n: int) -> tuple[int, int]:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from tasks.generators import GENERATORS, generate, make_params
    from uav_mj.errors import UavMjError
    from uav_mj.world import build

    settings.register_profile(
        "soak", max_examples=n, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck)
    )
    counts = {"built": 0, "rejected": 0}
    number = st.one_of(
        st.floats(-1e3, 1e4, allow_nan=False),
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-10, 10**4),
        st.none(),
        st.booleans(),
        st.text(max_size=3),
    )

    @st.composite
    def case(draw):
        kind = draw(st.sampled_from(sorted(GENERATORS)))
        names = [f for f in GENERATORS[kind].Params.__dataclass_fields__]
        keys = draw(st.lists(st.sampled_from([*names, "bogus"]), max_size=4, unique=True))
        values = {}
        for k in keys:
            if k == "base":
                values[k] = draw(st.sampled_from(["single_obstacle", "two_obstacles", "size_error", "x", 1]))
            elif k in ("length_m", "speed") and draw(st.booleans()):
                values[k] = draw(st.floats(50.0, 400.0) if k == "length_m" else st.floats(0.5, 30.0))
            else:
                values[k] = draw(number)
        return kind, values, draw(st.integers(0, 2**32))

    @settings(settings.get_profile("soak"))
    @given(case())
    def run(c) -> None:
        kind, values, seed = c
        try:
            scenario = generate(kind, make_params(kind, values), seed)
            build(scenario)
            counts["built"] += 1
        except UavMjError:
            counts["rejected"] += 1

    run()
    return counts["built"], counts["rejected"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.soak", description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--scenarios", type=int, default=1000)
    parser.add_argument(
        "--engine", choices=("batch", "episode"), default=None, help="campaign engine (default: the campaign's, batch)"
    )
    args = parser.parse_args(argv)
    growth, outcomes, wall = soak_episodes(args.episodes, engine=args.engine)
    print(f"S1 {100 * growth:.2f} <=10")
    print(
        f"# resident memory growth (%) over {args.episodes} random episodes in one process after a "
        f"{WARMUP}-episode warm-up ({rss_mb():.0f} MB at the end); {wall:.0f} s; outcomes {outcomes}",
        flush=True,
    )
    start = time.perf_counter()
    built, rejected = soak_hypothesis(args.scenarios)
    print(f"S2 {built + rejected} >={args.scenarios}")
    print(
        f"# hypothesis examples that raised nothing but UavMjError: {built} scenarios built into MuJoCo worlds, "
        f"{rejected} rejected by validation; {time.perf_counter() - start:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
