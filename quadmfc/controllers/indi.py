"""Incremental nonlinear dynamic inversion (INDI) of the position loop, after Smeur, de Croon
and Chu, "Cascaded incremental nonlinear dynamic inversion for MAV disturbance rejection",
Control Engineering Practice 73 (2018): the accelerometer-based cousin of the iPD. Instead of
modelling the forces, it measures the acceleration and changes the thrust vector by what the
acceleration lacks.

Each position tick k (world ENU, z up, e = x - x_d in m, e' = v - v_d in m/s, accelerations in
m/s^2, m the nominal mass in kg, q the measured attitude, f the accelerometer's specific force
in the body frame, T_{k-1} the collective thrust applied at the last tick, N):

    a_ref = a_d - k_p e - k_d e'                        (outer PD; a_d the reference's)
    a_f   = H[R(q) f + (0, 0, -g)]                      (measured acceleration, filtered)
    T_f   = H[R(q) e3 T_{k-1} / m]                      (thrust acceleration applied, filtered)
    t_c   = T_f + (a_ref - a_f)                         (the thrust acceleration to ask)

with the SAME filter H on both, so that their difference holds only what the thrust does not
explain (gravity, payload, wind, drag) and the filter's lag delays only that estimate, not the
commands: with an exact thrust model t_c = a_ref - H[d] for a disturbance d, and x'' = a_ref
once d is constant. Then, as for Lee (common.vector_command), the attitude whose body z points
along t_c, exactly (no small angles; heading from the reference yaw; the tilt limited: at most
tilt_max from the vertical, the roll/pitch pair at most tilt_max in norm), and the thrust
m t_c . R(q) e3 along the current body z within [0, thrust_max] (the thrust increment of Smeur
et al.'s linearised inversion is likewise the increment's projection on the body z). That
thrust, as applied after its limits, is T_k for the next tick: the limits need no other
anti-windup. The attitude reached goes in through the measured q. Before the first update both
filters are taken as at rest on their first input.

Gains: the iPD's (Table II: k_p 6.7, 6.7, 8.3 1/s^2, k_d 11.5, 11.5, 4.6 1/s). Both the iPD and
INDI cancel what is unknown in x'' and leave x'' = a_ref, so with the same k_p, k_d their ideal
closed loops are the same e'' + k_d e' + k_p e = 0 (z: 1.5 % overshoot, 1.3 s settling), and a
comparison measures how each estimates the unknown (finite differences or the algebraic window
against an accelerometer and a filter). The PD's gains are tuned to leave the unknown in.

Filter H: a second-order Butterworth low-pass (damping 1/sqrt(2)), cutoff ``filter_cutoff_hz``
(default 5 Hz, 31 rad/s: about three times the xy loop's k_d of 11.5 1/s, a tenth of the
position-loop rate's Nyquist frequency at 100 Hz; its group delay at low frequency is
sqrt(2) / w_c = 45 ms), discretised at the position-loop period h by the bilinear transform
prewarped at the cutoff: with W = tan(pi f_c h), D = 1 + sqrt(2) W + W^2,
y_k = b0 (x_k + 2 x_{k-1} + x_{k-2}) - a1 y_{k-1} - a2 y_{k-2}, b0 = W^2 / D,
a1 = 2 (W^2 - 1) / D, a2 = (1 - sqrt(2) W + W^2) / D (unit gain at DC, a zero at Nyquist).
"""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadmfc.contracts import Command, Measurement, Reference, Setup
from quadmfc.controllers.common import (
    E3,
    column,
    errors,
    measured_acceleration,
    vector_command,
)
from quadmfc.flight.attitude import rotate
from quadmfc.flight.signals import XYZ, Signal
from quadmfc.schema import Vec3, all_non_negative, param, positive


@dataclass(frozen=True)
class INDIParams:
    kp: Vec3 = param((6.7, 6.7, 8.3), "outer PD's proportional gains x, y, z, 1/s^2 (the "
                     "iPD's, Table II)", all_non_negative, "3 numbers >= 0")
    kd: Vec3 = param((11.5, 11.5, 4.6), "outer PD's derivative gains x, y, z, 1/s (the iPD's, "
                     "Table II)", all_non_negative, "3 numbers >= 0")
    filter_cutoff_hz: float = param(5.0, "cutoff of the second-order Butterworth low-pass on "
                                    "the measured and the applied acceleration, Hz",
                                    positive, "a positive frequency")

    def check_rates(self, rates: Any) -> tuple[str, str] | None:
        """The cutoff must lie below the position loop's Nyquist frequency."""
        if self.filter_cutoff_hz >= 0.5 * rates.position_hz:
            return "filter_cutoff_hz", (f"got {self.filter_cutoff_hz}, expected below half the "
                                        f"position-loop rate ({0.5 * rates.position_hz} Hz)")
        return None


class Butterworth2:
    """Second-order Butterworth low-pass, bilinear transform prewarped at the cutoff, on (n,3)
    arrays, elementwise."""

    def __init__(self, cutoff_hz: float | np.ndarray, dt: float, n: int):
        # per flight with scalar math: numpy's vector tan may round the last bit differently
        # from its scalar one, and a flight must not change with the company it keeps
        if np.ndim(cutoff_hz):
            w = column(np.array([math.tan(math.pi * float(c) * dt) for c in cutoff_hz]))
        else:
            w = math.tan(math.pi * float(cutoff_hz) * dt)
        d = 1.0 + math.sqrt(2.0) * w + w * w
        self.b0 = w * w / d
        self.a1 = 2.0 * (w * w - 1.0) / d
        self.a2 = (1.0 - math.sqrt(2.0) * w + w * w) / d
        self._x = np.zeros((2, n, 3))  # x_{k-1}, x_{k-2}
        self._y = np.zeros((2, n, 3))

    def settle(self, x: np.ndarray) -> None:
        """At rest on the input ``x`` (n,3)."""
        self._x[:] = x
        self._y[:] = x

    def update(self, x: np.ndarray) -> np.ndarray:
        (x1, x2), (y1, y2) = self._x, self._y
        y = self.b0 * (x + 2.0 * x1 + x2) - self.a1 * y1 - self.a2 * y2
        # shifted in place (x_{k-2} <- x_{k-1} first): no new (2, n, 3) arrays a tick
        x2[:] = x1
        x1[:] = x
        y2[:] = y1
        y1[:] = y
        return y


class INDI:
    """INDI of the position loop (Smeur et al. 2018): thrust vector += a_ref - filtered accel."""

    Params = INDIParams
    DIAGNOSTICS = (
        Signal("accel_filtered", "m/s^2", "a_f, the accelerometer's acceleration R(q) f - g e3, "
               "filtered", XYZ, view="Estimator"),
        Signal("thrust_filtered", "m/s^2", "T_f, the thrust acceleration applied R(q) e3 T / m, "
               "filtered with the same filter", XYZ, view="Estimator"),
    )

    def __init__(self, params: INDIParams, setup: Setup):
        self.kp = np.array(params.kp)
        self.kd = np.array(params.kd)
        self.setup = setup
        self._accel = Butterworth2(params.filter_cutoff_hz, setup.position_dt, setup.n)
        self._thrust = Butterworth2(params.filter_cutoff_hz, setup.position_dt, setup.n)
        self._applied = np.zeros(setup.n)
        self._first = True

    def reset(self, pos: np.ndarray, vel: np.ndarray, thrust: np.ndarray) -> None:
        self._applied = np.array(thrust, dtype=float)
        self._first = True

    def update(self, meas: Measurement, ref: Reference) -> Command:
        s = self.setup
        accel = measured_acceleration(meas)
        thrust_acc = rotate(meas.quat, E3) * (self._applied / s.nominal_mass_kg)[:, None]
        if self._first:
            self._accel.settle(accel)
            self._thrust.settle(thrust_acc)
            self._first = False
        a_f = self._accel.update(accel)
        t_f = self._thrust.update(thrust_acc)
        e, e_dot = errors(meas, ref)
        a_ref = ref.acc - self.kp * e - self.kd * e_dot
        cmd = vector_command(t_f + (a_ref - a_f), meas, ref, s,
                             {"accel_filtered": a_f, "thrust_filtered": t_f})
        self._applied = cmd.thrust
        return cmd
