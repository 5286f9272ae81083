"""The hummingbird: Table I constants, the MuJoCo model and the rotor geometry read back from it.

Frames: world ENU (z up); body x forward, y left, z up. Rotor order and spin as RotorS (notes):
0 at +x cw, 1 at +y ccw, 2 at -x cw, 3 at -y ccw.
"""

from dataclasses import dataclass

import mujoco
import numpy as np

from quadmfc.resources import model_path

# Table I of the paper, completed from RotorS's hummingbird (notes, "The vehicle").
G = 9.81  # m/s^2
MASS_KG = 0.716
INERTIA_KGM2 = (0.007, 0.007, 0.012)
ARM_M = 0.17
K_F = 8.54858e-6  # N s^2, thrust = K_F w^2
K_M = 0.016  # m, yaw drag torque = K_M * thrust
W_MAX = 838.0  # rad/s
THRUST_MAX_N = K_F * W_MAX**2  # 6.0032 N per rotor
TAU_UP_S = 0.0125  # motor lag speeding up
TAU_DOWN_S = 0.025  # motor lag slowing down
SPIN = (-1, 1, -1, 1)  # RotorS direction: -1 cw, +1 ccw (spin vector along body +z)

BODY = "quad"
PAYLOAD = "payload"


def build_model(
    sim_dt: float = 0.001,
    payload_mass_kg: float = 0.0,
    payload_offset_m: tuple[float, float, float] = (0.0, 0.0, -0.03),
) -> mujoco.MjModel:
    """Compile the MJCF with the physics timestep and a payload rigidly attached to the body.

    The payload body is always present (mass 0 when there is none) so that a batch can give each
    flight its own payload mass with ``Batch.expand('body_mass')`` and ``set_const``. Its inertia
    is that of a point mass, which MuJoCo adds at the offset (parallel-axis term included).
    """
    spec = mujoco.MjSpec.from_file(str(model_path()))
    spec.option.timestep = sim_dt
    body = spec.body(BODY).add_body(name=PAYLOAD, pos=list(payload_offset_m))
    body.explicitinertial = True
    body.mass = payload_mass_kg
    body.inertia = [0.0, 0.0, 0.0]
    body.add_geom(
        name="payload", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.02, 0.015],
        contype=0, conaffinity=0, group=1, mass=0.0,
        rgba=[0.9, 0.7, 0.1, 1.0 if payload_mass_kg > 0 else 0.0],
    )
    return spec.compile()


@dataclass(frozen=True)
class RotorGeometry:
    """What the mixer needs, read from the compiled model so the two cannot disagree.

    ``wrench_of_thrusts`` (4x4) maps the four rotor thrusts (N) to body [collective thrust (N),
    roll torque, pitch torque, yaw torque (N m)]; ``thrusts_of_wrench`` is its inverse.
    """

    positions_m: np.ndarray  # (4, 3) rotor sites in the body frame
    yaw_per_newton_m: np.ndarray  # (4,) yaw torque per N of thrust (+/- K_M)
    thrust_max_n: np.ndarray  # (4,)
    wrench_of_thrusts: np.ndarray
    thrusts_of_wrench: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "RotorGeometry":
        sites = model.actuator_trnid[:, 0]
        pos = model.site_pos[sites].copy()
        axis_z = model.actuator_gear[:, 2]
        yaw = model.actuator_gear[:, 5].copy()
        # torque of a force f z_hat applied at r: r x (0, 0, f) = (r_y f, -r_x f, 0)
        wrench = np.stack([axis_z, pos[:, 1] * axis_z, -pos[:, 0] * axis_z, yaw])
        return cls(
            positions_m=pos,
            yaw_per_newton_m=yaw,
            thrust_max_n=model.actuator_ctrlrange[:, 1].copy(),
            wrench_of_thrusts=wrench,
            thrusts_of_wrench=np.linalg.inv(wrench),
        )
