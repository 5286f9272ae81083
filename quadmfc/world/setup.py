"""What force models and sensor effects are built with, and how a scenario's entries are built.

A force model (:mod:`quadmfc.world.forces`) or a sensor effect (:mod:`quadmfc.world.sensors`)
class is made as ``cls(params, setup)``: ``params`` its ``Params`` dataclass as the scenario's
``[[forces]]`` or ``[[sensors.effects]]`` entry gives it, stacked over the batch (a numeric field
that differs between flights is an (n,) or (n, 3) array, as a controller's; today such
entries are the same for every flight of a batch), and ``setup`` a :class:`WorldSetup`.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from quadmfc.controllers import error_summary
from quadmfc.flight.signals import Signal
from quadmfc.flight.stacking import stack_params
from quadmfc.plugins import CONTAINED, Group
from quadmfc.schema import ConfigError, Variant


@dataclass(frozen=True)
class WorldSetup:
    """A batch's facts for its force models and sensor effects.

    ``n`` flights, ``seeds`` one per flight (a random model draws each flight's numbers from
    its own seed, on a stream of its own: ``numpy.random.SeedSequence(seed, spawn_key=(...))``,
    so that a flight's numbers never depend on its batch); ``rates`` the scenario's
    :class:`~quadmfc.scenario.Rates` (``physics_dt``, ``attitude_dt``, ``position_dt`` s,
    ``substeps``...); ``duration_s`` the flight time, s, and ``n_ticks`` its position ticks;
    ``vehicle`` the airframe (:class:`~quadmfc.flight.vehicle.Vehicle`: mass kg, rotor
    geometry in body axes m, ``k_f``); ``stream`` the entry's place in its array plus one (0 for
    the scenario's own tables), for a model that keys its random streams by it.
    """

    n: int
    seeds: tuple[int, ...]
    rates: Any
    duration_s: float
    n_ticks: int
    vehicle: Any
    stream: int = 0


def entries(group: Group, flights: Sequence[Any], get: Callable[[Any], Sequence[Variant]],
            setup: WorldSetup, key: str) -> list[Any]:
    """The objects of each entry ``get(flight)`` lists (``[[forces]]``), built as
    ``cls(params stacked over flights, setup)``; a kind that is not built in and fails to
    build is a ConfigError naming ``key[i]``."""
    out = []
    for i, entry in enumerate(get(flights[0])):
        cls = group.resolve(entry.kind)
        params = stack_params([get(f)[i].params for f in flights])
        try:
            out.append(cls(params, replace(setup, stream=i + 1)))
        except CONTAINED as err:
            if entry.kind in group.builtin():
                raise
            raise ConfigError(f"scenario {flights[0].name!r}", f"{key}[{i}]",
                              f"{getattr(cls, '__name__', cls)}(params, setup) failed: "
                              f"{error_summary(err)}") from None
    return out


def signals(cls: type) -> tuple:
    """The :class:`~quadmfc.flight.signals.Signal` s a force model or sensor effect class
    declares it logs (``SIGNALS``, default none)."""
    return tuple(getattr(cls, "SIGNALS", ()))


def declared(cls: type) -> str | None:
    """None, or what is wrong with a force model's or sensor effect's declarations: its
    ``SIGNALS`` not a tuple of per-flight float :class:`~quadmfc.flight.signals.Signal` s, or
    declared without a ``sample(t)`` to give them."""
    sigs = getattr(cls, "SIGNALS", ())
    if not isinstance(sigs, tuple) or not all(isinstance(x, Signal) for x in sigs):
        return "declares SIGNALS that are not a tuple of quadmfc.flight.signals.Signal"
    for sig in sigs:
        if sig.shared or sig.derive is not None:
            return f"declares SIGNALS {sig.name!r} shared or derived (expected per flight)"
    if sigs and not callable(getattr(cls, "sample", None)):
        return "declares SIGNALS but has no sample(t) to give them"
    return None
