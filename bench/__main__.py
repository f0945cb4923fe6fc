"""`python -m bench [--quick] [--repeats N]`: print every measure as `ID value target`, then a `#` explanation."""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time

# Headless, as the Makefile and the tests: set before mujoco / dm_control are first imported (else dm_control tries
# glfw and warns that there is no DISPLAY).
os.environ.setdefault("MUJOCO_GL", "egl")

import bench.campaign_measures  # noqa: E402,F401  (registers C1, C2)
import bench.disturbance_overhead  # noqa: E402,F401  (registers P4)
import bench.engine_measures  # noqa: E402,F401  (registers C3, P3d)
import bench.rl_measures  # noqa: E402,F401  (registers P7)
from bench.measures import MEASURES, Bench  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="shorter episodes, fewer repeats (about 90 s)")
    parser.add_argument("--repeats", type=int, default=None, help="timing repeats, best taken (default 5, quick 3)")
    args = parser.parse_args(argv)
    if args.repeats is not None and args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")

    start = time.perf_counter()
    bench = Bench(quick=args.quick, repeats=args.repeats)
    for m in MEASURES:
        value, explanation = m.fn(bench)
        print(f"{m.id} {value:.3g} {m.target}")
        print(f"# {'met' if m.met(value) else 'NOT met'}: {explanation}", flush=True)
    # ru_maxrss is in KiB on Linux.
    print(f"MEM_MB {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} -")
    print(
        f"# peak resident memory of this process (getrusage ru_maxrss); whole bench run "
        f"{time.perf_counter() - start:.0f} s, best of {bench.repeats} repeats per timing"
        f"{', --quick' if args.quick else ''}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
