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

from uav_mj.errors import InputError, ValidationError, unknown_key

Vec2 = tuple[float, float]


def _f(default: Any, unit: str, doc: str, kind: str = "float") -> Any:
    return field(default=default, metadata={"unit": unit, "doc": doc, "kind": kind})


@dataclass(frozen=True)
class Uav:
    start: Vec2 = _f((0.0, 0.0), "m", "start position (x east, y north)", "vec2")
    heading_deg: float = _f(0.0, "deg", "initial heading, counter-clockwise from east")
    speed: float = _f(0.9, "m/s", "airspeed held by the servos (paper Table 2: 0.9)")
    radius: float = _f(5.0, "m", "body size: collision when centre distance <= obstacle radius + this")
    safety_radius: float = _f(15.0, "m", "safety zone: violated when clearance to an obstacle surface < this")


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

    @property
    def assumed_radius(self) -> float:
        return self.radius if self.estimated_radius is None else self.estimated_radius


@dataclass(frozen=True)
class SensorSpec:
    range: float = _f(1500.0, "m", "detection range: visible when centre distance <= range")
    slots: int | None = _f(None, "", "observation slots for obstacles (default: number of obstacles)", "int?")


@dataclass(frozen=True)
class Actuator:
    max_yaw_accel: float = _f(10.0, "rad/s^2", "yaw angular-acceleration limit (actuator ctrlrange)")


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


def _vec2(where: str, value: object) -> Vec2:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValidationError(where, value, "must be two finite numbers [x, y] in m")
    return (_number(f"{where}[0]", value[0], "m"), _number(f"{where}[1]", value[1], "m"))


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
    seen: set[str] = set()
    for i, o in enumerate(s.obstacles):
        where = f"obstacles[{i}]"
        if o.position is None:
            raise ValidationError(f"{where}.position", None, "required: position = [x, y] in m")
        if o.radius is None:
            raise ValidationError(f"{where}.radius", None, "required: radius in m")
        _vec2(f"{where}.position", o.position)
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
        if math.dist(o.position, s.goal.position) <= o.radius + u.radius:
            raise ValidationError(f"{where}.position", list(o.position),
                                  f"the goal {list(s.goal.position)} lies inside it: centre distance must exceed "
                                  f"radius + uav.radius = {o.radius + u.radius} m")


def _validate_sim(sim: Sim) -> None:
    dt = _positive("sim.timestep_s", sim.timestep_s, "s")
    period = _positive("sim.control_period_s", sim.control_period_s, "s")
    k = period / dt
    if k < 1.0 - 1e-9 or abs(k - round(k)) > 1e-9 * k:
        raise ValidationError("sim.control_period_s", sim.control_period_s,
                              f"must be a whole multiple (>= 1) of sim.timestep_s = {dt} s")
    if sim.time_limit_s is not None:
        _positive("sim.time_limit_s", sim.time_limit_s, "s")


# ---------------------------------------------------------------------------------------------------- TOML

_SECTIONS = {"uav": Uav, "goal": Goal, "sensor": SensorSpec, "actuator": Actuator, "sim": Sim}


def _typed(where: str, kind: str, value: object) -> object:
    """Convert a TOML value by the field's declared kind; ranges are checked later by `_validate`."""
    if kind.endswith("?"):
        kind = kind[:-1]
    if kind == "float":
        return _number(where, value)
    if kind == "vec2":
        return _vec2(where, value)
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValidationError(where, value, "must be an integer")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ValidationError(where, value, "must be a string")
        return value
    raise AssertionError(f"unhandled field kind {kind!r}")  # a programming error, not bad input


def _section(where: str, cls: type, data: object) -> Any:
    if not isinstance(data, dict):
        raise ValidationError(where, data, f"must be a table ([{where}])")
    known = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in known:
            raise unknown_key(where, key, known)
    return cls(**{k: _typed(f"{where}.{k}", known[k].metadata["kind"], v) for k, v in data.items()})


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Build and validate a scenario from parsed TOML (a plain dict). Unknown keys at any level are errors."""
    top = {"name", "obstacles", *_SECTIONS}
    for key in data:
        if key not in top:
            raise unknown_key("", key, top)
    if "goal" not in data:
        raise ValidationError("goal", None, "required section missing: [goal] with position = [x, y] in m")
    kwargs: dict[str, Any] = {k: _section(k, cls, data[k]) for k, cls in _SECTIONS.items() if k in data}
    if "name" in data:
        kwargs["name"] = _typed("name", "str", data["name"])
    raw = data.get("obstacles", [])
    if not isinstance(raw, list):
        raise ValidationError("obstacles", raw, "must be an array of tables ([[obstacles]])")
    kwargs["obstacles"] = tuple(_section(f"obstacles[{i}]", Obstacle, o) for i, o in enumerate(raw))
    return Scenario(**kwargs)


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file. The scenario's name defaults to the file's stem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"scenario file {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"scenario file {str(path)!r} cannot be read: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"scenario file {str(path)!r} is not valid TOML: {exc}") from None
    data.setdefault("name", path.stem)
    try:
        return scenario_from_dict(data)
    except ValidationError as exc:
        raise ValidationError(exc.field, exc.value, f"{exc.allowed} (in {path})") from None
