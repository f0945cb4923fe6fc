"""The wind the UAV flies in: mean + linear shear + scheduled gusts + Dryden turbulence, in the world frame.

The task adds it, rotated into the body frame, to the airspeed and sideslip servo targets every control step, so the
servos hold the *air* velocity and the ground track is air velocity + wind (NOTES "Wind"). Laws never see it.
Turbulence is a frozen field along the air path: sample k sits at path distance k * V * dt and its (u, v) components
are along and across the air velocity (the body x axis), so every law meets the same gust sequence at the same time.
"""

from __future__ import annotations

import math

import numpy as np

from uav_mj.dryden import Dryden, DrydenParams, low_altitude
from uav_mj.randomness import stream
from uav_mj.scenario import Gust, Wind

_BLOCK = 1024  # turbulence samples generated per refill


def turbulence_params(wind: Wind) -> DrydenParams | None:
    if wind.turbulence == "none":
        return None
    if wind.turbulence == "custom":
        (su, sv), (lu, lv) = wind.sigma_mps, wind.length_m
        return DrydenParams(su, sv, sv, lu, lv, lv)
    return low_altitude(wind.turbulence, wind.altitude_m)


def gust_velocity(gust: Gust, t: float) -> tuple[float, float]:
    """Gust velocity (m/s, world) at time t: 1-cos pulse peaking mid-way, rectangular step, or ramp then hold."""
    x = (t - gust.start_s) / gust.duration_s
    if x < 0.0:
        return 0.0, 0.0
    if gust.shape == "one_minus_cos":
        f = 0.5 * (1.0 - math.cos(2.0 * math.pi * x)) if x <= 1.0 else 0.0
    elif gust.shape == "step":
        f = 1.0 if x < 1.0 else 0.0
    else:  # ramp
        f = min(x, 1.0)
    return f * gust.amplitude[0], f * gust.amplitude[1]


class WindField:
    """Wind at control step k. `reset(seed)` restarts the turbulence record, so an episode replays exactly.

    `velocity` runs every control step on Python floats (numpy scalars cost several times more per operation).
    """

    def __init__(self, wind: Wind, airspeed: float, control_period_s: float) -> None:
        self.wind = wind
        self._mean = (float(wind.mean[0]), float(wind.mean[1]))
        self._shear = None if wind.shear_per_s is None else tuple(tuple(map(float, r)) for r in wind.shear_per_s)
        self._turbulence = turbulence_params(wind)
        self._ds = airspeed * control_period_s
        self._dryden: Dryden | None = None
        self._block = np.zeros((0, 3))
        # The block's u and v as two flat lists of Python floats: two objects for the garbage collector to track
        # per block, not a list per sample.
        self._u: list[float] = []
        self._v: list[float] = []
        self._k0 = 0

    def reset(self, seed: int) -> None:
        if self._turbulence is not None:
            self._dryden = Dryden(self._turbulence, self._ds, stream(seed, "turbulence"))
            self._k0 = 0
            self._set_block(self._dryden.next_block(_BLOCK))

    def _set_block(self, block: np.ndarray) -> None:
        self._block, self._u, self._v = block, block[:, 0].tolist(), block[:, 1].tolist()

    def _advance(self, k: int) -> None:
        while k >= self._k0 + len(self._block):
            self._k0 += len(self._block)
            self._set_block(self._dryden.next_block(_BLOCK))

    def turbulence(self, k: int) -> np.ndarray:
        """(u, v, w) in m/s at step k (k only grows within an episode)."""
        if self._dryden is None:
            return np.zeros(3)
        self._advance(k)
        return self._block[k - self._k0]

    def velocity(self, k: int, t: float, position: np.ndarray, cos_heading: float,
                 sin_heading: float) -> tuple[float, float]:
        """World-frame horizontal wind (m/s) at control step k, time t, at `position`, for a UAV whose heading has
        this cosine and sine (turbulence is along and across it; the caller has them for the body frame too)."""
        wx, wy = self._mean
        if self._shear is not None:
            (a, b), (c, d) = self._shear
            x, y = position.tolist() if isinstance(position, np.ndarray) else (float(position[0]), float(position[1]))
            wx, wy = wx + a * x + b * y, wy + c * x + d * y
        for gust in self.wind.gusts:
            gx, gy = gust_velocity(gust, t)
            wx, wy = wx + gx, wy + gy
        if self._dryden is not None:
            i = k - self._k0
            if i >= len(self._u):
                self._advance(k)
                i = k - self._k0
            u, v = self._u[i], self._v[i]
            c, s = cos_heading, sin_heading
            wx, wy = wx + c * u - s * v, wy + s * u + c * v
        return wx, wy
