"""P7: env-steps per second of the vector environment on the batched engine (uav_mj.rl.vector_env) with 64 lanes,
against Gymnasium's `SyncVectorEnv` of 64 single environments (uav_mj.rl.env), in the same run.

Both are made by `gymnasium.make_vec` from the same id, reset with the same seed and stepped with the same actions
(a small seeded turn per lane, so no lane collides in the window); the first steps are not timed. Interleaved
rounds, best of each (bench.timing.side_by_side). The paper's `TwoObstacles-v0` (5 physics steps per control step)
is the measure; the learning task `TwoObstaclesShort-v0` (20 physics steps) is printed beside it. A check that the
two give the same observations on the last step is printed too. Alone: `python -m bench.rl_measures [--quick]`.
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

import tasks.gym_envs  # noqa: E402,F401  (registers the ids)
from bench.measures import Bench, measure  # noqa: E402
from bench.timing import side_by_side  # noqa: E402

LANES = 64
STEPS, QUICK_STEPS = 300, 100
WARMUP = 5


def _actions(n: int, steps: int) -> np.ndarray:
    return np.random.default_rng(7).uniform(-0.02, 0.02, (steps, n, 1)).astype(np.float32)


def _rates(env_id: str, steps: int, repeats: int) -> tuple[float, float, bool]:
    actions = _actions(LANES, WARMUP + steps)
    envs = {
        mode: gymnasium.make_vec(env_id, num_envs=LANES, vectorization_mode=mode)
        for mode in ("vector_entry_point", "sync")
    }
    last = {}

    def run(mode: str):
        env = envs[mode]
        env.reset(seed=0)
        for a in actions[:WARMUP]:
            env.step(a)

        def timed():
            for a in actions[WARMUP:]:
                obs = env.step(a)[0]
            last[mode] = obs

        return timed

    timings: dict[str, float] = {}
    for _ in range(repeats):  # every round re-resets both (the timed window starts at the same state)
        best = side_by_side(1, vector=run("vector_entry_point"), sync=run("sync"))
        for k, (t, _) in best.items():
            timings[k] = min(timings.get(k, np.inf), t)
    same = all(np.array_equal(last["vector_entry_point"][k], last["sync"][k]) for k in last["sync"])
    for env in envs.values():
        env.close()
    return LANES * steps / timings["vector"], LANES * steps / timings["sync"], same


@measure("P7", ">=10")
def vector_env_speedup(b: Bench) -> tuple[float, str]:
    steps, repeats = (QUICK_STEPS, 2) if b.quick else (STEPS, 3)
    vector, sync, same = _rates("uav_mj/TwoObstacles-v0", steps, repeats)
    short_vector, short_sync, short_same = _rates("uav_mj/TwoObstaclesShort-v0", steps, repeats)
    return vector / sync, (
        f"TwoObstacles-v0, {LANES} lanes x {steps} steps: vector env (one mujoco.batch lockstep, 1 thread) "
        f"{vector:,.0f} env-steps/s vs SyncVectorEnv of {LANES} single envs {sync:,.0f} env-steps/s; "
        f"TwoObstaclesShort-v0 (20 physics steps per step): {short_vector:,.0f} vs {short_sync:,.0f} = "
        f"{short_vector / short_sync:.1f}x; same observations: {same and short_same}; best of {repeats}"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.rl_measures", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help=f"{QUICK_STEPS} steps, 2 rounds")
    args = p.parse_args(argv)
    value, explanation = vector_env_speedup(Bench(quick=args.quick))
    print(f"P7 {value:.3g} >=10\n# {'met' if value >= 10 else 'NOT met'}: {explanation}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
