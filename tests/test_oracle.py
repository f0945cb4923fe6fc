"""Oracle tests: the MuJoCo vehicle against ideal kinematics (paper eq. 1) integrated independently in this file.

(a) Open loop: a prescribed yaw-acceleration profile (two smooth sinusoidal turn patterns), applied as MuJoCo applies
    it (piecewise constant over each 0.05 s control period). The ideal heading is integrated exactly (piecewise
    quadratic), the ideal track x' = V cos psi, y' = V sin psi by 6-point Gauss-Legendre quadrature on every control
    interval (exact to rounding for this smooth integrand). Over >= 1000 m of flight MuJoCo must stay within 1 cm.
(b) Closed loop: each of the three steering laws re-written here from the paper / DESIGN section 3 (this file does
    not import controllers/), flown in ideal kinematics with exact piecewise-constant-acceleration integration on
    every registered task (the paper's three and the as-flown variants), against the harness's MuJoCo episode: same
    outcome, per-obstacle minimum centre distance within 0.5 m.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tasks.registry import TASKS
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.scenario import Goal, Scenario, Sim, Uav

CONTROL_PERIOD_S = 0.05
GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(6)
TAU = (GAUSS_X + 1.0) / 2.0 * CONTROL_PERIOD_S  # nodes on [0, h]
TAU_W = GAUSS_W * CONTROL_PERIOD_S / 2.0  # weights on [0, h]


def wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def polyline_min_distance(xy: np.ndarray, centre: np.ndarray) -> float:
    """Minimum distance from a point to a polyline, segment by segment (written here, not uav_mj.geometry)."""
    a, b = xy[:-1], xy[1:]
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", centre - a, ab) / np.where(denom > 0, denom, 1.0), 0.0, 1.0)
    closest = a + t[:, None] * ab
    return float(np.min(np.hypot(*(centre - closest).T)))


# ---------------------------------------------------------------------------------------------------- (a) open loop


def prescribed_yaw_accel(turns: tuple[tuple[float, float], ...]):
    """psi_ddot(t) = sum A w^2 cos(w t): heading psi0 + sum A (1 - cos w t), turn rate 0 at t = 0."""
    return lambda t: sum(amp * omega**2 * math.cos(omega * t) for amp, omega in turns)


def ideal_open_loop(speed: float, heading0: float, accel: np.ndarray):
    """Exact heading / turn rate at the control instants, and the exact track, for piecewise-constant psi_ddot."""
    h = CONTROL_PERIOD_S
    rate = np.concatenate([[0.0], np.cumsum(accel * h)])
    psi = heading0 + np.concatenate([[0.0], np.cumsum(rate[:-1] * h + 0.5 * accel * h * h)])
    inside = psi[:-1, None] + rate[:-1, None] * TAU + 0.5 * accel[:, None] * TAU**2  # psi at the Gauss nodes
    dx, dy = speed * (np.cos(inside) @ TAU_W), speed * (np.sin(inside) @ TAU_W)
    xy = np.stack([np.concatenate([[0.0], np.cumsum(dx)]), np.concatenate([[0.0], np.cumsum(dy)])], axis=1)
    return psi, rate, xy


OPEN_LOOP_CASES = [
    # (speed m/s, flight time s, turns (amplitude rad, angular frequency rad/s)): >= 1000 m each
    pytest.param(0.9, 1111.2, ((0.5, 2 * math.pi / 300.0), (0.2, 2 * math.pi / 97.0)), id="paper_speed_0.9"),
    pytest.param(20.0, 50.0, ((0.5, 2 * math.pi / 25.0), (0.2, 2 * math.pi / 9.0)), id="fast_20"),
]


def fly_open_loop(speed: float, time_limit: float, turns, heading_deg: float = 10.0):
    # A goal far off to the north that the track never reaches: the episode ends on the time limit.
    scenario = Scenario(
        name="oracle_open_loop",
        goal=Goal(position=(0.0, 1.0e6)),
        uav=Uav(speed=speed, heading_deg=heading_deg),
        sim=Sim(time_limit_s=time_limit),
    )
    accel_of = prescribed_yaw_accel(turns)
    calls = [0]

    def agent(_obs) -> float:  # the k-th call is at t_k = k h
        a = accel_of(calls[0] * CONTROL_PERIOD_S)
        calls[0] += 1
        return a

    rec = run_episode(make_environment(scenario), agent=agent)
    accel = np.array([accel_of(k * CONTROL_PERIOD_S) for k in range(len(rec.time) - 1)])
    return scenario, rec, accel


@pytest.mark.parametrize(("speed", "time_limit", "turns"), OPEN_LOOP_CASES)
def test_open_loop_track_matches_ideal_kinematics(speed, time_limit, turns):
    scenario, rec, accel = fly_open_loop(speed, time_limit, turns)
    assert rec.outcome == "timeout"
    np.testing.assert_allclose(rec.time, np.arange(len(rec.time)) * CONTROL_PERIOD_S, atol=1e-8)
    np.testing.assert_array_equal(rec.applied[:-1], accel)  # the limit never binds on this profile
    psi, rate, xy = ideal_open_loop(speed, math.radians(scenario.uav.heading_deg), accel)
    assert speed * rec.time[-1] >= 1000.0 - 1e-6  # at least a kilometre of flight
    assert np.ptp(psi) > 1.0  # and real turns (> 57 deg heading span)

    # ctrl IS psi_ddot: the turn rate is exact; MuJoCo's semi-implicit Euler leads the exact heading by
    # (dt/2) * (psi_dot - psi_dot_0) -- bounded here, so a gain error or a lag shows up.
    np.testing.assert_allclose(rec.turn_rate, rate, rtol=0, atol=1e-9)
    bound = scenario.sim.timestep_s / 2.0 * np.abs(rate - rate[0]) + 1e-9
    assert np.all(np.abs(wrap(rec.heading - psi)) <= bound)

    error = np.hypot(*(rec.xy - xy).T)
    assert error.max() <= 0.01, f"max position error {error.max():.4f} m over {speed * rec.time[-1]:.0f} m"


@pytest.mark.parametrize("speed", [0.9, 20.0])
def test_first_control_step_flies_exactly_v_times_h(speed):
    """Straight flight at the held airspeed: every control step covers V h, the first one included."""
    scenario = Scenario(
        name="straight", goal=Goal(position=(1.0e6, 1.0e6)), uav=Uav(speed=speed), sim=Sim(time_limit_s=0.5)
    )
    rec = run_episode(make_environment(scenario), agent=lambda obs: 0.0)
    step = np.hypot(*np.diff(rec.xy, axis=0).T)
    np.testing.assert_allclose(step[1:], speed * CONTROL_PERIOD_S, rtol=1e-9)  # steady state: exact
    np.testing.assert_allclose(step[0], speed * CONTROL_PERIOD_S, rtol=1e-6)  # the first step too


# ---------------------------------------------------------------------------------------------------- (b) closed loop

# Table 1 / Table 2 defaults, written out here on purpose (not read from controllers/).
B, K_G, C1, C2, K_O, C3, C4, K_E = 5.5, 2.0, 0.4, 0.4, 9.0, 3.0, 0.025, 200.0


def _strength_distance(width: float, assumed_radius: float, **_) -> float:
    d_hat = assumed_radius / math.sin(width / 2.0)
    return math.exp(-C4 * d_hat)


def _strength_angular_width(width: float, c5: float, **_) -> float:
    assert width + c5 < math.pi / 2, "the ideal run reached the contact width"
    return math.tan(width + c5) - math.tan(c5)


def _strength_expansion_rate(rate: float, k_e: float, **_) -> float:
    return k_e * rate


STRENGTHS = {
    "distance": _strength_distance,
    "angular_width": _strength_angular_width,
    "expansion_rate": _strength_expansion_rate,
}


def _segment_distance(ax: float, ay: float, bx: float, by: float, px: float, py: float) -> float:
    abx, aby = bx - ax, by - ay
    denom = abx * abx + aby * aby
    t = 0.0 if denom == 0.0 else min(max(((px - ax) * abx + (py - ay) * aby) / denom, 0.0), 1.0)
    return math.hypot(px - ax - t * abx, py - ay - t * aby)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def ideal_closed_loop(scenario: Scenario, law: str, k_e: float = K_E):
    """Eq. (1) + eq. (3) with `law`'s strength, sensed every control period, exact integration in between.

    Plain-float Python (no numpy in the loop) so that nine paper episodes cost a few seconds.
    """
    h = CONTROL_PERIOD_S
    u, strength = scenario.uav, STRENGTHS[law]
    speed, r_uav, v_range = u.speed, u.radius, scenario.sensor.range
    limit = scenario.actuator.max_yaw_accel
    gx, gy = scenario.goal.position
    obstacles = [(o.position[0], o.position[1], o.radius, o.assumed_radius) for o in scenario.obstacles]
    r_min = min(o[3] for o in obstacles)
    c5 = math.pi / 2 - 2.0 * math.asin(r_min / (r_min + r_uav))
    nodes = [(float(t), float(w)) for t, w in zip(TAU, TAU_W)]
    x, y = u.start
    psi, rate = math.radians(u.heading_deg), 0.0
    previous_width: list[float | None] = [None] * len(obstacles)
    path = [(x, y)]
    steps = int(math.ceil(scenario.time_limit_s / h - 1e-9))
    outcome = "timeout"
    for _ in range(steps):
        # --- sense (exact geometry) and steer
        heading = _wrap(psi)
        accel = -B * rate - K_G * _wrap(heading - math.atan2(gy - y, gx - x)) * (
            math.exp(-C1 * math.hypot(gx - x, gy - y)) + C2
        )
        for i, (ox, oy, radius, assumed) in enumerate(obstacles):
            distance = math.hypot(ox - x, oy - y)
            if distance > v_range:
                previous_width[i] = None
                continue
            width = 2.0 * math.asin(radius / distance)
            width_rate = 0.0 if previous_width[i] is None else (width - previous_width[i]) / h
            previous_width[i] = width
            e = _wrap(heading - math.atan2(oy - y, ox - x))
            accel += (
                K_O
                * e
                * math.exp(-C3 * abs(e))
                * strength(width=width, rate=width_rate, assumed_radius=assumed, c5=c5, k_e=k_e)
            )
        accel = min(max(accel, -limit), limit)
        # --- exact flight over [t, t + h] with constant psi_ddot (Gauss-Legendre on the quadratic heading)
        x0, y0 = x, y
        for tau, weight in nodes:
            angle = psi + rate * tau + 0.5 * accel * tau * tau
            x += speed * weight * math.cos(angle)
            y += speed * weight * math.sin(angle)
        psi += rate * h + 0.5 * accel * h * h
        rate += accel * h
        path.append((x, y))
        if any(_segment_distance(x0, y0, x, y, ox, oy) <= radius + r_uav for ox, oy, radius, _ in obstacles):
            outcome = "collision"
            break
        if _segment_distance(x0, y0, x, y, gx, gy) <= scenario.goal.radius:
            outcome = "reached_goal"
            break
    return outcome, np.array(path)


# Every registered task (the paper's three and any added since), under the three laws written out above.
CLOSED_LOOP = [(task, law) for task in sorted(TASKS) for law in sorted(STRENGTHS)]


@pytest.mark.parametrize(("task", "law"), CLOSED_LOOP)
def test_closed_loop_matches_ideal_law(paper_runs, task, law):
    rec = paper_runs[task, law].record
    outcome, path = ideal_closed_loop(TASKS[task], law)
    assert rec.outcome == outcome
    for obstacle in TASKS[task].obstacles:
        centre = np.asarray(obstacle.position, dtype=float)
        mujoco_min, ideal_min = polyline_min_distance(rec.xy, centre), polyline_min_distance(path, centre)
        assert abs(mujoco_min - ideal_min) <= 0.5, (obstacle.name, mujoco_min, ideal_min)
    # The episode ends at the same control step, give or take one.
    assert abs(len(rec.time) - len(path)) <= 1


def test_distance_law_collides_in_single_obstacle():
    """The Fajen-Warren law with Table 1's c4 reacts too late to a 20 m cylinder at 0.9 m/s: a real result."""
    outcome, path = ideal_closed_loop(TASKS["single_obstacle"], "distance")
    assert outcome == "collision"
    assert polyline_min_distance(path, np.array([500.0, 0.5])) <= 25.0


def test_closed_loop_oracle_is_sensitive_to_the_law():
    """Guard against a vacuous oracle: a different k_e moves the passing distance by far more than the tolerance."""
    scenario = replace(TASKS["single_obstacle"], sim=Sim(time_limit_s=800.0))
    _, base = ideal_closed_loop(scenario, "expansion_rate")
    _, weaker = ideal_closed_loop(scenario, "expansion_rate", k_e=K_E / 2)
    centre = np.array([500.0, 0.5])
    assert abs(polyline_min_distance(base, centre) - polyline_min_distance(weaker, centre)) > 5.0
