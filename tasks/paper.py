"""The seed paper's three scenarios (Lei et al., section 4; Table 2 defaults everywhere else).

Two sets: the set-up *as stated* in the text, and the set-up *as flown* — our reconstruction of what produced the
paper's reported numbers (docs/paper.md): scenarios 1 and 3 with the obstacle at (400, 20) (scenario 2's
first obstacle alone), and the angular-width law with eq. (8) as printed (2 arctan) and r_min = 10 m, the smallest
obstacle of Table 2 (5 m in scenario 3, the size prior). With it every reported number comes out within 0.1 m.
"""

from __future__ import annotations

from uav_mj.scenario import Goal, Obstacle, Scenario

GOAL = Goal(position=(1000.0, 0.0))

single_obstacle = Scenario(name="single_obstacle", goal=GOAL, obstacles=(Obstacle(position=(500.0, 0.5), radius=20.0),))

two_obstacles = Scenario(
    name="two_obstacles",
    goal=GOAL,
    obstacles=(Obstacle(position=(400.0, 20.0), radius=20.0), Obstacle(position=(600.0, -55.0), radius=10.0)),
)

size_error = Scenario(
    name="size_error", goal=GOAL, obstacles=(Obstacle(position=(500.0, 0.5), radius=20.0, estimated_radius=5.0),)
)

SCENARIOS = (single_obstacle, two_obstacles, size_error)

single_obstacle_as_flown = Scenario(
    name="single_obstacle_as_flown", goal=GOAL, obstacles=(Obstacle(position=(400.0, 20.0), radius=20.0),)
)

size_error_as_flown = Scenario(
    name="size_error_as_flown",
    goal=GOAL,
    obstacles=(Obstacle(position=(400.0, 20.0), radius=20.0, estimated_radius=5.0),),
)

AS_FLOWN = (single_obstacle_as_flown, two_obstacles, size_error_as_flown)

# Law parameter overrides of the reconstruction, per scenario (as `--param` strings).
AS_FLOWN_PARAMS: dict[tuple[str, str], tuple[str, ...]] = {
    ("single_obstacle_as_flown", "angular_width"): ("c5_variant=arctan", "min_radius=10"),
    ("two_obstacles", "angular_width"): ("c5_variant=arctan", "min_radius=10"),
    ("size_error_as_flown", "angular_width"): ("c5_variant=arctan", "min_radius=5"),
}

# What the paper reports: minimum centre distance per obstacle (m), by paper scenario number and law.
# None: the paper gives no number.
PAPER_MIN_DISTANCE_M: dict[tuple[int, str], tuple[float, ...] | None] = {
    (1, "expansion_rate"): (74.1,),
    (2, "expansion_rate"): (76.8, 52.3),
    (3, "expansion_rate"): (74.1,),  # "no impact ... the same as the one in scenario 1"
    (1, "angular_width"): (95.2,),
    (2, "angular_width"): None,  # "a conservative path around the obstacles", no number
    (3, "angular_width"): (112.3,),
}
PAPER_MAX_HEADING_DEG = {(1, "expansion_rate"): 15.0}  # "The maximum heading is about 15 degree"


# Which of the paper's scenarios (1, 2, 3) each task stands for.
PAPER_SCENARIO = {
    "single_obstacle": 1,
    "two_obstacles": 2,
    "size_error": 3,
    "single_obstacle_as_flown": 1,
    "size_error_as_flown": 3,
}
