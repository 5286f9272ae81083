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
Angles are ZYX Euler (yaw, pitch, roll) from the MuJoCo quaternion (w, x, y, z); the body rates
p, q, r (qvel[3:6], body frame) stand for the Euler rates, the small-angle relation of the
paper's eq. 6.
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


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (roll, pitch, yaw), rad, (n, 3), from MuJoCo quaternions (n, 4) w x y z."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


class AttitudeController:
    """``update(euler (n,3), rates (n,3), target (n,3)) -> body torques (n,3)`` in N m.

    ``target`` holds the desired roll, pitch, yaw (rad); ``dt`` is the attitude-loop period (s).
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
        self.kp = self.k_rate * self.k_angle  # = J w_n^2, N m / rad
        self._max_rate = np.deg2rad(params.max_rate_dps)
        ki_rate = np.array([params.roll_pitch_integral_rps] * 2 + [0.0])
        self._ki_dt = self.kp * ki_rate * dt  # integral accumulated in N m
        self._i_limit = self.kp * np.deg2rad(params.integral_limit_deg)
        self._integral = np.zeros((n, 3))

    def reset(self) -> None:
        self._integral[:] = 0.0

    def update(self, euler: np.ndarray, rates: np.ndarray, target: np.ndarray) -> np.ndarray:
        err = target - euler
        # yaw error on the short way round
        err[:, 2] = (err[:, 2] + np.pi) % (2.0 * np.pi) - np.pi
        integral = self._integral
        integral += self._ki_dt * err
        np.clip(integral, -self._i_limit, self._i_limit, out=integral)
        rate_d = np.clip(self.k_angle * err, -self._max_rate, self._max_rate)
        return self.k_rate * (rate_d - rates) + integral
