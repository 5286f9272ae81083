"""Rotor thrusts from a collective thrust and body torques, with saturation that keeps the
vehicle sensible when a rotor limits.

Priorities when the four thrusts cannot all lie in [0, T_max]: attitude over collective
thrust at the top, collective over attitude at the bottom, yaw last. Concretely:
1. the roll/pitch share is scaled down if its spread alone exceeds T_max;
2. if the collective is too low to carry that share (a rotor would go negative), the share is
   scaled down to fit: the collective is never raised above what was asked, or a vehicle whose
   attitude oscillates with the thrust command at zero would climb away;
3. if a rotor would exceed T_max, the collective is lowered (per rotor) until the share fits:
   tilt authority beats climb rate;
4. the yaw share is scaled by the largest factor in [0, 1] that still fits;
5. a final clip removes rounding residue.

A lost rotor (``[[motor_fault]]``, :mod:`quadmfc.world.actuators`) is not known here: the mixer
keeps sharing thrust and torques as if the four rotors were sound (the controllers are model-free or
nominal). The loops close around the loss. With rotor 0 at effectiveness eta, hovering needs real
thrusts T_1 = T_2 = T_3 = eta T_0, so the mixer is asked for (1 + 3 eta) T_0 and gets 4 eta T_0, and
the attitude loop holds the pitch and yaw torques that the imbalance needs with steady angle errors.
A stopped rotor (eta = 0) cannot be balanced in yaw by the other three: the vehicle flips, and the
monitor ends the flight (docs/sensors-actuators.md).
"""

import numpy as np

from quadmfc.flight.vehicle import RotorGeometry


class Mixer:
    """``mix(thrust (n,), torque (n, 3)) -> rotor thrusts (n, 4)`` in N; body frame torques."""

    def __init__(self, geometry: RotorGeometry):
        inv = geometry.thrusts_of_wrench
        self._collective = inv[:, 0].copy()
        self._roll = inv[:, 1].copy()
        self._pitch = inv[:, 2].copy()
        self._yaw = inv[:, 3].copy()
        self._torques = inv[:, 1:].T.copy()[None]  # (1, 3, 4)
        self._tmax = geometry.thrust_max_n
        self._tmax_min = float(geometry.thrust_max_n.min())
        self.saturated: np.ndarray | None = None  # (n,) bool, this tick
        self.any_saturated = False
        self._none: np.ndarray = np.zeros(0, dtype=bool)

    def mix(self, thrust: np.ndarray, torque: np.ndarray) -> np.ndarray:
        # A sum over the small axis rather than a matmul: BLAS may order a product's additions
        # differently with the batch size, and a flight must not change with its company.
        out = thrust[:, None] * self._collective + (torque[:, :, None] * self._torques).sum(axis=1)
        if out.min() >= 0.0 and out.max() <= self._tmax_min:
            if len(self._none) != len(out):
                self._none = np.zeros(len(out), dtype=bool)
            self.saturated, self.any_saturated = self._none, False
            return out
        sat = ((out < 0.0) | (out > self._tmax)).any(axis=1)
        self.saturated, self.any_saturated = sat, bool(sat.any())
        limited = self._saturate(
            thrust[:, None] * self._collective,
            torque[:, 0:1] * self._roll + torque[:, 1:2] * self._pitch,
            torque[:, 2:3] * self._yaw,
        )
        return np.where(sat[:, None], limited, out)

    def _saturate(self, base: np.ndarray, att: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        tmax = self._tmax
        spread = att.max(axis=1, keepdims=True) - att.min(axis=1, keepdims=True)
        scale = np.minimum(1.0, tmax.min() / np.maximum(spread, 1e-12))
        att = att * scale
        level = base.mean(axis=1, keepdims=True)
        lo = -att.min(axis=1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            att = att * np.where(lo > level, np.maximum(level, 0.0) / lo, 1.0)
        hi = (tmax - att).min(axis=1, keepdims=True)
        body = base + (np.minimum(level, hi) - level) + att
        # largest yaw factor k in [0, 1] with 0 <= body + k yaw <= tmax on every rotor
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(yaw > 0, (tmax - body) / yaw, np.where(yaw < 0, -body / yaw, np.inf))
        k = np.clip(room.min(axis=1, keepdims=True), 0.0, 1.0)
        return np.clip(body + k * yaw, 0.0, tmax)


class CompiledMixer(Mixer):
    """:class:`Mixer` with ``mix`` compiled (:func:`quadmfc.flight.kernels.mix`), for ``n``
    flights: the same thrusts and saturation flags, bit for bit."""

    def __init__(self, geometry: RotorGeometry, n: int):
        super().__init__(geometry)
        from quadmfc.flight import kernels

        self._kernel = kernels.mix

        def rows(x: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(np.broadcast_to(x, (n, *x.shape)), dtype=float)

        self._rows = (rows(self._collective), rows(self._torques[0]), rows(self._tmax))

    @property
    def kernel_args(self) -> tuple:
        """What :func:`quadmfc.flight.kernels.mix` reads after thrust and torque: the inverse
        wrench map's rows and the rotors' limits, per flight."""
        return self._rows

    def mix(self, thrust: np.ndarray, torque: np.ndarray) -> np.ndarray:
        collective, torques, tmax = self._rows
        out, sat = np.empty((len(thrust), 4)), np.empty(len(thrust), dtype=bool)
        self.any_saturated = bool(self._kernel(thrust, torque, collective, torques, tmax, out,
                                               sat))
        self.saturated = sat
        return out
