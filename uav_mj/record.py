"""The episode record: every control step's state, sensor truth and estimate, and command, as numpy arrays.

Row k is the state at time t_k together with the command computed from the observation at t_k (applied over
[t_k, t_k+1]); the last row's command is NaN (no step followed). Metrics and recordings read only this.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_mj.geometry import positions_at
from uav_mj.scenario import Scenario

_PER_STEP = ("time", "heading", "turn_rate", "commanded", "applied", "achieved", "damping_term", "goal_term",
             "wind_east", "wind_north", "sensed")
_PER_OBSTACLE = ("visible", "bearing", "width", "width_rate", "obstacle_terms",
                 "true_distance", "true_bearing", "true_width", "true_width_rate")


@dataclass(frozen=True)
class EpisodeRecord:
    scenario: Scenario
    outcome: str
    error: str | None            # the physics error message when outcome is physics_error
    time: np.ndarray             # (T,) s
    xy: np.ndarray               # (T, 2) m
    heading: np.ndarray          # (T,) rad (wrapped)
    turn_rate: np.ndarray        # (T,) rad/s
    commanded: np.ndarray        # (T,) rad/s^2
    applied: np.ndarray          # (T,) rad/s^2, after the actuator limit
    achieved: np.ndarray         # (T,) rad/s^2, mean psi_ddot flown over the step (after lag, delay, turn limit)
    damping_term: np.ndarray     # (T,) rad/s^2 (NaN when the agent is not a potential-field law)
    goal_term: np.ndarray        # (T,) rad/s^2
    obstacle_terms: np.ndarray   # (T, N) rad/s^2
    visible: np.ndarray          # (T, N) bool
    bearing: np.ndarray          # (T, N) rad, measured
    width: np.ndarray            # (T, N) rad, measured
    width_rate: np.ndarray       # (T, N) rad/s, estimated
    true_distance: np.ndarray    # (T, N) m
    true_bearing: np.ndarray     # (T, N) rad
    true_width: np.ndarray       # (T, N) rad
    true_width_rate: np.ndarray  # (T, N) rad/s
    wind_east: np.ndarray        # (T,) m/s, world-frame wind applied over the step from row k on
    wind_north: np.ndarray       # (T,) m/s
    sensed: np.ndarray           # (T,) bool: a new camera frame was taken at this row (else the last one is held)
    camera_time: np.ndarray      # (K,) s: times of the rendered camera's panoramas (empty for the geometric camera)
    camera: np.ndarray           # (K, H, W) uint8 segmentation panoramas: 0 background, obstacle i -> i + 1

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.scenario.obstacles)

    @property
    def obstacle_xy(self) -> np.ndarray:
        """(T, N, 2) m: every obstacle's centre at every row's time (the task's formula, so the same numbers)."""
        obstacles = self.scenario.obstacles
        start = np.array([o.position for o in obstacles], dtype=float).reshape(-1, 2)
        velocity = np.array([o.velocity for o in obstacles], dtype=float).reshape(-1, 2)
        return positions_at(start, velocity, self.time)


class RecordBuilder:
    """Preallocated arrays filled one row per control step by the episode loop."""

    def __init__(self, scenario: Scenario, capacity: int) -> None:
        n = len(scenario.obstacles)
        self.scenario = scenario
        self._n = n
        self.rows = 0
        self.arrays: dict[str, np.ndarray] = {k: np.full(capacity, np.nan) for k in _PER_STEP}
        self.arrays.update({k: np.full((capacity, n), np.nan) for k in _PER_OBSTACLE})
        self.arrays["xy"] = np.full((capacity, 2), np.nan)
        self._camera_time: list[float] = []
        self._camera: list[np.ndarray] = []

    def add_state(self, task, physics) -> None:
        k, a, r = self.rows, self.arrays, task.reading
        a["time"][k] = physics.data.time
        a["xy"][k] = task.position
        a["heading"][k] = task.observation.heading
        a["turn_rate"][k] = task.observation.turn_rate
        a["visible"][k] = r.visible
        a["bearing"][k] = r.bearing
        a["width"][k] = r.width
        a["width_rate"][k] = task.width_rate
        a["true_distance"][k] = r.true_distance
        a["true_bearing"][k] = r.true_bearing
        a["true_width"][k] = r.true_width
        a["true_width_rate"][k] = r.true_width_rate
        a["sensed"][k] = task.sensed
        if task.camera.panorama is not None:
            self._camera_time.append(float(physics.data.time))
            self._camera.append(task.camera.panorama)
        self.rows += 1

    def add_command(self, task) -> None:
        """The command applied from the latest state row on."""
        k, a = self.rows - 1, self.arrays
        a["commanded"][k] = task.commanded
        a["applied"][k] = task.applied
        a["achieved"][k] = task.achieved
        a["wind_east"][k], a["wind_north"][k] = task.wind_velocity
        if task.terms is not None:
            a["damping_term"][k] = task.terms.damping
            a["goal_term"][k] = task.terms.goal
            a["obstacle_terms"][k] = task.terms.obstacles[..., : self._n]

    def finish(self, outcome: str, error: str | None = None) -> EpisodeRecord:
        cut = {k: v[: self.rows].copy() for k, v in self.arrays.items()}
        cut["visible"] = cut["visible"] > 0.5
        cut["sensed"] = cut["sensed"] > 0.5
        camera = np.stack(self._camera) if self._camera else np.zeros((0, 0, 0), dtype=np.uint8)
        return EpisodeRecord(scenario=self.scenario, outcome=outcome, error=error,
                             camera_time=np.array(self._camera_time), camera=camera, **cut)
