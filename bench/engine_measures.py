"""The one-engine measures: C3 (the default campaign, episode engine vs batched engine) and P3d (what every
disturbance adds to a batched episode).

C3 flies `tasks/campaigns/default.toml` (its clean, crosswind and turbulent levels, random fields, head-on and moving
cylinders; --quick: the first QUICK_SEEDS seeds) on a warm local pool of 2 workers with the campaign CLI's default
chunks (episode engine: guided; batch engine: one task per worker), once with `--engine episode` (run_episode per
episode, the reference) and once with `--engine batch` (uav_mj.batch over each chunk), interleaved (the order
alternates per round), best of the rounds. The results of both are compared row by row (every metric equal). Peak
memory: each worker's and this process's peak resident set (getrusage ru_maxrss), summed.

P3d flies the bench's episode (two_obstacles, expansion_rate) as BATCH episodes in one run_batch call, clean and with
every disturbance on (bench.disturbance_overhead.disturbed: wind, gust, turbulence, shear, lag, delay, bank limit,
sensor noise, bias, latency, dropout), side by side; the ratio is of the CPU time per episode-control-step.
"""

from __future__ import annotations

import dataclasses
import math
import os
import resource
import time
from functools import lru_cache

from bench.disturbance_overhead import disturbed
from bench.measures import Bench, measure
from tasks.campaign.backends import local_pool, run_local
from tasks.campaign.run import DEFAULT_CAMPAIGN
from tasks.campaign.spec import expand, load_spec
from uav_mj.batch import run_batch

QUICK_SEEDS = 2
ROUNDS, QUICK_ROUNDS = 2, 1
BATCH = 32


def _campaign(quick: bool) -> list[dict]:
    spec = load_spec(DEFAULT_CAMPAIGN)
    configs = expand(spec)
    if quick:
        configs = [c for c in configs if c["seed"] in spec.seeds[:QUICK_SEEDS]]
    return configs


def _rows(results) -> dict[str, dict]:
    return {r["config"]["id"]: r["metrics"] for r in results}


def _same(a: dict, b: dict) -> bool:
    """Every metric equal (NaN equal to NaN)."""

    def eq(x, y) -> bool:
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))

    return a.keys() == b.keys() and all(
        a[k].keys() == b[k].keys() and all(eq(a[k][m], b[k][m]) for m in a[k]) for k in a
    )


def _peak_rss_mb() -> tuple[int, float]:
    """(pid, peak resident MB) of the worker that runs this; it waits a moment so that every worker gets one."""
    time.sleep(0.3)
    return os.getpid(), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


@lru_cache(maxsize=2)
def _c3(quick: bool) -> dict:
    configs = _campaign(quick)
    pool = local_pool(2)
    best = {"episode": math.inf, "batch": math.inf}
    rows: dict[str, dict] = {}
    try:
        _rows(run_local(configs[:4], 2, "none", "logs", chunk=1, pool=pool, engine="batch"))  # warm both workers
        for r in range(QUICK_ROUNDS if quick else ROUNDS):
            for engine in ("episode", "batch") if r % 2 == 0 else ("batch", "episode"):
                start = time.perf_counter()
                rows[engine] = _rows(run_local(configs, 2, "none", "logs", pool=pool, engine=engine))
                best[engine] = min(best[engine], time.perf_counter() - start)
        peaks = dict(f.result() for f in [pool.submit(_peak_rss_mb) for _ in range(6)])
    finally:
        pool.shutdown()
    driver_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {
        "n": len(configs),
        **best,
        "same": _same(rows["episode"], rows["batch"]),
        "workers_mb": sorted(peaks.values()),
        "driver_mb": driver_mb,
        "rounds": QUICK_ROUNDS if quick else ROUNDS,
    }


@measure("C3", ">=5")
def one_engine_campaign(b: Bench) -> tuple[float, str]:
    t = _c3(b.quick)
    n = t["n"]
    workers = " + ".join(f"{mb:.0f}" for mb in t["workers_mb"])
    memory = sum(t["workers_mb"]) + t["driver_mb"]
    return t["episode"] / t["batch"], (
        f"the default campaign ({n} episodes{', --quick seeds' if b.quick else ''}) on 2 local workers, default "
        f"chunks: --engine episode {t['episode']:.1f} s ({t['episode'] / n * 1e3:.0f} ms per episode), --engine batch "
        f"{t['batch']:.1f} s ({t['batch'] / n * 1e3:.0f} ms per episode); every metric equal: {t['same']}; peak "
        f"memory {memory:.0f} MB (workers {workers} MB + this process {t['driver_mb']:.0f} MB); best of "
        f"{t['rounds']}"
    )


@measure("P3d", "<=1.3")
def disturbed_batch_overhead(b: Bench) -> tuple[float, str]:
    clean, law = b.scenario, b.law
    noisy = disturbed(clean)
    policy = (law, law.Params())
    best = {"clean": math.inf, "disturbed": math.inf}
    steps = {}
    for r in range(max(2, min(b.repeats, 3))):
        for name, s in (
            (("clean", clean), ("disturbed", noisy)) if r % 2 == 0 else (("disturbed", noisy), ("clean", clean))
        ):
            cpu = time.process_time()
            records = run_batch([dataclasses.replace(s, seed=i) for i in range(BATCH)], policy)
            best[name] = min(best[name], time.process_time() - cpu)
            steps[name] = sum(len(r.time) for r in records)
    per = {name: best[name] / steps[name] * 1e6 for name in best}
    return per["disturbed"] / per["clean"], (
        f"run_batch of {BATCH} x {b.scenario.name}/{law.name}: clean {per['clean']:.1f} us CPU per "
        f"episode-control-step, every disturbance on (seeds 0-{BATCH - 1}: each lane its own turbulence, noise and "
        f"dropout) {per['disturbed']:.1f} us"
    )
