"""The compiled per-attitude-tick work: numba kernels, each the twin of a numpy stage.

Each kernel loops over the flights (rows) and repeats its numpy twin's arithmetic in the same
order (numpy sums a small axis left to right; ``np.minimum``/``np.maximum``/``np.clip`` pass a
NaN through, as :func:`_lo`, :func:`_hi` and :func:`_clip` do), so a flight flown compiled is the
same flight as flown with numpy; ``tests/test_numba_kernels.py`` holds every kernel within 1e-15
of its twin on random inputs (they are in fact bit for bit). The Euler angles are numpy's: a
compiled ``atan2`` differs from numpy's by an ulp now and then, so :func:`log_tick` calls numpy's
own loops (:mod:`quadmfc.flight.ufuncs`, checked at first use by
:func:`quadmfc.flight.sensing.euler_loops`). No
``fastmath``: it would reorder the additions. Division follows numpy
(``error_model='numpy'``: 0/0 is NaN, no raise).

The twins: :func:`attitude_torque` is :meth:`quadmfc.flight.attitude.AttitudeController.update`,
:func:`lee_torque` :meth:`quadmfc.controllers.lee.LeeAttitude.update`,
:func:`target_from_euler` their ``set_target``, :func:`mix` is
:meth:`quadmfc.flight.mixer.Mixer.mix`, :func:`lag_constants` the motor lag's
up/down choice of :meth:`quadmfc.flight.plant.Plant.step`, :func:`rotor_wrench`
:meth:`quadmfc.world.forces.aero.AirDrag.rotor_wrench`; :func:`attitude_tick` is the two
first in one call (what :class:`quadmfc.flight.loop.Loop` runs per attitude tick on the compiled
path). Parameters are per flight, (n, ...) arrays.

Importing this module imports numba (about 0.3 s); the compiled code is cached on disk
(``cache=True``), so only the first flight after an install pays the compile
(:mod:`quadmfc.flight.engine` chooses the path and says so when numba is missing).
"""

import math

import numba
import numpy as np

from quadmfc.flight import ufuncs

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@numba.njit(**_JIT, inline="always")
def _lo(a, b):
    """np.maximum(a, b) of two floats: NaN if either is."""
    if a != a or b != b:
        return a + b
    return b if a < b else a


@numba.njit(**_JIT, inline="always")
def _hi(a, b):
    """np.minimum(a, b) of two floats: NaN if either is."""
    if a != a or b != b:
        return a + b
    return b if b < a else a


@numba.njit(**_JIT, inline="always")
def _clip(x, lo, hi):
    """np.clip(x, lo, hi): NaN stays NaN."""
    return _hi(_lo(x, lo), hi)


@numba.njit(**_JIT, inline="always")
def _euler_into(q, c0, k, out, loops):
    """ZYX Euler angles (roll, pitch, yaw) rad of the quaternions ``q[:, c0:c0 + 4]`` (w x y z)
    into ``out[:, k]``, as :func:`quadmfc.flight.attitude.euler_from_quat` computes them: the same
    products and sums, then numpy's own ``arctan2`` and ``arcsin`` loops (``loops`` = the
    addresses of :data:`quadmfc.flight.ufuncs.ATAN2` then :data:`~quadmfc.flight.ufuncs.ASIN`)."""
    n = q.shape[0]
    num, den, ang = np.empty(2 * n), np.empty(2 * n), np.empty(2 * n)
    sin_pitch, pitch = np.empty(n), np.empty(n)
    for i in range(n):
        w, x, y, z = q[i, c0], q[i, c0 + 1], q[i, c0 + 2], q[i, c0 + 3]
        # attitude.py's v = (qq[A] + qq[B] * sign) * scale + offset, term by term
        num[2 * i] = (w * x + y * z * 1.0) * 2.0 + 0.0
        den[2 * i] = (x * x + y * y * 1.0) * -2.0 + 1.0
        sin_pitch[i] = _clip((w * y + z * x * -1.0) * 2.0 + 0.0, -1.0, 1.0)
        num[2 * i + 1] = (w * z + x * y * 1.0) * 2.0 + 0.0
        den[2 * i + 1] = (y * y + z * z * 1.0) * -2.0 + 1.0
    ufuncs.loop(loops[0], loops[1], 2 * n, num, den, ang)
    ufuncs.loop(loops[2], loops[3], n, sin_pitch, pitch, None)
    for i in range(n):
        out[i, k, 0], out[i, k, 1], out[i, k, 2] = ang[2 * i], pitch[i], ang[2 * i + 1]


@numba.njit(**_JIT)
def euler_from_quat(quat, loops):
    """ZYX Euler angles (n, 3) rad of the quaternions ``quat`` (n, 4) w x y z: the compiled twin
    of :func:`quadmfc.flight.attitude.euler_from_quat` (``loops`` as :func:`log_tick`'s)."""
    out = np.empty((quat.shape[0], 1, 3))
    _euler_into(quat, 0, 0, out, loops)
    return out[:, 0, :]


@numba.njit(**_JIT)
def log_tick(k, measured, qpos, qvel, qacc, rotor, force, truth, meas, loops):
    """Tick ``k``'s truth into the flight log's (n, K, ...) arrays, as Loop._sense copies it, and
    with ``measured`` the measurement too (no sensor effect: it is the truth). ``truth`` = the
    logged position, velocity (m, m/s world), quaternion (w x y z), body rates (rad/s),
    acceleration (m/s^2 world), rotor thrusts (N), specific force (m/s^2 body) and Euler angles
    (rad, ZYX) from the batch's ``qpos`` (n, 7), ``qvel`` (n, 6), ``qacc``, the rotor thrusts
    ``rotor`` (n, 4) and the specific ``force`` (n, 3); ``meas`` = the meas_* arrays of
    position, velocity, quaternion, Euler angles, body rates, specific force; ``loops`` numpy's
    arctan2 and arcsin loops (:func:`_euler_into`)."""
    pos, vel, quat, omega, acc, rotor_log, force_log, euler = truth
    for i in range(qpos.shape[0]):
        for c in range(3):
            pos[i, k, c] = qpos[i, c]
            vel[i, k, c] = qvel[i, c]
            omega[i, k, c] = qvel[i, 3 + c]
            acc[i, k, c] = qacc[i, c]
            force_log[i, k, c] = force[i, c]
        for c in range(4):
            quat[i, k, c] = qpos[i, 3 + c]
            rotor_log[i, k, c] = rotor[i, c]
    _euler_into(qpos, 3, k, euler, loops)
    if not measured:
        return
    m_pos, m_vel, m_quat, m_euler, m_omega, m_force = meas
    for i in range(qpos.shape[0]):
        for c in range(3):
            m_pos[i, k, c] = qpos[i, c]
            m_vel[i, k, c] = qvel[i, c]
            m_euler[i, k, c] = euler[i, k, c]
            m_omega[i, k, c] = qvel[i, 3 + c]
            m_force[i, k, c] = force[i, c]
        for c in range(4):
            m_quat[i, k, c] = qpos[i, 3 + c]


# public names of the three above, for the position controllers' kernels
# (quadmfc.controllers.kernels)
maximum, minimum, clip = _lo, _hi, _clip


@numba.njit(**_JIT, inline="always")
def _error_quaternion(target, quat, i, out):
    """``out`` (4,) = conj(q_d) (x) q of row ``i``: quadmfc.flight.attitude.error_quaternion."""
    for r in range(4):
        acc = target[i, r, 0] * quat[i, 0]
        for c in range(1, 4):
            acc += target[i, r, c] * quat[i, c]
        out[r] = acc


_HALF_SIN = -0.5 * math.pi  # quat_from_euler's shift: cos(x - pi/2) stands for sin(x)
# quat_from_euler's q = P[a] + sign P[b] over the products P[4 r + 2 p + y] of the half-angle
# cosines and sines (0 cos, 1 sin); conjugate_product_matrix's M[i, j] = sign q[index]
_P_A, _P_B, _P_SIGN = (0, 4, 2, 1), (7, 3, 5, 6), (1.0, -1.0, 1.0, -1.0)
_CONJ_INDEX = ((0, 1, 2, 3), (1, 0, 3, 2), (2, 3, 0, 1), (3, 2, 1, 0))
_CONJ_SIGN = ((1.0, 1.0, 1.0, 1.0), (-1.0, 1.0, 1.0, -1.0), (-1.0, -1.0, 1.0, 1.0),
              (-1.0, 1.0, -1.0, 1.0))


@numba.njit(**_JIT)
def target_from_euler(euler, out):
    """``out`` (n, 4, 4) = conjugate_product_matrix(quat_from_euler(``euler``)) of the desired
    ZYX angles (n, 3) rad (quadmfc.flight.attitude: the attitude loops' ``set_target``)."""
    half = np.empty(6)
    prod = np.empty(8)
    q = np.empty(4)
    for i in range(euler.shape[0]):
        for a in range(3):
            half[2 * a] = math.cos(0.5 * euler[i, a] + 0.0)
            half[2 * a + 1] = math.cos(0.5 * euler[i, a] + _HALF_SIN)
        for r in range(2):
            for p in range(2):
                for y in range(2):
                    prod[4 * r + 2 * p + y] = half[r] * half[2 + p] * half[4 + y]
        for c in range(4):
            q[c] = prod[_P_A[c]] + prod[_P_B[c]] * _P_SIGN[c]
        for r in range(4):
            for c in range(4):
                out[i, r, c] = q[_CONJ_INDEX[r][c]] * _CONJ_SIGN[r][c]


@numba.njit(**_JIT)
def attitude_torque(target, quat, rates, k_rate, minus_k_angle, max_rate, ki_dt, i_limit,
                    integral, use_integral, out):
    """Body torques ``out`` (n, 3) N m of the cascaded attitude PID, from ``target`` (n, 4, 4)
    (conjugate_product_matrix of the desired quaternion), ``quat`` (n, 4) w x y z and ``rates``
    (n, 3) rad/s body; gains (n, 3), ``max_rate`` (n,) rad/s; ``integral`` (n, 3) N m is
    advanced in place when ``use_integral``."""
    q_err = np.empty(4)
    for i in range(quat.shape[0]):
        _error_quaternion(target, quat, i, q_err)
        sign = math.copysign(2.0, q_err[0])
        m = max_rate[i]
        for a in range(3):
            err = q_err[a + 1] * sign
            rate_d = _hi(_lo(minus_k_angle[i, a] * err, -m), m)
            torque = k_rate[i, a] * (rate_d - rates[i, a])
            if use_integral:
                integral[i, a] = _clip(integral[i, a] - ki_dt[i, a] * err,
                                       -i_limit[i, a], i_limit[i, a])
                torque += integral[i, a]
            out[i, a] = torque


@numba.njit(**_JIT)
def lee_torque(target, quat, rates, minus_k_r, k_w, inertia, out):
    """Lee et al.'s SO(3) attitude law: body torques ``out`` (n, 3) N m =
    -k_R e_R - k_w omega + omega x J omega, e_R = 2 w_e v_e of q_e = conj(q_d) q (``target``
    (n, 4, 4) as for :func:`attitude_torque`), ``quat`` (n, 4) w x y z, ``rates`` (n, 3) rad/s
    body; gains and the inertia's diagonal (n, 3)."""
    q_err = np.empty(4)
    jw = np.empty(3)
    for i in range(quat.shape[0]):
        _error_quaternion(target, quat, i, q_err)
        w2 = 2.0 * q_err[0]
        for a in range(3):
            jw[a] = inertia[i, a] * rates[i, a]
        for a in range(3):
            b, c = (a + 1) % 3, (a + 2) % 3
            gyro = rates[i, b] * jw[c] - rates[i, c] * jw[b]
            out[i, a] = (minus_k_r[i, a] * (w2 * q_err[a + 1]) - k_w[i, a] * rates[i, a]) + gyro


@numba.njit(**_JIT)
def mix(thrust, torque, collective, torques, tmax, out, saturated):
    """Rotor thrusts ``out`` (n, 4) N from the collective ``thrust`` (n,) N and body ``torque``
    (n, 3) N m: ``collective`` (n, 4) and ``torques`` (n, 3, 4) are the rows of the inverse
    wrench map, ``tmax`` (n, 4) N the rotors' limits; ``saturated`` (n,) set for the rows the
    limits changed (:class:`quadmfc.flight.mixer.Mixer`'s priorities). Returns whether any
    row saturated."""
    raw = np.empty(4)
    att = np.empty(4)
    body = np.empty(4)
    anysat = False
    for i in range(thrust.shape[0]):
        sat = False
        for c in range(4):
            acc = torque[i, 0] * torques[i, 0, c]
            acc += torque[i, 1] * torques[i, 1, c]
            acc += torque[i, 2] * torques[i, 2, c]
            raw[c] = thrust[i] * collective[i, c] + acc
            if raw[c] < 0.0 or raw[c] > tmax[i, c]:
                sat = True
        saturated[i] = sat
        if not sat:
            for c in range(4):
                out[i, c] = raw[c]
            continue
        anysat = True
        # the numpy twin's _saturate, one row: roll/pitch share, collective, then yaw
        tmin = tmax[i, 0]
        for c in range(1, 4):
            tmin = _hi(tmin, tmax[i, c])
        for c in range(4):
            att[c] = torque[i, 0] * torques[i, 0, c] + torque[i, 1] * torques[i, 1, c]
        amax, amin = att[0], att[0]
        for c in range(1, 4):
            amax, amin = _lo(amax, att[c]), _hi(amin, att[c])
        scale = _hi(1.0, tmin / _lo(amax - amin, 1e-12))
        level = thrust[i] * collective[i, 0]
        for c in range(4):
            att[c] = att[c] * scale
            if c:
                level += thrust[i] * collective[i, c]
        level = level / 4.0
        amin = att[0]
        for c in range(1, 4):
            amin = _hi(amin, att[c])
        lo = -amin
        factor = _lo(level, 0.0) / lo if lo > level else 1.0
        for c in range(4):
            att[c] = att[c] * factor
        hi = tmax[i, 0] - att[0]
        for c in range(1, 4):
            hi = _hi(hi, tmax[i, c] - att[c])
        shift = _hi(level, hi) - level
        room = np.inf
        for c in range(4):
            body[c] = thrust[i] * collective[i, c] + shift + att[c]
            yaw = torque[i, 2] * torques[i, 2, c]
            if yaw > 0:
                room = _hi(room, (tmax[i, c] - body[c]) / yaw)
            elif yaw < 0:
                room = _hi(room, -body[c] / yaw)
        k = _clip(room, 0.0, 1.0)
        for c in range(4):
            out[i, c] = _clip(body[c] + k * (torque[i, 2] * torques[i, 2, c]), 0.0, tmax[i, c])
    return anysat


@numba.njit(**_JIT)
def lag_constants(thrusts, act, tau_up, tau_down, out):
    """The motor lag's time constant per rotor ``out`` (n, 4) s: ``tau_up`` where the command
    ``thrusts`` (n, 4) N is above the lagged thrust ``act``, else ``tau_down`` (all (n, 4))."""
    for i in range(thrusts.shape[0]):
        for c in range(4):
            out[i, c] = tau_up[i, c] if thrusts[i, c] > act[i, c] else tau_down[i, c]


@numba.njit(**_JIT)
def rotor_wrench(act, quat, air, rates, drag_map, quat_to_r, out):
    """RotorS's rotor drag ``out`` (n, 2, 3): force (N) and torque (N m) at the centre of mass,
    world frame, from the lagged thrusts ``act`` (n, 4) N, ``quat`` (n, 4) w x y z, the air
    velocity ``air`` (n, 3) m/s world and the body rates ``rates`` (n, 3) rad/s; ``drag_map``
    (n, 24, 6) per flight, ``quat_to_r`` (16, 9) (:mod:`quadmfc.world.forces.aero`)."""
    qq = np.empty(16)
    rot = np.empty(9)
    y = np.empty(6)
    speed = np.empty(4)
    body = np.empty(6)
    for i in range(act.shape[0]):
        for a in range(4):
            speed[a] = math.sqrt(act[i, a])
            for b in range(4):
                qq[4 * a + b] = quat[i, a] * quat[i, b]
        for k in range(9):
            acc = qq[0] * quat_to_r[0, k]
            for m in range(1, 16):
                acc += qq[m] * quat_to_r[m, k]
            rot[k] = acc
        for j in range(3):  # R^T air
            y[j] = (rot[j] * air[i, 0] + rot[3 + j] * air[i, 1]) + rot[6 + j] * air[i, 2]
            y[3 + j] = rates[i, j]
        for m in range(6):
            acc = speed[0] * y[0] * drag_map[i, 0, m]
            for r in range(1, 24):
                acc += speed[r // 6] * y[r % 6] * drag_map[i, r, m]
            body[m] = acc
        for a in range(2):
            for r in range(3):
                out[i, a, r] = ((rot[3 * r] * body[3 * a] + rot[3 * r + 1] * body[3 * a + 1])
                                + rot[3 * r + 2] * body[3 * a + 2])



@numba.njit(**_JIT, inline="always")
def _mix_into(thrust, torque, collective, torques, tmax, thrusts, saturated):
    """:func:`mix` into ``thrusts``, ``saturated`` (n,) or-ed with the rows it limited."""
    n = thrust.shape[0]
    sat = np.empty(n, dtype=np.bool_)
    anysat = mix(thrust, torque, collective, torques, tmax, thrusts, sat)
    for i in range(n):
        saturated[i] = saturated[i] or sat[i]
    return anysat


@numba.njit(**_JIT)
def attitude_tick(quat, rates, thrust, saturated, thrusts, target, k_rate, minus_k_angle,
                  max_rate, ki_dt, i_limit, integral, use_integral, collective, torques, tmax):
    """One attitude tick, compiled: :func:`attitude_torque` then :func:`mix` into ``thrusts``
    (n, 4) N (what the plant's step is then given); ``saturated`` (n,) is or-ed with the rows
    the mixer limited. Returns whether any was."""
    torque = np.empty((quat.shape[0], 3))
    attitude_torque(target, quat, rates, k_rate, minus_k_angle, max_rate, ki_dt, i_limit,
                    integral, use_integral, torque)
    return _mix_into(thrust, torque, collective, torques, tmax, thrusts, saturated)


@numba.njit(**_JIT)
def lee_tick(quat, rates, thrust, saturated, thrusts, target, minus_k_r, k_w, inertia,
             collective, torques, tmax):
    """One attitude tick of Lee's own law, compiled: :func:`lee_torque` then :func:`mix`, as
    :func:`attitude_tick` (the control callback's tick for Lee's controller)."""
    torque = np.empty((quat.shape[0], 3))
    lee_torque(target, quat, rates, minus_k_r, k_w, inertia, torque)
    return _mix_into(thrust, torque, collective, torques, tmax, thrusts, saturated)


@numba.njit(**_JIT)
def period_start(thrust, held, saturated, user, ids, every, floats, slot, at, tk):
    """The callback path's start of a position period (quadmfc.flight.callback.Period.fly): the
    command ``thrust`` (n,) N into the slot's ``held`` (n,), its ``saturated`` (n,) flags
    cleared, the period's start ``tk`` (s) into ``floats[slot, at]``, and the step counter
    ``user[:, 3]`` set to 0 for the flights ``ids`` (every flight if ``every``)."""
    for i in range(thrust.shape[0]):
        held[i] = thrust[i]
        saturated[i] = 0
    floats[slot, at] = tk
    if every:
        for i in range(user.shape[0]):
            user[i, 3] = 0.0
    else:
        for i in ids:
            user[i, 3] = 0.0


@numba.njit(**_JIT)
def period_end(saturated, sat_now, user, key):
    """The end of that period: ``saturated`` (n,) or-ed into ``sat_now`` (n,) bool; returns
    whether a flight lost its tag (``user[i, 0]`` is no longer ``key``: MuJoCo reset it)."""
    lost = False
    for i in range(saturated.shape[0]):
        sat_now[i] = sat_now[i] or saturated[i] != 0
        lost = lost or user[i, 0] != key
    return lost

