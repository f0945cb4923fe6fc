"""The measures. Add one: write a function `(bench: Bench) -> (value, explanation)` and decorate it with
`@measure("ID", ">=target")` (or `"<=target"`); `python -m bench` runs every registered measure in order.

`Bench` holds what measures share — the scenario, the environment and its compiled model, and timings that more
than one measure needs (cached, so P1 and P2 read the very same episode timing). A measure with timings of its own
can time them with `bench.timing.side_by_side` against `Bench.core` entries, or add a cached property here.
"""

from __future__ import annotations

import dataclasses
import operator
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from bench import baseline
from bench.timing import side_by_side
from controllers.registry import LAWS
from tasks.registry import TASKS
from uav_mj.batch import run_batch
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.outputs.record import EpisodeRecord
from uav_mj.outputs.rrd import save_recording

TASK, LAW = "two_obstacles", "expansion_rate"
QUICK_TIME_LIMIT_S = 500.0  # --quick: the first 500 s of the 1126 s episode (past the first obstacle, x = 400 m)


@dataclass(frozen=True)
class Measure:
    id: str
    target: str  # ">=0.5" or "<=2.0"
    fn: Callable[[Bench], tuple[float, str]]

    def met(self, value: float) -> bool:
        compare = operator.ge if self.target.startswith(">=") else operator.le
        return compare(value, float(self.target[2:]))


MEASURES: list[Measure] = []


def measure(id: str, target: str) -> Callable:
    if not (target.startswith(">=") or target.startswith("<=")):
        raise ValueError(f"target must read '>=x' or '<=x', got {target!r}")

    def register(fn: Callable[[Bench], tuple[float, str]]) -> Callable[[Bench], tuple[float, str]]:
        MEASURES.append(Measure(id, target, fn))
        return fn

    return register


class Bench:
    """Shared set-up and timings, computed on first use."""

    def __init__(self, quick: bool = False, repeats: int | None = None) -> None:
        self.quick = quick
        self.repeats = repeats if repeats is not None else (3 if quick else 5)
        scenario = TASKS[TASK]
        if quick:
            scenario = dataclasses.replace(
                scenario, sim=dataclasses.replace(scenario.sim, time_limit_s=QUICK_TIME_LIMIT_S)
            )
        self.scenario = scenario
        self.law = LAWS[LAW]

    @cached_property
    def env(self):
        return make_environment(self.scenario, self.law.policy(self.law.Params()))

    @cached_property
    def _reference_steps(self) -> int:
        """Physics steps of one episode (one untimed run): the raw loop steps as many."""
        return self.physics_steps_of(run_episode(self.env))

    def physics_steps_of(self, record: EpisodeRecord) -> int:
        return (len(record.time) - 1) * self.scenario.substeps

    def _raw_loop(self) -> int:
        """`mujoco.mj_step` in a plain Python loop on the environment's compiled model, as many steps as an episode."""
        model, n = self.env.physics.model.ptr, self._reference_steps
        data = mujoco.MjData(model)
        data.qvel[0] = self.scenario.uav.speed  # flying, as in the episode
        data.ctrl[0] = self.scenario.uav.speed
        for _ in range(n):
            mujoco.mj_step(model, data)
        return n

    @cached_property
    def core(self) -> dict[str, tuple[float, Any]]:
        """The episode, the raw mj_step loop and the plain-Python baseline, timed side by side (best of repeats)."""
        return side_by_side(
            self.repeats,
            episode=lambda: run_episode(self.env),
            raw=self._raw_loop,
            baseline=lambda: baseline.fly(self.scenario, self.law.Params()),
        )


@measure("P1", ">=0.5")
def physics_throughput(b: Bench) -> tuple[float, str]:
    wall, record = b.core["episode"]
    raw_wall, raw_steps = b.core["raw"]
    steps = b.physics_steps_of(record)
    episode_rate, raw_rate = steps / wall, raw_steps / raw_wall
    per_control_step_us = wall / (len(record.time) - 1) * 1e6
    return episode_rate / raw_rate, (
        f"run_episode({TASK}, {LAW}) steps physics at {episode_rate / 1e3:.1f} k steps/s ({steps} steps in "
        f"{wall:.3f} s, {per_control_step_us:.1f} us per control step of {b.scenario.substeps} physics steps); "
        f"a raw mj_step loop on the same model: {raw_rate / 1e3:.0f} k steps/s ({raw_wall / raw_steps * 1e6:.2f} us "
        f"per step)"
    )


@measure("P2", "<=2.0")
def versus_plain_python(b: Bench) -> tuple[float, str]:
    wall, record = b.core["episode"]
    base_wall, path = b.core["baseline"]
    # Sanity: the baseline flies the same ODE, so the two tracks agree (Euler vs implicitfast at 0.01 s).
    n = min(len(path), len(record.time))
    gap = float(np.max(np.hypot(*(path[:n, 1:3] - record.xy[:n]).T)))
    return wall / base_wall, (
        f"episode {wall:.3f} s ({len(record.time)} control steps, {record.outcome}) vs plain numpy Euler loop "
        f"{base_wall:.3f} s ({len(path)} control steps, bench/baseline.py); max track gap {gap * 1e3:.1f} mm"
    )


# ---------------------------------------------------------------------------------------------------- batched,
# recording

# P3: episodes per run_batch call (all the same scenario and law, as a campaign's repeated runs would be).
BATCH_EPISODES, QUICK_BATCH_EPISODES = 64, 32
BATCH_REPEATS = 2  # at most: a batched run is N episodes long


@measure("P3", "<=0.2")
def batched_versus_plain_python(b: Bench) -> tuple[float, str]:
    n = QUICK_BATCH_EPISODES if b.quick else BATCH_EPISODES
    scenarios, policy = [b.scenario] * n, (b.law, b.law.Params())
    _, single = b.core["episode"]
    arrays = [f.name for f in dataclasses.fields(EpisodeRecord) if isinstance(getattr(single, f.name), np.ndarray)]

    def batched() -> bool:
        """The batched run, checked against run_episode's record; the records are not kept (memory)."""
        records = run_batch(scenarios, policy, nthread=1)
        return all(
            r.outcome == single.outcome
            and r.error == single.error
            and all(np.array_equal(getattr(r, a), getattr(single, a), equal_nan=True) for a in arrays)
            for r in records
        )

    timed = side_by_side(
        min(b.repeats, BATCH_REPEATS), batched=batched, baseline=lambda: baseline.fly(b.scenario, b.law.Params())
    )
    (wall, identical), (base_wall, path) = timed["batched"], timed["baseline"]
    per_episode = wall / n
    steps = len(single.time) - 1
    raw_wall, raw_steps = b.core["raw"]
    physics_us = raw_wall / raw_steps * b.scenario.substeps * 1e6
    threads = ""
    if not b.quick:
        cpus = os.cpu_count() or 1
        all_wall, _ = side_by_side(1, fn=lambda: len(run_batch(scenarios, policy, nthread=0)))["fn"]
        threads = f"; on all {cpus} CPUs (nthread=0) {all_wall / n:.3f} s per episode = {all_wall / n / base_wall:.3f}"
    return per_episode / base_wall, (
        f"run_batch of {n} x {TASK}/{LAW} on 1 thread: {wall:.2f} s = {per_episode:.3f} s per episode, "
        f"{per_episode / steps * 1e6:.1f} us per episode-control-step (of which {b.scenario.substeps} raw mj_steps "
        f"cost {physics_us:.1f} us: the floor is {physics_us / (base_wall / len(path) * 1e6):.2f}) vs plain numpy loop "
        f"{base_wall:.3f} s per episode{threads}; every record bit-identical to run_episode: {identical}"
    )


@measure("P6", "<=0.1")
def recording_overhead(b: Bench) -> tuple[float, str]:
    _, record = b.core["episode"]
    params = dataclasses.asdict(b.law.Params())
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bench.rrd"
        # Side by side with the episode itself, so that both see the same machine load.
        timed = side_by_side(
            b.repeats,
            episode=lambda: run_episode(b.env),
            save=lambda: save_recording(record, path, controller=LAW, params=params),
        )
        size = path.stat().st_size
    (wall, _), (save_wall, _) = timed["episode"], timed["save"]
    return save_wall / wall, (
        f"save_recording of the {len(record.time)}-row episode record: {save_wall:.3f} s ({size / 1e6:.1f} MB .rrd) "
        f"vs its run_episode {wall:.3f} s, timed side by side"
    )


# ---------------------------------------------------------------------------------------------------- rendered camera

SENSOR_FRAMES = 200  # frames per timing of S1 (quick: 60)


def _rendered(scenario):
    return dataclasses.replace(scenario, sensor=dataclasses.replace(scenario.sensor, mode="rendered"))


class _RawCubemap:
    """The floor the sensor is measured against: the same cubemap (same model, scene flags, viewports and buffer)
    drawn with mjv_updateScene + mjr_render per face and read back whole with mjr_readPixels — no decoding."""

    def __init__(self, camera) -> None:
        self.camera = camera
        self.rgb = np.empty((camera.height_px, camera.width_px, 3), dtype=np.uint8)

    def frame(self, qpos) -> None:
        c = self.camera
        c.render(c.pose(qpos))
        mujoco.mjr_readPixels(self.rgb, None, c._full, c._ctx)

    def frame_row(self, qpos) -> None:
        """The same draw, reading back only the horizon row (as the sensor does), undecoded."""
        c = self.camera
        c.render(c.pose(qpos))
        mujoco.mjr_readPixels(c._row_rgb, None, c._row_rect, c._ctx)


@measure("S1", "<=1.25")
def sensor_cost_per_frame(b: Bench) -> tuple[float, str]:
    from uav_mj import world as world_module
    from uav_mj.sensing.camera import Camera

    scenario = _rendered(b.scenario)
    # a frame every control step (20 Hz), so every call renders; panoramas every 2 s as in an episode (amortised)
    scenario = dataclasses.replace(scenario, sensor=dataclasses.replace(scenario.sensor, rate_hz=20.0))
    world = world_module.build(scenario)
    camera = Camera([scenario], scenario.slots, scenario.sim.control_period_s, [world])  # one lane
    cube = camera._backends[0]
    raw = _RawCubemap(cube)
    frames = 60 if b.quick else SENSOR_FRAMES
    # A pass along the two_obstacles track (both obstacles in view, the UAV yawing a little).
    xs = np.linspace(0.0, 900.0, frames)
    poses = [np.array([x, 10.0 * np.sin(x / 80.0), 0.2 * np.sin(x / 50.0)]) for x in xs]
    velocity = np.array([0.9, 0.0])

    centres, radius = world.obstacle_xy[None], world.obstacle_radius[None]

    def sensor() -> int:
        for q in poses:
            camera.read(q[None], q[None, :2], velocity[None], q[None, 2], centres, radius, None)
        return frames

    def render_only() -> int:
        for q in poses:
            raw.frame(q)
        return frames

    def render_row() -> int:
        for q in poses:
            raw.frame_row(q)
        return frames

    timed = side_by_side(b.repeats, sensor=sensor, raw=render_only, row=render_row)
    per_sensor, per_raw, per_row = (timed[k][0] / frames for k in ("sensor", "raw", "row"))
    r = scenario.sensor.resolution
    camera.close()
    return per_sensor / per_raw, (
        f"one rendered-camera frame (Camera.read: truth geometry, render {cube.faces} faces of {r}x{r} px, read back "
        f"the horizon row, decode, extract; a panorama for the recording every 40th frame) {per_sensor * 1e3:.2f} ms "
        f"vs a raw mjv_updateScene + mjr_render per face + mjr_readPixels of the whole "
        f"{cube.width_px}x{cube.height_px} cubemap {per_raw * 1e3:.2f} ms "
        f"({frames} frames along the {TASK} track); the same draw with only the horizon row read back, undecoded: "
        f"{per_row * 1e3:.2f} ms (the sensor's decoding, extraction and panoramas cost "
        f"{(per_sensor / per_row - 1) * 100:+.0f} % on top)"
    )


@measure("S2", "<=120")
def rendered_episode_wall_time(b: Bench) -> tuple[float, str]:
    scenario = _rendered(b.scenario)
    env = make_environment(scenario, b.law.policy(b.law.Params()))
    wall, record = side_by_side(1, episode=lambda: run_episode(env))["episode"]
    c = scenario.sensor
    frames = int(record.sensed.sum())
    return wall, (
        f"wall time (s) of one rendered {TASK} episode with the camera's defaults ({c.resolution} px x {c.faces} "
        f"faces, {1 / c.period_s(scenario.sim.control_period_s):g} Hz, {c.effective_estimator}): "
        f"{record.time[-1]:.0f} s of sim time, {len(record.time)} control steps, {frames} frames "
        f"({wall / frames * 1e3:.2f} ms per frame incl. the episode's share), {record.outcome}; one run"
    )
