"""A big world: a forest of cylinders, uniform in a square, written as a scenario file.

`python -m tasks.forest [--count 2000] [--seed 0] [--range 200] [--out tasks/scenarios/forest_2000.toml]` writes
the scenario TOML that `python -m tasks.run --scenario FILE` flies; `tasks/scenarios/forest_2000.toml` is its
default output, committed (tests/test_big_world.py checks the file is what this module writes).

The forest: `count` cylinders with centres uniform in a `side_m` x `side_m` square and radii uniform in
[radius_min_m, radius_max_m], no surface within `clear_m` of the start or the goal (rejection). The course runs
east through the square's middle from (0, 0) to (length_m, 0), `(side_m - length_m) / 2` inside its west and east
edges. The paper's UAV (0.9 m/s, radius 5 m, safety radius 15 m) and a 5 m goal radius (at 0.9 m/s a 1 m goal can
be missed and orbited). The goal is reachable: `reachable` floods the free space on a grid (a cell is free when
its whole square is farther than r_i + the UAV radius from every centre) and finds a path; `build` raises if the
draw has none.

The camera's `range` is 200 m by default: a forest hides what stands farther away (the geometric camera sees
through trunks, so the range is what bounds what it reports). It also bounds what the record stores per obstacle
(uav_mj/outputs/record.py: an obstacle's series are kept only while it is in range or reported): with the paper's
1500 m, every obstacle of this forest is in range all the time.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tasks.cli import Parser, command
from uav_mj.errors import InputError
from uav_mj.scenario import Goal, Obstacle, Scenario, SensorSpec, Sim, Uav

DEFAULT_OUT = Path(__file__).parent / "scenarios" / "forest_2000.toml"
FOREST_STREAM = 0xF0E5  # spawn key of the forest's positions (tasks.generators uses 0x5CE7)


def build(
    count: int = 2000,
    seed: int = 0,
    side_m: float = 2000.0,
    length_m: float = 1800.0,
    radius_min_m: float = 2.0,
    radius_max_m: float = 6.0,
    clear_m: float = 50.0,
    range_m: float = 200.0,
    name: str | None = None,
) -> Scenario:
    """The forest for this seed (the same numbers on every machine: numpy's PCG64 and uniform draws)."""
    if not 0 < count <= 100_000 or not 0 < length_m < side_m or not 0 < radius_min_m <= radius_max_m:
        raise InputError(
            f"forest: need 0 < count <= 100000, 0 < length_m < side_m, 0 < radius_min_m <= "
            f"radius_max_m (got {count}, {length_m}, {side_m}, {radius_min_m}, {radius_max_m})"
        )
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy=seed, spawn_key=(FOREST_STREAM,))))
    x0, half = length_m / 2.0 - side_m / 2.0, side_m / 2.0
    start, goal = np.zeros(2), np.array([length_m, 0.0])
    obstacles: list[Obstacle] = []
    while len(obstacles) < count:
        r = float(rng.uniform(radius_min_m, radius_max_m))
        xy = np.array([rng.uniform(x0, x0 + side_m), rng.uniform(-half, half)])
        if min(math.dist(xy, start), math.dist(xy, goal)) - r <= clear_m:
            continue  # redrawn: the clear zones keep the start and the goal free
        obstacles.append(
            Obstacle(
                position=(round(float(xy[0]), 3), round(float(xy[1]), 3)),
                radius=round(r, 3),
                name=f"t{len(obstacles) + 1}",
            )
        )
    scenario = Scenario(
        name=name or f"forest_{count}",
        goal=Goal(position=(length_m, 0.0), radius=5.0),
        uav=Uav(),
        obstacles=tuple(obstacles),
        sensor=SensorSpec(range=range_m),
        sim=Sim(),
        seed=0,
    )
    if not reachable(scenario):
        raise InputError(f"forest: seed {seed} leaves no free path from the start to the goal; try another seed")
    return scenario


def reachable(scenario: Scenario, cell_m: float = 2.0) -> bool:
    """Whether a body of the UAV's radius can get from the start to the goal between the standing cylinders:
    a flood fill of the free cells of a grid over the scene (a cell is free when every point of it is farther than
    r_i + the UAV radius from every centre: conservative, so True means a path exists)."""
    from scipy import ndimage  # scipy comes with dm_control

    u = scenario.uav
    pts = np.array([o.position for o in scenario.obstacles] + [u.start, scenario.goal.position], dtype=float)
    lo, hi = pts.min(axis=0) - 20.0, pts.max(axis=0) + 20.0
    nx, ny = np.ceil((hi - lo) / cell_m).astype(int) + 1
    blocked = np.zeros((nx, ny), dtype=bool)
    slack = cell_m * math.sqrt(0.5)  # centre of a cell to its corners
    for o in scenario.obstacles:
        reach = o.radius + u.radius + slack
        c = (np.asarray(o.position) - lo) / cell_m
        i0, i1 = max(0, int(c[0] - reach / cell_m) - 1), min(nx, int(c[0] + reach / cell_m) + 2)
        j0, j1 = max(0, int(c[1] - reach / cell_m) - 1), min(ny, int(c[1] + reach / cell_m) + 2)
        gx = lo[0] + cell_m * np.arange(i0, i1)[:, None] - o.position[0]
        gy = lo[1] + cell_m * np.arange(j0, j1)[None, :] - o.position[1]
        blocked[i0:i1, j0:j1] |= np.hypot(gx, gy) <= reach
    labels, _ = ndimage.label(~blocked)
    a = tuple(np.round((np.asarray(u.start) - lo) / cell_m).astype(int))
    b = tuple(np.round((np.asarray(scenario.goal.position) - lo) / cell_m).astype(int))
    return bool(labels[a] and labels[a] == labels[b])


def to_toml(scenario: Scenario, header: str = "") -> str:
    """The scenario file of a forest (what `build` sets; every other key at its default)."""
    u, g, s = scenario.uav, scenario.goal, scenario.sensor
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    lines += [
        f'name = "{scenario.name}"',
        "",
        "[uav]",
        f"start = [{u.start[0]!r}, {u.start[1]!r}]",
        f"speed = {u.speed!r}",
        "",
        "[goal]",
        f"position = [{g.position[0]!r}, {g.position[1]!r}]",
        f"radius = {g.radius!r}",
        "",
        "[sensor]",
        f"range = {s.range!r}",
        "",
    ]
    for o in scenario.obstacles:
        lines.append(
            f'[[obstacles]]\nname = "{o.name}"\nposition = [{o.position[0]!r}, {o.position[1]!r}]\n'
            f"radius = {o.radius!r}"
        )
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m tasks.forest", description=__doc__.split("\n\n")[0])
    p.add_argument("--count", type=int, default=2000, help="cylinders (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="the forest's seed (default 0)")
    p.add_argument("--range", type=float, default=200.0, help="the camera's range in m (default 200)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"the scenario file (default {DEFAULT_OUT})")
    return p


def header(count: int, seed: int, range_m: float) -> str:
    return (
        f"A forest of {count} cylinders, uniform in a 2 km x 2 km square, radii 2-6 m, the goal reachable.\n"
        f"Written by: python -m tasks.forest --count {count} --seed {seed} --range {range_m:g}\n"
        "(tasks/forest.py says how it is drawn). Fly it with: python -m tasks.run --scenario THIS_FILE"
    )


@command
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    scenario = build(args.count, args.seed, range_m=args.range)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(to_toml(scenario, header(args.count, args.seed, args.range)), encoding="utf-8")
    print(f"{args.out}: {len(scenario.obstacles)} cylinders, {scenario.straight_line_m:g} m from start to goal")
    return 0


if __name__ == "__main__":
    sys.exit(main())
