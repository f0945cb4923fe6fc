"""`python -m bench.profile [--quick] [--episodes N] [--disturbed]`: where the time goes per control step, on both
paths; `--disturbed`: the single path of P4's all-disturbances episode (bench/disturbance_overhead.py) instead.

Each path runs once unprofiled (its wall time per control step) and once under cProfile; the profile's cumulative
times of the pipeline's parts, as fractions of the profiled total, are scaled to the unprofiled time per control
step (per episode-step for the batch). cProfile inflates Python calls more than C calls, so the Python shares are
upper bounds and the physics share a lower bound.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

from bench.measures import BATCH_EPISODES, QUICK_BATCH_EPISODES, Bench  # noqa: E402
from uav_mj.batch import run_batch  # noqa: E402
from uav_mj.episode import run_episode  # noqa: E402

# (label, [(file suffix, function name), ...]): the parts' cumulative times are summed.
SINGLE_PARTS = [
    ("physics: mj_step x substeps (C)", [("~", "<built-in method mujoco._functions.mj_step>"),
                                         ("~", "<built-in method mujoco._functions.mj_step1>"),
                                         ("~", "<built-in method mujoco._functions.mj_step2>")]),
    ("dm_control Physics.step wrapper + warning check", [("engine.py", "step")]),
    ("steering law (controllers/, numpy)", [("registry.py", "<lambda>")]),
    ("sensor: geometric camera", [("sensors.py", "geometric")]),
    ("estimator: finite difference", [("expansion.py", "update")]),
    ("observation: build + as_dict", [("task.py", "_observe"), ("task.py", "get_observation")]),
    ("record rows (RecordBuilder)", [("record.py", "add_state"), ("record.py", "add_command")]),
]
SINGLE_TOTAL = ("episode.py", "run_episode")
DISTURBED_PARTS = [
    ("sensor errors (sensor_errors.py)", [("sensor_errors.py", "apply")]),
    ("wind + turbulence (task._apply_wind, wind.py, dryden.py)", [("task.py", "_apply_wind")]),
    ("turn-limit check (UavPhysics.step, world.py)", [("world.py", "step")]),
]

BATCH_PARTS = [
    ("physics: mujoco.batch step (C)", [("~", "<built-in method mujoco._batch.step>")]),
    ("steering law (controllers/, numpy)", [("batch.py", "<lambda>")]),
    ("sensor: geometric camera", [("sensors.py", "geometric")]),
    ("estimator: finite difference", [("expansion.py", "update")]),
    ("observation + state record rows", [("batch.py", "_sense")]),
    ("failure checks (warnings, finite)", [("batch.py", "_failures")]),
    ("final per-episode records", [("batch.py", "_record")]),
]
BATCH_TOTAL = ("batch.py", "run_batch")


def _cumulative(stats: pstats.Stats, where: str, name: str) -> float:
    return sum(v[3] for (path, _, fn), v in stats.stats.items() if path.endswith(where) and fn == name)


def _report(title: str, per_step_us: float, stats: pstats.Stats, parts, total_key) -> None:
    total = _cumulative(stats, *total_key)
    print(f"{title}: {per_step_us:.1f} us per control step (unprofiled)")
    shares = {}
    for label, keys in parts:
        shares[label] = sum(_cumulative(stats, *k) for k in keys) / total
    # Nested parts: the dm_control wrapper contains the physics; the batch's _sense contains sensor and estimator.
    if "dm_control Physics.step wrapper + warning check" in shares:
        shares["dm_control Physics.step wrapper + warning check"] -= shares["physics: mj_step x substeps (C)"]
    if "turn-limit check (UavPhysics.step, world.py)" in shares:   # it contains the wrapper and the physics
        shares["turn-limit check (UavPhysics.step, world.py)"] -= (
            shares["dm_control Physics.step wrapper + warning check"] + shares["physics: mj_step x substeps (C)"])
    if "observation + state record rows" in shares:
        shares["observation + state record rows"] -= (shares["sensor: geometric camera"]
                                                       + shares["estimator: finite difference"])
    rest = 1.0 - sum(shares.values())
    for label, share in [*shares.items(), ("everything else (loop, Task/Environment glue, checks)", rest)]:
        print(f"  {share * 100:5.1f} %  {share * per_step_us:6.1f} us  {label}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.profile", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="the --quick episode of python -m bench")
    parser.add_argument("--episodes", type=int, default=None, help="batch size (default: as P3)")
    parser.add_argument("--disturbed", action="store_true",
                        help="P4's episode with every disturbance on (single path only: the batch has none)")
    args = parser.parse_args(argv)
    b = Bench(quick=args.quick, repeats=1)
    n = args.episodes or (QUICK_BATCH_EPISODES if args.quick else BATCH_EPISODES)
    if args.disturbed:
        from bench.disturbance_overhead import disturbed
        from uav_mj.env import make_environment

        env = make_environment(disturbed(b.scenario), b.law.policy(b.law.Params()))
    else:
        env = b.env
    record = run_episode(env)                                   # warm-up
    steps = len(record.time) - 1
    start = time.perf_counter()
    run_episode(env)
    single_us = (time.perf_counter() - start) / steps * 1e6
    profile = cProfile.Profile()
    profile.runcall(run_episode, env)
    _report("single path, run_episode" + (" (all disturbances)" if args.disturbed else ""), single_us,
            pstats.Stats(profile), SINGLE_PARTS + (DISTURBED_PARTS if args.disturbed else []), SINGLE_TOTAL)
    if args.disturbed:
        return 0

    scenarios, policy = [b.scenario] * n, (b.law, b.law.Params())
    start = time.perf_counter()
    run_batch(scenarios, policy)
    batch_us = (time.perf_counter() - start) / (n * steps) * 1e6
    profile = cProfile.Profile()
    profile.runcall(run_batch, scenarios, policy)
    _report(f"batched path, run_batch of {n} (per episode)", batch_us, pstats.Stats(profile), BATCH_PARTS,
            BATCH_TOTAL)
    return 0


if __name__ == "__main__":
    sys.exit(main())
