"""Sensors: what the position controller measures, made from the true state by effects.

The loop builds the truth at each position tick as a
:class:`~quadmfc.controllers.Measurement` and passes it through the effects in turn; each
effect is an object with one method, ``apply(k, meas) -> Measurement`` (``k`` the position tick),
that returns the measurement it changed (with ``dataclasses.replace``). What comes out is what
the controller sees, and the log keeps it beside the truth (``meas_pos``, ``meas_vel``).

The scenario's own effects are built by :func:`from_scenario` from :data:`BUILDERS`; a new
effect is a new file here plus one entry there. A library caller passes more to
``quadmfc.fly(..., sensors=[...])``.
"""

from collections.abc import Callable, Sequence
from typing import Any, Protocol

from quadmfc.controllers import Measurement


class SensorEffect(Protocol):
    def apply(self, k: int, meas: Measurement) -> Measurement: ...


def _builders() -> tuple[Callable[..., SensorEffect | None], ...]:
    from quadmfc.sensors import noise

    return (noise.from_scenario,)


BUILDERS = _builders()
"""Each ``builder(scenario, seeds, n_ticks) -> SensorEffect | None``."""


def from_scenario(s: Any, seeds: Sequence[int], n_ticks: int) -> list[SensorEffect]:
    """The effects scenario ``s`` asks for, one seed per flight, over ``n_ticks`` ticks."""
    return [e for b in BUILDERS if (e := b(s, seeds, n_ticks)) is not None]
