"""The paper's classical PD position loop (eqs. 10-14, corrected as in the notes).

e = x - x_d (notes: the paper's eq. 10 writes r - y; we keep one sign everywhere),
u = -(k_p e + k_d e'), with e' = v - v_d: on a set point that is the derivative on measurement.
x, y: u is a horizontal acceleration command, turned into desired roll and pitch (common.py).
z: thrust T = (g + u_z) m / (cos phi cos theta) with the nominal mass m (eq. 11): this is what
makes the PD sag under an unmodelled payload. No acceleration feedforward, as in the paper.
"""

from dataclasses import dataclass

import numpy as np

from quadmfc.contracts import Command, Measurement, Reference, Setup
from quadmfc.controllers.common import (
    command,
    compiled_update,
    errors,
    per_flight_rows,
    setup_rows,
    thrust_for,
    tilt_factor,
    tilt_from_acceleration,
)
from quadmfc.schema import Vec3, all_non_negative, param


@dataclass(frozen=True)
class PDParams:
    kp: Vec3 = param((1.5, 1.5, 3.0), "proportional gains x, y, z, 1/s^2 (Table II)",
                     all_non_negative, "3 numbers >= 0")
    kd: Vec3 = param((4.0, 4.0, 2.4), "derivative gains x, y, z, 1/s (Table II)",
                     all_non_negative, "3 numbers >= 0")


class PD:
    """The paper's PD position loop (Table II gains), thrust from the nominal mass."""

    Params = PDParams

    def __init__(self, params: PDParams, setup: Setup):
        self.kp = np.array(params.kp)
        self.kd = np.array(params.kd)
        self.setup = setup

    @classmethod
    def compiled_twin(cls) -> type:
        """The class the compiled engines fly for this one: :class:`CompiledPD` for the PD
        itself, a subclass itself (PID has its own twin; a user's keeps its own update)."""
        return CompiledPD if cls is PD else cls

    def reset(self, pos: np.ndarray, vel: np.ndarray, thrust: np.ndarray) -> None:
        pass

    def acceleration(self, e: np.ndarray, e_dot: np.ndarray) -> np.ndarray:
        """The PD law u = -(k_p e + k_d e') (n,3) m/s^2."""
        return -(self.kp * e + self.kd * e_dot)

    def update(self, meas: Measurement, ref: Reference) -> Command:
        return self.command_for(self.acceleration(*errors(meas, ref)), meas, ref)

    def command_for(self, u: np.ndarray, meas: Measurement, ref: Reference,
                    diagnostics=None) -> Command:
        """The command of the acceleration ``u`` (n,3) m/s^2: tilt from u_x, u_y, thrust from
        u_z at the measured tilt (eq. 11), both limited."""
        s = self.setup
        roll, pitch, u_xy = tilt_from_acceleration(u[:, :2], meas.euler[:, 2], s.tilt_max_rad)
        tilt = tilt_factor(meas)
        thrust = thrust_for(u[:, 2], tilt, s)
        return command(thrust, roll, pitch, ref.yaw, u_xy, tilt, s, diagnostics)


class CompiledPD(PD):
    """:class:`PD` with ``update`` compiled (:func:`quadmfc.controllers.kernels.pd_update`):
    the same commands, bit for bit."""

    def __init__(self, params: PDParams, setup: Setup):
        super().__init__(params, setup)
        from quadmfc.controllers import kernels

        self._kernel = kernels.pd_update
        self._rows = (per_flight_rows(self.kp, setup.n, 3), per_flight_rows(self.kd, setup.n, 3),
                      *setup_rows(setup))

    def update(self, meas: Measurement, ref: Reference) -> Command:
        return compiled_update(self, meas, ref, super().update)

    def update_into(self, meas: Measurement, ref_pos: np.ndarray, ref_vel: np.ndarray,
                    ref_acc: np.ndarray, yaw: float, out: tuple) -> bool:
        """``update``'s command written into ``out`` (thrust (n,) N, attitude (n, 3) rad,
        acceleration (n, 3) m/s^2: the loop hands its log's rows of the tick), for a
        measurement whose position, velocity and Euler angles are float64 (n, 3) arrays and the
        reference's position, velocity, acceleration (3,) m, m/s, m/s^2 world and yaw (rad):
        what :func:`~quadmfc.controllers.common.kernel_fits` checks, and the loop's own
        measurement is. Returns whether the command is finite."""
        return self._kernel(meas.pos, meas.vel, meas.euler, ref_pos, ref_vel, yaw, *self._rows,
                            *out)
