"""Rerun recordings: the .rrd layout, its values against the record at the recorded rate (the default and the full
rate), the default blueprint, the comparison of laws, atomic saving, and the live hook.

Files are read back with `rerun.chunk.RrdReader`; the `rerun` executable (when installed) checks `rrd verify` and
plays the viewer's part for the live stream (`rerun --save` stores what it receives).
"""

from __future__ import annotations

import copy
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import warnings
from collections import defaultdict
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
import rerun.blueprint as rrb

from controllers.registry import LAWS
from tasks.paper import two_obstacles
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.errors import InputError
from uav_mj.outputs import rrd as recording
from uav_mj.outputs.live import LiveStream
from uav_mj.outputs.record import EpisodeRecord
from uav_mj.outputs.rrd import Run, save_comparison, save_recording
from uav_mj.params import as_dict
from uav_mj.scenario import SensorSpec, Sim

os.environ.setdefault("CI", "1")  # the rerun executable sends no usage data under CI


def _rerun_executable() -> str | None:
    """The rerun binary itself: the venv's `rerun` script is a Python wrapper that answers SIGINT by killing the
    binary outright, before it can finish the file it is saving."""
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).with_name("rerun")
        if binary.is_file() and os.access(binary, os.X_OK):
            return str(binary)
    except ImportError:
        pass
    wrapper = Path(sys.executable).with_name("rerun")
    return str(wrapper) if wrapper.exists() else shutil.which("rerun")


RERUN_EXE = _rerun_executable()
needs_rerun = pytest.mark.skipif(RERUN_EXE is None, reason="the rerun executable is not installed")

# 60 s of two_obstacles with a 390 m sensor: obstacle_1 (400.5 m away) comes into view after ~11 s, obstacle_2
# (602 m) never does, and obstacle_1 carries a wrong size prior — every masking and optional-entity rule is used.
SCENE = replace(
    two_obstacles,
    name="short_two",
    sensor=SensorSpec(range=390.0),
    sim=Sim(time_limit_s=60.0),
    obstacles=(replace(two_obstacles.obstacles[0], estimated_radius=5.0), two_obstacles.obstacles[1]),
)
LAW = LAWS["expansion_rate"]
PARAMS = LAW.Params()


def _run(on_step=None) -> EpisodeRecord:
    return run_episode(make_environment(SCENE, LAW.policy(PARAMS)), on_step=on_step)


def _read(path: Path) -> dict[str, list[pa.RecordBatch]]:
    from rerun.chunk import RrdReader

    out: dict[str, list[pa.RecordBatch]] = defaultdict(list)
    with warnings.catch_warnings():
        # `rerun --save` streams to disk and writes no footer (manifest); `stream()` reads such files in full.
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        for chunk in RrdReader(path).stream():
            out[chunk.entity_path].append(chunk.to_record_batch())
    return out


def _column(batches: list[pa.RecordBatch], name: str) -> pa.Array:
    parts = [b.column(name) for b in batches if name in b.schema.names]
    return pa.concat_arrays(parts) if parts else pa.array([], type=pa.null())


def _scalars(data: dict[str, list[pa.RecordBatch]], entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time in s, values) of a Scalars series, in time order."""
    batches = [b for b in data["/" + entity] if "Scalars:scalars" in b.schema.names]
    t = np.concatenate([b.column("sim_time").to_numpy().astype("int64") for b in batches]) / 1e9
    v = np.concatenate([b.column("Scalars:scalars").flatten().to_numpy() for b in batches])
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def _vec2(batches: list[pa.RecordBatch], name: str) -> np.ndarray:
    return _column(batches, name).flatten().flatten().to_numpy().reshape(-1, 2)


RATES = {"default": recording.RECORD_RATE_HZ, "full": None}


def _step(rate_hz: float | None) -> int:
    return recording.record_step(SCENE.sim.control_period_s, rate_hz)


def _save(record: EpisodeRecord, path: Path, rate_hz: float | None = recording.RECORD_RATE_HZ, **kwargs) -> Path:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any rerun warning (bad data dropped silently) fails the test
        return save_recording(
            record,
            path,
            controller=kwargs.pop("controller", LAW.name),
            params=kwargs.pop("params", as_dict(PARAMS)),
            rate_hz=rate_hz,
            **kwargs,
        )


@pytest.fixture(scope="module")
def record() -> EpisodeRecord:
    return _run()


@pytest.fixture(scope="module", params=list(RATES))
def saved(
    request: pytest.FixtureRequest, record: EpisodeRecord, tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, float | None]:
    """The episode saved at the default rate and at the full rate."""
    rate = RATES[request.param]
    path = tmp_path_factory.mktemp(f"rrd_{request.param}") / "episode.rrd"
    units = {f.name: f.metadata["unit"] for f in fields(PARAMS) if f.metadata["unit"]}
    return _save(record, path, rate, recording_id="test-episode", units=units), rate


@pytest.fixture(scope="module")
def data(saved: tuple[Path, float | None]) -> dict[str, list[pa.RecordBatch]]:
    return _read(saved[0])


def _has_scalars(data: dict[str, list[pa.RecordBatch]], entity: str) -> bool:
    return any("Scalars:scalars" in b.schema.names and b.num_rows for b in data.get("/" + entity, []))


def _series_name(data: dict[str, list[pa.RecordBatch]], entity: str) -> str:
    return _column(data["/" + entity], "SeriesLines:names").flatten().to_pylist()[0]


def _blueprint(path: Path) -> tuple[dict[str, dict], dict[str, dict]]:
    """(views by entity path with their components, every other blueprint entity's components)."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    entries: dict[str, dict] = defaultdict(dict)
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:
                entries[chunk.entity_path][name] = batch.column(name).to_pylist()[-1]
    views: dict[str, dict] = {}
    for entity, comps in entries.items():
        if "ViewBlueprint:class_identifier" in comps:
            view = dict(comps)
            for sub in ("ViewContents", "TimeAxis", "ScalarAxis", "PlotLegend", "VisualBounds2D"):
                view.update(entries.get(f"{entity}/{sub}", {}))
            views[entity] = view
    return views, entries


def _time_series_views(path: Path) -> list[dict]:
    views, _ = _blueprint(path)
    return [v for v in views.values() if v["ViewBlueprint:class_identifier"][0] == "TimeSeries"]


def test_scenario_exercises_masking(record: EpisodeRecord) -> None:
    assert 0 < record.visible[:, 0].sum() < len(record.time)
    assert not record.visible[:, 1].any()


def test_layout_entities(saved: tuple[Path, float | None], data: dict[str, list[pa.RecordBatch]]) -> None:
    path, _ = saved
    assert path.is_file() and path.name == "episode.rrd"
    expected = {
        "summary",
        "world/obstacles",
        "world/obstacles/labels",
        "world/obstacles/obstacle_1/assumed",
        "world/goal",
        "world/start",
        "world/grid",
        "world/scale",
        "world/path",
        "world/path/flown",
        "world/uav",
        "state/heading",
        "state/turn_rate",
        "control/command/applied",
        "control/goal_term",
        "control/damping_term",
        "control/obstacle_terms/obstacle_1",
        "control/obstacle_terms/obstacle_2",
        "state/clearance/obstacle_1",
        "state/clearance/obstacle_2",
        "state/clearance/safety_radius",
        "world/obstacles/obstacle_1/closest",
        "world/obstacles/obstacle_2/closest",
    }
    for name in ("obstacle_1", "obstacle_2"):
        for quantity in ("bearing", "width", "expansion_rate"):
            expected.add(f"sensor/{name}/{quantity}/truth")
    expected.add("sensor/obstacle_1/expansion_rate/estimate")  # the only measurement that differs from the truth
    present = set(data)
    assert {"/" + e for e in expected} <= present
    # No empty entities, no series of a feature that is off: the geometric camera measures bearing and width
    # exactly (one series), obstacle_2 is never seen, there is no wind, no lag or delay, and the actuator limit
    # never bound (commanded = applied).
    absent = {
        "/world/obstacles/obstacle_2/assumed",
        "/sensor/obstacle_1/width/estimate",
        "/sensor/obstacle_1/bearing/estimate",
        "/sensor/obstacle_2/expansion_rate/estimate",
        "/control/command/commanded",
        "/control/command/achieved",
        "/camera/panorama",
        "/world/uav/wind",
    }
    assert not absent & present
    assert not any(e.startswith("/wind") for e in present)
    for entity, batches in data.items():
        if any("SeriesLines:names" in b.schema.names for b in batches):
            assert _has_scalars(data, entity[1:]), f"{entity} is named in a legend but has no data"


def test_file_has_default_blueprint(saved: tuple[Path, float | None]) -> None:
    from rerun.chunk import RrdReader

    reader = RrdReader(saved[0])
    assert len(reader.recordings()) == 1
    assert len(reader.blueprints()) == 1


def _decimated_series(record: EpisodeRecord) -> dict[str, np.ndarray]:
    """Every decimated series of the test episode, at the full rate, as the recording computes its values."""
    out = {
        "state/heading": np.degrees(np.unwrap(record.heading)),
        "state/turn_rate": np.degrees(record.turn_rate),
        "control/command/applied": record.applied,
        "control/goal_term": record.goal_term,
        "control/damping_term": record.damping_term,
    }
    for i, o in enumerate(SCENE.obstacles):
        out[f"sensor/{o.name}/bearing/truth"] = np.degrees(np.unwrap(record.true_bearing[:, i]))
        out[f"sensor/{o.name}/width/truth"] = np.degrees(record.true_width[:, i])
        out[f"sensor/{o.name}/expansion_rate/truth"] = np.degrees(record.true_width_rate[:, i])
        out[f"state/clearance/{o.name}"] = record.true_distance[:, i] - o.radius
        out[f"control/obstacle_terms/{o.name}"] = record.obstacle_terms[:, i]
    return out


def test_series_match_record_at_the_recorded_rate(
    record: EpisodeRecord, saved: tuple[Path, float | None], data: dict[str, list[pa.RecordBatch]]
) -> None:
    _, rate = saved
    step = _step(rate)
    assert step == (1 if rate is None else 10)
    for entity, full in _decimated_series(record).items():
        t, v = _scalars(data, entity)
        finite = np.flatnonzero(np.isfinite(full))
        rows = np.searchsorted(record.time, t - 1e-9)
        np.testing.assert_allclose(record.time[rows], t, rtol=0, atol=1e-9, err_msg=entity)
        np.testing.assert_array_equal(v, full[rows], err_msg=entity)  # the record's values, not resampled
        if rate is None:
            np.testing.assert_array_equal(rows, finite, err_msg=entity)  # every row
            continue
        # The recorded rate: every `step`-th finite row and the last ...
        grid = finite[np.arange(0, len(finite), step)]
        assert set(grid) | {finite[-1]} <= set(rows), entity
        assert len(rows) < len(finite) / 2, entity
        # ... and wherever else a line between them would be off: the plot is the full-rate one to within the
        # tolerance (a fraction of a pixel).
        bound = recording.SMOOTH_TOLERANCE * np.ptp(full[finite]) + 1e-12
        err = np.abs(np.interp(record.time[finite], t, v) - full[finite])
        assert err.max() <= bound, (entity, err.max(), bound)

    # Estimates keep every camera frame in which the obstacle is visible (here the camera runs every step).
    seen = record.visible[:, 0] & record.sensed
    t_est, est = _scalars(data, "sensor/obstacle_1/expansion_rate/estimate")
    np.testing.assert_allclose(t_est, record.time[seen], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(est, np.degrees(record.width_rate[seen, 0]))
    # The last row has no command (NaN): dropped, not logged.
    _, applied = _scalars(data, "control/command/applied")
    assert np.isfinite(applied).all()


def test_measured_equal_to_true_is_one_series(record: EpisodeRecord, data: dict[str, list[pa.RecordBatch]]) -> None:
    seen = record.visible[:, 0]
    assert np.array_equal(record.width[seen, 0], record.true_width[seen, 0])  # the premise
    assert _series_name(data, "sensor/obstacle_1/width/truth") == "obstacle_1 measured = true"
    assert _series_name(data, "sensor/obstacle_2/width/truth") == "obstacle_2 true (never seen)"
    assert _series_name(data, "sensor/obstacle_1/expansion_rate/estimate") == "obstacle_1 estimated"
    assert _series_name(data, "sensor/obstacle_1/expansion_rate/truth") == "obstacle_1 true"


def test_decimation_keeps_what_a_line_would_miss() -> None:
    t = np.arange(0.0, 200.0, 0.05)
    v = np.sin(t / 20.0)
    v[740:746] += 0.5 * np.hanning(6)  # a 0.3 s blip at t = 37 s, between two 0.5 s samples
    v[-1] = np.nan
    rows = recording.smooth_rows(t, v, 10)
    finite = np.flatnonzero(np.isfinite(v))
    assert set(range(0, len(finite), 10)) <= set(rows) and finite[-1] in rows and len(t) - 1 not in rows
    assert set(range(741, 745)) <= set(rows)  # the blip is kept ...
    assert len(rows) < 0.15 * len(t)  # ... and the smooth rest decimated
    err = np.abs(np.interp(t[finite], t[rows], v[rows]) - v[finite])
    assert err.max() <= recording.SMOOTH_TOLERANCE * np.ptp(v[finite])
    np.testing.assert_array_equal(recording.smooth_rows(t, v, 1), finite)
    assert len(recording.smooth_rows(t, np.full_like(t, np.nan), 10)) == 0


@pytest.mark.parametrize("rate, step", [(20.0, 1), (10.0, 2), (2.0, 10), (0.5, 40), (None, 1)])
def test_record_step(rate, step) -> None:
    assert recording.record_step(0.05, rate) == step


@pytest.mark.parametrize("rate", [3.0, 40.0, 0.0, -2.0, float("nan"), float("inf"), True, "2"])
def test_record_step_rejects_rates_that_do_not_divide_the_control_rate(rate) -> None:
    with pytest.raises(
        InputError,
        match=r"record rate .* is invalid: must be 'full' or a rate in Hz that divides "
        r"the control rate 20 Hz \(20, 10, 5, 4, 2, 1, 0.5",
    ):
        recording.record_step(0.05, rate)


def test_save_refuses_a_bad_rate_before_writing(record: EpisodeRecord, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="record rate 3"):
        save_recording(record, tmp_path / "x.rrd", controller=LAW.name, params={}, rate_hz=3.0)
    assert list(tmp_path.iterdir()) == []


def test_map_is_north_up_and_decimated(
    record: EpisodeRecord, saved: tuple[Path, float | None], data: dict[str, list[pa.RecordBatch]]
) -> None:
    _, rate = saved
    uav = [b for b in data["/world/uav"] if "Points2D:positions" in b.schema.names]
    positions = _vec2(uav, "Points2D:positions")
    rows = recording._map_rows(record, rate)
    step = _step(rate)
    assert set(range(0, len(record.time), step)) | {len(record.time) - 1} <= set(rows)
    assert len(positions) == len(rows) and (rate is None) == (len(rows) == len(record.time))
    # Display frame: x east, y negated (Rerun's 2D view draws +y down); stored as float32.
    np.testing.assert_allclose(positions[:, 0], record.xy[rows, 0], rtol=1e-6)
    np.testing.assert_allclose(positions[:, 1], -record.xy[rows, 1], rtol=1e-6, atol=1e-4)
    # The path between the kept poses is the flown one to within the tolerance of the scene's size.
    between = np.column_stack([np.interp(record.time, record.time[rows], record.xy[rows, k]) for k in (0, 1)])
    assert np.hypot(*(between - record.xy).T).max() <= recording.SMOOTH_TOLERANCE * recording._scene_size(SCENE)
    vectors = _vec2(uav, "Arrows2D:vectors")
    heading = np.arctan2(-vectors[:, 1], vectors[:, 0])
    np.testing.assert_allclose(heading, record.heading[rows], atol=1e-5)
    # Two circles per pose (body, safety), radii static.
    assert len(_vec2(uav, "Ellipses2D:centers")) == 2 * len(rows)
    static = [b for b in data["/world/uav"] if "Ellipses2D:half_sizes" in b.schema.names]
    np.testing.assert_allclose(
        _vec2(static, "Ellipses2D:half_sizes")[:, 0], [SCENE.uav.radius, SCENE.uav.safety_radius]
    )

    obstacles = data["/world/obstacles"]
    centres = _vec2(obstacles, "Ellipses2D:centers")
    np.testing.assert_allclose(centres, [(o.position[0], -o.position[1]) for o in SCENE.obstacles])
    np.testing.assert_allclose(_vec2(obstacles, "Ellipses2D:half_sizes")[:, 0], [o.radius for o in SCENE.obstacles])
    # The names sit beside the circles (just outside each one, above or below), not on them.
    labels = data["/world/obstacles/labels"]
    assert [x.split()[0] for x in _column(labels, "Points2D:labels").flatten().to_pylist()] == [
        "obstacle_1",
        "obstacle_2",
    ]
    anchors = _vec2(labels, "Points2D:positions")
    for (cx, cy), (ax, ay), o in zip(centres, anchors, SCENE.obstacles):
        assert ax == pytest.approx(cx) and o.radius < abs(ay - cy) < o.radius + 60.0
    assumed = _vec2(data["/world/obstacles/obstacle_1/assumed"], "Ellipses2D:half_sizes")
    np.testing.assert_allclose(assumed, [[5.0, 5.0]])


def test_closest_approach_is_drawn(record: EpisodeRecord, data: dict[str, list[pa.RecordBatch]]) -> None:
    k = int(np.argmin(record.true_distance[:, 0]))
    strip = _column(data["/world/obstacles/obstacle_1/closest"], "LineStrips2D:strips").flatten().flatten()
    a, b = np.array(strip.flatten().to_pylist()).reshape(2, 2)
    np.testing.assert_allclose(a, record.xy[k] * [1, -1], rtol=1e-5)
    centre = np.array(SCENE.obstacles[0].position) * [1, -1]
    assert np.hypot(*(b - centre)) == pytest.approx(SCENE.obstacles[0].radius, rel=1e-5)


def test_summary_is_readable(
    record: EpisodeRecord, saved: tuple[Path, float | None], data: dict[str, list[pa.RecordBatch]]
) -> None:
    text = _column(data["/summary"], "TextDocument:text").flatten().to_pylist()[0]
    assert "short_two" in text and LAW.name in text and record.outcome in text
    # Two parameters per table row, each value with its unit.
    assert f"| b | {PARAMS.b} 1/s | k_g | {PARAMS.k_g} 1/s^2 |" in text
    assert f"| k_e | {PARAMS.k_e} s |" in text
    for f in fields(PARAMS):
        assert f"| {f.name} | {getattr(PARAMS, f.name)}" in text
    # Real paragraphs: every line of prose is a paragraph of its own (no two prose lines that would run together).
    lines = text.splitlines()
    for a, b in zip(lines, lines[1:]):
        assert not (a and b and not a.startswith("|") and not b.startswith("|")), (a, b)
    assert ("2 Hz" in text) == (saved[1] is not None) and ("full control rate" in text) == (saved[1] is None)


def test_blueprint_shows_the_whole_episode(
    record: EpisodeRecord, saved: tuple[Path, float | None], data: dict[str, list[pa.RecordBatch]]
) -> None:
    path, _ = saved
    views, entries = _blueprint(path)
    plots = _time_series_views(path)
    assert len(plots) == 8
    end_ns = record.time[-1] * 1e9
    plotted: set[str] = set()
    for v in plots:
        title = v["ViewBlueprint:display_name"][0]
        span = v["TimeAxis:view_range"][0]
        assert span["start"] == 0 and end_ns <= span["end"] <= 1.05 * end_ns, title  # the whole episode
        assert v["PlotLegend:visible"] == [True], title
        contents = v["ViewContents:query"]
        assert contents and all(_has_scalars(data, e) for e in contents), title
        names = [_series_name(data, e) for e in contents]
        assert len(set(names)) == len(names), title  # every series its own name
        lo, hi = v["ScalarAxis:range"][0]
        even = np.linspace(0.0, record.time[-1], 5000)
        values = np.concatenate([np.interp(even, *_scalars(data, e)) for e in contents])
        assert np.mean((values >= lo) & (values <= hi)) >= 0.99, title  # the data is in view (99 % of
        # the time: a brief spike such as the command's kick at t = 0 may run off the plot)
        assert "\u0307" not in title and "\u0308" not in title, title  # no combining dots
        plotted |= set(contents)
    scalar_entities = {e[1:] for e in data if _has_scalars(data, e[1:])}
    assert plotted == scalar_entities  # every series is in a plot
    titles = {v["ViewBlueprint:display_name"][0] for v in plots}
    assert {"angular width θ [deg]", "expansion rate dθ/dt [deg/s]"} <= titles

    # The map: fitted to the scene with a margin, north up.
    (world,) = [v for v in views.values() if v["ViewBlueprint:space_origin"] == ["world"]]
    bounds = world["VisualBounds2D:range"][0]
    for x, y in [SCENE.uav.start, SCENE.goal.position, *(o.position for o in SCENE.obstacles)]:
        assert bounds["x_range"][0] + 20 < x < bounds["x_range"][1] - 20
        assert bounds["y_range"][0] + 20 < -y < bounds["y_range"][1] - 20
    # Opens at the end (following: a finished file gets no more data), side panels collapsed.
    panel = entries["/time_panel"]
    assert panel["TimePanelBlueprint:play_state"] == [rrb.components.PlayState.Following.value]
    assert panel["TimePanelBlueprint:state"] == [rrb.components.PanelState.Collapsed.value]
    assert panel["TimePanelBlueprint:timeline"] == [recording.TIMELINE]
    for side in ("/blueprint_panel", "/selection_panel"):
        assert entries[side]["PanelBlueprint:state"] == [rrb.components.PanelState.Collapsed.value]


def _legend_box_is_free(series, corner: str, y_range, end_s: float, plot_px) -> bool:
    """Whether any sample falls in the legend's box at `corner` (sized as Rerun draws it, at the layout's size)."""
    w = (recording._LEGEND_MARK_PX + recording._LEGEND_CHAR_PX * max(len(x.name) for x in series)) / plot_px[0]
    h = (recording._LEGEND_PAD_PX + recording._LEGEND_ROW_PX * len(series)) / plot_px[1]
    lo, hi = y_range
    t = np.concatenate([x.time for x in series]) / (end_s * (1 + recording._X_MARGIN))
    v = np.clip((np.concatenate([x.values for x in series]) - lo) / (hi - lo), 0, 1)
    in_x = t >= 1 - w if corner.startswith("Right") else t <= w
    in_y = v >= 1 - h if corner.endswith("Top") else v <= h
    return not np.any(in_x & in_y)


@pytest.mark.parametrize("shape", ["rising", "falling", "peak", "dip", "band"])
def test_legend_goes_where_the_data_leaves_room(shape: str) -> None:
    t = np.linspace(0.0, 1000.0, 2001)
    u = t / t[-1]
    curves = {
        "rising": [u, u**2],
        "falling": [1 - u, (1 - u) ** 2],
        "peak": [np.exp(-(((u - 0.5) / 0.1) ** 2))] * 2,
        "dip": [-np.exp(-(((u - 0.5) / 0.1) ** 2))] * 2,
        "band": [np.where(np.arange(len(t)) % 2, 1.0, -1.0), np.sin(40 * u)],
    }[shape]
    series = [recording._Series(f"s/{j}", "x", f"series {j}", (0, 0, 0), t, c) for j, c in enumerate(curves)]
    plot_px = recording._Layout(8, False).plot_px
    corner, y_range = recording._legend_and_range(series, t[-1], plot_px)
    assert _legend_box_is_free(series, corner, y_range, t[-1], plot_px)
    v = np.concatenate(curves)
    assert y_range[0] <= v.min() and v.max() <= y_range[1]  # nothing clipped here


def test_a_brief_spike_does_not_flatten_the_plot() -> None:
    t = np.linspace(0.0, 1000.0, 20001)
    v = 1e-4 * np.sin(t / 50.0)
    v[:10] = -0.01  # the command's kick in the first half second
    lo, hi = recording._y_range([recording._Series("s", "x", "s", (0, 0, 0), t, v)])
    assert -2e-4 < lo < -1e-4 and 1e-4 < hi < 2e-4


def _contrast(rgb: tuple[int, int, int], background: tuple[int, int, int]) -> float:
    def luminance(c):
        lin = [(x / 255) / 12.92 if x / 255 <= 0.03928 else ((x / 255 + 0.055) / 1.055) ** 2.4 for x in c]
        return 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]

    a, b = sorted((luminance(rgb), luminance(background)))
    return (b + 0.05) / (a + 0.05)


def test_every_colour_reads_on_light_and_dark_themes(data: dict[str, list[pa.RecordBatch]]) -> None:
    light, dark = (255, 255, 255), (13, 16, 17)  # Rerun's light and dark view backgrounds
    seen = 0
    for entity, batches in data.items():
        for b in batches:
            for name in b.schema.names:
                if name.endswith(":colors"):
                    for packed in set(b.column(name).flatten().to_pylist()):
                        r, g, bl, alpha = (packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255, packed & 255
                        if alpha < 255:
                            continue  # translucent decoration (the grid)
                        seen += 1
                        assert _contrast((r, g, bl), light) >= 1.8 and _contrast((r, g, bl), dark) >= 1.8, (
                            entity,
                            name,
                            (r, g, bl),
                        )
    assert seen > 20
    assert _contrast((240, 240, 240), light) < 1.8  # the test would have caught the old white


def test_features_that_are_on_get_their_series(tmp_path: Path) -> None:
    # Lag and delay, a limit that binds, wind, and a camera with noise at 5 Hz.
    scene = replace(
        SCENE,
        actuator=replace(SCENE.actuator, lag_s=0.5, delay_s=0.2, max_yaw_accel=0.002),
        wind=replace(SCENE.wind, mean=(0.0, 0.2)),
        sensor=replace(SCENE.sensor, width_noise_deg=0.05, rate_hz=5.0),
        seed=3,
    )
    rec = run_episode(make_environment(scene, LAW.policy(PARAMS)))
    assert np.any(rec.commanded[:-1] != rec.applied[:-1])
    path = _save(rec, tmp_path / "on.rrd")
    data = _read(path)
    for entity in (
        "control/command/commanded",
        "control/command/achieved",
        "wind/velocity/east",
        "wind/velocity/north",
        "sensor/obstacle_1/width/estimate",
        "sensor/obstacle_1/width/truth",
    ):
        assert _has_scalars(data, entity), entity
    assert "/world/uav/wind" in data
    assert _series_name(data, "sensor/obstacle_1/width/estimate") == "obstacle_1 measured"
    # A noisy measurement: every camera frame (5 Hz here) where the obstacle is visible, held between frames.
    frames = rec.visible[:, 0] & rec.sensed
    assert 0 < frames.sum() < rec.visible[:, 0].sum()
    t, w = _scalars(data, "sensor/obstacle_1/width/estimate")
    np.testing.assert_allclose(t, rec.time[frames], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(w, np.degrees(rec.width[frames, 0]))
    mode = _column(data["/sensor/obstacle_1/width/estimate"], "SeriesLines:interpolation_mode").to_pylist()
    assert mode == [[rr.components.InterpolationMode.StepAfter.value]]
    _, achieved = _scalars(data, "control/command/achieved")
    rows = recording.smooth_rows(rec.time, rec.achieved, _step(recording.RECORD_RATE_HZ))
    np.testing.assert_array_equal(achieved, rec.achieved[rows])
    assert len(_time_series_views(path)) == 9  # the wind plot too


@needs_rerun
def test_rrd_verify_passes(saved: tuple[Path, float | None]) -> None:
    result = subprocess.run(
        [RERUN_EXE, "rrd", "verify", str(saved[0])],
        capture_output=True,
        text=True,
        env={**os.environ, "CI": "1"},
        timeout=60,
    )
    assert result.returncode == 0, result.stderr


def test_paper_recordings_are_small_at_the_defaults(tmp_path: Path) -> None:
    """The issue's targets: the whole two_obstacles episode <= 3 MB, the gusty one <= 4 MB; full rate on request."""
    from tasks.registry import GALLERY, TASKS

    sizes = {}
    for name, limit in (("two_obstacles", 3_000_000), ("two_obstacles_gusty", 4_000_000)):
        scenario = {**TASKS, **GALLERY}[name]
        rec = run_episode(make_environment(scenario, LAW.policy(PARAMS)))
        sizes[name] = _save(rec, tmp_path / f"{name}.rrd").stat().st_size
        assert sizes[name] <= limit, (name, sizes[name])
        if name == "two_obstacles":
            full = _save(rec, tmp_path / "full.rrd", rate_hz=None)
            assert full.stat().st_size > 3 * sizes[name]
            assert len(_scalars(_read(full), "state/heading")[0]) == len(rec.time)


def test_failed_save_leaves_no_file(record: EpisodeRecord, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = {"n": 0}
    original = recording._send_series

    def failing(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 5:  # mid-save: the scene and some series are already written
            raise RuntimeError("disk full (simulated)")
        return original(*args, **kwargs)

    monkeypatch.setattr(recording, "_send_series", failing)
    target = tmp_path / "out" / "episode.rrd"
    with pytest.raises(RuntimeError, match="simulated"):
        save_recording(record, target, controller=LAW.name, params={})
    assert calls["n"] == 5
    assert list(target.parent.iterdir()) == []


def test_failed_save_keeps_previous_file(
    record: EpisodeRecord, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "episode.rrd"
    target.write_bytes(b"previous")

    def failing(*args) -> None:
        raise OSError("boom")

    monkeypatch.setattr(recording, "_send_episode", failing)
    with pytest.raises(OSError, match="boom"):
        save_recording(record, target, controller=LAW.name, params={})
    assert [p.name for p in tmp_path.iterdir()] == ["episode.rrd"]
    assert target.read_bytes() == b"previous"


def test_save_does_not_mutate_record(record: EpisodeRecord, tmp_path: Path) -> None:
    before = copy.deepcopy(record)
    save_recording(record, tmp_path / "a.rrd", controller=LAW.name, params={})
    save_comparison([Run(record, "a", {}), Run(record, "b", {})], tmp_path / "b.rrd")
    for f in fields(EpisodeRecord):
        a, b = getattr(record, f.name), getattr(before, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b, equal_nan=True), f.name
            assert a.dtype == b.dtype
        else:
            assert a == b, f.name


def test_non_potential_agent_has_no_damping_series(tmp_path: Path) -> None:
    # The open environment with a plain agent: terms are NaN throughout and must simply be absent.
    short = replace(SCENE, sim=Sim(time_limit_s=5.0))
    rec = run_episode(make_environment(short), agent=lambda obs: 0.01)
    path = _save(rec, tmp_path / "open.rrd", controller="constant", params={"psi_ddot": 0.01})
    data = _read(path)
    assert _has_scalars(data, "control/command/applied")
    assert "/control/damping_term" not in data and "/control/goal_term" not in data
    assert all("terms" not in v["ViewBlueprint:display_name"][0] for v in _time_series_views(path))


# ---------------------------------------------------------------------------------------------------- comparison


@pytest.fixture(scope="module")
def compared(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Run], Path]:
    runs = [
        Run(
            run_episode(make_environment(SCENE, law.policy(law.Params()))),
            law.name,
            as_dict(law.Params()),
            defaults=as_dict(law.Params()),
        )
        for law in LAWS.values()
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        path = save_comparison(runs, tmp_path_factory.mktemp("cmp") / "compare.rrd")
    return runs, path


def test_comparison_overlays_the_laws(compared: tuple[list[Run], Path]) -> None:
    runs, path = compared
    data = _read(path)
    laws = [r.controller for r in runs]
    assert laws == list(LAWS)  # the paper's three and the baselines
    colours = set()
    for r in runs:
        law = r.controller
        # One map: each law's path and uav in its own colour.
        strips = data[f"/world/{law}/path"]
        xy = np.array(_column(strips, "LineStrips2D:strips").flatten().flatten().flatten().to_pylist()).reshape(-1, 2)
        rows = recording._map_rows(r.record)
        np.testing.assert_allclose(xy, r.record.xy[rows] * [1, -1], rtol=1e-5, atol=1e-3)
        colours.add(_column(strips, "LineStrips2D:colors").flatten().to_pylist()[0])
        assert "/world/" + law + "/uav" in data
        # Each series named after its law, its values the law's own record.
        assert _series_name(data, f"{law}/state/heading") == law
        t, heading = _scalars(data, f"{law}/state/heading")
        k = np.searchsorted(r.record.time, t - 1e-9)
        np.testing.assert_array_equal(heading, np.degrees(np.unwrap(r.record.heading))[k])
        assert _series_name(data, f"{law}/sensor/obstacle_1/width/truth") == law
    assert len(colours) == len(laws)  # each law its own colour
    labels = _column(data["/world/laws"], "Points2D:labels").flatten().to_pylist()
    assert sorted(labels) == sorted(laws)
    # Every plot overlays the three laws (the safety radius is a reference line, not a law).
    plots = _time_series_views(path)
    assert len(plots) >= 6
    for v in plots:
        owners = {e.split("/")[0] for e in v["ViewContents:query"]} - {"state"}
        assert owners == set(laws), v["ViewBlueprint:display_name"]
    titles = {v["ViewBlueprint:display_name"][0] for v in plots}
    assert {"angular width θ, obstacle_2 [deg]", "estimated dθ/dt, obstacle_1 [deg/s]"} <= titles
    assert "estimated dθ/dt, obstacle_2 [deg/s]" not in titles  # never seen: nothing estimated
    text = _column(data["/summary"], "TextDocument:text").flatten().to_pylist()[0]
    for r in runs:
        assert f"| {r.controller} (" in text and r.record.outcome in text
    assert "every law at its defaults" in text


def test_comparison_needs_one_scenario_and_distinct_names(record: EpisodeRecord, tmp_path: Path) -> None:
    other = replace(record, scenario=replace(SCENE, name="other"))
    with pytest.raises(ValueError, match="another scenario"):
        save_comparison([Run(record, "a", {}), Run(other, "b", {})], tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="own controller name"):
        save_comparison([Run(record, "a", {}), Run(record, "a", {})], tmp_path / "x.rrd")
    with pytest.raises(InputError, match="record rate 3"):
        save_comparison([Run(record, "a", {})], tmp_path / "x.rrd", rate_hz=3.0)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------------- live


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _settle(path: Path, quiet_s: float = 1.0, limit_s: float = 15.0) -> None:
    """Give the receiver time to take in the last messages: wait until its file has not grown for quiet_s.

    Our side has flushed; stopping the receiver at once races its processing of what is still in flight.
    """
    deadline, last, still_since = time.monotonic() + limit_s, -1, time.monotonic()
    while time.monotonic() < deadline:
        size = path.stat().st_size if path.exists() else 0
        if size != last:
            last, still_since = size, time.monotonic()
        elif time.monotonic() - still_since >= quiet_s:
            return
        time.sleep(0.1)


# The receiver is started through this shim, which gives it the default SIGINT action and then becomes it: a
# process started from one that ignores SIGINT (`make test &`, nohup, any background job) inherits the ignoring, and
# SIGINT is how the receiver is told to write what it got. (preexec_fn would do it too, but is unsafe with the
# threads rerun runs in this process.)
_DEFAULT_SIGINT = (
    "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.argv[1], sys.argv[1:])"
)


def start_receiver(port: int, out: Path) -> subprocess.Popen:
    """`rerun --save out` listening on 127.0.0.1:port, with SIGINT at its default whatever this process does."""
    return subprocess.Popen(
        [
            sys.executable,
            "-c",
            _DEFAULT_SIGINT,
            RERUN_EXE,
            "--bind",
            "127.0.0.1",  # type: ignore
            "--port",
            str(port),
            "--save",
            str(out),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "CI": "1"},
    )


def wait_listening(proc: subprocess.Popen, port: int) -> None:
    deadline = time.monotonic() + 20.0
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail("the local rerun server did not start")
            time.sleep(0.05)


@pytest.fixture
def viewer(tmp_path: Path):
    """A local `rerun --save` process on 127.0.0.1: receives a live stream and stores it; yields (url, file)."""
    if RERUN_EXE is None:
        pytest.skip("the rerun executable is not installed")
    port, out = _free_port(), tmp_path / "received.rrd"
    proc = start_receiver(port, out)
    try:
        wait_listening(proc, port)
        yield f"rerun+http://127.0.0.1:{port}/proxy", out, proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGCONT)  # a test may have stopped it
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@pytest.mark.parametrize("scene_up_front", [True, False], ids=["scenario-given", "scenario-from-builder"])
def test_live_stream_does_not_change_the_episode(record: EpisodeRecord, viewer, scene_up_front: bool) -> None:
    url, out, proc = viewer
    scenario = SCENE if scene_up_front else None
    with LiveStream(scenario, connect=url, decimation=20, name="live-test") as live:
        streamed = _run(on_step=live)
    for f in fields(EpisodeRecord):
        if f.name == "law_wall_s":  # measured wall time: differs between any two runs
            continue
        a, b = getattr(streamed, f.name), getattr(record, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b, equal_nan=True), f.name
        else:
            assert a == b, f.name

    _settle(out)
    proc.send_signal(signal.SIGINT)  # let the receiver write what it got
    proc.wait(10)
    data = _read(out)
    for entity in (
        "world/uav",
        "world/obstacles",
        "world/path/flown",
        "state/heading",
        "sensor/obstacle_1/width/truth",
        "sensor/obstacle_2/width/truth",
    ):
        assert "/" + entity in data, entity
    t, heading = _scalars(data, "state/heading")
    assert len(heading) == live.rows_logged
    rows = np.searchsorted(record.time, t - 1e-9)  # which record rows were streamed
    np.testing.assert_allclose(record.time[rows], t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(heading, np.degrees(record.heading[rows]))
    # Decimated: row 0, every 20th step after it, and the final row.
    assert rows[0] == 0 and rows[-1] == len(record.time) - 1
    assert np.all(np.diff(rows)[:-1] == 20)
    # Estimates only while visible.
    _, est = _scalars(data, "sensor/obstacle_1/width/estimate")
    assert len(est) == record.visible[rows, 0].sum()


def test_live_stream_rejects_bad_options() -> None:
    with pytest.raises(ValueError, match="decimation"):
        LiveStream(connect="rerun+http://127.0.0.1:1/proxy", decimation=0)
    with pytest.raises(ValueError, match="spawn=True"):
        LiveStream(spawn=False)


def test_controller_all_streams_each_law_live(viewer, tmp_path: Path) -> None:
    """`--connect` with several laws: each law streams as its own recording; the saved file compares them."""
    from rerun.chunk import RrdReader

    from tasks.run import main

    url, out, proc = viewer
    toml = tmp_path / "short.toml"
    toml.write_text(
        'name = "short"\n[goal]\nposition = [200.0, 0.0]\n[uav]\nspeed = 20.0\n'
        "[[obstacles]]\nposition = [100.0, 3.0]\nradius = 10.0\n"
    )
    assert (
        main(
            [
                "--scenario",
                str(toml),
                "--controller",
                "all",
                "--connect",
                url,
                "--out",
                str(tmp_path / "o"),
                "--no-progress",
            ]
        )
        == 0
    )
    _settle(out)
    proc.send_signal(signal.SIGINT)
    proc.wait(10)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        reader = RrdReader(out)
        assert len(reader.recordings()) == len(LAWS)
        names = set()
        for store in reader.recordings():
            for c in reader.stream(store=store):
                batch = c.to_record_batch()
                if "RecordingInfo:name" in batch.schema.names:
                    names.add(batch.column("RecordingInfo:name").to_pylist()[0][0])
    assert {n.split("_2")[0] for n in names} == {f"short_{law}" for law in LAWS}
    assert len(list((tmp_path / "o").glob("*.rrd"))) == 1


def test_live_stream_survives_a_viewer_that_dies(record: EpisodeRecord, viewer) -> None:
    """Killed mid-episode: the episode is the same, the stream says so once, and close() returns."""
    url, _, proc = viewer
    messages: list[str] = []
    live = LiveStream(SCENE, connect=url, decimation=20, timeout_s=2.0, warn=messages.append)

    def step(builder) -> None:
        live(builder)
        if builder.rows == 300:
            proc.kill()
            proc.wait()

    streamed = _run(on_step=step)
    live.close()
    assert np.array_equal(streamed.xy, record.xy) and streamed.outcome == record.outcome
    assert len(messages) == 1 and messages[0].startswith("live view"), messages
    assert live.failure == messages[0]


def test_live_stream_to_no_viewer_is_off_with_one_message(record: EpisodeRecord) -> None:
    port = _free_port()  # free: nothing listens there
    messages: list[str] = []
    with LiveStream(SCENE, connect=f"rerun+http://127.0.0.1:{port}/proxy", warn=messages.append) as live:
        streamed = _run(on_step=live)
    assert np.array_equal(streamed.xy, record.xy)
    assert len(messages) == 1 and "no viewer answers" in messages[0] and str(port) in messages[0]
    assert live.rows_logged == 0


def test_live_stream_warns_by_default() -> None:
    with pytest.warns(RuntimeWarning, match="no viewer answers"):
        LiveStream(connect=f"rerun+http://127.0.0.1:{_free_port()}/proxy").close()


@pytest.mark.parametrize(
    "address",
    [
        "127.0.0.1:9876",
        "http://127.0.0.1:9876/proxy",
        "rerun+http://127.0.0.1/proxy",
        "rerun+http://127.0.0.1:9876",
        "rerun+http://127.0.0.1:99999/proxy",
        "",
    ],
)
def test_live_stream_rejects_a_malformed_address(address: str) -> None:
    with pytest.raises(ValueError, match="rerun[+]http://HOST:PORT/proxy"):
        LiveStream(connect=address)


@pytest.mark.parametrize(
    "address, host, port",
    [
        ("rerun+http://127.0.0.1:9876/proxy", "127.0.0.1", 9876),
        ("rerun+https://viewer.example:443/proxy", "viewer.example", 443),
        ("rerun://[::1]:9000/proxy", "::1", 9000),
    ],
)
def test_live_stream_address_forms(address: str, host: str, port: int) -> None:
    assert LiveStream.parse_address(address) == (host, port)


def test_spawn_without_a_rerun_executable_is_off_with_one_message(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setattr(sys, "executable", str(tmp_path / "python"))
    monkeypatch.setattr(LiveStream, "SPAWN_PORT", _free_port())  # no viewer there to reuse
    messages: list[str] = []
    live = LiveStream(SCENE, spawn=True, warn=messages.append)
    live.close()
    assert len(messages) == 1 and "no `rerun` viewer on PATH or next to" in messages[0]


def test_the_viewer_next_to_python_is_found_without_path(monkeypatch: pytest.MonkeyPatch) -> None:
    beside = Path(sys.executable).with_name("rerun")
    if not beside.is_file():
        pytest.skip("no rerun executable next to this Python")
    monkeypatch.setenv("PATH", "")
    assert LiveStream.viewer_executable() == str(beside)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the DISPLAY check is Linux's")
def test_spawned_viewer_without_a_display_is_off_with_one_message(monkeypatch: pytest.MonkeyPatch) -> None:
    if LiveStream.viewer_executable() is None:
        pytest.skip("no rerun viewer installed")
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(LiveStream, "SPAWN_PORT", _free_port())
    messages: list[str] = []
    live = LiveStream(SCENE, spawn=True, warn=messages.append)
    live.close()
    assert len(messages) == 1 and "no display" in messages[0]


def test_spawned_viewer_that_exits_is_off_with_one_message(monkeypatch: pytest.MonkeyPatch) -> None:
    """A display that does not exist: the viewer starts, may listen a moment, and exits."""
    if LiveStream.viewer_executable() is None:
        pytest.skip("no rerun viewer installed")
    monkeypatch.setenv("DISPLAY", ":987")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(LiveStream, "SPAWN_PORT", _free_port())
    messages: list[str] = []
    with LiveStream(SCENE, spawn=True, warn=messages.append) as live:
        _run(on_step=live)
    assert len(messages) == 1 and messages[0].startswith("live view"), messages


@needs_rerun
@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs SIGSTOP")
def test_live_stream_to_a_viewer_that_stops_answering_is_bounded(record: EpisodeRecord, viewer) -> None:
    """A stopped viewer keeps its socket open but reads nothing: rerun's disconnect waits on it for as long as it
    stays stopped; close() gives up after its timeout, with one message."""
    url, _, proc = viewer
    proc.send_signal(signal.SIGSTOP)
    messages: list[str] = []
    with LiveStream(SCENE, connect=url, timeout_s=1.0, warn=messages.append) as live:
        streamed = _run(on_step=live)
    assert np.array_equal(streamed.xy, record.xy)
    assert len(messages) == 1 and messages[0].startswith("live view: the viewer did not"), messages


def test_receiver_works_with_sigint_ignored_here() -> None:
    """The live-stream tests as a background job runs them: SIGINT ignored in the test process itself."""
    if RERUN_EXE is None:
        pytest.skip("the rerun executable is not installed")
    tests = [
        "tests/test_recording.py::test_live_stream_does_not_change_the_episode[scenario-given]",
        "tests/test_moving.py::test_live_stream_moves_the_cylinders",
    ]
    code = (
        "import signal, sys, pytest; signal.signal(signal.SIGINT, signal.SIG_IGN); "
        f"sys.exit(pytest.main(['-q', '-p', 'no:cacheprovider', *{tests!r}]))"
    )
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [sys.executable, "-c", code],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "CI": "1"},
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "2 passed" in proc.stdout


def test_a_fixed_wing_recording_has_its_bank_and_roll_rate(tmp_path: Path) -> None:
    """The fixed wing's series: achieved and commanded bank, roll rate, the autopilot's turn-rate command, in deg;
    the unicycle's recording has none of them."""
    from tasks.fixed_wing import forest_fixed_wing

    scenario = replace(forest_fixed_wing, sim=Sim(time_limit_s=30.0))
    law = LAWS["tau_saccade"]
    rec = run_episode(make_environment(scenario, law.policy(law.Params())))
    data = _read(_save(rec, tmp_path / "fw.rrd", rate_hz=None, controller=law.name, params={}))
    for entity, values in (
        ("state/bank/achieved", rec.bank),
        ("state/bank/commanded", rec.bank_command),
        ("state/roll_rate", rec.roll_rate),
        ("state/turn_rate_command", rec.turn_rate_command),
    ):
        t, v = _scalars(data, entity)
        np.testing.assert_allclose(v, np.degrees(values), rtol=1e-12)
    assert np.max(np.abs(rec.bank)) > np.radians(10.0)
    titles = {v["ViewBlueprint:display_name"][0] for v in _time_series_views(tmp_path / "fw.rrd")}
    assert {"bank φ [deg]", "roll rate dφ/dt [deg/s]"} <= titles
    plain = run_episode(
        make_environment(replace(scenario, uav=replace(scenario.uav, model="unicycle")), law.policy(law.Params()))
    )
    assert not any("bank" in e or "roll_rate" in e for e in _read(_save(plain, tmp_path / "uni.rrd")))
