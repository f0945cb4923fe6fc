"""Wall-clock helpers: the best of several repeats, the usual way to take scheduler and cache noise out of a timing.

`side_by_side` interleaves the repeats of several timings (a, b, c, a, b, c, ...), so a change in machine load during
the run hits all of them alike and their ratios stay fair.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from typing import Any


def side_by_side(repeats: int, **fns: Callable[[], Any]) -> dict[str, tuple[float, Any]]:
    """Best wall time (s) of each function over `repeats` interleaved rounds, with its last result."""
    best: dict[str, tuple[float, Any]] = {name: (float("inf"), None) for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            gc.collect()  # do not bill one timing for the garbage of another
            start = time.perf_counter()
            result = fn()
            elapsed = time.perf_counter() - start
            best[name] = (min(best[name][0], elapsed), result)
    return best


def best_of(repeats: int, fn: Callable[[], Any]) -> tuple[float, Any]:
    """Best wall time (s) of `fn` over `repeats` runs, and its last result."""
    return side_by_side(repeats, fn=fn)["fn"]
