"""The paper's intelligent PD (iPD, model-free control), eqs. 16-21 and 25-26 as corrected in the
notes, with v = 2 on x, y and z.

Ultra-local model x'' = F + lambda u. Each tick: F_hat_k from an estimate of x'' and the input
u_{k-1} actually applied (after the tilt and thrust limits), then
u_k = -(F_hat_k - x''_d + k_p e + k_d e') / lambda,  e = x - x_d (eq. 21; the paper's eq. 22 has
a sign slip and eq. 26 writes x_hat for the second-derivative estimate).
x, y: u is a horizontal acceleration command (lambda_xy = 10) fed to the tilt mapping;
z: u is the thrust itself in N (eq. 25, lambda_z = 5), no tilt compensation, no mass.
"""

from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from quadmfc.contracts import Command, Measurement, Reference, Setup
from quadmfc.controllers.common import (
    command,
    compiled_update,
    errors,
    measured_acceleration,
    per_flight_rows,
    setup_rows,
    tilt_factor,
    tilt_from_acceleration,
)
from quadmfc.controllers.estimators import NAMES, make, memory_bytes
from quadmfc.flight.signals import XYZ, Signal
from quadmfc.schema import Vec3, all_non_negative, all_positive, param, positive


@dataclass(frozen=True)
class IPDParams:
    kp: Vec3 = param((6.7, 6.7, 8.3), "proportional gains x, y, z, 1/s^2 (Table II)",
                     all_non_negative, "3 numbers >= 0")
    kd: Vec3 = param((11.5, 11.5, 4.6), "derivative gains x, y, z, 1/s (Table II)",
                     all_non_negative, "3 numbers >= 0")
    lam: Vec3 = param((10.0, 10.0, 5.0),
                      "lambda x, y (m/s^2 per m/s^2), z (m/s^2 per N) (Table II)",
                      all_positive, "3 positive numbers")
    estimator: str = param("finite_difference", "estimator of F", choices=NAMES)
    window_s: float = param(0.1, "algebraic estimator's window, s (an even number of periods)",
                            positive, "a positive number", per_flight=False)

    def check_rates(self, rates: Any) -> tuple[str, str] | None:
        """The algebraic window must hold an even number of position periods (Simpson)."""
        if self.estimator != "algebraic":
            return None
        periods = self.window_s * rates.position_hz
        if abs(periods - round(periods)) > 1e-9 or round(periods) < 2 or round(periods) % 2:
            return "window_s", (f"got {self.window_s}, expected an even number (>= 2) of "
                                f"position periods ({rates.position_dt} s)")
        return None

    def check_duration(self, duration_s: float, rates: Any) -> tuple[str, str] | None:
        """The algebraic window is at most the flight: a longer one would estimate F from a
        rest before the start that never was (and cost memory and time for nothing)."""
        if self.estimator != "algebraic" or self.window_s <= duration_s:
            return None
        periods = int(round(duration_s * rates.position_hz))
        return "window_s", (f"got {self.window_s}, expected at most the flight's duration_s = "
                            f"{duration_s:g} s ({periods} position periods at "
                            f"{rates.position_hz} Hz)")


class IPD:
    """The paper's intelligent PD (model-free control, ultra-local model x'' = F + lambda u)."""

    Params = IPDParams
    DIAGNOSTICS = (
        Signal("f_hat", "m/s^2", "estimate F_hat of the ultra-local model x'' = F + lambda u",
               XYZ, view="Estimator"),
        Signal("f_input", "m/s^2", "lambda u_{k-1}, the input term F_hat was estimated with",
               XYZ),
    )

    @staticmethod
    def memory_bytes(params: IPDParams, n: int, dt: float) -> int:
        """Bytes held for ``n`` flights at the period ``dt`` (s): the estimator's."""
        return memory_bytes(params.estimator, n, dt, params.window_s)

    def __init__(self, params: IPDParams, setup: Setup):
        self.kp = np.array(params.kp)
        self.kd = np.array(params.kd)
        self.lam = np.array(params.lam)
        self.setup = setup
        self.estimator = make(params.estimator, self.lam, setup.position_dt, setup.n,
                              params.window_s)
        self._u = np.zeros((setup.n, 3))

    @classmethod
    def compiled_twin(cls) -> type:
        """:class:`CompiledIPD` for the iPD itself, a subclass itself (see PD's)."""
        return CompiledIPD if cls is IPD else cls

    def reset(self, pos: np.ndarray, vel: np.ndarray, thrust: np.ndarray) -> None:
        self._u[:] = 0.0
        self._u[:, 2] = thrust
        self.estimator.reset(pos, vel, self._u)

    def update(self, meas: Measurement, ref: Reference) -> Command:
        s = self.setup
        f_input = self.lam * self._u
        f_hat = self.estimator.update(meas, self._u)
        e, e_dot = errors(meas, ref)
        u = -(f_hat - ref.acc + self.kp * e + self.kd * e_dot) / self.lam
        roll, pitch, u_xy = tilt_from_acceleration(u[:, :2], meas.euler[:, 2], s.tilt_max_rad)
        thrust = np.clip(u[:, 2], 0.0, s.thrust_max_n)
        self._u = np.column_stack([u_xy, thrust])
        return command(thrust, roll, pitch, ref.yaw, u_xy, tilt_factor(meas), s,
                       {"f_hat": f_hat, "f_input": f_input})


class CompiledIPD(IPD):
    """:class:`IPD` with ``update`` and its estimator's compiled in one call
    (:func:`quadmfc.controllers.kernels.ipd_update`): the same commands and estimator state,
    bit for bit (the numpy state arrays, written in place)."""

    def __init__(self, params: IPDParams, setup: Setup):
        super().__init__(params, setup)
        from quadmfc.controllers import kernels

        self._kernel = kernels.ipd_update
        n = setup.n
        self._gains = tuple(per_flight_rows(x, n, 3) for x in (self.kp, self.kd, self.lam))
        self._limits = setup_rows(setup)
        self._code = NAMES.index(params.estimator)
        self._accelerometer = params.estimator == "accelerometer"

    def update(self, meas: Measurement, ref: Reference) -> Command:
        acc = measured_acceleration(meas) if self._accelerometer else meas.vel
        if np.shape(acc) != (self.setup.n, 3) or np.asarray(acc).dtype != float:
            return super().update(meas, ref)
        return compiled_update(self, meas, ref, super().update, partial(self._into, acc))

    def update_into(self, meas: Measurement, ref_pos: np.ndarray, ref_vel: np.ndarray,
                    ref_acc: np.ndarray, yaw: float, out: tuple) -> bool:
        """As :meth:`quadmfc.controllers.pd.CompiledPD.update_into`; ``out`` ends with the
        ``f_hat`` and ``f_input`` diagnostics' (n, 3) m/s^2; the estimator's state advanced."""
        acc = measured_acceleration(meas) if self._accelerometer else meas.vel
        return self._into(acc, meas, ref_pos, ref_vel, ref_acc, yaw, out)

    def _into(self, acc: np.ndarray, meas: Measurement, ref_pos: np.ndarray,
              ref_vel: np.ndarray, ref_acc: np.ndarray, yaw: float, out: tuple) -> bool:
        """:meth:`update_into` with the estimator's acceleration ``acc`` (n, 3) m/s^2 given."""
        slot = self.estimator.advance()
        return self._kernel(meas.pos, meas.vel, meas.euler, acc, ref_pos, ref_vel, ref_acc, yaw,
                            *self._gains, *self._limits, self._u, self._code,
                            self.setup.position_dt, *self.estimator.kernel_state(), slot, *out)
