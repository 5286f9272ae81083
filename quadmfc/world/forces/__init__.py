"""Force models: what pushes the vehicle besides its rotors and gravity.

A force model is a class (:class:`ForceModel`) found by its kind like a controller
(:mod:`quadmfc.plugins`): a built-in name (:data:`BUILTIN`), an entry point in the group
``quadmfc.forces``, an import path ``package.module:Class`` or a file ``path/file.py:Class``,
named in a scenario's ``[[forces]]`` entry (``kind = "..."`` and its params). The class has

- ``Params``, a frozen dataclass of :func:`quadmfc.schema.param` fields: the entry's keys are
  validated against it (types, finite numbers, each field's check), as a controller's are;
- ``SIGNALS``, the :class:`~quadmfc.flight.signals.Signal` s it logs (default none): logged,
  exported and recorded like a controller's ``DIAGNOSTICS``; a class that declares any has
  ``sample(t) -> {name: (n, ...) array}``, asked at each position tick t (s) before the tick's
  attitude ticks;
- ``__init__(params, setup)``: its params stacked over the batch and a
  :class:`~quadmfc.world.setup.WorldSetup` (n, seeds, rates, duration, vehicle);
- ``update(t, plant) -> Wrench | Schedule | None``, called once per attitude tick with the time
  (s) at the start of the tick and the plant (its live state, read only: ``qpos`` (n,7),
  ``qvel`` (n,6), ``act`` (n,4) rotor thrusts in N, and ``vehicle``). It returns the wrench on
  each flight's centre of mass, world frame, held for the tick's physics steps; or a
  :data:`Schedule` of runs (physics steps, wrench) covering the tick, for a change inside it;
  or None for nothing this tick.

The built-ins are registered the same way: ``drag`` (RotorS rotor drag and body drag in the
wind: :class:`~quadmfc.world.forces.aero.Drag`), ``wind_force`` (RotorS's wind force) and
``pulse`` (a force over an interval). A scenario's own tables (``[aero]``, ``[wind]``,
``[[disturbance]]``) build those models per flight (:data:`BUILDERS`), then each ``[[forces]]``
entry adds one (:func:`build`). :func:`quadmfc.testing.check_force_model` checks a class
against this contract. A library caller passes more objects with ``update`` (and
``SIGNALS``/``sample``) to ``quadmfc.fly(..., force_models=[...])``: a model of the same
:func:`kind` as one of the scenario's (its ``kind`` attribute, else its class; the drag and
wind, :class:`~quadmfc.world.forces.aero.AirDrag`, is ``"aero"``) replaces it, unless
``replace_forces=False`` adds it (:func:`combined`).
"""

import contextlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, Protocol

import numpy as np

from quadmfc.controllers import error_summary
from quadmfc.plugins import CONTAINED, Group
from quadmfc.schema import ConfigError
from quadmfc.world.setup import WorldSetup, declared, entries


@dataclass(frozen=True)
class Wrench:
    """``force`` (n,3) N and ``torque`` (n,3) N m or None, world frame, at the centre of mass."""

    force: np.ndarray
    torque: np.ndarray | None = None


Schedule = list[tuple[int, Wrench | None]]  # (physics steps, wrench), covering one tick


class ForceModel(Protocol):
    """The protocol of a force model (see the module's docstring)."""

    Params: ClassVar[type]
    SIGNALS: ClassVar[tuple]

    def __init__(self, params: Any, setup: WorldSetup) -> None: ...

    def update(self, t: float, plant: Any) -> Wrench | Schedule | None: ...

    def sample(self, t: float) -> dict[str, np.ndarray]: ...


def _builtin() -> Mapping[str, str]:
    return MappingProxyType({
        "drag": "quadmfc.world.forces.aero:Drag",
        "wind_force": "quadmfc.world.forces.wind:WindForceModel",
        "pulse": "quadmfc.world.forces.pulses:Pulse",
    })


BUILTIN: Mapping[str, str] = _builtin()
"""Built-in force kind -> its import path."""

GROUP = Group("force model", "force model", "quadmfc.forces", lambda: BUILTIN,
              ("Params", "update"), "quadmfc.world.forces", declared)
"""How a force kind is found (:mod:`quadmfc.plugins`)."""


def _add(a: Wrench | None, b: Wrench | None) -> Wrench | None:
    if a is None or b is None:
        return a if b is None else b
    if a.torque is None and b.torque is None:
        torque = None
    else:
        torque = (0.0 if a.torque is None else a.torque) + (0.0 if b.torque is None else b.torque)
    return Wrench(a.force + b.force, torque)


def merge(parts: Sequence[Wrench | Schedule | None], substeps: int) -> Schedule | None:
    """The sum of the models' outputs for one tick as runs (steps, wrench); None if nothing
    acts."""
    schedules = [p if isinstance(p, list) else [(substeps, p)] for p in parts if p is not None]
    if not schedules:
        return None
    if len(schedules) == 1:
        return schedules[0]
    cuts = sorted({c for sch in schedules for c in np.cumsum([s for s, _ in sch])[:-1]}
                  | {substeps})
    out: Schedule = []
    start = 0
    for cut in cuts:
        total = None
        for sch in schedules:
            at = 0
            for steps, w in sch:
                if at <= start < at + steps:
                    total = _add(total, w)
                    break
                at += steps
        out.append((int(cut - start), total))
        start = cut
    return out


def _builders() -> tuple[Callable[..., ForceModel | None], ...]:
    from quadmfc.world.forces import aero, ground, pulses, wind

    return (pulses.from_scenario, aero.from_scenario, wind.force_from_scenario,
            ground.from_scenario)


BUILDERS = _builders()
"""Each ``builder(flights) -> ForceModel | None`` adds a model when the scenarios ask, for
``len(flights)`` flights, one scenario each (their per-flight keys their own, see
:mod:`quadmfc.flight.population`; the seeds of random models are the flights')."""


def build(flights: Sequence[Any], setup: WorldSetup) -> list[ForceModel]:
    """The force models of a batch of ``flights`` (scenarios): those of the scenario's own
    tables (:func:`from_scenario`), then one per ``[[forces]]`` entry, a plug-in's
    ``update`` and ``sample`` guarded (:func:`guarded`)."""
    own = entries(GROUP, flights, lambda f: f.forces, setup, "forces")
    where = f"scenario {flights[0].name!r}"
    for i, (entry, model) in enumerate(zip(flights[0].forces, own, strict=True)):
        if entry.kind not in GROUP.builtin():
            guarded(model, where, f"forces[{i}]")
    return [*from_scenario(flights), *own]


def guarded(model: Any, source: str, key: str) -> Any:
    """``model`` with its ``update`` and ``sample`` raising a :class:`ConfigError` naming
    ``key`` of ``source`` (and the time) when they raise: a plug-in force model that fails
    mid-flight is a broken input, not anyone's flight to keep. Not a controller's error: the
    world is every controller's alike, and its failure must not count against one. Set on the
    instance, so its class (its ``SIGNALS``, its :func:`kind`) is unchanged; a model whose
    attributes cannot be set (``__slots__``) keeps its own methods."""
    for name in ("update", "sample"):
        method = getattr(model, name, None)
        if callable(method):
            with contextlib.suppress(AttributeError, TypeError):
                object.__setattr__(model, name, _guard(method, type(model).__name__, name,
                                                       source, key))
    return model


def _guard(method: Callable, owner: str, name: str, source: str, key: str) -> Callable:
    def call(t: float, *args: Any) -> Any:
        try:
            return method(t, *args)
        except CONTAINED as err:
            raise ConfigError(source, key, f"{owner}.{name} failed at t = {t:.3f} s: "
                              f"{error_summary(err)} (the flights stopped there; nothing "
                              "of them kept)") from None

    return call


def from_scenario(flights: Sequence[Any]) -> list[ForceModel]:
    """The force models the scenarios ``flights`` (one per flight) ask for with their own
    tables."""
    return [m for b in BUILDERS if (m := b(flights)) is not None]


def kind(model: Any) -> Any:
    """What a force model is a model of: its ``kind`` attribute, else its class. A model given
    from Python replaces the scenario's model of the same kind (see
    :func:`quadmfc.flight.sim.fly_flights`)."""
    return getattr(model, "kind", None) or type(model)


def combined(own: Sequence[ForceModel], given: Sequence[ForceModel],
             replace: bool = True) -> list[ForceModel]:
    """The scenario's models ``own`` and the caller's ``given``: with ``replace``, a given
    model takes the place of the scenario's of the same :func:`kind` (the others are kept);
    else every given model is added."""
    if not replace:
        return [*own, *given]
    kinds = {kind(m) for m in given}
    return [*(m for m in own if kind(m) not in kinds), *given]
