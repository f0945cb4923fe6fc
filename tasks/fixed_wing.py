"""Fixed-wing gallery (docs/fixed_wing.md): a vehicle that turns by banking, its camera rolling with it, beside the
paper's unicycle on the same scenes.

- `two_obstacles_fixed_wing` / `_naive`: the paper's scenario 2 at its 0.9 m/s, the fixed wing at its defaults
  (bank limit 30 deg, roll time constant 0.5 s, roll rate 60 deg/s), the camera read with roll compensation or
  naively. At this speed the laws need well under a degree of bank: the paper's numbers come out unchanged.
- `forest_unicycle`, `forest_fixed_wing`, `forest_fixed_wing_naive`: one Poisson forest of the fixed-wing study
  (tasks/campaigns/fixed_wing_field.toml, seed 2001: 300 m at 3 m/s), where banks reach the limit. With the
  tau_saccade law the naive camera takes the fixed wing within 0.4 m of contact (the unicycle and the compensated
  camera keep 14-18 m): `python -m tasks.run --task forest_fixed_wing_naive --controller tau_saccade`.
"""

from __future__ import annotations

from dataclasses import replace

from tasks.generators import generate, make_params
from tasks.paper import two_obstacles
from uav_mj.scenario import Scenario

FIELD_SEED = 2001


def fixed_wing(scenario: Scenario, name: str, roll_compensation: bool = True) -> Scenario:
    """The scenario flown by the fixed wing at its defaults."""
    return replace(
        scenario,
        name=name,
        uav=replace(scenario.uav, model="fixed_wing"),
        sensor=replace(scenario.sensor, roll_compensation=roll_compensation),
    )


two_obstacles_fixed_wing = fixed_wing(two_obstacles, "two_obstacles_fixed_wing")
two_obstacles_fixed_wing_naive = fixed_wing(two_obstacles, "two_obstacles_fixed_wing_naive", roll_compensation=False)

forest_unicycle = generate("random_field", make_params("random_field", {}), FIELD_SEED, name="forest_unicycle")
forest_fixed_wing = fixed_wing(forest_unicycle, "forest_fixed_wing")
forest_fixed_wing_naive = fixed_wing(forest_unicycle, "forest_fixed_wing_naive", roll_compensation=False)

GALLERY = (
    two_obstacles_fixed_wing,
    two_obstacles_fixed_wing_naive,
    forest_unicycle,
    forest_fixed_wing,
    forest_fixed_wing_naive,
)

DESCRIPTIONS = {
    "two_obstacles_fixed_wing": (
        "two_obstacles flown by a banking fixed wing (30 deg, tau 0.5 s), camera roll-compensated"
    ),
    "two_obstacles_fixed_wing_naive": "two_obstacles_fixed_wing with the rolled camera read naively",
    "forest_unicycle": "a Poisson forest of the fixed-wing study (300 m at 3 m/s, seed 2001), the paper's unicycle",
    "forest_fixed_wing": "forest_unicycle flown by the fixed wing (30 deg, tau 0.5 s), camera roll-compensated",
    "forest_fixed_wing_naive": "forest_fixed_wing with the rolled camera read naively",
}
