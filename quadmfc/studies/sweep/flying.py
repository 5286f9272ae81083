"""Flying a sweep: each chunk in one batch, its rows written at once to ``<out>.parts/``
(stamped with its sweep and chunk, one process at a time: a lock), here or on Ray, then joined
into the one Parquet file. :func:`run` is the one call that plans, flies and joins: the report
and ``quadmfc sweep`` fly this way (the command plans first, to check the memory, and says the
resume and each failure in its own words); the benchmark times :func:`run_local`, the flying
alone."""

import dataclasses
import hashlib
import json
import os
import shutil
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from quadmfc.outputs import metrics
from quadmfc.schema import ConfigError
from quadmfc.studies.sweep.planning import Chunk, Loader, plan, plan_chunks
from quadmfc.studies.sweep.spec import Definition
from quadmfc.versions import FORMAT, versions

DEFAULT_MEMORY_BYTES = 1 << 30
PARTS_SUFFIX = ".parts"
LOCK_NAME = "lock"


def _rows(d: Definition, chunk: Chunk, log) -> list[dict[str, Any]]:
    """The chunk's rows. A flight whose metrics cannot be computed keeps its row, without
    metrics, its ``metrics_error`` saying why (the chunk and the sweep go on)."""
    axes = [ax for ax in d.axes if ax.key != "seed"]  # a seed axis: its seeds are flown
    out = []
    for i, f in enumerate(chunk.flights):
        st = log.status[i]
        row: dict[str, Any] = {"flight": f.index, "controller": f.controller, "kind": log.kind,
                               "group": chunk.group, "point": f.grid, "seed": f.seed}
        point = dict(f.point)
        for ax in axes:
            row[ax.key] = ax.column(point.get(ax.key))
        row.update({"status": st.code, "status_message": st.message, "end_time_s": st.t_s,
                    "metrics_error": None, "engine": log.engine})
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
    from quadmfc.flight import sim

    loader = Loader(d)
    flights = [dataclasses.replace(loader(f.point), seed=f.seed) for f in chunk.flights]
    log = sim.fly_flights(flights, chunk.controller, nthread=nthread, progress=progress)
    return _rows(d, chunk, log)


class BackendFailed(Exception):
    """The backend (Ray) failed or could not be reached: one line for the user."""


def table_schema(d: Definition, rows: list[dict[str, Any]]):
    import pyarrow as pa

    from quadmfc.outputs.metrics import UNITS

    fields = []
    names = dict.fromkeys(k for r in rows for k in r)  # a group may have metrics others lack
    for name in names:
        values = [r[name] for r in rows if r.get(name) is not None]
        if name in ("flight", "group", "point", "seed"):
            tp = pa.int64()
        elif name in ("controller", "kind", "status", "status_message", "metrics_error",
                      "engine") or (values and all(isinstance(v, str) for v in values)):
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

    from quadmfc.outputs.outfile import replacing

    schema = table_schema(d, rows)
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
            from quadmfc.outputs.outfile import replacing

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
    return pa.Table.from_pylist(rows, schema=table_schema(d, rows))


def finish(d: Definition, out: Path, all_chunks: Sequence[Chunk], table=None):
    """Write the joined parts (``table``, else :func:`join`) into ``out`` atomically; then
    remove the parts. An OSError leaves the parts as they were."""
    import pyarrow.parquet as pq

    from quadmfc.outputs.outfile import replacing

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
        address: str | None = None, progress: Callable[[int], None] | None = None,
        all_chunks: Sequence[Chunk] | None = None,
        started: Callable[[int, int], None] | None = None):
    """Plan, fly (``local`` or ``ray``) and join the sweep into ``out``, resuming its parts if
    any; returns the table. ``all_chunks``: the plan if the caller made it already
    (:func:`plan_chunks` of the same arguments); ``started(total, left)`` is called once the
    parts folder is locked, before any flight, with the plan's flights and those left to fly;
    ``progress(flights)`` after each chunk. A failure leaves the chunks written so far in
    ``<out>.parts`` (an OSError of the final write: every chunk is there, :func:`join` reads
    them)."""
    if all_chunks is None:
        all_chunks = plan_chunks(d, memory_bytes, chunk_flights)
    lock = prepare(d, out, all_chunks)
    try:
        todo = pending(d, out, all_chunks)
        if started is not None:
            started(sum(len(c.flights) for c in all_chunks), sum(len(c.flights) for c in todo))
        if backend == "ray":
            run_ray(d, out, all_chunks, todo, address, progress)
        else:
            run_local(d, out, all_chunks, todo, None, progress)
        return finish(d, out, all_chunks)
    finally:
        lock.release()


def iter_flights(d: Definition, indices: Sequence[int]) -> Iterator:
    """Fly the flights of ``indices`` alone, each a full :class:`FlightLog` (for recordings)."""
    from quadmfc.flight import sim

    loader = Loader(d)
    flights = {f.index: f for f in plan(d, loader(()))}
    for i in indices:
        f = flights[i]
        yield f, sim.fly_flights([dataclasses.replace(loader(f.point), seed=f.seed)],
                                 f.controller)
