"""The public API: `uav_mj.fly` as the README shows it, against the CLI's own summary."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import uav_mj
from uav_mj.errors import ValidationError

ROOT = Path(__file__).resolve().parents[1]


def test_fly_gives_the_summary_the_cli_writes(tmp_path):
    flight = uav_mj.fly("two_obstacles", "angular_width", rrd=tmp_path / "two.rrd")
    out = tmp_path / "cli.json"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "tasks.run",
            "--task",
            "two_obstacles",
            "--controller",
            "angular_width",
            "--no-record",
            "--no-progress",
            "--summary",
            str(out),
            "--out",
            str(tmp_path),
        ],
        cwd=ROOT,
        check=True,
        capture_output=True,
    )
    cli = json.loads(out.read_text())
    mine = json.loads(json.dumps(flight.summary))
    for key in ("recording", "versions", "law_time_per_decision_s"):  # paths, and a measured wall time
        mine.pop(key, None), cli.pop(key, None)
    assert mine == cli
    assert flight.summary["params"]["min_radius"] == 10.0  # the r_min used, not null
    assert flight.recording == tmp_path / "two.rrd" and flight.recording.stat().st_size > 0
    assert flight.metrics.min_clearance_m == min(o["min_clearance_m"] for o in cli["obstacles"])
    assert flight.record.xy.shape[1] == 2


def test_fly_takes_a_scenario_or_a_file_and_checks_parameters(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(
        "[goal]\nposition = [60.0, 0.0]\nradius = 5.0\n[uav]\nspeed = 3.0\n"
        "[[obstacles]]\nposition = [30.0, 2.0]\nradius = 5.0\n",
        encoding="utf-8",
    )
    by_file = uav_mj.fly(path, "distance", c4=0.05)
    by_value = uav_mj.fly(uav_mj.load_scenario(path), "distance", c4=0.05)
    assert by_file.summary["outcome"] == by_value.summary["outcome"]
    assert by_file.record.xy.tobytes() == by_value.record.xy.tobytes()
    assert by_file.summary["params"]["c4"] == 0.05
    with pytest.raises(ValidationError, match="param.k_x"):
        uav_mj.fly(path, "distance", k_x=1.0)
    with pytest.raises(ValidationError, match="no_such_task"):
        uav_mj.fly("no_such_task")


def test_the_readme_python_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## From Python") :]
    code = section[section.index("```python\n") + 10 : section.index("```", section.index("```python\n") + 10)]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "logs").mkdir()
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    assert scope["flight"].summary["params"]["k_e"] == 150.0
    assert (tmp_path / "logs" / "two.rrd").stat().st_size > 0
