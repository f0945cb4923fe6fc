"""Dryden turbulence, MIL-F-8785C low-altitude form, as a frozen field sampled along the flight path.

Spatial correlations (xi = distance flown):
    R_u(xi) = sigma_u^2 exp(-|xi|/L_u)
    R_v(xi) = sigma_v^2 (1 - |xi|/(2 L_v)) exp(-|xi|/L_v)          (w likewise with L_w, sigma_w)
The generator is an *exact* discretisation of the shaping filters per step ds = V dt: the state is propagated with
its transition matrix Phi = exp(A ds) and driven by N(0, P - Phi P Phi^T), P the stationary covariance. So the samples
are the continuous process at the sample points, whatever the step, and the record starts stationary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FT = 0.3048  # m
KT = 0.514444  # m/s
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}  # wind at 20 ft by intensity level
LOW_ALTITUDE_MAX_M = 1000.0 * FT  # the low-altitude model holds below 1000 ft


@dataclass(frozen=True)
class DrydenParams:
    sigma_u: float  # m/s, longitudinal (along the air velocity)
    sigma_v: float  # m/s, lateral
    sigma_w: float  # m/s, vertical (generated and recorded; the planar vehicle does not feel it)
    length_u: float  # m
    length_v: float  # m
    length_w: float  # m


def low_altitude(level: str, altitude_m: float) -> DrydenParams:
    """MIL-F-8785C low altitude (h < 1000 ft), intensities from W20; h is clamped to >= 10 ft as the spec does."""
    h = max(altitude_m / FT, 10.0)
    sigma_w = 0.1 * W20_KT[level] * KT
    k = 0.177 + 0.000823 * h
    sigma_uv = sigma_w / k**0.4
    length_uv = h / k**1.2 * FT
    return DrydenParams(sigma_uv, sigma_uv, sigma_w, length_uv, length_uv, h * FT)


def longitudinal_correlation(xi: np.ndarray, sigma: float, length: float) -> np.ndarray:
    return sigma**2 * np.exp(-np.abs(xi) / length)


def transverse_correlation(xi: np.ndarray, sigma: float, length: float) -> np.ndarray:
    a = np.abs(xi) / length
    return sigma**2 * (1.0 - a / 2.0) * np.exp(-a)


def longitudinal_psd(omega: np.ndarray, sigma: float, length: float) -> np.ndarray:
    """One-sided, in spatial frequency omega (rad/m): integral over [0, inf) is sigma^2."""
    return sigma**2 * (2.0 * length / math.pi) / (1.0 + (length * omega) ** 2)


def transverse_psd(omega: np.ndarray, sigma: float, length: float) -> np.ndarray:
    lo2 = (length * omega) ** 2
    return sigma**2 * (length / math.pi) * (1.0 + 3.0 * lo2) / (1.0 + lo2) ** 2


def _transverse_model(length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, C, P): shaping filter (1 + sqrt3 L p)/(1 + L p)^2 in path coordinate, output scaled to unit variance."""
    a = np.array([[0.0, 1.0], [-1.0 / length**2, -2.0 / length]])
    b = np.array([0.0, 1.0])
    c = np.array([1.0 / length**2, math.sqrt(3.0) / length])
    # Stationary covariance: A P + P A^T + B B^T = 0, solved as a 4x4 linear system.
    eye = np.eye(2)
    p = np.linalg.solve(np.kron(eye, a) + np.kron(a, eye), -np.outer(b, b).reshape(-1)).reshape(2, 2)
    p = 0.5 * (p + p.T)
    return a, c / math.sqrt(c @ p @ c), p


def _transverse_step(length: float, ds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(Phi, chol(Q), C, chol(P)) for one step ds. A has the double eigenvalue -1/L, so exp(A ds) is closed form."""
    a, c, p = _transverse_model(length)
    phi = math.exp(-ds / length) * (np.eye(2) + (a + np.eye(2) / length) * ds)
    q = p - phi @ p @ phi.T
    return phi, np.linalg.cholesky(0.5 * (q + q.T)), c, np.linalg.cholesky(p)


def _lower_times(chol: np.ndarray, z1: np.ndarray, z2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return chol[0, 0] * z1, chol[1, 0] * z1 + chol[1, 1] * z2


class Dryden:
    """Turbulence samples (u, v, w) in m/s at path points 0, ds, 2 ds, ... for one seed.

    `next_block(n)` continues the record; the record depends only on (params, ds, rng), not on how it is cut into
    blocks, because each step draws its five normals in a fixed order from the stream.
    """

    def __init__(self, params: DrydenParams, ds: float, rng: np.random.Generator) -> None:
        if not ds > 0.0:
            raise ValueError(f"ds must be > 0 m, got {ds!r}")
        self.params, self.ds, self._rng = params, ds, rng
        self._au = math.exp(-ds / params.length_u)
        self._bu = math.sqrt(1.0 - self._au**2)
        self._v = _transverse_step(params.length_v, ds)
        self._w = _transverse_step(params.length_w, ds)
        z = rng.standard_normal(5)  # stationary initial state
        self._xu = z[0]
        self._xv = self._v[3] @ z[1:3]
        self._xw = self._w[3] @ z[3:5]

    def next_block(self, n: int) -> np.ndarray:
        """The next n samples, shape (n, 3): the first is the current state, then one step ds each."""
        z = self._rng.standard_normal((n, 5))
        out = np.empty((n, 3))
        p = self.params
        au, bu = self._au, self._bu
        # Noise is pre-multiplied in bulk; the recursion runs on Python floats (numpy scalars cost ~10x more).
        # Elementwise (not matmul): BLAS kernels vary with the array size, which would make blocks change bits.
        nu = (bu * z[:, 0]).tolist()
        nv1, nv2 = (x.tolist() for x in _lower_times(self._v[1], z[:, 1], z[:, 2]))
        nw1, nw2 = (x.tolist() for x in _lower_times(self._w[1], z[:, 3], z[:, 4]))
        (v11, v12), (v21, v22) = self._v[0].tolist()
        (w11, w12), (w21, w22) = self._w[0].tolist()
        xu = float(self._xu)
        v1, v2 = (float(x) for x in self._xv)
        w1, w2 = (float(x) for x in self._xw)
        su, sv1, sv2, sw1, sw2 = [], [], [], [], []  # the state at each sample, component by component
        for eu, ev1, ev2, ew1, ew2 in zip(nu, nv1, nv2, nw1, nw2):
            su.append(xu)
            sv1.append(v1)
            sv2.append(v2)
            sw1.append(w1)
            sw2.append(w2)
            xu = au * xu + eu
            v1, v2 = v11 * v1 + v12 * v2 + ev1, v21 * v1 + v22 * v2 + ev2
            w1, w2 = w11 * w1 + w12 * w2 + ew1, w21 * w1 + w22 * w2 + ew2
        xs = np.array((su, sv1, sv2, sw1, sw2))
        out[:, 0] = p.sigma_u * xs[0]
        out[:, 1] = p.sigma_v * (xs[1] * self._v[2][0] + xs[2] * self._v[2][1])
        out[:, 2] = p.sigma_w * (xs[3] * self._w[2][0] + xs[4] * self._w[2][1])
        self._xu, self._xv, self._xw = xu, np.array([v1, v2]), np.array([w1, w2])
        return out
