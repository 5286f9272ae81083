"""Sensors: what the position controller measures, made from the true state by effects.

The loop builds the truth at each position tick as a
:class:`~quadmfc.contracts.Measurement` and passes it through the effects in turn; each
effect is an object with one method, ``apply(k, meas) -> Measurement`` (``k`` the position tick),
that returns the measurement it changed (with ``dataclasses.replace``). What comes out is what
the controller sees, and the log keeps it beside the truth (``meas_pos``, ``meas_vel``).

The scenario's own effects are built by :func:`from_scenario` from :data:`BUILDERS`; a new
effect is a new file here plus one entry there. A library caller passes more to
``quadmfc.fly(..., sensor_effects=[...])``.

The attitude loop reads its own measurements, the attitude quaternion and the body rates, at
the attitude rate: an attitude-rate effect has one method, ``apply(i, quat, rates) -> (quat,
rates)`` (``i`` the attitude tick, quat (n,4) w x y z, rates (n,3) rad/s body), built from
:data:`ATTITUDE_BUILDERS` (``sim.fly(..., attitude_effects=[...])`` adds more). At a position
tick the position loop gets the same attitude sample as the attitude loop's first tick of the
period, and the position-rate effects then see it in ``meas.quat``, ``meas.euler`` and
``meas.omega``. With no attitude-rate effect the loop reads the plant's state directly and pays
nothing. The ``[sensors]`` table's effects are in :mod:`quadmfc.world.sensors.channels`.
"""

from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from quadmfc.contracts import Measurement


class SensorEffect(Protocol):
    def apply(self, k: int, meas: Measurement) -> Measurement: ...


class AttitudeEffect(Protocol):
    def apply(self, i: int, quat: np.ndarray, rates: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]: ...


def _builders() -> tuple[Callable[..., SensorEffect | None], ...]:
    from quadmfc.world.sensors import channels, noise

    return (noise.from_scenario, channels.from_scenario)


def _attitude_builders() -> tuple[Callable[..., AttitudeEffect | None], ...]:
    from quadmfc.world.sensors import channels

    return (channels.attitude_from_scenario,)


BUILDERS = _builders()
"""Each ``builder(flights, n_ticks) -> SensorEffect | None``, ``flights`` one scenario per
flight (its seed and per-flight keys its own)."""
ATTITUDE_BUILDERS = _attitude_builders()
"""Each ``builder(flights, n_ticks) -> AttitudeEffect | None`` (n_ticks: position ticks)."""


def from_scenario(flights: Sequence[Any], n_ticks: int) -> list[SensorEffect]:
    """The effects the scenarios ``flights`` (one per flight) ask for, over ``n_ticks``
    position ticks."""
    return [e for b in BUILDERS if (e := b(flights, n_ticks)) is not None]


def attitude_from_scenario(flights: Sequence[Any], n_ticks: int) -> list[AttitudeEffect]:
    """The attitude-rate effects the scenarios ``flights`` ask for (n_ticks: position ticks)."""
    return [e for b in ATTITUDE_BUILDERS if (e := b(flights, n_ticks)) is not None]
