"""The built-in position controllers compiled: numba kernels, each the twin of a numpy ``update``.

The twins: :func:`pd_update` is :meth:`quadmfc.controllers.pd.PD.update`, :func:`pid_update`
:meth:`quadmfc.controllers.pid.PID.update`, :func:`ipd_update`
:meth:`quadmfc.controllers.ipd.IPD.update` with its estimator
(:mod:`quadmfc.controllers.estimators`: finite difference, algebraic, accelerometer). Each loops
over the flights (rows, no matrix products: a flight must not change with the batch size) and
repeats its twin's arithmetic in numpy's order, as :mod:`quadmfc.flight.kernels` does
(NaN-passing min/max/clip, no ``fastmath``); ``tests/test_compiled_controllers.py`` holds each
within 1e-15 of its twin on random inputs (they are bit for bit). ``math.cos``, ``sin`` and
``hypot`` are the C library's, as numpy's float64 ones are on the platforms we test (that test
says so if a platform differs); the Euler angles, whose ``atan2`` differs by an ulp, come in
measured (``meas.euler``), so Lee's position part (``atan2``/``asin`` of the desired axes) stays
numpy.

Units and frames as the twins: world ENU (m, m/s, m/s^2), ZYX Euler angles (rad), MuJoCo
quaternions w x y z, thrust N. Parameters are per flight, (n, 3) gains and (n,) limits; the
controllers' state arrays are written in place. Outputs: ``thrust`` (n,) N, ``attitude`` (n, 3)
rad, ``accel`` (n, 3) m/s^2 (the :class:`quadmfc.contracts.Command` fields), written in place
(the loop hands the log's rows of the tick); each kernel returns whether every row's command is
finite, so that the loop looks at the rows only when one is not.
"""

import math

import numba
import numpy as np

from quadmfc.controllers.estimators import NAMES
from quadmfc.flight.kernels import clip as _clip
from quadmfc.flight.kernels import maximum as _lo
from quadmfc.flight.kernels import minimum as _hi
from quadmfc.flight.vehicle import G

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_AT_TILT = 1 - 1e-12  # PID's "at the tilt limit" margin, as pid.py writes it


@numba.njit(**_JIT, inline="always")
def _command(i, ux, uy, thrust_of, uz, euler, yaw_ref, tilt_max, mass, thrust_max, thrust,
             attitude, accel):
    """Row ``i``'s command of the acceleration (ux, uy) m/s^2 and, with ``thrust_of`` true,
    u_z m/s^2 through the PD's thrust (eq. 11), else the thrust ``uz`` N itself (the iPD's z):
    common.tilt_from_acceleration, thrust_for / the clip, then common.command. Returns the
    applied (u_x, u_y) and the thrust."""
    yaw = euler[i, 2]
    c, s = math.cos(yaw), math.sin(yaw)
    roll = (ux * s - uy * c) / G
    pitch = (ux * c + uy * s) / G
    scale = _hi(1.0, tilt_max[i] / _lo(math.hypot(roll, pitch), 1e-12))
    roll = roll * scale
    pitch = pitch * scale
    ax, ay = ux * scale, uy * scale
    tilt = math.cos(euler[i, 0]) * math.cos(euler[i, 1])
    if thrust_of:
        t = _clip((G + uz) * mass[i] / tilt, 0.0, thrust_max[i])
    else:
        t = _clip(uz, 0.0, thrust_max[i])
    thrust[i] = t
    attitude[i, 0], attitude[i, 1], attitude[i, 2] = roll, pitch, yaw_ref
    accel[i, 0], accel[i, 1], accel[i, 2] = ax, ay, t * tilt / mass[i] - G
    return ax, ay, t


@numba.njit(**_JIT, inline="always")
def _finite(i, thrust, attitude, accel):
    """Row ``i``'s command is finite (what CommandCheck.non_finite looks for)."""
    ok = math.isfinite(thrust[i])
    for a in range(3):
        ok = ok and math.isfinite(attitude[i, a]) and math.isfinite(accel[i, a])
    return ok


@numba.njit(**_JIT)
def pd_update(pos, vel, euler, ref_pos, ref_vel, yaw_ref, kp, kd, tilt_max, mass, thrust_max,
              thrust, attitude, accel):
    """The PD's command: u = -(k_p e + k_d e') (pd.py), then its tilt and thrust; ``pos``,
    ``vel`` (n, 3) and ``euler`` (n, 3) measured, ``ref_pos``, ``ref_vel`` (3,). Returns
    whether every row's command is finite (as the other kernels here)."""
    finite = True
    for i in range(pos.shape[0]):
        u0 = -(kp[i, 0] * (pos[i, 0] - ref_pos[0]) + kd[i, 0] * (vel[i, 0] - ref_vel[0]))
        u1 = -(kp[i, 1] * (pos[i, 1] - ref_pos[1]) + kd[i, 1] * (vel[i, 1] - ref_vel[1]))
        u2 = -(kp[i, 2] * (pos[i, 2] - ref_pos[2]) + kd[i, 2] * (vel[i, 2] - ref_vel[2]))
        _command(i, u0, u1, True, u2, euler, yaw_ref, tilt_max, mass, thrust_max, thrust,
                 attitude, accel)
        finite = _finite(i, thrust, attitude, accel) and finite
    return finite


@numba.njit(**_JIT)
def pid_update(pos, vel, euler, ref_pos, ref_vel, yaw_ref, kp, kd, ki_dt, limit, integral,
               tilt_max, mass, thrust_max, thrust, attitude, accel):
    """The PID's command (pid.py): the trial integral clamped, the command of pd - trial; on a
    row whose tilt or thrust it saturates, the integral held (x, y together; z) and that row's
    command again from pd - integral. ``integral`` (n, 3) m/s^2 is advanced in place."""
    pd = np.empty(3)
    trial = np.empty(3)
    finite = True
    for i in range(pos.shape[0]):
        for a in range(3):
            e = pos[i, a] - ref_pos[a]
            pd[a] = -(kp[i, a] * e + kd[i, a] * (vel[i, a] - ref_vel[a]))
            trial[a] = _clip(integral[i, a] + ki_dt[i, a] * e, -limit[i, a], limit[i, a])
        _command(i, pd[0] - trial[0], pd[1] - trial[1], True, pd[2] - trial[2], euler, yaw_ref,
                 tilt_max, mass, thrust_max, thrust, attitude, accel)
        at_tilt = math.hypot(attitude[i, 0], attitude[i, 1]) >= tilt_max[i] * _AT_TILT
        at_thrust = thrust[i] <= 0.0 or thrust[i] >= thrust_max[i]
        if not at_tilt:
            integral[i, 0], integral[i, 1] = trial[0], trial[1]
        if not at_thrust:
            integral[i, 2] = trial[2]
        if at_tilt or at_thrust:
            _command(i, pd[0] - integral[i, 0], pd[1] - integral[i, 1], True,
                     pd[2] - integral[i, 2], euler, yaw_ref, tilt_max, mass, thrust_max,
                     thrust, attitude, accel)
        finite = _finite(i, thrust, attitude, accel) and finite
    return finite


# ipd_update's estimator codes: the index of its name in estimators.NAMES
FINITE_DIFFERENCE, ALGEBRAIC, ACCELEROMETER = (
    NAMES.index(name) for name in ("finite_difference", "algebraic", "accelerometer"))


@numba.njit(**_JIT, inline="always")
def _estimate(estimator, i, a, meas, u_prev, lam, dt, vel_prev, wy, wu, ring_y, ring_u, r):
    """F_hat of row ``i``, axis ``a`` (estimators.py; ``meas`` = (pos, vel, acceleration), the
    accelerometer's acceleration R(q) f + g precomputed, (n, 3)); the algebraic ring buffers
    get this tick's samples at slot ``r`` (the position) and ``r - 1`` (the input)."""
    if estimator == FINITE_DIFFERENCE:
        vel = meas[1]
        acc = (vel[i, a] - vel_prev[i, a]) / dt
        vel_prev[i, a] = vel[i, a]
        return acc - lam[i, a] * u_prev[i, a]
    if estimator == ACCELEROMETER:
        return meas[2][i, a] - lam[i, a] * u_prev[i, a]
    m, c = ring_y.shape[0], 3 * i + a
    ring_y[r, c] = meas[0][i, a]
    ring_u[(r - 1) % m, c] = u_prev[i, a]
    j = m - 1 - r
    y = wy[j] * ring_y[0, c]
    u = wu[j] * ring_u[0, c]
    for s in range(1, m):
        y += wy[j + s] * ring_y[s, c]
        u += wu[j + s] * ring_u[s, c]
    return y + lam[i, a] * u


@numba.njit(**_JIT)
def ipd_update(pos, vel, euler, acc_meas, ref_pos, ref_vel, ref_acc, yaw_ref, kp, kd, lam,
               tilt_max, mass, thrust_max, u_prev, estimator, dt, vel_prev, wy, wu, ring_y,
               ring_u, r, thrust, attitude, accel, f_hat, f_input):
    """The iPD's command (ipd.py, eq. 21): F_hat from the ``estimator`` (a code above) and the
    input ``u_prev`` (n, 3) applied over the last period, u = -(F_hat - x''_d + k_p e + k_d e')
    / lambda, x, y through the tilt mapping, z the thrust itself; ``u_prev`` becomes the applied
    input (in place), ``f_hat`` and ``f_input`` (lambda u_prev) the diagnostics. The
    estimators' state: ``vel_prev`` (finite difference), the algebraic ring buffers ``ring_y``,
    ``ring_u`` (m, 3 n), this tick's slot ``r``, the weights written twice ``wy``, ``wu``
    (2 m); ``acc_meas`` the accelerometer's measured acceleration (n, 3)."""
    meas = (pos, vel, acc_meas)
    u = np.empty(3)
    finite = True
    for i in range(pos.shape[0]):
        for a in range(3):
            f_input[i, a] = lam[i, a] * u_prev[i, a]
            f = _estimate(estimator, i, a, meas, u_prev, lam, dt, vel_prev, wy, wu, ring_y,
                          ring_u, r)
            f_hat[i, a] = f
            u[a] = -(((f - ref_acc[a]) + kp[i, a] * (pos[i, a] - ref_pos[a]))
                     + kd[i, a] * (vel[i, a] - ref_vel[a])) / lam[i, a]
        ax, ay, t = _command(i, u[0], u[1], False, u[2], euler, yaw_ref, tilt_max, mass,
                             thrust_max, thrust, attitude, accel)
        u_prev[i, 0], u_prev[i, 1], u_prev[i, 2] = ax, ay, t
        finite = _finite(i, thrust, attitude, accel) and finite
    return finite
