"""The command line: bad input exits 2 with one clear line and writes nothing; a good run writes its outputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tasks.run import RECORD_RATE_HZ, main

ROOT = Path(__file__).resolve().parents[1]
SHORT = """name = "short"
[goal]
position = [200.0, 0.0]
[uav]
speed = 20.0
[[obstacles]]
position = [100.0, 3.0]
radius = 10.0
"""


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


BAD_INPUTS = [
    (["--task", "two_obstacle"], ["--task", "'two_obstacle'", "two_obstacles"]),
    (["--task", "two_obstacles", "--controller", "expansion"], ["controller", "'expansion'", "expansion_rate"]),
    (["--task", "two_obstacles", "--param", "k_x=1"], ["param.k_x", "k_e"]),
    (["--task", "two_obstacles", "--param", "k_e"], ["--param", "'k_e'", "NAME=VALUE"]),
    (["--task", "two_obstacles", "--param", "=3"], ["--param", "'=3'"]),
    (["--task", "two_obstacles", "--param", "k_e=abc"], ["param.k_e", "'abc'", "number"]),
    (["--task", "two_obstacles", "--param", "k_e=nan"], ["param.k_e", "'nan'", "finite"]),
    (["--task", "two_obstacles", "--param", "c3=0"], ["param.c3", "0.0", "> 0"]),
    (
        ["--task", "two_obstacles", "--controller", "angular_width", "--param", "c5_variant=tan"],
        ["param.c5_variant", "'tan'", "arctan"],
    ),
    (["--task", "two_obstacles", "--param", "clip_negative_rate=maybe"], ["clip_negative_rate", "'maybe'"]),
    (["--task", "two_obstacles", "--scenario", "x.toml"], ["--scenario", "--task"]),
    ([], ["--task", "--scenario"]),
    (["--task", "two_obstacles", "--bogus"], ["--bogus"]),
    (["--task", "two_obstacles", "--sensor", "lidar"], ["--sensor", "'lidar'", "rendered"]),
    (["--task", "two_obstacles", "--estimator", "median"], ["--estimator", "'median'", "kalman"]),
    (["--task", "two_obstacles", "--resolution", "255"], ["sensor.resolution", "255", "even"]),
    (["--task", "two_obstacles", "--resolution", "big"], ["--resolution", "'big'"]),
    (["--task", "two_obstacles", "--sensor-rate", "3"], ["sensor.rate_hz", "3.0", "whole number"]),
    (["--task", "two_obstacles", "--record-rate", "3"], ["--record-rate", "'3'", "'full'", "20 Hz", "10, 5, 4, 2"]),
    (["--task", "two_obstacles", "--record-rate", "40"], ["--record-rate", "'40'", "divides the control rate"]),
    (["--task", "two_obstacles", "--record-rate", "0"], ["--record-rate", "'0'", "'full'"]),
    (["--task", "two_obstacles", "--record-rate", "fast"], ["--record-rate", "'fast'", "'full'"]),
    (
        ["--task", "two_obstacles", "--controller", "distance,distance"],
        ["--controller", "'distance,distance'", "distinct", "'all'"],
    ),
    (["--task", "two_obstacles", "--controller", "distance,"], ["--controller", "'distance,'", "distinct"]),
    (
        ["--task", "two_obstacles", "--controller", "distance,expansion"],
        ["controller", "'expansion'", "expansion_rate"],
    ),
    (["--task", "two_obstacles", "--controller", "all", "--summary", "s.json"], ["--summary", "laws", "--out"]),
    (["--task", "two_obstacles", "--controller", "all", "--param", "k_x=1"], ["param.k_x", "unknown parameter"]),
    (
        ["--task", "two_obstacles", "--connect", "127.0.0.1:9876"],
        ["--connect", "'127.0.0.1:9876'", "rerun+http://HOST:PORT/proxy"],
    ),
    (["--task", "two_obstacles", "--connect", "rerun+http://127.0.0.1:9876"], ["--connect", "HOST:PORT/proxy"]),
    (["--task", "two_obstacles", "--spawn", "--live-timeout", "0"], ["--live-timeout", "0.0", "> 0"]),
    (
        ["--task", "two_obstacles", "--connect", "rerun+http://127.0.0.1:9/proxy", "--live-timeout", "nan"],
        ["--live-timeout", "nan"],
    ),
]


@pytest.mark.parametrize("args,needles", BAD_INPUTS)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(args, needles, tmp_path, capsys):
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(args + ["--out", str(out)], capsys)
    assert code == 2
    assert stdout == ""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert not out.exists()


@pytest.mark.parametrize(
    "content,needles",
    [
        ("[goal]\nposition = [1000.0, 0.0]\n[uav]\nspeed = -1.0\n", ["uav.speed", "-1.0", "> 0"]),
        ("[goal]\nposition = [1000.0, 0.0\n", ["not valid TOML"]),
        ("[uav]\nspeed = 1.0\n", ["goal", "required"]),
        (
            "[goal]\nposition = [1000.0, 0.0]\n[[obstacles]]\nposition = [500.0, 0.0]\nradius = 10.0\nradious = 3\n",
            ["obstacles[0].radious", "allowed keys"],
        ),
    ],
)
def test_bad_scenario_file_exits_2(content, needles, tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(content)
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(["--scenario", str(path), "--out", str(out)], capsys)
    assert code == 2 and stdout == ""
    assert len(stderr.strip().splitlines()) == 1
    for needle in needles:
        assert needle in stderr
    assert not out.exists()


def test_missing_scenario_file_exits_2(tmp_path, capsys):
    code, _, stderr = run_cli(["--scenario", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "does not exist" in stderr and "none.toml" in stderr


# /proc takes no new files, even from root, for whom os.access says every path is writable.
needs_proc = pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")


@needs_proc
@pytest.mark.parametrize(
    "flags, flag",
    [
        (["--out", "/proc/uav-mj-x"], "--out"),
        (["--out", "/proc/uav-mj-x/deeper"], "--out"),
        (["--summary", "/proc/uav-mj-x.json"], "--summary"),
    ],
)
def test_unwritable_output_is_refused_before_flying(flags, flag, tmp_path, capsys):
    args = ["--task", "single_obstacle", "--out", str(tmp_path / "o"), *flags]
    code, stdout, stderr = run_cli(args, capsys)
    assert code == 2 and stdout == ""  # no summary printed: nothing was flown
    assert stderr.startswith(f"error: {flag} '/proc/uav-mj-x") and "not writable" in stderr
    assert len(stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []
    assert not any(p.name.startswith(".uav-mj-probe") for p in Path("/proc").iterdir())


@needs_proc
@pytest.mark.parametrize(
    "module, extra",
    [("tasks.campaign", ["--generator", "head_on", "--seeds", "1"]), ("tasks.report", ["--no-campaign"])],
)
def test_campaign_and_report_refuse_an_unwritable_out(module, extra, capsys):
    main_of = __import__(module, fromlist=["main"]).main
    assert main_of([*extra, "--out", "/proc/uav-mj-x"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --out '/proc/uav-mj-x' is not writable") and err.count("\n") == 1, err


def test_writable_out_leaves_no_probe_and_creates_nothing_before_flying(tmp_path):
    from tasks.cli import check_writable_dir

    check_writable_dir(tmp_path / "new" / "deeper", "--out")
    assert list(tmp_path.iterdir()) == []


def test_list_shows_tasks_laws_parameters_and_units(capsys):
    code, out, _ = run_cli(["--list"], capsys)
    assert code == 0
    for needle in (
        "two_obstacles",
        "single_obstacle",
        "size_error",
        "expansion_rate",
        "angular_width",
        "distance",
        "k_e = 200.0 [s]",
        "c4 = 0.025 [1/m]",
        "b = 5.5 [1/s]",
        # the baselines of issue 14, with units; the oracle marked privileged
        "  straight ",
        "  tau_saccade ",
        "tau_c = 20.0 [s]",
        "saccade_rate = 1.0 [rad/s]",
        "  collision_cone ",
        "margin_m = 5.0 [m]",
        "  follow_gap ",
        "alpha_m = 50.0 [m]",
        "  oracle_vo ",
        "privileged: sees true ranges",
        "horizon_s = 20.0 [s]",
    ):
        assert needle in out


def test_run_writes_summary_with_the_contract_keys(tmp_path, capsys):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    summary = tmp_path / "s.json"
    code, out, _ = run_cli(
        [
            "--scenario",
            str(path),
            "--no-record",
            "--out",
            str(tmp_path / "o"),
            "--summary",
            str(summary),
            "--param",
            "k_e=150",
        ],
        capsys,
    )
    assert code == 0
    data = json.loads(summary.read_text())
    for key in (
        "task",
        "controller",
        "params",
        "outcome",
        "time_s",
        "path_length_m",
        "max_heading_deviation_deg",
        "safety_violated",
        "obstacles",
        "recording",
        "versions",
    ):
        assert key in data
    assert data["task"] == "short" and data["controller"] == "expansion_rate"
    assert data["params"]["k_e"] == 150.0 and data["recording"] is None
    assert data["outcome"] in ("reached_goal", "collision", "timeout", "physics_error")
    assert set(data["obstacles"][0]) >= {"name", "min_distance_m", "min_clearance_m"}
    assert data["obstacles"][0]["min_clearance_m"] == pytest.approx(data["obstacles"][0]["min_distance_m"] - 10.0)
    assert set(data["versions"]) >= {"mujoco", "dm_control", "rerun_sdk"}
    assert "short / expansion_rate" in out


def test_subprocess_bad_input_has_no_traceback(tmp_path):
    env = dict(os.environ, MUJOCO_GL="egl", CI="1")
    proc = subprocess.run(
        [sys.executable, "-m", "tasks.run", "--task", "nope", "--out", str(tmp_path / "o")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert "'nope'" in proc.stderr and "two_obstacles" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_rendered_run_reports_camera_and_perception(tmp_path, capsys):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    summary = tmp_path / "s.json"
    code, out, _ = run_cli(
        [
            "--scenario",
            str(path),
            "--out",
            str(tmp_path / "o"),
            "--summary",
            str(summary),
            "--sensor",
            "rendered",
            "--resolution",
            "64",
            "--sensor-rate",
            "10",
            "--estimator",
            "kalman",
        ],
        capsys,
    )
    assert code == 0
    data = json.loads(summary.read_text())
    assert data["sensor"] == {
        "mode": "rendered",
        "rate_hz": 10.0,
        "estimator": "kalman",
        "resolution_px": 64,
        "faces": 4,
        "estimator_process_noise": 1e-9,
        "estimator_width_noise_rad": 1 / 64,
    }
    p = data["obstacles"][0]["perception"]
    assert set(p) == {
        "frames",
        "width_bias_deg",
        "width_std_deg",
        "bearing_bias_deg",
        "bearing_std_deg",
        "expansion_rate_rmse_deg_s",
    }
    assert p["frames"] > 10
    pixel_deg = 90.0 / 64 * 2  # widths within a (centre) pixel or two at 64 px per face
    assert abs(p["width_bias_deg"]) < pixel_deg and p["width_std_deg"] < pixel_deg
    assert abs(p["bearing_bias_deg"]) < pixel_deg / 2 and p["bearing_std_deg"] < pixel_deg / 2
    assert "camera: rendered 64 px x 4 faces at 10 Hz, estimator kalman" in out
    assert data["recording"] and Path(data["recording"]).exists()


def test_geometric_run_reports_exact_perception(tmp_path, capsys):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    summary = tmp_path / "s.json"
    assert (
        run_cli(["--scenario", str(path), "--no-record", "--out", str(tmp_path), "--summary", str(summary)], capsys)[0]
        == 0
    )
    data = json.loads(summary.read_text())
    assert data["sensor"] == {"mode": "geometric", "rate_hz": 20.0, "estimator": "finite_difference"}
    p = data["obstacles"][0]["perception"]
    assert p["width_bias_deg"] == 0.0 and p["width_std_deg"] == 0.0 and p["bearing_bias_deg"] == 0.0


def _short(tmp_path: Path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


def test_controller_all_writes_one_recording_and_a_summary_per_law(tmp_path, capsys):
    from test_recording import _column, _read, _scalars

    out = tmp_path / "o"
    code, stdout, _ = run_cli(
        [
            "--scenario",
            str(_short(tmp_path)),
            "--controller",
            "all",
            "--out",
            str(out),
            "--param",
            "k_e=150",
            "--param",
            "c4=0.03",
        ],
        capsys,
    )
    assert code == 0
    (rrd,) = out.glob("*.rrd")
    assert rrd.name.startswith("short_compare_")
    from controllers.registry import LAWS

    laws = sorted(LAWS)  # "all" is every registered law: the paper's three and the baselines
    summaries = {json.loads(p.read_text())["controller"]: json.loads(p.read_text()) for p in out.glob("*.json")}
    assert sorted(summaries) == sorted(laws)
    for law, data in summaries.items():
        assert data["recording"] == str(rrd) and sorted(data["compared_with"]) == sorted(set(laws) - {law})
    # A --param goes to the laws that have it.
    assert summaries["expansion_rate"]["params"]["k_e"] == 150.0 and "k_e" not in summaries["distance"]["params"]
    assert summaries["distance"]["params"]["c4"] == 0.03
    # One line compares them, with each law's outcome and closest approach.
    (line,) = [x for x in stdout.splitlines() if x.startswith("compared on short: ")]
    for law in laws:
        d = summaries[law]
        closest = min(o["min_clearance_m"] for o in d["obstacles"])
        assert f"{law} {d['outcome']} {d['time_s']:.1f} s" in line and f"closest {closest:.2f} m" in line
    # The recording: a named path per law on one map, every law's series overlaid under its name.
    data = _read(rrd)
    for law in laws:
        assert f"/world/{law}/path" in data and f"/world/{law}/uav" in data
        assert _column(data[f"/{law}/state/heading"], "SeriesLines:names").flatten().to_pylist() == [law]
        t, _ = _scalars(data, f"{law}/state/heading")
        assert t[-1] == pytest.approx(summaries[law]["time_s"], abs=0.06)
    assert sorted(_column(data["/world/laws"], "Points2D:labels").flatten().to_pylist()) == sorted(laws)


def test_comma_list_flies_the_given_laws_and_record_rate_full_keeps_every_row(tmp_path, capsys):
    from test_recording import _read, _scalars

    out = tmp_path / "o"
    assert (
        run_cli(
            [
                "--scenario",
                str(_short(tmp_path)),
                "--controller",
                "distance, expansion_rate",
                "--record-rate",
                "full",
                "--out",
                str(out),
            ],
            capsys,
        )[0]
        == 0
    )
    assert sorted(json.loads(p.read_text())["controller"] for p in out.glob("*.json")) == ["distance", "expansion_rate"]
    (rrd,) = out.glob("*.rrd")
    data = _read(rrd)
    steps = round(json.loads(next(out.glob("*_distance_*.json")).read_text())["time_s"] / 0.05) + 1
    assert len(_scalars(data, "distance/state/heading")[0]) == steps
    assert not any(e.startswith("/angular_width") for e in data)


def test_record_rate_sets_the_rate_of_the_recording(tmp_path, capsys):
    from test_recording import _read, _scalars

    rows = {}
    for rate in ("full", "1"):
        out = tmp_path / rate
        assert run_cli(["--scenario", str(_short(tmp_path)), "--record-rate", rate, "--out", str(out)], capsys)[0] == 0
        t, _ = _scalars(_read(next(out.glob("*.rrd"))), "state/heading")
        rows[rate] = t
    np.testing.assert_allclose(np.diff(rows["full"]), 0.05, atol=1e-9)
    assert set(np.round(np.arange(0.0, rows["full"][-1], 1.0), 6)) <= set(np.round(rows["1"], 6))
    assert len(rows["1"]) < len(rows["full"]) / 5


def test_the_cli_default_rate_is_the_recordings():
    from uav_mj.outputs import rrd as recording

    assert RECORD_RATE_HZ == recording.RECORD_RATE_HZ


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--out", "{f}"], "--out '{f}' is a file, not a folder"),
        (["--out", "{f}/sub"], "--out '{f}/sub' cannot be made: '{f}' is a file"),
        (["--summary", "{f}/s.json"], "--summary '{f}/s.json' cannot be made"),
    ],
)
def test_output_under_a_file_is_refused(flags, needle, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    flags = [x.format(f=blocker) for x in flags]
    code, stdout, stderr = run_cli(["--task", "two_obstacles", "--out", str(tmp_path / "o"), *flags], capsys)
    assert code == 2 and stdout == "" and needle.format(f=blocker) in stderr


def test_resolution_with_the_geometric_camera_warns_in_one_line(tmp_path, capsys):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    code, _, stderr = run_cli(
        ["--scenario", str(path), "--resolution", "128", "--no-record", "--out", str(tmp_path / "o")], capsys
    )
    assert code == 0
    assert stderr.splitlines() == [
        "warning: --resolution 128 has no effect with the geometric camera (add --sensor rendered to render images)"
    ]
    summary = json.loads(next((tmp_path / "o").glob("*.json")).read_text())
    assert summary["sensor"]["mode"] == "geometric" and "resolution_px" not in summary["sensor"]


# ------------------------------------------------------------------------------------------- live streaming


def _fly(args: list[str], tmp_path: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    """The command line as a user runs it; the timeout is only a backstop against a hang."""
    env = {**os.environ, "MUJOCO_GL": "egl", "CI": "1", **(env or {})}
    return subprocess.run(
        [sys.executable, "-m", "tasks.run", "--task", "single_obstacle", "--out", str(tmp_path / "o"), *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _one_warning_and_both_files(proc: subprocess.CompletedProcess, tmp_path: Path, needle: str) -> None:
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: live view") and needle in lines[0], proc.stderr
    assert sorted(p.suffix for p in (tmp_path / "o").iterdir()) == [".json", ".rrd"]
    assert "summary:" in proc.stdout


def test_connect_to_no_viewer_flies_and_writes_both_files(tmp_path):
    """The issue's acceptance run, on a port where nothing listens: it used to hang in the final flush."""
    port = _free_port()
    proc = _fly(["--connect", f"rerun+http://127.0.0.1:{port}/proxy"], tmp_path)
    _one_warning_and_both_files(proc, tmp_path, f"no viewer answers at rerun+http://127.0.0.1:{port}/proxy")


def test_spawn_without_a_display_flies_and_writes_both_files(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")}
    proc = subprocess.run(
        [sys.executable, "-m", "tasks.run", "--task", "single_obstacle", "--spawn", "--out", str(tmp_path / "o")],
        cwd=ROOT,
        env={**env, "MUJOCO_GL": "egl", "CI": "1"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    _one_warning_and_both_files(proc, tmp_path, "live view off")


@pytest.mark.skipif(not hasattr(__import__("signal"), "SIGSTOP"), reason="needs SIGSTOP")
def test_connect_to_a_stopped_viewer_flies_and_writes_both_files(tmp_path):
    """The socket answers but nothing reads it (a hung viewer): the end of the stream gives up after its timeout."""
    import signal

    from test_recording import RERUN_EXE, start_receiver, wait_listening

    if RERUN_EXE is None:
        pytest.skip("the rerun executable is not installed")
    port = _free_port()
    receiver = start_receiver(port, tmp_path / "received.rrd")
    try:
        wait_listening(receiver, port)
        receiver.send_signal(signal.SIGSTOP)
        proc = _fly(["--connect", f"rerun+http://127.0.0.1:{port}/proxy", "--live-timeout", "1"], tmp_path)
    finally:
        receiver.kill()
        receiver.wait()
    _one_warning_and_both_files(proc, tmp_path, "the viewer did not")


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


@pytest.mark.parametrize(
    "where", ["uav_mj.episode.run_episode", "uav_mj.outputs.rrd._send_episode", "uav_mj.outputs.summary.write_json"]
)
def test_ctrl_c_at_any_stage_leaves_no_output(where, tmp_path, capsys, monkeypatch):
    """Ctrl-C while flying, while saving the recording, or while writing the summary: one line, exit 130, and
    neither file (not a finished .rrd without its summary, nor a temporary file)."""
    module, name = where.rsplit(".", 1)
    monkeypatch.setattr(__import__(module, fromlist=[name]), name, _interrupt)
    try:
        code, stdout, stderr = run_cli(["--task", "single_obstacle", "--out", str(tmp_path / "o")], capsys)
    except KeyboardInterrupt:  # let through, it would stop the whole test session
        pytest.fail("Ctrl-C escaped the command (a traceback for the user)")
    assert code == 130 and stderr == "interrupted\n" and stdout == ""
    assert not (tmp_path / "o").exists() or list((tmp_path / "o").iterdir()) == []
