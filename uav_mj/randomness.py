"""One seed per episode, one independent random stream per source.

Each source owns a fixed spawn key, so its stream depends only on (seed, source): enabling sensor noise never shifts
the turbulence, and two laws flown with the same seed face the same wind and noise (common random numbers).
Keys are part of the file format of results: never renumber them, only add new ones.
"""

from __future__ import annotations

import numpy as np

SOURCES: dict[str, int] = {
    "turbulence": 1,
    "bearing_noise": 2,
    "width_noise": 3,
    "dropout": 4,
}


def stream(seed: int, source: str) -> np.random.Generator:
    """The generator of one source for one episode seed."""
    if source not in SOURCES:
        raise KeyError(f"unknown random source {source!r}; known: {', '.join(SOURCES)}")
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy=seed, spawn_key=(SOURCES[source],))))
