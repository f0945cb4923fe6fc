"""Campaign episodes: configuration dicts in, results-table rows out. Every backend calls only `run_configs`.

`run_configs` takes a list, a chunk of the campaign: the batched engine (uav_mj.batch, the default) flies the whole
chunk in lockstep; the episode engine (run_episode per configuration, the reference) flies them one by one. The
records, and so the rows, are bit-identical.
"""

from __future__ import annotations

import math
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import numpy as np

from controllers.registry import get_law, param_units
from tasks.campaign.spec import build_scenario
from uav_mj.batch import iter_batch
from uav_mj.difficulty import Difficulty, difficulty
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.outputs.metrics import evaluate
from uav_mj.outputs.record import EpisodeRecord
from uav_mj.params import from_mapping
from uav_mj.task import COLLISION, PHYSICS_ERROR, REACHED_GOAL, TIMEOUT

RECORD_MODES = ("none", "failures", "all")

METRIC_COLUMNS = (
    "outcome",
    "success",
    "collision",
    "timeout",
    "physics_error",
    "safety_violated",
    "time_s",
    "time_to_goal_s",
    "path_length_m",
    "straight_line_m",
    "path_excess_m",
    "path_excess_ratio",
    "max_heading_deviation_deg",
    "heading_effort_rad2_s3",
    "n_obstacles",
    "min_distance_m",
    "min_clearance_m",
    # safety in time and effort (docs/metrics.md)
    "min_ttc_s",
    "min_tau_s",
    "near_misses",
    "near_miss_time_s",
    "mean_curvature_per_m",
    "max_curvature_per_m",
    "jerk_effort_rad2_s5",
    "time_at_limit_s",
    "law_time_per_decision_s",
    "privileged",
    # scene difficulty (docs/difficulty.md)
    *(f"scene.{f.name}" for f in fields(Difficulty)),
    "recording",
)
# The fixed wing's roll (uav_mj.outputs.metrics.VehicleMetrics): columns of a table only when some level flies a fixed
# wing,
# empty in its unicycle rows (tasks/campaign/results.py `columns`).
VEHICLE_COLUMNS = tuple(
    f"vehicle.{name}"
    for name in (
        "peak_bank_deg",
        "peak_bank_command_deg",
        "peak_roll_rate_deg_s",
        "peak_turn_rate_deg_s",
        "time_at_bank_limit_s",
        "bank_tracking_rms_deg",
    )
)
# Measured wall time: differs between runs and engines, so tables are compared without it.
NONDETERMINISTIC_COLUMNS = ("law_time_per_decision_s",)


def _law_params(config: dict[str, Any]) -> Any:
    law = get_law(config["law"])
    return law, from_mapping(law.Params, {k: v for k, v in config["law_params"].items() if v is not None}, "law_params")


def fly(config: dict[str, Any]) -> EpisodeRecord:
    law, params = _law_params(config)
    return run_episode(make_environment(build_scenario(config), law.policy(params)))


def metrics_row(record: EpisodeRecord) -> dict[str, Any]:
    m = evaluate(record)
    s = record.scenario
    clearance = [o.min_clearance_m for o in m.obstacles]
    distance = [o.min_distance_m for o in m.obstacles]
    straight = s.straight_line_m - s.goal.radius  # the shortest path that reaches the goal circle
    return {
        "outcome": m.outcome,
        "success": m.outcome == REACHED_GOAL,
        "collision": m.outcome == COLLISION,
        "timeout": m.outcome == TIMEOUT,
        "physics_error": m.outcome == PHYSICS_ERROR,
        "safety_violated": m.safety_violated,
        "time_s": m.time_s,
        "time_to_goal_s": m.time_s if m.outcome == REACHED_GOAL else math.nan,
        "path_length_m": m.path_length_m,
        "straight_line_m": straight,
        "path_excess_m": m.path_length_m - straight if m.outcome == REACHED_GOAL else math.nan,
        "path_excess_ratio": m.path_length_m / straight - 1.0 if m.outcome == REACHED_GOAL else math.nan,
        "max_heading_deviation_deg": m.max_heading_deviation_deg,
        "heading_effort_rad2_s3": m.heading_effort_rad2_s3,
        "n_obstacles": len(s.obstacles),
        "min_distance_m": float(np.min(distance)) if distance else math.nan,
        "min_clearance_m": float(np.min(clearance)) if clearance else math.nan,
        **{
            k: math.nan if v is None else v
            for k, v in (
                ("min_ttc_s", m.min_ttc_s),
                ("min_tau_s", m.min_tau_s),
                ("near_misses", m.near_misses),
                ("near_miss_time_s", m.near_miss_time_s),
                ("mean_curvature_per_m", m.mean_curvature_per_m),
                ("max_curvature_per_m", m.max_curvature_per_m),
                ("jerk_effort_rad2_s5", m.jerk_effort_rad2_s5),
                ("time_at_limit_s", m.time_at_limit_s),
                ("law_time_per_decision_s", m.law_time_per_decision_s),
            )
        },
        **{f"scene.{k}": v for k, v in asdict(difficulty(s)).items()},
        **({} if m.vehicle is None else {c: getattr(m.vehicle, c.removeprefix("vehicle.")) for c in VEHICLE_COLUMNS}),
    }


ENGINES = ("batch", "episode")
DEFAULT_ENGINE = "batch"


def _row(config: dict[str, Any], episode: EpisodeRecord, record: str, record_dir: str | None) -> dict[str, Any]:
    row = metrics_row(episode)
    law = get_law(config["law"])
    row["privileged"] = law.privileged
    row["recording"] = ""
    if record == "all" or (record == "failures" and not row["success"]):
        from uav_mj.outputs.rrd import save_recording

        path = Path(record_dir or "logs") / f"{config['generator']}_{config['law']}_{config['id']}.rrd"
        row["recording"] = str(
            save_recording(episode, path, controller=law.label, params=config["law_params"], units=param_units(law))
        )
    return {"config": config, "metrics": row}


def run_configs(
    configs: list[dict[str, Any]], record: str = "none", record_dir: str | None = None, engine: str = DEFAULT_ENGINE
) -> list[dict[str, Any]]:
    """Results of `configs`, in order. engine "batch": `uav_mj.batch.run_batch` over the whole list in lockstep;
    "episode": one `run_episode` each (the reference path). Both give bit-identical records."""
    if engine == "batch":
        # Each episode's row as it ends: only the episodes in flight hold a record.
        rows: list[dict[str, Any] | None] = [None] * len(configs)
        for i, episode in iter_batch([build_scenario(c) for c in configs], [_law_params(c) for c in configs]):
            rows[i] = _row(configs[i], episode, record, record_dir)
        return rows  # type: ignore[return-value]
    return [_row(c, fly(c), record, record_dir) for c in configs]
