"""The seed paper's three scenarios (Lei et al., section 4; Table 2 defaults everywhere else)."""

from __future__ import annotations

from uav_mj.scenario import Goal, Obstacle, Scenario

GOAL = Goal(position=(1000.0, 0.0))

single_obstacle = Scenario(
    name="single_obstacle", goal=GOAL,
    obstacles=(Obstacle(position=(500.0, 0.5), radius=20.0),))

two_obstacles = Scenario(
    name="two_obstacles", goal=GOAL,
    obstacles=(Obstacle(position=(400.0, 20.0), radius=20.0), Obstacle(position=(600.0, -55.0), radius=10.0)))

size_error = Scenario(
    name="size_error", goal=GOAL,
    obstacles=(Obstacle(position=(500.0, 0.5), radius=20.0, estimated_radius=5.0),))

SCENARIOS = (single_obstacle, two_obstacles, size_error)

# What the paper reports: minimum centre distance per obstacle (m), by law. None: the paper gives no number.
PAPER_MIN_DISTANCE_M: dict[tuple[str, str], tuple[float, ...] | None] = {
    ("single_obstacle", "expansion_rate"): (74.1,),
    ("two_obstacles", "expansion_rate"): (76.8, 52.3),
    ("size_error", "expansion_rate"): (74.1,),   # "no impact ... the same as the one in scenario 1"
    ("single_obstacle", "angular_width"): (95.2,),
    ("two_obstacles", "angular_width"): None,    # "a conservative path around the obstacles", no number
    ("size_error", "angular_width"): (112.3,),
}
