"""Sensors: what the controllers measure, made from the true state by effects.

The loop builds the truth at each position tick as a
:class:`~quadmfc.contracts.Measurement` and passes it through the position-rate effects in
turn; what comes out is what the position controller sees, and the log keeps it beside the truth
(``meas_pos``, ``meas_vel``...). The attitude loop reads its own measurements, the attitude
quaternion and the body rates, at the attitude rate, through the attitude-rate effects. At a
position tick the position loop gets the same attitude sample as the attitude loop's first tick
of the period, and the position-rate effects then see it in ``meas.quat``, ``meas.euler`` and
``meas.omega``. With no attitude-rate effect the loop reads the plant's state directly and pays
nothing.

A sensor effect is a class (:class:`SensorEffect`) found by its kind like a controller
(:mod:`quadmfc.plugins`): a built-in name (:data:`BUILTIN`), an entry point in the group
``quadmfc.sensors``, an import path ``package.module:Class`` or a file ``path/file.py:Class``,
named in a scenario's ``[[sensors.effects]]`` entry (``kind = "..."`` and its params). The
class has

- ``RATE``: :data:`POSITION` (``apply(k, meas) -> Measurement`` at position tick ``k``, the
  measurement changed with ``dataclasses.replace``: never write into the one given) or
  :data:`ATTITUDE` (``apply(i, quat, rates) -> (quat, rates)`` at attitude tick ``i``, quat
  (n,4) w x y z body to world, rates (n,3) rad/s body; new arrays, the given ones untouched);
- ``Params``, a frozen dataclass of :func:`quadmfc.schema.param` fields, validated like a
  controller's;
- ``SIGNALS``, the :class:`~quadmfc.flight.signals.Signal` s it logs (default none); a class
  that declares any has ``sample(t) -> {name: (n, ...) array}``, asked at each position tick t
  (s) once the tick's measurement is made;
- ``__init__(params, setup)``: its params stacked over the batch and a
  :class:`~quadmfc.world.setup.WorldSetup` (n, seeds, rates, duration, vehicle, stream).

The built-ins are the channels of the ``[sensors]`` sub-tables (noise, bias, random walk,
delay, dropout; :mod:`quadmfc.world.sensors.channels`), kinds ``position_channels`` and
``attitude_channels``. A scenario's ``[sensors]`` and ``[noise]`` tables build them as before
(:data:`BUILDERS`), then each ``[[sensors.effects]]`` entry adds one, in order (:func:`build`).
:func:`quadmfc.testing.check_sensor_effect` checks a class against this contract. A library
caller passes more objects to ``quadmfc.fly(..., sensor_effects=[...])`` (position rate) and
``sim.fly(..., attitude_effects=[...])`` (attitude rate).
"""

from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any, ClassVar, Protocol

import numpy as np

from quadmfc.contracts import Measurement
from quadmfc.plugins import Group
from quadmfc.world.setup import WorldSetup, declared, entries

POSITION, ATTITUDE = "position", "attitude"  # a sensor effect's RATE


class SensorEffect(Protocol):
    """A position-rate effect (``RATE = POSITION``; see the module's docstring)."""

    RATE: ClassVar[str]
    Params: ClassVar[type]
    SIGNALS: ClassVar[tuple]

    def __init__(self, params: Any, setup: WorldSetup) -> None: ...

    def apply(self, k: int, meas: Measurement) -> Measurement: ...


class AttitudeEffect(Protocol):
    """An attitude-rate effect (``RATE = ATTITUDE``; see the module's docstring)."""

    RATE: ClassVar[str]
    Params: ClassVar[type]
    SIGNALS: ClassVar[tuple]

    def __init__(self, params: Any, setup: WorldSetup) -> None: ...

    def apply(self, i: int, quat: np.ndarray, rates: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]: ...


def _builtin() -> Mapping[str, str]:
    return MappingProxyType({
        "position_channels": "quadmfc.world.sensors.channels:PositionSensors",
        "attitude_channels": "quadmfc.world.sensors.channels:AttitudeSensors",
    })


BUILTIN: Mapping[str, str] = _builtin()
"""Built-in sensor effect kind -> its import path."""

def _declared(cls: type) -> str | None:
    if getattr(cls, "RATE", None) not in (POSITION, ATTITUDE):
        return f"has RATE = {getattr(cls, 'RATE', None)!r} (expected {POSITION!r} or {ATTITUDE!r})"
    return declared(cls)


GROUP = Group("sensor effect", "sensor effect", "quadmfc.sensors", lambda: BUILTIN,
              ("Params", "RATE", "apply"), "quadmfc.world.sensors", _declared)
"""How a sensor effect kind is found (:mod:`quadmfc.plugins`)."""


def _builders() -> tuple[Callable[..., SensorEffect | None], ...]:
    from quadmfc.world.sensors import channels

    return (channels.from_scenario,)


def _attitude_builders() -> tuple[Callable[..., AttitudeEffect | None], ...]:
    from quadmfc.world.sensors import channels

    return (channels.attitude_from_scenario,)


BUILDERS = _builders()
"""Each ``builder(flights, n_ticks) -> SensorEffect | None``: the position-rate effect of the
scenarios' own tables, ``flights`` one scenario per flight (its seed and per-flight keys its
own; n_ticks: position ticks)."""
ATTITUDE_BUILDERS = _attitude_builders()
"""Each ``builder(flights, n_ticks) -> AttitudeEffect | None``: the attitude-rate effect of the
scenarios' own tables (n_ticks: position ticks)."""


def from_scenario(flights: Sequence[Any], n_ticks: int) -> list[SensorEffect]:
    """The position-rate effects of the scenarios' own tables, ``flights`` one per flight, over
    ``n_ticks`` position ticks."""
    return [e for b in BUILDERS if (e := b(flights, n_ticks)) is not None]


def attitude_from_scenario(flights: Sequence[Any], n_ticks: int) -> list[AttitudeEffect]:
    """The attitude-rate effects of the scenarios' own tables (n_ticks: position ticks)."""
    return [e for b in ATTITUDE_BUILDERS if (e := b(flights, n_ticks)) is not None]


def build(flights: Sequence[Any], setup: WorldSetup,
          compiled: bool = False) -> tuple[list, list]:
    """The (position-rate, attitude-rate) effects of a batch of ``flights`` (scenarios): those
    of the scenarios' own tables, then each ``[[sensors.effects]]`` entry's, in order; with
    ``compiled`` (the numba engines), the built-in effects' compiled twins switched on (their
    ``compile()``: the same measurements, bit for bit; a plug-in's effect is left as it is)."""
    position = from_scenario(flights, setup.n_ticks)
    attitude = attitude_from_scenario(flights, setup.n_ticks)
    for effect in entries(GROUP, flights, lambda f: f.sensors.effects, setup,
                          "sensors.effects"):
        (attitude if type(effect).RATE == ATTITUDE else position).append(effect)
    for effect in (*position, *attitude) if compiled else ():
        if type(effect).__module__.startswith("quadmfc.") and hasattr(effect, "compile"):
            effect.compile()
    return position, attitude
