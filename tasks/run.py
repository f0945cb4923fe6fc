"""Fly one episode: `python -m tasks.run --task NAME | --scenario FILE [options]`.

Writes `<out>/<task>_<controller>_<stamp>.rrd` (unless --no-record) and a summary JSON, prints a short summary,
exits 0 on a completed episode whatever its outcome, 2 on bad input (one line, nothing written).

`--controller all` (or a comma-separated list) flies each law on the same scenario and seed and writes ONE
recording, `<out>/<task>_compare_<stamp>.rrd` (every law's path and series overlaid, each named), one summary JSON
per law, `<out>/<task>_<law>_<stamp>.json` (its `recording` is the shared file), and a one-line comparison.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Iterable, Sequence
from dataclasses import fields, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from controllers.registry import DEFAULT_LAW, LAWS, PRIVILEGED_NOTE, Law, get_law, param_units, parse_params
from tasks import disturbed, fixed_wing, moving, overrides
from tasks.cli import Parser, add_listing, check_writable_dir, command
from tasks.registry import ALL_TASKS, DESCRIPTIONS, LEARNING, TASKS, get_task
from uav_mj.errors import GLUnavailableError, InputError, ValidationError
from uav_mj.outputs.metrics import NEAR_MISS_M, listed
from uav_mj.params import as_dict
from uav_mj.params import listing as params_listing
from uav_mj.scenario import SENSOR_MODES, Scenario, load_scenario
from uav_mj.sensing.estimators import ESTIMATORS

RECORD_RATE_HZ = 2.0  # uav_mj.outputs.rrd.RECORD_RATE_HZ (not imported here: rerun loads only when recording)

DEFAULT_OUT = Path("logs")
LIVE_TIMEOUT_S = 3.0  # uav_mj.outputs.live.LiveStream.DEFAULT_TIMEOUT_S (not imported here: it imports rerun)
# rerun reads RUST_LOG once, on import: its gRPC client would log every failed send, where the live stream reports
# one warning line itself.
LIVE_RUST_LOG = "warn,re_grpc_client=off,re_sdk::recording_stream=off"


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m tasks.run", description=__doc__.splitlines()[0])
    source = p.add_mutually_exclusive_group()
    source.add_argument("--task", help="a named task (see --list)")
    source.add_argument("--scenario", type=Path, help="a scenario TOML file")
    p.add_argument(
        "--controller",
        default=DEFAULT_LAW,
        help=f"steering law (default {DEFAULT_LAW}; see --list), 'all', or a comma-separated list: "
        "each flown on the same scenario and seed, compared in one recording",
    )
    p.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="override a law parameter (repeatable)"
    )
    camera = p.add_argument_group("camera (override the scenario's [sensor] keys)")
    camera.add_argument("--sensor", choices=SENSOR_MODES, help="geometric (exact widths) or rendered (cubemap images)")
    camera.add_argument(
        "--resolution",
        type=int,
        metavar="PX",
        help="rendered: pixels per cubemap face side (the geometric camera ignores it, with a warning)",
    )
    camera.add_argument("--sensor-rate", type=float, metavar="HZ", help="camera frames per second")
    camera.add_argument("--estimator", choices=ESTIMATORS, help="expansion-rate estimator")
    camera.add_argument(
        "--roll-compensation",
        choices=("on", "off"),
        help="a fixed wing's rolled camera: read along the world horizon with the known bank (on) or "
        "the rolled image row as if level (off); docs/fixed_wing.md",
    )
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (default logs/)")
    p.add_argument("--summary", type=Path, help="summary JSON path (default: beside the recording in --out)")
    p.add_argument("--no-record", action="store_true", help="write no .rrd recording")
    p.add_argument(
        "--record-rate",
        metavar="HZ",
        default=None,
        help=f"rate of the recording's smooth series and map (default {RECORD_RATE_HZ:g} Hz; estimates "
        "keep every camera frame), or 'full' for every control step",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar (several controllers)")
    p.add_argument(
        "--near-miss-m",
        type=float,
        default=NEAR_MISS_M,
        metavar="M",
        help=f"near-miss threshold on the surface clearance (default {NEAR_MISS_M:g} m; docs/metrics.md)",
    )
    live = p.add_mutually_exclusive_group()
    live.add_argument(
        "--spawn", action="store_true", help="also stream live to a newly spawned Rerun viewer (it needs a display)"
    )
    live.add_argument(
        "--connect",
        metavar="ADDR",
        help="also stream live to a running Rerun viewer at ADDR, of the form "
        "rerun+http://HOST:PORT/proxy (a viewer started as `rerun` listens at "
        "rerun+http://127.0.0.1:9876/proxy)",
    )
    p.add_argument(
        "--live-timeout",
        type=float,
        default=LIVE_TIMEOUT_S,
        metavar="S",
        help=f"live streaming waits at most S seconds to connect and S to finish (default "
        f"{LIVE_TIMEOUT_S:g}); a viewer that is missing or does not answer gives one warning, and "
        "the run goes on",
    )
    overrides.add_arguments(p)
    add_listing(p, listing, "list tasks, controllers and their parameters, then exit")
    return p


def viewer_command() -> str:
    """How to start the Rerun viewer from here: the `rerun` installed beside this Python (`.venv/bin/rerun`), as a
    path relative to the working folder when it is below it, else plain `rerun` (on PATH)."""
    beside = Path(sys.executable).parent / "rerun"
    if not beside.exists():
        return "rerun"
    try:
        return str(beside.relative_to(Path.cwd()))
    except ValueError:
        return str(beside)


def listing() -> str:
    names = [*ALL_TASKS, *LAWS]
    width = max(map(len, names)) + 2

    def rows(title: str, tasks: Iterable[str]) -> list[str]:
        return [title] + [f"  {name:<{width}}{DESCRIPTIONS.get(name, '')}" for name in tasks]

    lines = rows("tasks:", TASKS)
    lines += rows("disturbance gallery (tasks too):", [s.name for s in disturbed.GALLERY])
    lines += rows("moving cylinders (tasks too; docs/moving.md):", [s.name for s in moving.GALLERY])
    lines += rows(
        "the fixed wing and the forest (tasks too; docs/fixed_wing.md):", [s.name for s in fixed_wing.GALLERY]
    )
    lines += rows("short tasks for learning (tasks too; docs/rl.md):", LEARNING)
    lines.append("controllers (parameters: name = default [unit] meaning):")
    for law in LAWS.values():
        lines.append(f"  {law.name:<{width}}{law.summary}")
        if law.privileged:
            lines.append(f"      ({PRIVILEGED_NOTE}: an upper bound, not a vision law)")
        lines += params_listing(law.Params)
    return "\n".join(lines)


def _check_live(args: argparse.Namespace) -> None:
    if not (args.live_timeout > 0 and args.live_timeout < float("inf")):
        raise InputError(f"--live-timeout {args.live_timeout!r} is invalid: must be a number of seconds > 0")
    os.environ.setdefault("RUST_LOG", LIVE_RUST_LOG)
    from uav_mj.outputs.live import LiveStream

    if args.connect is not None:
        try:
            LiveStream.parse_address(args.connect)
        except ValueError as exc:
            raise InputError(f"--connect {args.connect!r} is invalid: {exc}") from None


def _resolve(args: argparse.Namespace) -> tuple[Scenario, str]:
    if args.task is None and args.scenario is None:
        raise InputError("give --task NAME or --scenario FILE (tasks: " + ", ".join(TASKS) + ")")
    if args.task is not None:
        return get_task(args.task), args.task
    scenario = load_scenario(args.scenario)
    return scenario, scenario.name


def _with_camera(scenario: Scenario, args: argparse.Namespace) -> Scenario:
    compensation = None if args.roll_compensation is None else args.roll_compensation == "on"
    overrides = {
        key: value
        for key, value in (
            ("mode", args.sensor),
            ("resolution", args.resolution),
            ("rate_hz", args.sensor_rate),
            ("estimator", args.estimator),
            ("roll_compensation", compensation),
        )
        if value is not None
    }
    return replace(scenario, sensor=replace(scenario.sensor, **overrides)) if overrides else scenario


def human_summary(data: dict) -> str:
    name = data["controller"] + (" (privileged)" if data.get("privileged") else "")
    lines = [
        f"{data['task']} / {name}: {data['outcome']} after {data['time_s']:.1f} s, "
        f"path {data['path_length_m']:.1f} m, max heading deviation {data['max_heading_deviation_deg']:.1f} deg"
    ]
    c = data["sensor"]
    camera = f"rendered {c['resolution_px']} px x {c['faces']} faces" if c["mode"] == "rendered" else "geometric"
    lines.append(
        f"  camera: {camera} at {c['rate_hz']:g} Hz, estimator {c['estimator']}"
        + (f", roll compensation {'on' if c['roll_compensation'] else 'off'}" if "roll_compensation" in c else "")
    )
    v = data.get("vehicle")
    if v:
        lines.append(
            f"  vehicle: {v['model']}, bank limit {v['max_bank_deg']:g} deg, roll time constant "
            f"{v['roll_time_constant_s']:g} s, roll rate limit {v['max_roll_rate_deg_s']:g} deg/s; peak bank "
            f"{v['peak_bank_deg']:.2f} deg, roll rate {v['peak_roll_rate_deg_s']:.2f} deg/s, turn rate "
            f"{v['peak_turn_rate_deg_s']:.2f} deg/s; {v['time_at_bank_limit_s']:.1f} s at the bank limit"
        )
    obstacles = data["obstacles"]
    named = listed([o["min_clearance_m"] for o in obstacles])
    if len(named) < len(obstacles):
        lines.append(f"  the {len(named)} closest of {len(obstacles)} obstacles:")
    for o in (obstacles[i] for i in named):
        lines.append(
            f"  {o['name']}: min distance {o['min_distance_m']:.2f} m (surface clearance {o['min_clearance_m']:.2f} m)"
        )
        p = o["perception"]
        if c["mode"] == "rendered" and p["frames"]:
            lines.append(
                f"    perception: width {p['width_bias_deg']:+.3f} +- {p['width_std_deg']:.3f} deg, "
                f"bearing {p['bearing_bias_deg']:+.3f} +- {p['bearing_std_deg']:.3f} deg, "
                f"expansion rate RMSE {p['expansion_rate_rmse_deg_s']:.4f} deg/s"
            )
    if len(named) < len(obstacles):
        lines.append(f"  … and {len(obstacles) - len(named)} more (every obstacle is in the summary JSON)")
    lines.append("  safety radius violated" if data["safety_violated"] else "  safety radius kept")
    if data.get("physics_error"):
        lines.append(f"  physics error: {data['physics_error']}")
    return "\n".join(lines)


def parse_controllers(text: str) -> list[Law]:
    """'all', one law, or a comma-separated list of distinct laws."""
    if text == "all":
        return list(LAWS.values())
    names = [n.strip() for n in text.split(",")]
    if len(names) > 1 and (not all(names) or len(set(names)) != len(names)):
        raise InputError(
            f"--controller {text!r} is invalid: must be 'all', one of {', '.join(LAWS)}, or a "
            "comma-separated list of distinct ones"
        )
    return [get_law(n) for n in names]


def params_for(laws: Sequence[Law], assignments: Sequence[str]) -> list[Any]:
    """Each law's Params. With several laws a --param goes to every law that has it, and must fit one of them."""
    if len(laws) == 1:
        return [parse_params(laws[0], assignments)]
    own: list[list[str]] = [[] for _ in laws]
    for item in assignments:
        name = item.partition("=")[0].strip()
        takers = [j for j, law in enumerate(laws) if name in {f.name for f in fields(law.Params)}]
        if not takers:  # let the first law report it: malformed or unknown, in the usual words
            parse_params(laws[0], [item])
            raise ValidationError(
                f"param.{name}", item, "a parameter of none of " + ", ".join(law.name for law in laws)
            )
        for j in takers:
            own[j].append(item)
    return [parse_params(law, items) for law, items in zip(laws, own)]


def record_rate(text: str | None, scenario: Scenario) -> float | None:
    """--record-rate: None for 'full', else a rate the control rate is a whole multiple of (checked now, before
    any flying)."""
    if text is None:
        return RECORD_RATE_HZ
    if text == "full":
        return None
    try:
        rate = float(text)
    except ValueError:
        rate = math.nan
    control_hz = 1.0 / scenario.sim.control_period_s
    ratio = control_hz / rate if math.isfinite(rate) and rate > 0 else math.nan
    if not (math.isfinite(ratio) and round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-6 * ratio):
        examples = ", ".join(f"{control_hz / k:g}" for k in (1, 2, 4, 5, 10, 20) if control_hz / k >= 0.05)
        raise InputError(
            f"--record-rate {text!r} is invalid: must be 'full' or a rate in Hz that divides the "
            f"control rate {control_hz:g} Hz ({examples}, ...)"
        )
    return rate


def _fly_laws(
    args: argparse.Namespace,
    scenario: Scenario,
    task_name: str,
    laws: Sequence[Law],
    param_sets: Sequence[Any],
    rate_hz: float | None,
) -> int:
    """Every law on the same scenario and seed; one comparison recording, one summary JSON per law."""
    from uav_mj.env import make_environment
    from uav_mj.episode import run_episode
    from uav_mj.outputs.metrics import evaluate
    from uav_mj.outputs.summary import summary, write_json

    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S-%f")
    bar = _progress(args, len(laws) * scenario.time_limit_s)
    records = []
    try:
        for law, params in zip(laws, param_sets):
            if bar is not None:
                bar.set_description(law.name)
            records.append(
                _fly_one(
                    scenario, law, params, args, f"{task_name}_{law.name}_{stamp}", bar, make_environment, run_episode
                )
            )
    finally:
        if bar is not None:
            bar.close()

    recording_path, status = None, 0
    if not args.no_record:
        from uav_mj.outputs.rrd import Run, save_comparison

        runs = [
            Run(r, law.name, law.as_flown(p, scenario), param_units(law), as_dict(law.Params()))
            for r, law, p in zip(records, laws, param_sets)
        ]
        try:
            recording_path = str(save_comparison(runs, args.out / f"{task_name}_compare_{stamp}.rrd", rate_hz=rate_hz))
        except (OSError, RuntimeError) as exc:  # keep the flown episodes: the summaries are still written
            print(f"error: the recording could not be written: {exc}", file=sys.stderr)
            status = 1
    written = []
    for record, law, params in zip(records, laws, param_sets):
        data = summary(
            task_name,
            law.name,
            law.as_flown(params, scenario),
            evaluate(record, near_miss_m=args.near_miss_m),
            recording_path,
            record.scenario,
            record.error,
            privileged=law.privileged,
        )
        data["compared_with"] = [other.name for other in laws if other is not law]
        written.append((data, write_json(data, args.out / f"{task_name}_{law.name}_{stamp}.json")))
    for data, _ in written:
        print(human_summary(data))
    print(comparison_line([data for data, _ in written]))
    if recording_path:
        print(f"recording: {recording_path}\n  open it with: {viewer_command()} {recording_path}")
    for _, path in written:
        print(f"summary:   {path}")
    return status


def _progress(args: argparse.Namespace, sim_seconds: float) -> Any:
    """A bar of simulated seconds on stderr (none with --no-progress or when stderr is not a terminal)."""
    if args.no_progress or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=round(sim_seconds), unit="sim s", file=sys.stderr, dynamic_ncols=True)


def _fly_one(
    scenario: Scenario,
    law: Law,
    params: Any,
    args: argparse.Namespace,
    name: str,
    bar: Any,
    make_environment: Any,
    run_episode: Any,
) -> Any:
    """One law's episode, streamed live when asked (each law its own recording in the viewer)."""
    live = None
    if args.spawn or args.connect is not None:
        from uav_mj.outputs.live import LiveStream

        live = LiveStream(
            scenario,
            spawn=args.spawn,
            connect=args.connect,
            name=name,
            timeout_s=args.live_timeout,
            warn=lambda message: print(f"warning: {message}", file=sys.stderr),
        )
    done = [0.0]

    def on_step(builder: Any) -> None:
        if live is not None:
            live(builder)
        if bar is not None:
            now = float(builder.arrays["time"][builder.rows - 1])
            if now - done[0] >= 1.0:
                bar.update(int(now - done[0]))
                done[0] += int(now - done[0])

    try:
        record = run_episode(make_environment(scenario, law.policy(params)), on_step=on_step)
    except BaseException:
        if live is not None:
            live.close(flush=False)
        raise
    if live is not None:
        live.close()
    if bar is not None:  # an episode that ended early hands its unflown time to the bar at once
        bar.update(max(0, round(scenario.time_limit_s) - int(done[0])))
    return record


def comparison_line(data: Sequence[dict]) -> str:
    """One line: each law's outcome, time and closest approach to an obstacle surface."""
    parts = []
    for d in data:
        closest = min((o["min_clearance_m"] for o in d["obstacles"]), default=math.nan)
        parts.append(
            f"{d['controller']} {d['outcome']} {d['time_s']:.1f} s, path {d['path_length_m']:.1f} m, "
            f"closest {closest:.2f} m"
        )
    return f"compared on {data[0]['task']}: " + " | ".join(parts)


@command
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    scenario, task_name = _resolve(args)
    scenario = _with_camera(overrides.apply(scenario, args), args)
    if args.roll_compensation is not None and not scenario.uav.fixed_wing:
        print(
            f"warning: --roll-compensation {args.roll_compensation} has no effect on the unicycle (its camera never "
            'rolls; [uav] model = "fixed_wing" banks)',
            file=sys.stderr,
        )
    if args.resolution is not None and not scenario.sensor.rendered:  # a warning: the run is still the one asked for
        print(
            f"warning: --resolution {args.resolution} has no effect with the geometric camera "
            "(add --sensor rendered to render images)",
            file=sys.stderr,
        )
    laws = parse_controllers(args.controller)
    param_sets = params_for(laws, args.param)
    law, params = laws[0], param_sets[0]
    rate_hz = record_rate(args.record_rate, scenario)
    if len(laws) > 1 and args.summary is not None:
        raise InputError(
            f"--summary names one file, but --controller {args.controller!r} flies {len(laws)} laws: "
            "each law's summary goes to --out as <task>_<law>_<stamp>.json"
        )
    if args.spawn or args.connect is not None:
        _check_live(args)
    check_writable_dir(args.out, "--out")
    if not (args.near_miss_m > 0 and args.near_miss_m < float("inf")):
        raise InputError(f"--near-miss-m {args.near_miss_m} is invalid: must be a finite clearance > 0 m")
    if args.summary is not None:
        if args.summary.is_dir():
            raise InputError(f"--summary {str(args.summary)!r} is a folder; give a file path")
        check_writable_dir(args.summary.parent, "--summary", args.summary)

    try:
        from uav_mj.env import make_environment
    except (ImportError, AttributeError, RuntimeError) as exc:  # MuJoCo loads the MUJOCO_GL backend on import
        raise GLUnavailableError(
            f"mujoco could not be imported with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} "
            f"({type(exc).__name__}: {exc}); set MUJOCO_GL=egl (headless), or MUJOCO_GL=disable "
            "for the geometric camera"
        ) from None
    from uav_mj.episode import run_episode
    from uav_mj.outputs.metrics import evaluate
    from uav_mj.outputs.summary import summary, write_json

    if len(laws) > 1:
        return _fly_laws(args, scenario, task_name, laws, param_sets, rate_hz)
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S-%f")
    stem = f"{task_name}_{law.name}_{stamp}"
    bar = _progress(args, scenario.time_limit_s)
    try:
        record = _fly_one(scenario, law, params, args, stem, bar, make_environment, run_episode)
    finally:
        if bar is not None:
            bar.close()

    law_params = law.as_flown(params, scenario)
    metrics = evaluate(record, near_miss_m=args.near_miss_m)
    recording_path, status = None, 0
    if not args.no_record:
        from uav_mj.outputs.rrd import save_recording

        try:
            recording_path = str(
                save_recording(
                    record,
                    args.out / f"{stem}.rrd",
                    controller=law.label,
                    params=law_params,
                    rate_hz=rate_hz,
                    units=param_units(law),
                    metrics=metrics,
                )
            )
        except (OSError, RuntimeError) as exc:  # keep the flown episode: the summary is still written
            print(f"error: the recording could not be written: {exc}", file=sys.stderr)
            status = 1
    try:
        data = summary(
            task_name,
            law.name,
            law_params,
            metrics,
            recording_path,
            record.scenario,
            record.error,
            privileged=law.privileged,
        )
        summary_path = write_json(data, args.summary or args.out / f"{stem}.json")
    except KeyboardInterrupt:  # each file is written atomically; an interrupted run leaves neither, not one of two
        if recording_path:
            Path(recording_path).unlink(missing_ok=True)
        raise
    print(human_summary(data))
    if recording_path:
        print(f"recording: {recording_path}\n  open it with: {viewer_command()} {recording_path}")
    print(f"summary:   {summary_path}")
    return status


if __name__ == "__main__":
    sys.exit(main())
