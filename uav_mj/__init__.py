"""uav-mj: a MuJoCo evaluation harness for vision-based UAV collision avoidance.

The public API (README, "Python"):

    import uav_mj
    flight = uav_mj.fly("two_obstacles", "expansion_rate", rrd="logs/two.rrd")

- `fly(scenario_or_task, law, **params)`: one episode, evaluated; returns a `Flight` (record, metrics, summary,
  recording path);
- `load_scenario`, `Scenario`: scenario files and the value type;
- `make_environment`, `run_episode`: the dm_control environment and its episode loop (the reference engine);
- `run_batch`, `iter_batch`: many episodes in lockstep on `mujoco.batch` (the campaign engine);
- `evaluate`: an episode record's metrics.
Names load on first use, so `import uav_mj` imports neither MuJoCo nor the laws.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_EXPORTS = {
    "fly": "uav_mj.api",
    "Flight": "uav_mj.api",
    "load_scenario": "uav_mj.scenario",
    "Scenario": "uav_mj.scenario",
    "make_environment": "uav_mj.env",
    "run_episode": "uav_mj.episode",
    "run_batch": "uav_mj.batch",
    "iter_batch": "uav_mj.batch",
    "evaluate": "uav_mj.outputs.metrics",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'uav_mj' has no attribute {name!r}")
    value = getattr(import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
