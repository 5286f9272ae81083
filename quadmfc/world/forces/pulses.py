"""The scenario's ``[[disturbance]]`` pulses: prescribed forces on the centre of mass, world frame,
over [start_s, start_s + duration_s), both rounded to physics steps and applied exactly there,
whatever the attitude rate (the paper's "100 N" is such a pulse: 1 N s, notes)."""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from quadmfc.schema import Vec3, non_negative, param, positive
from quadmfc.world.forces import Schedule, Wrench
from quadmfc.world.setup import WorldSetup


@dataclass(frozen=True)
class Disturbance:
    """An external force on the body's centre of mass, world frame, over [start_s, start_s +
    duration_s). Both times are rounded to physics steps."""

    start_s: float = param(0.0, "when it starts, s", non_negative, "a time >= 0")
    duration_s: float = param(0.01, "how long, s", positive, "a positive duration")
    force_n: Vec3 = param((0.0, 0.0, 0.0), "force, N, world ENU")


class Pulses:
    """``force_per_step`` (steps, 3) N, the same for every flight; ``update`` returns a schedule
    on the ticks where the force changes, the held wrench on the others."""

    kind = "disturbance"  # a given model of this kind replaces it (forces.combined)
    SIGNALS = ()

    def __init__(self, force_per_step: np.ndarray, substeps: int, sim_dt: float, n: int):
        self.substeps, self.n = substeps, n
        self._tick_dt = substeps * sim_dt
        steps = len(force_per_step)
        ticks = -(-steps // substeps)
        padded = np.zeros((ticks * substeps, 3))
        padded[:steps] = force_per_step
        self._per_tick = padded.reshape(ticks, substeps, 3)
        active = np.any(self._per_tick != 0, axis=(1, 2))
        self._active = set(np.flatnonzero(active).tolist())
        self._wrench: dict[int, Wrench | Schedule] = {}

    def idle(self, t: float, ticks: int) -> bool:
        """Whether no pulse pushes in the ``ticks`` attitude ticks from time ``t`` (s): such a
        position period may fly inside MuJoCo's step (:mod:`quadmfc.flight.callback`)."""
        first = self._tick(t)
        return not any(first + i in self._active for i in range(ticks))

    def _tick(self, t: float) -> int:
        """The attitude tick at time ``t`` (s)."""
        return int(round(t / self._tick_dt))

    def update(self, t: float, plant) -> Wrench | Schedule | None:
        tick = self._tick(t)
        if tick not in self._active:
            return None
        if tick not in self._wrench:
            self._wrench[tick] = self._runs(self._per_tick[tick])
        return self._wrench[tick]

    def _runs(self, seq: np.ndarray) -> Wrench | Schedule:
        """The tick's per-step forces (substeps, 3) as runs of equal force."""
        out: Schedule = []
        first = 0
        for i in range(1, len(seq) + 1):
            if i == len(seq) or not np.array_equal(seq[i], seq[first]):
                f = seq[first]
                out.append((i - first, Wrench(np.tile(f, (self.n, 1))) if f.any() else None))
                first = i
        return out[0][1] if len(out) == 1 else out


def force_per_step(pulses: Sequence[Disturbance], rates, duration_s: float) -> np.ndarray:
    """The summed force of ``pulses`` at each physics step of a flight, (steps, 3) N."""
    steps = int(round(duration_s * rates.physics_hz))
    force = np.zeros((steps, 3))
    for d in pulses:
        a = int(round(d.start_s / rates.sim_dt))
        b = a + max(1, int(round(d.duration_s / rates.sim_dt)))
        force[a:min(b, steps)] += d.force_n
    return force


class Pulse(Pulses):
    """Kind ``pulse``: one force (``Params``: :class:`Disturbance`) on the centre of mass over
    an interval, the same for every flight of the batch."""

    Params = Disturbance

    def __init__(self, params: Disturbance, setup: WorldSetup):
        r = setup.rates
        super().__init__(force_per_step((params,), r, setup.duration_s), r.substeps, r.sim_dt,
                         setup.n)


def from_scenario(flights) -> Pulses | None:
    """The pulses of ``flights`` (one scenario each; the pulses are shared by a batch: the
    first's)."""
    s, n = flights[0], len(flights)
    if not s.disturbance:
        return None
    r = s.rates
    return Pulses(force_per_step(s.disturbance, r, s.duration_s), r.substeps, r.sim_dt, n)
