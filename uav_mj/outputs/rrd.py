"""Rerun recordings of an episode — with `uav_mj.outputs.live`, the only modules in uav-mj that import rerun.

`save_recording` writes one .rrd per finished episode, in bulk (`send_columns`) from the `EpisodeRecord`, so
recording can never change the simulation; `save_comparison` writes several laws flown on one scenario into one
.rrd. `uav_mj.outputs.live.LiveStream` is an optional `on_step` hook of `run_episode` that streams a decimated view
of the growing record to a running viewer, with this module's scene and layout; it only reads the builder's arrays.

Entity layout of one episode (timeline `sim_time`, a duration in seconds):

    summary                                   static markdown: scenario, controller, parameters with units, outcome
    world/grid, world/scale                   static map grid and scale bar (their spacing is in the map's title)
    world/obstacles                           circles (true radius): static, or at the map rows when some obstacle
                                              moves; world/obstacles/labels: their names, beside the circles
    world/obstacles/<name>/assumed            circle of the size prior, only where it differs (moves with it)
    world/obstacles/tracks                    static line strips of the moving obstacles' tracks
    world/obstacles/<name>/closest            static segment from the UAV at its closest approach to the surface
    world/goal, world/start                   static points (+ the goal-radius circle)
    world/path                                static line strip of the whole flown path
    world/path/flown                          the path growing with time (points, shown up to the time cursor)
    world/uav                                 position, heading arrow, body and safety circles (map rows)
    world/uav/wind                            wind arrow at the uav (WIND_ARROW_S seconds of drift; wind only)
    state/heading, state/turn_rate            deg, deg/s (fixed wing: + state/turn_rate_command, the autopilot's)
    state/bank/{achieved,commanded}           deg, the fixed wing's bank (positive: left wing down, a left turn)
    state/roll_rate                           deg/s, the fixed wing's roll rate
    state/clearance/<name>                    m, UAV centre to the obstacle surface (+ state/clearance/safety_radius)
    sensor/<name>/{bearing,width}/{estimate,truth}        deg
    sensor/<name>/expansion_rate/{estimate,truth}         deg/s
    control/command/applied                   rad/s^2 (psi_ddot flown into the actuator); .../commanded only when
                                              the actuator limit bound, .../achieved only with lag, delay or a
                                              bank limit (after them)
    control/{goal_term,damping_term}, control/obstacle_terms/<name>     rad/s^2 (potential-field laws only)
    wind/velocity/{east,north}                m/s, world frame (only when the scenario has wind)
    camera/panorama, camera/ticks             rendered camera only: equirectangular segmentation panorama
                                              (azimuth relative to the heading, +180 .. -180 deg left to right,
                                              elevation +-30 deg, 1 deg/px, every 2 s of sim time), class ids
                                              annotated with the obstacles' names and map colours; azimuth ticks

A comparison (`save_comparison`) puts each law's series under `<law>/` (`<law>/state/heading`, ...) and its map
entities under `world/<law>/` (`path`, `uav`), in the law's colour; the scene (`world/obstacles`, goal, grid) once.

Big worlds (more than metrics.LIST_ALL obstacles): only the PLOTTED_CLOSEST closest obstacles (by surface clearance;
per law in a comparison; the summary names metrics.LISTED) have `sensor/<name>/...`, `state/clearance/<name>`,
`control/obstacle_terms/<name>`, closest-approach segments, map labels and colours; the others are grey circles on
the static map, and two series stand for all: `state/clearance/nearest` (every obstacle's nearest surface, from the
path) and `control/obstacle_terms/all` (the sum of every obstacle's term). A sparse record's series
(uav_mj.outputs.record)
exist where the obstacle mattered only. The live stream logs no per-obstacle series for such a world.

Rates. A 20-minute episode at the 20 Hz control rate is 22 500 rows per series, about 0.5 MB each in the .rrd,
and a whole-episode plot a few hundred pixels wide cannot show them. So, by default:
- estimates (`.../estimate`) keep every camera frame (every row for the geometric camera, the frames of the
  rendered one), drawn held between frames;
- every other series is decimated to `record_rate_hz` (default RECORD_RATE_HZ), plus every row where linear
  interpolation between the kept rows would be off by more than SMOOTH_TOLERANCE of the series' range (a turn's
  onset, the first second's transient), so the plot is the full-rate plot to within a fraction of a pixel;
- a measurement equal to the truth at every frame (the geometric camera without sensor errors) is one series,
  `.../truth`, named "measured = true";
- the map (pose, flown path, moving obstacles) follows the same rows as the decimated series, refined the same way
  on the path (to a SMOOTH_TOLERANCE fraction of the scene's size), so it draws smoothly.
`record_rate_hz=None` keeps every control step of every series (the full-rate recording).

Map frame. Rerun's 2D views draw +y downwards and have no setting to turn that around, so every `world/...` entity
is logged in *display* coordinates (x_display = x east, y_display = -y north): north is up on screen. Values in
`state/`, `sensor/` and `control/` are true values (angles counter-clockwise from east, as in the record).

Estimates are logged only where the obstacle is visible (the sensor reports 0 there, not a measurement), and any
non-finite sample (the last row's command, a non-potential-field agent's terms) is dropped from its series; a
series with no sample is not logged at all (no empty entities).

The default blueprint (`default_blueprint`): the map (fitted to the scene with a margin, grid and scale bar) and
the summary on top, eight plots below, each spanning the whole episode with the time cursor shown, legends in a
corner the data leaves free (the y range is widened when none is), the side panels collapsed. A saved file opens
at the end of the episode: Rerun 0.41's blueprint cannot place the time cursor, and a "paused" time panel starts
at t = 0, so the time panel is set to "following", which parks the cursor on the newest data — the end — where it
stays, since a finished file gets no more; click the timeline (or press space) to pause and scrub. Playback, when
asked for, runs the episode in about a minute.
"""

from __future__ import annotations

import math
import os
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np
import numpy.typing as npt
import rerun as rr
import rerun.blueprint as rrb

from uav_mj.errors import InputError
from uav_mj.outputs.metrics import LIST_ALL, EpisodeMetrics, PathGeometry, evaluate, listed, path_geometry
from uav_mj.outputs.record import EpisodeRecord, ObstacleSeries
from uav_mj.scenario import Obstacle, Scenario
from uav_mj.sensing.sensor_errors import ERROR_FIELDS

APP_ID = "uav-mj"
TIMELINE = "sim_time"
RECORD_RATE_HZ = 2.0  # default rate of the decimated series and the map; estimates keep every camera frame
SMOOTH_TOLERANCE = 0.002  # decimation error bound, as a fraction of a series' range (or of the scene's size)
ARROW_LENGTH_M = 30.0  # heading arrow of the live stream; saved files scale it with the scene
WIND_ARROW_S = 60.0  # the map's wind arrow shows the drift the wind causes in this many seconds
PLAYBACK_S = 60.0  # playback speed: the whole episode in about this many seconds

# Mid-luminance colours, readable on the light and the dark theme alike.
_OBSTACLE_COLOURS = ((230, 85, 13), (49, 130, 189), (49, 163, 84), (188, 80, 144), (140, 86, 75), (117, 107, 177))
_LAW_COLOURS = {"expansion_rate": (214, 39, 40), "angular_width": (31, 119, 180), "distance": (44, 160, 44)}
_OTHER_LAW_COLOURS = ((148, 103, 189), (140, 86, 75), (227, 119, 194), (23, 190, 207), (188, 189, 34), (127, 127, 127))
_UAV_COLOUR = (214, 39, 40)  # a single episode; a comparison uses each law's colour
_GREY = (128, 128, 128)
_GRID_COLOUR = (128, 128, 128, 70)
_ASSUMED_COLOUR = (200, 150, 0)
_GOAL_COLOUR = (44, 160, 44)
_COMMANDED_COLOUR = (127, 127, 127)
_ACHIEVED_COLOUR = (255, 127, 14)
_DAMPING_COLOUR = (148, 103, 189)
_WIND_COLOURS = ((23, 150, 190), (227, 119, 194))
_CAMERA_BACKGROUND = (25, 25, 35)
_LINE = rr.components.Radius.ui_points(1.5)  # screen-space widths stay readable at any zoom
_THIN = rr.components.Radius.ui_points(0.75)

# The window the layout is sized for (Rerun's default, and the README's screenshots): legend corners and the
# map's label offsets are chosen for it. Other sizes still show everything; a legend may then touch a line.
_WINDOW_PX = (1600.0, 1000.0)
_CHROME_PX = 62.0  # top bar + collapsed time panel
_X_MARGIN = 0.02  # plots run a little past the end, so the time cursor parked there shows
_LEGEND_ROW_PX, _LEGEND_PAD_PX, _LEGEND_CHAR_PX, _LEGEND_MARK_PX = 21.0, 12.0, 6.6, 34.0


def _colour(i: int) -> tuple[int, int, int]:
    return _OBSTACLE_COLOURS[i % len(_OBSTACLE_COLOURS)]


def _muted(c: Sequence[int], k: float = 0.45) -> tuple[int, int, int]:
    """Towards mid grey: the truth under an estimate, still visible on both themes."""
    return tuple(int(round((1 - k) * v + k * 128)) for v in c[:3])  # type: ignore[return-value]


def _shade(c: Sequence[int], j: int) -> tuple[int, int, int]:
    """The j-th variant of a colour (a comparison's obstacles in one law's colour): alternately darker, lighter."""
    k = min(0.35, 0.2 * ((j + 1) // 2))  # capped: the darkest still shows on the dark theme
    target = 0 if j % 2 else 255
    return tuple(int(round((1 - k) * v + k * target)) for v in c[:3])  # type: ignore[return-value]


def law_colour(law: str, index: int = 0) -> tuple[int, int, int]:
    return _LAW_COLOURS.get(law, _OTHER_LAW_COLOURS[index % len(_OTHER_LAW_COLOURS)])


def display_xy(xy: npt.ArrayLike) -> np.ndarray:
    """World (x east, y north) -> Rerun 2D display coordinates (y down), so north is up on screen."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return np.column_stack([xy[:, 0], -xy[:, 1]])


# ---------------------------------------------------------------------------------------------------- rates


def record_step(control_period_s: float, rate_hz: float | None, what: str = "record rate") -> int:
    """Control steps per recorded row at `rate_hz` (None: every step). The control rate must be a whole multiple
    of the rate, so the rows are evenly spaced and the file says exactly which rate it holds."""
    if rate_hz is None:
        return 1
    control_hz = 1.0 / control_period_s
    examples = ", ".join(f"{control_hz / k:g}" for k in (1, 2, 4, 5, 10, 20, 40) if control_hz / k >= 0.05)
    allowed = f"must be 'full' or a rate in Hz that divides the control rate {control_hz:g} Hz ({examples}, ...)"
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)) or not math.isfinite(rate_hz) or rate_hz <= 0:
        raise InputError(f"{what} {rate_hz!r} is invalid: {allowed}")
    ratio = control_hz / rate_hz
    k = round(ratio)
    if k < 1 or abs(ratio - k) > 1e-6 * ratio:
        raise InputError(f"{what} {rate_hz!r} is invalid: {allowed}")
    return int(k)


def _grid(n_ok: int, step: int) -> np.ndarray:
    """Every `step`-th of n_ok samples, always with the last."""
    idx = np.arange(0, n_ok, step)
    return idx if n_ok == 0 or idx[-1] == n_ok - 1 else np.append(idx, n_ok - 1)


def _refine(t: np.ndarray, v: np.ndarray, idx: np.ndarray, tol: float) -> np.ndarray:
    """Add back every sample that linear interpolation over the kept ones misses by more than `tol` (absolute;
    v is (n,) or (n, k), the error of a (n, k) sample its Euclidean distance), until none does."""
    if tol <= 0 or len(idx) == len(t):
        return idx
    cols = v.reshape(len(t), -1)
    for _ in range(64):  # each pass adds every miss, so a few passes converge; the cap only bounds the loop
        approx = np.column_stack([np.interp(t, t[idx], c[idx]) for c in cols.T])
        miss = (
            np.flatnonzero(np.hypot.reduce(approx - cols, axis=1) > tol)
            if cols.shape[1] > 1
            else np.flatnonzero(np.abs(approx[:, 0] - cols[:, 0]) > tol)
        )
        new = np.setdiff1d(miss, idx, assume_unique=False)
        if not len(new):
            break
        idx = np.union1d(idx, new)
    return idx


def smooth_rows(time: np.ndarray, values: np.ndarray, step: int, tolerance: float = SMOOTH_TOLERANCE) -> np.ndarray:
    """Rows kept of a decimated series: its finite samples every `step` rows (and the last), plus every row linear
    interpolation would miss by more than `tolerance` x the series' range. step 1: every finite row."""
    ok = np.flatnonzero(np.isfinite(values).reshape(len(time), -1).all(axis=1))
    if step <= 1 or len(ok) <= 2:
        return ok
    v = values[ok]
    span = float(np.max(np.ptp(v.reshape(len(ok), -1), axis=0)))
    return ok[_refine(time[ok], v, _grid(len(ok), step), tolerance * span)]


def _map_rows(record: EpisodeRecord, rate_hz: float | None = RECORD_RATE_HZ) -> np.ndarray:
    """Rows of the map's time-varying entities: the record rate, refined on the flown path."""
    step = record_step(record.scenario.sim.control_period_s, rate_hz)
    n = len(record.time)
    if step == 1 or n <= 2:
        return np.arange(n)
    return _refine(record.time, record.xy, _grid(n, step), SMOOTH_TOLERANCE * _scene_size(record.scenario))


def _estimate_rows(record: EpisodeRecord, i: int, full: bool) -> np.ndarray:
    """Rows of obstacle i's estimates: every camera frame in which it is visible (every visible row at full rate)."""
    seen = record.visible[:, i] if full else record.visible[:, i] & record.sensed
    return np.flatnonzero(seen)


# ---------------------------------------------------------------------------------------------------- series


@dataclass(frozen=True)
class _Series:
    entity: str
    plot: str  # key into _PLOTS
    name: str  # legend name (the unit is in the plot's title)
    colour: tuple[int, int, int]
    time: np.ndarray = field(repr=False)
    values: np.ndarray = field(repr=False)
    width: float = 1.5
    held: bool = False  # an estimate: held between camera frames (drawn as steps)


_PER_OBSTACLE_PLOTS = 3  # a comparison with up to this many obstacles plots each one's width and rate apart

# key -> title. The symbols are spelled out: Rerun's font draws no combining dot (a plain "θ" for θ̇).
_PLOTS = {
    "heading": "heading ψ [deg]",
    "turn_rate": "turn rate dψ/dt [deg/s]",
    "bank": "bank φ [deg]",
    "roll_rate": "roll rate dφ/dt [deg/s]",
    "bearing": "bearing ψ_o [deg]",
    "width": "angular width θ [deg]",
    "width_rate": "expansion rate dθ/dt [deg/s]",
    "clearance": "clearance to surface [m]",
    "clearance_compare": "clearance to nearest [m]",
    "command": "command d²ψ/dt² [rad/s²]",
    "terms": "command terms [rad/s²]",
    "wind": "wind [m/s]",
}


def _lag_active(s: Scenario) -> bool:
    a = s.actuator
    return a.lag_s > 0 or a.delay_s > 0 or a.max_bank_deg is not None


def _unwrap(a: np.ndarray) -> np.ndarray:
    """np.unwrap over the finite samples (a big world's truth is NaN where an obstacle did not matter)."""
    ok = np.isfinite(a)
    if ok.all():
        return np.unwrap(a)
    out = a.copy()
    out[ok] = np.unwrap(a[ok])
    return out


def _terms_total(record: EpisodeRecord) -> np.ndarray:
    """(T,) rad/s^2: the sum of every obstacle's steering term per row (NaN where no law gave terms)."""
    terms = record.obstacle_terms
    if isinstance(terms, ObstacleSeries):
        total = np.bincount(terms.rows, weights=terms.values, minlength=len(record.time))
        return np.where(np.isnan(terms.fill), np.nan, total)
    return np.sum(terms, axis=1)


def _episode_series(
    record: EpisodeRecord,
    rate_hz: float | None,
    law: str | None = None,
    law_index: int = 0,
    shown: Sequence[int] | None = None,
    geometry: PathGeometry | None = None,
) -> list[_Series]:
    """Every series of one episode, decimated. `law` given: one law of a comparison, prefixed and in the law's
    colour, and fewer series: the true geometry, the expansion rate as the law estimated it, the applied command.
    `shown`: the obstacles with series of their own (None: all; a big world's: metrics.listed), each in the colour
    of its place there; with fewer than all, the clearance to the nearest surface and the sum of all obstacles'
    terms stand for the rest. `geometry`: `path_geometry(record, nearest=True)`, if the caller has it."""
    s, t = record.scenario, record.time
    shown = list(range(len(s.obstacles))) if shown is None else list(shown)
    few = len(shown) < len(s.obstacles)
    step = record_step(s.sim.control_period_s, rate_hz)
    full = step == 1
    prefix = f"{law}/" if law else ""
    own = law_colour(law, law_index) if law else _UAV_COLOUR
    out: list[_Series] = []

    def smooth(
        entity: str, plot: str, name: str, colour: tuple[int, int, int], values: np.ndarray, width: float = 1.5
    ) -> None:
        rows = smooth_rows(t, values, step)
        if len(rows):
            out.append(_Series(prefix + entity, plot, name, colour, t[rows], values[rows], width))

    def frames(
        entity: str, plot: str, name: str, colour: tuple[int, int, int], values: np.ndarray, rows: np.ndarray
    ) -> None:
        rows = rows[np.isfinite(values[rows])]
        if len(rows):
            out.append(_Series(prefix + entity, plot, name, colour, t[rows], values[rows], held=not full))

    # Angles unwrapped, so a heading or a bearing through ±180° is a line, not a jump.
    smooth("state/heading", "heading", law or "heading ψ", own, np.degrees(np.unwrap(record.heading)))
    smooth("state/turn_rate", "turn_rate", law or "turn rate dψ/dt", own, np.degrees(record.turn_rate))
    if s.uav.fixed_wing:  # the roll: achieved (and commanded) bank, roll rate, the autopilot's turn-rate command
        smooth("state/bank/achieved", "bank", law or "achieved", own, np.degrees(record.bank))
        smooth("state/roll_rate", "roll_rate", law or "roll rate dφ/dt", own, np.degrees(record.roll_rate))
        if not law:
            smooth("state/bank/commanded", "bank", "commanded", _COMMANDED_COLOUR, np.degrees(record.bank_command))
            smooth(
                "state/turn_rate_command",
                "turn_rate",
                "commanded (autopilot)",
                _COMMANDED_COLOUR,
                np.degrees(record.turn_rate_command),
            )
    # A comparison plots each obstacle's width and rate apart (one line per law), up to _PER_OBSTACLE_PLOTS
    # obstacles; more share one plot.
    apart = law is not None and len(s.obstacles) <= _PER_OBSTACLE_PLOTS
    for j, i in enumerate(shown):
        name = s.obstacle_names[i]
        c = own if apart else _shade(own, j) if law else _colour(j)
        who = (law if apart else f"{law} · {name}") if law else name
        seen = record.visible[:, i]
        for quantity, estimate, truth in (
            ("bearing", record.bearing, record.true_bearing),
            ("width", record.width, record.true_width),
            ("expansion_rate", record.width_rate, record.true_width_rate),
        ):
            plot = "width_rate" if quantity == "expansion_rate" else quantity
            exact = seen.any() and np.array_equal(estimate[seen, i], truth[seen, i])
            est, tru = np.degrees(estimate[:, i]), np.degrees(truth[:, i])
            if quantity == "bearing":  # the measurement on the truth's branch
                tru = np.degrees(_unwrap(truth[:, i]))
                est = est + 360.0 * np.round((tru - est) / 360.0)
            entity = f"sensor/{name}/{quantity}"
            rows = _estimate_rows(record, i, full)
            if law:  # the true width; the expansion rate as the law estimated it; no bearings
                plot = f"{plot}/{name}" if apart else plot
                if quantity == "expansion_rate":
                    frames(f"{entity}/estimate", plot, who, c, est, rows)
                elif quantity == "width":
                    smooth(f"{entity}/truth", plot, who, c, tru)
            elif not seen.any():
                smooth(f"{entity}/truth", plot, f"{who} true (never seen)", _muted(c), tru, 3.0)
            elif exact:
                smooth(f"{entity}/truth", plot, f"{who} measured = true", c, tru)
            else:
                smooth(f"{entity}/truth", plot, f"{who} true", _muted(c), tru, 3.0)
                frames(
                    f"{entity}/estimate",
                    plot,
                    f"{who} {'estimated' if quantity == 'expansion_rate' else 'measured'}",
                    c,
                    est,
                    rows,
                )
        if not law:
            smooth(f"state/clearance/{name}", "clearance", who, c, record.true_distance[:, i] - s.obstacles[i].radius)
    if (law or few) and s.obstacles:  # one line per law, or for the obstacles not shown: the nearest surface
        nearest = (geometry or path_geometry(record, nearest=True)).nearest
        assert nearest is not None  # a geometry with nearest=True
        smooth(
            "state/clearance/nearest",
            "clearance",
            law or f"nearest of all {len(s.obstacles)}",
            own if law else _GREY,
            nearest,
        )
    if s.obstacles and len(t) and not law:
        out.append(
            _Series(
                "state/clearance/safety_radius",
                "clearance",
                f"safety radius {s.uav.safety_radius:g} m",
                _GREY,
                np.array([t[0], t[-1]]),
                np.full(2, s.uav.safety_radius),
                1.0,
            )
        )

    smooth("control/command/applied", "command", law or "applied", own, record.applied)
    if not law:
        both = np.isfinite(record.commanded) & np.isfinite(record.applied)
        if np.any(record.commanded[both] != record.applied[both]):  # the actuator limit bound at some step
            smooth("control/command/commanded", "command", "commanded", _COMMANDED_COLOUR, record.commanded)
        if _lag_active(s):
            smooth("control/command/achieved", "command", "achieved", _ACHIEVED_COLOUR, record.achieved)
        smooth("control/goal_term", "terms", "goal term", _GOAL_COLOUR, record.goal_term)
        smooth("control/damping_term", "terms", "damping term", _DAMPING_COLOUR, record.damping_term)
        for j, i in enumerate(shown):
            o = s.obstacles[i]
            smooth(
                f"control/obstacle_terms/{o.name}", "terms", f"{o.name} term", _colour(j), record.obstacle_terms[:, i]
            )
        if few:
            smooth(
                "control/obstacle_terms/all",
                "terms",
                f"all {len(s.obstacles)} obstacles' terms",
                _GREY,
                _terms_total(record),
            )
    if s.wind.active:
        for j, (component, values) in enumerate((("east", record.wind_east), ("north", record.wind_north))):
            smooth(
                f"wind/velocity/{component}",
                "wind",
                f"{law} · {component}" if law else component,
                _shade(own, j) if law else _WIND_COLOURS[j],
                values,
            )
    return out


def live_obstacles(scenario: Scenario) -> tuple[Obstacle, ...]:
    """The obstacles the live stream plots: all of a world of up to LIST_ALL; none of a bigger one (which ones
    will matter is not known while it flies; the saved file has them)."""
    return scenario.obstacles if len(scenario.obstacles) <= LIST_ALL else ()


def _live_series(scenario: Scenario) -> list[_Series]:
    """What the live stream logs (no data: for the names, colours and the blueprint)."""
    empty = np.zeros(0)
    out = [
        _Series("state/heading", "heading", "heading", _UAV_COLOUR, empty, empty),
        _Series("state/turn_rate", "turn_rate", "turn rate", _UAV_COLOUR, empty, empty),
    ]
    if scenario.uav.fixed_wing:
        out.append(_Series("state/bank/achieved", "bank", "achieved", _UAV_COLOUR, empty, empty))
    for i, o in enumerate(live_obstacles(scenario)):
        for quantity, plot, kind in (("width", "width", "measured"), ("expansion_rate", "width_rate", "estimated")):
            out.append(
                _Series(
                    f"sensor/{o.name}/{quantity}/truth", plot, f"{o.name} true", _muted(_colour(i)), empty, empty, 3.0
                )
            )
            out.append(
                _Series(f"sensor/{o.name}/{quantity}/estimate", plot, f"{o.name} {kind}", _colour(i), empty, empty)
            )
    out.append(_Series("control/command/applied", "command", "applied", _UAV_COLOUR, empty, empty))
    return out


def _send_series(rec: rr.RecordingStream, entity: str, time: np.ndarray, values: np.ndarray) -> None:
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn(TIMELINE, duration=time)],
        columns=rr.Scalars.columns(scalars=values),
        strict=True,
    )


def _log_series_style(rec: rr.RecordingStream, series: Sequence[_Series]) -> None:
    for x in series:
        rec.log(
            x.entity,
            rr.SeriesLines(
                names=x.name, colors=[x.colour], widths=x.width, interpolation_mode="StepAfter" if x.held else None
            ),
            static=True,
            strict=True,
        )


# ---------------------------------------------------------------------------------------------------- map


def _scene_xy(scenario: Scenario, end_s: float | None = None) -> np.ndarray:
    """World points the map must show from the scenario alone: start, goal and obstacle edges (at t = 0 and at
    `end_s`, default the time limit, so moving ones are covered), with their circles' extents."""
    pts = [np.asarray(scenario.uav.start, float), np.asarray(scenario.goal.position, float)]
    r = [scenario.uav.safety_radius, scenario.goal.radius]
    for o in scenario.obstacles:
        for t in (0.0, (scenario.time_limit_s if end_s is None else end_s) if o.moving else 0.0):
            pts.append(np.asarray(o.position, float) + np.asarray(o.velocity, float) * t)
            r.append(max(o.radius, o.assumed_radius))
    p, rr_ = np.array(pts), np.array(r)[:, None]
    return np.vstack([p - rr_, p + rr_])


def _scene_size(scenario: Scenario) -> float:
    xy = _scene_xy(scenario)
    return float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1]), 1.0))


def _nice(x: float, up: bool = False) -> float:
    """The 1-2-5 number at or below x (grid spacing), or the nearest one (playback speed, `up`)."""
    if x <= 0:
        return 1.0
    e = 10.0 ** math.floor(math.log10(x))
    if up:  # the nearest, in ratio
        return min((m * e for m in (1.0, 2.0, 5.0, 10.0)), key=lambda c: abs(math.log(c / x)))
    return max(m * e for m in (1.0, 2.0, 5.0) if m * e <= x * (1 + 1e-9))


@dataclass(frozen=True)
class _MapFrame:
    """The map's default view: world bounds (with the margin), grid spacing and pixels per metre at _WINDOW_PX."""

    x0: float
    x1: float
    y0: float
    y1: float
    grid_m: float
    px_per_m: float

    def display_bounds(self) -> rrb.VisualBounds2D:
        return rrb.VisualBounds2D(x_range=[self.x0, self.x1], y_range=[-self.y1, -self.y0])


def _map_frame(
    scenario: Scenario, paths: Sequence[np.ndarray], view_px: tuple[float, float], end_s: float | None = None
) -> _MapFrame:
    xy = np.vstack([_scene_xy(scenario, end_s), *[p for p in paths if len(p)]])
    x0, y0 = xy.min(axis=0)
    x1, y1 = xy.max(axis=0)
    size = max(x1 - x0, y1 - y0, 1.0)
    m = 0.05 * size
    x0, x1, y0, y1 = x0 - m, x1 + m, y0 - m, y1 + m
    # The view keeps the aspect ratio, so the tighter side sets the scale; then room at the bottom for the scale
    # bar and the labels under the lowest circles (about 45 px).
    px = min(view_px[0] / (x1 - x0), view_px[1] / (y1 - y0))
    y0 -= 45.0 / px
    px = min(view_px[0] / (x1 - x0), view_px[1] / (y1 - y0))
    return _MapFrame(x0, x1, y0, y1, _nice(size / 6.0), px)


def _log_grid(rec: rr.RecordingStream, frame: _MapFrame) -> None:
    g = frame.grid_m
    xs = np.arange(math.ceil(frame.x0 / g), math.floor(frame.x1 / g) + 1) * g
    ys = np.arange(math.ceil(frame.y0 / g), math.floor(frame.y1 / g) + 1) * g
    strips = [display_xy([[x, frame.y0], [x, frame.y1]]) for x in xs] + [
        display_xy([[frame.x0, y], [frame.x1, y]]) for y in ys
    ]
    rec.log(
        "world/grid",
        rr.LineStrips2D(strips, colors=[_GRID_COLOUR], radii=rr.components.Radius.ui_points(0.5), draw_order=-10.0),
        static=True,
        strict=True,
    )
    # Scale bar: one grid spacing, bottom left, with end ticks and its length written under it.
    x, y = frame.x0 + 0.02 * (frame.x1 - frame.x0), frame.y0 + 30.0 / frame.px_per_m
    tick = 5.0 / frame.px_per_m
    bar = [
        display_xy([[x, y], [x + g, y]]),
        display_xy([[x, y - tick], [x, y + tick]]),
        display_xy([[x + g, y - tick], [x + g, y + tick]]),
    ]
    rec.log(
        "world/scale",
        rr.LineStrips2D(bar, colors=[_GREY], radii=_LINE),
        rr.Points2D(
            positions=display_xy([x + g / 2, y - 2.0 / frame.px_per_m]),
            colors=[_GREY],
            radii=rr.components.Radius.ui_points(0.1),
            labels=[f"{g:g} m"],
            show_labels=True,
        ),
        static=True,
        strict=True,
    )


def _label_offsets(
    scenario: Scenario, paths: Sequence[np.ndarray], frame: _MapFrame, which: Sequence[int] | None = None
) -> np.ndarray:
    """(n, 2) display offsets of each obstacle's label anchor from its centre (of the obstacles `which`; None:
    all): under the circle (Rerun draws a point's label below the point), or above it when fewer of the flown
    paths cross the label's box there. A moving obstacle's label stays under it."""
    gap, label_h = 3.0 / frame.px_per_m, 20.0 / frame.px_per_m
    pts = np.vstack([p for p in paths if len(p)]) if any(len(p) for p in paths) else np.zeros((0, 2))
    out = []
    for o in scenario.obstacles if which is None else [scenario.obstacles[i] for i in which]:
        half_w = 0.5 * (_LEGEND_CHAR_PX * len(_obstacle_label(o)) + 12.0) / frame.px_per_m
        x, y = o.position
        near_x = np.abs(pts[:, 0] - x) <= half_w

        def crossing(top: float, bottom: float, near_x: np.ndarray = near_x) -> int:
            return int(np.count_nonzero(near_x & (pts[:, 1] <= top) & (pts[:, 1] >= bottom)))

        below = crossing(y - o.radius - gap, y - o.radius - gap - label_h)
        above = crossing(y + o.radius + gap + label_h, y + o.radius + gap)
        up = not o.moving and above < below
        out.append([0.0, -(o.radius + gap + label_h) if up else o.radius + gap])
    return np.array(out).reshape(-1, 2)


def _obstacle_colours(n: int, shown: Sequence[int] | None) -> list[tuple[int, int, int]]:
    """Each obstacle's map colour: that of its place among the shown ones (their plots'), the others muted grey."""
    if shown is None:
        return [_colour(i) for i in range(n)]
    out = [_muted(_GREY, 0.3)] * n
    for j, i in enumerate(shown):
        out[i] = _colour(j)
    return out


def log_scene(
    rec: rr.RecordingStream,
    scenario: Scenario,
    frame: _MapFrame | None = None,
    paths: Sequence[np.ndarray] = (),
    uav_colours: Mapping[str, tuple[int, int, int]] | None = None,
    shown: Sequence[int] | None = None,
) -> None:
    """Everything that does not move (and the style of what does): grid, obstacles and their labels, size priors,
    the goal, and the UAV's style (`uav_colours`: world/<law>/uav per law; None: world/uav). A moving obstacle's
    centre comes per time step (`_send_map`, `LiveStream`). Without `frame` (the live stream) the frame is the
    live layout's, and a moving obstacle's name sits on its circle (the live stream moves only the circles).
    `shown` (a big world's listed obstacles; None: all): the obstacles in colour, and the standing ones labelled."""
    obstacles = scenario.obstacles
    moving = scenario.moving_obstacles
    live = frame is None
    if frame is None:
        frame = _map_frame(scenario, (), _Layout(len({x.plot for x in _live_series(scenario)}), False).map_px)
    _log_grid(rec, frame)
    if obstacles:
        r = np.array([o.radius for o in obstacles])
        colours = _obstacle_colours(len(obstacles), shown) if uav_colours is None else [_GREY] * len(obstacles)
        labels = [_obstacle_label(o) for o in obstacles]
        on_circles = live and moving
        style: dict[str, Any] = dict(
            half_sizes=np.column_stack([r, r]), colors=colours, line_radii=_LINE, labels=labels, show_labels=on_circles
        )
        rec.log(
            "world/obstacles",
            rr.Ellipses2D.from_fields(**style)
            if moving
            else rr.Ellipses2D(centers=display_xy(np.array([o.position for o in obstacles])), **style),
            static=True,
            strict=True,
        )
        if not on_circles:
            which = None if shown is None or moving else list(shown)
            named = range(len(obstacles)) if which is None else which
            anchors = display_xy(np.array([obstacles[i].position for i in named]).reshape(-1, 2)) + _label_offsets(
                scenario, paths, frame, which
            )
            label_style: dict[str, Any] = dict(
                colors=[colours[i] for i in named],
                radii=rr.components.Radius.ui_points(0.1),
                labels=[labels[i] for i in named],
                show_labels=True,
            )
            rec.log(
                "world/obstacles/labels",
                rr.Points2D.from_fields(**label_style) if moving else rr.Points2D(positions=anchors, **label_style),
                static=True,
                strict=True,
            )
    for o in obstacles:
        if o.assumed_radius != o.radius:
            a = o.assumed_radius
            style = dict(
                half_sizes=[[a, a]],
                colors=[_ASSUMED_COLOUR],
                line_radii=_THIN,
                labels=[f"{o.name} assumed r = {a:g} m"],
                show_labels=False,
            )
            rec.log(
                f"world/obstacles/{o.name}/assumed",
                rr.Ellipses2D.from_fields(**style)
                if o.moving
                else rr.Ellipses2D(centers=display_xy(o.position), **style),
                static=True,
                strict=True,
            )
    g, u = scenario.goal, scenario.uav
    goal_circle = rr.Ellipses2D(
        centers=display_xy(g.position), half_sizes=[[g.radius, g.radius]], colors=[_GOAL_COLOUR], line_radii=_LINE
    )
    for label, xy, colour, size, extra in (
        ("goal", g.position, _GOAL_COLOUR, 4.0, [goal_circle]),
        ("start", u.start, _GREY, 3.0, []),
    ):
        point = rr.Points2D(
            positions=display_xy(xy),
            colors=[colour],
            radii=rr.components.Radius.ui_points(size),
            labels=[label],
            show_labels=True,
        )
        rec.log(f"world/{label}", point, *extra, static=True, strict=True)
    for entity, c in (
        {"world/uav": _UAV_COLOUR} if uav_colours is None else {f"world/{law}/uav": c for law, c in uav_colours.items()}
    ).items():
        # Per-instance style of the moving uav; positions come per time step.
        rec.log(
            entity,
            rr.Points2D.from_fields(colors=[c], radii=rr.components.Radius.ui_points(4.0)),
            rr.Arrows2D.from_fields(colors=[c], radii=rr.components.Radius.ui_points(1.5)),
            rr.Ellipses2D.from_fields(
                half_sizes=[[u.radius, u.radius], [u.safety_radius, u.safety_radius]],
                colors=[c, _muted(c)],
                line_radii=_LINE,
                labels=[f"body r = {u.radius:g} m", f"safety r = {u.safety_radius:g} m"],
                show_labels=False,
            ),
            static=True,
            strict=True,
        )
    if uav_colours is None:
        rec.log(
            "world/path/flown",
            rr.Points2D.from_fields(colors=[_UAV_COLOUR], radii=rr.components.Radius.ui_points(1.0)),
            static=True,
            strict=True,
        )
    if scenario.sensor.rendered:
        rec.log(
            "camera",
            rr.AnnotationContext(
                [rr.AnnotationInfo(id=0, label="background", color=_CAMERA_BACKGROUND)]
                + [rr.AnnotationInfo(id=i + 1, label=o.name, color=_colour(i)) for i, o in enumerate(obstacles)]
            ),
            static=True,
            strict=True,
        )
        _log_camera_ticks(rec)
    if live:  # every series the live stream may log, named and coloured up front
        _log_series_style(rec, _live_series(scenario))


_PANORAMA_W, _PANORAMA_H = 360, 60  # uav_mj.sensing.cubemap.panorama_index's defaults: 1 deg/px


def _log_camera_ticks(rec: rr.RecordingStream) -> None:
    """Azimuth ticks under the panorama, relative to the heading (+ left, 0 ahead, - right), and a line ahead."""
    az = np.arange(180, -181, -45)
    x = 180.0 - az  # column edge of azimuth az (the panorama spans +180 .. -180)
    strips = [[[xi, _PANORAMA_H], [xi, _PANORAMA_H + 4]] for xi in x] + [[[180.0, 0.0], [180.0, _PANORAMA_H]]]
    names = {180: "+180°", 90: "+90° left", 0: "0° ahead", -90: "−90° right", -180: "−180°"}
    rec.log(
        "camera/ticks",
        rr.LineStrips2D(strips, colors=[_GREY], radii=_THIN),
        rr.Points2D(
            positions=[[xi, _PANORAMA_H + 5] for xi, a in zip(x, az) if a in names],
            labels=[names[int(a)] for a in az if a in names],
            colors=[_GREY],
            radii=rr.components.Radius.ui_points(0.1),
            show_labels=True,
        ),
        static=True,
        strict=True,
    )


def _obstacle_label(o: Obstacle) -> str:
    prior = "" if o.assumed_radius == o.radius else f", assumed {o.assumed_radius:g} m"
    motion = f", v = ({o.velocity[0]:g}, {o.velocity[1]:g}) m/s" if o.moving else ""
    return f"{o.name} (r = {o.radius:g} m{prior}{motion})"


def _send_map(
    rec: rr.RecordingStream,
    record: EpisodeRecord,
    rows: np.ndarray,
    *,
    law: str | None,
    colour: tuple[int, int, int],
    arrow_m: float,
) -> None:
    """The uav's pose, the whole path (static) and, for one episode, the path growing with time."""
    if not len(rows):
        return
    base = f"world/{law}" if law else "world"
    p = display_xy(record.xy[rows])
    psi = record.heading[rows]
    arrows = arrow_m * np.column_stack([np.cos(psi), -np.sin(psi)])  # y negated like the positions
    times = [rr.TimeColumn(TIMELINE, duration=record.time[rows])]
    rec.send_columns(
        f"{base}/uav",
        indexes=times,
        columns=[
            *rr.Points2D.columns(positions=p),
            *rr.Arrows2D.columns(origins=p, vectors=arrows),
            *rr.Ellipses2D.columns(centers=np.repeat(p, 2, axis=0)).partition(np.full(len(rows), 2)),
        ],
        strict=True,
    )
    rec.log(
        f"{base}/path",
        rr.LineStrips2D(
            [p],
            colors=[_GREY if law is None else colour],
            radii=_THIN if law is None else _LINE,
            labels=None if law is None else [law],
            show_labels=False,
        ),
        static=True,
        strict=True,
    )
    if law is None:
        rec.send_columns("world/path/flown", indexes=times, columns=rr.Points2D.columns(positions=p), strict=True)
    if record.scenario.wind.active:
        wind = np.column_stack([record.wind_east[rows], record.wind_north[rows]])
        wind = np.where(np.isfinite(wind), wind, 0.0)  # the last row has no step, hence no wind
        rec.send_columns(
            f"{base}/uav/wind",
            indexes=times,
            columns=[
                *rr.Arrows2D.columns(
                    origins=p, vectors=WIND_ARROW_S * display_xy(wind), colors=np.tile(_WIND_COLOURS[0], (len(rows), 1))
                )
            ],
            strict=True,
        )


def _send_closest(
    rec: rr.RecordingStream,
    record: EpisodeRecord,
    *,
    law: str | None,
    colour: tuple[int, int, int] | None,
    shown: Sequence[int] | None = None,
    geometry: PathGeometry | None = None,
) -> None:
    """A segment from the UAV at its closest approach to each obstacle's surface (of the obstacles `shown`;
    None: all), labelled with the clearance."""
    if not len(record.time):
        return
    closest = (geometry or path_geometry(record)).closest  # each obstacle's row of closest sampled approach
    obstacles = record.scenario.obstacles
    for j, i in enumerate(range(len(obstacles)) if shown is None else shown):
        o = obstacles[i]
        k = int(closest[i])
        p, c = record.xy[k], record.centres_at(np.array([k]), np.array([i]))[0, 0]
        d = float(np.hypot(*(p - c)))
        if d <= 0:
            continue
        surface = c + o.radius * (p - c) / d
        entity = f"world/{law}/closest/{o.name}" if law else f"world/obstacles/{o.name}/closest"
        rec.log(
            entity,
            rr.LineStrips2D(
                [display_xy(np.array([p, surface]))],
                colors=[colour or _colour(j)],
                radii=_THIN,
                labels=[f"{d - o.radius:.1f} m at t = {record.time[k]:.0f} s"],
                show_labels=False,
            ),
            static=True,
            strict=True,
        )


def _send_moving_obstacles(
    rec: rr.RecordingStream, record: EpisodeRecord, rows: np.ndarray, label_offsets: np.ndarray | None
) -> None:
    """Every obstacle's centre at the map rows (standing ones repeat), labels and size priors with them, and the
    tracks."""
    obstacles = record.scenario.obstacles
    centres = record.obstacle_xy[rows]  # (R, N, 2)
    times = [rr.TimeColumn(TIMELINE, duration=record.time[rows])]
    shown = display_xy(centres.reshape(-1, 2))
    per_row = np.full(len(rows), len(obstacles))
    rec.send_columns(
        "world/obstacles", indexes=times, columns=rr.Ellipses2D.columns(centers=shown).partition(per_row), strict=True
    )
    if label_offsets is not None:
        anchors = shown + np.tile(label_offsets, (len(rows), 1))
        rec.send_columns(
            "world/obstacles/labels",
            indexes=times,
            columns=rr.Points2D.columns(positions=anchors).partition(per_row),
            strict=True,
        )
    moving = [i for i, o in enumerate(obstacles) if o.moving]
    for i in moving:
        if obstacles[i].assumed_radius != obstacles[i].radius:
            rec.send_columns(
                f"world/obstacles/{obstacles[i].name}/assumed",
                indexes=times,
                columns=rr.Ellipses2D.columns(centers=display_xy(centres[:, i])),
                strict=True,
            )
    rec.log(
        "world/obstacles/tracks",
        rr.LineStrips2D(
            [display_xy(centres[:, i]) for i in moving],
            colors=[_muted(_colour(i)) for i in moving],
            radii=_THIN,
            labels=[record.scenario.obstacle_names[i] for i in moving],
            show_labels=False,
        ),
        static=True,
        strict=True,
    )


def _send_camera(rec: rr.RecordingStream, record: EpisodeRecord) -> None:
    if len(record.camera_time):  # mostly runs of one value: the .rrd encoding compresses them ~100x
        k, h, w = record.camera.shape
        rec.send_columns(
            "camera/panorama",
            indexes=[rr.TimeColumn(TIMELINE, duration=record.camera_time)],
            columns=rr.SegmentationImage.columns(
                buffer=record.camera.reshape(k, -1),
                format=[rr.components.ImageFormat(width=w, height=h, channel_datatype="U8")] * k,
            ),
            strict=True,
        )


# ---------------------------------------------------------------------------------------------------- blueprint


@dataclass(frozen=True)
class _Layout:
    """Pixel sizes of the default layout at _WINDOW_PX, for the legend corners and the map's label offsets."""

    n_plots: int
    rendered: bool

    MAP_SHARE = 0.66

    @property
    def top_share(self) -> float:
        return 0.53 if self.rendered else 0.45  # the panorama shares the summary's column

    @property
    def columns(self) -> int:  # two rows, full
        return 3 if self.n_plots <= 6 else 4 if self.n_plots <= 8 else 5

    @property
    def map_px(self) -> tuple[float, float]:
        h = (_WINDOW_PX[1] - _CHROME_PX) * self.top_share - 26.0
        return _WINDOW_PX[0] * self.MAP_SHARE - 8.0, h

    @property
    def plot_px(self) -> tuple[float, float]:
        rows = max(1, math.ceil(self.n_plots / self.columns))
        cell_h = (_WINDOW_PX[1] - _CHROME_PX) * (1 - self.top_share) / rows
        return _WINDOW_PX[0] / self.columns - 56.0, cell_h - 52.0  # minus title, axis labels and ticks


def _y_range(series: Sequence[_Series]) -> tuple[float, float]:
    """All data with a margin; but when a brief spike (the command's kick at t = 0) would squash the rest to a
    flat line, the range of 99 % of the time, widened by a quarter, and the spike runs off the plot."""
    v = np.concatenate([x.values for x in series])
    lo, hi = float(v.min()), float(v.max())
    even = np.concatenate(
        [np.interp(np.linspace(x.time[0], x.time[-1], 2000), x.time, x.values) for x in series if len(x.time) > 1]
        or [v]
    )
    p_lo, p_hi = (float(q) for q in np.percentile(even, [0.5, 99.5]))
    if p_hi > p_lo and hi - lo > 4.0 * (p_hi - p_lo):
        widen = 0.25 * (p_hi - p_lo)
        lo, hi = max(lo, p_lo - widen), min(hi, p_hi + widen)
    pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi) * 0.1, 1e-6)
    return lo - pad, hi + pad


_Corner = Literal["LeftBottom", "LeftTop", "RightBottom", "RightTop"]  # rrb.PlotLegend corners: _legend_and_range


def _legend_and_range(
    series: Sequence[_Series], end_s: float, plot_px: tuple[float, float]
) -> tuple[str, tuple[float, float] | None]:
    """A legend corner the data leaves free, and the y range that shows all data (widened to make room for the
    legend when no corner is free). With no data: the bottom-right corner and Rerun's automatic range."""
    data = [x for x in series if len(x.values)]
    if not data or end_s <= 0:
        return "RightBottom", None
    w = (_LEGEND_MARK_PX + _LEGEND_CHAR_PX * max(len(x.name) for x in series) + 6.0) / plot_px[0]
    h = (_LEGEND_PAD_PX + _LEGEND_ROW_PX * len(series) + 6.0) / plot_px[1]
    t = np.concatenate([x.time for x in data]) / (end_s * (1 + _X_MARGIN))
    v = np.concatenate([x.values for x in data])
    lo, hi = _y_range(data)
    vn = np.clip((v - lo) / (hi - lo), 0.0, 1.0)  # a clipped line runs along the edge
    for corner, in_x, top in (
        ("RightTop", t >= 1 - w, True),
        ("LeftTop", t <= w, True),
        ("RightBottom", t >= 1 - w, False),
        ("LeftBottom", t <= w, False),
    ):
        in_y = vn >= 1 - h if top else vn <= h
        if not np.any(in_x & in_y):
            return corner, (lo, hi)
    if h >= 0.8:  # a legend taller than the plot: nothing to gain from widening
        return "RightTop", (lo, hi)
    # No corner free: widen the range on the side and corner that needs the least, so the legend sits beside the
    # data there.
    best = None
    for corner, in_x, top in (
        ("RightTop", t >= 1 - w, True),
        ("LeftTop", t <= w, True),
        ("RightBottom", t >= 1 - w, False),
        ("LeftBottom", t <= w, False),
    ):
        span = v[in_x]
        if top:
            new = (lo, lo + (float(span.max()) - lo) / (1 - h)) if len(span) else (lo, hi)
            new = (new[0], max(new[1], hi))
        else:
            new = (hi - (hi - float(span.min())) / (1 - h), hi) if len(span) else (lo, hi)
            new = (min(new[0], lo), new[1])
        if best is None or new[1] - new[0] < best[1][1] - best[1][0]:
            best = (corner, new)
    assert best is not None  # four corners tried
    return best


def _plot_title(key: str, compare: bool) -> str:
    base, _, obstacle = key.partition("/")
    if obstacle:  # a comparison's per-obstacle plot
        return {"width": f"angular width θ, {obstacle} [deg]", "width_rate": f"estimated dθ/dt, {obstacle} [deg/s]"}[
            base
        ]
    if compare and base == "clearance":
        return _PLOTS["clearance_compare"]
    return _PLOTS[base]


def _plots(series: Sequence[_Series], end_s: float, plot_px: tuple[float, float], compare: bool) -> list[rrb.View]:
    by_plot: dict[str, list[_Series]] = {}
    for x in series:
        by_plot.setdefault(x.plot, []).append(x)
    order = list(_PLOTS)
    keys = sorted(by_plot, key=lambda k: order.index(k.partition("/")[0]))  # stable: obstacles in their order
    time_axis = rrb.TimeAxis(
        view_range=rrb.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
            end=rrb.TimeRangeBoundary.absolute(seconds=end_s * (1 + _X_MARGIN)),
        )
    )
    views: list[rrb.View] = []
    for key in keys:
        members = by_plot[key]
        corner, y_range = _legend_and_range(members, end_s, plot_px)
        views.append(
            rrb.TimeSeriesView(
                name=_plot_title(key, compare),
                origin="/",
                contents=[x.entity for x in members],
                axis_x=time_axis,
                axis_y=rrb.ScalarAxis(range=y_range) if y_range else None,
                plot_legend=rrb.PlotLegend(corner=cast(_Corner, corner), visible=True),
            )
        )
    return views


def _blueprint(
    scenario: Scenario,
    series: Sequence[_Series],
    frame: _MapFrame,
    layout: _Layout,
    end_s: float,
    *,
    compare: bool = False,
    live: bool = False,
) -> rrb.Blueprint:
    trail = rrb.VisibleTimeRanges(
        timeline=TIMELINE, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
    )
    world_map = rrb.Spatial2DView(
        name=f"map: x east, north up, grid {frame.grid_m:g} m",
        origin="world",
        visual_bounds=frame.display_bounds(),
        overrides=None if compare else {"world/path/flown": trail},
    )
    summary = rrb.TextDocumentView(name="summary", origin="summary")
    if scenario.sensor.rendered:
        camera = rrb.Spatial2DView(
            name="camera panorama (azimuth from the heading)",
            origin="camera",
            visual_bounds=rrb.VisualBounds2D(x_range=[-12, _PANORAMA_W + 12], y_range=[-4, _PANORAMA_H + 26]),
        )
        side: rrb.Container | rrb.View = rrb.Vertical(camera, summary, row_shares=[1, 2.6])
    else:
        side = summary
    top = rrb.Horizontal(world_map, side, column_shares=[_Layout.MAP_SHARE, 1 - _Layout.MAP_SHARE])
    plots = _plots(series, end_s, layout.plot_px, compare)
    root = rrb.Vertical(
        top, rrb.Grid(*plots, grid_columns=layout.columns), row_shares=[layout.top_share, 1 - layout.top_share]
    )
    return rrb.Blueprint(
        root,
        rrb.TimePanel(
            state="collapsed",
            timeline=TIMELINE,
            play_state="following",
            playback_speed=max(1.0, _nice(end_s / PLAYBACK_S, up=True)) if not live else 1.0,
        ),
        collapse_panels=True,
    )


def default_blueprint(
    scenario: Scenario,
    series: Sequence[_Series] | None = None,
    *,
    paths: Sequence[np.ndarray] = (),
    end_s: float | None = None,
    compare: bool = False,
) -> rrb.Blueprint:
    """The layout of a recording: map and summary on top, the plots below. Without `series` (the live stream):
    the series the live stream logs, the time axis over the scenario's time limit."""
    live = series is None
    shown = _live_series(scenario) if series is None else series
    layout = _Layout(len({x.plot for x in shown}), scenario.sensor.rendered)
    frame = _map_frame(scenario, paths, layout.map_px)
    if end_s is None:  # live: about the straight flight's duration; a longer episode runs on past the view
        end_s = min(scenario.time_limit_s, 1.2 * scenario.straight_line_m / scenario.uav.speed)
    return _blueprint(scenario, shown, frame, layout, end_s, compare=compare, live=live)


# ---------------------------------------------------------------------------------------------------- summary


def _rate_note(scenario: Scenario, rate_hz: float | None) -> str:
    camera_hz = 1.0 / scenario.sensor.period_s(scenario.sim.control_period_s)
    if rate_hz is None:
        return "Recorded at the full control rate (every step of every series)."
    return (
        f"Series at {rate_hz:g} Hz (and wherever a line between samples would be off), estimates at every "
        f"camera frame ({camera_hz:g} Hz). Opens at the end."
    )


def _param_rows(params: Mapping[str, Any], units: Mapping[str, str]) -> list[str]:
    """Two parameters per table row, each value with its unit: the table stays short enough to read at once."""
    cells = [(k, f"{v} {units.get(k, '')}".strip()) for k, v in params.items()]
    if not cells:
        return []
    rows = ["| parameter | value | parameter | value |", "|---|---|---|---|"]
    for j in range(0, len(cells), 2):
        (a, va), (b, vb) = cells[j], cells[j + 1] if j + 1 < len(cells) else ("", "")
        rows.append(f"| {a} | {va} | {b} | {vb} |")
    return rows


def _scenario_lines(s: Scenario) -> list[str]:
    u, g, c = s.uav, s.goal, s.sensor
    camera = f"{c.mode} camera at {1.0 / c.period_s(s.sim.control_period_s):g} Hz, {c.effective_estimator}"
    lines = [
        f"**UAV** start ({u.start[0]:g}, {u.start[1]:g}) m, heading {u.heading_deg:g}°, {u.speed:g} m/s, "
        f"radius {u.radius:g} m, safety radius {u.safety_radius:g} m · **goal** ({g.position[0]:g}, "
        f"{g.position[1]:g}) m, radius {g.radius:g} m · {camera}, range {c.range:g} m"
    ]
    extra = []
    w = s.wind
    if tuple(w.mean) != (0.0, 0.0):
        extra.append(f"mean wind ({w.mean[0]:g}, {w.mean[1]:g}) m/s")
    if w.turbulence != "none":
        extra.append(f"{w.turbulence} Dryden turbulence")
    if w.shear_per_s is not None:
        extra.append("wind shear")
    if w.gusts:
        extra.append(f"{len(w.gusts)} gust{'s' if len(w.gusts) > 1 else ''}")
    if u.fixed_wing:
        lines.append(
            f"**Vehicle:** fixed wing, bank limit {u.bank_limit_deg:g}°, roll time constant "
            f"{u.roll_time_constant:g} s, roll rate limit {u.roll_rate_limit_deg_s:g}°/s; camera roll "
            f"compensation {'on' if c.roll_compensation else 'off'}."
        )
    a = s.actuator
    if _lag_active(s):
        extra.append(
            f"actuator lag {a.lag_s:g} s, delay {a.delay_s:g} s"
            + (f", bank limit {a.max_bank_deg:g}°" if a.max_bank_deg is not None else "")
        )
    errors = [f"{k} {getattr(c, k):g}" for k in ERROR_FIELDS if getattr(c, k)]
    if errors:
        extra.append("sensor errors: " + ", ".join(errors))
    if extra:
        lines.append("**Disturbances:** " + "; ".join(extra) + f" (seed {s.seed}).")
    return lines


def _summary_markdown(
    record: EpisodeRecord,
    controller: str,
    params: Mapping[str, Any],
    units: Mapping[str, str] | None = None,
    rate_hz: float | None = RECORD_RATE_HZ,
    metrics: EpisodeMetrics | None = None,
) -> str:
    s, m = record.scenario, metrics or evaluate(record)
    end = f"{m.time_s:.1f} s" if len(record.time) else "—"
    lines = [f"### {s.name} · {controller}", ""]
    outcome = (
        f"**{record.outcome}** at t = {end} · path {m.path_length_m:.1f} m · max heading deviation "
        f"{m.max_heading_deviation_deg:.1f}°"
    )
    if m.obstacles:
        named = listed([o.min_clearance_m for o in m.obstacles])
        closest = ", ".join(
            f"{m.obstacles[i].name} {m.obstacles[i].min_clearance_m:.2f} m ({m.obstacles[i].passed_on})" for i in named
        )
        if len(named) < len(m.obstacles):
            closest += f" … and {len(m.obstacles) - len(named)} more"
        kept = "violated" if m.safety_violated else "kept"
        outcome += f" · **closest to a surface:** {closest} · safety radius {s.uav.safety_radius:g} m {kept}"
    lines.append(outcome)
    if record.error:
        lines += ["", f"**Physics error:** {record.error}"]
    table = _param_rows(params, units or {})
    if table:
        lines += ["", *table]
    scene = _scenario_lines(s)
    lines += ["", scene[0], "", " ".join(scene[1:] + [_rate_note(s, rate_hz)])]
    return "\n".join(lines)


def _comparison_markdown(
    runs: Sequence[Run], rate_hz: float | None, metrics: Sequence[EpisodeMetrics] | None = None
) -> str:
    s = runs[0].record.scenario
    lines = [
        f"### {s.name} · " + " vs ".join(r.controller for r in runs),
        "",
        "| law (colour) | outcome | time [s] | path [m] | closest [m] | max Δψ [deg] |",
        "|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(runs):
        m = metrics[i] if metrics is not None else evaluate(r.record)
        closest = min((o.min_clearance_m for o in m.obstacles), default=math.nan)
        lines.append(
            f"| {r.controller} ({_colour_name(law_colour(r.controller, i))}) | {m.outcome} | "
            f"{m.time_s:.1f} | {m.path_length_m:.1f} | {closest:.2f} | {m.max_heading_deviation_deg:.1f} |"
        )
    lines += [
        "",
        "closest: UAV centre to the nearest obstacle surface; max Δψ: heading deviation from the start-to-goal bearing",
    ]
    scene = _scenario_lines(s)
    lines += ["", scene[0], *(["", *scene[1:]] if scene[1:] else [])]
    changed = []
    for r in runs:
        own = {k: v for k, v in r.params.items() if k not in r.defaults or r.defaults[k] != v}
        if own:
            changed.append(
                f"{r.controller}: "
                + ", ".join(f"{k} {v}{' ' + r.units[k] if r.units.get(k) else ''}" for k, v in own.items())
            )
    lines += ["", "**Parameters:** " + ("; ".join(changed) if changed else "every law at its defaults")]
    lines += ["", _rate_note(s, rate_hz)]
    return "\n".join(lines)


def _colour_name(c: tuple[int, int, int]) -> str:
    names: dict[tuple[int, ...], str] = {
        (214, 39, 40): "red",
        (31, 119, 180): "blue",
        (44, 160, 44): "green",
        (148, 103, 189): "purple",
        (140, 86, 75): "brown",
        (227, 119, 194): "pink",
        (23, 190, 207): "cyan",
    }
    return names.get(tuple(c), "rgb" + str(tuple(c)))


# ---------------------------------------------------------------------------------------------------- saving


@dataclass(frozen=True)
class Run:
    """One law's episode in a comparison."""

    record: EpisodeRecord
    controller: str
    params: Mapping[str, Any]
    units: Mapping[str, str] = field(default_factory=dict)
    defaults: Mapping[str, Any] = field(default_factory=dict)  # the summary lists only what differs from these


def _write(path: str | Path, recording_id: str | None, name: str, blueprint: rrb.Blueprint, body) -> Path:
    """Write a recording next to `path` under a temporary name and rename it at the end, so a failure leaves no
    half-written file behind. The parent folder is created if needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.part")
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id or uuid.uuid4().hex)
    try:
        rec.save(tmp, default_blueprint=blueprint)
        rec.send_recording_name(name)
        body(rec)
        rec.flush()
        rec.disconnect()  # closes the file sink, which writes the footer
        os.replace(tmp, path)
    except BaseException:
        rec.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    return path


def _arrow_m(scenario: Scenario) -> float:
    """The heading arrow of a saved file: 5 % of the scene, so it shows at the default zoom."""
    return max(ARROW_LENGTH_M, 0.05 * _scene_size(scenario))


# A big world's plots and map show this many of its listed closest obstacles (their legends stay readable; the
# summary panel names all metrics.LISTED).
PLOTTED_CLOSEST = 5


def _shown(metrics: EpisodeMetrics) -> list[int] | None:
    """The obstacles with series of their own: all (None) in a world of up to metrics.LIST_ALL, else the
    PLOTTED_CLOSEST closest (metrics.listed's first)."""
    named = listed([o.min_clearance_m for o in metrics.obstacles])
    return None if len(named) == len(metrics.obstacles) else named[:PLOTTED_CLOSEST]


def save_recording(
    record: EpisodeRecord,
    path: str | Path,
    *,
    controller: str,
    params: Mapping[str, Any],
    recording_id: str | None = None,
    rate_hz: float | None = RECORD_RATE_HZ,
    units: Mapping[str, str] | None = None,
    metrics: EpisodeMetrics | None = None,
) -> Path:
    """Write `record` as one .rrd file (with the default blueprint) and return its path.

    `rate_hz`: the rate of the decimated series and the map (None: every control step; see the module's "Rates").
    `units`: the parameters' units for the summary's table. `metrics`: `evaluate(record)`, if the caller has it
    (otherwise it is computed). Raises InputError for a rate the control rate is not a whole multiple of, before
    anything is written.
    """
    s = record.scenario
    record_step(s.sim.control_period_s, rate_hz)
    metrics = metrics or evaluate(record)
    shown = _shown(metrics)
    geometry = path_geometry(record, nearest=True)
    series = _episode_series(record, rate_hz, shown=shown, geometry=geometry)
    rows = _map_rows(record, rate_hz)
    layout = _Layout(len({x.plot for x in series}), s.sensor.rendered)
    end_s = float(record.time[-1]) if len(record.time) else s.time_limit_s
    frame = _map_frame(s, [record.xy], layout.map_px, end_s)
    blueprint = _blueprint(s, series, frame, layout, end_s)

    def body(rec: rr.RecordingStream) -> None:
        log_scene(rec, s, frame, [record.xy], shown=shown)
        rec.log(
            "summary",
            rr.TextDocument(
                _summary_markdown(record, controller, params, units, rate_hz, metrics), media_type=rr.MediaType.MARKDOWN
            ),
            static=True,
            strict=True,
        )
        _send_episode(rec, record, series, rows, frame, shown, geometry)

    return _write(path, recording_id, f"{s.name} · {controller}", blueprint, body)


def _send_episode(
    rec: rr.RecordingStream,
    record: EpisodeRecord,
    series: Sequence[_Series],
    rows: np.ndarray,
    frame: _MapFrame,
    shown: Sequence[int] | None = None,
    geometry: PathGeometry | None = None,
) -> None:
    s = record.scenario
    _send_map(rec, record, rows, law=None, colour=_UAV_COLOUR, arrow_m=_arrow_m(s))
    if s.moving_obstacles and len(rows):
        _send_moving_obstacles(rec, record, rows, _label_offsets(s, [record.xy], frame))
    _send_closest(rec, record, law=None, colour=None, shown=shown, geometry=geometry)
    _send_camera(rec, record)
    _log_series_style(rec, series)
    for x in series:
        _send_series(rec, x.entity, x.time, x.values)


def save_comparison(
    runs: Sequence[Run], path: str | Path, *, recording_id: str | None = None, rate_hz: float | None = RECORD_RATE_HZ
) -> Path:
    """Several laws flown on one scenario (same seed) into one .rrd: one map with every law's path and UAV in the
    law's colour, every plot overlaying the laws, each series named after its law."""
    if not runs:
        raise ValueError("save_comparison needs at least one run")
    s = runs[0].record.scenario
    for r in runs[1:]:
        if r.record.scenario != s:
            raise ValueError(f"save_comparison: {r.controller} flew another scenario than {runs[0].controller}")
    if len({r.controller for r in runs}) != len(runs):
        raise ValueError("save_comparison: every run needs its own controller name")
    record_step(s.sim.control_period_s, rate_hz)
    metrics = [evaluate(r.record) for r in runs]
    shown = [_shown(m) for m in metrics]
    geometry = [path_geometry(r.record, nearest=True) for r in runs]
    # A big world's map names the obstacles some law came closest to (the same scenario: all None or none).
    labelled = None if shown[0] is None else list(dict.fromkeys(i for own in shown if own is not None for i in own))
    series = [
        x
        for i, r in enumerate(runs)
        for x in _episode_series(r.record, rate_hz, r.controller, i, shown[i], geometry[i])
    ]
    if s.obstacles and any(len(r.record.time) for r in runs):
        t_end = max(float(r.record.time[-1]) for r in runs if len(r.record.time))
        series.append(
            _Series(
                "state/clearance/safety_radius",
                "clearance",
                f"safety radius {s.uav.safety_radius:g} m",
                _GREY,
                np.array([0.0, t_end]),
                np.full(2, s.uav.safety_radius),
                1.0,
            )
        )
    paths = [r.record.xy for r in runs]
    layout = _Layout(len({x.plot for x in series}), s.sensor.rendered)
    end_s = max((float(r.record.time[-1]) for r in runs if len(r.record.time)), default=s.time_limit_s)
    frame = _map_frame(s, paths, layout.map_px, end_s)
    blueprint = _blueprint(s, series, frame, layout, end_s, compare=True)
    colours = {r.controller: law_colour(r.controller, i) for i, r in enumerate(runs)}
    longest = max(runs, key=lambda r: len(r.record.time)).record

    def body(rec: rr.RecordingStream) -> None:
        log_scene(rec, s, frame, paths, uav_colours=colours, shown=labelled)
        rec.log(
            "summary",
            rr.TextDocument(_comparison_markdown(runs, rate_hz, metrics), media_type=rr.MediaType.MARKDOWN),
            static=True,
            strict=True,
        )
        _log_path_labels(rec, runs, colours, frame)
        for r, own, g in zip(runs, shown, geometry):
            _send_map(
                rec,
                r.record,
                _map_rows(r.record, rate_hz),
                law=r.controller,
                colour=colours[r.controller],
                arrow_m=_arrow_m(s),
            )
            _send_closest(rec, r.record, law=r.controller, colour=colours[r.controller], shown=own, geometry=g)
        if s.moving_obstacles:
            _send_moving_obstacles(rec, longest, _map_rows(longest, rate_hz), _label_offsets(s, paths, frame))
        _log_series_style(rec, series)
        for x in series:
            _send_series(rec, x.entity, x.time, x.values)

    return _write(path, recording_id, f"{s.name} · " + " vs ".join(r.controller for r in runs), blueprint, body)


def _log_path_labels(
    rec: rr.RecordingStream, runs: Sequence[Run], colours: Mapping[str, tuple[int, int, int]], frame: _MapFrame
) -> None:
    """Each law's name beside its path, where the paths are furthest apart (so the labels do not overlap)."""
    paths = [r.record.xy for r in runs if len(r.record.xy) > 1]
    if len(paths) != len(runs):
        return
    lo = max(float(p[:, 0].min()) for p in paths)
    hi = min(float(p[:, 0].max()) for p in paths)
    if hi <= lo:
        return
    xs = np.linspace(lo, hi, 200)
    ys = np.array([np.interp(xs, *_monotone(p)) for p in paths])  # (laws, 200)
    spread = ys.max(axis=0) - ys.min(axis=0)
    for o in runs[0].record.scenario.obstacles:  # not where an obstacle's own label may be
        half_w = 0.5 * (_LEGEND_CHAR_PX * len(_obstacle_label(o)) + 12.0) / frame.px_per_m
        spread[np.abs(xs - o.position[0]) < half_w + o.radius] = -1.0
    k = int(np.argmax(spread))
    order = np.argsort(-ys[:, k])  # north first
    label_h = 20.0 / frame.px_per_m
    anchors = np.zeros((len(runs), 2))
    for rank, j in enumerate(order):
        # The northernmost label goes above its path, the others below theirs, stacked if they are close.
        y = ys[j, k] + (label_h + 4.0 / frame.px_per_m if rank == 0 else -(rank - 1) * label_h - 2.0 / frame.px_per_m)
        anchors[j] = [xs[k], y]
    rec.log(
        "world/laws",
        rr.Points2D(
            positions=display_xy(anchors),
            colors=[colours[r.controller] for r in runs],
            radii=rr.components.Radius.ui_points(0.1),
            labels=[r.controller for r in runs],
            show_labels=True,
        ),
        static=True,
        strict=True,
    )


def _monotone(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of a path for np.interp: sorted by x (a path that doubles back keeps its first pass)."""
    x, first = np.unique(p[:, 0], return_index=True)
    return x, p[first, 1]


# ---------------------------------------------------------------------------------------------------- live
