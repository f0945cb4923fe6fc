"""Closed loop with the rendered camera: the paper's law flies the paper's three scenarios on widths measured from
MuJoCo images, reaches the goal without violating the safety radius, and passes each obstacle within 15 % of the
distance it keeps with the geometric camera.

CI budget: the three scenarios fly at 128 px per face and 2 Hz (~2 250 frames each); one `heavy` variant flies the
defaults (256 px, 5 Hz, least squares) on two_obstacles (~5 600 frames). The paper's finite difference on rendered
widths is *not* asserted to work: it does not (docs/camera.md, "Estimators"; it passes 34-55 % off the geometric
distances).
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from controllers.registry import LAWS
from tasks.registry import TASKS
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.outputs.metrics import evaluate
from uav_mj.outputs.rrd import save_recording

LAW = LAWS["expansion_rate"]
TOLERANCE = 0.15
CI_CAMERA = {"mode": "rendered", "resolution": 128, "rate_hz": 2.0}
_cache: dict[tuple, object] = {}


def rendered(task: str, **camera):
    key = (task, tuple(sorted(camera.items())))
    if key not in _cache:
        s = TASKS[task]
        scenario = replace(s, sensor=replace(s.sensor, **camera))
        _cache[key] = run_episode(make_environment(scenario, LAW.policy(LAW.Params())))
    return _cache[key]


def assert_like_geometric(record, geometric_record) -> None:
    m, g = evaluate(record), evaluate(geometric_record)
    assert m.outcome == "reached_goal", m.outcome
    assert not m.safety_violated
    for o, og in zip(m.obstacles, g.obstacles):
        assert abs(o.min_distance_m - og.min_distance_m) <= TOLERANCE * og.min_distance_m, (o, og)
        assert o.passed_on == og.passed_on
        assert o.perception.frames > 100


@pytest.mark.parametrize("task", ["single_obstacle", "two_obstacles", "size_error"])
def test_rendered_camera_flies_the_paper_scenarios_like_the_geometric_one(paper_runs, task):
    record = rendered(task, **CI_CAMERA)
    assert_like_geometric(record, paper_runs[task, LAW.name].record)
    every = round(1.0 / (CI_CAMERA["rate_hz"] * TASKS[task].sim.control_period_s))
    np.testing.assert_array_equal(np.flatnonzero(record.sensed), np.arange(0, len(record.time), every))
    # between frames the measurement is held, the truth moves on
    held = ~record.sensed
    np.testing.assert_array_equal(record.width[1:][held[1:]], record.width[:-1][held[1:]])


def test_size_error_does_not_change_the_rendered_flight():
    """The paper's claim holds with pixels too: the expansion rate needs no size prior."""
    a, b = rendered("single_obstacle", **CI_CAMERA), rendered("size_error", **CI_CAMERA)
    np.testing.assert_array_equal(a.xy, b.xy)


def test_rendered_episodes_are_bit_identical_and_recorded_with_the_camera(tmp_path: Path):
    s = TASKS["two_obstacles"]
    scenario = replace(
        s, sensor=replace(s.sensor, mode="rendered", resolution=64, rate_hz=5.0), sim=replace(s.sim, time_limit_s=30.0)
    )
    env = make_environment(scenario, LAW.policy(LAW.Params()))
    first, second = run_episode(env), run_episode(env)
    for name in ("xy", "width", "bearing", "width_rate", "visible", "camera", "camera_time"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name), err_msg=name)
    assert first.camera.shape == (16, 60, 360)  # every 2 s from t = 0
    assert set(np.unique(first.camera)) == {0, 1, 2}  # both obstacles ahead
    path = save_recording(first, tmp_path / "r.rrd", controller=LAW.name, params={})
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        entities = {chunk.entity_path for chunk in RrdReader(path).stream()}
    assert {
        "/camera",
        "/camera/panorama",
        "/camera/ticks",
        "/sensor/obstacle_1/width/estimate",
        "/sensor/obstacle_1/width/truth",
    } <= entities
    assert path.stat().st_size < 2_000_000
    # Azimuth ticks relative to the heading under the panorama (column c spans azimuth 180 - c .. 179 - c deg).
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        ticks = [c.to_record_batch() for c in RrdReader(path).stream() if c.entity_path == "/camera/ticks"]
    batch = next(b for b in ticks if "Points2D:labels" in b.schema.names)
    labels = batch.column("Points2D:labels").flatten().to_pylist()
    x = np.array(batch.column("Points2D:positions").flatten().flatten().to_pylist()).reshape(-1, 2)[:, 0]
    assert dict(zip(labels, x)) == {
        "+180°": 0.0,
        "+90° left": 90.0,
        "0° ahead": 180.0,
        "−90° right": 270.0,
        "−180°": 360.0,
    }


@pytest.mark.heavy
def test_defaults_fly_two_obstacles_like_the_geometric_camera(paper_runs):
    """The rendered camera's defaults (256 px, 5 Hz, least squares over 10 s) on the scenario with two obstacles."""
    record = rendered("two_obstacles", mode="rendered")
    assert_like_geometric(record, paper_runs["two_obstacles", LAW.name].record)
    g = evaluate(paper_runs["two_obstacles", LAW.name].record)
    for o, og in zip(evaluate(record).obstacles, g.obstacles):
        assert abs(o.min_distance_m - og.min_distance_m) <= 0.03 * og.min_distance_m  # measured: within 1 %
