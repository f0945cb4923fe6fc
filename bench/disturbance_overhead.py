"""Measure P4: what disturbances add to an episode's wall time (target <= 20 %).

Registered with `python -m bench` (imported by bench/__main__.py); alone: `python -m bench.disturbance_overhead
[--quick] [--repeats N]`. Flies the bench's episode (two_obstacles, expansion_rate) clean and with every disturbance
on at once (mean wind, a gust, Dryden turbulence, shear, yaw lag, delay and turn limit, sensor noise, bias, latency
and dropout), alternating (every other round in reverse order), best of N (at least MIN_REPEATS), and reports
disturbed / clean - 1 of the CPU time per control step.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

from bench.measures import Bench, measure
from controllers.registry import LAWS
from tasks.registry import TASKS
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.scenario import Actuator, Gust, Scenario, Wind

TASK, LAW = "two_obstacles", "expansion_rate"
QUICK_TIME_LIMIT_S = 500.0
TARGET = "<=0.2"


def disturbed(s: Scenario, max_bank_deg: float = 30.0) -> Scenario:
    """Every disturbance on. The default bank limit is a fixed wing's 30 deg, which never binds at 0.9 m/s; 0.2 deg
    binds most of the episode (the lag and delay make the damping loop ride it): the per-physics-step worst case."""
    return dataclasses.replace(
        s,
        seed=1,
        wind=Wind(
            mean=(0.05, 0.1),
            turbulence="custom",
            sigma_mps=(0.1, 0.1),
            length_m=(100.0, 100.0),
            shear_per_s=((0.0, 0.0), (1e-4, 0.0)),
            gusts=(Gust(start_s=100.0, duration_s=50.0, amplitude=(0.0, 0.2)),),
        ),
        actuator=Actuator(lag_s=0.3, delay_s=0.1, max_bank_deg=max_bank_deg),
        sensor=dataclasses.replace(
            s.sensor,
            bearing_noise_deg=0.05,
            bearing_bias_deg=0.01,
            width_noise_deg=0.001,
            latency_s=0.1,
            dropout_prob=0.05,
        ),
    )


def overhead(quick: bool = False, repeats: int = 5) -> tuple[float, str]:
    clean = TASKS[TASK]
    if quick:
        clean = dataclasses.replace(clean, sim=dataclasses.replace(clean.sim, time_limit_s=QUICK_TIME_LIMIT_S))
    law = LAWS[LAW]
    envs = {
        name: make_environment(s, law.policy(law.Params()))
        for name, s in (("clean", clean), ("disturbed", disturbed(clean)), ("binding", disturbed(clean, 0.2)))
    }
    best = {name: float("inf") for name in envs}
    best_wall = dict(best)
    rows = {}
    order = list(envs.items())
    for r in range(repeats):  # alternate, so machine load drifts hit both alike; every other round reversed
        for name, env in order if r % 2 == 0 else order[::-1]:  # (a, b, c, c, b, a): no timing always follows one
            cpu, wall = time.process_time(), time.perf_counter()
            rows[name] = len(run_episode(env).time)
            best[name] = min(best[name], time.process_time() - cpu)
            best_wall[name] = min(best_wall[name], time.perf_counter() - wall)
    # Per control step: the disturbed episodes fly other paths and may end earlier or later. The episode is
    # single-threaded, so on an idle machine its CPU time is its wall time; on a shared one CPU time is the stable
    # measure of the same work, and the ratio is taken from it. Wall times are shown beside.
    per = {name: best[name] / rows[name] for name in envs}
    per_wall = {name: best_wall[name] / rows[name] for name in envs}
    ratio = per["disturbed"] / per["clean"] - 1.0
    return ratio, (
        f"{TASK}/{LAW}: per control step clean {per['clean'] * 1e6:.1f} us CPU "
        f"({per_wall['clean'] * 1e6:.1f} us wall, {rows['clean']} steps), all disturbances "
        f"{per['disturbed'] * 1e6:.1f} us CPU ({per_wall['disturbed'] * 1e6:.1f} us wall, "
        f"{rows['disturbed']} steps), best of {repeats}; with a 0.2 deg bank limit that binds "
        f"(per-physics-step clamp): {per['binding'] / per['clean'] - 1.0:+.0%}"
    )


MIN_REPEATS = 5  # at least this many rounds, also under --quick (3): on a shared 2-core machine the best of 3
# rounds of ~1 s episodes still moved the ratio by +-0.1 from run to run


@measure("P4", TARGET)
def disturbance_overhead(b: Bench) -> tuple[float, str]:
    return overhead(quick=b.quick, repeats=max(b.repeats, MIN_REPEATS))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.disturbance_overhead", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help=f"first {QUICK_TIME_LIMIT_S:g} s of the episode")
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args(argv)
    value, explanation = overhead(args.quick, max(1, args.repeats))
    print(f"P4 {value:.3g} {TARGET}")
    print(f"# {'met' if value <= float(TARGET[2:]) else 'NOT met'}: {explanation}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
