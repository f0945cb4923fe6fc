"""Campaign throughput measures: C1 (2 local workers vs 1) and C2 (Ray vs the local pool, both 2 workers).

Both fly the same small campaign (head_on and gap scenes, 150 m at 5 m/s, ~0.3 s per episode) and time the whole
backend call, pool start-up included; Ray is timed on an already running local instance (its start-up, a one-off
per campaign, is reported in the explanation). On a 2-core machine shared with other work the ratios drop with load.
"""

from __future__ import annotations

import time

from bench.measures import Bench, measure
from tasks.backends import run_local, run_ray
from tasks.campaign_spec import expand, spec_from_dict


def _configs(quick: bool) -> list[dict]:
    seeds = 6 if quick else 14
    gens = [{"kind": k, "params": {"length_m": 150.0, "speed": 5.0}} for k in ("head_on", "gap")]
    return expand(spec_from_dict({"name": "bench", "seeds": seeds, "generators": gens}))


def _time(fn) -> float:
    start = time.perf_counter()
    n = sum(1 for _ in fn())
    assert n > 0
    return time.perf_counter() - start


_cache: dict[str, float] = {}


def _local(b: Bench, workers: int) -> float:
    key = f"local{workers}"
    if key not in _cache:
        configs = _configs(b.quick)
        _cache[key] = _time(lambda: run_local(configs, workers, "none", "logs", chunk=4))
    return _cache[key]


@measure("C1", ">=1.8")
def two_workers_speedup(b: Bench) -> tuple[float, str]:
    one, two = _local(b, 1), _local(b, 2)
    n = len(_configs(b.quick))
    return one / two, (f"{n} campaign episodes: 1 worker (in process) {one:.1f} s, 2 forkserver workers "
                       f"{two:.1f} s (pool start-up included, chunks of 4)")


@measure("C2", ">=0.9")
def ray_versus_pool(b: Bench) -> tuple[float, str]:
    try:
        import ray
    except ImportError:
        return float("nan"), "ray is not installed (pip install -e '.[ray]')"
    configs = _configs(b.quick)
    pool = _local(b, 2)
    start = time.perf_counter()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    startup = time.perf_counter() - start
    try:
        _time(lambda: run_ray(configs[:8], 2, "none", "logs", None, chunk=1))  # start and warm both workers
        wall = _time(lambda: run_ray(configs, 2, "none", "logs", None, chunk=4))
    finally:
        ray.shutdown()
    return pool / wall, (f"{len(configs)} episodes on 2 CPUs: local pool {pool:.1f} s, Ray {wall:.1f} s "
                         f"(local instance, workers warm; ray.init took {startup:.1f} s)")
