"""The public API in one call: `fly` a scenario or a named task under a law, get its record and summary.

    import uav_mj
    flight = uav_mj.fly("two_obstacles", "expansion_rate", k_e=150.0, rrd="logs/two.rrd")
    flight.summary["outcome"], flight.metrics.min_clearance_m, flight.record.xy

This module is the one place in `uav_mj` that reaches up to `controllers` (the law registry) and `tasks` (the
named tasks): it is the facade over the three layers, imported lazily so that `import uav_mj` stays light and the
core never depends on them (tests/test_imports.py).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

from uav_mj.outputs.metrics import NEAR_MISS_M, EpisodeMetrics
from uav_mj.outputs.record import EpisodeRecord
from uav_mj.scenario import Scenario


class Flight(NamedTuple):
    record: EpisodeRecord
    metrics: EpisodeMetrics
    summary: dict[str, Any]  # the summary JSON's content (docs/outputs.md)
    recording: Path | None  # the .rrd written, if `rrd` was given


def resolve_scenario(scenario: Scenario | str | Path) -> tuple[Scenario, str]:
    """A Scenario, a task name (`python -m tasks.run --list`) or a scenario TOML file; with the name outputs use."""
    from tasks.registry import ALL_TASKS, get_task
    from uav_mj.scenario import load_scenario

    if isinstance(scenario, Scenario):
        return scenario, scenario.name
    if isinstance(scenario, str) and scenario in ALL_TASKS:
        return get_task(scenario), scenario
    path = Path(scenario)
    if path.suffix == ".toml" or path.exists():
        s = load_scenario(path)
        return s, s.name
    return get_task(str(scenario)), str(scenario)  # raises the unknown-task error, with the valid names


def fly(
    scenario: Scenario | str | Path,
    law: Any = "expansion_rate",
    *,
    rrd: str | Path | None = None,
    near_miss_m: float = NEAR_MISS_M,
    **params: Any,
) -> Flight:
    """Fly one episode on the reference engine (the dm_control Task) and evaluate it.

    `law`: a registered law's name (`controllers.registry.LAWS`) or a `Law`; `params` override its parameters
    (`k_e=150.0`) and are checked like `--param`. `rrd`: write the Rerun recording there.
    """
    from controllers.registry import get_law
    from uav_mj.env import make_environment
    from uav_mj.episode import run_episode
    from uav_mj.outputs.metrics import evaluate
    from uav_mj.outputs.summary import summary
    from uav_mj.params import from_mapping

    s, name = resolve_scenario(scenario)
    law = get_law(law) if isinstance(law, str) else law
    p = from_mapping(law.Params, params, "param")
    record = run_episode(make_environment(s, law.policy(p)))
    metrics = evaluate(record, near_miss_m=near_miss_m)
    path = None
    if rrd is not None:
        from uav_mj.outputs.rrd import save_recording

        path = save_recording(record, rrd, controller=law.label, params=law.as_flown(p, s))
    data = summary(
        name,
        law.name,
        law.as_flown(p, s),
        metrics,
        None if path is None else str(path),
        s,
        record.error,
        privileged=law.privileged,
    )
    return Flight(record, metrics, data, path)
