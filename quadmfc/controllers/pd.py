"""The paper's classical PD position loop (eqs. 10-14, corrected as in the notes).

e = x - x_d (notes: the paper's eq. 10 writes r - y; we keep one sign everywhere),
u = -(k_p e + k_d e'), with e' = v - v_d: on a set point that is the derivative on measurement.
x, y: u is a horizontal acceleration command, turned into desired roll and pitch (tilt.py).
z: thrust T = (g + u_z) m / (cos phi cos theta) with the nominal mass m (eq. 11): this is what
makes the PD sag under an unmodelled payload. No acceleration feedforward, as in the paper.
"""

from dataclasses import dataclass

import numpy as np

from quadmfc.controllers import Command, Measurement, Reference, Setup
from quadmfc.controllers.tilt import tilt_from_acceleration
from quadmfc.schema import Vec3, all_non_negative, param
from quadmfc.vehicle import G


@dataclass(frozen=True)
class PDParams:
    kp: Vec3 = param((1.5, 1.5, 3.0), "proportional gains x, y, z, 1/s^2 (Table II)",
                     all_non_negative, "3 numbers >= 0")
    kd: Vec3 = param((4.0, 4.0, 2.4), "derivative gains x, y, z, 1/s (Table II)",
                     all_non_negative, "3 numbers >= 0")


class PD:
    f_hat = None
    f_input = None

    def __init__(self, params: PDParams, setup: Setup):
        self.kp = np.array(params.kp)
        self.kd = np.array(params.kd)
        self.setup = setup

    def reset(self, pos: np.ndarray, vel: np.ndarray, thrust: np.ndarray) -> None:
        pass

    def update(self, meas: Measurement, ref: Reference) -> Command:
        s = self.setup
        e = meas.pos - ref.pos
        e_dot = meas.vel - ref.vel
        u = -(self.kp * e + self.kd * e_dot)
        yaw_d = np.full(s.n, ref.yaw)
        roll, pitch, u_xy = tilt_from_acceleration(u[:, :2], meas.euler[:, 2], s.tilt_max_rad)
        tilt = np.cos(meas.euler[:, 0]) * np.cos(meas.euler[:, 1])
        thrust = (G + u[:, 2]) * s.nominal_mass_kg / tilt
        thrust = np.clip(thrust, 0.0, s.thrust_max_n)
        u_z = thrust * tilt / s.nominal_mass_kg - G
        applied = np.column_stack([u_xy, u_z])
        return Command(thrust, np.column_stack([roll, pitch, yaw_d]), applied)

