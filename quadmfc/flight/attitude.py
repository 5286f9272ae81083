"""The attitude inner loop: roll/pitch angle PID with rate damping, and yaw hold.

An angle loop asks a body rate, limited to ``max_rate_dps``, and a rate loop turns the rate
error into torque, plus an integral of the angle error. Unsaturated, each axis is
J phi'' = J w_n^2 (phi_d - phi) - J 2 zeta w_n phi': natural frequency w_n, damping zeta, whatever
the inertia; the rate limit keeps large tilt steps (take-off, set points) from overshooting
while the torque saturates. Why these defaults:
- roll/pitch w_n = 40 rad/s, zeta = 1: the iPD's xy loop needs a fast inner loop (notes: about
  20 rad/s or more, for an ideal inner loop). With this model's motor lag (12.5-25 ms) and 500 Hz
  update, 25 rad/s let the iPD (k_d = 11.5 1/s plus the lambda lag of 0.1 s) oscillate on the
  set point and the square; 40 rad/s flies all four scenarios without a limit cycle. zeta = 1
  because the motor lag adds the overshoot: measured alone, a 0.1 rad roll step overshoots
  2.6 % at zeta = 1 and 19 % at zeta = 0.8.
- no angle integral by default (``roll_pitch_integral_rps`` = 0): nothing biases this symmetric
  vehicle's attitude, and an integral's slow mode (0.5 rad/s: 5 % overshoot, 2 % settling
  0.8 s instead of 0.26 s) feeds straight into the iPD's xy loop. Set it for an off-centre load.
- a rate limit of 180 deg/s, so large tilt steps at take-off do not wind the torque into
  saturation.
- yaw w_n = 6 rad/s, zeta = 0.9: yaw torque is only k_M times a thrust difference (at most about
  0.1 N m), so a gentle yaw loop leaves the rotors for roll, pitch and thrust.
The desired attitude is given as ZYX Euler angles (yaw, pitch, roll), the paper's convention;
the body rates p, q, r (MuJoCo's free-joint qvel[3:6], body frame) are what the rate loop damps.
"""

from dataclasses import dataclass

import numpy as np

from quadmfc.schema import param, positive


@dataclass(frozen=True)
class AttitudeParams:
    roll_pitch_natural_freq_rps: float = param(40.0, "roll/pitch loop natural frequency, rad/s",
                                               positive, "a positive number")
    roll_pitch_damping: float = param(1.0, "roll/pitch damping ratio", positive,
                                      "a positive number")
    roll_pitch_integral_rps: float = param(0.0, "roll/pitch integral rate, 1/s (0: none)",
                                           lambda v: v >= 0, "a number >= 0")
    integral_limit_deg: float = param(5.0, "anti-windup clamp on the integral, deg",
                                      lambda v: v >= 0, "a number >= 0")
    max_rate_dps: float = param(180.0, "largest roll/pitch/yaw rate the angle loop asks, deg/s",
                                positive, "a positive rate")
    yaw_natural_freq_rps: float = param(6.0, "yaw loop natural frequency, rad/s", positive,
                                        "a positive number")
    yaw_damping: float = param(0.9, "yaw damping ratio", positive, "a positive number")


# euler_from_quat in a dozen array operations: the products q_i q_j of the quaternion, then the
# five combinations the ZYX angles need (sin/cos of roll, sin pitch, sin/cos of yaw).
_QQ_A = np.array([1, 5, 2, 3, 10])  # w x, x x, w y, w z, y y  (index 4 i + j of q_i q_j)
_QQ_B = np.array([11, 10, 13, 6, 15])  # y z, y y, z x, x y, z z
_QQ_SIGN = np.array([1.0, 1.0, -1.0, 1.0, 1.0])
_QQ_SCALE = np.array([2.0, -2.0, 2.0, 2.0, -2.0])
_QQ_OFFSET = np.array([0.0, 1.0, 0.0, 0.0, 1.0])


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (roll, pitch, yaw), rad, (n, 3), from MuJoCo quaternions (n, 4) w x y z.

    roll = atan2(2 (w x + y z), 1 - 2 (x^2 + y^2)), pitch = asin(2 (w y - z x)),
    yaw = atan2(2 (w z + x y), 1 - 2 (y^2 + z^2)).
    """
    qq = (q[:, :, None] * q[:, None, :]).reshape(-1, 16)
    v = (qq[:, _QQ_A] + qq[:, _QQ_B] * _QQ_SIGN) * _QQ_SCALE + _QQ_OFFSET
    out = np.empty((len(q), 3))
    out[:, 0::2] = np.arctan2(v[:, 0::3], v[:, 1::3])
    out[:, 1] = np.arcsin(np.minimum(np.maximum(v[:, 2], -1.0), 1.0))
    return out


# quat_from_euler: q = q_z(yaw) q_y(pitch) q_x(roll) is trilinear in the half-angle cosines and
# sines; P holds the 8 products (index 4 r + 2 p + y, 0 = cos, 1 = sin) and each component
# of q is the sum of two of them.
_HALF_INDEX = np.array([0, 0, 1, 1, 2, 2])
_HALF_SHIFT = np.array([0.0, -0.5 * np.pi] * 3)  # cos(x - pi/2) = sin(x)
_P_A = np.array([0, 4, 2, 1])  # c c c, s c c, c s c, c c s
_P_B = np.array([7, 3, 5, 6])  # s s s, c s s, s c s, s s c
_P_SIGN = np.array([1.0, -1.0, 1.0, -1.0])


def quat_from_euler(euler: np.ndarray) -> np.ndarray:
    """Quaternions (n, 4) w x y z of ZYX Euler angles (n, 3): q = q_z(yaw) q_y(pitch) q_x(roll)."""
    v = np.cos(0.5 * euler[:, _HALF_INDEX] + _HALF_SHIFT)  # cr sr cp sp cy sy
    prod = (v[:, 0:2, None, None] * v[:, None, 2:4, None] * v[:, None, None, 4:6]).reshape(-1, 8)
    return prod[:, _P_A] + prod[:, _P_B] * _P_SIGN


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b per row, for (n,3) and (n,3) or (3,) float arrays: ``np.cross``'s arithmetic
    (each component a1 b2 - a2 b1, ... of two rounded products, in its order: the same bits)
    without its axis handling, which costs more than the products for a batch (about 20 us a
    call at n = 100)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), np.result_type(a, b))
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Body-frame vectors v (n,3) in the world frame, for quaternions q (n,4) w x y z:
    v + 2 w (r x v) + 2 r x (r x v), r the vector part."""
    w, r = q[:, :1], q[:, 1:]
    c = cross(r, v)
    return v + 2.0 * (w * c + cross(r, c))


# conj(q) (x) p = M(q) p with M(q)[i, j] = sign[i, j] * q[index[i, j]] (Hamilton product)
_CONJ_INDEX = np.array([[0, 1, 2, 3], [1, 0, 3, 2], [2, 3, 0, 1], [3, 2, 1, 0]])
_CONJ_SIGN = np.array([[1.0, 1.0, 1.0, 1.0], [-1.0, 1.0, 1.0, -1.0],
                       [-1.0, -1.0, 1.0, 1.0], [-1.0, 1.0, -1.0, 1.0]])


def conjugate_product_matrix(q: np.ndarray) -> np.ndarray:
    """(n, 4, 4) M with M @ p = conj(q) (x) p, for quaternions (n, 4) w x y z."""
    return q[:, _CONJ_INDEX] * _CONJ_SIGN


def error_quaternion(target: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """conj(q_d) (x) q (n, 4), the rotation from the desired attitude to the actual one (body
    axes), with ``target`` = conjugate_product_matrix(q_d). A row sum: a stacked matmul may
    round differently with the batch size (it did: tests/test_controller_contract.py), and a
    flight must not change with the company it keeps."""
    return (target * quat[:, None, :]).sum(axis=2)


class AttitudeController:
    """``set_target(cmd)`` at the position-loop rate (``cmd.attitude`` (n,3): desired roll,
    pitch, yaw, rad);
    ``update(quat (n,4) w x y z, rates (n,3) body rad/s) -> body torques (n,3) N m`` at the
    attitude rate; ``dt`` is the attitude-loop period (s).

    The angle error is the rotation vector of q_d^-1 q (body axes), taken the short way round:
    for small errors it is the roll, pitch and yaw errors themselves, and it needs no
    trigonometry at the attitude rate (the desired quaternion changes only at the position-loop
    rate).
    """

    def __init__(self, params: AttitudeParams, inertia: np.ndarray, n: int, dt: float):
        wn = np.array([params.roll_pitch_natural_freq_rps] * 2 + [params.yaw_natural_freq_rps])
        zeta = np.array([params.roll_pitch_damping] * 2 + [params.yaw_damping])
        inertia = np.asarray(inertia, dtype=float)
        # cascade: rate_d = k_angle e (limited), torque = J k_rate (rate_d - omega);
        # unlimited it is J phi'' = J k_rate k_angle e - J k_rate phi', so
        # w_n^2 = k_rate k_angle and 2 zeta w_n = k_rate.
        self.k_rate = inertia * 2.0 * zeta * wn  # N m s / rad
        self.k_angle = wn / (2.0 * zeta)  # 1/s
        self._minus_k_angle = -self.k_angle
        self.kp = self.k_rate * self.k_angle  # = J w_n^2, N m / rad
        self._max_rate = np.deg2rad(params.max_rate_dps)
        ki_rate = np.array([params.roll_pitch_integral_rps] * 2 + [0.0])
        self._ki_dt = self.kp * ki_rate * dt  # integral accumulated in N m
        self._use_integral = bool(np.any(ki_rate > 0))
        self._i_limit = self.kp * np.deg2rad(params.integral_limit_deg)
        self._integral = np.zeros((n, 3))
        self._target = conjugate_product_matrix(np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))

    def reset(self) -> None:
        self._integral[:] = 0.0

    def set_target(self, cmd) -> None:
        self._target = conjugate_product_matrix(quat_from_euler(cmd.attitude))

    def update(self, quat: np.ndarray, rates: np.ndarray) -> np.ndarray:
        q_err = error_quaternion(self._target, quat)
        # actual minus desired, small-angle rotation vector 2 vec(q_err), the short way round
        err = q_err[:, 1:] * np.copysign(2.0, q_err[:, :1])
        rate_d = np.minimum(np.maximum(self._minus_k_angle * err, -self._max_rate),
                            self._max_rate)
        torque = self.k_rate * (rate_d - rates)
        if self._use_integral:
            integral = self._integral
            integral -= self._ki_dt * err
            np.clip(integral, -self._i_limit, self._i_limit, out=integral)
            torque += integral
        return torque


class CompiledAttitudeController(AttitudeController):
    """:class:`AttitudeController` with its ``update`` compiled
    (:func:`quadmfc.flight.kernels.attitude_torque`): the same torques, bit for bit."""

    def __init__(self, params: AttitudeParams, inertia: np.ndarray, n: int, dt: float):
        super().__init__(params, inertia, n, dt)
        from quadmfc.flight import kernels

        self._kernel = kernels.attitude_torque
        self._target_kernel = kernels.target_from_euler
        self._target = np.ascontiguousarray(self._target)
        # the gains per flight, (n, 3) and (n,), as the kernel reads them
        self._rows = tuple(np.ascontiguousarray(np.broadcast_to(x, (n, *np.shape(x))),
                                                dtype=float)
                           for x in (self.k_rate, self._minus_k_angle, self._max_rate,
                                     self._ki_dt, self._i_limit))


    def set_target(self, cmd) -> None:
        # in place: :attr:`kernel_args` hands the kernel this very array
        self._target_kernel(np.asarray(cmd.attitude, dtype=float), self._target)

    @property
    def kernel_args(self) -> tuple:
        """What :func:`quadmfc.flight.kernels.attitude_torque` reads after quat and rates: the
        target, the gains, the integral (live arrays, written in place)."""
        return (self._target, *self._rows, self._integral, self._use_integral)

    def update(self, quat: np.ndarray, rates: np.ndarray) -> np.ndarray:
        out = np.empty((len(quat), 3))
        self._kernel(self._target, quat, rates, *self._rows, self._integral,
                     self._use_integral, out)
        return out
