"""``quadmfc sweep``'s work: from the command line's options to a sweep's file, summary and
figures.

The work is :mod:`quadmfc.studies.sweep`'s; this module checks the input (one line, exit 2), shows
the progress (flights per second, ETA) on a terminal, and writes what was asked: every output is
tried, one that fails is one line and exit 1 (the flights' chunks stay in ``<out>.parts`` when the
sweep's own file cannot be written: the same command joins them again). Flights ended by their
controller's own fault (``controller_error``) are one line and exit 3, every output written.
"""

import json
import math
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import typer

from quadmfc import scenario as scenario_mod
from quadmfc.cli.inputs import command_inputs
from quadmfc.cli.io import (
    BadInput,
    WriteFailed,
    check_writable,
    echo,
    error,
    warn,
    write_all,
    write_json,
)
from quadmfc.cli.tables import fmt, render
from quadmfc.flight.flightlog import CONTROLLER_ERROR
from quadmfc.outputs.metrics import AXES, UNITS
from quadmfc.schema import ConfigError
from quadmfc.studies import sweep
from quadmfc.versions import versions

MAX_MEMORY_GB = 1 << 20  # a budget beyond a pebibyte is a typo


@dataclass(frozen=True)
class Options:
    scenario: str
    controllers: list[str]
    sets: list[str]
    seed: int | None
    grid: list[str]
    random: list[str]
    samples: int | None
    lhs: bool
    seeds: int | None
    combine: str | None
    rng_seed: int | None
    metrics: list[str]
    out: Path | None
    memory_gb: float
    chunk_flights: int | None
    backend: str
    address: str | None
    json_path: Path | None
    plot: Path | None
    record_worst: int
    quiet: bool
    fragments: tuple[Path, ...] = ()  # --with: merged into the scenario (as --set overrides)


def _check_options(o: Options) -> None:
    """The numeric options' ranges; ConfigError naming the option."""
    for option, value, least in (("--samples", o.samples, 1), ("--seeds", o.seeds, 1),
                                 ("--rng-seed", o.rng_seed, 0),
                                 ("--chunk-flights", o.chunk_flights, 1),
                                 ("--record-worst", o.record_worst, 0)):
        if value is not None:
            sweep.whole(value, option, "", least)
    baseline = sweep.BASELINE_BYTES / 2**30
    if not (math.isfinite(o.memory_gb) and baseline < o.memory_gb <= MAX_MEMORY_GB):
        raise ConfigError("--memory-gb", "", f"got {o.memory_gb!r}, expected a number of GB "
                          f"above the {baseline:.2g} GB the process needs before any flight "
                          f"and at most {MAX_MEMORY_GB}")


def _axes(kw_axes: tuple, o: Options) -> dict[str, sweep.Axis]:
    """The file's axes, each replaced by a --grid or --random of the same key; a key given twice
    on the command line is ConfigError."""
    axes = {ax.key: ax for ax in kw_axes}
    given: set[str] = set()
    for option, parse, texts in (("--grid", sweep.parse_grid, o.grid),
                                 ("--random", sweep.parse_random, o.random)):
        for ax in map(parse, texts):
            if ax.key in given:
                raise ConfigError(option, ax.key, "is swept twice; give each key once")
            given.add(ax.key)
            axes[ax.key] = ax
    return axes


def definition(o: Options) -> tuple[sweep.Definition, scenario_mod.Scenario]:
    """The sweep's definition from the options and the file's ``[sweep]`` table; ConfigError
    on bad input."""
    _check_options(o)
    base = scenario_mod.load(o.scenario, o.sets, seed=o.seed, fragments=o.fragments)
    path = scenario_mod.resolve_path(o.scenario)
    text = path.read_text(encoding="utf-8-sig")
    table = tomllib.loads(text).get("sweep", {})
    if not isinstance(table, dict):
        raise ConfigError(str(path), "sweep", "expected a table")
    kw = sweep.from_table(table, str(path))
    axes = _axes(kw.pop("axes"), o)
    for key, value in (("samples", o.samples), ("seeds", o.seeds), ("combine", o.combine),
                       ("rng_seed", o.rng_seed)):
        if value is not None:
            kw[key] = value
    if o.lhs:
        kw["lhs"] = True
    if o.metrics:
        kw["metrics"] = tuple(o.metrics)
    for m in kw.get("metrics", ("rmse.3d",)):
        name, _, axis = m.partition(".")
        if name not in UNITS or axis not in AXES:
            raise ConfigError("--metric", m, "expected NAME.AXIS with NAME one of "
                              + ", ".join(UNITS) + " and AXIS one of " + ", ".join(AXES))
    if kw.get("samples") and all(ax.kind == "grid" for ax in axes.values()):
        raise ConfigError("--samples", "", "there is no random axis to draw (--random)")
    controllers = tuple(o.controllers or base.controllers)
    for c in controllers:
        if c not in base.controller:
            raise ConfigError("--ctrl", c, "unknown controller; the scenario has "
                              + ", ".join(base.controller))
    if len(set(controllers)) != len(controllers):
        raise ConfigError("--ctrl", "", "a controller is given twice")
    # --seed sets the scenario's seed; the sweep's own seeds count from it
    # the fragments as overrides, so that the definition (and a worker elsewhere) holds them
    merged = [x for f in o.fragments
              for x in scenario_mod.fragment_overrides(scenario_mod.read_fragment(f)[1])]
    sets = (*merged, *o.sets, *([f"seed={o.seed}"] if o.seed is not None else []))
    d = sweep.Definition(scenario=o.scenario, scenario_text=text, sets=sets,
                         controllers=controllers, axes=tuple(axes.values()),
                         sources=sweep.controller_files(base, controllers), **kw)
    sweep.check_size(d)
    return d, base


def _progress(total: int, show: bool):
    """A bar with flights per second and the ETA on a terminal; nothing otherwise."""
    if not show:
        return None, lambda n: None
    bar = typer.progressbar(length=total, label="flights", file=sys.stderr, show_eta=True,
                            show_pos=True)
    start = time.perf_counter()
    done = [0]

    def update(n: int) -> None:
        done[0] += n
        rate = done[0] / max(time.perf_counter() - start, 1e-9)
        bar.label = f"flights ({rate:.0f}/s)"
        bar.update(n)

    return bar, update


def _check_memory(all_chunks: list, loader, memory_bytes: int) -> None:
    """Refuse (ConfigError) a plan whose largest batch this process cannot hold: under its
    limits (ulimit) and the machine's free memory, or over --memory-gb with what the process
    holds already. The chunks are never cut anew for that: they depend on the definition."""
    from quadmfc.flight import memory

    need = max(memory.batch_bytes(loader(c.flights[0].point), c.controller, len(c.flights))
               for c in all_chunks)
    held = sweep.resident_bytes()
    if held is not None and held + need > memory_bytes:
        raise ConfigError("--memory-gb", "", f"{memory_bytes / 2**30:.3g} GB cannot hold this "
                          f"process ({held / 2**30:.3g} GB now) and its largest batch "
                          f"({need / 2**30:.3g} GB); give more, or fewer --chunk-flights")
    available = memory.available_memory()
    if available is None:
        warn("this system does not say how much memory is free: the memory guard is off")
    elif need > available * memory.MEMORY_SHARE:
        raise ConfigError("--memory-gb", "", f"the largest batch needs {need / 2**30:.3g} GB, "
                          f"more than the {available * memory.MEMORY_SHARE / 2**30:.3g} GB this "
                          "process can be given (its limits, the free memory); give less, or "
                          "fewer --chunk-flights")


def _outputs(o: Options, d: sweep.Definition, out: Path, base) -> list[tuple[str, Path]]:
    """(option, path) of each file the command writes, checked before anything is flown: none
    may be one of its inputs (the scenario ``base`` was loaded from, the fragments)."""
    from quadmfc.outputs.outfile import name_max

    inputs = command_inputs([o.scenario], list(o.fragments), [base])
    check_writable("--out", out, (".parquet",), inputs)
    parts = out.name + sweep.PARTS_SUFFIX
    if len(parts.encode()) > name_max(out.parent):
        raise ConfigError("--out", str(out), f"too long a name: its partial results' folder "
                          f"{parts} would be {len(parts.encode())} bytes, more than the "
                          f"{name_max(out.parent)} a name may have here")
    found = [(option, p) for option, p in (("--json", o.json_path), ("--plot", o.plot))
             if p is not None]
    if o.record_worst:
        found.append(("--record-worst", _worst_path(o)))
    for option, p in found:
        check_writable(option, p, {"--json": (".json",), "--plot": (".png", ".svg"),
                                    "--record-worst": (".rrd",)}[option], inputs)
    return found


def _worst_path(o: Options) -> Path:
    return Path("runs") / f"{Path(o.scenario).stem}-sweep-worst.rrd"


def _identical_seeds(d: sweep.Definition, loader) -> bool:
    """True if the sweep flies several seeds (``seeds``, a seed axis) but no point draws from
    them."""
    seeded = d.seeds > 1 or any(ax.key == "seed" for ax in d.axes)
    return seeded and not any(sweep.random_streams(loader(tuple(p.items())))
                              for p in sweep.points(d))


def run(o: Options) -> int:
    """The command; returns the exit code."""
    try:
        d, base = definition(o)
        out = o.out or Path("runs") / f"{Path(o.scenario).stem}-sweep.parquet"
        _outputs(o, d, out, base)
        loader = sweep.Loader(d)
        memory_bytes = int(o.memory_gb * 2**30)
        all_chunks = sweep.plan_chunks(d, memory_bytes, o.chunk_flights, loader)
        _check_memory(all_chunks, loader, memory_bytes)
        if o.backend == "ray":
            sweep.connect_ray(o.address)
        identical = _identical_seeds(d, loader)
    except (ConfigError, BadInput, sweep.BackendFailed) as err:  # nothing flown or written
        typer.echo(f"quadmfc: error: {err}", err=True)
        return 2
    return _fly_and_write(o, d, out, all_chunks, identical)


def _kept(d: sweep.Definition, out: Path, all_chunks: list) -> str:
    done = len(all_chunks) - len(sweep.pending(d, out, all_chunks))
    return (f"{done} of {len(all_chunks)} chunks are in {out}{sweep.PARTS_SUFFIX}; run the same "
            "command again to continue")


class _Display:
    """What the command says once the parts folder is locked: the identical-seeds warning, the
    resume, then a progress bar on a terminal (flights per second, ETA)."""

    def __init__(self, o: Options, d: sweep.Definition, out: Path, identical: bool):
        self.o, self.d, self.out, self.identical = o, d, out, identical
        self.bar = None
        self.progress = None

    def started(self, total: int, left: int) -> None:
        o, d = self.o, self.d
        if self.identical:
            # flown as asked: rows are always the flights they name, whatever a plug-in draws
            warn(f"{d.scenario} has no random stream (noise, sensor noise, turbulence): its "
                 + (f"{d.seeds} seeds per point" if d.seeds > 1 else "seed axis's seeds")
                 + " fly identical flights; flying them as asked (one seed gives the same "
                 "numbers)")
        if not o.quiet and left < total:
            typer.echo(f"resuming: {total - left} of {total} flights already in "
                       f"{self.out}{sweep.PARTS_SUFFIX}", err=True)
        self.bar, self.progress = _progress(left, not o.quiet and sys.stderr.isatty())
        if self.bar is not None:
            self.bar.__enter__()

    def update(self, n: int) -> None:
        if self.progress is not None:
            self.progress(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


def _fly_and_write(o: Options, d: sweep.Definition, out: Path, all_chunks: list,
                   identical: bool) -> int:
    """Fly the chunks not yet in the parts folder and join them into ``out``
    (:func:`quadmfc.studies.sweep.run`), then the summary and the other outputs."""
    display = _Display(o, d, out, identical)
    failed = False
    try:
        table = sweep.run(d, out, o.backend, int(o.memory_gb * 2**30), o.chunk_flights,
                          o.address, display.update, all_chunks, display.started)
    except KeyboardInterrupt:
        display.close()
        typer.echo(f"quadmfc: interrupted; {_kept(d, out, all_chunks)}", err=True)
        return 130
    except ConfigError as err:
        display.close()
        error(str(err))
        return 2
    except OSError as err:
        display.close()
        if sweep.pending(d, out, all_chunks):
            error(f"--out {out}: cannot write a chunk: {err.strerror or err}; "
                  + _kept(d, out, all_chunks))
            return 1
        # every chunk flown: only the file could not be written; the summary is still said
        error(f"--out {out}: cannot write: {err.strerror or err}; the flights stay in "
              f"{out}{sweep.PARTS_SUFFIX}: run the same command again to write it")
        failed = True
        try:
            table = sweep.join(d, out, all_chunks)
        except ConfigError as err2:
            error(str(err2))
            return 2
    except sweep.BackendFailed as err:
        display.close()
        error(f"{err}; {_kept(d, out, all_chunks)}")
        return 1
    except MemoryError:
        display.close()
        error(f"--memory-gb {o.memory_gb:g}: out of memory flying a chunk; give less, or "
              f"fewer --chunk-flights; {_kept(d, out, all_chunks)}")
        return 2
    display.close()
    stats = sweep.summary(table, d.metrics, identical_seeds=identical)
    rows = table.to_pylist()
    faulty = [r for r in rows if r["status"] == CONTROLLER_ERROR]
    if faulty:
        typer.echo(f"quadmfc: {len(faulty)} flight(s) ended by the controller's own fault "
                   f"({CONTROLLER_ERROR}; flight {faulty[0]['flight']}: "
                   f"{faulty[0]['status_message']})", err=True)
    lost = [r for r in rows if r["metrics_error"] is not None]
    if lost:
        warn(f"the metrics of {len(lost)} flight(s) could not be computed (flight "
             f"{lost[0]['flight']}: {lost[0]['metrics_error']}); their rows have none")
    outputs = []
    if o.json_path is not None:
        outputs.append(("--json", o.json_path, lambda: write_json(o.json_path, {
            "definition": json.loads(d.to_json()), "summary": stats,
            "file": str(out), "versions": versions()})))
    if o.plot is not None:
        def figure() -> None:
            from quadmfc.outputs import sweepplot

            sweepplot.figure(table, d, o.plot)

        outputs.append(("--plot", o.plot, figure))
    if o.record_worst:
        outputs.append(("--record-worst", _worst_path(o), lambda: _record_worst(d, table, o)))
    written, bad = write_all(outputs)
    if not o.quiet:
        try:
            echo(text(stats, d.metrics))
            if not failed:
                echo(f"wrote {out} ({table.num_rows} flights)")
            for path in written:
                echo(f"wrote {path}")
        except WriteFailed as err:
            error(str(err))
            failed = True
    return 1 if failed or bad else 3 if faulty else 0


def _record_worst(d: sweep.Definition, table: Any, o: Options) -> None:
    from dataclasses import replace

    from quadmfc.outputs import recording

    logs = []
    for controller, indices in sweep.worst(table, d.metrics[0], o.record_worst).items():
        for f, log in sweep.iter_flights(d, indices):
            logs.append(replace(log, controller=f"{controller}_flight{f.index}"))
    recording.write(logs, _worst_path(o), title=f"{d.scenario}: the {o.record_worst} worst "
                    f"flights per controller by {d.metrics[0]}")


def _point(p: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in p.items()) or "-"


def text(stats: list[dict[str, Any]], metric_names) -> str:
    """The summary as a table: a row per controller, grid point and metric, under a line
    saying what the replicates of a point are."""
    rows = [["controller", "point", "flights", "failed", "flagged", "metric", "mean [95 % CI]",
             "median", "p95", "worst"]]
    for s in stats:
        for m in metric_names:
            st = s[m]
            if st["mean"] is None:
                ci = "-"
            elif st["ci_low"] is None:
                ci = f"{fmt(st['mean'])} [{st['ci_note']}]"
            else:
                ci = f"{fmt(st['mean'])} [{fmt(st['ci_low'])}, {fmt(st['ci_high'])}]"
            unit = UNITS[m.partition(".")[0]]
            rows.append([s["controller"], _point(s["point"]), str(s["count"]),
                         f"{100 * s['failure_rate']:.1f} %", f"{100 * s['flagged_rate']:.1f} %",
                         f"{m} ({unit})" if unit else m, ci, fmt(st["median"]),
                         fmt(st["p95"]), fmt(st["worst"])])
    lines = render(rows)
    if stats:
        lines.insert(0, f"each point's flights: {stats[0]['replicates']}")
    return "\n".join(lines)
