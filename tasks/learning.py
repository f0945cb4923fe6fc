"""Short tasks for learning: the paper's two-obstacle scene on a course an RL agent can finish in ~500 steps.

The paper's course is 1000 m at 0.9 m/s with a 0.05 s control period: ~22 000 control steps to the goal and a
66 667-step time limit, far too long for an agent to see episodes end. These variants shorten it three ways, all
stated here: a 300 m course at 3 m/s (the generators' convention, tasks/generators.py), a 0.2 s control period
(physics still at 0.01 s: 20 substeps), and a time limit of twice the straight-line time (200 s = 1000 steps). The
obstacles keep the paper's sizes (r = 20 m and 10 m, UAV radius 5 m, safety radius 15 m), placed at 2/5 and 2/3 of
the course, both near the line. The three laws reach the goal in 510-610 steps (tests/test_gym_env.py); the laws'
gains were tuned at 0.9 m/s and the expansion-rate term grows with speed, so they fly more conservatively here.
"""

from __future__ import annotations

from uav_mj.scenario import Goal, Obstacle, Scenario, SensorSpec, Sim, Uav, Wind

COURSE_M, SPEED, PERIOD_S = 300.0, 3.0, 0.2

two_obstacles_short = Scenario(
    name="two_obstacles_short",
    goal=Goal(position=(COURSE_M, 0.0), radius=5.0),
    uav=Uav(speed=SPEED),
    obstacles=(Obstacle(position=(120.0, 6.0), radius=20.0), Obstacle(position=(200.0, -20.0), radius=10.0)),
    sim=Sim(control_period_s=PERIOD_S, time_limit_s=2.0 * COURSE_M / SPEED),
)

# Every random source on, so that each reset is a new realisation: Dryden turbulence (sigma 10 % of the airspeed,
# as two_obstacles_turbulent's 0.1 m/s at 0.9 m/s), bearing and width noise, dropout.
two_obstacles_short_disturbed = Scenario(
    name="two_obstacles_short_disturbed",
    goal=two_obstacles_short.goal,
    uav=two_obstacles_short.uav,
    obstacles=two_obstacles_short.obstacles,
    sim=two_obstacles_short.sim,
    wind=Wind(turbulence="custom", sigma_mps=(0.3, 0.3), length_m=(100.0, 100.0)),
    sensor=SensorSpec(bearing_noise_deg=0.5, width_noise_deg=0.1, dropout_prob=0.05),
)

LEARNING = (two_obstacles_short, two_obstacles_short_disturbed)

DESCRIPTIONS = {
    "two_obstacles_short": "learning: 300 m course at 3 m/s, 0.2 s control, r = 20 m and 10 m cylinders, 1000 steps",
    "two_obstacles_short_disturbed": "learning: two_obstacles_short with turbulence, sensor noise and dropout",
}
