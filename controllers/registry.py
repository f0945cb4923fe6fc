"""Steering laws by name, their parameters, and the glue that makes a law a policy for the Task.

A law is a pure function `terms(params, obs) -> SteeringTerms` whose `total` is the action, psi_ddot (no law
keeps state). Add a law: write a module with `NAME`, `Params` and `terms` and list it
in `LAWS`. A module that sets `PRIVILEGED = True` gets the true geometry too, `terms(params, obs, truth)`
(uav_mj/truth.py): an upper bound no camera can reach, marked privileged wherever it is reported.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any, Protocol, cast

from controllers import (
    angular_width,
    collision_cone,
    distance,
    expansion_rate,
    follow_gap,
    oracle_vo,
    straight,
    tau_saccade,
)
from uav_mj.errors import unknown_choice
from uav_mj.observation import Observation, SteeringTerms
from uav_mj.params import as_dict, describe, from_assignments
from uav_mj.truth import Truth

if TYPE_CHECKING:
    from uav_mj.scenario import Scenario

PRIVILEGED_NOTE = "privileged: sees true ranges and obstacle velocities"


class _PrivilegedPolicy(Protocol):
    """A policy that also takes the lanes' Truth, and says so (uav_mj.kernel)."""

    privileged: bool

    def __call__(self, obs: Observation, truth: Truth) -> SteeringTerms: ...


@dataclass(frozen=True)
class Law:
    name: str
    Params: type
    terms: Callable[..., SteeringTerms]
    summary: str
    privileged: bool = False

    resolve: Callable[[Any, Sequence[float]], Any] | None = None

    def as_flown(self, params: Any, scenario: Scenario) -> dict[str, Any]:
        """The parameters as the law uses them in `scenario` (defaults that depend on it filled in), for summaries.
        A law module may define `resolve(params, assumed_radii)`; the radii are the size priors the camera reports."""
        if self.resolve is not None:
            scale = 1.0 + scenario.sensor.size_prior_error_rel
            params = self.resolve(params, [o.assumed_radius * scale for o in scenario.obstacles])
        return as_dict(params)

    @property
    def label(self) -> str:
        """The name as reported: a privileged law says so."""
        return f"{self.name} (privileged)" if self.privileged else self.name

    def policy(self, params: Any) -> Callable[..., SteeringTerms]:
        """The law bound to its parameters, in the form `make_environment(scenario, policy)` takes (a privileged
        law's policy takes `(obs, truth)` and says so with `policy.privileged`)."""
        if self.privileged:

            def privileged(obs: Observation, truth: Truth, _terms=self.terms) -> SteeringTerms:
                return _terms(params, obs, truth)

            policy = cast(_PrivilegedPolicy, privileged)
            policy.privileged = True
            return policy
        return lambda obs: self.terms(params, obs)


def _law(module: ModuleType) -> Law:
    summary = (module.__doc__ or "").strip().splitlines()[0]
    return Law(
        module.NAME,
        module.Params,
        module.terms,
        summary,
        bool(getattr(module, "PRIVILEGED", False)),
        getattr(module, "resolve", None),
    )


# The paper's three laws (the paper table and figures compare these), then the baselines of issue 14.
PAPER_LAWS = (expansion_rate.NAME, angular_width.NAME, distance.NAME)
LAWS: dict[str, Law] = {
    m.NAME: _law(m)
    for m in (expansion_rate, angular_width, distance, straight, tau_saccade, collision_cone, follow_gap, oracle_vo)
}
DEFAULT_LAW = expansion_rate.NAME


def get_law(name: str) -> Law:
    if name not in LAWS:
        raise unknown_choice("controller", name, LAWS)
    return LAWS[name]


def parse_params(law: Law, assignments: Iterable[str]) -> Any:
    """`["k_e=100", "clip_negative_rate=true"]` -> the law's Params, every override checked (`param.k_e` in errors)."""
    return from_assignments(law.Params, assignments, "param", law.name)


def param_units(law: Law) -> dict[str, str]:
    """Each parameter's unit (those that have one), for tables that show values with their units."""
    return {d.name: d.unit for d in describe(law.Params) if d.unit}
