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

Controllers that ask a thrust vector instead (Lee's geometric controller, INDI) share
:func:`vector_command`: :func:`attitude_from_vector` (the desired attitude whose body z points
along it, exact, the tilt limited) and :func:`thrust_along_body` (its share along the current
body z); controllers that read the accelerometer share :func:`measured_acceleration`.
"""

import numpy as np

from quadmfc.contracts import Command, Measurement, Reference, Setup
from quadmfc.flight.attitude import cross, rotate
from quadmfc.flight.vehicle import G

E3 = np.array([0.0, 0.0, 1.0])
GRAVITY = np.array([0.0, 0.0, -G])


def column(v: float | np.ndarray) -> float | np.ndarray:
    """A per-flight value of the setup or the params (a number, or an (n,) array in a sweep)
    shaped to broadcast against (n, 3) arrays: (n, 1) for an array."""
    return v[:, None] if isinstance(v, np.ndarray) and v.ndim == 1 else v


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


def measured_acceleration(meas: Measurement) -> np.ndarray:
    """The acceleration (n,3) m/s^2, world, from the accelerometer: R(q) f + (0, 0, -g), with f
    the specific force (body frame) and q the measured attitude."""
    return rotate(meas.quat, meas.specific_force) + GRAVITY


def thrust_along_body(f: np.ndarray, quat: np.ndarray, setup: Setup) -> np.ndarray:
    """The collective thrust (n,) N that gives the nominal mass the share of the desired thrust
    acceleration ``f`` (n,3) m/s^2 (world) along the current body z, R(q) e3 (Lee et al.'s
    f = -m a . R e3), within [0, thrust_max]. While the body still turns towards f, the thrust
    is the part that already pushes the right way."""
    along = (f * rotate(quat, E3)).sum(axis=1)
    return np.clip(setup.nominal_mass_kg * along, 0.0, setup.thrust_max_n)


def attitude_from_vector(
    f: np.ndarray, yaw, tilt_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The desired attitude for a desired thrust acceleration ``f`` (n,3) m/s^2 (world; g e3 at
    hover) and a heading ``yaw`` (rad, a number or (n,)): roll_d, pitch_d, yaw_d (n,) rad (ZYX)
    and the horizontal acceleration u_xy (n,2) m/s^2 the limited tilt stands for.

    Exact, no small angles. The body z axis b3_d points along f, tilted at most ``tilt_max``:
    beyond it (or for f_z <= 0, a wish to fall faster than g) b3_d keeps the horizontal
    direction of f at tilt_max from the vertical (f with no horizontal part and f_z <= 0: level).
    The rest of the rotation as Lee, Leok and McClamroch (2010) and RotorS: b2_d = b3_d x b1_h /
    |b3_d x b1_h| with b1_h = (cos yaw, sin yaw, 0), b1_d = b2_d x b3_d, R_d = [b1_d b2_d b3_d],
    converted exactly to ZYX angles (yaw_d differs from ``yaw`` to second order in the tilt).
    Last, (roll_d, pitch_d) is limited in norm to tilt_max as the PD's mapping does (that norm
    is at least the tilt angle; the two differ only near the diagonal, by at most 1 % at 30 deg).
    u_xy is the horizontal part of f, scaled at the limit to f_z tan(tilt_max) (0 for f_z <= 0),
    so that with no limit it is f's own."""
    h = f[:, :2]
    h_norm = np.hypot(h[:, 0], h[:, 1])
    tilt = np.arctan2(h_norm, f[:, 2])
    flat = h_norm == 0.0
    angle = np.where(flat, 0.0, np.minimum(tilt, tilt_max))
    h_dir = h / np.where(flat, 1.0, h_norm)[:, None]
    b3 = np.column_stack([np.sin(angle)[:, None] * h_dir, np.cos(angle)])
    c, s = np.cos(yaw), np.sin(yaw)
    b2 = np.column_stack([-b3[:, 2] * s, b3[:, 2] * c, b3[:, 0] * s - b3[:, 1] * c])
    b2 = b2 / np.sqrt((b2 * b2).sum(axis=1))[:, None]
    b1 = cross(b2, b3)
    roll = np.arctan2(b2[:, 2], b3[:, 2])
    pitch = np.arcsin(np.minimum(np.maximum(-b1[:, 2], -1.0), 1.0))
    yaw_d = np.arctan2(b1[:, 1], b1[:, 0])
    norm = np.hypot(roll, pitch)
    scale = np.minimum(1.0, tilt_max / np.maximum(norm, 1e-12))
    over = tilt > tilt_max
    h_scale = np.where(over, np.maximum(f[:, 2], 0.0) * np.tan(tilt_max)
                       / np.where(flat, 1.0, h_norm), 1.0)
    return roll * scale, pitch * scale, yaw_d, h * h_scale[:, None]


def command(thrust: np.ndarray, roll: np.ndarray, pitch: np.ndarray, yaw,
            u_xy: np.ndarray, tilt: np.ndarray, setup: Setup, diagnostics=None) -> Command:
    """The command, its acceleration in the one unit of :class:`Command`: the applied
    horizontal ``u_xy`` (n,2), and z what ``thrust`` gives the nominal mass at ``tilt``;
    ``yaw`` (rad) a number or (n,)."""
    u_z = thrust * tilt / setup.nominal_mass_kg - G
    attitude = np.column_stack([roll, pitch, np.full(setup.n, yaw)])
    acceleration = np.column_stack([u_xy, u_z])
    if diagnostics is None:
        return Command(thrust, attitude, acceleration)
    return Command(thrust, attitude, acceleration, diagnostics)


def vector_command(f: np.ndarray, meas: Measurement, ref: Reference, setup: Setup,
                   diagnostics=None) -> Command:
    """The command of a desired thrust acceleration ``f`` (n,3) m/s^2 (world; g e3 at hover):
    the attitude along it at the reference's heading, tilt limited
    (:func:`attitude_from_vector`), and the thrust along the current body z
    (:func:`thrust_along_body`)."""
    roll, pitch, yaw, u_xy = attitude_from_vector(f, ref.yaw, setup.tilt_max_rad)
    thrust = thrust_along_body(f, meas.quat, setup)
    return command(thrust, roll, pitch, yaw, u_xy, tilt_factor(meas), setup, diagnostics)


def per_flight_rows(x, n: int, *shape: int) -> np.ndarray:
    """A parameter (a number, (3,), or one per flight) as the contiguous (n, *shape) float
    array a compiled kernel reads per row."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n, *shape)))


_F64 = np.dtype(np.float64)


def kernel_fits(meas: Measurement, ref: Reference, n: int) -> bool:
    """The measurement's position, velocity and Euler angles (n, 3) and the reference's
    position, velocity and acceleration (3,) are float64 arrays of those shapes: what a
    compiled controller may read without bounds checks. Otherwise (a user's sensor effect, a
    direct call) the numpy update runs, and says what is wrong as the numpy path does."""
    for a, shape in ((meas.pos, (n, 3)), (meas.vel, (n, 3)), (meas.euler, (n, 3)),
                     (ref.pos, (3,)), (ref.vel, (3,)), (ref.acc, (3,))):
        if type(a) is not np.ndarray or a.dtype is not _F64 or a.shape != shape:
            return False
    return True


def compiled_update(twin, meas: Measurement, ref: Reference, numpy_update, into=None
                    ) -> Command:
    """A compiled twin's ``update``: its ``update_into`` (or ``into``, called alike) on fresh
    arrays (thrust (n,) N, attitude (n, 3) rad, acceleration (n, 3) m/s^2, then one (n, 3)
    array per name of its ``DIAGNOSTICS``) when :func:`kernel_fits` says yes, else
    ``numpy_update(meas, ref)`` (the numpy twin's, which says what is wrong as numpy does)."""
    n = twin.setup.n
    if not kernel_fits(meas, ref, n):
        return numpy_update(meas, ref)
    names = [sig.name for sig in getattr(twin, "DIAGNOSTICS", ())]
    out = (np.empty(n), *(np.empty((n, 3)) for _ in range(2 + len(names))))
    (into or twin.update_into)(meas, ref.pos, ref.vel, ref.acc, float(ref.yaw), out)
    if not names:
        return Command(*out)
    return Command(*out[:3], dict(zip(names, out[3:], strict=True)))


def setup_rows(setup: Setup) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The setup's tilt limit (rad), nominal mass (kg) and thrust limit (N), each (n,)."""
    return tuple(per_flight_rows(x, setup.n) for x in (setup.tilt_max_rad,
                                                       setup.nominal_mass_kg,
                                                       setup.thrust_max_n))
