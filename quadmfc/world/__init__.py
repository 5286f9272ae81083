"""The world the vehicle flies in, beside its own physics: what pushes it, what it measures,
and what its rotors actually do.

- :mod:`~quadmfc.world.forces`: force models (RotorS rotor drag, steady wind, gusts, Dryden
  turbulence, impulses and held forces);
- :mod:`~quadmfc.world.sensors`: sensor effects (noise, bias, delay, dropout; position- and
  attitude-rate channels);
- :mod:`~quadmfc.world.actuators`: the rotors' first-order lag and faults.

Force models and sensor effects are found by kind (:mod:`quadmfc.plugins`) and built with a
:class:`~quadmfc.world.setup.WorldSetup`; what they log is declared on their classes
(``SIGNALS``) and collected by :func:`signals`.
"""

from collections.abc import Sequence
from typing import Any


def signals(s: Any, extra: Sequence[object] = ()) -> tuple:
    """The :class:`~quadmfc.flight.signals.Signal` s the world of scenario ``s`` logs: those
    its built-in force models and sensor effects declare (always logged, so that every log
    has them), then those of its ``[[forces]]`` and ``[[sensors.effects]]`` kinds, then those
    of the classes of the ``extra`` objects (a library caller's models and effects); each once.
    Resolving a kind imports it: call for a scenario about to fly."""
    from quadmfc.world import forces, sensors
    from quadmfc.world.setup import signals as declared

    classes = [forces.GROUP.resolve(e.kind) for e in s.forces]
    classes += [sensors.GROUP.resolve(e.kind) for e in s.sensors.effects]
    classes += [type(x) for x in extra]
    return tuple(dict.fromkeys((*builtin_signals(),
                                *(sig for cls in classes for sig in declared(cls)))))


def builtin_signals() -> tuple:
    """The signals the built-in force models and sensor effects declare, each once: in every
    log (the drag's ``wind``, 0 in still air)."""
    from quadmfc.world import forces, sensors
    from quadmfc.world.setup import signals as declared

    return tuple(dict.fromkeys(sig for g in (forces.GROUP, sensors.GROUP) for k in g.builtin()
                               for sig in declared(g.resolve(k))))
