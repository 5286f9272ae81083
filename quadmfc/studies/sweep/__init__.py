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
Flights that differ only in per-flight keys (:mod:`quadmfc.flight.population`) fly in one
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

The modules, each findable from its name: :mod:`~quadmfc.studies.sweep.spec` (the axes, the
definition, their parsing), :mod:`~quadmfc.studies.sweep.planning` (points, flights, chunks),
:mod:`~quadmfc.studies.sweep.flying` (the batches, the parts folder and its lock, the local and Ray
backends, the join, and :func:`run`, the one entry that plans, flies and joins), and
:mod:`~quadmfc.studies.sweep.statistics` (the summary per point, the worst flights). Every public
name is here too: ``from quadmfc import sweep; sweep.run(definition, out)``.
"""

from quadmfc.studies.sweep.flying import (
    DEFAULT_MEMORY_BYTES,
    LOCK_NAME,
    PARTS_SUFFIX,
    RAY_CONNECT_TIMEOUT_S,
    BackendFailed,
    Lock,
    connect_ray,
    finish,
    fly_chunk,
    iter_flights,
    join,
    pending,
    prepare,
    run,
    run_local,
    run_ray,
    sweep_id,
    table_schema,
)
from quadmfc.studies.sweep.planning import (
    BASELINE_BYTES,
    MAX_CHUNK,
    MAX_POINTS,
    Chunk,
    Flight,
    Loader,
    batch_bytes,
    check_size,
    chunks,
    controller_files,
    flight_budget,
    plan,
    plan_chunks,
    points,
    random_streams,
    rechunk,
    resident_bytes,
    size,
)
from quadmfc.studies.sweep.spec import (
    DEFAULT_SAMPLES,
    DISTRIBUTIONS,
    MAX_FLIGHTS,
    Axis,
    Definition,
    from_table,
    parse_grid,
    parse_random,
    whole,
)
from quadmfc.studies.sweep.statistics import (
    replicates,
    stats,
    summary,
    worst,
)

__all__ = [
    "Axis",
    "BASELINE_BYTES",
    "BackendFailed",
    "Chunk",
    "DEFAULT_MEMORY_BYTES",
    "DEFAULT_SAMPLES",
    "DISTRIBUTIONS",
    "Definition",
    "Flight",
    "LOCK_NAME",
    "Loader",
    "Lock",
    "MAX_CHUNK",
    "MAX_FLIGHTS",
    "MAX_POINTS",
    "PARTS_SUFFIX",
    "RAY_CONNECT_TIMEOUT_S",
    "batch_bytes",
    "check_size",
    "chunks",
    "connect_ray",
    "controller_files",
    "finish",
    "flight_budget",
    "fly_chunk",
    "from_table",
    "iter_flights",
    "join",
    "parse_grid",
    "parse_random",
    "pending",
    "plan",
    "plan_chunks",
    "points",
    "prepare",
    "random_streams",
    "rechunk",
    "replicates",
    "resident_bytes",
    "run",
    "run_local",
    "run_ray",
    "size",
    "stats",
    "summary",
    "sweep_id",
    "table_schema",
    "whole",
    "worst",
]
