"""What each disturbance does to each law: `python -m tasks.gallery_table [--jobs N]`.

Flies `two_obstacles` and every task of the disturbance gallery (tasks/disturbed.py) under the three laws with
default parameters and prints a markdown table: outcome, time, path length, and the minimum centre distance to each
obstacle (the paper's metric). docs/disturbances.md's table is this command's output.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

from controllers.registry import LAWS, PAPER_LAWS
from tasks.disturbed import GALLERY
from tasks.paper import two_obstacles
from uav_mj.outputs.metrics import EpisodeMetrics

SCENES = (two_obstacles, *GALLERY)


def fly(scene: str, law: str) -> EpisodeMetrics:
    from uav_mj.env import make_environment
    from uav_mj.episode import run_episode
    from uav_mj.outputs.metrics import evaluate

    scenario = next(s for s in SCENES if s.name == scene)
    spec = LAWS[law]
    return evaluate(run_episode(make_environment(scenario, spec.policy(spec.Params()))))


def table(jobs: int = 2) -> str:
    pairs = [(s.name, law) for s in SCENES for law in PAPER_LAWS]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        results = list(pool.map(fly, *zip(*pairs)))
    lines = [
        "| task | law | outcome | time [s] | path [m] | min distance obstacle_1 / obstacle_2 [m] |",
        "|---|---|---|---:|---:|---|",
    ]
    for (scene, law), m in zip(pairs, results):
        distances = " / ".join(f"{o.min_distance_m:.1f}" for o in m.obstacles)
        lines.append(f"| {scene} | {law} | {m.outcome} | {m.time_s:.0f} | {m.path_length_m:.1f} | {distances} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tasks.gallery_table", description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    print(table(max(1, p.parse_args(argv).jobs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
