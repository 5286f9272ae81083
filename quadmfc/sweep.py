"""Sweeps: populations of flights over a scenario's keys, in batches, to one Parquet file.

A sweep is defined by :class:`Definition`: the scenario (a bundled name or a file, with
``--set`` overrides), the controllers, and its axes:

- ``grid``: ``KEY=START:STOP:COUNT`` (COUNT values from START to STOP inclusive, to 12
  significant digits; integers if START and STOP are and the step is whole) or
  ``KEY=[v1, v2, ...]`` (TOML values);
- ``random``: ``KEY=uniform:LO:HI``, ``normal:MEAN:STD``, ``loguniform:LO:HI`` or
  ``choice:A,B,...``, ``samples`` draws of all random keys jointly, independent or by Latin
  hypercube (``lhs``), from the sweep's own ``rng_seed``;
- ``seeds``: each point flown with seeds ``seed + 0 .. seeds - 1``, from the point's own
  ``seed`` when it is a swept key, else the scenario's.

Grid axes and the random draws combine as a product (``combine = "product"``) or are zipped
(``"zip"``: every axis the same length); seeds multiply either way. Every flight is one row, in
plan order: controller, then point, then seed.

A plan is sized by arithmetic before it is built and refused past :data:`MAX_FLIGHTS`.
Flights that differ only in per-flight keys (:mod:`quadmfc.population`) fly in one
``mujoco.batch.Batch``; the others split into groups automatically. Each group runs in chunks
sized to the memory budget (from the definition and the budget alone: never from the process
that plans them, so a resumed sweep is cut the same way), and each finished chunk is written
to ``<out>.parts/`` at once, stamped with its sweep and chunk number, so a rerun of the same
sweep after a crash, ``kill -9`` or Ctrl-C continues from the last complete chunk and gives the
same file. A part that is not its chunk of this sweep is refused, never merged; one process at
a time writes a parts folder (a lock). The file holds a row per flight with every swept key
(named as the key, units in the name), the seed, the status, the end time and every metric per axis
(``<metric>_<axis>``, unit in the field's metadata; ``metrics_error`` says why a flight has
none), its grid point's index (``point``), and the definition and versions in its schema
metadata. The summary (:func:`summary`) has an entry per controller and grid point: its
replicates are its seeds and random draws, never other grid points.
"""

import dataclasses
import hashlib
import json
import math
import os
import shutil
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadmfc import metrics, population, scenario
from quadmfc.schema import ConfigError, value_text
from quadmfc.versions import FORMAT, versions

DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")
DEFAULT_MEMORY_BYTES = 1 << 30
DEFAULT_SAMPLES = 10  # draws of the random axes when ``samples`` is not given
PARTS_SUFFIX = ".parts"
LOCK_NAME = "lock"
MAX_CHUNK = 1000  # flights per batch at the most, whatever the budget
MAX_FLIGHTS = 1_000_000  # a plan beyond this is refused before it is built (each is a row)
# Each point's scenario is parsed and checked before anything flies (about 2 ms each): beyond
# this many points, planning alone would take minutes
MAX_POINTS = 100_000
# What the process holds before any flight (Python, NumPy, MuJoCo, the model: measured 0.25 to
# 0.3 GB resident), taken off --memory-gb as a constant, so that the chunks depend only on the
# definition and the budget, never on the process that plans them.
BASELINE_BYTES = 300 << 20


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept key: ``kind`` is ``grid`` (``values``) or a distribution (``args``)."""

    key: str
    kind: str
    values: tuple = ()
    args: tuple = ()


@dataclasses.dataclass(frozen=True)
class Definition:
    """Everything that decides a sweep's rows (its JSON stamps its partial results)."""

    scenario: str  # a bundled name or a path
    scenario_text: str  # the file's text, so a worker elsewhere flies the same
    sets: tuple[str, ...]
    controllers: tuple[str, ...]
    axes: tuple[Axis, ...]
    samples: int = 0
    lhs: bool = False
    seeds: int = 1
    combine: str = "product"
    rng_seed: int = 0
    metrics: tuple[str, ...] = ("rmse.3d",)
    # (path, sha256) of each controller file (kind "path/file.py:Class") the sweep flies: a
    # resumed sweep whose file changed is another sweep
    sources: tuple[tuple[str, str], ...] = ()

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), sort_keys=True)


# --- parsing ------------------------------------------------------------------------------------


def _bad(source: str, key: str, message: str) -> ConfigError:
    return ConfigError(source, key, message)


def _number(text: str, source: str, key: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise _bad(source, key, f"got {text!r}, expected a number") from None


def parse_grid(text: str, source: str = "--grid") -> Axis:
    """``KEY=START:STOP:COUNT`` or ``KEY=[v1, v2]``."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key or not raw:
        raise _bad(source, text, "expected KEY=START:STOP:COUNT or KEY=[v1, v2, ...]")
    if raw.startswith("["):
        _, value = scenario.parse_override(f"v={raw}")
        if not isinstance(value, list) or not value:
            raise _bad(source, key, f"got {raw!r}, expected a non-empty list of values")
        return Axis(key, "grid", tuple(value))
    parts = raw.split(":")
    if len(parts) != 3:
        raise _bad(source, key, f"got {raw!r}, expected START:STOP:COUNT")
    start, stop = (_number(p, source, key) for p in parts[:2])
    try:
        count = int(parts[2])
    except ValueError:
        raise _bad(source, key, f"got count {parts[2]!r}, expected a whole number") from None
    if count < 1 or (count == 1 and start != stop):
        raise _bad(source, key, f"got {raw!r}: an empty range (COUNT must be >= 1, and 1 only "
                   "when START = STOP)")
    if count > MAX_FLIGHTS:  # refused before the values are made
        raise _bad(source, key, f"got COUNT {count}, more than the {MAX_FLIGHTS} flights one "
                   "sweep may plan")
    # 12 significant digits: 0:0.3:4 gives 0.1, not linspace's 0.10000000000000002
    values = [float(f"{v:.12g}") for v in np.linspace(start, stop, count)]
    whole = all(p.strip().lstrip("+-").isdigit() for p in parts[:2])
    if whole and count > 1 and (stop - start) % (count - 1) == 0:
        values = [int(round(v)) for v in values]
    return Axis(key, "grid", tuple(values))


def parse_random(text: str, source: str = "--random") -> Axis:
    """``KEY=uniform:LO:HI``, ``normal:MEAN:STD``, ``loguniform:LO:HI``, ``choice:A,B,...``."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    kind, _, rest = raw.partition(":")
    if not sep or not key or kind not in DISTRIBUTIONS:
        raise _bad(source, key or text, f"got {raw!r}, expected one of " + ", ".join(
            f"{d}:..." for d in DISTRIBUTIONS))
    if kind == "choice":
        _, options = scenario.parse_override(f"v=[{rest}]")  # TOML values: 1, [1, 2], "a"
        if not isinstance(options, list):  # bare words: finite_difference,algebraic
            options = [o.strip() for o in rest.split(",") if o.strip()]
        if not options:
            raise _bad(source, key, "choice: expected at least one option, choice:A,B,...")
        return Axis(key, "choice", args=tuple(options))
    parts = rest.split(":")
    if len(parts) != 2:
        raise _bad(source, key, f"got {raw!r}, expected {kind}:A:B")
    a, b = (_number(p, source, key) for p in parts)
    if kind in ("uniform", "loguniform") and not a < b:
        raise _bad(source, key, f"got {raw!r}: an empty range (expected LO < HI)")
    if kind == "loguniform" and a <= 0:
        raise _bad(source, key, f"got {raw!r}: loguniform needs 0 < LO")
    if kind == "normal" and b <= 0:
        raise _bad(source, key, f"got {raw!r}: normal needs STD > 0")
    return Axis(key, kind, args=(a, b))


def from_table(table: dict, source: str) -> dict[str, Any]:
    """The ``[sweep]`` table of a scenario file as keyword arguments of :class:`Definition`."""
    known = {"grid", "random", "samples", "lhs", "seeds", "combine", "rng_seed", "metrics"}
    for k in table:
        if k not in known:
            raise _bad(source, f"sweep.{k}", "unknown key; allowed: " + ", ".join(sorted(known)))
    for k in ("grid", "random"):
        if not isinstance(table.get(k, {}), dict):
            raise _bad(source, f"sweep.{k}", f"got {table[k]!r}, expected a table of KEY = "
                       + ("\"START:STOP:COUNT\" or [v1, v2, ...]" if k == "grid"
                          else "\"uniform:LO:HI\" (or normal, loguniform, choice)"))
    axes = [parse_grid(f"{k}={v if isinstance(v, str) else value_text(v)}", source)
            for k, v in table.get("grid", {}).items()]
    for k, v in table.get("random", {}).items():
        if not isinstance(v, str):
            raise _bad(source, f"sweep.random.{k}", f"got {v!r}, expected a string such as "
                       "\"uniform:LO:HI\"")
        axes.append(parse_random(f"{k}={v}", source))
    out: dict[str, Any] = {"axes": tuple(axes)}
    for k in ("samples", "seeds", "rng_seed"):
        if k in table:
            out[k] = whole(table[k], source, f"sweep.{k}", 0 if k == "rng_seed" else 1)
    for k, kind in (("lhs", bool), ("combine", str)):
        if k in table:
            if not isinstance(table[k], kind):
                raise _bad(source, f"sweep.{k}", f"got {table[k]!r}, expected "
                           + ("true or false" if kind is bool else "\"product\" or \"zip\""))
            out[k] = table[k]
    if "metrics" in table:
        m = table["metrics"]
        if not isinstance(m, list) or not m or not all(isinstance(x, str) for x in m):
            raise _bad(source, "sweep.metrics", f"got {m!r}, expected a list of \"NAME.AXIS\"")
        out["metrics"] = tuple(m)
    return out


def whole(v: Any, source: str, key: str, least: int) -> int:
    """``v`` if it is an integer >= ``least`` (not a bool), else ConfigError."""
    if not isinstance(v, int) or isinstance(v, bool) or v < least:
        raise _bad(source, key, f"got {v!r}, expected an integer >= {least}")
    return v


# --- planning -----------------------------------------------------------------------------------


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
            raise _bad("sweep", "combine", "zip needs every axis the same length; got "
                       + ", ".join(sorted(str(n) for n in lengths)))
        n = lengths.pop() if lengths else 1
        return [{**{ax.key: ax.values[i] for ax in grid}, **(draws[i] if rand else {})}
                for i in range(n)]
    if d.combine != "product":
        raise _bad("sweep", "combine", f"got {d.combine!r}, expected product or zip")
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
        raise _bad("sweep", "plan", f"{n} points, more than the {MAX_POINTS} one sweep may plan "
                   "(each is checked before flying); split it into several sweeps")
    if flights > MAX_FLIGHTS:
        raise _bad("sweep", "plan", f"{n} point(s) x {d.seeds} seed(s) x {len(d.controllers)} "
                   f"controller(s) = {flights} flights, more than the {MAX_FLIGHTS} one sweep "
                   "may plan (--grid, --random, --samples, --seeds, --ctrl and the [sweep] "
                   "table make it); split it into several sweeps")
    firsts = [v for ax in d.axes if ax.key == "seed" for v in (*ax.values, *ax.args)]
    for v in firsts:
        if not isinstance(v, int) or isinstance(v, bool) or v < 0:
            raise _bad("seed", "", f"got {v!r} on the seed axis, expected integers >= 0")
    base = scenario.parse(d.scenario_text.encode(), _path(d), d.sets).seed
    top = max(firsts or [base]) + d.seeds - 1
    if top >= scenario.SEED_END:
        raise _bad("--seed", "", f"seed {max(firsts or [base])} + {d.seeds - 1} (--seeds "
                   f"{d.seeds}) = {top}, past the largest seed 2^63 - 1")


def plan(d: Definition, base: scenario.Scenario) -> list[Flight]:
    """Every flight of the sweep, in plan order: controller, point, seed. A point's seeds are
    its own ``seed`` (a swept key, else the scenario's) + 0 .. ``seeds`` - 1."""
    check_size(d)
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
    white noise, random walk and dropout, the wind's turbulence. None: every seed flies the
    same flight (a bias, a delay, a gust or a steady wind are not random)."""
    from quadmfc.sensors import spec

    out = [f"noise.{f.name}" for f in dataclasses.fields(s.noise) if getattr(s.noise, f.name)]
    for name, suffix, _, _ in spec.SIGNALS:
        e = spec.effects(s.sensors, name)
        out += [f"sensors.{name}.{k}" for k, v in ((f"std_{suffix}", e.std),
                                                  (f"random_walk_{suffix}_per_sqrt_s", e.walk),
                                                  ("dropout_prob", e.dropout)) if v]
    if any(s.wind.turbulence.sigma_mps):
        out.append("wind.turbulence.sigma_mps")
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
    while it flies and its metrics are computed (:func:`quadmfc.sim.batch_bytes`)."""
    from quadmfc import sim

    fixed = sim.batch_bytes(s, controller, 0)
    return fixed, sim.batch_bytes(s, controller, 1) - fixed


# --- flying -------------------------------------------------------------------------------------


def _rows(d: Definition, chunk: Chunk, log) -> list[dict[str, Any]]:
    """The chunk's rows. A flight whose metrics cannot be computed keeps its row, without
    metrics, its ``metrics_error`` saying why (the chunk and the sweep go on)."""
    keys = [ax.key for ax in d.axes if ax.key != "seed"]  # a seed axis: its seeds are flown
    out = []
    for i, f in enumerate(chunk.flights):
        st = log.status[i]
        row: dict[str, Any] = {"flight": f.index, "controller": f.controller, "kind": log.kind,
                               "group": chunk.group, "point": f.grid, "seed": f.seed}
        point = dict(f.point)
        for k in keys:
            row[k] = point.get(k)
        row.update({"status": st.code, "status_message": st.message, "end_time_s": st.t_s,
                    "metrics_error": None})
        try:
            values = metrics.compute(log, i)
        except Exception as err:  # noqa: BLE001 - one flight's metrics must not sink the rest
            row["metrics_error"] = f"{type(err).__name__}: {err}"
            values = {}
        for name, per_axis in values.items():
            for axis, v in per_axis.items():
                row[f"{name}_{axis}"] = v
        out.append(row)
    return out


def fly_chunk(d: Definition, chunk: Chunk, nthread: int | None = None,
              progress: Callable[[float], None] | None = None) -> list[dict[str, Any]]:
    """Fly one chunk (anywhere: a Ray worker calls this too) and return its rows."""
    from quadmfc import sim

    loader = Loader(d)
    flights = [dataclasses.replace(loader(f.point), seed=f.seed) for f in chunk.flights]
    log = sim.fly_flights(flights, chunk.controller, nthread=nthread, progress=progress)
    return _rows(d, chunk, log)


# --- output -------------------------------------------------------------------------------------


class BackendFailed(Exception):
    """The backend (Ray) failed or could not be reached: one line for the user."""


def _schema(d: Definition, rows: list[dict[str, Any]]):
    import pyarrow as pa

    from quadmfc.metrics import UNITS

    fields = []
    names = dict.fromkeys(k for r in rows for k in r)  # a group may have metrics others lack
    for name in names:
        values = [r[name] for r in rows if r.get(name) is not None]
        if name in ("flight", "group", "point", "seed"):
            tp = pa.int64()
        elif name in ("controller", "kind", "status", "status_message", "metrics_error") or (
                values and all(isinstance(v, str) for v in values)):
            tp = pa.string()
        elif values and all(isinstance(v, bool) for v in values):
            tp = pa.bool_()
        elif values and all(isinstance(v, list) for v in values):  # a vector axis
            tp = pa.list_(pa.float64())
        else:
            tp = pa.float64()
        unit = ""
        metric = name.rsplit("_", 1)[0]
        if metric in UNITS:
            unit = UNITS[metric]
        elif name == "end_time_s":
            unit = "s"
        fields.append(pa.field(name, tp, metadata={"unit": unit}))
    return pa.schema(fields, metadata={"quadmfc.format": str(FORMAT),
                                       "quadmfc.sweep": d.to_json(),
                                       "quadmfc.versions": json.dumps(versions())})


def _parts(out: Path) -> Path:
    return out.with_name(out.name + PARTS_SUFFIX)


def _part(out: Path, number: int) -> Path:
    return _parts(out) / f"chunk-{number:06d}.parquet"


def _stamp(d: Definition, all_chunks: Sequence[Chunk]) -> str:
    return json.dumps({"definition": json.loads(d.to_json()),
                       "chunks": [[f.index for f in c.flights] for c in all_chunks]})


def sweep_id(d: Definition, all_chunks: Sequence[Chunk]) -> str:
    """What each part records as its sweep: a hash of the definition and its chunks."""
    return hashlib.sha256(_stamp(d, all_chunks).encode()).hexdigest()[:32]


def _write_part(path: Path, d: Definition, all_chunks: Sequence[Chunk], chunk: Chunk,
                rows: list[dict[str, Any]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from quadmfc.outfile import replacing

    schema = _schema(d, rows)
    schema = schema.with_metadata({**schema.metadata, b"quadmfc.sweep_id":
                                   sweep_id(d, all_chunks).encode(),
                                   b"quadmfc.chunk": str(chunk.number).encode()})
    table = pa.Table.from_pylist(rows, schema=schema)
    with replacing(path) as tmp:
        pq.write_table(table, str(tmp))


def _held(folder: Path) -> str:
    """What a parts folder holds, for a message: its sweep and how far it got."""
    try:
        stamp = json.loads((folder / "definition.json").read_text(encoding="utf-8"))
        d = stamp["definition"]
        done = len(list(folder.glob("chunk-*.parquet")))
        flights = sum(len(c) for c in stamp["chunks"])
        over = ", ".join(a["key"] for a in d["axes"]) or "seeds"
        return (f"{done} of {len(stamp['chunks'])} chunks ({flights} flights) of a sweep of "
                f"{d['scenario']!r} over {over} with " + ", ".join(d["controllers"])
                + (" and " + ", ".join(d["sets"]) if d["sets"] else ""))
    except (OSError, ValueError, KeyError, TypeError):
        return "files that are not a quadmfc sweep's partial results"


class Lock:
    """The parts folder's lock: one process writes a sweep's parts at a time (flock on
    ``<out>.parts/lock``, released when the process ends, even by ``kill -9``). Without fcntl
    (not a Unix) there is no lock."""

    def __init__(self, folder: Path):
        self.fd: int | None = None
        try:
            import fcntl
        except ImportError:
            return
        path = folder / LOCK_NAME
        finished = ConfigError(str(folder), "", "another quadmfc has just finished this sweep "
                               "and removed the folder; run the command again if need be")
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except FileNotFoundError:  # the other one removed the folder meanwhile
            raise finished from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            other = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "?"
            os.close(fd)
            raise ConfigError(str(folder), "", f"another quadmfc (pid {other}) is flying this "
                              "sweep into it; wait for it to finish, or choose another "
                              "--out") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # locked a file the other one has removed since
            os.close(fd)
            raise finished
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def prepare(d: Definition, out: Path, all_chunks: Sequence[Chunk]) -> Lock:
    """The parts folder for ``d`` cut in ``all_chunks``, locked for this process: new, or the
    same sweep's to resume; else ConfigError saying what it holds."""
    folder = _parts(out)
    stamp = folder / "definition.json"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ConfigError(str(folder), "", "is a file, not a sweep's partial results folder; "
                          "remove it or choose another --out") from None
    lock = Lock(folder)
    try:
        if stamp.exists():
            if stamp.read_text(encoding="utf-8") != _stamp(d, all_chunks):
                raise ConfigError(str(folder), "", f"holds {_held(folder)}, not this sweep's; "
                                  "remove the folder to discard them, or choose another --out")
        elif any(p.name != LOCK_NAME for p in folder.iterdir()):
            raise ConfigError(str(folder), "", f"holds {_held(folder)}; remove the folder to "
                              "discard them, or choose another --out")
        else:
            from quadmfc.outfile import replacing

            with replacing(stamp) as tmp:
                tmp.write_text(_stamp(d, all_chunks), encoding="utf-8")
    except BaseException:
        lock.release()
        raise
    return lock


def _check_part(path: Path, d: Definition, all_chunks: Sequence[Chunk], c: Chunk) -> None:
    """ConfigError unless ``path`` is chunk ``c`` of this very sweep, with its flights."""
    import pyarrow.parquet as pq

    if not path.is_file():
        raise ConfigError(str(path), "", f"is not a file; remove it to fly chunk {c.number} "
                          "again")
    try:
        meta = pq.read_schema(str(path)).metadata or {}
    except (OSError, ValueError) as err:  # pyarrow's ArrowInvalid is a ValueError
        raise ConfigError(str(path), "", f"cannot be read ({err}); remove it to fly chunk "
                          f"{c.number} again") from None
    held = meta.get(b"quadmfc.chunk", b"?").decode("ascii", "replace")
    if meta.get(b"quadmfc.sweep_id", b"").decode("ascii", "replace") != sweep_id(d, all_chunks):
        raise ConfigError(str(path), "", f"holds chunk {held} of another sweep, not chunk "
                          f"{c.number} of this one; remove it to fly that chunk again")
    if held != str(c.number):
        raise ConfigError(str(path), "", f"holds chunk {held} of this sweep, not chunk "
                          f"{c.number}; remove it to fly chunk {c.number} again")


def pending(d: Definition, out: Path, all_chunks: Sequence[Chunk]) -> list[Chunk]:
    """The chunks not yet written (a resumed sweep skips the others, each checked to be its
    own chunk: else ConfigError naming the file)."""
    todo = []
    for c in all_chunks:
        part = _part(out, c.number)
        if os.path.lexists(part):
            _check_part(part, d, all_chunks, c)
        else:
            todo.append(c)
    return todo


def join(d: Definition, out: Path, all_chunks: Sequence[Chunk]):
    """The parts as one table, rows in plan order; ConfigError if a part is not its chunk or
    a flight is missing or twice."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = []
    for c in all_chunks:
        part = _part(out, c.number)
        _check_part(part, d, all_chunks, c)
        mine = pq.read_table(str(part)).to_pylist()
        if [r["flight"] for r in mine] != [f.index for f in c.flights]:
            raise ConfigError(str(part), "", f"does not hold the flights of chunk {c.number}; "
                              "remove it to fly that chunk again")
        rows += mine
    rows.sort(key=lambda r: r["flight"])
    return pa.Table.from_pylist(rows, schema=_schema(d, rows))


def finish(d: Definition, out: Path, all_chunks: Sequence[Chunk], table=None):
    """Write the joined parts (``table``, else :func:`join`) into ``out`` atomically; then
    remove the parts. An OSError leaves the parts as they were."""
    import pyarrow.parquet as pq

    from quadmfc.outfile import replacing

    table = join(d, out, all_chunks) if table is None else table
    with replacing(out) as tmp:
        pq.write_table(table, str(tmp))
    shutil.rmtree(_parts(out))
    return table


def run_local(d: Definition, out: Path, all_chunks: Sequence[Chunk], todo: Sequence[Chunk],
              nthread: int | None, progress: Callable[[int], None] | None = None) -> None:
    """Fly the chunks in this process, one Batch at a time, each written when done."""
    for c in todo:
        _write_part(_part(out, c.number), d, all_chunks, c, fly_chunk(d, c, nthread))
        if progress is not None:
            progress(len(c.flights))


RAY_CONNECT_TIMEOUT_S = 10.0


def _reachable(address: str) -> None:
    """BackendFailed unless ``host:port`` takes a TCP connection within
    :data:`RAY_CONNECT_TIMEOUT_S` (Ray itself would retry for ever, loudly)."""
    import socket

    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ConfigError("--address", address, "expected HOST:PORT (or auto)")
    try:
        socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT_S).close()
    except (OSError, OverflowError) as err:
        raise BackendFailed(f"--address {address}: cannot reach a Ray cluster there "
                            f"({getattr(err, 'strerror', None) or err}) within "
                            f"{RAY_CONNECT_TIMEOUT_S:g} s") from None


def connect_ray(address: str | None) -> Any:
    """Ray, connected to ``address`` (default RAY_ADDRESS, else a local Ray); ConfigError
    without Ray, BackendFailed if the cluster cannot be reached."""
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address not in (None, "auto", "local"):
        _reachable(address)
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray", "", "needs Ray: pip install \"quadmfc[ray]\"") from None
    if not ray.is_initialized():
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
        except Exception as err:  # noqa: BLE001 - Ray raises many kinds; the user needs one line
            raise BackendFailed(f"--backend ray: cannot start or join Ray: "
                                f"{str(err).strip().splitlines()[0] if str(err) else err!r}"
                                ) from None
    return ray


def run_ray(d: Definition, out: Path, all_chunks: Sequence[Chunk], todo: Sequence[Chunk],
            address: str | None, progress: Callable[[int], None] | None = None) -> None:
    """Fly the chunks as Ray tasks (retried by Ray on failure); the driver writes each chunk's
    rows once, as they arrive. Ray failing (its raylet killed, say) is BackendFailed, the
    chunks written so far kept."""
    ray = connect_ray(address)
    task = ray.remote(max_retries=3)(fly_chunk)
    try:
        running = {task.remote(d, c, 1): c for c in todo}
        while running:
            done, _ = ray.wait(list(running), num_returns=1)
            c = running.pop(done[0])
            part = _part(out, c.number)
            if not part.exists():  # never written twice
                _write_part(part, d, all_chunks, c, ray.get(done[0]))
            if progress is not None:
                progress(len(c.flights))
    except (OSError, KeyboardInterrupt, ConfigError):
        raise
    except Exception as err:  # noqa: BLE001 - a Ray failure, of one of its many kinds
        first = str(err).strip().splitlines()[0] if str(err).strip() else repr(err)
        raise BackendFailed(f"--backend ray: {type(err).__name__}: {first}") from None


def run(d: Definition, out: Path, backend: str = "local",
        memory_bytes: int = DEFAULT_MEMORY_BYTES, chunk_flights: int | None = None,
        address: str | None = None, progress: Callable[[int], None] | None = None):
    """Plan, fly (``local`` or ``ray``) and join the sweep into ``out``, resuming its parts if
    any; returns the table. The CLI, the report and the benchmark all fly this way."""
    all_chunks = plan_chunks(d, memory_bytes, chunk_flights)
    lock = prepare(d, out, all_chunks)
    try:
        todo = pending(d, out, all_chunks)
        if backend == "ray":
            run_ray(d, out, all_chunks, todo, address, progress)
        else:
            run_local(d, out, all_chunks, todo, None, progress)
        return finish(d, out, all_chunks)
    finally:
        lock.release()


def plan_chunks(d: Definition, memory_bytes: int, chunk_flights: int | None = None,
                loader: Callable | None = None) -> list[Chunk]:
    """The chunks of ``d`` for a process of ``memory_bytes`` (see :func:`flight_budget`), cut
    to ``chunk_flights`` flights at most if given: they depend on these alone."""
    out = chunks(d, flight_budget(memory_bytes), loader)
    return rechunk(out, chunk_flights) if chunk_flights else out


# --- summary ------------------------------------------------------------------------------------


def replicates(d: Definition) -> str:
    """What a summary entry's flights are replicates of its grid point over."""
    rand = [ax.key for ax in d.axes if ax.kind != "grid"]
    what = [f"{d.seeds} seed" + "s" * (d.seeds > 1)] if d.seeds > 1 or not rand else []
    if rand:
        what.append(f"{d.samples or DEFAULT_SAMPLES} random draws of " + ", ".join(rand))
    return " x ".join(what)


def _law(ax: Axis) -> str:
    return f"random {ax.kind}:" + (",".join(map(value_text, ax.args)) if ax.kind == "choice"
                                   else ":".join(f"{a:g}" for a in ax.args))


def summary(table, metric_names: Sequence[str], resamples: int = 1000, rng_seed: int = 0,
            identical_seeds: bool = False) -> list[dict[str, Any]]:
    """One entry per controller and grid point, in plan order: ``point`` (every swept key: a
    grid key its value, a random key its law), ``replicates`` (what the entry's flights
    replicate: seeds, random draws), ``count``, ``failure_rate`` (flights that did not fly the
    whole scenario), ``flagged_rate`` (flew it in a sustained oscillation: their metrics count)
    and per metric (``name.axis``) :func:`stats` over the flights that flew the whole scenario.
    ``identical_seeds``: the scenario has no random stream, so its seeds fly the same flight
    (said in ``replicates``). The definition is read from the table's metadata."""
    from quadmfc.flightlog import Status

    d = json.loads(table.schema.metadata[b"quadmfc.sweep"])
    axes = [Axis(a["key"], a["kind"], tuple(a["values"]), tuple(a["args"])) for a in d["axes"]]
    defn = Definition(**{**d, "axes": tuple(axes), "sets": tuple(d["sets"]),
                         "controllers": tuple(d["controllers"]), "metrics": tuple(d["metrics"])})
    what = replicates(defn)
    if identical_seeds and defn.seeds > 1:
        what += " (the scenario has no random stream: its seeds fly identical flights)"
    grid = [ax.key for ax in axes if ax.kind == "grid"]
    laws = {ax.key: _law(ax) for ax in axes if ax.kind != "grid"}
    rows = table.to_pylist()
    entries: dict[tuple[str, int], list[dict]] = {}
    for r in rows:
        entries.setdefault((r["controller"], r["point"]), []).append(r)
    out = []
    for (c, _), mine in entries.items():
        status = [Status(r["status"], 0.0, "") for r in mine]
        done = [r for r, st in zip(mine, status, strict=True) if st.completed]
        flagged = sum(st.flagged for st in status)
        entry: dict[str, Any] = {
            "controller": c, "point": {**{k: mine[0][k] for k in grid}, **laws},
            "replicates": what, "count": len(mine),
            "failure_rate": 1 - len(done) / len(mine), "flagged_rate": flagged / len(mine)}
        for m in metric_names:
            col = m.replace(".", "_")
            v = np.array([r[col] for r in done if r.get(col) is not None], dtype=float)
            entry[m] = stats(v, resamples, rng_seed)
        out.append(entry)
    return out


def stats(v: np.ndarray, resamples: int = 1000, rng_seed: int = 0) -> dict[str, Any]:
    """``n`` values, their mean with its 95 % bootstrap interval (``resamples`` resamples; None
    from fewer than 2 values, ``ci_note`` says so), median, p95 and worst (the value of largest
    magnitude) of ``v``; all None for no values."""
    keys = ("mean", "ci_low", "ci_high", "median", "p95", "worst")
    if v.size == 0:
        return {"n": 0, **{k: None for k in keys}, "ci_note": "no values"}
    out: dict[str, Any] = {"n": int(v.size), "mean": float(v.mean()), "ci_low": None,
                           "ci_high": None, "median": float(np.median(v)),
                           "p95": float(np.quantile(v, 0.95)),
                           "worst": float(v[np.argmax(np.abs(v))]), "ci_note": None}
    if v.size < 2:
        out["ci_note"] = "one replicate: no interval"
        return out
    rng = np.random.default_rng(rng_seed)
    means = v[rng.integers(0, v.size, (resamples, v.size))].mean(axis=1)
    lo, hi = np.quantile(means, [0.025, 0.975])
    out["ci_low"], out["ci_high"] = float(lo), float(hi)
    return out


def worst(table, metric: str, k: int) -> dict[str, list[int]]:
    """Per controller, the ``k`` worst flights' indices: those that did not fly the whole
    scenario first, then the flagged, then the largest magnitude of ``metric`` (``name.axis``)."""
    from quadmfc.flightlog import Status

    col = metric.replace(".", "_")
    out: dict[str, list[int]] = {}
    rows = table.to_pylist()
    for c in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == c]
        mine.sort(key=lambda r: (Status(r["status"], 0.0, "").completed, r["status"] == "ok",
                                 -(abs(r[col]) if r.get(col) is not None else math.inf)))
        out[c] = [r["flight"] for r in mine[:k]]
    return out


def iter_flights(d: Definition, indices: Sequence[int]) -> Iterator:
    """Fly the flights of ``indices`` alone, each a full :class:`FlightLog` (for recordings)."""
    from quadmfc import sim

    loader = Loader(d)
    flights = {f.index: f for f in plan(d, loader(()))}
    for i in indices:
        f = flights[i]
        yield f, sim.fly_flights([dataclasses.replace(loader(f.point), seed=f.seed)],
                                 f.controller)
