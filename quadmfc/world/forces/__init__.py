"""Force models: what pushes the vehicle besides its rotors and gravity.

A force model is an object with one method, ``update(t, plant) -> Wrench | Schedule | None``,
called once per attitude tick with the time (s) at the start of the tick and the plant (its
live state: ``qpos`` (n,7), ``qvel`` (n,6), ``act`` (n,4) rotor thrusts in N, and ``vehicle``).
It returns the wrench on each flight's centre of mass, world frame, held for the tick's physics
steps; or a :data:`Schedule` of runs (physics steps, wrench) covering the tick, for a change
inside it; or None for nothing this tick.

Optional: ``sample(t) -> {signal name: (n, ...) array}``, the values the model logs at position
tick t (signals declared in :data:`quadmfc.flight.signals.LOGGED`, e.g. ``wind``), asked before the
tick's attitude ticks.

The scenario's own force models are built by :func:`from_scenario` from :data:`BUILDERS`; a
new model is a new file here plus one entry there. A library caller passes more to
``quadmfc.fly(..., force_models=[...])``.
"""

import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


@dataclass(frozen=True)
class Wrench:
    """``force`` (n,3) N and ``torque`` (n,3) N m or None, world frame, at the centre of mass."""

    force: np.ndarray
    torque: np.ndarray | None = None


Schedule = list[tuple[int, Wrench | None]]  # (physics steps, wrench), covering one tick


class ForceModel(Protocol):
    def update(self, t: float, plant: Any) -> Wrench | Schedule | None: ...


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
"""Each ``builder(scenario, n) -> ForceModel | None`` adds a model when the scenario asks; a
builder with a ``seeds`` parameter also gets each flight's seed (random models)."""


def from_scenario(s: Any, n: int, seeds: Sequence[int] | None = None) -> list[ForceModel]:
    """The force models scenario ``s`` asks for, for ``n`` flights (``seeds``: one per flight,
    default the scenario's)."""
    seeds = tuple(seeds) if seeds is not None else (s.seed,) * n
    out = []
    for b in BUILDERS:
        seeded = "seeds" in inspect.signature(b).parameters
        if (m := b(s, n, seeds=seeds) if seeded else b(s, n)) is not None:
            out.append(m)
    return out
