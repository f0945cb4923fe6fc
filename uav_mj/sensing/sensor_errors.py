"""Sensor errors applied to the ideal camera's reading: latency, dropout, Gaussian noise and bias.

Order per control step, on the camera's (possibly held) frame: the reading from `latency` control periods ago is
taken (nothing is visible before the first one arrives), then each visible obstacle is dropped with `dropout_prob`,
then bias and noise are added to bearing and width (bearing wrapped, width clipped to [0, pi]). Every source that is
on has its own stream (randomness.py) and draws one number per obstacle per control step, visible or not, so each
realisation is aligned with time and independent of the others. Truth fields stay exact. The size-prior error is
static and scales the assumed radii (uav_mj.kernel).

Batched: one `SensorErrors` serves many episodes (lanes), each with its own settings, streams and step count (lanes
may start at different steps); a lane whose errors are off goes through the same arithmetic with neutral values (+0,
kept), which changes no value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from uav_mj.geometry import wrap_angle
from uav_mj.randomness import stream
from uav_mj.scenario import SensorSpec
from uav_mj.sensing.camera import SensorReading

DRAW_BLOCK = 1024  # control steps of numbers drawn per refill (the same numbers as one draw per step, cheaper)


# The [sensor] keys that perturb measurements (the rest set up the camera and the estimator).
ERROR_FIELDS = (
    "bearing_noise_deg",
    "bearing_bias_deg",
    "width_noise_deg",
    "width_bias_deg",
    "latency_s",
    "dropout_prob",
    "size_prior_error_rel",
)


def active(spec: SensorSpec) -> bool:
    """Some error perturbs the frames (the size prior error changes only the priors, not the frames)."""
    return any(getattr(spec, key) for key in ERROR_FIELDS if key != "size_prior_error_rel")


class SensorErrors:
    """The errors of M lanes; lane i has `obstacles[i]` obstacles in the first of `slots` slots."""

    def __init__(
        self,
        specs: Sequence[SensorSpec],
        obstacles: Sequence[int],
        slots: int,
        control_period_s: float,
        seeds: Sequence[int],
    ) -> None:
        self._n = np.asarray(obstacles, dtype=int)
        self._slots = slots
        self._lag = np.array([round(s.latency_s / control_period_s) for s in specs], dtype=int)
        self._bearing = [(math.radians(s.bearing_bias_deg), math.radians(s.bearing_noise_deg)) for s in specs]
        self._width = [(math.radians(s.width_bias_deg), math.radians(s.width_noise_deg)) for s in specs]
        self._dropout = [s.dropout_prob for s in specs]
        self.reset(seeds)

    def reset(self, seeds: Sequence[int]) -> None:
        m = len(self._n)
        # Only the sources that are on draw; each has its own stream, so that never shifts another's numbers.
        self._streams = [
            (
                stream(seed, "bearing_noise") if std > 0.0 else None,
                stream(seed, "width_noise") if w_std > 0.0 else None,
                stream(seed, "dropout") if p > 0.0 else None,
            )
            for seed, (_, std), (_, w_std), p in zip(seeds, self._bearing, self._width, self._dropout)
        ]
        depth = int(self._lag.max(initial=0)) + 1  # ring of the last lag + 1 readings, per lane
        self._history: tuple[np.ndarray, ...] = (  # (visible, bearing, width)
            np.zeros((m, depth, self._slots), dtype=bool),
            np.zeros((m, depth, self._slots)),
            np.zeros((m, depth, self._slots)),
        )
        shape = (m, DRAW_BLOCK, self._slots)
        self._blocks: tuple[np.ndarray, ...] = (np.zeros(shape), np.zeros(shape), np.ones(shape, dtype=bool))
        self._k = np.zeros(m, dtype=int)  # each lane's control steps since its start
        self._k0 = np.full(m, -DRAW_BLOCK)  # each lane's step at its block's start (none drawn yet)
        self._changed()

    def _changed(self) -> None:
        """What the per-step call checks cheaply: which errors any lane has, when a block of draws runs out."""
        self._lanes = np.arange(len(self._n))
        self._due = int((self._k0 + DRAW_BLOCK).min(initial=np.iinfo(np.int64).max))
        self._delayed = bool(self._lag.max(initial=0) > 0)
        # Bearings are wrapped only in the lanes that perturb them (+pi would become -pi in the others).
        self._bearing_lanes = np.array([b != (0.0, 0.0) for b in self._bearing], dtype=bool)[:, None]
        self._on = (
            bool(self._bearing_lanes.any()),
            any(w != (0.0, 0.0) for w in self._width),
            any(p > 0.0 for p in self._dropout),
        )

    _LANE_FIELDS = ("_n", "_lag", "_k", "_k0")

    def select(self, rows: np.ndarray) -> None:
        for name in self._LANE_FIELDS:
            setattr(self, name, getattr(self, name)[rows])
        self._bearing = [self._bearing[i] for i in rows]
        self._width = [self._width[i] for i in rows]
        self._dropout = [self._dropout[i] for i in rows]
        self._streams = [self._streams[i] for i in rows]
        self._history = tuple(h[rows] for h in self._history)
        self._blocks = tuple(b[rows] for b in self._blocks)
        self._changed()

    def extend(self, other: SensorErrors) -> None:
        """Append another instance's lanes (same slots)."""
        depth = max(self._history[0].shape[1], other._history[0].shape[1])

        def deeper(h: np.ndarray) -> np.ndarray:
            return np.pad(h, ((0, 0), (0, depth - h.shape[1]), (0, 0)))

        self._history = tuple(np.concatenate([deeper(a), deeper(b)]) for a, b in zip(self._history, other._history))
        self._blocks = tuple(np.concatenate([a, b]) for a, b in zip(self._blocks, other._blocks))
        for name in self._LANE_FIELDS:
            setattr(self, name, np.concatenate([getattr(self, name), getattr(other, name)]))
        self._bearing, self._width = self._bearing + other._bearing, self._width + other._width
        self._dropout, self._streams = self._dropout + other._dropout, self._streams + other._streams
        self._changed()

    def _refill(self, k: np.ndarray) -> None:
        """The next DRAW_BLOCK steps' numbers of the lanes whose block is used up, each turned into what a step
        needs: bias + std x z (bearing, width) and the kept mask (dropout); neutral where a source is off or in
        padding."""
        bearing, width, kept = self._blocks
        for lane in np.flatnonzero(k - self._k0 >= DRAW_BLOCK):
            self._k0[lane] += DRAW_BLOCK * ((k[lane] - self._k0[lane]) // DRAW_BLOCK)
            n, (b_bias, b_std), (w_bias, w_std) = self._n[lane], self._bearing[lane], self._width[lane]
            rb, rw, rd = self._streams[lane]
            size = (DRAW_BLOCK, n)
            bearing[lane], width[lane], kept[lane] = 0.0, 0.0, True
            bearing[lane, :, :n] = b_bias if rb is None else b_bias + b_std * rb.standard_normal(size)
            width[lane, :, :n] = w_bias if rw is None else w_bias + w_std * rw.standard_normal(size)
            if rd is not None:
                kept[lane, :, :n] = rd.random(size) >= self._dropout[lane]
        self._due = int((self._k0 + DRAW_BLOCK).min())

    def apply(self, truth: SensorReading) -> SensorReading:
        """This control step's erroneous reading of every lane, (M, slots) fields."""
        k, lanes = self._k, self._lanes
        if k.max() >= self._due:
            self._refill(k)
        i = k - self._k0
        self._k = k + 1
        visible, bearing, width = truth.visible, truth.bearing, truth.width
        if self._delayed:
            # The reading of `lag` steps ago: a ring of depth lag + 1 per lane (lag 0 reads what it just wrote).
            hv, hb, hw = self._history
            depth = self._lag + 1
            now, then = k % depth, (k - self._lag) % depth
            hv[lanes, now], hb[lanes, now], hw[lanes, now] = visible, bearing, width
            arrived = (k >= self._lag)[:, None]  # the first measurement is still in the pipeline before that
            visible = hv[lanes, then] & arrived
            bearing, width = hb[lanes, then], hw[lanes, then]
        # Each error only where some lane has it (a lane without it would add 0 or keep all: no bit changes).
        bearing_on, width_on, dropout_on = self._on
        if dropout_on:
            visible = visible & self._blocks[2][lanes, i]
        if bearing_on:
            bearing = np.where(self._bearing_lanes, wrap_angle(bearing + self._blocks[0][lanes, i]), bearing)
        if width_on:
            width = np.minimum(np.maximum(width + self._blocks[1][lanes, i], 0.0), math.pi)
        # Measurements from the past, truth of the present (metrics and the viewer compare the two); 0 where not
        # visible, as the ideal camera reports.
        return truth._replace(
            visible=visible, bearing=np.where(visible, bearing, 0.0), width=np.where(visible, width, 0.0)
        )
