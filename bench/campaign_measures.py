"""Campaign throughput measures: C1 (2 local workers vs 1) and C2 (Ray vs the local pool, both 2 workers).

All fly the same small campaign (head_on and gap scenes, 150 m at 5 m/s, ~0.1-0.3 s per episode) on the episode
engine through the backends' own code (`run_local`, `run_ray`) with the campaign CLI's default, guided chunks
(`backends._chunks`: big chunks first, single episodes at the end). Fixed chunks of 4 had left one worker idle for
up to a chunk at the end (30 ~0.1 s episodes are 8 chunks of ~0.5 s), which measured the tail; single-episode chunks
paid Ray's ~10-15 ms per-chunk cost 30 times. C1's one worker is a warm pool of one, as its two are a warm pool of two
(same code path and IPC; the bench process itself, after the other measures, flew episodes slower than a fresh
worker, which had put C1 above 2). Pools and Ray are timed warm (started, each worker having flown an episode);
their start-up, once per campaign, is reported in the explanation.

C1 is timed before Ray starts: Ray's daemons (GCS, raylet, agents) would otherwise take CPU from the two workers
but not from the one (it leaves a core free). C2 is then timed with Ray up, pool and Ray side by side. In each
phase the timings are interleaved round by round and the best of each is kept (bench.timing's rule), so a change
in machine load hits both alike. On a 2-core machine shared with other work every parallel ratio drops with the
load, and with --quick's ~3 s timings C1 still moves by about +-0.3 from run to run.
"""

from __future__ import annotations

import contextlib
import gc
import time
from functools import lru_cache
from types import ModuleType

from bench.measures import Bench, measure
from tasks.campaign.backends import local_pool, local_ray, run_local, run_ray
from tasks.campaign.spec import expand, spec_from_dict

ROUNDS = 3  # interleaved rounds per phase (full run)
QUICK_ROUNDS = 2  # --quick: half the episodes, still a best of two
CHUNK = None  # episodes per task: the campaign CLI's default (tasks.campaign.backends._chunks: guided, for ENGINE)
# The backends' scaling is measured on the reference engine, one episode per run_episode: the batched engine flies
# a worker's whole task in one lockstep batch, whose cost hardly grows with its size, so splitting a small campaign
# over two workers gains little there (the batched engine's own gain is C3).
ENGINE = "episode"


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
    rounds = QUICK_ROUNDS if quick else ROUNDS
    best = {
        "one": float("inf"),
        "two": float("inf"),
        "two_ray_up": float("inf"),
        "ray": float("inf"),
        "ray_init": float("nan"),
        "n": len(configs),
        "rounds": rounds,
    }
    start = time.perf_counter()
    pool = local_pool(2)
    _time(
        lambda: run_local(configs[:8], 2, "none", "logs", chunk=1, pool=pool, engine=ENGINE)
    )  # start and warm both workers
    best["pool_init"] = time.perf_counter() - start
    # One worker is a warm pool of one: the same code path and IPC as two. (The bench process itself is no fair
    # single worker: after the other measures its heap and garbage collector make episodes slower than a fresh
    # worker's, which had C1 above 2.)
    pool1 = local_pool(1)
    _time(lambda: run_local(configs[:4], 1, "none", "logs", chunk=1, pool=pool1, engine=ENGINE))
    ray: ModuleType | None = None  # the module, if installed
    ray_session = contextlib.ExitStack()
    try:
        for _ in range(rounds):  # C1, Ray not running
            best["one"] = min(
                best["one"],
                _time(lambda: run_local(configs, 1, "none", "logs", chunk=CHUNK, pool=pool1, engine=ENGINE)),
            )
            best["two"] = min(
                best["two"], _time(lambda: run_local(configs, 2, "none", "logs", chunk=CHUNK, pool=pool, engine=ENGINE))
            )
        try:
            import ray
        except ImportError:
            ray = None
        if ray is not None:  # C2, Ray up
            start = time.perf_counter()
            ray_session.enter_context(local_ray(2))  # its session files removed at the end, not in /tmp/ray
            best["ray_init"] = time.perf_counter() - start
            _time(
                lambda: run_ray(configs[:8], 2, "none", "logs", None, chunk=1, engine=ENGINE)
            )  # start and warm both workers
            for _ in range(rounds):
                best["two_ray_up"] = min(
                    best["two_ray_up"],
                    _time(lambda: run_local(configs, 2, "none", "logs", chunk=CHUNK, pool=pool, engine=ENGINE)),
                )
                best["ray"] = min(
                    best["ray"], _time(lambda: run_ray(configs, 2, "none", "logs", None, chunk=CHUNK, engine=ENGINE))
                )
    finally:
        pool.shutdown()
        pool1.shutdown()
        ray_session.close()
    return best


@measure("C1", ">=1.8")
def two_workers_speedup(b: Bench) -> tuple[float, str]:
    t = _timings(b.quick)
    return t["one"] / t["two"], (
        f"{t['n']} campaign episodes: 1 forkserver worker {t['one']:.2f} s, "
        f"2 forkserver workers {t['two']:.2f} s (run_local on warm pools, guided "
        f"tasks; start-up and warm-up {t['pool_init']:.1f} s, once per campaign; "
        f"best of {t['rounds']} interleaved rounds, Ray not running)"
    )


@measure("C2", ">=0.9")
def ray_versus_pool(b: Bench) -> tuple[float, str]:
    t = _timings(b.quick)
    if t["ray"] == float("inf"):
        return float("nan"), "ray is not installed (pip install -e '.[ray]')"
    return t["two_ray_up"] / t["ray"], (
        f"{t['n']} episodes on 2 CPUs: local pool {t['two_ray_up']:.2f} s, Ray "
        f"{t['ray']:.2f} s (local instance, both warm, guided chunks, "
        f"best of {t['rounds']} interleaved rounds with Ray up; ray.init took "
        f"{t['ray_init']:.1f} s)"
    )
