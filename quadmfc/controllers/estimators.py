"""Estimators of F in the ultra-local model x'' = F + lambda u (v = 2), over a batch.

Each works per axis on (n, 3) arrays at the position-loop period ``dt`` and is told the input
applied over the last period (after saturation, notes: "the input actually applied").

- ``finite_difference``: x''_hat = (v_k - v_{k-1}) / dt from measured velocity, and
  F_hat = x''_hat - lambda u_{k-1} (paper eq. 26 as corrected in the notes).
- ``algebraic``: the Fliess-Join sliding-window estimator for v = 2 on measured position,
  F_hat = (60/T^5) int_0^T [(T^2 - 6 T s + 6 s^2) y(s) - (lambda/2) s^2 (T - s)^2 u(s)] ds,
  s from the oldest sample of the window (notes). The y part uses Simpson's rule in its product
  form: y is interpolated by Simpson's piecewise quadratics (panels of two periods, so the window
  must hold an even number of periods) and the known polynomial kernel is integrated exactly
  against them. Plain Simpson on the product kernel * y, a degree-4 polynomial for y = F s^2/2,
  is off by 24 (dt/T)^4 (0.24 % at 11 samples, 150 % at 3); the product form is exact for any
  quadratic y. u is piecewise constant between samples, so its part is integrated exactly,
  interval by interval. It estimates the window's mean F, about T/2 old.
- ``accelerometer``: x''_hat = R(q) f + g from the accelerometer's specific force f (body frame)
  and the attitude q, then F_hat = x''_hat - lambda u_{k-1}. No differentiation and no delay
  but the sensor's own; its noise (``noise.accel_std_mps2``) goes straight into F_hat.
- Sums over the window are row sums, not matrix products: BLAS may order a product's additions
  differently with the batch size, and a flight must not change with the company it keeps.
"""

from typing import Protocol

import numpy as np

from quadmfc.contracts import Measurement
from quadmfc.controllers.common import measured_acceleration

NAMES = ("finite_difference", "algebraic", "accelerometer")


class Estimator(Protocol):
    """``update`` returns F_hat (n,3) from this tick's measurement and the input ``u_prev``
    (n,3) applied over the last period."""

    def reset(self, pos: np.ndarray, vel: np.ndarray, u: np.ndarray) -> None: ...

    def update(self, meas: Measurement, u_prev: np.ndarray) -> np.ndarray: ...


# what an estimator without such state hands the compiled iPD in its place
_NO_VEL, _NO_WEIGHTS, _NO_RING = np.zeros((0, 3)), np.zeros(1), np.zeros((1, 1))


class _KernelState:
    """The compiled iPD's view of an estimator (:func:`quadmfc.controllers.kernels.ipd_update`):
    ``kernel_state()`` its live state arrays (previous velocity; the algebraic weights and
    ring buffers), ``advance()`` this tick's ring slot, counted as ``update`` counts it."""

    def kernel_state(self) -> tuple:
        return (_NO_VEL, _NO_WEIGHTS, _NO_WEIGHTS, _NO_RING, _NO_RING)

    def advance(self) -> int:
        return 0


class FiniteDifference(_KernelState):
    def __init__(self, lam: np.ndarray, dt: float, n: int, window_s: float):
        self.lam, self.dt = lam, dt
        self._vel = np.zeros((n, 3))

    def reset(self, pos: np.ndarray, vel: np.ndarray, u: np.ndarray) -> None:
        self._vel[:] = vel

    def kernel_state(self) -> tuple:
        return (self._vel, _NO_WEIGHTS, _NO_WEIGHTS, _NO_RING, _NO_RING)

    def update(self, meas: Measurement, u_prev: np.ndarray) -> np.ndarray:
        acc = (meas.vel - self._vel) / self.dt
        self._vel[:] = meas.vel
        return acc - self.lam * u_prev


def algebraic_samples(window_s: float, dt: float) -> int:
    """Samples in the algebraic window of ``window_s`` at the period ``dt`` (both s)."""
    return int(round(window_s / dt)) + 1


def memory_bytes(name: str, n: int, dt: float, window_s: float) -> int:
    """Bytes the estimator ``name`` holds for ``n`` flights: the algebraic one, its position and
    input histories and a product's temporary, three (samples, 3 n) arrays of floats."""
    if name != "algebraic":
        return 0
    return 3 * algebraic_samples(window_s, dt) * 3 * n * 8


def algebraic_weights(samples: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Weights (w_y over ``samples`` positions, oldest first; w_u over the samples - 1 intervals)
    with F_hat = sum_j w_y[j] y_j + lambda sum_j w_u[j] u_j."""
    intervals = samples - 1
    if intervals < 2 or intervals % 2:
        raise ValueError("the algebraic window needs an even number (>= 2) of periods")
    T = intervals * dt
    s = np.arange(samples) * dt

    def kernel(x: np.ndarray) -> np.ndarray:
        return T**2 - 6.0 * T * x + 6.0 * x**2

    # 3-point Gauss-Legendre is exact for kernel (deg 2) x Lagrange quadratic (deg 2)
    nodes, weights = np.polynomial.legendre.leggauss(3)
    w_y = np.zeros(samples)
    for p in range(0, intervals, 2):
        a, c = s[p], s[p + 2]
        x = 0.5 * (c - a) * nodes + 0.5 * (a + c)
        gw = 0.5 * (c - a) * weights * kernel(x)
        pts = s[p : p + 3]
        for j in range(3):
            others = [pts[i] for i in range(3) if i != j]
            lagrange = (x - others[0]) * (x - others[1]) / (
                (pts[j] - others[0]) * (pts[j] - others[1]))
            w_y[p + j] += gw @ lagrange
    w_y *= 60.0 / T**5

    def antiderivative(x: np.ndarray) -> np.ndarray:  # of s^2 (T - s)^2
        return T**2 * x**3 / 3.0 - T * x**4 / 2.0 + x**5 / 5.0

    w_u = -60.0 / T**5 * 0.5 * np.diff(antiderivative(s))
    return w_y, w_u


class Algebraic(_KernelState):
    def __init__(self, lam: np.ndarray, dt: float, n: int, window_s: float):
        self.lam = lam
        self.samples = algebraic_samples(window_s, dt)
        w_y, w_u = algebraic_weights(self.samples, dt)
        m = self.samples
        # Ring buffers: slot k % m holds sample k. The weights rotated so that the newest sample,
        # written at slot r, sits last are the view [m - 1 - r : 2 m - 1 - r] of the weights
        # written twice: memory in m, not m^2 (a table of every rotation).
        self._wy = np.concatenate([w_y, w_y])
        self._wu = np.tile(np.append(w_u, 0.0), 2)
        self._y = np.zeros((m, n * 3))
        self._u = np.zeros((m, n * 3))
        self._k = 0
        self._n = n

    def reset(self, pos: np.ndarray, vel: np.ndarray, u: np.ndarray) -> None:
        # a vehicle at rest for a whole window before the start
        self._y[:] = pos.reshape(1, -1)
        self._u[:] = u.reshape(1, -1)
        self._k = 0

    def kernel_state(self) -> tuple:
        return (_NO_VEL, self._wy, self._wu, self._y, self._u)

    def advance(self) -> int:
        r = self._k % self.samples
        self._k += 1
        return r

    def update(self, meas: Measurement, u_prev: np.ndarray) -> np.ndarray:
        m = self.samples
        r = self._k % m
        self._y[r] = meas.pos.reshape(-1)
        # u_prev was applied over the interval that ends at this sample: it belongs to the
        # previous slot; this slot's u is unknown yet and weighted 0 until the next tick.
        self._u[(r - 1) % m] = u_prev.reshape(-1)
        self._k += 1
        j = m - 1 - r
        y_part = (self._wy[j : j + m, None] * self._y).sum(axis=0).reshape(self._n, 3)
        u_part = (self._wu[j : j + m, None] * self._u).sum(axis=0).reshape(self._n, 3)
        return y_part + self.lam * u_part


class Accelerometer(_KernelState):
    def __init__(self, lam: np.ndarray, dt: float, n: int, window_s: float):
        self.lam = lam

    def reset(self, pos: np.ndarray, vel: np.ndarray, u: np.ndarray) -> None:
        pass

    def update(self, meas: Measurement, u_prev: np.ndarray) -> np.ndarray:
        return measured_acceleration(meas) - self.lam * u_prev


def make(name: str, lam: np.ndarray, dt: float, n: int, window_s: float) -> Estimator:
    cls = {"finite_difference": FiniteDifference, "algebraic": Algebraic,
           "accelerometer": Accelerometer}[name]
    return cls(lam, dt, n, window_s)
