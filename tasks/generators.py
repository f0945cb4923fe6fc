"""Scenario generators: seeded families of scenarios, declared like the fixed tasks.

A generator is a frozen `Params` dataclass (every field with a unit and a meaning) and a `build(params, rng, name)`
function. `generate(kind, params, seed)` draws one scenario: the scenario depends only on (kind, params, seed) —
never on the steering law — so every law in a campaign flies exactly the same scenarios (common random numbers).
The scenario stream is `SeedSequence(seed, spawn_key=(SCENARIO_STREAM,))`, a key of its own, so it never
collides with the per-episode disturbance and noise streams.

Defaults keep campaigns cheap and are NOT the paper's: a 300 m course at 3 m/s with a 5 m goal radius (the paper:
1000 m, 0.9 m/s, 1 m); an episode then takes ~0.1-0.5 s of CPU. The laws' gains were tuned at 0.9 m/s and the
expansion-rate term grows with speed. `length_m`, `speed`, `goal_radius_m` and every geometric parameter are
overridable (`paper_jitter` keeps the paper's course and goal).

Kinds:
- `random_field`   Poisson cylinder field in the corridor between start and goal, clear zones around both.
- `paper_jitter`   the paper's three scenarios with the obstacles' positions and radii jittered.
- `head_on`        one cylinder on the start-goal line (constant bearing, a collision course without avoidance).
- `gap`            two cylinders leaving a gap of a given surface-to-surface width across the start-goal line.
- `goal_behind`    the goal directly behind a cylinder, at a given standoff.
- `moving_cylinders` cylinders at constant velocity, each on a collision course: it crosses the start-goal line at
                   the point and time the UAV, flying straight, would reach it (to within a given miss distance).
- `boolean_field`  a homogeneous Poisson field with no cleared zones (the Boolean model of the closed-form check):
                   cylinders covering the start are removed, which is conditioning on an uncovered start.
- `moving_field`   a homogeneous Poisson field of cylinders moving at one speed in uniformly random directions,
                   flown for a fixed time (the kinetic-rate check).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from uav_mj.errors import ValidationError, unknown_choice
from uav_mj.params import fraction, from_mapping, nonnegative, ordered, param, positive
from uav_mj.params import listing as params_listing
from uav_mj.scenario import Goal, Obstacle, Scenario, Sim, Uav

UAV_RADIUS_M = Uav().radius

MAX_EXPECTED_OBSTACLES = 2000
SCENARIO_STREAM = 0x5CE7  # spawn key of the scenario-variation stream (disturbance streams use small keys)


def scenario_rng(seed: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy=seed, spawn_key=(SCENARIO_STREAM,))))


@dataclass(frozen=True)
class Course:
    """Shared by every generator: a straight course from (0, 0) east to (length_m, 0)."""

    length_m: float = param(300.0, "m", "start-to-goal distance (start (0, 0), goal (length_m, 0))")
    speed: float = param(3.0, "m/s", "airspeed (paper: 0.9; 3 keeps campaigns cheap)")
    goal_radius_m: float = param(
        5.0,
        "m",
        "goal reached within this distance (paper: 1; at 3 m/s a UAV that "
        "misses a 1 m goal can orbit it until the time limit)",
    )

    def __post_init__(self) -> None:
        positive("speed", self.speed), positive("length_m", self.length_m)
        positive("goal_radius_m", self.goal_radius_m)
        if self.length_m <= 2 * self.goal_radius_m:
            raise ValidationError(
                "length_m", self.length_m, f"must exceed 2 x goal_radius_m = {2 * self.goal_radius_m} m"
            )


@dataclass(frozen=True)
class RandomField(Course):
    density_per_km2: float = param(100.0, "1/km^2", "expected obstacle centres per km^2 of the field rectangle")
    radius_min_m: float = param(5.0, "m", "smallest cylinder radius (uniform between min and max)")
    radius_max_m: float = param(20.0, "m", "largest cylinder radius")
    half_width_m: float = param(150.0, "m", "field rectangle: x in [0, length_m], |y| <= half_width_m")
    clear_radius_m: float = param(60.0, "m", "no obstacle surface within this distance of the start or the goal")
    estimated_radius_m: float | None = param(
        None, "m", "size prior given to every obstacle (default: the true radius)", kind="float"
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        nonnegative("density_per_km2", self.density_per_km2)
        positive("radius_min_m", self.radius_min_m), positive("half_width_m", self.half_width_m)
        ordered(self, "radius_min_m", "radius_max_m")
        if self.clear_radius_m < UAV_RADIUS_M:
            raise ValidationError("clear_radius_m", self.clear_radius_m, f"must be >= the UAV radius {UAV_RADIUS_M} m")
        if self.clear_radius_m + self.radius_max_m >= min(self.half_width_m, self.length_m / 2.0) * 0.9:
            raise ValidationError(
                "clear_radius_m",
                self.clear_radius_m,
                "clear_radius_m + radius_max_m must be < 0.9 x min(half_width_m, length_m / 2)",
            )
        if self.estimated_radius_m is not None:
            positive("estimated_radius_m", self.estimated_radius_m)
        if self.density_per_km2 * self.length_m * 2 * self.half_width_m * 1e-6 > MAX_EXPECTED_OBSTACLES:
            raise ValidationError(
                "density_per_km2", self.density_per_km2, f"gives > {MAX_EXPECTED_OBSTACLES} expected obstacles"
            )


@dataclass(frozen=True)
class PaperJitter:
    base: str = param("two_obstacles", "", "paper scenario", choices=("single_obstacle", "two_obstacles", "size_error"))
    position_jitter_m: float = param(10.0, "m", "each obstacle centre moves by N(0, sigma^2) per axis")
    radius_jitter: float = param(0.1, "", "each radius scales by U(1 - j, 1 + j); the size prior scales with it")
    speed: float = param(0.9, "m/s", "airspeed (paper: 0.9); the course is the paper's 1000 m")

    def __post_init__(self) -> None:
        positive("speed", self.speed)
        if not 0.0 <= nonnegative("position_jitter_m", self.position_jitter_m) <= 50.0:
            raise ValidationError("position_jitter_m", self.position_jitter_m, "must be <= 50 m")
        if not 0.0 <= self.radius_jitter < 0.5:
            raise ValidationError("radius_jitter", self.radius_jitter, "must be in [0, 0.5)")


@dataclass(frozen=True)
class HeadOn(Course):
    radius_min_m: float = param(10.0, "m", "cylinder radius, uniform in [min, max]")
    radius_max_m: float = param(20.0, "m", "")
    at_min: float = param(0.4, "", "obstacle position along the course, fraction in [at_min, at_max]")
    at_max: float = param(0.6, "", "")
    offset_max_m: float = param(1.0, "m", "lateral offset from the line, uniform in [-offset_max_m, offset_max_m]")

    def __post_init__(self) -> None:
        super().__post_init__()
        positive("radius_min_m", self.radius_min_m)
        ordered(self, "radius_min_m", "radius_max_m")
        nonnegative("offset_max_m", self.offset_max_m)
        fraction("at_min", self.at_min)
        fraction("at_max", self.at_max)
        ordered(self, "at_min", "at_max")
        room = self.radius_max_m + UAV_RADIUS_M + 1.0
        if self.at_min * self.length_m <= room or (1 - self.at_max) * self.length_m <= room:
            raise ValidationError("at_min", self.at_min, "puts the obstacle on the start or the goal for this length_m")


@dataclass(frozen=True)
class Gap(Course):
    gap_m: float = param(60.0, "m", "surface-to-surface width of the gap between the two cylinders")
    radius_m: float = param(15.0, "m", "radius of both cylinders")
    at: float = param(0.5, "", "gap position along the course (fraction)")
    offset_max_m: float = param(10.0, "m", "gap centre's lateral offset, uniform in [-offset_max_m, offset_max_m]")

    def __post_init__(self) -> None:
        super().__post_init__()
        positive("gap_m", self.gap_m), positive("radius_m", self.radius_m), fraction("at", self.at)
        nonnegative("offset_max_m", self.offset_max_m)
        if min(self.at, 1 - self.at) * self.length_m <= self.radius_m + UAV_RADIUS_M + 1.0:
            raise ValidationError("at", self.at, "puts a post on the start or the goal for this length_m")


@dataclass(frozen=True)
class GoalBehind(Course):
    radius_min_m: float = param(10.0, "m", "cylinder radius, uniform in [min, max]")
    radius_max_m: float = param(20.0, "m", "")
    standoff_m: float = param(60.0, "m", "goal to obstacle-surface distance, along the line")
    offset_max_m: float = param(1.0, "m", "lateral offset of the obstacle, uniform in [-offset_max_m, offset_max_m]")

    def __post_init__(self) -> None:
        super().__post_init__()
        positive("radius_min_m", self.radius_min_m)
        ordered(self, "radius_min_m", "radius_max_m")
        nonnegative("offset_max_m", self.offset_max_m)
        if self.standoff_m <= UAV_RADIUS_M + self.goal_radius_m:
            raise ValidationError(
                "standoff_m",
                self.standoff_m,
                f"must exceed the UAV radius + goal_radius_m ({UAV_RADIUS_M + self.goal_radius_m} m)",
            )
        if self.length_m - self.standoff_m - 2 * self.radius_max_m <= UAV_RADIUS_M + 1.0:
            raise ValidationError("standoff_m", self.standoff_m, "puts the obstacle on the start for this length_m")


@dataclass(frozen=True)
class MovingCylinders(Course):
    count: float = param(1.0, "", "number of moving cylinders (a whole number, 1 to 20)")
    radius_min_m: float = param(5.0, "m", "cylinder radius, uniform in [min, max]")
    radius_max_m: float = param(15.0, "m", "")
    speed_min_mps: float = param(0.5, "m/s", "cylinder ground speed, uniform in [min, max]")
    speed_max_mps: float = param(2.0, "m/s", "")
    crossing_min_deg: float = param(
        45.0,
        "deg",
        "angle between the cylinder's velocity and the course, uniform in "
        "[min, max], from the left or the right (90: square crossing, 180: "
        "head-on, 0: the UAV overtakes)",
    )
    crossing_max_deg: float = param(135.0, "deg", "")
    at_min: float = param(0.3, "", "encounter point along the course, fraction in [at_min, at_max]")
    at_max: float = param(0.7, "", "")
    miss_max_m: float = param(5.0, "m", "the cylinder's axis passes the encounter point within this distance (uniform)")
    clear_radius_m: float = param(
        30.0, "m", "no cylinder surface within this distance of the start or the goal at t = 0"
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.count != int(self.count) or not 1 <= self.count <= 20:
            raise ValidationError("count", self.count, "must be a whole number from 1 to 20")
        positive("radius_min_m", self.radius_min_m)
        ordered(self, "radius_min_m", "radius_max_m")
        positive("speed_min_mps", self.speed_min_mps)
        ordered(self, "speed_min_mps", "speed_max_mps")
        if not 0.0 <= self.crossing_min_deg <= self.crossing_max_deg <= 180.0:
            raise ValidationError(
                "crossing_min_deg",
                self.crossing_min_deg,
                "must satisfy 0 <= crossing_min_deg <= crossing_max_deg <= 180",
            )
        fraction("at_min", self.at_min)
        fraction("at_max", self.at_max)
        ordered(self, "at_min", "at_max")
        nonnegative("miss_max_m", self.miss_max_m)
        if self.clear_radius_m < UAV_RADIUS_M:
            raise ValidationError("clear_radius_m", self.clear_radius_m, f"must be >= the UAV radius {UAV_RADIUS_M} m")


@dataclass(frozen=True)
class BooleanField:
    field_m: float = param(
        150.0,
        "m",
        "L: the flight length the formula covers (the field is homogeneous within reach "
        "of the course's first field_m; the goal lies beyond the field)",
    )
    speed: float = param(3.0, "m/s", "airspeed")
    goal_radius_m: float = param(5.0, "m", "goal radius")
    density_per_km2: float = param(100.0, "1/km^2", "Poisson intensity of cylinder centres")
    radius_min_m: float = param(5.0, "m", "smallest cylinder radius (uniform between min and max)")
    radius_max_m: float = param(20.0, "m", "largest cylinder radius")
    half_width_m: float = param(30.0, "m", "field half-width across the course (>= radius_max_m + the UAV radius)")

    def __post_init__(self) -> None:
        _check_poisson(self)
        positive("field_m", self.field_m)
        if self.half_width_m < self.radius_max_m + UAV_RADIUS_M:
            raise ValidationError(
                "half_width_m",
                self.half_width_m,
                f"must be >= radius_max_m + the UAV radius "
                f"= {self.radius_max_m + UAV_RADIUS_M} m (the field must cover every contact)",
            )


@dataclass(frozen=True)
class MovingField:
    window_s: float = param(20.0, "s", "T: the flight time over which contacts are counted (the episode's time limit)")
    speed: float = param(3.0, "m/s", "airspeed V")
    goal_radius_m: float = param(5.0, "m", "goal radius (the goal lies beyond the field: flights end at the limit)")
    density_per_km2: float = param(100.0, "1/km^2", "Poisson intensity of cylinder centres at t = 0")
    radius_min_m: float = param(5.0, "m", "smallest cylinder radius (uniform between min and max)")
    radius_max_m: float = param(15.0, "m", "largest cylinder radius")
    mover_speed_mps: float = param(1.0, "m/s", "U: every cylinder's ground speed, in a uniformly random direction")

    def __post_init__(self) -> None:
        positive("window_s", self.window_s), positive("mover_speed_mps", self.mover_speed_mps)
        _check_poisson(self)


def field_extent(p: Any) -> tuple[float, float, float]:
    """(x_min, x_max, half-width) of the region a Boolean or moving field fills: everything that can touch the
    UAV within the formula's length or window, so the field is homogeneous wherever it matters."""
    reach = p.radius_max_m + UAV_RADIUS_M
    if isinstance(p, BooleanField):
        return -reach, p.field_m + reach, p.half_width_m
    travel, drift = p.speed * p.window_s, p.mover_speed_mps * p.window_s
    return -drift - reach, travel + drift + reach, drift + reach


def _poisson_cylinders(p: Any, rng: np.random.Generator, moving: bool) -> list[Obstacle]:
    """A homogeneous marked Poisson process on the field's rectangle; those covering the start (at t = 0) removed."""
    x0, x1, w = field_extent(p)
    n = int(rng.poisson(p.density_per_km2 * 1e-6 * (x1 - x0) * 2.0 * w))
    xy = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(-w, w, n)])
    radius = rng.uniform(p.radius_min_m, p.radius_max_m, n)
    heading = rng.uniform(-math.pi, math.pi, n) if moving else np.zeros(n)
    keep = np.hypot(xy[:, 0], xy[:, 1]) > radius + UAV_RADIUS_M
    obstacles: list[Obstacle] = []
    for i in np.flatnonzero(keep):
        velocity = (
            (p.mover_speed_mps * math.cos(heading[i]), p.mover_speed_mps * math.sin(heading[i]))
            if moving
            else (0.0, 0.0)
        )
        obstacles.append(
            Obstacle(
                position=(float(xy[i, 0]), float(xy[i, 1])),
                radius=float(radius[i]),
                name=f"b{len(obstacles) + 1}",
                velocity=velocity,
            )
        )
    return obstacles


def _build_boolean_field(p: BooleanField, rng: np.random.Generator, name: str) -> Scenario:
    _, x1, _ = field_extent(p)
    goal = Goal(position=(x1 + p.radius_max_m + UAV_RADIUS_M + p.goal_radius_m + 1.0, 0.0), radius=p.goal_radius_m)
    return Scenario(
        name=name, goal=goal, uav=Uav(speed=p.speed), obstacles=tuple(_poisson_cylinders(p, rng, False)), sim=Sim()
    )


def _build_moving_field(p: MovingField, rng: np.random.Generator, name: str) -> Scenario:
    _, x1, _ = field_extent(p)
    goal = Goal(position=(x1 + p.radius_max_m + UAV_RADIUS_M + p.goal_radius_m + 1.0, 0.0), radius=p.goal_radius_m)
    return Scenario(
        name=name,
        goal=goal,
        uav=Uav(speed=p.speed),
        obstacles=tuple(_poisson_cylinders(p, rng, True)),
        sim=Sim(time_limit_s=p.window_s),
    )


def _scenario(name: str, course: Any, obstacles: list[Obstacle]) -> Scenario:
    length = getattr(course, "length_m", 1000.0)
    goal = Goal(position=(float(length), 0.0), radius=float(getattr(course, "goal_radius_m", 1.0)))
    return Scenario(name=name, goal=goal, uav=Uav(speed=float(course.speed)), obstacles=tuple(obstacles), sim=Sim())


def _build_random_field(p: RandomField, rng: np.random.Generator, name: str) -> Scenario:
    area_km2 = p.length_m * 2.0 * p.half_width_m * 1e-6
    n = int(rng.poisson(p.density_per_km2 * area_km2))
    start, goal = np.zeros(2), np.array([p.length_m, 0.0])
    obstacles: list[Obstacle] = []
    for i in range(n):
        r = float(rng.uniform(p.radius_min_m, p.radius_max_m))
        for _ in range(10_000):  # rejection: uniform over the rectangle minus the clear zones
            xy = np.array([rng.uniform(0.0, p.length_m), rng.uniform(-p.half_width_m, p.half_width_m)])
            if min(np.hypot(*(xy - start)), np.hypot(*(xy - goal))) > p.clear_radius_m + r:
                break
        else:  # validation makes this unreachable: the rectangle always has room outside the clear zones
            raise ValidationError("clear_radius_m", p.clear_radius_m, "leaves no room for obstacles in the field")
        obstacles.append(
            Obstacle(
                position=(float(xy[0]), float(xy[1])), radius=r, estimated_radius=p.estimated_radius_m, name=f"c{i + 1}"
            )
        )
    return _scenario(name, p, obstacles)


def _build_paper_jitter(p: PaperJitter, rng: np.random.Generator, name: str) -> Scenario:
    from tasks.paper import SCENARIOS

    base = {s.name: s for s in SCENARIOS}[p.base]
    obstacles: list[Obstacle] = []
    for o in base.obstacles:
        scale = float(rng.uniform(1.0 - p.radius_jitter, 1.0 + p.radius_jitter))
        dx, dy = rng.normal(0.0, p.position_jitter_m, 2) if p.position_jitter_m > 0 else (0.0, 0.0)
        prior = None if o.estimated_radius is None else o.estimated_radius * scale
        obstacles.append(
            Obstacle(
                position=(o.position[0] + float(dx), o.position[1] + float(dy)),
                radius=o.radius * scale,
                estimated_radius=prior,
                name=o.name,
            )
        )
    return _scenario(name, p, obstacles)


def _build_head_on(p: HeadOn, rng: np.random.Generator, name: str) -> Scenario:
    r = float(rng.uniform(p.radius_min_m, p.radius_max_m))
    x = float(rng.uniform(p.at_min, p.at_max)) * p.length_m
    y = float(rng.uniform(-p.offset_max_m, p.offset_max_m))
    return _scenario(name, p, [Obstacle(position=(x, y), radius=r, name="intruder")])


def _build_gap(p: Gap, rng: np.random.Generator, name: str) -> Scenario:
    x = p.at * p.length_m
    c = float(rng.uniform(-p.offset_max_m, p.offset_max_m))
    half = p.gap_m / 2.0 + p.radius_m
    return _scenario(
        name,
        p,
        [
            Obstacle(position=(x, c + half), radius=p.radius_m, name="left_post"),
            Obstacle(position=(x, c - half), radius=p.radius_m, name="right_post"),
        ],
    )


def _build_goal_behind(p: GoalBehind, rng: np.random.Generator, name: str) -> Scenario:
    r = float(rng.uniform(p.radius_min_m, p.radius_max_m))
    x = p.length_m - p.standoff_m - r
    y = float(rng.uniform(-p.offset_max_m, p.offset_max_m))
    return _scenario(name, p, [Obstacle(position=(x, y), radius=r, name="blocker")])


def _build_moving_cylinders(p: MovingCylinders, rng: np.random.Generator, name: str) -> Scenario:
    start, goal = np.zeros(2), np.array([p.length_m, 0.0])
    obstacles: list[Obstacle] = []
    for i in range(int(p.count)):
        r = float(rng.uniform(p.radius_min_m, p.radius_max_m))
        for _ in range(1_000):  # rejection: a cylinder that starts on the start or the goal is redrawn
            x = float(rng.uniform(p.at_min, p.at_max)) * p.length_m
            encounter = np.array([x, float(rng.uniform(-p.miss_max_m, p.miss_max_m))])
            speed = float(rng.uniform(p.speed_min_mps, p.speed_max_mps))
            angle = math.radians(float(rng.uniform(p.crossing_min_deg, p.crossing_max_deg)))
            angle = angle if rng.random() < 0.5 else -angle  # from the right (moving north) or from the left
            velocity = speed * np.array([math.cos(angle), math.sin(angle)])
            xy = encounter - velocity * (x / p.speed)  # there when the UAV, flying straight, arrives
            if min(np.hypot(*(xy - start)), np.hypot(*(xy - goal))) > p.clear_radius_m + r:
                break
        else:
            raise ValidationError(
                "clear_radius_m",
                p.clear_radius_m,
                "leaves no start position for a cylinder on a collision course; widen the "
                "crossing angles or the speed range",
            )
        obstacles.append(
            Obstacle(
                position=(float(xy[0]), float(xy[1])),
                radius=r,
                name=f"m{i + 1}",
                velocity=(float(velocity[0]), float(velocity[1])),
            )
        )
    return _scenario(name, p, obstacles)


def _check_poisson(p: BooleanField | MovingField) -> None:
    """The rules a Boolean and a moving field share (field_extent needs the others checked first)."""
    positive("speed", p.speed), positive("goal_radius_m", p.goal_radius_m)
    positive("radius_min_m", p.radius_min_m)
    ordered(p, "radius_min_m", "radius_max_m")
    nonnegative("density_per_km2", p.density_per_km2)
    x0, x1, w = field_extent(p)
    if p.density_per_km2 * 1e-6 * (x1 - x0) * 2 * w > MAX_EXPECTED_OBSTACLES:
        raise ValidationError(
            "density_per_km2", p.density_per_km2, f"gives > {MAX_EXPECTED_OBSTACLES} expected obstacles"
        )


@dataclass(frozen=True)
class GeneratorKind:
    name: str
    Params: type
    build: Callable[[Any, np.random.Generator, str], Scenario]
    summary: str


GENERATORS: dict[str, GeneratorKind] = {
    g.name: g
    for g in (
        GeneratorKind(
            "random_field",
            RandomField,
            _build_random_field,
            "Poisson field of cylinders between start and goal, clear zones around both",
        ),
        GeneratorKind(
            "paper_jitter",
            PaperJitter,
            _build_paper_jitter,
            "the paper's scenarios with jittered obstacle positions and radii",
        ),
        GeneratorKind("head_on", HeadOn, _build_head_on, "one cylinder on the start-goal line (constant bearing)"),
        GeneratorKind("gap", Gap, _build_gap, "two cylinders with a gap of given width across the line"),
        GeneratorKind("goal_behind", GoalBehind, _build_goal_behind, "the goal directly behind a cylinder"),
        GeneratorKind(
            "moving_cylinders",
            MovingCylinders,
            _build_moving_cylinders,
            "cylinders at constant velocity, each on a collision course with the straight flight",
        ),
        GeneratorKind(
            "boolean_field",
            BooleanField,
            _build_boolean_field,
            "homogeneous Poisson field without cleared zones (the Boolean-model check)",
        ),
        GeneratorKind(
            "moving_field",
            MovingField,
            _build_moving_field,
            "Poisson field of cylinders moving in random directions, flown for a fixed time (kinetic check)",
        ),
    )
}


def get_generator(kind: str) -> GeneratorKind:
    if kind not in GENERATORS:
        raise unknown_choice("generator", kind, GENERATORS)
    return GENERATORS[kind]


def make_params(kind: str, values: dict[str, Any], where: str = "params") -> Any:
    """Strictly typed and checked Params from a plain dict (TOML): errors name the field (`params.speed`)."""
    return from_mapping(get_generator(kind).Params, values, where)


def listing() -> str:
    lines = ["generators (parameters: name = default [unit] meaning):"]
    for g in GENERATORS.values():
        lines.append(f"  {g.name:<18}{g.summary}")
        lines += params_listing(g.Params)
    return "\n".join(lines)


def generate(kind: str, params: Any, seed: int, name: str | None = None) -> Scenario:
    """One scenario of `kind` for `seed` (an integer >= 0); `params` a Params instance or a dict."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValidationError("seed", seed, "must be an integer >= 0")
    g = get_generator(kind)
    if isinstance(params, dict):
        params = make_params(kind, params)
    return g.build(params, scenario_rng(seed), name or f"{kind}_{seed}")
