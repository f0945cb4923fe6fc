"""`python -m bench.profile [--quick] [--episodes N] [--disturbed]`: where the time goes per control step, on both
fronts of the step kernel; `--disturbed`: P4's all-disturbances episode (bench/disturbance_overhead.py).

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

# (label, [(file suffix, function name), ...]): the parts' cumulative times are summed over the keys (a key that
# matches several nested functions counts the outermost).
KERNEL_PARTS = [
    ("steering law (controllers/, numpy)", [("kernel.py", "__call__")]),
    ("camera (sensors.py: geometry, held frames)", [("sensors.py", "read")]),
    ("sensor errors (sensor_errors.py)", [("sensor_errors.py", "apply")]),
    ("estimators (expansion.py)", [("expansion.py", "update")]),
    ("wind + turbulence (kernel._apply_wind, wind.py, dryden.py)", [("kernel.py", "_apply_wind")]),
    ("judge: near test, collision, goal, reward", [("kernel.py", "judge")]),
    ("state record rows", [("kernel.py", "_write_state")]),
]
SINGLE_PARTS = [
    (
        "physics: mj_step x substeps (C)",
        [
            ("~", "<built-in method mujoco._functions.mj_step>"),
            ("~", "<built-in method mujoco._functions.mj_step1>"),
            ("~", "<built-in method mujoco._functions.mj_step2>"),
        ],
    ),
    ("dm_control Physics.step wrapper + warning check", [("engine.py", "step")]),
    *KERNEL_PARTS,
]
SINGLE_TOTAL = ("episode.py", "run_episode")
BATCH_PARTS = [
    ("physics: mujoco.batch step (C)", [("~", "<built-in method mujoco._batch.step>")]),
    *KERNEL_PARTS,
    ("failure checks (warnings, finite)", [("batch.py", "_failures")]),
    ("final per-episode records", [("record.py", "finish")]),
]
BATCH_TOTAL = ("batch.py", "run_batch")
# Nested parts: (outer, inner) pairs whose inner time is taken out of the outer.
NESTED = [("dm_control Physics.step wrapper + warning check", "physics: mj_step x substeps (C)")]


def _cumulative(stats: pstats.Stats, where: str, name: str) -> float:
    # typeshed omits Stats.stats, the raw {(file, line, function): (cc, nc, tt, ct, callers)} table
    table = stats.stats  # type: ignore[attr-defined]
    return max((v[3] for (path, _, fn), v in table.items() if path.endswith(where) and fn == name), default=0.0)


def _report(title: str, per_step_us: float, stats: pstats.Stats, parts, total_key) -> None:
    total = _cumulative(stats, *total_key)
    print(f"{title}: {per_step_us:.1f} us per control step (unprofiled)")
    shares = {label: sum(_cumulative(stats, *k) for k in keys) / total for label, keys in parts}
    for outer, inner in NESTED:
        if outer in shares and inner in shares:
            shares[outer] -= shares[inner]
    rest = 1.0 - sum(shares.values())
    for label, share in [*shares.items(), ("everything else (observation, command, loop, glue)", rest)]:
        print(f"  {share * 100:5.1f} %  {share * per_step_us:6.1f} us  {label}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.profile", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="the --quick episode of python -m bench")
    parser.add_argument("--episodes", type=int, default=None, help="batch size (default: as P3)")
    parser.add_argument("--disturbed", action="store_true", help="P4's episode with every disturbance on")
    args = parser.parse_args(argv)
    b = Bench(quick=args.quick, repeats=1)
    n = args.episodes or (QUICK_BATCH_EPISODES if args.quick else BATCH_EPISODES)
    scenario = b.scenario
    if args.disturbed:
        from bench.disturbance_overhead import disturbed

        scenario = disturbed(scenario)
    from uav_mj.env import make_environment

    env = make_environment(scenario, b.law.policy(b.law.Params()))
    record = run_episode(env)  # warm-up
    steps = len(record.time) - 1
    start = time.perf_counter()
    run_episode(env)
    single_us = (time.perf_counter() - start) / steps * 1e6
    profile = cProfile.Profile()
    profile.runcall(run_episode, env)
    label = " (all disturbances)" if args.disturbed else ""
    _report(f"single path, run_episode{label}", single_us, pstats.Stats(profile), SINGLE_PARTS, SINGLE_TOTAL)

    scenarios, policy = [scenario] * n, (b.law, b.law.Params())
    start = time.perf_counter()
    run_batch(scenarios, policy)
    batch_us = (time.perf_counter() - start) / (n * steps) * 1e6
    profile = cProfile.Profile()
    profile.runcall(run_batch, scenarios, policy)
    _report(
        f"batched path, run_batch of {n}{label} (per episode)",
        batch_us,
        pstats.Stats(profile),
        BATCH_PARTS,
        BATCH_TOTAL,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
