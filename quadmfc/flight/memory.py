"""What a batch of flights needs in memory, and what this process may still take.

:func:`batch_bytes` counts it from the signal declarations (:mod:`quadmfc.flight.signals`, the
world's ``SIGNALS`` and the controller's ``DIAGNOSTICS``); :class:`Log` allocates the flight
log's arrays after checking that need against :func:`available_memory`.
"""

import contextlib
import math
import sys
from collections.abc import Sequence

import numpy as np

from quadmfc import controllers
from quadmfc.flight.signals import LOGGED, Signal
from quadmfc.scenario import Scenario, is_validated
from quadmfc.schema import ConfigError

# A batch may take at most this share of the memory available when its log is allocated.
MEMORY_SHARE = 0.5


# What MuJoCo's data of one flight of the batch takes, bytes (resident memory over 200 flights of
# models/quadrotor.xml: 0.2 MB each); not counted by NumPy's arrays.
MUJOCO_FLIGHT_BYTES = 200_000


# What a batch allocates whatever its length, bytes (tracemalloc over batches of 1 to 12 flights
# of 0.5 to 2 s): its own objects (the model's arrays, the stages) about 0.15 MB, and each
# flight's state (controller, monitor, sensors) about 6 kB.
BATCH_OBJECT_BYTES = 150_000


FLIGHT_OBJECT_BYTES = 6_000


# The signals the [noise] table's pre-drawn noise is added to: (n, K, width) each, held for the
# whole flight and stacked from per-flight draws (twice the size while stacking).
_NOISED = ("meas_pos", "meas_vel", "meas_specific_force")


def available_memory() -> int | None:
    """Bytes this process may still allocate, or None where that cannot be told: the smaller
    of the machine's available memory (Linux MemAvailable, else the free pages sysconf gives)
    and the room under the process's own limits (RLIMIT_AS over its virtual size, RLIMIT_DATA
    over its data size, as ``ulimit -v`` or ``-d`` set them)."""
    import os

    found = []
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            found += [int(line.split()[1]) * 1024 for line in f
                      if line.startswith("MemAvailable:")]
    except (OSError, ValueError, IndexError):
        pass
    if not found:
        with contextlib.suppress(ValueError, OSError, AttributeError):  # macOS has no such name
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    try:
        import resource
    except ImportError:  # not a Unix: no process limits to read
        return min(found) if found else None
    used = _process_sizes()
    for limit, now in ((resource.RLIMIT_AS, used[0]), (resource.RLIMIT_DATA, used[1])):
        soft = resource.getrlimit(limit)[0]
        if soft != resource.RLIM_INFINITY:
            found.append(max(soft - now, 0))
    return min(found) if found else None


def _process_sizes() -> tuple[int, int]:
    """(virtual size, data size) of this process, bytes (Linux /proc/self/statm; else the
    peak resident size for both, which falls short of them: a limit is then only approached)."""
    import os
    import resource

    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            fields = f.read().split()
        page = os.sysconf("SC_PAGE_SIZE")
        return int(fields[0]) * page, int(fields[5]) * page
    except (OSError, ValueError, IndexError):
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return (peak if sys.platform == "darwin" else peak * 1024,) * 2


def _signal_bytes(s: Signal, per: int) -> int:
    return per * math.prod(s.shape) * (1 if s.kind == "bool" else 8)


def batch_bytes(s: Scenario, controller: str, n: int, extra: Sequence[object] = ()) -> int:
    """The memory a batch of ``n`` flights of ``s`` takes while it flies and its metrics are
    computed, bytes, from the signal declarations (:mod:`quadmfc.flight.signals`, and the
    controller's ``DIAGNOSTICS``): the log (n, K, ...) per flight and (K, ...) shared, the reference
    sampled beside the shared log, the ``[noise]`` table's pre-drawn noise, MuJoCo's data, the
    objects of the batch and of each flight, and one flight's log again for the metrics' copies (K
    position ticks)."""
    ticks = int(round(s.duration_s * s.rates.position_hz))
    signals = logged_signals(s, controller, extra)
    log = sum(_signal_bytes(sig, ticks) for sig in signals if not sig.shared)
    shared = sum(_signal_bytes(sig, ticks) for sig in signals if sig.shared)
    # what the controller holds beside the log (the iPD's algebraic window), if it says
    entry = s.controller[controller]
    cls = controllers.resolve(entry.kind)
    held = (cls.memory_bytes(entry.params, n, s.rates.pos_dt)
            if hasattr(cls, "memory_bytes") and is_validated(entry) else 0)
    q = s.noise
    noise = (sum(_signal_bytes(sig, ticks) for sig in signals if sig.name in _NOISED)
             if q.position_std_m or q.velocity_std_mps or q.accel_std_mps2 else 0)
    # the peak: the noise while it is stacked (twice), or later beside the metrics' copies
    return (BATCH_OBJECT_BYTES + 2 * shared + n * (log + FLIGHT_OBJECT_BYTES + MUJOCO_FLIGHT_BYTES)
            + held + max(2 * n * noise, n * noise + log))


def logged_signals(s: Scenario, controller: str, extra: Sequence[object] = ()
                   ) -> tuple[Signal, ...]:
    """What a batch of ``s`` flown by its controller ``controller`` logs: every declared
    signal, the world's (:func:`quadmfc.world.signals`: its built-in models', then those of
    the scenario's ``[[forces]]`` and ``[[sensors.effects]]``, then those of the ``extra``
    model and effect objects a library caller gives), and the controller's diagnostics.
    ConfigError when two declare one name."""
    from quadmfc import world

    cls = controllers.resolve(s.controller[controller].kind)
    out = (*LOGGED, *world.signals(s, extra), *getattr(cls, "DIAGNOSTICS", ()))
    seen: set[str] = set()
    for sig in out:
        if sig.name in seen:
            raise ConfigError(f"scenario {s.name!r}", f"signal {sig.name!r}", "declared twice "
                              "(by a force model's or sensor effect's SIGNALS, or a "
                              "controller's DIAGNOSTICS, beside another): rename one")
        seen.add(sig.name)
    return out


class Log:
    """The flight log's arrays while they fill: (n, K, ...) per flight, (K, ...) shared; NaN
    (False) until written. ``need`` (bytes: :func:`batch_bytes`) is checked against
    :func:`available_memory` first."""

    def __init__(self, signals: Sequence[Signal], n: int, n_ticks: int, source: str, need: int):
        self.signals = tuple(signals)
        available = available_memory()
        allowed = None if available is None else int(available * MEMORY_SHARE)
        if allowed is not None and need > allowed:
            raise ConfigError(source, "duration_s", f"{n} flight(s) of {n_ticks} position ticks "
                              f"need {need / 2**30:.3g} GiB of flight log and working "
                              "memory, more than the "
                              f"{allowed / 2**30:.3g} GiB this process can be given")
        self.data: dict[str, np.ndarray] = {}
        for s in self.signals:
            shape = (n_ticks, *s.shape) if s.shared else (n, n_ticks, *s.shape)
            self.data[s.name] = (np.zeros(shape, dtype=bool) if s.kind == "bool"
                                 else np.full(shape, s.fill))

    def end(self, flight: int, after: int) -> None:
        """Flight ``flight`` ended at sample ``after - 1``: later samples are NaN (False)."""
        for s in self.signals:
            if not s.shared:
                self.data[s.name][flight, after:] = False if s.kind == "bool" else np.nan

