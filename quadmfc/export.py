"""Flight logs as one long table: a row per flight per position tick, Parquet or CSV.

Every flight of every log is written; the rows of a flight are in time order, flights follow one
another, logs in the order given. Shared arrays (time, reference, disturbance) are repeated for
each flight. After a flight ended early its rows are NaN (``saturated`` false), exactly as in the
:class:`~quadmfc.flightlog.FlightLog`; its ``status`` says why.

The columns come from the signals' declarations (:mod:`quadmfc.signals`): ``described(logs)``
lists every one with its unit and meaning; a Parquet file also carries them as field metadata
(``unit``, ``doc``). CSV: floats are written
with the shortest text that reads back to the same double, NaN as ``nan``, booleans as
``true``/``false``. pyarrow writes both formats and is imported only when :func:`export` runs.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadmfc.flightlog import FlightLog
from quadmfc.outfile import format_of, replacing
from quadmfc.signals import DERIVED, LOGGED, Signal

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
    Column("status", "", "how the flight ended: ok, diverged, flipped, crashed, interrupted"),
    Column("seed", "", "seed of the flight's measurement noise"),
    Column("payload_mass_kg", "kg", "extra payload of the flight"),
    Column("scenario", "", "name of the scenario flown"),
)


def signals(logs: Sequence[FlightLog]) -> tuple[Signal, ...]:
    """The signals of the table: the logged ones, every controller's diagnostics (NaN for a log
    without them), the derived ones."""
    out = {s.name: s for s in LOGGED}
    for log in logs:
        out.update({s.name: s for s in log.signals if s.name not in out})
    out.update({s.name: s for s in DERIVED})
    return tuple(out.values())


def described(logs: Sequence[FlightLog] = ()) -> list[Column]:
    """Every column of the table for ``logs`` with its unit and meaning, in table order (with no
    logs: the columns every table has)."""
    sigs = signals(logs) if logs else LOGGED + DERIVED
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


def to_arrow(logs: Sequence[FlightLog]) -> Any:
    """The logs as one ``pyarrow.Table`` of :func:`columns`, unit metadata on each field."""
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
                        for c in cols])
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


def export(logs: Sequence[FlightLog], path: Path) -> Path:
    """Write every flight of ``logs`` as one long table to ``path``: Parquet (``.parquet``) or
    CSV (``.csv``), else ValueError. Written to a temporary file beside ``path`` and moved into
    place, so a reader never sees half a file. Returns ``path``."""
    path = Path(path)
    fmt = format_of(path, FORMATS, "export to")
    table = to_arrow(logs)
    with replacing(path) as tmp:
        if fmt == "parquet":
            import pyarrow.parquet as pq

            pq.write_table(table, str(tmp))
        else:
            import pyarrow.csv as pcsv

            pcsv.write_csv(table, str(tmp))
    return path
