"""Scenarios: frozen value types, their validation, and TOML loading.

A scenario is data: where the UAV starts, where the goal is, which cylinders stand in the way and how the sensor,
actuator and simulation are set up. Every field carries its unit in `metadata`; defaults are the paper's Table 2.
Validation lives in `Scenario.__post_init__`, the one place that knows each field's full path
(`obstacles[1].radius`), so a scenario built in Python is checked exactly like one read from TOML.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from uav_mj.errors import InputError, ValidationError, unknown_choice, unknown_key
from uav_mj.expansion import ESTIMATORS

Vec2 = tuple[float, float]

UAV_MODELS = ("unicycle", "fixed_wing")
# Fixed-wing defaults (docs/fixed_wing.md): the bank limit of Beard & McLain's Aerosonde autopilot (Small Unmanned
# Aircraft, 2012; the course loop of their mavsim code saturates the roll command at 30 deg); ArduPlane's roll
# attitude loop: RLL2SRV_TCONST = 0.5 s (its documented range 0.4-1.0 s) and the 60 deg/s maximum roll rate its
# documentation calls a good default (RLL2SRV_RMAX).
FIXED_WING_BANK_DEG = 30.0
FIXED_WING_ROLL_TIME_CONSTANT_S = 0.5
FIXED_WING_ROLL_RATE_DEG_S = 60.0


def _f(default: Any, unit: str, doc: str, kind: str = "float") -> Any:
    return field(default=default, metadata={"unit": unit, "doc": doc, "kind": kind})


@dataclass(frozen=True)
class Uav:
    start: Vec2 = _f((0.0, 0.0), "m", "start position (x east, y north)", "vec2")
    heading_deg: float = _f(0.0, "deg", "initial heading, counter-clockwise from east")
    speed: float = _f(0.9, "m/s", "airspeed held by the servos (paper Table 2: 0.9)")
    radius: float = _f(5.0, "m", "body size: collision when centre distance <= obstacle radius + this")
    safety_radius: float = _f(15.0, "m", "safety zone: violated when clearance to an obstacle surface < this")
    # The vehicle (issue 15, docs/fixed_wing.md): the paper's unicycle (psi_ddot drives the heading, the camera stays
    # level) or a fixed wing that turns by banking (psi_dot = g tan(bank) / V), its body and cameras rolling.
    model: str = _f("unicycle", "", "unicycle (the paper's: psi_ddot drives the heading) or fixed_wing (turns by "
                                    "banking)", "str")
    max_bank_deg: float | None = _f(None, "deg", "fixed_wing: bank limit, in (0, 90) "
                                                 f"(default {FIXED_WING_BANK_DEG:g})", "float?")
    roll_time_constant_s: float | None = _f(None, "s", "fixed_wing: time constant of the first-order roll response "
                                                       "to the bank command, >= 0 (default "
                                                       f"{FIXED_WING_ROLL_TIME_CONSTANT_S:g})", "float?")
    max_roll_rate_deg_s: float | None = _f(None, "deg/s", "fixed_wing: roll-rate limit, > 0 (default "
                                                          f"{FIXED_WING_ROLL_RATE_DEG_S:g})", "float?")

    @property
    def fixed_wing(self) -> bool:
        return self.model == "fixed_wing"

    @property
    def bank_limit_deg(self) -> float:
        """fixed_wing: the bank limit in force (the default when unset)."""
        return FIXED_WING_BANK_DEG if self.max_bank_deg is None else self.max_bank_deg

    @property
    def roll_time_constant(self) -> float:
        """fixed_wing: the roll time constant in force, s."""
        return FIXED_WING_ROLL_TIME_CONSTANT_S if self.roll_time_constant_s is None else self.roll_time_constant_s

    @property
    def roll_rate_limit_deg_s(self) -> float:
        """fixed_wing: the roll-rate limit in force, deg/s."""
        return FIXED_WING_ROLL_RATE_DEG_S if self.max_roll_rate_deg_s is None else self.max_roll_rate_deg_s


@dataclass(frozen=True)
class Goal:
    position: Vec2 = _f(None, "m", "waypoint position (required)", "vec2")
    radius: float = _f(1.0, "m", "goal reached when the UAV centre is within this distance")


@dataclass(frozen=True)
class Obstacle:
    position: Vec2 = _f(None, "m", "cylinder axis position (required)", "vec2")
    radius: float = _f(None, "m", "true cylinder radius (required)")
    estimated_radius: float | None = _f(None, "m", "size prior given to size-dependent laws (default: true radius)",
                                        "float?")
    name: str | None = _f(None, "", "name in outputs (default obstacle_<n>, 1-based)", "str?")
    velocity: Vec2 = _f((0.0, 0.0), "m/s", "constant ground velocity [east, north]: the axis is at position + "
                                           "velocity x t (default: standing)", "vec2")

    @property
    def assumed_radius(self) -> float:
        return self.radius if self.estimated_radius is None else self.estimated_radius

    @property
    def moving(self) -> bool:
        return tuple(self.velocity) != (0.0, 0.0)


SENSOR_MODES = ("geometric", "rendered")

FACES = (4, 6)
RENDERED_RATE_HZ = 5.0       # default sensor rate of the rendered camera (the geometric one runs every control step)
MAX_RESOLUTION = 2048


@dataclass(frozen=True)
class SensorSpec:
    range: float = _f(1500.0, "m", "detection range: visible when centre distance <= range")
    slots: int | None = _f(None, "", "observation slots for obstacles (default: number of obstacles)", "int?")
    # Sensor errors (all off by default; noise and dropout draw from their own seeded streams, randomness.py).
    bearing_noise_deg: float = _f(0.0, "deg", "std of Gaussian noise added to each measured bearing")
    bearing_bias_deg: float = _f(0.0, "deg", "constant offset added to each measured bearing")
    width_noise_deg: float = _f(0.0, "deg", "std of Gaussian noise added to each measured width (clipped at 0)")
    width_bias_deg: float = _f(0.0, "deg", "constant offset added to each measured width (clipped at 0)")
    latency_s: float = _f(0.0, "s", "measurement age; a whole multiple of sim.control_period_s")
    dropout_prob: float = _f(0.0, "", "probability that a visible obstacle is missed in a frame, in [0, 1)")
    size_prior_error_rel: float = _f(0.0, "", "relative error of every size prior: r_hat x (1 + this), > -1")
    # The camera (issue 3): the ideal geometric one, or widths and bearings measured from rendered images.
    mode: str = _f("geometric", "", "geometric (exact widths) or rendered (a cubemap of MuJoCo cameras)", "str")
    resolution: int = _f(256, "px", "rendered: pixels per cubemap face side (even)", "int")
    faces: int = _f(4, "", "rendered: 4 horizon faces or 6 for the full sphere", "int")
    rate_hz: float | None = _f(None, "Hz", "frames per second (default: every control step for geometric, "
                                           f"{RENDERED_RATE_HZ:g} Hz for rendered); control period x rate <= 1, "
                                           "its inverse a whole number", "float?")
    estimator: str | None = _f(None, "", "expansion-rate estimator: finite_difference, least_squares, kalman "
                                         "(default: finite_difference for geometric, least_squares for rendered)",
                               "str?")
    estimator_window_s: float = _f(10.0, "s", "least_squares: fit window")
    estimator_process_noise: float = _f(1e-9, "rad^2/s^3", "kalman: spectral density of the width acceleration noise")
    estimator_width_noise_rad: float | None = _f(None, "rad", "kalman: width measurement noise (default: 1/resolution "
                                                              "for rendered, 1e-4 for geometric)", "float?")
    # A rolled camera (uav.model = fixed_wing, docs/fixed_wing.md): read along the world horizon with the known bank
    # (what a real system does with its IMU), or read the image's horizon row as if the camera were level.
    roll_compensation: bool = _f(True, "", "fixed_wing: read widths along the world horizon using the known bank "
                                           "(true) or along the rolled image row (false); the unicycle never rolls",
                                 "bool")

    @property
    def rendered(self) -> bool:
        return self.mode == "rendered"

    @property
    def effective_estimator(self) -> str:
        if self.estimator is not None:
            return self.estimator
        return "least_squares" if self.rendered else "finite_difference"

    @property
    def effective_width_noise_rad(self) -> float:
        if self.estimator_width_noise_rad is not None:
            return self.estimator_width_noise_rad
        return 1.0 / self.resolution if self.rendered else 1e-4

    def period_s(self, control_period_s: float) -> float:
        """Seconds between frames: a whole number of control periods."""
        return control_period_s * self.every(control_period_s)

    def every(self, control_period_s: float) -> int:
        """Control steps per sensor frame."""
        rate = self.rate_hz if self.rate_hz is not None else (RENDERED_RATE_HZ if self.rendered else None)
        return 1 if rate is None else max(1, round(1.0 / (rate * control_period_s)))


@dataclass(frozen=True)
class Actuator:
    max_yaw_accel: float = _f(10.0, "rad/s^2", "yaw angular-acceleration limit (actuator ctrlrange)")
    lag_s: float = _f(0.0, "s", "first-order lag of the yaw acceleration (MuJoCo filterexact); 0 = none")
    delay_s: float = _f(0.0, "s", "pure delay of the yaw command (MuJoCo actuator delay); whole multiple of "
                                  "sim.timestep_s; 0 = none")
    max_bank_deg: float | None = _f(None, "deg", "coordinated-turn limit |psi_dot| <= g tan(bank) / airspeed; "
                                                 "default none", "float?")


TURBULENCE_LEVELS = ("none", "light", "moderate", "severe", "custom")
GUST_SHAPES = ("one_minus_cos", "step", "ramp")


@dataclass(frozen=True)
class Gust:
    start_s: float = _f(None, "s", "gust onset time (required)")
    duration_s: float = _f(None, "s", "gust length (required): 1-cos pulse length, step length or ramp rise time")
    amplitude: Vec2 = _f(None, "m/s", "peak gust velocity [east, north] (required)", "vec2")
    shape: str = _f("one_minus_cos", "", "one_minus_cos | step | ramp (ramp holds its amplitude afterwards)", "str")


@dataclass(frozen=True)
class Wind:
    mean: Vec2 = _f((0.0, 0.0), "m/s", "constant wind [east, north]", "vec2")
    turbulence: str = _f("none", "", "Dryden MIL-F-8785C level: none | light | moderate | severe | custom", "str")
    altitude_m: float = _f(100.0, "m", "altitude for the low-altitude Dryden scales, in (0, 304.8]")
    sigma_mps: Vec2 | None = _f(None, "m/s", "custom turbulence only: [sigma_u, sigma_v]", "vec2?")
    length_m: Vec2 | None = _f(None, "m", "custom turbulence only: [L_u, L_v]", "vec2?")
    shear_per_s: tuple[Vec2, Vec2] | None = _f(None, "1/s", "linear shear: wind += G @ position, "
                                                            "G = [[dWe/dx, dWe/dy], [dWn/dx, dWn/dy]]", "mat2?")
    gusts: tuple[Gust, ...] = _f((), "", "scheduled discrete gusts ([[wind.gusts]])", "gusts")

    @property
    def active(self) -> bool:
        return (tuple(self.mean) != (0.0, 0.0) or self.turbulence != "none" or self.shear_per_s is not None
                or bool(self.gusts))


@dataclass(frozen=True)
class Sim:
    timestep_s: float = _f(0.01, "s", "MuJoCo physics timestep")
    control_period_s: float = _f(0.05, "s", "sensor and steering period; a whole multiple of timestep_s")
    time_limit_s: float | None = _f(None, "s", "episode time limit (default: 3 x straight-line time)", "float?")


NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class Scenario:
    goal: Goal
    name: str = "scenario"
    uav: Uav = Uav()
    obstacles: tuple[Obstacle, ...] = ()
    sensor: SensorSpec = SensorSpec()
    actuator: Actuator = Actuator()
    sim: Sim = Sim()
    wind: Wind = Wind()
    seed: int = 0  # one per episode; split per source by uav_mj.randomness

    def __post_init__(self) -> None:
        # Fill obstacle names first, so every later message can use them.
        named = tuple(o if o.name is not None else replace(o, name=f"obstacle_{i + 1}")
                      for i, o in enumerate(self.obstacles))
        object.__setattr__(self, "obstacles", named)
        _validate(self)

    @property
    def slots(self) -> int:
        """Fixed number of obstacle slots in the observation."""
        return self.sensor.slots if self.sensor.slots is not None else max(1, len(self.obstacles))

    @property
    def moving_obstacles(self) -> bool:
        """Some obstacle moves: the task, batch, metrics and recording then follow positions over time."""
        return any(o.moving for o in self.obstacles)

    @property
    def straight_line_m(self) -> float:
        return math.dist(self.uav.start, self.goal.position)

    @property
    def time_limit_s(self) -> float:
        if self.sim.time_limit_s is not None:
            return self.sim.time_limit_s
        return 3.0 * self.straight_line_m / self.uav.speed

    @property
    def substeps(self) -> int:
        return round(self.sim.control_period_s / self.sim.timestep_s)

    @property
    def bank_limit_deg(self) -> float | None:
        """The vehicle's bank limit: the fixed wing's (a state it reaches), or the unicycle's coordinated-turn limit
        (actuator.max_bank_deg, a turn-rate saturation); None for a unicycle without one."""
        return self.uav.bank_limit_deg if self.uav.fixed_wing else self.actuator.max_bank_deg


# ---------------------------------------------------------------------------------------------------- validation

def _number(where: str, value: object, unit: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValidationError(where, value, f"must be a number{f' ({unit})' if unit else ''}")
    if not math.isfinite(value):
        raise ValidationError(where, value, "must be finite")
    return float(value)


def _positive(where: str, value: object, unit: str = "") -> float:
    x = _number(where, value, unit)
    if x <= 0.0:
        raise ValidationError(where, value, f"must be > 0{f' {unit}' if unit else ''}")
    return x


def _vec2(where: str, value: object, unit: str = "m") -> Vec2:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValidationError(where, value, f"must be two finite numbers [x, y] in {unit}")
    return (_number(f"{where}[0]", value[0], unit), _number(f"{where}[1]", value[1], unit))


def _nonnegative(where: str, value: object, unit: str = "") -> float:
    x = _number(where, value, unit)
    if x < 0.0:
        raise ValidationError(where, value, f"must be >= 0{f' {unit}' if unit else ''}")
    return x


def _multiple_of(where: str, value: float, base: float, base_name: str) -> None:
    k = value / base
    if value != 0.0 and (k < 1.0 - 1e-9 or abs(k - round(k)) > 1e-9 * k):
        raise ValidationError(where, value, f"must be 0 or a whole multiple of {base_name} = {base} s")


def _name(where: str, value: object) -> str:
    if not isinstance(value, str) or not NAME_PATTERN.match(value):
        raise ValidationError(where, value, "must be a non-empty name of letters, digits, '_', '.', '-'")
    return value


def _validate(s: Scenario) -> None:
    _name("name", s.name)
    u = s.uav
    _vec2("uav.start", u.start)
    _number("uav.heading_deg", u.heading_deg, "deg")
    _positive("uav.speed", u.speed, "m/s")
    _positive("uav.radius", u.radius, "m")
    _positive("uav.safety_radius", u.safety_radius, "m")
    if u.safety_radius < u.radius:
        raise ValidationError("uav.safety_radius", u.safety_radius, f"must be >= uav.radius = {u.radius} m")
    if s.goal.position is None:
        raise ValidationError("goal.position", None, "required: [goal] position = [x, y] in m")
    _vec2("goal.position", s.goal.position)
    _positive("goal.radius", s.goal.radius, "m")
    if s.straight_line_m <= s.goal.radius:
        raise ValidationError("goal.position", list(s.goal.position),
                              f"must be farther than goal.radius = {s.goal.radius} m from uav.start")
    _positive("sensor.range", s.sensor.range, "m")
    if s.sensor.slots is not None:
        if isinstance(s.sensor.slots, bool) or not isinstance(s.sensor.slots, int):
            raise ValidationError("sensor.slots", s.sensor.slots, "must be an integer")
        if s.sensor.slots < max(1, len(s.obstacles)):
            raise ValidationError("sensor.slots", s.sensor.slots,
                                  f"must be >= the number of obstacles ({len(s.obstacles)}) and >= 1")
    _positive("actuator.max_yaw_accel", s.actuator.max_yaw_accel, "rad/s^2")
    _validate_sim(s.sim)
    _validate_disturbances(s)
    _validate_vehicle(s)
    _validate_camera(s.sensor, s.sim.control_period_s)
    seen: set[str] = set()
    for i, o in enumerate(s.obstacles):
        where = f"obstacles[{i}]"
        if o.position is None:
            raise ValidationError(f"{where}.position", None, "required: position = [x, y] in m")
        if o.radius is None:
            raise ValidationError(f"{where}.radius", None, "required: radius in m")
        _vec2(f"{where}.position", o.position)
        _vec2(f"{where}.velocity", o.velocity, "m/s")
        _positive(f"{where}.radius", o.radius, "m")
        if o.estimated_radius is not None:
            _positive(f"{where}.estimated_radius", o.estimated_radius, "m")
        _name(f"{where}.name", o.name)
        if o.name in seen:
            raise ValidationError(f"{where}.name", o.name, "must be unique among obstacles")
        seen.add(o.name)
        if math.dist(o.position, u.start) <= o.radius + u.radius:
            raise ValidationError(f"{where}.position", list(o.position),
                                  f"overlaps the UAV at uav.start = {list(u.start)}: centre distance must exceed "
                                  f"radius + uav.radius = {o.radius + u.radius} m")
        # A moving obstacle may cross the goal later; at the start it must not sit on it.
        if math.dist(o.position, s.goal.position) <= o.radius + u.radius:
            raise ValidationError(f"{where}.position", list(o.position),
                                  f"the goal {list(s.goal.position)} lies inside it: centre distance must exceed "
                                  f"radius + uav.radius = {o.radius + u.radius} m")


def _validate_vehicle(s: Scenario) -> None:
    u, a = s.uav, s.actuator
    if u.model not in UAV_MODELS:
        raise ValidationError("uav.model", u.model, "must be one of: " + ", ".join(UAV_MODELS))
    if not isinstance(s.sensor.roll_compensation, bool):
        raise ValidationError("sensor.roll_compensation", s.sensor.roll_compensation, "must be true or false")
    keys = ("max_bank_deg", "roll_time_constant_s", "max_roll_rate_deg_s")
    if not u.fixed_wing:
        for key in keys:
            if getattr(u, key) is not None:
                raise ValidationError(f"uav.{key}", getattr(u, key),
                                      "only for uav.model = 'fixed_wing' (the unicycle does not bank; its "
                                      "coordinated-turn limit is actuator.max_bank_deg)")
        return
    if u.max_bank_deg is not None and not 0.0 < _number("uav.max_bank_deg", u.max_bank_deg, "deg") < 90.0:
        raise ValidationError("uav.max_bank_deg", u.max_bank_deg, "must be in (0, 90) deg")
    if u.roll_time_constant_s is not None:
        _nonnegative("uav.roll_time_constant_s", u.roll_time_constant_s, "s")
    if u.max_roll_rate_deg_s is not None:
        _positive("uav.max_roll_rate_deg_s", u.max_roll_rate_deg_s, "deg/s")
    if a.max_bank_deg is not None:
        raise ValidationError("actuator.max_bank_deg", a.max_bank_deg,
                              "not with uav.model = 'fixed_wing': its bank is a state, limited by uav.max_bank_deg")
    if a.lag_s != 0.0:
        raise ValidationError("actuator.lag_s", a.lag_s,
                              "must be 0 with uav.model = 'fixed_wing': its lag is the roll response "
                              "(uav.roll_time_constant_s)")


def _validate_camera(c: SensorSpec, control_period_s: float) -> None:
    if c.mode not in SENSOR_MODES:
        raise unknown_choice("sensor.mode", c.mode, SENSOR_MODES)
    if isinstance(c.resolution, bool) or not isinstance(c.resolution, int):
        raise ValidationError("sensor.resolution", c.resolution, "must be an integer (px per face side)")
    if not 16 <= c.resolution <= MAX_RESOLUTION or c.resolution % 2:
        raise ValidationError("sensor.resolution", c.resolution,
                              f"must be an even number of px from 16 to {MAX_RESOLUTION}")
    if isinstance(c.faces, bool) or c.faces not in FACES:
        raise ValidationError("sensor.faces", c.faces, "must be one of: 4, 6")
    if c.rate_hz is not None:
        rate = _positive("sensor.rate_hz", c.rate_hz, "Hz")
        k = 1.0 / (rate * control_period_s)
        if k < 1.0 - 1e-9 or abs(k - round(k)) > 1e-6 * k:
            raise ValidationError("sensor.rate_hz", c.rate_hz,
                                  f"must be the control rate {1.0 / control_period_s:g} Hz divided by a whole number "
                                  f"(sim.control_period_s = {control_period_s} s)")
    if c.estimator is not None and c.estimator not in ESTIMATORS:
        raise unknown_choice("sensor.estimator", c.estimator, ESTIMATORS)
    _positive("sensor.estimator_window_s", c.estimator_window_s, "s")
    _positive("sensor.estimator_process_noise", c.estimator_process_noise, "rad^2/s^3")
    if c.estimator_width_noise_rad is not None:
        _positive("sensor.estimator_width_noise_rad", c.estimator_width_noise_rad, "rad")


def _validate_sim(sim: Sim) -> None:
    dt = _positive("sim.timestep_s", sim.timestep_s, "s")
    period = _positive("sim.control_period_s", sim.control_period_s, "s")
    k = period / dt
    if k < 1.0 - 1e-9 or abs(k - round(k)) > 1e-9 * k:
        raise ValidationError("sim.control_period_s", sim.control_period_s,
                              f"must be a whole multiple (>= 1) of sim.timestep_s = {dt} s")
    if sim.time_limit_s is not None:
        _positive("sim.time_limit_s", sim.time_limit_s, "s")


def _validate_disturbances(s: Scenario) -> None:
    if isinstance(s.seed, bool) or not isinstance(s.seed, int) or s.seed < 0:
        raise ValidationError("seed", s.seed, "must be an integer >= 0")
    a, sen, dt = s.actuator, s.sensor, s.sim.timestep_s
    _nonnegative("actuator.lag_s", a.lag_s, "s")
    _multiple_of("actuator.delay_s", _nonnegative("actuator.delay_s", a.delay_s, "s"), dt, "sim.timestep_s")
    if a.max_bank_deg is not None and not 0.0 < _number("actuator.max_bank_deg", a.max_bank_deg, "deg") < 90.0:
        raise ValidationError("actuator.max_bank_deg", a.max_bank_deg, "must be in (0, 90) deg")
    for key in ("bearing_noise_deg", "width_noise_deg"):
        _nonnegative(f"sensor.{key}", getattr(sen, key), "deg")
    for key in ("bearing_bias_deg", "width_bias_deg"):
        _number(f"sensor.{key}", getattr(sen, key), "deg")
    _multiple_of("sensor.latency_s", _nonnegative("sensor.latency_s", sen.latency_s, "s"),
                 s.sim.control_period_s, "sim.control_period_s")
    if not 0.0 <= _number("sensor.dropout_prob", sen.dropout_prob) < 1.0:
        raise ValidationError("sensor.dropout_prob", sen.dropout_prob, "must be in [0, 1)")
    if _number("sensor.size_prior_error_rel", sen.size_prior_error_rel) <= -1.0:
        raise ValidationError("sensor.size_prior_error_rel", sen.size_prior_error_rel,
                              "must be > -1 (the size prior must stay positive)")
    w = s.wind
    _vec2("wind.mean", w.mean, "m/s")
    if w.turbulence not in TURBULENCE_LEVELS:
        raise ValidationError("wind.turbulence", w.turbulence, "must be one of: " + ", ".join(TURBULENCE_LEVELS))
    altitude = _positive("wind.altitude_m", w.altitude_m, "m")
    if altitude > 304.8:
        raise ValidationError("wind.altitude_m", w.altitude_m, "must be <= 304.8 m (1000 ft, the low-altitude model)")
    custom = w.turbulence == "custom"
    for key in ("sigma_mps", "length_m"):
        value = getattr(w, key)
        if custom and value is None:
            raise ValidationError(f"wind.{key}", None, "required when wind.turbulence = 'custom'")
        if not custom and value is not None:
            raise ValidationError(f"wind.{key}", list(value), "only allowed when wind.turbulence = 'custom'")
    if custom:
        for i, x in enumerate(_vec2("wind.sigma_mps", w.sigma_mps, "m/s")):
            _positive(f"wind.sigma_mps[{i}]", x, "m/s")
        for i, x in enumerate(_vec2("wind.length_m", w.length_m, "m")):
            _positive(f"wind.length_m[{i}]", x, "m")
    if w.shear_per_s is not None:
        _mat2("wind.shear_per_s", w.shear_per_s)
    for i, g in enumerate(w.gusts):
        where = f"wind.gusts[{i}]"
        for key in ("start_s", "duration_s", "amplitude"):
            if getattr(g, key) is None:
                raise ValidationError(f"{where}.{key}", None, "required: start_s, duration_s (s), amplitude [m/s]")
        _nonnegative(f"{where}.start_s", g.start_s, "s")
        _positive(f"{where}.duration_s", g.duration_s, "s")
        _vec2(f"{where}.amplitude", g.amplitude, "m/s")
        if g.shape not in GUST_SHAPES:
            raise ValidationError(f"{where}.shape", g.shape, "must be one of: " + ", ".join(GUST_SHAPES))


def _mat2(where: str, value: object) -> tuple[Vec2, Vec2]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValidationError(where, value, "must be a 2x2 matrix [[a, b], [c, d]] in 1/s")
    return (_vec2(f"{where}[0]", value[0], "1/s"), _vec2(f"{where}[1]", value[1], "1/s"))


# ---------------------------------------------------------------------------------------------------- TOML

_SECTIONS = {"uav": Uav, "goal": Goal, "sensor": SensorSpec, "actuator": Actuator, "sim": Sim, "wind": Wind}


def _typed(where: str, kind: str, value: object, unit: str = "m") -> object:
    """Convert a TOML value by the field's declared kind; ranges are checked later by `_validate`."""
    if kind.endswith("?"):
        kind = kind[:-1]
    if kind == "float":
        return _number(where, value)
    if kind == "vec2":
        return _vec2(where, value, unit or "m")
    if kind == "mat2":
        return _mat2(where, value)
    if kind == "gusts":
        if not isinstance(value, list):
            raise ValidationError(where, value, "must be an array of tables ([[wind.gusts]])")
        return tuple(_section(f"{where}[{i}]", Gust, g) for i, g in enumerate(value))
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValidationError(where, value, "must be an integer")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ValidationError(where, value, "must be a string")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ValidationError(where, value, "must be true or false")
        return value
    raise AssertionError(f"unhandled field kind {kind!r}")  # a programming error, not bad input


def _section(where: str, cls: type, data: object) -> Any:
    if not isinstance(data, dict):
        raise ValidationError(where, data, f"must be a table ([{where}])")
    known = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in known:
            raise unknown_key(where, key, known)
    return cls(**{k: _typed(f"{where}.{k}", known[k].metadata["kind"], v, known[k].metadata["unit"])
                  for k, v in data.items()})


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Build and validate a scenario from parsed TOML (a plain dict). Unknown keys at any level are errors."""
    top = {"name", "seed", "obstacles", *_SECTIONS}
    for key in data:
        if key not in top:
            raise unknown_key("", key, top)
    if "goal" not in data:
        raise ValidationError("goal", None, "required section missing: [goal] with position = [x, y] in m")
    kwargs: dict[str, Any] = {k: _section(k, cls, data[k]) for k, cls in _SECTIONS.items() if k in data}
    if "name" in data:
        kwargs["name"] = _typed("name", "str", data["name"])
    if "seed" in data:
        kwargs["seed"] = _typed("seed", "int", data["seed"])
    raw = data.get("obstacles", [])
    if not isinstance(raw, list):
        raise ValidationError("obstacles", raw, "must be an array of tables ([[obstacles]])")
    kwargs["obstacles"] = tuple(_section(f"obstacles[{i}]", Obstacle, o) for i, o in enumerate(raw))
    return Scenario(**kwargs)


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """A TOML file's table; `what` ("scenario file", ...) names it in every error. A UTF-8 byte-order mark (what
    Windows Notepad writes) is skipped: TOML forbids it, but it is invisible in every editor that writes it."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{what} {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{what} {str(path)!r} cannot be read: {exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{what} {str(path)!r} is not valid TOML: {exc}") from None


def name_from_file(path: Path, fallback: str) -> str:
    """The name a file gives when it sets none: its stem, every run of characters a name cannot hold (spaces,
    accents, ...) replaced by '_' and any leading '_', '.' or '-' dropped (`my scenario.toml` -> `my_scenario`);
    `fallback` when nothing is left."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", path.stem).lstrip("_.-") or fallback


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file. Without a `name` key the name is `name_from_file` of the file."""
    path = Path(path)
    data = read_toml(path, "scenario file")
    data.setdefault("name", name_from_file(path, "scenario"))
    try:
        return scenario_from_dict(data)
    except ValidationError as exc:
        raise ValidationError(exc.field, exc.value, f"{exc.allowed} (in {path})") from None
