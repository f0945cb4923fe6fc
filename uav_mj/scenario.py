"""Scenarios: frozen value types, their validation, and TOML loading.

A scenario is data: where the UAV starts, where the goal is, which cylinders stand in the way and how the sensor,
actuator and simulation are set up. Every field carries its unit in `metadata`; defaults are the paper's Table 2.
Validation lives in `Scenario.__post_init__`, the one place that knows each field's full path
(`obstacles[1].radius`), so a scenario built in Python is checked exactly like one read from TOML.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, cast

from uav_mj.errors import ValidationError, unknown_choice, unknown_key
from uav_mj.params import (
    from_mapping,
    integer,
    mat2,
    name,
    name_from_file,
    nonnegative,
    number,
    param,
    positive,
    read_toml,
    vec2,
    whole_multiple,
)
from uav_mj.sensing.estimators import ESTIMATORS

Vec2 = tuple[float, float]

UAV_MODELS = ("unicycle", "fixed_wing")
# Fixed-wing defaults (docs/fixed_wing.md): the bank limit of Beard & McLain's Aerosonde autopilot (Small Unmanned
# Aircraft, 2012; the course loop of their mavsim code saturates the roll command at 30 deg); ArduPlane's roll
# attitude loop: RLL2SRV_TCONST = 0.5 s (its documented range 0.4-1.0 s) and the 60 deg/s maximum roll rate its
# documentation calls a good default (RLL2SRV_RMAX).
FIXED_WING_BANK_DEG = 30.0
FIXED_WING_ROLL_TIME_CONSTANT_S = 0.5
FIXED_WING_ROLL_RATE_DEG_S = 60.0


@dataclass(frozen=True)
class Uav:
    start: Vec2 = param((0.0, 0.0), "m", "start position (x east, y north)", kind="vec2")
    heading_deg: float = param(0.0, "deg", "initial heading, counter-clockwise from east")
    speed: float = param(0.9, "m/s", "airspeed held by the servos (paper Table 2: 0.9)")
    radius: float = param(5.0, "m", "body size: collision when centre distance <= obstacle radius + this")
    safety_radius: float = param(15.0, "m", "safety zone: violated when clearance to an obstacle surface < this")
    # The vehicle (issue 15, docs/fixed_wing.md): the paper's unicycle (psi_ddot drives the heading, the camera stays
    # level) or a fixed wing that turns by banking (psi_dot = g tan(bank) / V), its body and cameras rolling.
    model: str = param(
        "unicycle",
        "",
        "unicycle (the paper's: psi_ddot drives the heading) or fixed_wing (turns by banking)",
        kind="str",
    )
    max_bank_deg: float | None = param(
        None, "deg", f"fixed_wing: bank limit, in (0, 90) (default {FIXED_WING_BANK_DEG:g})", kind="float"
    )
    roll_time_constant_s: float | None = param(
        None,
        "s",
        "fixed_wing: time constant of the first-order roll response "
        "to the bank command, >= 0 (default "
        f"{FIXED_WING_ROLL_TIME_CONSTANT_S:g})",
        kind="float",
    )
    max_roll_rate_deg_s: float | None = param(
        None, "deg/s", f"fixed_wing: roll-rate limit, > 0 (default {FIXED_WING_ROLL_RATE_DEG_S:g})", kind="float"
    )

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
    position: Vec2 = param(None, "m", "waypoint position (required)", kind="vec2")
    radius: float = param(1.0, "m", "goal reached when the UAV centre is within this distance")


@dataclass(frozen=True)
class Obstacle:
    position: Vec2 = param(None, "m", "cylinder axis position (required)", kind="vec2")
    radius: float = param(None, "m", "true cylinder radius (required)", kind="float")
    estimated_radius: float | None = param(
        None, "m", "size prior given to size-dependent laws (default: true radius)", kind="float"
    )
    name: str | None = param(None, "", "name in outputs (default obstacle_<n>, 1-based)", kind="str")
    velocity: Vec2 = param(
        (0.0, 0.0),
        "m/s",
        "constant ground velocity [east, north]: the axis is at position + velocity x t (default: standing)",
        kind="vec2",
    )

    @property
    def assumed_radius(self) -> float:
        return self.radius if self.estimated_radius is None else self.estimated_radius

    @property
    def moving(self) -> bool:
        return tuple(self.velocity) != (0.0, 0.0)


SENSOR_MODES = ("geometric", "rendered")

FACES = (4, 6)
RENDERED_RATE_HZ = 5.0  # default sensor rate of the rendered camera (the geometric one runs every control step)
MAX_RESOLUTION = 2048


@dataclass(frozen=True)
class SensorSpec:
    range: float = param(1500.0, "m", "detection range: visible when centre distance <= range")
    slots: int | None = param(None, "", "observation slots for obstacles (default: number of obstacles)", kind="int")
    # Sensor errors (all off by default; noise and dropout draw from their own seeded streams, randomness.py).
    bearing_noise_deg: float = param(0.0, "deg", "std of Gaussian noise added to each measured bearing")
    bearing_bias_deg: float = param(0.0, "deg", "constant offset added to each measured bearing")
    width_noise_deg: float = param(0.0, "deg", "std of Gaussian noise added to each measured width (clipped at 0)")
    width_bias_deg: float = param(0.0, "deg", "constant offset added to each measured width (clipped at 0)")
    latency_s: float = param(0.0, "s", "measurement age; a whole multiple of sim.control_period_s")
    dropout_prob: float = param(0.0, "", "probability that a visible obstacle is missed in a frame, in [0, 1)")
    size_prior_error_rel: float = param(0.0, "", "relative error of every size prior: r_hat x (1 + this), > -1")
    # The camera (issue 3): the ideal geometric one, or widths and bearings measured from rendered images.
    mode: str = param("geometric", "", "geometric (exact widths) or rendered (a cubemap of MuJoCo cameras)", kind="str")
    resolution: int = param(256, "px", "rendered: pixels per cubemap face side (even)", kind="int")
    faces: int = param(4, "", "rendered: 4 horizon faces or 6 for the full sphere", kind="int")
    rate_hz: float | None = param(
        None,
        "Hz",
        "frames per second (default: every control step for geometric, "
        f"{RENDERED_RATE_HZ:g} Hz for rendered); control period x rate <= 1, "
        "its inverse a whole number",
        kind="float",
    )
    estimator: str | None = param(
        None,
        "",
        "expansion-rate estimator: finite_difference, least_squares, kalman "
        "(default: finite_difference for geometric, least_squares for rendered)",
        kind="str",
    )
    estimator_window_s: float = param(10.0, "s", "least_squares: fit window")
    estimator_process_noise: float = param(
        1e-9, "rad^2/s^3", "kalman: spectral density of the width acceleration noise"
    )
    estimator_width_noise_rad: float | None = param(
        None,
        "rad",
        "kalman: width measurement noise (default: 1/resolution for rendered, 1e-4 for geometric)",
        kind="float",
    )
    # A rolled camera (uav.model = fixed_wing, docs/fixed_wing.md): read along the world horizon with the known bank
    # (what a real system does with its IMU), or read the image's horizon row as if the camera were level.
    roll_compensation: bool = param(
        True,
        "",
        "fixed_wing: read widths along the world horizon using the known bank "
        "(true) or along the rolled image row (false); the unicycle never rolls",
        kind="bool",
    )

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
        return control_period_s * self.steps_per_frame(control_period_s)

    def steps_per_frame(self, control_period_s: float) -> int:
        """Control steps per sensor frame."""
        rate = self.rate_hz if self.rate_hz is not None else (RENDERED_RATE_HZ if self.rendered else None)
        return 1 if rate is None else max(1, round(1.0 / (rate * control_period_s)))


@dataclass(frozen=True)
class Actuator:
    max_yaw_accel: float = param(10.0, "rad/s^2", "yaw angular-acceleration limit (actuator ctrlrange)")
    lag_s: float = param(0.0, "s", "first-order lag of the yaw acceleration (MuJoCo filterexact); 0 = none")
    delay_s: float = param(
        0.0, "s", "pure delay of the yaw command (MuJoCo actuator delay); whole multiple of sim.timestep_s; 0 = none"
    )
    max_bank_deg: float | None = param(
        None, "deg", "coordinated-turn limit |psi_dot| <= g tan(bank) / airspeed; default none", kind="float"
    )


TURBULENCE_LEVELS = ("none", "light", "moderate", "severe", "custom")
GUST_SHAPES = ("one_minus_cos", "step", "ramp")


@dataclass(frozen=True)
class Gust:
    start_s: float = param(None, "s", "gust onset time (required)", kind="float")
    duration_s: float = param(
        None, "s", "gust length (required): 1-cos pulse length, step length or ramp rise time", kind="float"
    )
    amplitude: Vec2 = param(None, "m/s", "peak gust velocity [east, north] (required)", kind="vec2")
    shape: str = param(
        "one_minus_cos", "", "one_minus_cos | step | ramp (ramp holds its amplitude afterwards)", kind="str"
    )


@dataclass(frozen=True)
class Wind:
    mean: Vec2 = param((0.0, 0.0), "m/s", "constant wind [east, north]", kind="vec2")
    turbulence: str = param(
        "none", "", "Dryden MIL-F-8785C level: none | light | moderate | severe | custom", kind="str"
    )
    altitude_m: float = param(100.0, "m", "altitude for the low-altitude Dryden scales, in (0, 304.8]")
    sigma_mps: Vec2 | None = param(None, "m/s", "custom turbulence only: [sigma_u, sigma_v]", kind="vec2")
    length_m: Vec2 | None = param(None, "m", "custom turbulence only: [L_u, L_v]", kind="vec2")
    shear_per_s: tuple[Vec2, Vec2] | None = param(
        None, "1/s", "linear shear: wind += G @ position, G = [[dWe/dx, dWe/dy], [dWn/dx, dWn/dy]]", kind="mat2"
    )
    gusts: tuple[Gust, ...] = param((), "", "scheduled discrete gusts ([[wind.gusts]])", kind=Gust, many=True)

    @property
    def active(self) -> bool:
        return (
            tuple(self.mean) != (0.0, 0.0)
            or self.turbulence != "none"
            or self.shear_per_s is not None
            or bool(self.gusts)
        )


@dataclass(frozen=True)
class Sim:
    timestep_s: float = param(0.01, "s", "MuJoCo physics timestep")
    control_period_s: float = param(0.05, "s", "sensor and steering period; a whole multiple of timestep_s")
    time_limit_s: float | None = param(None, "s", "episode time limit (default: 3 x straight-line time)", kind="float")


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
        named = tuple(
            o if o.name is not None else replace(o, name=f"obstacle_{i + 1}") for i, o in enumerate(self.obstacles)
        )
        object.__setattr__(self, "obstacles", named)
        _validate(self)

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        """Every obstacle's name: `__post_init__` names the unnamed ones obstacle_<n>, so none is None."""
        return tuple(cast(str, o.name) for o in self.obstacles)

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


def _validate(s: Scenario) -> None:
    name("name", s.name)
    u = s.uav
    vec2("uav.start", u.start)
    number("uav.heading_deg", u.heading_deg, "deg")
    positive("uav.speed", u.speed, "m/s")
    positive("uav.radius", u.radius, "m")
    positive("uav.safety_radius", u.safety_radius, "m")
    if u.safety_radius < u.radius:
        raise ValidationError("uav.safety_radius", u.safety_radius, f"must be >= uav.radius = {u.radius} m")
    if s.goal.position is None:
        raise ValidationError("goal.position", None, "required: [goal] position = [x, y] in m")
    vec2("goal.position", s.goal.position)
    positive("goal.radius", s.goal.radius, "m")
    if s.straight_line_m <= s.goal.radius:
        raise ValidationError(
            "goal.position",
            list(s.goal.position),
            f"must be farther than goal.radius = {s.goal.radius} m from uav.start",
        )
    positive("sensor.range", s.sensor.range, "m")
    if s.sensor.slots is not None:
        if isinstance(s.sensor.slots, bool) or not isinstance(s.sensor.slots, int):
            raise ValidationError("sensor.slots", s.sensor.slots, "must be an integer")
        if s.sensor.slots < max(1, len(s.obstacles)):
            raise ValidationError(
                "sensor.slots", s.sensor.slots, f"must be >= the number of obstacles ({len(s.obstacles)}) and >= 1"
            )
    positive("actuator.max_yaw_accel", s.actuator.max_yaw_accel, "rad/s^2")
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
        vec2(f"{where}.position", o.position)
        vec2(f"{where}.velocity", o.velocity, "m/s")
        positive(f"{where}.radius", o.radius, "m")
        if o.estimated_radius is not None:
            positive(f"{where}.estimated_radius", o.estimated_radius, "m")
        obstacle_name = name(f"{where}.name", o.name)
        if obstacle_name in seen:
            raise ValidationError(f"{where}.name", obstacle_name, "must be unique among obstacles")
        seen.add(obstacle_name)
        if math.dist(o.position, u.start) <= o.radius + u.radius:
            raise ValidationError(
                f"{where}.position",
                list(o.position),
                f"overlaps the UAV at uav.start = {list(u.start)}: centre distance must exceed "
                f"radius + uav.radius = {o.radius + u.radius} m",
            )
        # A moving obstacle may cross the goal later; at the start it must not sit on it.
        if math.dist(o.position, s.goal.position) <= o.radius + u.radius:
            raise ValidationError(
                f"{where}.position",
                list(o.position),
                f"the goal {list(s.goal.position)} lies inside it: centre distance must exceed "
                f"radius + uav.radius = {o.radius + u.radius} m",
            )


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
                raise ValidationError(
                    f"uav.{key}",
                    getattr(u, key),
                    "only for uav.model = 'fixed_wing' (the unicycle does not bank; its "
                    "coordinated-turn limit is actuator.max_bank_deg)",
                )
        return
    if u.max_bank_deg is not None and not 0.0 < number("uav.max_bank_deg", u.max_bank_deg, "deg") < 90.0:
        raise ValidationError("uav.max_bank_deg", u.max_bank_deg, "must be in (0, 90) deg")
    if u.roll_time_constant_s is not None:
        nonnegative("uav.roll_time_constant_s", u.roll_time_constant_s, "s")
    if u.max_roll_rate_deg_s is not None:
        positive("uav.max_roll_rate_deg_s", u.max_roll_rate_deg_s, "deg/s")
    if a.max_bank_deg is not None:
        raise ValidationError(
            "actuator.max_bank_deg",
            a.max_bank_deg,
            "not with uav.model = 'fixed_wing': its bank is a state, limited by uav.max_bank_deg",
        )
    if a.lag_s != 0.0:
        raise ValidationError(
            "actuator.lag_s",
            a.lag_s,
            "must be 0 with uav.model = 'fixed_wing': its lag is the roll response (uav.roll_time_constant_s)",
        )


def _validate_camera(c: SensorSpec, control_period_s: float) -> None:
    if c.mode not in SENSOR_MODES:
        raise unknown_choice("sensor.mode", c.mode, SENSOR_MODES)
    if isinstance(c.resolution, bool) or not isinstance(c.resolution, int):
        raise ValidationError("sensor.resolution", c.resolution, "must be an integer (px per face side)")
    if not 16 <= c.resolution <= MAX_RESOLUTION or c.resolution % 2:
        raise ValidationError(
            "sensor.resolution", c.resolution, f"must be an even number of px from 16 to {MAX_RESOLUTION}"
        )
    if isinstance(c.faces, bool) or c.faces not in FACES:
        raise ValidationError("sensor.faces", c.faces, "must be one of: 4, 6")
    if c.rate_hz is not None:
        rate = positive("sensor.rate_hz", c.rate_hz, "Hz")
        k = 1.0 / (rate * control_period_s)
        if k < 1.0 - 1e-9 or abs(k - round(k)) > 1e-6 * k:
            raise ValidationError(
                "sensor.rate_hz",
                c.rate_hz,
                f"must be the control rate {1.0 / control_period_s:g} Hz divided by a whole number "
                f"(sim.control_period_s = {control_period_s} s)",
            )
    if c.estimator is not None and c.estimator not in ESTIMATORS:
        raise unknown_choice("sensor.estimator", c.estimator, ESTIMATORS)
    positive("sensor.estimator_window_s", c.estimator_window_s, "s")
    positive("sensor.estimator_process_noise", c.estimator_process_noise, "rad^2/s^3")
    if c.estimator_width_noise_rad is not None:
        positive("sensor.estimator_width_noise_rad", c.estimator_width_noise_rad, "rad")


def _validate_sim(sim: Sim) -> None:
    dt = positive("sim.timestep_s", sim.timestep_s, "s")
    period = positive("sim.control_period_s", sim.control_period_s, "s")
    k = period / dt
    if k < 1.0 - 1e-9 or abs(k - round(k)) > 1e-9 * k:
        raise ValidationError(
            "sim.control_period_s", sim.control_period_s, f"must be a whole multiple (>= 1) of sim.timestep_s = {dt} s"
        )
    if sim.time_limit_s is not None:
        positive("sim.time_limit_s", sim.time_limit_s, "s")


def _validate_disturbances(s: Scenario) -> None:
    if isinstance(s.seed, bool) or not isinstance(s.seed, int) or s.seed < 0:
        raise ValidationError("seed", s.seed, "must be an integer >= 0")
    a, sen, dt = s.actuator, s.sensor, s.sim.timestep_s
    nonnegative("actuator.lag_s", a.lag_s, "s")
    whole_multiple("actuator.delay_s", nonnegative("actuator.delay_s", a.delay_s, "s"), dt, "sim.timestep_s")
    if a.max_bank_deg is not None and not 0.0 < number("actuator.max_bank_deg", a.max_bank_deg, "deg") < 90.0:
        raise ValidationError("actuator.max_bank_deg", a.max_bank_deg, "must be in (0, 90) deg")
    for key in ("bearing_noise_deg", "width_noise_deg"):
        nonnegative(f"sensor.{key}", getattr(sen, key), "deg")
    for key in ("bearing_bias_deg", "width_bias_deg"):
        number(f"sensor.{key}", getattr(sen, key), "deg")
    whole_multiple(
        "sensor.latency_s",
        nonnegative("sensor.latency_s", sen.latency_s, "s"),
        s.sim.control_period_s,
        "sim.control_period_s",
    )
    if not 0.0 <= number("sensor.dropout_prob", sen.dropout_prob) < 1.0:
        raise ValidationError("sensor.dropout_prob", sen.dropout_prob, "must be in [0, 1)")
    if number("sensor.size_prior_error_rel", sen.size_prior_error_rel) <= -1.0:
        raise ValidationError(
            "sensor.size_prior_error_rel", sen.size_prior_error_rel, "must be > -1 (the size prior must stay positive)"
        )
    w = s.wind
    vec2("wind.mean", w.mean, "m/s")
    if w.turbulence not in TURBULENCE_LEVELS:
        raise ValidationError("wind.turbulence", w.turbulence, "must be one of: " + ", ".join(TURBULENCE_LEVELS))
    altitude = positive("wind.altitude_m", w.altitude_m, "m")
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
        for i, x in enumerate(vec2("wind.sigma_mps", w.sigma_mps, "m/s")):
            positive(f"wind.sigma_mps[{i}]", x, "m/s")
        for i, x in enumerate(vec2("wind.length_m", w.length_m, "m")):
            positive(f"wind.length_m[{i}]", x, "m")
    if w.shear_per_s is not None:
        mat2("wind.shear_per_s", w.shear_per_s, "1/s")
    for i, g in enumerate(w.gusts):
        where = f"wind.gusts[{i}]"
        for key in ("start_s", "duration_s", "amplitude"):
            if getattr(g, key) is None:
                raise ValidationError(f"{where}.{key}", None, "required: start_s, duration_s (s), amplitude [m/s]")
        nonnegative(f"{where}.start_s", g.start_s, "s")
        positive(f"{where}.duration_s", g.duration_s, "s")
        vec2(f"{where}.amplitude", g.amplitude, "m/s")
        if g.shape not in GUST_SHAPES:
            raise ValidationError(f"{where}.shape", g.shape, "must be one of: " + ", ".join(GUST_SHAPES))


# ---------------------------------------------------------------------------------------------------- TOML

# The tables of a scenario file, by section name.
SECTIONS = {"uav": Uav, "goal": Goal, "sensor": SensorSpec, "actuator": Actuator, "sim": Sim, "wind": Wind}


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Build and validate a scenario from parsed TOML (a plain dict). Unknown keys at any level are errors."""
    top = {"name", "seed", "obstacles", *SECTIONS}
    for key in data:
        if key not in top:
            raise unknown_key("", key, top)
    if "goal" not in data:
        raise ValidationError("goal", None, "required section missing: [goal] with position = [x, y] in m")
    kwargs: dict[str, Any] = {k: from_mapping(cls, data[k], k) for k, cls in SECTIONS.items() if k in data}
    if "name" in data:
        if not isinstance(data["name"], str):
            raise ValidationError("name", data["name"], "must be a string")
        kwargs["name"] = data["name"]
    if "seed" in data:
        kwargs["seed"] = integer("seed", data["seed"])
    raw = data.get("obstacles", [])
    if not isinstance(raw, list):
        raise ValidationError("obstacles", raw, "must be an array of tables ([[obstacles]])")
    kwargs["obstacles"] = tuple(from_mapping(Obstacle, o, f"obstacles[{i}]") for i, o in enumerate(raw))
    return Scenario(**kwargs)


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file. Without a `name` key the name is `name_from_file` of the file."""
    path = Path(path)
    data = read_toml(path, "scenario file")
    data.setdefault("name", name_from_file(path, "scenario"))
    try:
        return scenario_from_dict(data)
    except ValidationError as exc:
        raise ValidationError(exc.field, exc.value, f"{exc.allowed} (in {path})") from None
