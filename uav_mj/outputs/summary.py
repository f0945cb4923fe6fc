"""The summary JSON of one episode (DESIGN §5): SI units, names carry units."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

from uav_mj.difficulty import difficulty
from uav_mj.outputs.metrics import EpisodeMetrics
from uav_mj.scenario import Scenario
from uav_mj.sensing.sensor_errors import ERROR_FIELDS


def versions() -> dict[str, str]:
    out = {}
    for package in ("mujoco", "dm-control", "rerun-sdk", "numpy"):
        try:
            out[package.replace("-", "_")] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package.replace("-", "_")] = "not installed"
    return out


def sensor_summary(scenario: Scenario) -> dict[str, Any]:
    """Which camera and estimator ran, with the defaults resolved."""
    c = scenario.sensor
    out: dict[str, Any] = {
        "mode": c.mode,
        "rate_hz": 1.0 / c.period_s(scenario.sim.control_period_s),
        "estimator": c.effective_estimator,
    }
    if c.rendered:
        out.update(resolution_px=c.resolution, faces=c.faces)
    if scenario.uav.fixed_wing:  # the camera rolls with the airframe
        out["roll_compensation"] = c.roll_compensation
    if c.effective_estimator == "least_squares":
        out["estimator_window_s"] = c.estimator_window_s
    if c.effective_estimator == "kalman":
        out.update(
            estimator_process_noise=c.estimator_process_noise, estimator_width_noise_rad=c.effective_width_noise_rad
        )
    return out


def summary(
    task: str,
    controller: str,
    params: dict[str, Any],
    metrics: EpisodeMetrics,
    recording: str | None,
    scenario: Scenario,
    error: str | None = None,
    privileged: bool = False,
) -> dict[str, Any]:
    """`privileged`: the controller read the true geometry (an upper bound, not a vision law). Values without a
    number (no closing obstacle, an infinite free path) are null: the file is strict JSON."""
    m = dataclasses.asdict(metrics)
    vehicle = m.pop("vehicle")  # the fixed wing's roll; the unicycle's summary has no vehicle block
    return _finite(
        {
            "task": task,
            "controller": controller,
            "privileged": privileged,
            "params": params,
            "outcome": m.pop("outcome"),
            "time_s": m.pop("time_s"),
            "path_length_m": m.pop("path_length_m"),
            "max_heading_deviation_deg": m.pop("max_heading_deviation_deg"),
            "safety_violated": m.pop("safety_violated"),
            "sensor": sensor_summary(scenario),
            **({"vehicle": vehicle} if vehicle is not None else {}),
            "obstacles": m.pop("obstacles"),
            "recording": recording,
            "versions": versions(),
            **m,
            "physics_error": error,
            "seed": scenario.seed,
            "disturbances": disturbances(scenario),
            "difficulty": dataclasses.asdict(difficulty(scenario)),
            "scenario": dataclasses.asdict(scenario),
        }
    )


def _finite(data: Any) -> Any:
    """NaN and infinities become None, everywhere in a JSON-able structure."""
    if isinstance(data, float) and not math.isfinite(data):
        return None
    if isinstance(data, dict):
        return {k: _finite(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [_finite(v) for v in data]
    return data


def disturbances(scenario: Scenario) -> dict[str, Any]:
    """The disturbance settings in one place (they are also inside `scenario`), so campaigns can group by them."""
    return {
        "wind": dataclasses.asdict(scenario.wind),
        "actuator": dataclasses.asdict(scenario.actuator),
        "sensor_errors": {key: getattr(scenario.sensor, key) for key in ERROR_FIELDS},
    }


def write_json(data: dict[str, Any], path: str | Path) -> Path:
    """Write atomically: a crash never leaves a half-written summary."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; give it the permissions of a normal file
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return path
