"""A sweep's plan: its grid points and random draws, the flights in plan order (controller,
point, seed), sized before they are built, and the chunks they fly in (grouped by controller
and structure, each batch within the memory budget: from the definition and the budget
alone, so a resumed sweep is cut the same way)."""

import dataclasses
import hashlib
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadmfc import scenario
from quadmfc.flight import population
from quadmfc.schema import ConfigError, value_text
from quadmfc.studies.sweep.spec import DEFAULT_SAMPLES, MAX_FLIGHTS, Axis, Definition

MAX_CHUNK = 1000  # flights per batch at the most, whatever the budget
# Each point's scenario is parsed and checked before anything flies (about 2 ms each): beyond
# this many points, planning alone would take minutes
MAX_POINTS = 100_000
# What the process holds before any flight (Python, NumPy, MuJoCo, the model: measured 0.25 to
# 0.3 GB resident), taken off --memory-gb as a constant, so that the chunks depend only on the
# definition and the budget, never on the process that plans them.
BASELINE_BYTES = 300 << 20


@dataclasses.dataclass(frozen=True)
class Flight:
    """One row: its index in plan order, controller, swept values, seed and grid point."""

    index: int
    controller: str
    point: tuple[tuple[str, Any], ...]
    seed: int
    grid: int = 0  # its grid point's index in plan order (random draws are its replicates)


def _draws(axes: Sequence[Axis], samples: int, lhs: bool, rng_seed: int) -> list[dict]:
    """``samples`` joint draws of the random axes (Latin hypercube if ``lhs``)."""
    if not axes:
        return [{}]
    rng = np.random.default_rng(rng_seed)
    u = np.empty((samples, len(axes)))
    for j in range(len(axes)):
        if lhs:  # one draw in each of `samples` equal strata, strata shuffled per axis
            u[:, j] = (rng.permutation(samples) + rng.random(samples)) / samples
        else:
            u[:, j] = rng.random(samples)
    out = []
    for i in range(samples):
        point = {}
        for j, ax in enumerate(axes):
            q = float(u[i, j])
            if ax.kind == "uniform":
                v = ax.args[0] + q * (ax.args[1] - ax.args[0])
            elif ax.kind == "loguniform":
                v = math.exp(math.log(ax.args[0]) + q * (math.log(ax.args[1]) -
                                                        math.log(ax.args[0])))
            elif ax.kind == "normal":
                from statistics import NormalDist

                v = NormalDist(ax.args[0], ax.args[1]).inv_cdf(min(max(q, 1e-12), 1 - 1e-12))
            else:
                v = ax.args[min(int(q * len(ax.args)), len(ax.args) - 1)]
            point[ax.key] = v
        out.append(point)
    return out


def points(d: Definition) -> list[dict[str, Any]]:
    """The swept points, in order (without seeds)."""
    grid = [ax for ax in d.axes if ax.kind == "grid"]
    rand = [ax for ax in d.axes if ax.kind != "grid"]
    samples = d.samples or (DEFAULT_SAMPLES if rand else 0)
    draws = _draws(rand, samples, d.lhs, d.rng_seed)
    if d.combine == "zip":
        lengths = {len(ax.values) for ax in grid} | ({len(draws)} if rand else set())
        if len(lengths) > 1:
            raise ConfigError("sweep", "combine", "zip needs every axis the same length; got "
                       + ", ".join(sorted(str(n) for n in lengths)))
        n = lengths.pop() if lengths else 1
        return [{**{ax.key: ax.values[i] for ax in grid}, **(draws[i] if rand else {})}
                for i in range(n)]
    if d.combine != "product":
        raise ConfigError("sweep", "combine", f"got {d.combine!r}, expected product or zip")
    out = [{}]
    for ax in grid:
        out = [{**p, ax.key: v} for p in out for v in ax.values]
    return [{**p, **q} for p in out for q in draws]


def size(d: Definition) -> tuple[int, int]:
    """(points, flights) of the plan, by arithmetic alone (nothing is built)."""
    grid = [len(ax.values) for ax in d.axes if ax.kind == "grid"]
    rand = any(ax.kind != "grid" for ax in d.axes)
    draws = [d.samples or DEFAULT_SAMPLES] if rand else []
    lengths = [*grid, *draws]
    n = max(lengths, default=1) if d.combine == "zip" else math.prod(lengths)
    return n, n * d.seeds * len(d.controllers)


def check_size(d: Definition) -> None:
    """ConfigError if the plan has more than :data:`MAX_FLIGHTS` flights or a seed past
    2^63 - 1, found before anything is built."""
    n, flights = size(d)
    if n > MAX_POINTS:
        raise ConfigError("sweep", "plan",
                          f"{n} points, more than the {MAX_POINTS} one sweep may plan "
                          "(each is checked before flying); split it into several sweeps")
    if flights > MAX_FLIGHTS:
        raise ConfigError("sweep", "plan",
                          f"{n} point(s) x {d.seeds} seed(s) x {len(d.controllers)} "
                          f"controller(s) = {flights} flights, more than the {MAX_FLIGHTS} one "
                          "sweep may plan (--grid, --random, --samples, --seeds, --ctrl and the "
                          "[sweep] table make it); split it into several sweeps")
    firsts = [v for ax in d.axes if ax.key == "seed" for v in (*ax.values, *ax.args)]
    for v in firsts:
        if not isinstance(v, int) or isinstance(v, bool) or v < 0:
            raise ConfigError("seed", "", f"got {v!r} on the seed axis, expected integers >= 0")
    base = scenario.parse(d.scenario_text.encode(), _path(d), d.sets).seed
    top = max(firsts or [base]) + d.seeds - 1
    if top >= scenario.SEED_END:
        raise ConfigError("--seed", "", f"seed {max(firsts or [base])} + {d.seeds - 1} (--seeds "
                   f"{d.seeds}) = {top}, past the largest seed 2^63 - 1")


def plan(d: Definition, base: scenario.Scenario) -> list[Flight]:
    """Every flight of the sweep, in plan order: controller, point, seed. A point's seeds are
    its own ``seed`` (a swept key, else the scenario's) + 0 .. ``seeds`` - 1. A controller the
    scenario has no ``[controller.NAME]`` for is one ConfigError naming it (the CLI checks the
    names first; from Python it was a KeyError deep in the memory figures)."""
    check_size(d)
    missing = [c for c in d.controllers if c not in base.controller]
    if missing:
        raise ConfigError("sweep", "controllers", f"got {missing[0]!r}, expected a "
                          f"[controller.NAME] of scenario {base.name!r}: "
                          + ", ".join(base.controller))
    pts = points(d)
    grid = any(ax.kind == "grid" for ax in d.axes)
    draws = len(pts) // _grid_points(d) if d.combine == "product" else 1
    out = []
    for c in d.controllers:
        for i, p in enumerate(pts):
            first = int(p.get("seed", base.seed))
            g = i // draws if grid else 0
            for j in range(d.seeds):
                out.append(Flight(len(out), c, tuple(p.items()), first + j, g))
    return out


def _grid_points(d: Definition) -> int:
    return math.prod(len(ax.values) for ax in d.axes if ax.kind == "grid")


def _freeze(v: Any) -> Any:
    """A point's value as a key: lists as tuples, a table (a grid over an array of tables,
    ``motor_fault=[[{...}], []]``) as its items in key order, tagged as a table."""
    if isinstance(v, dict):
        return dict, tuple(sorted((k, _freeze(x)) for k, x in v.items()))
    return tuple(map(_freeze, v)) if isinstance(v, list | tuple) else v


def _path(d: Definition) -> Path:
    """The user's scenario path (errors name it; nothing is read from it)."""
    if d.scenario.endswith(".toml"):
        return Path(d.scenario)
    return scenario.resolve_path(d.scenario)


class Loader:
    """Scenarios of points, each parsed and validated once from the definition's own text, as
    read from the user's file (errors name it)."""

    def __init__(self, d: Definition):
        self.d = d
        self._data = d.scenario_text.encode("utf-8")
        self._path = _path(d)
        self._cache: dict[tuple, scenario.Scenario] = {}

    def __call__(self, point: tuple[tuple[str, Any], ...]) -> scenario.Scenario:
        key = _freeze(point)  # a vector value (a list) is a key too
        if key not in self._cache:
            sets = [*self.d.sets, *(f"{k}={value_text(v)}" for k, v in point)]
            s = scenario.parse(self._data, self._path, sets)
            self._cache[key] = dataclasses.replace(s, name=_stem(self.d.scenario))
        return self._cache[key]


def controller_files(s: scenario.Scenario, names: Sequence[str]) -> tuple[tuple[str, str], ...]:
    """(path, sha256) of each file the controllers ``names`` of ``s`` are loaded from (a kind
    ``path/to/file.py:Class``), for :attr:`Definition.sources`."""
    out = []
    for name in names:
        where = s.controller[name].kind.rpartition(":")[0]
        if where.endswith(".py") or "/" in where or "\\" in where:
            out.append((where, hashlib.sha256(Path(where).read_bytes()).hexdigest()))
    return tuple(out)


def _stem(name: str) -> str:
    return Path(name).stem if name.endswith(".toml") else name


def random_streams(s: scenario.Scenario) -> list[str]:
    """The keys of ``s`` that draw from a flight's seed: the ``[noise]`` stds, the sensors'
    white noise, random walk and dropout, the wind's turbulence, and every ``[[forces]]`` and
    ``[[sensors.effects]]`` entry (which may). None: every seed flies the same flight (a bias, a
    delay, a gust or a steady wind are not random)."""
    from quadmfc.world.sensors import spec

    out = [f"noise.{f.name}" for f in dataclasses.fields(s.noise) if getattr(s.noise, f.name)]
    for name, suffix, _, _ in spec.SIGNALS:
        e = spec.effects(s.sensors, name)
        out += [f"sensors.{name}.{k}" for k, v in ((f"std_{suffix}", e.std),
                                                  (f"random_walk_{suffix}_per_sqrt_s", e.walk),
                                                  ("dropout_prob", e.dropout)) if v]
    if s.wind.turbulence.active:
        out.append(s.wind.turbulence.source_key)
    # an entry's model may draw from the seed (its code is not read): counted, so that seeds
    # are never said to fly the same when they might not
    out += [f"forces[{i}]" for i in range(len(s.forces))]
    out += [f"sensors.effects[{i}]" for i in range(len(s.sensors.effects))]
    return out


@dataclasses.dataclass(frozen=True)
class Chunk:
    """Flights that fly in one batch (same controller, same structure)."""

    number: int
    group: int
    controller: str
    flights: tuple[Flight, ...]


def resident_bytes() -> int | None:
    """This process's resident memory now, bytes: /proc on Linux, else the peak resident size
    (an upper bound); None if neither is known."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        pass
    try:
        import resource
        import sys

        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return peak if sys.platform == "darwin" else peak * 1024  # bytes there, KiB elsewhere
    except (ImportError, OSError, ValueError):
        return None


def flight_budget(total_bytes: int) -> int:
    """The bytes the flights of a batch may take when the whole process may take
    ``total_bytes``: :data:`BASELINE_BYTES` is taken off (a constant: the chunks depend only on
    the definition and the budget)."""
    return max(total_bytes - BASELINE_BYTES, 0)


def chunks(d: Definition, memory_bytes: int, loader: Callable | None = None) -> list[Chunk]:
    """The plan as chunks: grouped by controller and structure, each batch's flights within
    ``memory_bytes`` (see :func:`flight_budget`), at least one flight a batch."""
    loader = loader or Loader(d)
    base = loader(())
    groups: dict[tuple[str, str], list[Flight]] = {}
    shapes: dict[Any, str] = {}  # per point, not per flight: a point has many seeds
    for f in plan(d, base):
        key = _freeze(f.point)
        if key not in shapes:
            shapes[key] = population.structure(loader(f.point))
        groups.setdefault((f.controller, shapes[key]), []).append(f)
    structures = list(dict.fromkeys(k[1] for k in groups))
    out = []
    for (controller, shape), flights in groups.items():
        fixed, each = batch_bytes(loader(flights[0].point), controller)
        size = max(1, min(MAX_CHUNK, (memory_bytes - fixed) // each))
        for i in range(0, len(flights), size):
            out.append(Chunk(len(out), structures.index(shape), controller,
                             tuple(flights[i : i + size])))
    return out


def rechunk(all_chunks: Sequence[Chunk], most: int) -> list[Chunk]:
    """The same chunks cut to at most ``most`` flights each, renumbered."""
    out = []
    for c in all_chunks:
        for i in range(0, len(c.flights), most):
            out.append(Chunk(len(out), c.group, c.controller, c.flights[i : i + most]))
    return out


def batch_bytes(s: scenario.Scenario, controller: str) -> tuple[int, int]:
    """(fixed, per flight): a batch of n flights of ``s`` takes fixed + n * per flight bytes
    while it flies and its metrics are computed (:func:`quadmfc.flight.memory.batch_bytes`)."""
    from quadmfc.flight import memory

    fixed = memory.batch_bytes(s, controller, 0)
    return fixed, memory.batch_bytes(s, controller, 1) - fixed


def plan_chunks(d: Definition, memory_bytes: int, chunk_flights: int | None = None,
                loader: Callable | None = None) -> list[Chunk]:
    """The chunks of ``d`` for a process of ``memory_bytes`` (see :func:`flight_budget`), cut
    to ``chunk_flights`` flights at most if given: they depend on these alone."""
    out = chunks(d, flight_budget(memory_bytes), loader)
    return rechunk(out, chunk_flights) if chunk_flights else out
