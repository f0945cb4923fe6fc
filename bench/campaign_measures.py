"""Campaign throughput measures: C1 (2 local workers vs 1) and C2 (Ray vs the local pool, both 2 workers).

All fly the same small campaign (head_on and gap scenes, 150 m at 5 m/s, ~0.1-0.3 s per episode). The three
timings are interleaved round by round and the best of each is kept (bench.timing's rule), so a change in machine
load hits all alike. Both the local pool and Ray are timed warm (started, each
worker having flown an episode); their start-up, once per campaign, is reported in the explanation. On a 2-core machine
shared with other work every parallel ratio drops with the load.
"""

from __future__ import annotations

import gc
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from functools import lru_cache

from bench.measures import Bench, measure
from tasks.backends import _chunks, run_local, run_ray
from tasks.campaign_episode import run_configs
from tasks.campaign_spec import expand, spec_from_dict

ROUNDS = 3


def _configs(quick: bool) -> list[dict]:
    gens = [{"kind": k, "params": {"length_m": 150.0, "speed": 5.0}} for k in ("head_on", "gap")]
    return expand(spec_from_dict({"name": "bench", "seeds": 5 if quick else 10, "generators": gens}))


def _time(results) -> float:
    gc.collect()
    start = time.perf_counter()
    assert sum(1 for _ in results()) > 0
    return time.perf_counter() - start


@lru_cache(maxsize=2)
def _timings(quick: bool) -> dict[str, float]:
    configs = _configs(quick)
    best = {"one": float("inf"), "two": float("inf"), "ray": float("inf"), "ray_init": float("nan"),
            "n": len(configs)}
    try:
        import ray
    except ImportError:
        ray = None
    if ray is not None:
        start = time.perf_counter()
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        best["ray_init"] = time.perf_counter() - start
        _time(lambda: run_ray(configs[:8], 2, "none", "logs", None, chunk=1))   # start and warm both workers
    start = time.perf_counter()
    pool = ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("forkserver"))
    list(pool.map(run_configs, [[c] for c in configs[:8]]))   # start and warm both workers, as for Ray
    best["pool_init"] = time.perf_counter() - start

    def warm_pool():  # run_local's loop on the warm pool
        for part in pool.map(run_configs, _chunks(configs, 4)):
            yield from part

    try:
        for _ in range(1 if quick else ROUNDS):
            best["one"] = min(best["one"], _time(lambda: run_local(configs, 1, "none", "logs", chunk=4)))
            best["two"] = min(best["two"], _time(warm_pool))
            if ray is not None:
                best["ray"] = min(best["ray"], _time(lambda: run_ray(configs, 2, "none", "logs", None, chunk=4)))
    finally:
        pool.shutdown()
        if ray is not None:
            ray.shutdown()
    return best


@measure("C1", ">=1.8")
def two_workers_speedup(b: Bench) -> tuple[float, str]:
    t = _timings(b.quick)
    return t["one"] / t["two"], (f"{t['n']} campaign episodes: 1 worker (in process) {t['one']:.1f} s, "
                                 f"2 forkserver workers {t['two']:.1f} s (warm pool, chunks of 4; start-up and warm-up "
                                 f"{t['pool_init']:.1f} s, once per campaign; best of interleaved rounds)")


@measure("C2", ">=0.9")
def ray_versus_pool(b: Bench) -> tuple[float, str]:
    t = _timings(b.quick)
    if t["ray"] == float("inf"):
        return float("nan"), "ray is not installed (pip install -e '.[ray]')"
    return t["two"] / t["ray"], (f"{t['n']} episodes on 2 CPUs: local pool {t['two']:.1f} s, Ray {t['ray']:.1f} s "
                                 f"(local instance, warm workers; ray.init took {t['ray_init']:.1f} s; both warm)")
