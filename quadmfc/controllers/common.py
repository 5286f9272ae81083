"""Pieces every position controller shares: the tracking errors, the tilt mapping, the thrust
of a vertical acceleration, and the command in its one unit.

Tilt from a horizontal acceleration command (notes, corrected eq. 14). World ENU, body z up,
small angles: tilting the thrust by pitch theta about body y pushes along +x, by roll phi about
body x along -y, so at yaw psi

    phi_d   = (u_x sin psi - u_y cos psi) / g
    theta_d = (u_x cos psi + u_y sin psi) / g.

The paper's eq. 14 swaps roll and pitch (at psi = 0 it would roll to move along x); we follow the
notes. The tilt (phi_d, theta_d) is limited in norm, keeping its direction, and the acceleration
that the limited tilt stands for is returned too: the iPD needs the input actually applied.
"""

import numpy as np

from quadmfc.controllers import Command, Measurement, Reference, Setup
from quadmfc.vehicle import G


def errors(meas: Measurement, ref: Reference) -> tuple[np.ndarray, np.ndarray]:
    """e = x - x_d and e' = v - v_d (n,3), the sign of the notes everywhere (the paper's eq. 10
    writes r - y)."""
    return meas.pos - ref.pos, meas.vel - ref.vel


def tilt_from_acceleration(
    u_xy: np.ndarray, yaw: np.ndarray, tilt_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``u_xy`` (n,2) m/s^2, ``yaw`` (n,) rad -> roll_d (n,), pitch_d (n,) rad, applied u (n,2)."""
    c, s = np.cos(yaw), np.sin(yaw)
    ux, uy = u_xy[:, 0], u_xy[:, 1]
    roll = (ux * s - uy * c) / G
    pitch = (ux * c + uy * s) / G
    norm = np.hypot(roll, pitch)
    scale = np.minimum(1.0, tilt_max / np.maximum(norm, 1e-12))
    roll = roll * scale
    pitch = pitch * scale
    applied = u_xy * scale[:, None]
    return roll, pitch, applied


def tilt_factor(meas: Measurement) -> np.ndarray:
    """cos(phi) cos(theta) (n,): the share of the thrust that points up."""
    return np.cos(meas.euler[:, 0]) * np.cos(meas.euler[:, 1])


def thrust_for(u_z: np.ndarray, tilt: np.ndarray, setup: Setup) -> np.ndarray:
    """The collective thrust (n,) N that gives the nominal mass the vertical acceleration
    ``u_z`` (n,) m/s^2 at the tilt factor ``tilt`` (eq. 11: T = (g + u_z) m / (cos phi cos
    theta)), within [0, thrust_max]."""
    return np.clip((G + u_z) * setup.nominal_mass_kg / tilt, 0.0, setup.thrust_max_n)


def command(thrust: np.ndarray, roll: np.ndarray, pitch: np.ndarray, yaw: float,
            u_xy: np.ndarray, tilt: np.ndarray, setup: Setup, diagnostics=None) -> Command:
    """The command, its acceleration in the one unit of :class:`Command`: the applied
    horizontal ``u_xy`` (n,2), and z what ``thrust`` gives the nominal mass at ``tilt``."""
    u_z = thrust * tilt / setup.nominal_mass_kg - G
    attitude = np.column_stack([roll, pitch, np.full(setup.n, yaw)])
    acceleration = np.column_stack([u_xy, u_z])
    if diagnostics is None:
        return Command(thrust, attitude, acceleration)
    return Command(thrust, attitude, acceleration, diagnostics)
