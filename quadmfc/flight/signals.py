"""What a flight log holds, declared once: name, components, unit, per flight or shared, doc.

Everything downstream is made from these declarations: the loop's preallocated buffers and their
NaN fill after a flight ends early (:mod:`quadmfc.flight.loop`),
:class:`~quadmfc.flight.flightlog.FlightLog`'s attributes, the Parquet/CSV columns and their unit
metadata (:mod:`quadmfc.outputs.export`), the recording's series and default layout
(:mod:`quadmfc.outputs.recording`) and the figures' series (:mod:`quadmfc.outputs.plots`). Adding a
logged signal is one line in :data:`LOGGED` and one assignment in the loop; a controller adds its
own diagnostics by declaring them in its ``DIAGNOSTICS``, a force model or sensor effect its
signals in its ``SIGNALS`` (:mod:`quadmfc.world.forces`, :mod:`quadmfc.world.sensors`).

Sample k of a signal is taken at t[k], just before the position controller's update of that
tick; the command of sample k is what that update returned. World ENU, SI units, angles in rad,
quaternions w x y z (MuJoCo's order).
"""

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

XYZ = ("x", "y", "z")
# Unit -> the suffix its columns carry, as scenario keys carry theirs (``_m``, ``_mps``...).
UNIT_SUFFIX = {"s": "s", "m": "m", "m/s": "mps", "m/s^2": "mps2", "rad": "rad",
               "rad/s": "radps", "N": "n", "N m": "nm", "": ""}


@dataclass(frozen=True)
class Signal:
    """One logged quantity.

    ``components`` name the last axis (``()``: one number per sample); ``shared`` signals are
    (K, ...) for every flight of a log (time, reference), the others (n, K, ...). ``kind`` is
    ``"float"`` (NaN after an early end) or ``"bool"`` (False). ``view`` is the tab of the
    recording it is drawn in (None: logged and exported, not drawn); ``reference`` names a shared
    signal drawn under it for comparison; ``beside`` names another signal in whose plots it is
    drawn, thinner, when the two differ (a measurement beside its truth). ``derive(log)`` makes
    a derived signal from others (never stored), available when every signal in ``requires``
    is.
    """

    name: str
    unit: str
    doc: str
    components: tuple[str, ...] = ()
    shared: bool = False
    kind: str = "float"
    view: str | None = None
    reference: str | None = None
    beside: str | None = None
    derive: Callable[[Any], np.ndarray] | None = None
    requires: tuple[str, ...] = ()
    fill: float = math.nan  # the value of a sample nothing wrote (a float signal)

    @property
    def shape(self) -> tuple[int, ...]:
        return (len(self.components),) if self.components else ()

    @property
    def columns(self) -> tuple[str, ...]:
        """Table column names: ``<name>[_<component>][_<unit suffix>]``."""
        suffix = UNIT_SUFFIX[self.unit]
        parts = self.components or ("",)
        return tuple("_".join(p for p in (self.name, c, suffix) if p) for c in parts)

    def component(self, label: str) -> int:
        return self.components.index(label)


def _error(log: Any) -> np.ndarray:
    return log.pos - log.ref_pos


def _rotor_speed(log: Any) -> np.ndarray:
    return log.vehicle.rotor_speed(log.rotor_thrust)


def _e_est(log: Any) -> np.ndarray:
    # paper Fig. 11: F - F_hat, with F = x''_true - lambda u_{k-1} from the simulator
    return log.acc - log.f_input - log.f_hat


ROTORS = ("0", "1", "2", "3")
EULER = ("roll", "pitch", "yaw")
TRACKING, COMMANDS, ESTIMATOR = "Position & error", "Commands", "Estimator"

LOGGED: tuple[Signal, ...] = (
    Signal("t", "s", "time of the sample (position-loop tick)", shared=True),
    Signal("ref_pos", "m", "reference position", XYZ, shared=True),
    Signal("ref_vel", "m/s", "reference velocity", XYZ, shared=True),
    Signal("ref_acc", "m/s^2", "reference acceleration", XYZ, shared=True),
    Signal("pos", "m", "true position, world ENU", XYZ, view=TRACKING, reference="ref_pos"),
    Signal("vel", "m/s", "true velocity, world ENU", XYZ),
    Signal("quat", "", "true attitude quaternion w x y z, body to world", ("w", *XYZ)),
    Signal("euler", "rad", "true attitude, ZYX Euler angles", EULER),
    Signal("omega", "rad/s", "true body angular velocity, body frame", ("p", "q", "r")),
    Signal("acc", "m/s^2", "true acceleration (the simulator's), world ENU", XYZ),
    Signal("specific_force", "m/s^2", "true accelerometer reading (acceleration minus gravity), "
           "body frame", XYZ),
    Signal("meas_pos", "m", "position as the position controller measured it", XYZ,
           view=TRACKING, beside="pos"),
    Signal("meas_vel", "m/s", "velocity as the position controller measured it", XYZ),
    Signal("meas_quat", "", "attitude as the controllers measured it at t (the attitude loop's "
           "sample of t)", ("w", *XYZ)),
    Signal("meas_euler", "rad", "meas_quat as ZYX Euler angles", EULER),
    Signal("meas_omega", "rad/s", "body rates as the controllers measured them at t, body frame",
           ("p", "q", "r")),
    Signal("meas_specific_force", "m/s^2", "accelerometer reading as the position controller "
           "measured it, body frame", XYZ),
    Signal("thrust_cmd", "N", "collective thrust asked by the position loop", view=COMMANDS),
    Signal("attitude_cmd", "rad", "desired attitude asked by the position loop", EULER,
           view=COMMANDS),
    Signal("accel_cmd", "m/s^2", "position-loop output as applied: the commanded acceleration, "
           "world (z: what the thrust gives the nominal mass at the measured tilt, minus g)",
           XYZ, view=COMMANDS),
    Signal("rotor_thrust", "N", "thrust of each rotor: its lagged command times its gain "
           "(actuators.k_f_scale, motor faults)", ROTORS),
    Signal("ext_force", "N", "mean external force (all force models) over the period after t, "
           "world ENU", XYZ),
    Signal("saturated", "", "a rotor hit a limit during the period after t", kind="bool"),
)
"""The loop's own signals; the force models and sensor effects declare theirs on their classes
(``SIGNALS``, e.g. the drag's ``wind``: :func:`quadmfc.world.signals`), a controller its
``DIAGNOSTICS``."""

DERIVED: tuple[Signal, ...] = (
    Signal("error", "m", "tracking error e = x - x_d", XYZ, view=TRACKING, derive=_error,
           requires=("pos", "ref_pos")),
    Signal("rotor_speed", "rad/s", "speed of each rotor, from thrust = k_f w^2 with the nominal "
           "k_f (with a fault: the speed a sound rotor would need for that thrust)", ROTORS,
           view=COMMANDS, derive=_rotor_speed, requires=("rotor_thrust",)),
    Signal("e_est", "m/s^2", "estimation error e_est = F - F_hat, F from the true acceleration "
           "(paper Fig. 11)", XYZ, view=ESTIMATOR, derive=_e_est,
           requires=("acc", "f_hat", "f_input")),
)
