"""Aerodynamic drag (``[aero]``): RotorS's rotor drag and rolling moment, on by default as in the
paper's simulator, and an optional drag of the body, all from the air velocity (vehicle
velocity - wind, :mod:`quadmfc.world.forces.wind`).

Rotor drag, as RotorS's ``gazebo_motor_model`` computes it, per rotor i: the air-relative
velocity of the rotor's hub, v_i = v + Omega x r_i - wind (world), with its component along the
rotor axis (body z) removed, v_perp,i; then

    drag force      F_i = -|w_i| c_d v_perp,i    at the rotor (c_d = 8.06428e-5 N s^2/m)
    rolling moment  M_i = -|w_i| c_m v_perp,i    a torque on the body, world frame, as RotorS's
                                                 AddTorque (c_m = 1e-6 N s^2)

(the rolling moment without the rotor's spin direction: RotorS's form, which leaves the sign
out, so that cw and ccw rotors push alike; kept for fidelity with the paper's simulator)

with w_i = sqrt(T_i / k_f) from the rotor's lagged command T_i (``plant.act``: the speed the
motor is driven at; a k_f scale or a damaged propeller, ``[actuators]`` and
``[[motor_fault]]``, change the thrust that speed gives, not the speed). The forces act
at the rotors, so about the centre of mass they also give sum r_i x F_i; the model returns the
total at the centre of mass, world frame (``xfrc_applied``). Axial motion (along body z) gives
no rotor drag at all. At hover (w = 453.2 rad/s) in a steady wind w the four rotors pull
4 c_d 453.2 w = 0.146 w N downwind (notes).

Body drag (off by default): -k v_air - 1/2 rho C_d A |v_air| v_air at the centre of mass.

Rate: evaluated once per attitude tick from the state at its start and held for the tick's
physics steps (2 at the defaults). tests/test_aero.py measures what that costs against the drag
evaluated every physics step (attitude rate = physics rate).

Per flight: the coefficients are (n,) arrays, each flight's own (:func:`from_scenario` takes one
scenario per flight). The
arithmetic is elementwise or row sums over the 4 rotors and 3 axes (no matrix product over the
batch), so a flight of a batch is bit-identical to the same flight alone.
"""

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np

from quadmfc.flight.stacking import unstack
from quadmfc.schema import non_negative, param
from quadmfc.world.forces import Wrench
from quadmfc.world.forces.wind import WIND, Wind, WindField, field_from_scenario
from quadmfc.world.setup import WorldSetup

ROTOR_DRAG_NS2PM = 8.06428e-5  # RotorS hummingbird rotor_drag_coefficient
ROLLING_MOMENT_NS2 = 1e-6  # RotorS hummingbird rolling_moment_coefficient


@dataclass(frozen=True)
class Aero:
    rotor_drag: bool = param(True, "RotorS's rotor drag and rolling moment (false: none)")
    rotor_drag_ns2pm: float = param(
        ROTOR_DRAG_NS2PM, "rotor drag coefficient c_d: F = -|w| c_d v_perp per rotor, N per "
        "(rad/s x m/s) = N s^2/m", non_negative, "a number >= 0")
    rolling_moment_ns2: float = param(
        ROLLING_MOMENT_NS2, "rolling moment coefficient c_m: M = -|w| c_m v_perp per rotor, "
        "N m per (rad/s x m/s) = N s^2", non_negative, "a number >= 0")
    body_drag_linear_nspm: float = param(0.0, "linear body drag k: -k v_air, N per m/s",
                                         non_negative, "a number >= 0")
    body_drag_cd: float = param(0.0, "body drag coefficient C_d of -1/2 rho C_d A |v| v",
                                non_negative, "a number >= 0")
    body_area_m2: float = param(0.0, "the body's reference area A, m^2", non_negative,
                                "an area >= 0")
    air_density_kgpm3: float = param(1.225, "air density rho, kg/m^3", non_negative,
                                     "a density >= 0")
    update_hz: int = param(
        0, "how often the drag and the wind are evaluated, Hz, each held until the next (0: the "
        "position-loop rate); a multiple of rates.position_hz that divides rates.attitude_hz",
        lambda v: v >= 0, "an integer >= 0")

    def rate_hz(self, rates) -> int:
        """The evaluation rate, Hz: ``update_hz``, or the position-loop rate for 0."""
        return self.update_hz or rates.position_hz

    def check_rates(self, rates) -> tuple[str, str] | None:
        """None, or (key, what is wrong) when ``update_hz`` does not fit the loop rates."""
        rate = self.rate_hz(rates)
        if rates.attitude_hz % rate or rate % rates.position_hz:
            return "update_hz", (f"got {self.update_hz}, expected 0 or a multiple of "
                                 f"position_hz={rates.position_hz} that divides attitude_hz="
                                 f"{rates.attitude_hz}")
        return None


# Quaternion (w x y z) products q_a q_b (index 4 a + b) -> rotation matrix, body to world,
# row-major: R = sum_k (q q)_k _QUAT_TO_R[k].
_QUAT_TO_R = np.zeros((16, 9))
for (i, j), terms in {
    (0, 0): ((1, 0, 0), (1, 1, 1), (-1, 2, 2), (-1, 3, 3)),
    (1, 1): ((1, 0, 0), (-1, 1, 1), (1, 2, 2), (-1, 3, 3)),
    (2, 2): ((1, 0, 0), (-1, 1, 1), (-1, 2, 2), (1, 3, 3)),
    (0, 1): ((2, 1, 2), (-2, 0, 3)), (1, 0): ((2, 1, 2), (2, 0, 3)),
    (0, 2): ((2, 1, 3), (2, 0, 2)), (2, 0): ((2, 1, 3), (-2, 0, 2)),
    (1, 2): ((2, 2, 3), (-2, 0, 1)), (2, 1): ((2, 2, 3), (2, 0, 1)),
}.items():
    for sign, a, b in terms:
        _QUAT_TO_R[4 * a + b, 3 * i + j] += sign
QUAT_TO_R = _QUAT_TO_R  # what the compiled twin (quadmfc.flight.kernels.rotor_wrench) reads


def rotor_drag_map(positions_m: np.ndarray, drag: float, rolling: float) -> np.ndarray:
    """(4, 6, 6): the body-frame wrench [force; torque about the centre of mass] per unit
    |w_i| and per unit component of y = [air velocity of the centre of mass, body rates], both
    body frame, for each rotor i at ``positions_m`` (4, 3): the map is linear in both."""
    out = np.zeros((len(positions_m), 6, 6))
    axis = np.array([0.0, 0.0, 1.0])
    for i, r in enumerate(np.asarray(positions_m, dtype=float)):
        for k in range(6):
            y = np.zeros(6)
            y[k] = 1.0
            hub = y[:3] + np.cross(y[3:], r)
            perp = hub - (hub @ axis) * axis
            force = -drag * perp
            out[i, k, :3] = force
            out[i, k, 3:] = np.cross(r, force) - rolling * perp
    return out


class DragView(NamedTuple):
    """Rotor drag for a compiled caller: ``drag_map`` (n, 24, 6) as
    :func:`quadmfc.flight.kernels.rotor_wrench` takes it, evaluated every ``hold`` attitude ticks
    of ``tick_s`` seconds (the tick index rounded, as :meth:`AirDrag.update`)."""

    drag_map: np.ndarray
    hold: int
    tick_s: float


class AirDrag:
    """Rotor drag (``rotor_drag_ns2pm``, ``rolling_moment_ns2``: (n,) coefficients or None
    for none) and body drag (``linear_nspm``, ``quadratic_kgpm``: (n,), the latter 1/2 rho C_d A,
    or None) from the air velocity, with the wind of ``wind`` (None: still air), for a vehicle
    whose rotors sit at ``positions_m`` (body frame) with thrust = ``k_f`` w^2.

    ``update`` returns the wrench at the centre of mass, world frame, for the attitude tick:
    evaluated every ``hold`` attitude ticks (``aero.update_hz``) and held in between, since it
    changes with the slow velocity and rotor speeds (a test bounds the error against evaluating
    it every physics step); ``sample`` gives the loop the wind to log."""

    kind = "aero"  # a given model of this kind replaces it (forces.combined)
    SIGNALS = (WIND,)


    def __init__(self, n: int, positions_m: np.ndarray, k_f: float,
                 rotor_drag_ns2pm: np.ndarray | None = None,
                 rolling_moment_ns2: np.ndarray | None = None,
                 linear_nspm: np.ndarray | None = None, quadratic_kgpm: np.ndarray | None = None,
                 wind: WindField | None = None, tick_s: float = 0.002, hold: int = 1):
        self.wind = wind
        self._tick_s, self._hold = tick_s, hold
        self._held: Wrench | None = None
        self._rotor = rotor_drag_ns2pm is not None
        if self._rotor:
            drag = np.broadcast_to(np.asarray(rotor_drag_ns2pm, dtype=float), (n,))
            rolling = np.broadcast_to(np.asarray(
                0.0 if rolling_moment_ns2 is None else rolling_moment_ns2, dtype=float), (n,))
            # w_i = sqrt(T_i) / sqrt(k_f): the 1 / sqrt(k_f) goes into the map
            unit_drag = rotor_drag_map(positions_m, 1.0, 0.0)
            unit_roll = rotor_drag_map(positions_m, 0.0, 1.0)
            per_flight = (drag[:, None, None, None] * unit_drag
                          + rolling[:, None, None, None] * unit_roll) / np.sqrt(k_f)
            self._map = per_flight.reshape(n, 24, 6)
        self._linear = None if linear_nspm is None else np.broadcast_to(
            np.asarray(linear_nspm, dtype=float), (n,))[:, None]
        self._quadratic = None if quadratic_kgpm is None else np.broadcast_to(
            np.asarray(quadratic_kgpm, dtype=float), (n,))[:, None]
        self._wrench = self.rotor_wrench  # or its compiled twin, after compile()

    def compile(self) -> None:
        """Evaluate the rotor drag and the wind compiled from now on
        (:func:`quadmfc.flight.kernels.rotor_wrench`, :meth:`WindField.compile`: the same
        wrench and wind, bit for bit)."""
        if self.wind is not None:
            self.wind.compile()
        if not self._rotor:
            return
        from quadmfc.flight import kernels

        kernel, drag_map = kernels.rotor_wrench, np.ascontiguousarray(self._map)

        def wrench(act, quat, air, rates):
            out = np.empty((len(act), 2, 3))
            kernel(act, quat, air, rates, drag_map, QUAT_TO_R, out)
            return out

        self._wrench = wrench

    def callback_view(self) -> "DragView | None":
        """What the compiled control callback (:mod:`quadmfc.flight.callback`) needs to apply
        this drag inside MuJoCo's step, or None when it cannot: only rotor drag in still air
        (no wind, no body drag) is evaluated there."""
        if not self._rotor or self.wind is not None or self._linear is not None \
                or self._quadratic is not None:
            return None
        return DragView(np.ascontiguousarray(self._map), self._hold, self._tick_s)

    def air_velocity(self, t: float, vel: np.ndarray) -> np.ndarray:
        """Vehicle velocity minus wind (n, 3), m/s, world."""
        return vel if self.wind is None else vel - self.wind.velocity(t)

    def rotor_wrench(self, act: np.ndarray, quat: np.ndarray, air: np.ndarray,
                     rates: np.ndarray) -> np.ndarray:
        """(n, 2, 3): rotor drag force (N) and torque (N m) at the centre of mass, world frame,
        from the rotor thrusts ``act`` (n, 4) N, the attitude ``quat`` (n, 4) w x y z, the air
        velocity ``air`` (n, 3) m/s world and the body rates ``rates`` (n, 3) rad/s body."""
        n = len(act)
        speed = np.sqrt(act)  # sqrt(k_f) |w_i|
        rot = ((quat[:, :, None] * quat[:, None, :]).reshape(n, 16, 1) * _QUAT_TO_R).sum(1)
        rot = rot.reshape(n, 3, 3)
        air_body = (rot * air[:, :, None]).sum(1)  # R^T v
        y = np.concatenate([air_body, rates], axis=1)
        body = ((speed[:, :, None] * y[:, None, :]).reshape(n, 24, 1) * self._map).sum(1)
        return (rot[:, None] * body.reshape(n, 2, 1, 3)).sum(3)

    def update(self, t: float, plant) -> Wrench | None:
        if int(round(t / self._tick_s)) % self._hold:
            return self._held
        self._held = self._evaluate(t, plant)
        return self._held

    def _evaluate(self, t: float, plant) -> Wrench | None:
        qvel = plant.qvel
        air = self.air_velocity(t, qvel[:, 0:3])
        force = torque = None
        if self._rotor:
            w = self._wrench(plant.act, plant.qpos[:, 3:7], air, qvel[:, 3:6])
            force, torque = w[:, 0], w[:, 1]
        if self._linear is not None or self._quadratic is not None:
            body = self.body_force(air)
            force = body if force is None else force + body
        return None if force is None else Wrench(force, torque)

    def body_force(self, air: np.ndarray) -> np.ndarray:
        """-k v - 1/2 rho C_d A |v| v (n, 3), N, world."""
        out = np.zeros_like(air)
        if self._linear is not None:
            out -= self._linear * air
        if self._quadratic is not None:
            out -= self._quadratic * np.sqrt((air * air).sum(1))[:, None] * air
        return out

    def sample(self, t: float) -> dict[str, np.ndarray]:
        return {} if self.wind is None else self.wind.sample(t)


def from_scenario(flights: Sequence, vehicle=None) -> AirDrag | None:
    """The drag and wind field of ``flights`` (one scenario each: each flight's own
    coefficients and wind; ``rotor_drag`` and ``update_hz`` are the first's, shared by a
    batch); None when no drag is on and the air is still. A drag that some flights have and
    others not is built for all, with zero coefficients for the others. ``vehicle`` (a
    :class:`~quadmfc.flight.vehicle.Vehicle`; default: the flights' ``vehicle``) gives the
    rotors' positions and k_f."""
    from quadmfc.flight.vehicle import default

    s, n = flights[0], len(flights)
    a = s.aero
    wind = field_from_scenario(flights)

    def coefficient(get) -> np.ndarray | None:
        values = np.array([get(f.aero) for f in flights], dtype=float)
        return values if values.any() else None

    linear = coefficient(lambda x: x.body_drag_linear_nspm)
    quadratic = coefficient(lambda x: 0.5 * x.air_density_kgpm3 * x.body_drag_cd
                            * x.body_area_m2)
    if not (a.rotor_drag or linear is not None or quadratic is not None or wind is not None):
        return None
    v = vehicle if vehicle is not None else default(s.vehicle)
    return AirDrag(
        n, v.geometry.positions_m, v.k_f,
        rotor_drag_ns2pm=(np.array([f.aero.rotor_drag_ns2pm for f in flights])
                          if a.rotor_drag else None),
        rolling_moment_ns2=(np.array([f.aero.rolling_moment_ns2 for f in flights])
                            if a.rotor_drag else None),
        linear_nspm=linear, quadratic_kgpm=quadratic,
        wind=wind, tick_s=s.rates.attitude_dt, hold=s.rates.attitude_hz // a.rate_hz(s.rates),
    )


def _copy(f: dataclasses.Field) -> dataclasses.Field:
    return dataclasses.field(default=f.default, default_factory=f.default_factory,
                             metadata=f.metadata)


_AIR = ("steady_mps", "gust", "turbulence")  # the fields of Wind that move the air
DragParams = dataclasses.make_dataclass(
    "DragParams", [(f.name, f.type, _copy(f)) for f in dataclasses.fields(Aero)]
    + [(f.name, f.type, _copy(f)) for f in dataclasses.fields(Wind) if f.name in _AIR],
    frozen=True, namespace={"check_rates": Aero.check_rates, "rate_hz": Aero.rate_hz})
DragParams.__module__ = __name__
DragParams.__doc__ = ("The ``drag`` kind's parameters: the keys of ``[aero]`` and the air's "
                      "motion of ``[wind]`` (steady_mps, gust, turbulence; not its force).")


class Drag:
    """Kind ``drag``: rotor drag and body drag (:class:`AirDrag`) in a wind of its own
    (``Params``: :data:`DragParams`); logs ``wind``. Built per flight as the scenario's own
    ``[aero]`` and ``[wind]`` are (:func:`from_scenario`); its turbulence draws from each
    flight's seed on the Dryden stream, as ``[wind]``'s does."""

    Params = DragParams
    SIGNALS = AirDrag.SIGNALS

    def __init__(self, params, setup: WorldSetup):
        flights = [SimpleNamespace(
            aero=Aero(**{f.name: getattr(p, f.name) for f in dataclasses.fields(Aero)}),
            wind=Wind(**{k: getattr(p, k) for k in _AIR}), rates=setup.rates, seed=seed)
            for p, seed in zip(unstack(params, setup.n), setup.seeds, strict=True)]
        self._drag = from_scenario(flights, setup.vehicle)

    def compile(self) -> None:
        """Its drag and wind compiled from now on (:meth:`AirDrag.compile`)."""
        if self._drag is not None:
            self._drag.compile()

    def update(self, t: float, plant) -> Wrench | None:
        return None if self._drag is None else self._drag.update(t, plant)

    def sample(self, t: float) -> dict[str, np.ndarray]:
        return {} if self._drag is None else self._drag.sample(t)
