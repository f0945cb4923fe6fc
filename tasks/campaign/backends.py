"""Where campaign episodes run: in this process, on a local process pool, or on Ray. Each yields finished results
as they complete (any order); the caller appends them to the table. All go through `tasks.campaign.episode.run_configs`.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import tempfile
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from tasks.campaign.episode import DEFAULT_ENGINE, run_configs
from tasks.campaign.lifetime import Reaper, follow_driver
from uav_mj.errors import InputError


def _chunks(
    configs: list[dict[str, Any]], size: int | None, workers: int, engine: str = DEFAULT_ENGINE
) -> list[list[dict[str, Any]]]:
    """Chunks (the units of pool work) of `size` episodes each. `size` None (auto): for the batched engine, one
    chunk per worker, every workers-th episode (so each chunk mixes the campaign's generators, levels and laws
    alike): a batch keeps its lanes busy by giving each lane the next episode when one ends, so bigger is faster.
    For the episode engine, guided: each chunk a 1/(2 x workers) share of what is left (at least one episode), so
    the per-chunk cost is paid ~2 x workers x log(n) times and the last chunks are single episodes (no worker idles
    long at the end)."""
    if size is not None:
        return [configs[i : i + size] for i in range(0, len(configs), size)]
    if engine == "batch":
        return [part for part in (configs[w::workers] for w in range(workers)) if part]
    parts, i = [], 0
    while i < len(configs):
        n = max(1, (len(configs) - i) // (2 * workers))
        parts.append(configs[i : i + n])
        i += n
    return parts


def local_pool(workers: int) -> ProcessPoolExecutor:
    """The local backend's worker pool. forkserver: workers start from a clean interpreter, never a fork of a
    process holding MuJoCo/GL state. Each worker exits when this process does, however it dies
    (tasks/campaign/lifetime.py)."""
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("forkserver"),
        initializer=follow_driver,
        initargs=(os.getpid(),),
    )


@contextlib.contextmanager
def local_ray(cpus: int) -> Iterator[None]:
    """A local Ray instance for the duration of the block, leaving nothing behind: its session files go to a fresh
    temporary folder, removed at the end (not /tmp/ray/session_*), and a reaper kills its processes at the end, or
    when this process dies without shutting it down (tasks/campaign/lifetime.py)."""
    import ray

    # Short: Ray's unix sockets live in it, and their paths may not exceed 107 bytes.
    temp = tempfile.mkdtemp(prefix="uav-mj-ray-")
    reaper = Reaper(remove=temp)
    try:
        ray.init(
            num_cpus=cpus, include_dashboard=False, log_to_driver=False, _temp_dir=temp, logging_level=logging.WARNING
        )  # no "Started a local Ray instance" line
        yield
    finally:
        ray.shutdown()
        reaper.stop()  # kills any straggler and removes `temp`


def run_local(
    configs: list[dict[str, Any]],
    workers: int,
    record: str,
    record_dir: str,
    chunk: int | None = None,
    engine: str = DEFAULT_ENGINE,
    pool: ProcessPoolExecutor | None = None,
) -> Iterator[dict[str, Any]]:
    """`pool`: an already started `local_pool` to run on (kept open; the benchmarks time it warm), else one of
    `workers` processes is started and shut down here."""
    if workers == 1 and pool is None:
        for part in _chunks(configs, chunk, 1, engine):
            yield from run_configs(part, record, record_dir, engine)
        return
    own = pool is None
    pool = local_pool(workers) if pool is None else pool
    try:
        # as_completed: each result is handed on as it finishes, in one pass over the futures (waiting on the whole
        # pending set per result re-registers a waiter on every future each time: quadratic in the chunk count).
        futures = [
            pool.submit(run_configs, part, record, record_dir, engine)
            for part in _chunks(configs, chunk, workers, engine)
        ]
        for future in as_completed(futures):
            yield from future.result()
    finally:
        if own:
            pool.shutdown(cancel_futures=True)


def run_ray(
    configs: list[dict[str, Any]],
    workers: int,
    record: str,
    record_dir: str,
    address: str | None,
    chunk: int | None = None,
    engine: str = DEFAULT_ENGINE,
) -> Iterator[dict[str, Any]]:
    try:
        import ray
    except ImportError:
        raise InputError("--backend ray needs the ray extra: pip install -e '.[ray]'") from None
    with contextlib.ExitStack() as session:
        if not ray.is_initialized():
            if address:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
                session.callback(ray.shutdown)
            else:
                session.enter_context(local_ray(workers))
        remote = ray.remote(num_cpus=1)(run_configs)
        size = workers if address is None else int(ray.cluster_resources().get("CPU", workers))
        pending = [remote.remote(part, record, record_dir, engine) for part in _chunks(configs, chunk, size, engine)]
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            for ref in finished:
                yield from ray.get(ref)
