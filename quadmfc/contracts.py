"""The data contracts between the stages of the loop: what a position controller reads and
returns, what it is built with, and the protocols of the position and attitude levels.

They are plain data (frozen dataclasses of arrays with a leading batch dimension ``n``) and
protocols, importing nothing else of quadmfc, so that the sensors, the controllers, the loop
and users' code can all depend on them without depending on each other. World frame ENU, body
z up, SI units, angles in rad, quaternions w x y z (MuJoCo's order). The protocol of a
position controller in words is in :mod:`quadmfc.controllers`, which re-exports these names.
"""

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar, Protocol

import numpy as np

NO_DIAGNOSTICS: Mapping[str, np.ndarray] = MappingProxyType({})
"""The diagnostics of a command that reports none (read-only, shared)."""


@dataclass(frozen=True)
class Measurement:
    """What the position loop sees at time ``t`` (s): ``pos`` (n,3) m, ``vel`` (n,3) m/s in the
    world frame, ``euler`` (n,3) roll, pitch, yaw in rad, ``quat`` (n,4) the attitude as a MuJoCo
    quaternion (w x y z), ``omega`` (n,3) body rates in rad/s (body frame), ``specific_force``
    (n,3) m/s^2 the accelerometer's reading in the body frame (acceleration minus gravity:
    (0, 0, 9.81) at rest)."""

    t: float
    pos: np.ndarray
    vel: np.ndarray
    euler: np.ndarray
    quat: np.ndarray
    omega: np.ndarray
    specific_force: np.ndarray


@dataclass(frozen=True)
class Reference:
    """The desired position (m), velocity (m/s) and acceleration (m/s^2), each (3,) or (n,3),
    world ENU, and yaw (rad); ``jerk`` (m/s^3) and ``snap`` (m/s^4) alike, or None where the
    reference does not know them (a Python function that gives only the first three). No
    built-in controller reads jerk or snap yet."""

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw: float
    jerk: np.ndarray | None = None
    snap: np.ndarray | None = None


@dataclass(frozen=True)
class Command:
    """For the attitude loop: collective ``thrust`` (n,) N and ``attitude`` (n,3) desired
    roll, pitch, yaw in rad (ZYX). ``acceleration`` (n,3) m/s^2, world, is the command as
    applied after the limits, in one unit for every controller: x, y the horizontal acceleration
    the desired tilt stands for; z the vertical acceleration the thrust gives a vehicle of the
    nominal mass at the measured tilt, minus g. ``diagnostics`` holds the arrays the controller
    declares in ``DIAGNOSTICS``."""

    thrust: np.ndarray
    attitude: np.ndarray
    acceleration: np.ndarray
    diagnostics: Mapping[str, np.ndarray] = field(default_factory=lambda: NO_DIAGNOSTICS)


@dataclass(frozen=True)
class Setup:
    """What every controller is built with: batch size ``n``, position-loop period ``dt`` (also
    :attr:`position_dt`) and attitude-loop period ``attitude_dt`` (s), the mass (kg) and
    diagonal inertia (kg m^2) it may believe in, the tilt limit (rad) and the total thrust
    limit (N). ``nominal_mass_kg`` and ``tilt_max_rad`` are a number, or an (n,) array when the
    flights of a batch differ (a sweep): compute with them elementwise."""

    n: int
    dt: float
    attitude_dt: float
    nominal_mass_kg: float | np.ndarray
    inertia_kgm2: tuple[float, float, float]
    tilt_max_rad: float | np.ndarray
    thrust_max_n: float

    @property
    def position_dt(self) -> float:
        """The position-loop period, s: the period of ``update`` (the field ``dt``, named for
        what it is; ``attitude_dt`` is the attitude loop's)."""
        return self.dt


class AttitudeLoop(Protocol):
    """The attitude level: ``set_target(cmd)`` at the position-loop rate, ``update(quat (n,4)
    w x y z, rates (n,3) body rad/s) -> body torques (n,3) N m`` at the attitude rate."""

    def set_target(self, cmd: Command) -> None: ...

    def update(self, quat: np.ndarray, rates: np.ndarray) -> np.ndarray: ...


class PositionController(Protocol):
    """See the module's doc for the protocol in words."""

    Params: ClassVar[type]

    def __init__(self, params: Any, setup: Setup) -> None: ...

    def reset(self, pos: np.ndarray, vel: np.ndarray, thrust: np.ndarray) -> None:
        """Start from position and velocity (n,3) with ``thrust`` (n,) N already applied."""

    def update(self, meas: Measurement, ref: Reference) -> Command: ...
