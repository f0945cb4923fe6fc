"""The wind the UAV flies in: mean + linear shear + scheduled gusts + Dryden turbulence, in the world frame.

The step kernel adds it, rotated into the body frame, to the airspeed and sideslip servo targets every control step,
so the servos hold the *air* velocity and the ground track is air velocity + wind. Laws never see it.
Turbulence is a frozen field along the air path: sample k sits at path distance k * V * dt and its (u, v) components
are along and across the air velocity (the body x axis), so every law meets the same gust sequence at the same time.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from uav_mj.disturbances.dryden import Dryden, DrydenParams, low_altitude
from uav_mj.randomness import stream
from uav_mj.scenario import Gust, Wind

_BLOCK = 1024  # turbulence samples generated per refill


def turbulence_params(wind: Wind) -> DrydenParams | None:
    if wind.turbulence == "none":
        return None
    if wind.turbulence == "custom":
        assert wind.sigma_mps is not None and wind.length_m is not None  # required by custom (scenario validation)
        (su, sv), (lu, lv) = wind.sigma_mps, wind.length_m
        return DrydenParams(su, sv, sv, lu, lv, lv)
    return low_altitude(wind.turbulence, wind.altitude_m)


_SHAPES = ("one_minus_cos", "step", "ramp")


def _gust_factor(shape: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The gust profile in [0, 1] at x = (t - start) / duration, per shape code (an index into _SHAPES)."""
    x = np.clip(x, -1.0, 2.0)  # the profiles are flat outside [0, 1]; a gust that never starts has x = -inf
    pulse = np.where(x <= 1.0, 0.5 * (1.0 - np.cos(2.0 * np.pi * x)), 0.0)
    f = np.where(shape == 0, pulse, np.where(shape == 1, np.where(x < 1.0, 1.0, 0.0), np.minimum(x, 1.0)))
    return np.where(x < 0.0, 0.0, f)


def gust_velocity(gust: Gust, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gust velocity (m/s, world) at time t: 1-cos pulse peaking mid-way, rectangular step, or ramp then hold."""
    f = _gust_factor(
        np.asarray(_SHAPES.index(gust.shape)), (np.asarray(t, dtype=float) - gust.start_s) / gust.duration_s
    )
    return f * gust.amplitude[0], f * gust.amplitude[1]


class WindField:
    """The wind of M lanes (episodes) at their control steps; lane i flies in `winds[i]`.

    `reset(seeds)` restarts every lane's turbulence record, so an episode replays exactly. A lane without some
    part of the wind goes through the same arithmetic with zeros, which changes no value. Lanes keep their own step
    counts (they may start at different times), passed to `velocity`.
    """

    def __init__(
        self, winds: Sequence[Wind], airspeeds: Sequence[float], control_period_s: float, seeds: Sequence[int]
    ) -> None:
        m = len(winds)
        self._mean = np.array([w.mean for w in winds], dtype=float).reshape(m, 2)
        self._sheared = np.array([w.shear_per_s is not None for w in winds], dtype=bool)
        self._shear = np.array(
            [w.shear_per_s if w.shear_per_s is not None else ((0.0, 0.0), (0.0, 0.0)) for w in winds], dtype=float
        ).reshape(m, 2, 2)
        # Gusts padded to the most any lane has: a padded gust never starts (start inf) and has no amplitude.
        g = max((len(w.gusts) for w in winds), default=0)
        self._gust_start = np.full((m, g), np.inf)
        self._gust_duration = np.ones((m, g))
        self._gust_amplitude = np.zeros((m, g, 2))
        self._gust_shape = np.zeros((m, g), dtype=int)
        for i, w in enumerate(winds):
            for j, gust in enumerate(w.gusts):
                self._gust_start[i, j], self._gust_duration[i, j] = gust.start_s, gust.duration_s
                self._gust_amplitude[i, j] = gust.amplitude
                self._gust_shape[i, j] = _SHAPES.index(gust.shape)
        self._turbulence = [turbulence_params(w) for w in winds]
        self._ds = [v * control_period_s for v in airspeeds]
        self.reset(seeds)

    def _changed(self) -> None:
        """What the per-step call checks cheaply: when any gust can blow, when a turbulence block runs out."""
        ramps = self._gust_shape == _SHAPES.index("ramp")
        ends = np.where(ramps, np.inf, self._gust_start + self._gust_duration)
        self._gusts_from = float(self._gust_start.min(initial=np.inf))
        self._gusts_to = float(ends.max(initial=-np.inf))
        self._due = int((self._k0 + _BLOCK).min(initial=np.iinfo(np.int64).max))
        self._lanes = np.arange(len(self._k0))

    def reset(self, seeds: Sequence[int]) -> None:
        m = len(self._turbulence)
        self._dryden = [
            None if p is None else Dryden(p, ds, stream(seed, "turbulence"))
            for p, ds, seed in zip(self._turbulence, self._ds, seeds)
        ]
        self._u, self._v = np.zeros((m, _BLOCK)), np.zeros((m, _BLOCK))  # each lane's current samples
        self._k0 = np.full(m, -_BLOCK)  # each lane's step at its block's start (none drawn yet)
        self._turbulent = any(d is not None for d in self._dryden)
        self._changed()

    _LANE_FIELDS = (
        "_mean",
        "_sheared",
        "_shear",
        "_gust_start",
        "_gust_duration",
        "_gust_amplitude",
        "_gust_shape",
        "_u",
        "_v",
        "_k0",
    )

    def select(self, rows: np.ndarray) -> None:
        for name in self._LANE_FIELDS:
            setattr(self, name, getattr(self, name)[rows])
        self._turbulence = [self._turbulence[i] for i in rows]
        self._ds = [self._ds[i] for i in rows]
        self._dryden = [self._dryden[i] for i in rows]
        self._turbulent = any(d is not None for d in self._dryden)
        self._changed()

    def extend(self, other: WindField) -> None:
        """Append another instance's lanes (gust columns padded to the wider)."""
        g = max(self._gust_start.shape[1], other._gust_start.shape[1])
        for w in (self, other):
            pad = g - w._gust_start.shape[1]
            if pad:
                w._gust_start = np.pad(w._gust_start, ((0, 0), (0, pad)), constant_values=np.inf)
                w._gust_duration = np.pad(w._gust_duration, ((0, 0), (0, pad)), constant_values=1.0)
                w._gust_amplitude = np.pad(w._gust_amplitude, ((0, 0), (0, pad), (0, 0)))
                w._gust_shape = np.pad(w._gust_shape, ((0, 0), (0, pad)))
        for name in self._LANE_FIELDS:
            setattr(self, name, np.concatenate([getattr(self, name), getattr(other, name)]))
        self._turbulence += other._turbulence
        self._ds += other._ds
        self._dryden += other._dryden
        self._turbulent = self._turbulent or other._turbulent
        self._changed()

    def velocity(
        self, k: np.ndarray, t: np.ndarray, position: np.ndarray, cos_heading: np.ndarray, sin_heading: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """World-frame horizontal wind (m/s), (M,) each, at the lanes' control steps k (M,) (each only grows),
        times t (M,), positions (M, 2), for UAVs whose headings have these cosines and sines (turbulence is along
        and across the heading; the caller has them for the body frame too)."""
        wx, wy = self._mean[:, 0], self._mean[:, 1]
        if self._sheared.any():
            g = self._shear
            x, y = position[:, 0], position[:, 1]
            wx = np.where(self._sheared, wx + g[:, 0, 0] * x + g[:, 0, 1] * y, wx)
            wy = np.where(self._sheared, wy + g[:, 1, 0] * x + g[:, 1, 1] * y, wy)
        # A gust that is not blowing adds 0 (no bit changes): gusts are computed only while one may blow.
        if self._gust_start.shape[1] and t.max() >= self._gusts_from and t.min() <= self._gusts_to:
            f = _gust_factor(self._gust_shape, (t[:, None] - self._gust_start) / self._gust_duration)
            for j in range(f.shape[1]):  # in the scenario's order, as the gusts are listed
                wx, wy = wx + f[:, j] * self._gust_amplitude[:, j, 0], wy + f[:, j] * self._gust_amplitude[:, j, 1]
        if self._turbulent:
            if k.max() >= self._due:
                self._next_blocks(k)
            lanes = self._lanes
            u, v = self._u[lanes, k - self._k0], self._v[lanes, k - self._k0]
            c, s = cos_heading, sin_heading
            wx, wy = wx + (c * u - s * v), wy + (s * u + c * v)
        return wx, wy

    def _next_blocks(self, k: np.ndarray) -> None:
        for lane in np.flatnonzero(k - self._k0 >= _BLOCK):  # the lanes whose block is used up
            dryden = self._dryden[lane]
            if dryden is None:  # no turbulence: zeros, whatever the step
                self._k0[lane] = k[lane]
                continue
            while k[lane] - self._k0[lane] >= _BLOCK:
                self._k0[lane] += _BLOCK
                block = dryden.next_block(_BLOCK)
                self._u[lane], self._v[lane] = block[:, 0], block[:, 1]
        self._due = int((self._k0 + _BLOCK).min())
