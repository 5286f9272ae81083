"""A PID position loop: the paper's PD (Table II) plus an integral term per axis, with
anti-windup. A baseline that, unlike the PD, removes a constant disturbance (payload, wind).

Law (world ENU, z up, e = x - x_d in m, e' = v - v_d in m/s, as the PD in pd.py):

    u = -(k_p e + k_d e' + k_i int e dt)        (n,3) m/s^2

then exactly as the PD: u_x, u_y through the tilt mapping of common.py (notes, corrected
eq. 14), thrust T = (g + u_z) m / (cos phi cos theta) with the nominal mass m (eq. 11).
The integral is on the error, the derivative on the measurement (e' on a set point): a step in
the reference sees the closed loop (k_p s + k_i) / (s^3 + k_d s^2 + k_p s + k_i) per axis.

Integral gains, by one rule: an integral time T_i = k_p / k_i = 4 / w_n tied to the PD's natural
frequency w_n = sqrt(k_p), i.e. k_i = k_p w_n / 4 = k_p^(3/2) / 4:
z (k_p 3.0): k_i = 1.299 1/s^3, closed-loop poles -0.73 and -0.84 +/- 1.04j;
x, y (k_p 1.5): k_i = 0.459 1/s^3, poles -3.62 and -0.19 +/- 0.30j.
The slowest z pole (0.73 1/s) leaves e^(-0.73 * 19) ~ 1e-6 of an initial sag at 19 s, so the
payload scenario (+0.2 kg, 20 s) ends well inside 1 mm; a larger k_i (T_i = 3/w_n or 2/w_n)
only adds overshoot (42 %, 55 % on a z step instead of 35 %), a smaller one leaves the payload
sag for longer (T_i = 8/w_n: e^(-0.27 * 19) = 0.6 %, about 5 mm of the 0.9 m). The price of the
integral on the error is the zero at -k_i/k_p: a set-point step overshoots 35 % in z and 31 %
in x, y (against 4.9 % and 0 % for the PD).

Anti-windup, two parts:
- clamp: the integral's contribution k_i int e dt is kept within +/- ``integral_limit_mps2``
  per axis (default 2 m/s^2 on x, y: a steady horizontal force of 0.2 g per kg, about 11.5 deg
  of tilt; g/2 on z: a mass up to 50 % above nominal);
- conditional integration: the integral is advanced by e_k dt (backward Euler, e of this tick)
  only where the output it then gives is not saturated: x and y together hold while the
  desired tilt is at tilt_max, z holds while the thrust is at 0 or at thrust_max.
"""

from dataclasses import dataclass

import numpy as np

from quadmfc.contracts import Command, Measurement, Reference, Setup
from quadmfc.controllers.common import compiled_update, errors, per_flight_rows, setup_rows
from quadmfc.controllers.pd import PD, PDParams
from quadmfc.flight.signals import XYZ, Signal
from quadmfc.flight.vehicle import G
from quadmfc.schema import Vec3, all_non_negative, param


def integral_gains(kp: np.ndarray) -> np.ndarray:
    """The rule k_i = k_p w_n / 4, w_n = sqrt(k_p): integral time 4 / w_n (1/s^3)."""
    kp = np.asarray(kp, dtype=float)
    return kp * np.sqrt(kp) / 4.0


@dataclass(frozen=True)
class PIDParams(PDParams):
    ki: Vec3 = param(tuple(float(k) for k in integral_gains(PDParams.kp)),
                     "integral gains x, y, z, 1/s^3 (default: k_p sqrt(k_p) / 4 of the default "
                     "k_p, integral time 4 / w_n; set it with k_p)", all_non_negative,
                     "3 numbers >= 0")
    integral_limit_mps2: Vec3 = param((2.0, 2.0, G / 2), "anti-windup clamp on the integral's "
                                      "contribution |k_i int e dt| per axis, m/s^2",
                                      all_non_negative, "3 numbers >= 0")


class PID(PD):
    """The PD plus an integral per axis (k_i = k_p^1.5 / 4), clamped, held while saturated."""

    Params = PIDParams
    DIAGNOSTICS = (
        Signal("integral", "m/s^2", "the integral term k_i int e dt (u = -(k_p e + k_d e' + "
               "integral)), after the clamp", XYZ, view="Commands"),
    )

    def __init__(self, params: PIDParams, setup: Setup):
        super().__init__(params, setup)
        self._ki_dt = np.array(params.ki) * setup.position_dt
        self._limit = np.array(params.integral_limit_mps2)
        self._integral = np.zeros((setup.n, 3))

    @classmethod
    def compiled_twin(cls) -> type:
        """:class:`CompiledPID` for the PID itself, a subclass itself (see PD's)."""
        return CompiledPID if cls is PID else cls

    def reset(self, pos: np.ndarray, vel: np.ndarray, thrust: np.ndarray) -> None:
        self._integral[:] = 0.0

    def update(self, meas: Measurement, ref: Reference) -> Command:
        s = self.setup
        e, e_dot = errors(meas, ref)
        pd = self.acceleration(e, e_dot)
        held = self._integral
        trial = np.clip(held + self._ki_dt * e, -self._limit, self._limit)
        cmd = self.command_for(pd - trial, meas, ref)
        at_tilt = np.hypot(cmd.attitude[:, 0], cmd.attitude[:, 1]) >= s.tilt_max_rad * (1 - 1e-12)
        at_thrust = (cmd.thrust <= 0.0) | (cmd.thrust >= s.thrust_max_n)
        saturated = np.column_stack([at_tilt, at_tilt, at_thrust])
        self._integral = np.where(saturated, held, trial)
        if saturated.any():
            cmd = self.command_for(pd - self._integral, meas, ref)
        return Command(cmd.thrust, cmd.attitude, cmd.acceleration,
                       {"integral": self._integral.copy()})


class CompiledPID(PID):
    """:class:`PID` with ``update`` compiled (:func:`quadmfc.controllers.kernels.pid_update`):
    the same commands and integral, bit for bit (the integral advanced in place)."""

    def __init__(self, params: PIDParams, setup: Setup):
        super().__init__(params, setup)
        from quadmfc.controllers import kernels

        self._kernel = kernels.pid_update
        n = setup.n
        self._gains = tuple(per_flight_rows(x, n, 3)
                            for x in (self.kp, self.kd, self._ki_dt, self._limit))
        self._limits = setup_rows(setup)

    def update(self, meas: Measurement, ref: Reference) -> Command:
        return compiled_update(self, meas, ref, super().update)

    def update_into(self, meas: Measurement, ref_pos: np.ndarray, ref_vel: np.ndarray,
                    ref_acc: np.ndarray, yaw: float, out: tuple) -> bool:
        """As :meth:`CompiledPD.update_into`; ``out`` ends with the ``integral`` diagnostic's
        (n, 3) m/s^2 (a copy of the integral after this tick)."""
        finite = self._kernel(meas.pos, meas.vel, meas.euler, ref_pos, ref_vel, yaw,
                              *self._gains, self._integral, *self._limits, *out[:3])
        out[3][:] = self._integral
        return finite
