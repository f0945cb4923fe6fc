"""Expansion-rate (theta_dot) estimators: turn a sequence of measured widths into a rate.

An estimator is a small object with explicit state, reset per episode; `update` takes one sensor frame (frames are
`dt` seconds apart: the sensor period, which may be longer than the control period) and returns the rate per
obstacle (rad/s, 0 while not visible or before a second consecutive visible frame). A frame in which an obstacle is
not visible restarts that obstacle's estimate. `FiniteDifference` also takes leading batch dims
(`shape=(episodes, obstacles)`, as `uav_mj.batch` uses it); `select` keeps the rows of episodes still running.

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

With the geometric (noise-free) camera, all three agree closely; the README tabulates their bias and noise.
"""

from __future__ import annotations

import numpy as np

ESTIMATORS = ("finite_difference", "least_squares", "kalman")
# Lag compensation and the Kalman model both divide by (1 - eta tau); this caps the gain (1 - eta tau)^-1 at 2.
_MAX_GAIN = 2.0


class FiniteDifference:
    """The paper's estimate: theta_dot_k = (theta_k - theta_{k-1}) / dt over two consecutive visible frames."""

    name = "finite_difference"

    def __init__(self, shape: int | tuple[int, ...], dt: float) -> None:
        self._dt = dt
        self._shape = shape
        self.reset()

    def reset(self) -> None:
        self._previous = np.zeros(self._shape)
        self._had_previous = np.zeros(self._shape, dtype=bool)

    def select(self, rows: np.ndarray) -> None:
        """Keep only these rows (episodes) of a batched state, in this order."""
        self._previous = self._previous[rows]
        self._had_previous = self._had_previous[rows]
        self._shape = self._previous.shape

    def update(self, width: np.ndarray, visible: np.ndarray) -> np.ndarray:
        both = visible & self._had_previous
        rate = np.where(both, (width - self._previous) / self._dt, 0.0)
        # Entries not visible now are never read back (the next rate needs this frame visible), so keep the frame.
        self._previous = width.copy()
        self._had_previous = visible.copy()
        return rate


class LeastSquares:
    """Slope of a straight line fitted to the last `window_s` of widths, lag-compensated to the newest frame."""

    name = "least_squares"

    def __init__(self, n_obstacles: int, dt: float, window_s: float = 10.0, lag_compensation: bool = True) -> None:
        self._dt = dt
        self._n = n_obstacles
        self.frames = max(2, int(round(window_s / dt)) + 1)
        self.lag_compensation = lag_compensation
        self.reset()

    def reset(self) -> None:
        self._buffer = np.zeros((self._n, self.frames))  # ring buffer of widths, newest at self._head
        self._count = np.zeros(self._n, dtype=int)        # consecutive visible frames (capped at the window)
        self._head = -1

    def update(self, width: np.ndarray, visible: np.ndarray) -> np.ndarray:
        self._head = (self._head + 1) % self.frames
        self._buffer[:, self._head] = width
        self._count = np.where(visible, np.minimum(self._count + 1, self.frames), 0)
        rate = np.zeros(self._n)
        for i in np.nonzero(self._count >= 2)[0]:
            m = self._count[i]
            y = self._buffer[i, (self._head - np.arange(m - 1, -1, -1)) % self.frames]   # oldest .. newest
            t = (np.arange(m) - (m - 1) / 2.0) * self._dt                                 # centred times
            slope = float(t @ y) / float(t @ t)
            centre = float(y.mean())
            if self.lag_compensation and centre > 0.0:
                tau = (m - 1) * self._dt / 2.0
                gain = 1.0 / max(1.0 - slope / centre * tau, 1.0 / _MAX_GAIN)
                slope *= gain * gain
            rate[i] = slope
        return rate


class Kalman:
    """EKF on (theta, theta_dot), model theta_ddot = 2 theta_dot^2 / theta + white noise (constant closing speed)."""

    name = "kalman"

    def __init__(self, n_obstacles: int, dt: float, process_noise: float = 1e-9, width_noise_rad: float = 1e-3,
                 initial_rate_std: float = 0.01) -> None:
        self._dt = dt
        self._n = n_obstacles
        self.q = process_noise
        self.r = width_noise_rad ** 2
        self._p0 = initial_rate_std ** 2
        dt2, dt3 = dt * dt, dt * dt * dt
        self._qmat = process_noise * np.array([[dt3 / 3.0, dt2 / 2.0], [dt2 / 2.0, dt]])
        self.reset()

    def reset(self) -> None:
        self._x = np.zeros((self._n, 2))
        self._p = np.zeros((self._n, 2, 2))
        self._active = np.zeros(self._n, dtype=bool)

    def update(self, width: np.ndarray, visible: np.ndarray) -> np.ndarray:
        dt = self._dt
        rate = np.zeros(self._n)
        for i in range(self._n):
            if not visible[i]:
                self._active[i] = False
                continue
            z = float(width[i])
            if not self._active[i]:
                self._active[i] = True
                self._x[i] = (z, 0.0)
                self._p[i] = np.diag([self.r, self._p0])
                continue
            theta, rate_i = self._x[i]
            # Predict with the constant-closing-speed model (1/theta linear in time), exactly over dt.
            eta = rate_i / theta if theta > 0.0 else 0.0
            gain = 1.0 / max(1.0 - eta * dt, 1.0 / _MAX_GAIN)
            theta_p, rate_p = theta * gain, rate_i * gain * gain
            g2 = gain * gain
            f = np.array([[gain - g2 * eta * dt, g2 * dt],                         # Jacobian of the prediction
                          [-2.0 * eta * eta * g2 * gain * dt, g2 + 2.0 * eta * dt * g2 * gain]])
            p = f @ self._p[i] @ f.T + self._qmat
            # Update with the measured width.
            s = p[0, 0] + self.r
            k = p[:, 0] / s
            innovation = z - theta_p
            self._x[i] = (theta_p + k[0] * innovation, rate_p + k[1] * innovation)
            self._p[i] = p - np.outer(k, p[0, :])
            rate[i] = self._x[i, 1]
        return rate


def make_estimator(name: str, n_obstacles: int, dt: float, *, window_s: float = 10.0,
                   process_noise: float = 1e-9, width_noise_rad: float = 1e-3):
    """The estimator called `name` (one of ESTIMATORS) for frames `dt` seconds apart."""
    if name == FiniteDifference.name:
        return FiniteDifference(n_obstacles, dt)
    if name == LeastSquares.name:
        return LeastSquares(n_obstacles, dt, window_s=window_s)
    if name == Kalman.name:
        return Kalman(n_obstacles, dt, process_noise=process_noise, width_noise_rad=width_noise_rad)
    raise ValueError(f"unknown estimator {name!r}; one of {', '.join(ESTIMATORS)}")
