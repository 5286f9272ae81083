"""The geometric tracking controller on SE(3) of Lee, Leok and McClamroch ("Geometric tracking
control of a quadrotor UAV on SE(3)", CDC 2010), as RotorS's lee_position_controller runs it on
the hummingbird (notes: its law and lee_controller_hummingbird.yaml's gains). It owns its
attitude level (``attitude_loop``): the scenario's ``[attitude]`` table does not apply to it.

Position level, every position period (world ENU, z up, e = x - x_d in m, e' = v - v_d in m/s,
k_x in N/m, k_v in N s/m per axis, m the nominal mass, kg):

    a = (k_x e + k_v e') / m - g e3 - a_ref        (RotorS's "acceleration", m/s^2)

RotorS's world is ENU with z up too, so its formula carries over unchanged: -a = a_ref + g e3 -
(k_x e + k_v e')/m is the thrust acceleration wanted (g e3 at hover), b3_d = -a / |a| the desired
body z, and thrust = -m a . R e3 along the current body z (common.thrust_along_body), within
[0, thrust_max]. With the true mass and a level body the z loop is
x'' = -(k_x / m) e - (k_v / m) e' (0.716 kg: w_n 1.67 rad/s, zeta 0.63); so is x, y as far as
the attitude loop keeps up. R_d from b3_d and the reference yaw as Lee et al. and RotorS
(b2_d = b3_d x b1_h normalised, b1_d = b2_d x b3_d), converted exactly to ZYX angles for the
command (common.vector_command and attitude_from_vector, which also limits the tilt: b3_d at
most tilt_max from the vertical, then the roll/pitch pair at most tilt_max in norm, as for the
PD). The mass it
believes is setup.nominal_mass_kg (Table I's 0.716 kg; RotorS's hummingbird.yaml says 0.68, the
body without rotors: believing that, it would hover (0.716 - 0.68) g / k_x = 0.18 m low).

Attitude level, every attitude period (body frame; k_R in N m/rad, k_w in N m s/rad per axis,
J the diagonal inertia setup.inertia_kgm2): R_d is rebuilt from the commanded ZYX angles, and

    e_R = 1/2 vee(R_d^T R - R^T R_d),  e_w = w - R^T R_d w_d,  w_d = 0 (set points and the
    bundled references hold the yaw; the feedforward of the reference's rotation is left out),
    torque = J (-(k_R / J) e_R - (k_w / J) e_w) + w x J w = -k_R e_R - k_w e_w + w x J w.

RotorS divides the gains by J and multiplies back through its allocation matrix, so the torque
is the same; its code writes the gyroscopic term as w x w, which is zero: we keep Lee et al.'s
w x J w (small here: with J_x = J_y it needs a yaw rate, and the yaw is held). e_R is computed
from the error quaternion q_e = conj(q_d) q = (w_e, v_e): R_e - R_e^T = 4 w_e [v_e]x, so
e_R = 2 w_e v_e, no matrices.
Linearised, each axis is J phi'' = -k_R phi - k_w phi': roll and pitch (0.8, 0.2, J 0.007)
overdamped, poles -4.8 and -23.8 1/s, slower than the cascaded PID's 40 rad/s; yaw (0.025,
0.01, J 0.012) underdamped, zeta 0.29. RotorS runs both levels at its odometry rate (100 Hz);
here the attitude level runs at the attitude rate.
"""

from dataclasses import dataclass

import numpy as np

from quadmfc.contracts import Command, Measurement, Reference, Setup
from quadmfc.controllers.common import E3, column, errors, vector_command
from quadmfc.flight.attitude import (
    conjugate_product_matrix,
    cross,
    error_quaternion,
    quat_from_euler,
)
from quadmfc.flight.vehicle import G
from quadmfc.schema import Vec3, all_non_negative, param


@dataclass(frozen=True)
class LeeParams:
    position_gain: Vec3 = param((2.0, 2.0, 2.0), "k_x per axis, N/m (RotorS hummingbird; "
                                "divided by the mass)", all_non_negative, "3 numbers >= 0")
    velocity_gain: Vec3 = param((1.5, 1.5, 1.5), "k_v per axis, N s/m (RotorS hummingbird)",
                                all_non_negative, "3 numbers >= 0")
    attitude_gain: Vec3 = param((0.8, 0.8, 0.025), "k_R roll, pitch, yaw, N m/rad (RotorS "
                                "hummingbird)", all_non_negative, "3 numbers >= 0")
    angular_rate_gain: Vec3 = param((0.2, 0.2, 0.01), "k_w roll, pitch, yaw, N m s/rad "
                                    "(RotorS hummingbird)", all_non_negative, "3 numbers >= 0")


class LeeAttitude:
    """Lee et al.'s SO(3) attitude law: ``set_target(cmd)`` (cmd.attitude, ZYX rad),
    ``update(quat (n,4) w x y z, rates (n,3) body rad/s) -> torque (n,3) N m``."""

    def __init__(self, k_r: np.ndarray, k_w: np.ndarray, inertia: np.ndarray, n: int):
        self._minus_k_r = -np.asarray(k_r, dtype=float)
        self._k_w = np.asarray(k_w, dtype=float)
        self._inertia = np.asarray(inertia, dtype=float)
        self._target = conjugate_product_matrix(np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))

    def set_target(self, cmd: Command) -> None:
        self._target = conjugate_product_matrix(quat_from_euler(cmd.attitude))

    def attitude_error(self, quat: np.ndarray) -> np.ndarray:
        """e_R = 1/2 vee(R_d^T R - R^T R_d) = 2 w_e v_e (n,3), q_e = conj(q_d) q."""
        q_e = error_quaternion(self._target, quat)
        return 2.0 * q_e[:, :1] * q_e[:, 1:]

    def compiled(self) -> "CompiledLeeAttitude":
        """Its compiled twin (the loop's ``numba`` path), from the same gains."""
        return CompiledLeeAttitude(-self._minus_k_r, self._k_w, self._inertia, len(self._target))

    def update(self, quat: np.ndarray, rates: np.ndarray) -> np.ndarray:
        gyro = cross(rates, self._inertia * rates)
        return self._minus_k_r * self.attitude_error(quat) - self._k_w * rates + gyro


class CompiledLeeAttitude(LeeAttitude):
    """:class:`LeeAttitude` with ``update`` compiled (:func:`quadmfc.flight.kernels.lee_torque`):
    the same torques, bit for bit."""

    def __init__(self, k_r: np.ndarray, k_w: np.ndarray, inertia: np.ndarray, n: int):
        super().__init__(k_r, k_w, inertia, n)
        from quadmfc.flight import kernels

        self._kernel = kernels.lee_torque
        self._target_kernel = kernels.target_from_euler
        self._target = np.ascontiguousarray(self._target)
        self._rows = tuple(np.ascontiguousarray(np.broadcast_to(x, (n, 3)), dtype=float)
                           for x in (self._minus_k_r, self._k_w, self._inertia))

    @property
    def kernel_args(self) -> tuple:
        """What :func:`quadmfc.flight.kernels.lee_torque` reads after quat and rates: the
        target (written in place by ``set_target``) and the gains per flight."""
        return (self._target, *self._rows)

    def set_target(self, cmd: Command) -> None:
        self._target_kernel(np.asarray(cmd.attitude, dtype=float), self._target)

    def update(self, quat: np.ndarray, rates: np.ndarray) -> np.ndarray:
        out = np.empty((len(quat), 3))
        self._kernel(self._target, quat, rates, *self._rows, out)
        return out


class Lee:
    """Lee et al.'s geometric SE(3) controller with RotorS's hummingbird gains, own attitude law."""

    Params = LeeParams

    def __init__(self, params: LeeParams, setup: Setup):
        m = column(setup.nominal_mass_kg)  # (n, 1) when the flights' masses differ
        self._kx_m = np.array(params.position_gain) / m
        self._kv_m = np.array(params.velocity_gain) / m
        self._g = G * E3
        self.params = params
        self.setup = setup

    def reset(self, pos: np.ndarray, vel: np.ndarray, thrust: np.ndarray) -> None:
        pass

    def attitude_loop(self, params, setup: Setup) -> LeeAttitude:
        """Its own SO(3) law (``params``, the cascaded PID's, do not apply)."""
        p = self.params
        return LeeAttitude(p.attitude_gain, p.angular_rate_gain, setup.inertia_kgm2, setup.n)

    def update(self, meas: Measurement, ref: Reference) -> Command:
        e, e_dot = errors(meas, ref)
        f = ref.acc + self._g - (self._kx_m * e + self._kv_m * e_dot)  # -a, m/s^2
        return vector_command(f, meas, ref, self.setup)
