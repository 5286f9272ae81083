"""The flight log: numpy arrays at the position-loop rate, over a batch of flights.

Its arrays are the signals declared in :mod:`quadmfc.flight.signals` (and the controller's own
diagnostics), reached as attributes: ``log.pos`` (n, K, 3), ``log.t`` (K,), ``log.error``
(derived). Per-flight arrays have shape (n, K, ...) with K position ticks; shared ones (time,
reference) are (K, ...). After a flight ends early its samples are NaN (False for booleans).
"""

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from quadmfc.flight.signals import DERIVED, Signal
from quadmfc.flight.vehicle import Vehicle
from quadmfc.scenario import Scenario

OK = "ok"
INTERRUPTED = "interrupted"
OSCILLATING = "oscillating"  # flew the whole scenario, but in a sustained oscillation
NO_TAKEOFF = "no_takeoff"  # never left the floor
CONTROLLER_ERROR = "controller_error"  # the controller raised or returned a bad command
FLAGGED = frozenset({OSCILLATING})
"""Codes of flights that flew the whole scenario (metrics kept) but must not be called ok."""


@dataclass(frozen=True)
class Status:
    """How a flight ended: ``ok`` (it flew the whole scenario), ``oscillating`` (it flew the
    whole scenario in a sustained oscillation: flagged, metrics kept), or ``diverged``,
    ``flipped``, ``crashed``, ``no_takeoff``, ``controller_error``, ``interrupted``, with the
    time ``t_s`` and a human-readable ``message``."""

    code: str
    t_s: float
    message: str

    @property
    def ok(self) -> bool:
        """Flew the whole scenario, and nothing was flagged."""
        return self.code == OK

    @property
    def flagged(self) -> bool:
        """Flew the whole scenario, but something is wrong with how (an oscillation)."""
        return self.code in FLAGGED

    @property
    def completed(self) -> bool:
        """Flew the whole scenario (ok or flagged): its metrics are kept."""
        return self.ok or self.flagged


@dataclass(frozen=True)
class Event:
    """Something worth a line in the recording: take-off, impulse, payload, saturation, end."""

    t_s: float
    flight: int  # -1: every flight
    kind: str
    text: str


@dataclass(frozen=True)
class FlightLog:
    """The flights of one controller, flown together in one batch.

    ``flights`` holds each flight's own scenario (they differ only in per-flight keys, see
    :mod:`quadmfc.flight.population`; ``scenario`` is flight 0's). ``controller`` is the
    controller's name in the scenario (``[controller.NAME]``) and ``kind`` what flew (a registered
    name or an import path). ``signals`` declares every array of ``data``;
    :data:`~quadmfc.flight.signals.DERIVED` ones are computed on access when their inputs exist.
    """

    flights: tuple[Scenario, ...]
    controller: str
    kind: str
    vehicle: Vehicle
    signals: tuple[Signal, ...]
    data: Mapping[str, np.ndarray]
    status: tuple[Status, ...]
    events: tuple[Event, ...]
    # the path that flew: "numba", "numba-callback" or "numpy" (quadmfc.flight.engine); after a
    # partial Loop.reset whose parts flew different paths, those joined by "+"
    engine: str = "numpy"

    def __getattr__(self, name: str) -> Any:
        data = self.__dict__.get("data")
        if data is None:
            raise AttributeError(name)
        if name in data:
            return data[name]
        for s in DERIVED:
            if s.name == name and all(self.has(r) for r in s.requires):
                return s.derive(self)
        raise AttributeError(f"this flight log has no signal {name!r}")

    def has(self, name: str) -> bool:
        """True if the log holds (or can derive) signal ``name``."""
        if name in self.data:
            return True
        return any(s.name == name and all(self.has(r) for r in s.requires) for s in DERIVED)

    @property
    def all_signals(self) -> tuple[Signal, ...]:
        """The stored signals, then the derived ones this log can make."""
        return self.signals + tuple(s for s in DERIVED if self.has(s.name))

    @property
    def n(self) -> int:
        return len(self.flights)

    @property
    def scenario(self) -> Scenario:
        """Flight 0's scenario (the one scenario of a batch that varies nothing)."""
        return self.flights[0]

    @property
    def seeds(self) -> tuple[int, ...]:
        return tuple(f.seed for f in self.flights)

    @property
    def payload_mass_kg(self) -> np.ndarray:
        """(n,) kg, each flight's payload."""
        return np.array([f.payload.mass_kg for f in self.flights])

    def with_data(self, **arrays: np.ndarray) -> "FlightLog":
        """The same log with some signals' arrays replaced (their shapes kept)."""
        return replace(self, data={**self.data, **arrays})

    def flight(self, i: int) -> "FlightLog":
        """Flight ``i`` alone, as a batch of one."""
        data = {s.name: self.data[s.name] if s.shared else self.data[s.name][i : i + 1]
                for s in self.signals}
        events = tuple(replace(e, flight=0 if e.flight == i else e.flight)
                       for e in self.events if e.flight in (-1, i))
        return replace(self, flights=(self.flights[i],), status=(self.status[i],),
                       events=events, data=data)
