"""The airframes: the MuJoCo models, and every vehicle constant read back from them.

Each MJCF holds each number once: the hummingbird's ``models/quadrotor.xml`` (paper Table I,
completed from RotorS's hummingbird as in the notes), the Crazyflie's ``models/crazyflie.xml``
(each number cited in its comments); :class:`Vehicle` reads them from the compiled model, so
the controllers, the mixer, the metrics and the recording cannot disagree with the physics.

Frames: world ENU (z up); body x forward, y left, z up. Rotor order and spin as RotorS (notes):
the hummingbird ('+') 0 at +x cw, 1 at +y ccw, 2 at -x cw, 3 at -y ccw; the Crazyflie ('x')
0 front right cw, 1 front left ccw, 2 back left cw, 3 back right ccw.
"""

from dataclasses import dataclass

import mujoco
import numpy as np

from quadmfc.resources import DEFAULT_VEHICLE, model_path

G = 9.81  # m/s^2, the model's |gravity| (checked against the model in tests/test_vehicle.py)
BODY = "quad"
PAYLOAD = "payload"
_LOG_SET = False  # MuJoCo's log has been pointed away from the working folder


def mujoco_log(console: bool = True) -> None:
    """Where MuJoCo's own warnings (say, an unstable simulation) go: stderr, or nowhere when
    ``console`` is false (``--quiet``); never a ``MUJOCO_LOG.TXT`` in the working folder.
    :func:`build_model` sets stderr the first time, unless this was called before."""
    global _LOG_SET
    config = mujoco.MjLogConfig.get()
    config.logto_file = False
    config.logto_console = console
    config.set()
    _LOG_SET = True


def build_model(
    sim_dt: float = 0.001,
    payload_mass_kg: float = 0.0,
    payload_offset_m: tuple[float, float, float] = (0.0, 0.0, -0.03),
    vehicle: str = DEFAULT_VEHICLE,
    nuserdata: int = 0,
) -> mujoco.MjModel:
    """Compile the MJCF with the physics timestep and a payload rigidly attached to the body.

    The payload body is always present (mass 0 when there is none) so that a batch can give each
    flight its own payload mass with ``Batch.expand('body_mass')`` and ``set_const``. Its inertia
    is that of a point mass, which MuJoCo adds at the offset (parallel-axis term included).
    ``vehicle`` names the airframe (:data:`quadmfc.resources.MODELS`).
    ``nuserdata``: the MjData's ``userdata`` size (the compiled control callback's per-flight tag,
    :mod:`quadmfc.flight.callback`; the physics never reads it).
    """
    if not _LOG_SET:  # every model is built here: the API, sweeps, tuning and Ray workers too
        mujoco_log()
    spec = mujoco.MjSpec.from_file(str(model_path(vehicle)))
    spec.option.timestep = sim_dt
    spec.nuserdata = nuserdata
    # float64 arrays, not lists: converting a list runs Python code inside MuJoCo's bindings,
    # where a Ctrl-C (KeyboardInterrupt) comes out as "TypeError: incompatible function
    # arguments"; an array is taken as it is and the interrupt arrives after the call
    body = spec.body(BODY).add_body(name=PAYLOAD,
                                    pos=np.asarray(payload_offset_m, dtype=np.float64))
    body.explicitinertial = True
    body.mass = payload_mass_kg
    body.inertia = np.zeros(3)
    body.add_geom(
        name="payload", type=mujoco.mjtGeom.mjGEOM_BOX, size=np.array([0.02, 0.02, 0.015]),
        contype=0, conaffinity=0, group=1, mass=0.0,
        rgba=np.array([0.9, 0.7, 0.1, 1.0 if payload_mass_kg > 0 else 0.0]),
    )
    return spec.compile()


@dataclass(frozen=True)
class RotorGeometry:
    """What the mixer needs, read from the compiled model so the two cannot disagree.

    ``wrench_of_thrusts`` (4x4) maps the four rotor thrusts (N) to body [collective thrust (N),
    roll torque, pitch torque, yaw torque (N m)]; ``thrusts_of_wrench`` is its inverse.
    """

    positions_m: np.ndarray  # (4, 3) rotor sites in the body frame
    yaw_per_newton_m: np.ndarray  # (4,) yaw torque per N of thrust (+/- k_M)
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


@dataclass(frozen=True)
class Visual:
    """The vehicle's look, body frame, m: the hub box, the arm capsules, the rotor discs."""

    hub_half_size_m: tuple[float, float, float]
    arm_radius_m: float
    arm_half_length_m: float
    rotor_radius_m: float
    rotor_centers_m: np.ndarray  # (4, 3)


@dataclass(frozen=True)
class Vehicle:
    """The vehicle's constants, SI units, from the compiled model (without the payload).

    ``mass_kg`` and ``inertia_kgm2`` (diagonal, body frame) are the vehicle's own; ``k_f``
    (N s^2: thrust = k_f w^2), ``k_m`` (m: yaw torque = k_M thrust), ``arm_m``, the per-rotor
    ``thrust_max_n``, and the motor lag's ``tau_up_s`` / ``tau_down_s``.
    """

    mass_kg: float
    inertia_kgm2: tuple[float, float, float]
    arm_m: float
    k_f: float
    k_m: float
    thrust_max_n: float
    rotor_speed_max_radps: float
    tau_up_s: float
    tau_down_s: float
    rest_height_m: float
    geometry: RotorGeometry
    visual: Visual

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "Vehicle":
        body = model.body(BODY)
        geometry = RotorGeometry.from_model(model)

        def numeric(name: str) -> float:
            return float(model.numeric(name).data[0])

        def geom(name: str):
            return model.geom(name)

        props = [geom(f"prop{i}") for i in range(4)]
        return cls(
            mass_kg=float(body.mass[0]),
            inertia_kgm2=tuple(float(x) for x in body.inertia),
            arm_m=float(np.linalg.norm(geometry.positions_m, axis=1).mean()),
            k_f=numeric("k_f"),
            k_m=float(np.abs(geometry.yaw_per_newton_m).mean()),
            thrust_max_n=float(geometry.thrust_max_n.min()),
            rotor_speed_max_radps=numeric("rotor_speed_max_radps"),
            tau_up_s=float(model.actuator_dynprm[0, 0]),
            tau_down_s=numeric("tau_down_s"),
            rest_height_m=float(body.pos[2]),
            geometry=geometry,
            visual=Visual(
                hub_half_size_m=tuple(float(x) for x in geom("hub").size),
                arm_radius_m=float(geom("arm_x").size[0]),
                arm_half_length_m=float(geom("arm_x").size[1]),
                rotor_radius_m=float(props[0].size[0]),
                rotor_centers_m=np.array([p.pos for p in props]),
            ),
        )

    @property
    def layout(self) -> str:
        """``+`` when rotor 0 sits on the body x axis (the hummingbird), ``x`` when it sits
        between the x and y axes (the Crazyflie)."""
        x, y = np.abs(self.geometry.positions_m[0, :2])
        return "+" if y < 1e-6 * x else "x"

    @property
    def hover_fraction(self) -> float:
        """The share of the rotors' largest thrust that hovering needs, m g / (4 thrust_max)."""
        return self.mass_kg * G / (4 * self.thrust_max_n)

    def rotor_speed(self, thrust: np.ndarray) -> np.ndarray:
        """Rotor speeds, rad/s, from thrusts (N): thrust = k_f w^2."""
        return np.sqrt(np.maximum(thrust, 0.0) / self.k_f)


_DEFAULTS: dict[str, Vehicle] = {}


def default(vehicle: str = DEFAULT_VEHICLE) -> Vehicle:
    """A bundled vehicle's constants (each compiled once): the hummingbird unless ``vehicle``
    names another airframe of :data:`quadmfc.resources.MODELS`."""
    if vehicle not in _DEFAULTS:
        _DEFAULTS[vehicle] = Vehicle.from_model(build_model(vehicle=vehicle))
    return _DEFAULTS[vehicle]
