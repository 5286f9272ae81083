"""Sweeps: populations of flights over a scenario's keys, in batches, to one Parquet file.

A sweep is defined by :class:`Definition`: the scenario (a bundled name or a file, with
``--set`` overrides), the controllers, and its axes:

- ``grid``: ``KEY=START:STOP:COUNT`` (COUNT values from START to STOP inclusive, to 12
  significant digits; integers if START and STOP are and the step is whole) or
  ``KEY=[v1, v2, ...]`` (TOML values);
- ``random``: ``KEY=uniform:LO:HI``, ``normal:MEAN:STD``, ``loguniform:LO:HI`` or
  ``choice:A,B,...``, ``samples`` draws of all random keys jointly, independent or by Latin
  hypercube (``lhs``), from the sweep's own ``rng_seed``;
- ``seeds``: each point flown with seeds ``scenario.seed + 0 .. seeds - 1``.

Grid axes and the random draws combine as a product (``combine = "product"``) or are zipped
(``"zip"``: every axis the same length); seeds multiply either way. Every flight is one row, in
plan order: controller, then point, then seed.

Flights that differ only in per-flight keys (:mod:`quadmfc.population`) fly in one
``mujoco.batch.Batch``; the others split into groups automatically. Each group runs in chunks
sized to the memory budget, and each finished chunk is written to ``<out>.parts/`` at once, so a
rerun of the same sweep after a crash or Ctrl-C continues from the last complete chunk and
gives the same file. The file holds a row per flight with every swept key (named as the key,
units in the name), the seed, the status, the end time and every metric per axis
(``<metric>_<axis>``, unit in the field's metadata), and the definition and versions in its
schema metadata.
"""

import dataclasses
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadmfc import metrics, population, scenario
from quadmfc.schema import ConfigError, value_text
from quadmfc.versions import versions

DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")
DEFAULT_MEMORY_BYTES = 1 << 30
PARTS_SUFFIX = ".parts"
MAX_CHUNK = 1000  # flights per batch at the most, whatever the budget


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
    axes = [parse_grid(f"{k}={v if isinstance(v, str) else value_text(v)}", source)
            for k, v in table.get("grid", {}).items()]
    axes += [parse_random(f"{k}={v}", source) for k, v in table.get("random", {}).items()]
    out: dict[str, Any] = {"axes": tuple(axes)}
    for k in ("samples", "seeds", "rng_seed"):
        if k in table:
            if not isinstance(table[k], int) or isinstance(table[k], bool) or table[k] < 0:
                raise _bad(source, f"sweep.{k}", f"got {table[k]!r}, expected an integer >= 0")
            out[k] = table[k]
    if "lhs" in table:
        out["lhs"] = bool(table["lhs"])
    if "combine" in table:
        out["combine"] = table["combine"]
    if "metrics" in table:
        out["metrics"] = tuple(table["metrics"])
    return out


# --- planning -----------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Flight:
    """One row: its index in plan order, controller, swept values and seed."""

    index: int
    controller: str
    point: tuple[tuple[str, Any], ...]
    seed: int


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
    samples = d.samples or (10 if rand else 0)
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


def plan(d: Definition, base: scenario.Scenario) -> list[Flight]:
    """Every flight of the sweep, in plan order: controller, point, seed."""
    pts = points(d)
    out = []
    for c in d.controllers:
        for p in pts:
            for j in range(d.seeds):
                out.append(Flight(len(out), c, tuple(p.items()), base.seed + j))
    return out


class _Loader:
    """Scenarios of points, each loaded and validated once (from the file's own text)."""

    def __init__(self, d: Definition, folder: Path):
        name = Path(d.scenario).name if d.scenario.endswith(".toml") else f"{d.scenario}.toml"
        self.path = folder / name
        self.path.write_text(d.scenario_text, encoding="utf-8")
        self.d = d
        self._cache: dict[tuple, scenario.Scenario] = {}

    def __call__(self, point: tuple[tuple[str, Any], ...]) -> scenario.Scenario:
        if point not in self._cache:
            sets = [*self.d.sets, *(f"{k}={value_text(v)}" for k, v in point)]
            s = scenario.load(str(self.path), sets)
            self._cache[point] = dataclasses.replace(s, name=_stem(self.d.scenario))
        return self._cache[point]


def _stem(name: str) -> str:
    return Path(name).stem if name.endswith(".toml") else name


@dataclasses.dataclass(frozen=True)
class Chunk:
    """Flights that fly in one batch (same controller, same structure)."""

    number: int
    group: int
    controller: str
    flights: tuple[Flight, ...]


def resident_bytes() -> int:
    """This process's resident memory now, bytes (0 if unknown)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def flight_budget(total_bytes: int) -> int:
    """The bytes the flights of a batch may take when the whole process may take
    ``total_bytes``: what it holds already (the libraries, about 0.3 GB) is taken off."""
    return max(total_bytes - resident_bytes(), 64 << 20)


def chunks(d: Definition, loader: Callable, memory_bytes: int) -> list[Chunk]:
    """The plan as chunks: grouped by controller and structure, each batch's flights within
    ``memory_bytes`` (see :func:`flight_budget`)."""
    base = loader(())
    groups: dict[tuple[str, str], list[Flight]] = {}
    for f in plan(d, base):
        s = loader(f.point)
        groups.setdefault((f.controller, population.structure(s)), []).append(f)
    structures = list(dict.fromkeys(k[1] for k in groups))
    out = []
    for (controller, shape), flights in groups.items():
        size = max(1, min(MAX_CHUNK, memory_bytes // flight_bytes(loader(flights[0].point))))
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


def flight_bytes(s: scenario.Scenario) -> int:
    """A flight's memory while its chunk flies: its log (about 130 floats a tick, 8 B each),
    its MuJoCo data (about 0.2 MB) and the metrics' copies (half the log again)."""
    ticks = int(round(s.duration_s * s.rates.position_hz))
    return int(ticks * 130 * 8 * 1.5) + 200_000


# --- flying -------------------------------------------------------------------------------------


def _rows(chunk: Chunk, log, keys: Sequence[str]) -> list[dict[str, Any]]:
    out = []
    for i, f in enumerate(chunk.flights):
        st = log.status[i]
        row: dict[str, Any] = {"flight": f.index, "controller": f.controller, "kind": log.kind,
                               "group": chunk.group, "seed": f.seed}
        point = dict(f.point)
        for k in keys:
            row[k] = point.get(k)
        row.update({"status": st.code, "status_message": st.message, "end_time_s": st.t_s})
        for name, per_axis in metrics.compute(log, i).items():
            for axis, v in per_axis.items():
                row[f"{name}_{axis}"] = v
        out.append(row)
    return out


def fly_chunk(d: Definition, chunk: Chunk, nthread: int | None = None,
              progress: Callable[[float], None] | None = None) -> list[dict[str, Any]]:
    """Fly one chunk (anywhere: a Ray worker calls this too) and return its rows."""
    from quadmfc import sim

    with tempfile.TemporaryDirectory(prefix="quadmfc-sweep-") as folder:
        loader = _Loader(d, Path(folder))
        flights = [dataclasses.replace(loader(f.point), seed=f.seed) for f in chunk.flights]
        log = sim.fly_flights(flights, chunk.controller, nthread=nthread, progress=progress)
    return _rows(chunk, log, [ax.key for ax in d.axes])


# --- output -------------------------------------------------------------------------------------


def _schema(d: Definition, rows: list[dict[str, Any]]):
    import pyarrow as pa

    from quadmfc.metrics import UNITS

    fields = []
    for name in rows[0]:
        values = [r[name] for r in rows if r[name] is not None]
        if name in ("flight", "group", "seed"):
            tp = pa.int64()
        elif name in ("controller", "kind", "status", "status_message") or (
                values and all(isinstance(v, str) for v in values)):
            tp = pa.string()
        elif values and all(isinstance(v, bool) for v in values):
            tp = pa.bool_()
        else:
            tp = pa.float64()
        unit = ""
        metric = name.rsplit("_", 1)[0]
        if metric in UNITS:
            unit = UNITS[metric]
        elif name == "end_time_s":
            unit = "s"
        fields.append(pa.field(name, tp, metadata={"unit": unit}))
    return pa.schema(fields, metadata={"quadmfc.sweep": d.to_json(),
                                       "quadmfc.versions": json.dumps(versions())})


def _write_part(path: Path, d: Definition, rows: list[dict[str, Any]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from quadmfc.outfile import replacing

    table = pa.Table.from_pylist(rows, schema=_schema(d, rows))
    with replacing(path) as tmp:
        pq.write_table(table, str(tmp))


def _parts(out: Path) -> Path:
    return out.with_name(out.name + PARTS_SUFFIX)


def _part(out: Path, number: int) -> Path:
    return _parts(out) / f"chunk-{number:06d}.parquet"


def _stamp(d: Definition, all_chunks: Sequence[Chunk]) -> str:
    return json.dumps({"definition": json.loads(d.to_json()),
                       "chunks": [[f.index for f in c.flights] for c in all_chunks]})


def prepare(d: Definition, out: Path, all_chunks: Sequence[Chunk]) -> None:
    """The parts folder for ``d`` cut in ``all_chunks``: new, or the same sweep's to resume;
    else ConfigError."""
    folder = _parts(out)
    stamp = folder / "definition.json"
    if folder.exists():
        if not stamp.exists() or stamp.read_text(encoding="utf-8") != _stamp(d, all_chunks):
            raise ConfigError(str(folder), "", "holds another sweep's partial results; remove "
                              "it or choose another --out")
        return
    folder.mkdir(parents=True)
    stamp.write_text(_stamp(d, all_chunks), encoding="utf-8")


def pending(d: Definition, out: Path, all_chunks: Sequence[Chunk]) -> list[Chunk]:
    """The chunks not yet written (a resumed sweep skips the others)."""
    return [c for c in all_chunks if not _part(out, c.number).exists()]


def finish(d: Definition, out: Path, all_chunks: Sequence[Chunk]):
    """Join the parts into ``out`` (rows in plan order), atomically; remove the parts."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from quadmfc.outfile import replacing

    rows = []
    for c in all_chunks:
        rows += pq.read_table(_part(out, c.number)).to_pylist()
    rows.sort(key=lambda r: r["flight"])
    table = pa.Table.from_pylist(rows, schema=_schema(d, rows))
    with replacing(out) as tmp:
        pq.write_table(table, str(tmp))
    shutil.rmtree(_parts(out))
    return table


def run_local(d: Definition, out: Path, todo: Sequence[Chunk], nthread: int | None,
              progress: Callable[[int], None] | None = None) -> None:
    """Fly the chunks in this process, one Batch at a time, each written when done."""
    for c in todo:
        _write_part(_part(out, c.number), d, fly_chunk(d, c, nthread))
        if progress is not None:
            progress(len(c.flights))


def run_ray(d: Definition, out: Path, todo: Sequence[Chunk], address: str | None,
            progress: Callable[[int], None] | None = None) -> None:
    """Fly the chunks as Ray tasks (retried by Ray on failure); the driver writes each chunk's
    rows once, as they arrive."""
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray", "", "needs Ray: pip install \"quadmfc[ray]\"") from None
    address = address or os.environ.get("RAY_ADDRESS") or None
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    task = ray.remote(max_retries=3)(fly_chunk)
    running = {task.remote(d, c, 1): c for c in todo}
    while running:
        done, _ = ray.wait(list(running), num_returns=1)
        c = running.pop(done[0])
        part = _part(out, c.number)
        if not part.exists():  # never written twice
            _write_part(part, d, ray.get(done[0]))
        if progress is not None:
            progress(len(c.flights))


# --- summary ------------------------------------------------------------------------------------


def summary(table, metric_names: Sequence[str], resamples: int = 1000,
            rng_seed: int = 0) -> list[dict[str, Any]]:
    """Per controller and group: count, failure rate, and per metric (``name.axis``) mean with a
    95 % bootstrap interval (``resamples`` resamples of the flights), median, p95 and worst
    (the value of largest magnitude: a signed error's worst is its largest deviation) over the
    flights that flew the whole scenario."""
    rows = table.to_pylist()
    groups = sorted({r["group"] for r in rows})
    out = []
    for c in dict.fromkeys(r["controller"] for r in rows):
        for g in groups:
            mine = [r for r in rows if r["controller"] == c and r["group"] == g]
            if not mine:
                continue
            ok = [r for r in mine if r["status"] == "ok"]
            entry: dict[str, Any] = {"controller": c, "group": g, "count": len(mine),
                                     "failure_rate": 1 - len(ok) / len(mine)}
            for m in metric_names:
                col = m.replace(".", "_")
                v = np.array([r[col] for r in ok if r.get(col) is not None], dtype=float)
                entry[m] = stats(v, resamples, rng_seed)
            out.append(entry)
    return out


def stats(v: np.ndarray, resamples: int = 1000, rng_seed: int = 0) -> dict[str, float | None]:
    """Mean with its 95 % bootstrap interval (``resamples`` resamples), median, p95 and worst
    (the value of largest magnitude) of ``v``; all None for no values."""
    if v.size == 0:
        return {k: None for k in ("mean", "ci_low", "ci_high", "median", "p95", "worst")}
    rng = np.random.default_rng(rng_seed)
    means = v[rng.integers(0, v.size, (resamples, v.size))].mean(axis=1)
    lo, hi = np.quantile(means, [0.025, 0.975])
    return {"mean": float(v.mean()), "ci_low": float(lo), "ci_high": float(hi),
            "median": float(np.median(v)), "p95": float(np.quantile(v, 0.95)),
            "worst": float(v[np.argmax(np.abs(v))])}


def worst(table, metric: str, k: int) -> dict[str, list[int]]:
    """Per controller, the ``k`` worst flights' indices: failures first, then the largest
    magnitude of ``metric`` (``name.axis``)."""
    col = metric.replace(".", "_")
    out: dict[str, list[int]] = {}
    rows = table.to_pylist()
    for c in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == c]
        mine.sort(key=lambda r: (r["status"] == "ok", -(abs(r[col]) if r[col] is not None
                                                         else math.inf)))
        out[c] = [r["flight"] for r in mine[:k]]
    return out


def iter_flights(d: Definition, indices: Sequence[int]) -> Iterator:
    """Fly the flights of ``indices`` alone, each a full :class:`FlightLog` (for recordings)."""
    from quadmfc import sim

    with tempfile.TemporaryDirectory(prefix="quadmfc-sweep-") as folder:
        loader = _Loader(d, Path(folder))
        flights = {f.index: f for f in plan(d, loader(()))}
        for i in indices:
            f = flights[i]
            yield f, sim.fly_flights([dataclasses.replace(loader(f.point), seed=f.seed)],
                                     f.controller)
