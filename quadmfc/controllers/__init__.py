"""Position controllers: one small protocol, a registry by name, one file per controller.

A position controller runs at the position-loop rate over a batch of ``n`` flights and turns a
measurement and a reference into a command for the attitude loop. Everything is an array with a
leading batch dimension; world frame ENU, SI units.

To add a baseline: write ``quadmfc/controllers/<name>.py`` with a frozen params dataclass (see
``quadmfc.schema.param``) and a class following :class:`PositionController`, then add it to
``REGISTRY`` below. Scenarios then accept ``[controller.<name>]`` and the CLI ``--ctrl <name>``;
the contract tests in ``tests/test_controller_contract.py`` cover it automatically.
"""

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np


@dataclass(frozen=True)
class Measurement:
    """What the position loop sees at time ``t`` (s): ``pos`` (n,3) m, ``vel`` (n,3) m/s in the
    world frame, ``euler`` (n,3) roll, pitch, yaw in rad, ``quat`` (n,4) the attitude as a MuJoCo
    quaternion (w x y z), ``specific_force`` (n,3) m/s^2 the accelerometer's reading in the
    body frame (acceleration minus gravity: (0, 0, 9.81) at rest)."""

    t: float
    pos: np.ndarray
    vel: np.ndarray
    euler: np.ndarray
    quat: np.ndarray
    specific_force: np.ndarray


@dataclass(frozen=True)
class Reference:
    """The desired position (m), velocity (m/s) and acceleration (m/s^2), each (3,) or (n,3),
    and yaw (rad)."""

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw: float


@dataclass(frozen=True)
class Command:
    """For the attitude loop: collective ``thrust`` (n,) N and ``attitude`` (n,3) desired
    roll, pitch, yaw in rad; ``u`` (n,3) is the position-loop input as applied after limits
    (x, y: horizontal acceleration command in m/s^2; z: the controller's own z input)."""

    thrust: np.ndarray
    attitude: np.ndarray
    u: np.ndarray


@dataclass(frozen=True)
class Setup:
    """What every controller is built with: batch size, position-loop period ``dt`` (s), the
    mass it believes in (kg), the tilt limit (rad) and the total thrust limit (N)."""

    n: int
    dt: float
    nominal_mass_kg: float
    tilt_max_rad: float
    thrust_max_n: float


class PositionController(Protocol):
    """The protocol. ``f_hat`` and ``f_input`` are (n,3) arrays for controllers built on the
    ultra-local model x'' = F + lambda u (``f_input`` = lambda u_{k-1}, the term the estimate of
    this tick used), else None: the simulation logs e_est = (x''_true - f_input) - f_hat."""

    f_hat: np.ndarray | None
    f_input: np.ndarray | None

    def __init__(self, params: Any, setup: Setup) -> None: ...

    def reset(self, pos: np.ndarray, vel: np.ndarray, thrust: np.ndarray) -> None:
        """Start from position and velocity (n,3) with ``thrust`` (n,) N already applied."""

    def update(self, meas: Measurement, ref: Reference) -> Command: ...


def _registry() -> Mapping[str, tuple[type, type]]:
    from quadmfc.controllers.ipd import IPD, IPDParams
    from quadmfc.controllers.pd import PD, PDParams

    return MappingProxyType({"pd": (PD, PDParams), "ipd": (IPD, IPDParams)})


REGISTRY: Mapping[str, tuple[type, type]] = _registry()
"""name -> (controller class, params dataclass)."""


def make(name: str, params: Any, setup: Setup) -> PositionController:
    return REGISTRY[name][0](params, setup)
