"""From a horizontal acceleration command to desired roll and pitch (notes, corrected eq. 14).

World ENU, body z up, small angles: tilting the thrust by pitch theta about body y pushes along
+x, by roll phi about body x along -y, so at yaw psi

    phi_d   = (u_x sin psi - u_y cos psi) / g
    theta_d = (u_x cos psi + u_y sin psi) / g.

The paper's eq. 14 swaps roll and pitch (at psi = 0 it would roll to move along x); we follow the
notes. The tilt (phi_d, theta_d) is limited in norm, keeping its direction, and the acceleration
that the limited tilt stands for is returned too: the iPD needs the input actually applied.
"""

import numpy as np

from quadmfc.vehicle import G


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
