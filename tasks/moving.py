"""Moving-obstacle gallery: the paper's course (Table 2 defaults) with a cylinder at constant velocity.

Each cylinder is timed to meet the UAV: it reaches the start-goal line where and when the UAV, flying straight at
0.9 m/s, would, so without avoidance the encounter is a collision. The paper's laws were designed for standing
obstacles; a crossing cylinder shows what each law's cue (distance, angular width, expansion rate) makes of motion.
"""

from __future__ import annotations

from dataclasses import replace

from tasks.paper import single_obstacle
from uav_mj.scenario import Obstacle

SPEED = single_obstacle.uav.speed  # 0.9 m/s


def _meeting(name: str, at: tuple[float, float], velocity: tuple[float, float], radius: float = 20.0):
    """The paper's course with one cylinder whose axis passes `at` when the UAV, flying straight, reaches x = at[0]
    (t = at[0] / SPEED). `at` is off the line by the paper's 0.5 m, so that a law meets no exact symmetry."""
    t = at[0] / SPEED
    start = (at[0] - velocity[0] * t, at[1] - velocity[1] * t)
    return replace(
        single_obstacle,
        name=name,
        obstacles=(Obstacle(position=start, radius=radius, velocity=velocity, name="mover"),),
    )


crossing_cylinder = _meeting("crossing_cylinder", (500.0, 0.5), (0.0, 0.3))  # from the south, square crossing
oncoming_cylinder = _meeting("oncoming_cylinder", (500.0, 0.5), (-0.3, 0.0))  # head-on, closing at 1.2 m/s

GALLERY = (crossing_cylinder, oncoming_cylinder)

DESCRIPTIONS = {
    "crossing_cylinder": "paper course; an r = 20 m cylinder crossing from the south at 0.3 m/s, timed to meet the UAV",
    "oncoming_cylinder": "paper course; an r = 20 m cylinder coming head-on at 0.3 m/s (closing speed 1.2 m/s)",
}
