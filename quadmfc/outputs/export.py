"""Flight logs as one long table: a row per flight per position tick, Parquet or CSV.

Every flight of every log is written; the rows of a flight are in time order, flights follow one
another, logs in the order given. Shared arrays (time, reference, disturbance) are repeated for
each flight. After a flight ended early its rows are NaN (``saturated`` false), exactly as in the
:class:`~quadmfc.flight.flightlog.FlightLog`; its ``status`` says why.

The columns come from the signals' declarations (:mod:`quadmfc.flight.signals`): ``described(logs)``
lists every one with its unit and meaning; a Parquet file also carries them as field metadata
(``unit``, ``doc``). CSV: floats are written
with the shortest text that reads back to the same double, NaN as ``nan``, booleans as
``true``/``false``. pyarrow writes both formats and is imported only when :func:`export` runs.

Provenance (:func:`provenance`): a Parquet file's schema metadata holds ``quadmfc.format``
(:data:`quadmfc.versions.FORMAT`), ``quadmfc.scenario`` (the resolved scenario of the first
flight, as TOML that ``quadmfc run`` accepts; the flights of a log differ from it only in the
per-flight columns, seed and payload), ``quadmfc.overrides`` (JSON: the ``--set`` strings the
scenario was loaded with), ``quadmfc.versions`` (JSON: :func:`quadmfc.versions.versions`) and
``quadmfc.engine`` (JSON: the path that flew each flight, ``numba`` or ``numpy``, in table order).
A CSV file has the same keys in a sidecar ``<file>.csv.json`` (a comment line would break
plain CSV readers), their values as JSON (``"quadmfc.format": 1``), with ``columns``: each
column's name, unit and meaning, written before the CSV itself and removed if the CSV then
fails.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadmfc.flight.flightlog import FlightLog
from quadmfc.flight.signals import DERIVED, LOGGED, Signal
from quadmfc.outputs.outfile import format_of, replacing
from quadmfc.versions import FORMAT, versions
from quadmfc.world import builtin_signals

FORMATS = {".parquet": "parquet", ".csv": "csv"}


@dataclass(frozen=True)
class Column:
    name: str
    unit: str  # "" for none
    doc: str


HEAD: tuple[Column, ...] = (
    Column("controller", "", "position controller of the log (its name in the scenario)"),
    Column("kind", "", "what flew: a built-in controller's name or an import path"),
    Column("flight", "", "index of the flight within its log (0 .. n-1)"),
)
TAIL: tuple[Column, ...] = (
    Column("status", "", "how the flight ended: ok, oscillating (flew to the end in a sustained "
           "oscillation), no_takeoff, controller_error, diverged, flipped, crashed, "
           "interrupted"),
    Column("seed", "", "seed of the flight's measurement noise"),
    Column("payload_mass_kg", "kg", "extra payload of the flight"),
    Column("scenario", "", "name of the scenario flown"),
)


def signals(logs: Sequence[FlightLog]) -> tuple[Signal, ...]:
    """The signals of the table: the logged ones, every controller's diagnostics (NaN for a log
    without them), the derived ones."""
    out = {s.name: s for s in (*LOGGED, *builtin_signals())}
    for log in logs:
        out.update({s.name: s for s in log.signals if s.name not in out})
    out.update({s.name: s for s in DERIVED})
    return tuple(out.values())


def described(logs: Sequence[FlightLog] = ()) -> list[Column]:
    """Every column of the table for ``logs`` with its unit and meaning, in table order (with no
    logs: the columns every table has)."""
    sigs = signals(logs) if logs else (*LOGGED, *builtin_signals(), *DERIVED)
    body = [Column(name, sig.unit, sig.doc) for sig in sigs for name in sig.columns]
    return [*HEAD, *body, *TAIL]


def columns(logs: Sequence[FlightLog] = ()) -> list[str]:
    """The column names of the table for ``logs``, in table order (see :func:`described`)."""
    return [c.name for c in described(logs)]


def _pyarrow() -> Any:
    try:
        import pyarrow
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError("exporting flight logs needs pyarrow: pip install pyarrow") from err
    return pyarrow


def provenance(logs: Sequence[FlightLog], overrides: Sequence[str] = ()) -> dict[str, str]:
    """What the table was made from, as the file's metadata (see the module's doc)."""
    import json

    from quadmfc.scenario import dump

    return {"quadmfc.format": str(FORMAT), "quadmfc.scenario": dump(logs[0].scenario),
            "quadmfc.overrides": json.dumps(list(overrides)),
            "quadmfc.versions": json.dumps(versions()),
            # the path that flew each flight (quadmfc.flight.engine), in table order
            "quadmfc.engine": json.dumps([log.engine for log in logs for _ in log.flights])}


def to_arrow(logs: Sequence[FlightLog], overrides: Sequence[str] = ()) -> Any:
    """The logs as one ``pyarrow.Table`` of :func:`columns`, unit metadata on each field and
    :func:`provenance` on the schema."""
    if not logs:
        raise ValueError("no flight logs to export")
    pa = _pyarrow()
    sigs = signals(logs)
    cols = described(logs)
    types = {c.name: pa.float64() for c in cols}
    types.update({c: pa.string() for c in ("controller", "kind", "status", "scenario")})
    types.update({c: pa.int64() for c in ("flight", "seed")})
    types.update({name: pa.bool_() for sig in sigs if sig.kind == "bool" for name in sig.columns})
    schema = pa.schema([pa.field(c.name, types[c.name], metadata={"unit": c.unit, "doc": c.doc})
                        for c in cols], metadata=provenance(logs, overrides))
    tables = []
    for log in logs:
        n, k = log.n, len(log.t)
        data: dict[str, Any] = {
            "controller": pa.repeat(pa.scalar(log.controller, pa.string()), n * k),
            "kind": pa.repeat(pa.scalar(log.kind, pa.string()), n * k),
            "flight": np.repeat(np.arange(n, dtype=np.int64), k),
        }
        for sig in sigs:
            width = len(sig.columns)
            if log.has(sig.name):
                values = getattr(log, sig.name)
                if sig.shared:
                    values = np.broadcast_to(values, (n, *values.shape))
                values = np.asarray(values).reshape(n * k, width)
            else:
                values = np.full((n * k, width), np.nan)
            for j, name in enumerate(sig.columns):
                data[name] = np.ascontiguousarray(values[:, j])
        data["status"] = pa.array(
            np.repeat(np.array([s.code for s in log.status], dtype=object), k), pa.string()
        )
        data["seed"] = np.repeat(np.asarray(log.seeds, dtype=np.int64), k)
        data["payload_mass_kg"] = np.repeat(np.asarray(log.payload_mass_kg, dtype=np.float64), k)
        data["scenario"] = pa.repeat(pa.scalar(log.scenario.name, pa.string()), n * k)
        tables.append(pa.table([data[c.name] for c in cols], schema=schema))
    return pa.concat_tables(tables)


def sidecar(path: Path) -> Path:
    """The CSV export's metadata file: ``x.csv.json`` beside ``x.csv``."""
    path = Path(path)
    return path.with_name(path.name + ".json")


def export(logs: Sequence[FlightLog], path: Path, overrides: Sequence[str] = ()) -> Path:
    """Write every flight of ``logs`` as one long table to ``path``: Parquet (``.parquet``) or
    CSV (``.csv``, and its :func:`sidecar`), else ValueError; ``overrides``: the ``--set``
    strings the scenario was loaded with. Written to a temporary file beside ``path`` and moved
    into place, so a reader never sees half a file. Returns ``path``."""
    path = Path(path)
    fmt = format_of(path, FORMATS, "export to")
    table = to_arrow(logs, overrides)
    if fmt == "csv":  # the sidecar first: a CSV on disk always has the metadata it was made with
        import json

        # the same keys, their JSON values as JSON (the format a number, not text)
        meta: dict[str, Any] = {k: v if k == "quadmfc.scenario" else json.loads(v)
                                for k, v in provenance(logs, overrides).items()}
        meta["columns"] = [vars(c) for c in described(logs)]
        with replacing(sidecar(path)) as tmp:
            tmp.write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
    try:
        with replacing(path) as tmp:
            if fmt == "parquet":
                import pyarrow.parquet as pq

                pq.write_table(table, str(tmp))
            else:
                import pyarrow.csv as pcsv

                pcsv.write_csv(table, str(tmp))
    except BaseException:
        if fmt == "csv":  # the CSV left (an older one, or none) is not the sidecar's
            sidecar(path).unlink(missing_ok=True)
        raise
    return path
