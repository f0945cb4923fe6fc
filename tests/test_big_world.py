"""Big worlds (issue 16): a forest of cylinders flies in memory that follows the obstacles that matter, with the
same numbers as storing everything.

A 300-cylinder forest (more than record.SPARSE_OBSTACLES) flown for 120 s: its record keeps per-obstacle series
only where an obstacle is in range or reported; the metrics equal those of the dense record (every obstacle in every
row) and a brute-force closest approach along the flown path; the engines agree bit for bit; the console and the
recording name the closest obstacles (10 and 5). The committed 2000-cylinder file is what tasks/forest.py writes.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from controllers.registry import LAWS
from tasks import forest
from tasks.paper import two_obstacles
from tasks.run import human_summary
from uav_mj.batch import run_batch
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.outputs import record as record_module
from uav_mj.outputs.metrics import LISTED, evaluate, path_geometry
from uav_mj.outputs.record import _PER_OBSTACLE, _TRUTH, EpisodeRecord, ObstacleSeries
from uav_mj.outputs.summary import summary
from uav_mj.scenario import Sim, load_scenario

LAW = LAWS["expansion_rate"]
RANGE_M = 80.0
# 300 cylinders over 600 m x 600 m; 2 m/s for 120 s: the UAV meets a few dozen of them, the rest stay out of range.
FOREST = replace(
    forest.build(300, seed=1, side_m=600.0, length_m=500.0, range_m=RANGE_M),
    uav=replace(forest.build(1, side_m=600.0, length_m=500.0).uav, speed=2.0),
    sim=Sim(time_limit_s=120.0),
)
RECORD_FIELDS = [f.name for f in dataclasses.fields(EpisodeRecord) if f.name not in ("scenario", "law_wall_s")]


def _fly(scenario=FOREST, law=LAW, on_step=None) -> EpisodeRecord:
    return run_episode(make_environment(scenario, law.policy(law.Params())), on_step=on_step)


@pytest.fixture(scope="module")
def sparse() -> EpisodeRecord:
    return _fly()


@pytest.fixture(scope="module")
def dense() -> EpisodeRecord:
    saved = record_module.SPARSE_OBSTACLES
    record_module.SPARSE_OBSTACLES = 10**9  # store every obstacle at every row, as a small world does
    try:
        return _fly()
    finally:
        record_module.SPARSE_OBSTACLES = saved


def _metrics(record: EpisodeRecord, near_miss_m: float = 10.0) -> dict:
    m = dataclasses.asdict(evaluate(record, near_miss_m))
    m.pop("law_time_per_decision_s")  # measured wall time
    return m


def test_the_forest_is_big_and_flies_past_many_cylinders(sparse: EpisodeRecord) -> None:
    assert len(FOREST.obstacles) > record_module.SPARSE_OBSTACLES
    assert sparse.sparse and isinstance(sparse.visible, ObstacleSeries)
    assert len(sparse.time) > 1000 and 20 <= len(sparse.visible.tracked) < len(FOREST.obstacles) / 2


def test_only_the_obstacles_that_matter_are_stored(sparse: EpisodeRecord, dense: EpisodeRecord) -> None:
    """An entry is stored exactly where the obstacle is in range or reported (visible, a measurement, estimate or
    term not 0); elsewhere the measurements are the defaults and the truth is not kept."""
    matters = (dense.true_distance <= RANGE_M) | dense.visible
    for f in ("bearing", "width", "width_rate", "obstacle_terms"):
        matters |= np.nan_to_num(getattr(dense, f)) != 0.0
    stored = ~np.isnan(np.asarray(sparse.true_distance))
    assert np.array_equal(stored, matters)
    assert stored.sum() == len(sparse.visible.rows) < 0.1 * stored.size
    for f in _PER_OBSTACLE:
        got, want = np.asarray(getattr(sparse, f)), getattr(dense, f)
        if f in _TRUTH:
            assert np.array_equal(got[stored], want[stored]), f
        else:  # the defaults an unseen obstacle has, exactly: the whole (T, N) array is the dense one
            assert np.array_equal(got, want, equal_nan=True), f
    for f in RECORD_FIELDS:
        a, b = getattr(sparse, f), getattr(dense, f)
        if f not in _PER_OBSTACLE:
            assert np.array_equal(a, b, equal_nan=True) if isinstance(a, np.ndarray) else a == b, f


def test_metrics_equal_storing_everything(sparse: EpisodeRecord, dense: EpisodeRecord) -> None:
    for near_miss_m in (10.0, 100.0):  # a threshold beyond the sensor's range needs the path's distances
        assert _metrics(sparse, near_miss_m) == _metrics(dense, near_miss_m)
    m = evaluate(sparse)
    assert sum(o.perception.frames > 0 for o in m.obstacles) == len(sparse.visible.tracked)


def test_closest_approach_is_the_brute_force_one(sparse: EpisodeRecord) -> None:
    """Each obstacle's closest approach against a plain loop over the flown chords (an independent formula)."""
    m = evaluate(sparse)
    xy = sparse.xy
    a, b = xy[:-1], xy[1:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    for i, o in enumerate(FOREST.obstacles):
        c = np.asarray(o.position)
        u = np.clip(np.einsum("ij,ij->i", c - a, ab) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
        brute = float(np.min(np.linalg.norm(a + u[:, None] * ab - c, axis=1)))
        assert math.isclose(m.obstacles[i].min_distance_m, brute, rel_tol=0, abs_tol=1e-9)
        assert math.isclose(m.obstacles[i].min_clearance_m, brute - o.radius, rel_tol=0, abs_tol=1e-9)


def test_path_geometry_in_pruned_blocks_equals_one_pass(sparse: EpisodeRecord, monkeypatch) -> None:
    import uav_mj.outputs.metrics as metrics

    pruned = path_geometry(sparse, 30.0, nearest=True)
    monkeypatch.setattr(metrics, "GEOMETRY_CHUNK", 1 << 40)  # the whole (T, N) arrays at once
    whole = path_geometry(sparse, 30.0, nearest=True)
    for f in dataclasses.fields(whole):
        assert np.array_equal(getattr(pruned, f.name), getattr(whole, f.name)), f.name
    rel = sparse.xy[:, None, :] - np.array([o.position for o in FOREST.obstacles])
    radii = np.array([o.radius for o in FOREST.obstacles])
    assert np.array_equal(whole.nearest, np.min(np.hypot(rel[..., 0], rel[..., 1]) - radii, axis=1))


def test_engines_agree_bit_for_bit_with_small_worlds_in_the_batch(sparse: EpisodeRecord) -> None:
    """A big world in a batch with small ones (and another big one joining mid-flight): every record equals its
    episode flown alone."""
    other = replace(FOREST, seed=3, sim=Sim(time_limit_s=60.0))
    small = replace(two_obstacles, sim=Sim(time_limit_s=60.0))
    scenarios = [FOREST, small, other, small]
    batch = run_batch(scenarios, (LAW, LAW.Params()))
    for s, got in zip(scenarios, batch):
        want = sparse if s is FOREST else _fly(s)
        assert got.sparse == want.sparse == (s is not small)
        assert got.outcome == want.outcome
        for f in RECORD_FIELDS:
            a, b = getattr(got, f), getattr(want, f)
            if isinstance(a, (np.ndarray, ObstacleSeries)):
                assert np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True), f
            else:
                assert a == b, f


def test_the_growing_record_reads_like_the_finished_one(sparse: EpisodeRecord) -> None:
    """What a live viewer reads row by row (record.LaneView) is the finished record's row."""
    seen = []

    def look(view) -> None:
        if view.rows % 397 == 0:
            k = view.rows - 1
            seen.append((k, view.arrays["visible"][k], view.arrays["true_distance"][k], view.arrays["width"][k]))

    _fly(on_step=look)
    assert seen
    for k, visible, distance, width in seen:
        assert np.array_equal(visible, sparse.visible[k]) and np.array_equal(width, sparse.width[k])
        assert np.array_equal(distance, sparse.true_distance[k], equal_nan=True)


def test_console_names_the_closest_and_counts_the_rest(sparse: EpisodeRecord) -> None:
    data = summary(FOREST.name, LAW.name, {}, evaluate(sparse), None, FOREST)
    text = human_summary(data)
    clearances = sorted(o["min_clearance_m"] for o in data["obstacles"])
    lines = [x for x in text.splitlines() if "min distance" in x]
    assert len(lines) == LISTED and len(data["obstacles"]) == 300
    assert [float(x.split("surface clearance ")[1].split(" m")[0]) for x in lines] == pytest.approx(
        clearances[:LISTED], abs=0.006
    )
    assert f"the {LISTED} closest of 300 obstacles" in text and f"… and {300 - LISTED} more" in text


def test_recording_logs_the_closest_obstacles_only(sparse: EpisodeRecord, tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    from uav_mj.outputs.rrd import PLOTTED_CLOSEST, save_recording

    m = evaluate(sparse)
    path = save_recording(sparse, tmp_path / "forest.rrd", controller=LAW.label, params={}, metrics=m)
    entities = {chunk.entity_path for chunk in RrdReader(path).stream()}
    named = {e.split("/")[2] for e in entities if e.startswith("/sensor/")}
    closest = sorted(m.obstacles, key=lambda o: o.min_clearance_m)[:PLOTTED_CLOSEST]
    assert named == {o.name for o in closest}
    assert {"/state/clearance/nearest", "/control/obstacle_terms/all", "/world/obstacles"} <= entities
    assert path.stat().st_size < 2_000_000


def test_the_committed_forest_is_what_the_module_writes() -> None:
    path = forest.DEFAULT_OUT
    s = forest.build()
    assert path.read_text(encoding="utf-8") == forest.to_toml(s, forest.header(2000, 0, 200.0))
    loaded = load_scenario(path)
    assert loaded == s and len(loaded.obstacles) == 2000
    xy = np.array([o.position for o in loaded.obstacles])
    radii = np.array([o.radius for o in loaded.obstacles])
    assert np.all((radii >= 2.0) & (radii <= 6.0)) and np.ptp(xy, axis=0).max() <= 2000.0
    assert forest.reachable(loaded)
