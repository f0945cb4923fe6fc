"""Quiet installs and runs: a licence setuptools takes as it is, no warnings or tracebacks a run does not need, and
no Ray session folders left behind."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_licence_is_an_spdx_expression_with_its_text() -> None:
    from packaging.licenses import canonicalize_license_expression

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    # A table ({text = ...}) is what setuptools >= 77 warns about on every build.
    assert isinstance(project["license"], str)
    assert canonicalize_license_expression(project["license"]) == "Apache-2.0"
    assert project["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert "Apache License" in text and "Version 2.0, January 2004" in text and "END OF TERMS AND CONDITIONS" in text


def _run(args: list[str], tmp_path: Path, gl: str | None) -> subprocess.CompletedProcess:
    """A command as a user on a headless machine runs it: no display, MUJOCO_GL as given (None: unset)."""
    # PYOPENGL_PLATFORM: set in os.environ by the EGL backend when an earlier test of this session rendered.
    env = {
        k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")
    }
    if gl is not None:
        env["MUJOCO_GL"] = gl
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=ROOT, env={**env, "CI": "1"}, capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize("gl", [None, "glfw"])
def test_geometric_run_prints_no_glfw_warning(gl: str | None, tmp_path: Path) -> None:
    proc = _run(["tasks.run", "--task", "single_obstacle", "--no-record", "--out", str(tmp_path)], tmp_path, gl)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr


@pytest.mark.parametrize("gl", [None, "glfw", "osmesa"])
def test_rendered_run_without_opengl_is_one_line(gl: str | None, tmp_path: Path) -> None:
    """Either the backend works here, or exactly the one error line: no GLFW warning before it, no
    `Exception ignored in GLContext.__del__` traceback after it."""
    proc = _run(
        [
            "tasks.run",
            "--scenario",
            str(_short(tmp_path)),
            "--sensor",
            "rendered",
            "--resolution",
            "16",
            "--no-record",
            "--out",
            str(tmp_path / "o"),
        ],
        tmp_path,
        gl,
    )
    if proc.returncode == 0:
        assert proc.stderr == ""
    else:
        assert proc.returncode == 2
        lines = proc.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: the rendered sensor needs OpenGL"), proc.stderr


def test_campaign_workers_print_no_glfw_warning(tmp_path: Path) -> None:
    proc = _run(
        [
            "tasks.campaign",
            "--generator",
            "head_on",
            "--set",
            "length_m=100",
            "--seeds",
            "2",
            "--laws",
            "distance",
            "--workers",
            "2",
            "--chunk",
            "1",
            "--no-progress",
            "--out",
            str(tmp_path),
        ],
        tmp_path,
        None,
    )
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr


def _short(tmp_path: Path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text("[goal]\nposition = [60.0, 0.0]\n[uav]\nspeed = 20.0\n[sim]\ntime_limit_s = 1.0\n")
    return path
