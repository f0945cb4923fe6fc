"""Disturbance gallery: the paper's two-obstacle scene (Table 2 defaults) in wind, gusts, turbulence and lag.

The paper's vehicle flies at 0.9 m/s, so the wind speeds here are small in absolute terms but large relative to the
airspeed (0.2 m/s crosswind = 13 deg of drift). MIL-F-8785C levels are scaled for aircraft: even "light" turbulence
at 100 m has sigma_u = 1.06 m/s, more than this airspeed, so the turbulent task uses custom sigma and L.
"""

from __future__ import annotations

from dataclasses import replace

from tasks.paper import two_obstacles
from uav_mj.scenario import Actuator, Gust, Wind

two_obstacles_crosswind = replace(two_obstacles, name="two_obstacles_crosswind", wind=Wind(mean=(0.0, 0.2)))

two_obstacles_gusty = replace(
    two_obstacles,
    name="two_obstacles_gusty",
    wind=Wind(
        gusts=(
            # A lateral 1-cos gust while the first obstacle is close (it is passed at about t = 440 s), then a head-wind
            # ramp.
            Gust(start_s=300.0, duration_s=120.0, amplitude=(0.0, -0.3), shape="one_minus_cos"),
            Gust(start_s=500.0, duration_s=60.0, amplitude=(-0.2, 0.0), shape="ramp"),
        )
    ),
)

two_obstacles_turbulent = replace(
    two_obstacles,
    name="two_obstacles_turbulent",
    seed=0,
    wind=Wind(turbulence="custom", sigma_mps=(0.1, 0.1), length_m=(100.0, 100.0)),
)

two_obstacles_lag = replace(
    two_obstacles, name="two_obstacles_lag", actuator=Actuator(lag_s=0.5, delay_s=0.2, max_bank_deg=0.1)
)

GALLERY = (two_obstacles_crosswind, two_obstacles_gusty, two_obstacles_turbulent, two_obstacles_lag)

DESCRIPTIONS = {
    "two_obstacles_crosswind": "two_obstacles in a steady 0.2 m/s wind from the south",
    "two_obstacles_gusty": "two_obstacles with a 0.3 m/s lateral 1-cos gust near obstacle 1 and a head-wind ramp",
    "two_obstacles_turbulent": "two_obstacles in Dryden turbulence, sigma 0.1 m/s, L 100 m (seed 0)",
    "two_obstacles_lag": "two_obstacles with yaw lag 0.5 s, delay 0.2 s and a 0.1 deg bank limit",
}
