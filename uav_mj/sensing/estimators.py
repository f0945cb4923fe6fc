"""Expansion-rate (theta_dot) estimators: turn a sequence of measured widths into a rate.

An estimator is a small object with explicit state over entries of a `shape` ((obstacles,) for one episode,
(episodes, obstacles) for a batch of episodes in lockstep), reset per episode; `update` takes one sensor frame
(frames are `dt` seconds apart: the sensor period, which may be longer than the control period) and returns the
rate per entry (rad/s, 0 while not visible or before a second consecutive visible frame). A frame in which an
obstacle is not visible restarts that obstacle's estimate. `select(rows)` keeps the rows of episodes still running.
Every operation is elementwise or a reduction along the window, so an entry's estimate has the same bits whatever
else is in the batch.

Three estimators, selectable per run (`[sensor] estimator`, `--estimator`):

- `finite_difference` — the paper's (theta_k - theta_{k-1}) / dt. No delay beyond half a frame, but its noise is
  sqrt(2) sigma / dt: with rendered widths (sigma ~ 0.4 px) it is pure quantisation noise at the paper's speed.
- `least_squares` — a straight line fitted to the last `window_s` seconds of widths. The slope is the rate at the
  window's centre, delayed by tau = (N-1) dt / 2; its noise falls as sigma sqrt(12 / N) / (N dt) ~ T^(-3/2). The lag
  is compensated with the constant-closing-speed model (1/theta linear in time, so eta = theta_dot/theta obeys
  eta_dot = eta^2): theta_dot(end) = theta_dot(centre) / (1 - eta tau)^2. Exact for a straight approach at constant
  speed (small angles); it amplifies the noise by the same factor (<= 4, capped) when the obstacle is near.
- `kalman` — an extended Kalman filter on (theta, theta_dot) with the same model, theta_ddot = 2 theta_dot^2 / theta,
  driven by white process noise on theta_ddot of spectral density `process_noise` (rad^2/s^3), measuring theta with
  standard deviation `width_noise_rad`. Larger process_noise follows manoeuvres faster (less delay) with more noise;
  the steady-state bandwidth is about (process_noise / (width_noise_rad^2 dt))^(1/4) rad/s.

With the geometric (noise-free) camera, all three agree closely; docs/camera.md tabulates their bias and noise.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

ESTIMATORS = ("finite_difference", "least_squares", "kalman")
# Lag compensation and the Kalman model both divide by (1 - eta tau); this caps the gain (1 - eta tau)^-1 at 2.
_MAX_GAIN = 2.0


class _Lanes:
    """Estimator state as arrays with a leading lane axis: `select` keeps rows, `extend` appends another's."""

    _STATE: tuple[str, ...] = ()

    def select(self, rows: np.ndarray) -> None:
        for name in self._STATE:
            setattr(self, name, getattr(self, name)[rows])

    def extend(self, other: _Lanes) -> None:
        for name in self._STATE:
            setattr(self, name, np.concatenate([getattr(self, name), getattr(other, name)]))

    def _state(self, rows: np.ndarray | None) -> list[np.ndarray]:
        return [getattr(self, n) if rows is None else getattr(self, n)[rows] for n in self._STATE]

    def _store(self, rows: np.ndarray | None, values: list[np.ndarray]) -> None:
        for name, value in zip(self._STATE, values):
            if rows is None:
                setattr(self, name, value)
            else:
                getattr(self, name)[rows] = value


class FiniteDifference(_Lanes):
    """The paper's estimate: theta_dot_k = (theta_k - theta_{k-1}) / dt over two consecutive visible frames."""

    name = "finite_difference"
    _STATE = ("_previous", "_had_previous")

    def __init__(self, shape: int | tuple[int, ...], dt: float) -> None:
        self._dt = dt
        self._shape = shape
        self.reset()

    def reset(self) -> None:
        self._previous = np.zeros(self._shape)
        self._had_previous = np.zeros(self._shape, dtype=bool)

    def update(self, width: np.ndarray, visible: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """The rates of a new frame: of every entry, or of these lanes (rows of the leading axis) only."""
        previous, had = self._state(rows)
        rate = np.where(visible & had, (width - previous) / self._dt, 0.0)
        # Entries not visible now are never read back (the next rate needs this frame visible), so keep the frame.
        self._store(rows, [width.copy(), visible.copy()])
        return rate


class LeastSquares(_Lanes):
    """Slope of a straight line fitted to the last `window_s` of widths, lag-compensated to the newest frame."""

    name = "least_squares"
    _STATE = ("_buffer", "_count", "_head")

    def __init__(
        self, shape: int | tuple[int, ...], dt: float, window_s: float = 10.0, lag_compensation: bool = True
    ) -> None:
        self._dt = dt
        self._shape = (shape,) if isinstance(shape, int) else tuple(shape)
        self.frames = max(2, int(round(window_s / dt)) + 1)
        self.lag_compensation = lag_compensation
        self.reset()

    def reset(self) -> None:
        self._buffer = np.zeros((*self._shape, self.frames))  # ring buffer of widths, newest at the head
        self._count = np.zeros(self._shape, dtype=int)  # consecutive visible frames (capped at the window)
        self._head = np.full(self._shape[:1], -1)  # per lane: where the newest frame is

    def update(self, width: np.ndarray, visible: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """The rates of a new frame: of every entry, or of these lanes (rows of the leading axis) only."""
        f = self.frames
        buffer, count, head = self._state(rows)
        head = (head + 1) % f
        lanes = np.arange(len(head))
        buffer[lanes, ..., head] = width
        count = np.where(visible, np.minimum(count + 1, f), 0)
        self._store(rows, [buffer, count, head])
        # Every entry's window in one pass: the ring in time order, oldest .. newest, and each entry's last `count`
        # frames weighted by their centred times (zero weight outside the window).
        order = (head[:, None] + 1 + np.arange(f)) % f  # (lanes, frames)
        y = np.take_along_axis(buffer, order.reshape(len(head), *([1] * (buffer.ndim - 2)), f), axis=-1)
        position = np.arange(f) - (f - count)[..., None]  # 0 .. count - 1 inside the window
        inside = position >= 0
        t = np.where(inside, (position - (count[..., None] - 1) / 2.0) * self._dt, 0.0)
        y = np.where(inside, y, 0.0)
        fitted = count >= 2
        stt = (t * t).sum(axis=-1)
        slope = np.where(fitted, (t * y).sum(axis=-1) / np.where(fitted, stt, 1.0), 0.0)
        if self.lag_compensation:
            centre = y.sum(axis=-1) / np.maximum(count, 1)
            tau = (count - 1) * self._dt / 2.0
            eta = np.where(centre > 0.0, slope / np.where(centre > 0.0, centre, 1.0), 0.0)
            gain = 1.0 / np.maximum(1.0 - eta * tau, 1.0 / _MAX_GAIN)
            slope = np.where(fitted & (centre > 0.0), slope * (gain * gain), slope)
        return slope


class Kalman(_Lanes):
    """EKF on (theta, theta_dot), model theta_ddot = 2 theta_dot^2 / theta + white noise (constant closing speed).

    One independent filter per entry; the 2 x 2 algebra is written out elementwise, so any number of entries
    (episodes x obstacles) runs in one pass with the same bits as one entry alone.
    """

    name = "kalman"
    _STATE = ("_theta", "_rate", "_p00", "_p01", "_p11", "_active")

    def __init__(
        self,
        shape: int | tuple[int, ...],
        dt: float,
        process_noise: float = 1e-9,
        width_noise_rad: float = 1e-3,
        initial_rate_std: float = 0.01,
    ) -> None:
        self._dt = dt
        self._shape = shape
        self.q = process_noise
        self.r = width_noise_rad**2
        self._p0 = initial_rate_std**2
        dt2, dt3 = dt * dt, dt * dt * dt
        self._q00, self._q01, self._q11 = process_noise * dt3 / 3.0, process_noise * dt2 / 2.0, process_noise * dt
        self.reset()

    def reset(self) -> None:
        zero = np.zeros(self._shape)
        self._theta, self._rate = zero, zero.copy()  # state estimate
        self._p00, self._p01, self._p11 = zero.copy(), zero.copy(), zero.copy()  # its covariance (symmetric)
        self._active = np.zeros(self._shape, dtype=bool)

    def update(self, width: np.ndarray, visible: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """The rates of a new frame: of every entry, or of these lanes (rows of the leading axis) only."""
        dt = self._dt
        theta, rate, p00, p01, p11, active = self._state(rows)
        # Predict with the constant-closing-speed model (1/theta linear in time), exactly over dt.
        eta = np.where(theta > 0.0, rate / np.where(theta > 0.0, theta, 1.0), 0.0)
        gain = 1.0 / np.maximum(1.0 - eta * dt, 1.0 / _MAX_GAIN)
        g2 = gain * gain
        theta_p, rate_p = theta * gain, rate * g2
        a, b = gain - g2 * eta * dt, g2 * dt  # Jacobian of the prediction
        c, d = -2.0 * eta * eta * g2 * gain * dt, g2 + 2.0 * eta * dt * g2 * gain
        f00, f01, f10, f11 = a * p00 + b * p01, a * p01 + b * p11, c * p00 + d * p01, c * p01 + d * p11
        q00, q01, q11 = f00 * a + f01 * b + self._q00, f00 * c + f01 * d + self._q01, f10 * c + f11 * d + self._q11
        # Update with the measured width.
        k0, k1 = q00 / (q00 + self.r), q01 / (q00 + self.r)
        innovation = width - theta_p
        update = visible & active
        start = visible & ~active  # first visible frame: the filter starts at the measured width
        new_rate = np.where(update, rate_p + k1 * innovation, np.where(start, 0.0, rate))
        self._store(
            rows,
            [
                np.where(update, theta_p + k0 * innovation, np.where(start, width, theta)),
                new_rate,
                np.where(update, q00 - k0 * q00, np.where(start, self.r, p00)),
                np.where(update, q01 - k0 * q01, np.where(start, 0.0, p01)),
                np.where(update, q11 - k1 * q01, np.where(start, self._p0, p11)),
                visible.copy(),
            ],
        )
        return np.where(update, new_rate, 0.0)


Estimator = FiniteDifference | LeastSquares | Kalman


def make_estimator(
    name: str,
    shape: int | tuple[int, ...],
    dt: float,
    *,
    window_s: float = 10.0,
    process_noise: float = 1e-9,
    width_noise_rad: float = 1e-3,
) -> Estimator:
    """The estimator called `name` (one of ESTIMATORS) over entries of `shape`, for frames `dt` seconds apart."""
    if name == FiniteDifference.name:
        return FiniteDifference(shape, dt)
    if name == LeastSquares.name:
        return LeastSquares(shape, dt, window_s=window_s)
    if name == Kalman.name:
        return Kalman(shape, dt, process_noise=process_noise, width_noise_rad=width_noise_rad)
    raise ValueError(f"unknown estimator {name!r}; one of {', '.join(ESTIMATORS)}")


class Estimators:
    """The estimators of M lanes, each lane's as its sensor spec says; lanes with the same estimator, settings and
    frame period share one vectorised estimator. A lane's estimate changes on its new frames and is held between."""

    def __init__(self, specs: Sequence, slots: int, periods_s: np.ndarray) -> None:
        self._slots = slots
        self._keys = [
            (
                c.effective_estimator,
                float(dt),
                c.estimator_window_s,
                c.estimator_process_noise,
                c.effective_width_noise_rad,
            )
            for c, dt in zip(specs, periods_s)
        ]
        self._groups = self._grouped()
        self._rate = np.zeros((len(specs), slots))

    def _grouped(self) -> dict[tuple, tuple[np.ndarray, Estimator]]:
        groups: dict[tuple, list[int]] = {}
        for i, key in enumerate(self._keys):
            groups.setdefault(key, []).append(i)
        return {
            key: (
                np.array(rows),
                make_estimator(
                    key[0],
                    (len(rows), self._slots),
                    key[1],
                    window_s=key[2],
                    process_noise=key[3],
                    width_noise_rad=key[4],
                ),
            )
            for key, rows in groups.items()
        }

    def reset(self) -> None:
        for _, estimator in self._groups.values():
            estimator.reset()
        self._rate = np.zeros_like(self._rate)

    def select(self, rows: np.ndarray) -> None:
        new_index = np.full(len(self._keys), -1)
        new_index[rows] = np.arange(len(rows))
        kept = {}
        for key, (lanes, estimator) in self._groups.items():
            stays = new_index[lanes] >= 0
            if stays.any():
                estimator.select(np.flatnonzero(stays))
                kept[key] = (new_index[lanes[stays]], estimator)
        self._groups = kept
        self._keys = [self._keys[i] for i in rows]
        self._rate = self._rate[rows]

    def extend(self, other: Estimators) -> None:
        """Append another's lanes; lanes with equal keys join one estimator."""
        offset = len(self._keys)
        for key, (lanes, estimator) in other._groups.items():
            if key in self._groups:
                mine, est = self._groups[key]
                est.extend(estimator)
                self._groups[key] = (np.concatenate([mine, lanes + offset]), est)
            else:
                self._groups[key] = (lanes + offset, estimator)
        self._keys += other._keys
        self._rate = np.concatenate([self._rate, other._rate])

    def update(self, frame: np.ndarray | None, width: np.ndarray, visible: np.ndarray) -> np.ndarray:
        """(M, slots) rates (a fresh array): new estimates for the lanes with a new `frame` (None: all), held for
        the others."""
        if len(self._groups) == 1 and (frame is None or frame.all()):
            ((_, estimator),) = self._groups.values()
            self._rate = estimator.update(width, visible)
            return self._rate
        rate = self._rate.copy()
        for lanes, estimator in self._groups.values():
            if frame is None or frame[lanes].all():
                rate[lanes] = estimator.update(width[lanes], visible[lanes])
            else:
                taking = np.flatnonzero(frame[lanes])
                if len(taking):
                    rows = lanes[taking]
                    rate[rows] = estimator.update(width[rows], visible[rows], taking)
        self._rate = rate
        return rate
