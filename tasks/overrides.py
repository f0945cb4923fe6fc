"""CLI overrides of a scenario's disturbances: --wind U,V, --turbulence LEVEL, --lag S, --delay S, --seed N.

Each flag replaces one scenario field and the scenario is validated again, so a flag obeys exactly the rules of the
TOML key it stands for; a bad value becomes one line naming the flag, the value and what is allowed.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from dataclasses import replace

from uav_mj.errors import InputError, ValidationError
from uav_mj.scenario import TURBULENCE_LEVELS, Scenario

# The CLI cannot give custom sigma/L; use a scenario file for that.
CLI_TURBULENCE = tuple(level for level in TURBULENCE_LEVELS if level != "custom")


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("disturbances (override the scenario)")
    g.add_argument("--wind", metavar="U,V", help="mean wind [east, north] in m/s, e.g. --wind 0,0.3")
    g.add_argument("--turbulence", metavar="LEVEL", help="Dryden level: " + " | ".join(CLI_TURBULENCE))
    g.add_argument("--lag", metavar="S", help="yaw actuator first-order lag in s (0 = none)")
    g.add_argument("--delay", metavar="S", help="yaw command delay in s, a multiple of the physics timestep")
    g.add_argument("--seed", metavar="N", help="episode seed, an integer >= 0")


def _float(flag: str, text: str, whole: str | None = None) -> float:
    quoted = repr(text if whole is None else whole)
    try:
        x = float(text)
    except ValueError:
        raise InputError(
            f"{flag} {quoted} is invalid: must be {'numbers U,V in m/s' if whole else 'a number'}"
        ) from None
    if not math.isfinite(x):
        raise InputError(f"{flag} {quoted} is invalid: must be finite")
    return x


def apply(scenario: Scenario, args: argparse.Namespace) -> Scenario:
    """The scenario with every given flag applied, in a fixed order, each validated as its TOML key would be."""
    edits: list[tuple[str, str, Callable[[Scenario], Scenario]]] = []
    if args.wind is not None:
        parts = args.wind.split(",")
        if len(parts) != 2:
            raise InputError(f"--wind {args.wind!r} is invalid: must be U,V in m/s (east, north), e.g. 0,0.3")
        mean = (_float("--wind", parts[0], args.wind), _float("--wind", parts[1], args.wind))
        edits.append(("--wind", args.wind, lambda s: replace(s, wind=replace(s.wind, mean=mean))))
    if args.turbulence is not None:
        level = args.turbulence
        if level not in CLI_TURBULENCE:
            raise InputError(
                f"--turbulence {level!r} is invalid: must be one of: "
                + ", ".join(CLI_TURBULENCE)
                + " (custom sigma and L: use a scenario file)"
            )
        # A level replaces any custom sigma/L of the file.
        edits.append(
            (
                "--turbulence",
                level,
                lambda s: replace(s, wind=replace(s.wind, turbulence=level, sigma_mps=None, length_m=None)),
            )
        )
    if args.lag is not None:
        lag = _float("--lag", args.lag)
        edits.append(("--lag", args.lag, lambda s: replace(s, actuator=replace(s.actuator, lag_s=lag))))
    if args.delay is not None:
        delay = _float("--delay", args.delay)
        edits.append(("--delay", args.delay, lambda s: replace(s, actuator=replace(s.actuator, delay_s=delay))))
    if args.seed is not None:
        try:
            seed = int(args.seed)
        except ValueError:
            raise InputError(f"--seed {args.seed!r} is invalid: must be an integer >= 0") from None
        edits.append(("--seed", args.seed, lambda s: replace(s, seed=seed)))
    for flag, text, edit in edits:
        try:
            scenario = edit(scenario)
        except ValidationError as exc:
            raise InputError(f"{flag} {text!r} is invalid: {exc.allowed}") from None
    return scenario
