"""What a user would write without uav-mj: a plain Python + numpy loop integrating the paper's ODE.

    x' = V cos psi,  y' = V sin psi   (eq. 1)        psi'' = u   (eq. 4)

with the expansion-rate law (eq. 7, Table 1 defaults) evaluated every control period on an ideal camera, theta_dot
by finite difference over that period, and forward Euler on the state vector at the physics timestep in between.
No MuJoCo, no dm_control. Written plainly on purpose: a state array, a derivative function, numpy per step, the
trajectory appended to a list — neither deliberately slow nor vectorised beyond the obvious per-obstacle arrays.
It is the yardstick of measure P2, and its track is compared with the MuJoCo episode's as a sanity check.
"""

from __future__ import annotations

import numpy as np

from controllers.expansion_rate import Params
from uav_mj.scenario import Scenario


def derivative(state: np.ndarray, psi_ddot: float, speed: float) -> np.ndarray:
    x, y, psi, psi_dot = state
    return np.array([speed * np.cos(psi), speed * np.sin(psi), psi_dot, psi_ddot])


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def fly(scenario: Scenario, p: Params | None = None) -> np.ndarray:
    """Fly the scenario to the goal, a collision or the time limit; returns rows (t, x, y, psi) per control step."""
    p = Params() if p is None else p
    speed = scenario.uav.speed
    dt = scenario.sim.timestep_s
    period = scenario.sim.control_period_s
    substeps = scenario.substeps
    limit = scenario.actuator.max_yaw_accel
    goal = np.array(scenario.goal.position)
    centres = np.array([o.position for o in scenario.obstacles])
    radii = np.array([o.radius for o in scenario.obstacles])

    state = np.array([scenario.uav.start[0], scenario.uav.start[1], np.deg2rad(scenario.uav.heading_deg), 0.0])
    previous_width = None
    t = 0.0
    path = []
    while True:
        position, psi, psi_dot = state[:2], state[2], state[3]
        path.append((t, state[0], state[1], wrap(psi)))

        # Ideal camera: bearing and angular width of every obstacle in range.
        rel = centres - position
        distance = np.hypot(rel[:, 0], rel[:, 1])
        bearing = np.arctan2(rel[:, 1], rel[:, 0])
        width = 2 * np.arcsin(np.minimum(radii / distance, 1.0))
        visible = distance <= scenario.sensor.range
        if previous_width is None:
            width_rate = np.zeros_like(width)
        else:
            width_rate = np.where(visible, (width - previous_width) / period, 0.0)
        previous_width = width

        to_goal = goal - position
        goal_distance = np.hypot(to_goal[0], to_goal[1])
        if goal_distance <= scenario.goal.radius or np.any(distance <= radii + scenario.uav.radius):
            break
        if t >= scenario.time_limit_s:
            break

        # Expansion-rate steering law, eqs. (3) and (7).
        goal_bearing = np.arctan2(to_goal[1], to_goal[0])
        e = wrap(psi - bearing)
        obstacles = p.k_o * e * np.exp(-p.c3 * np.abs(e)) * p.k_e * width_rate
        goal_term = -p.k_g * wrap(psi - goal_bearing) * (np.exp(-p.c1 * goal_distance) + p.c2)
        u = -p.b * psi_dot + goal_term + np.sum(obstacles[visible])
        u = np.clip(u, -limit, limit)

        for _ in range(substeps):
            state = state + dt * derivative(state, u, speed)
        t += period
    return np.array(path)
