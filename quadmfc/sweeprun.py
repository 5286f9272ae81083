"""``quadmfc sweep``: from the command line's options to a sweep's file, summary and figures.

The work is :mod:`quadmfc.sweep`'s; this module checks the input (one line, exit 2), shows the
progress (flights per second, ETA) on a terminal, and writes what was asked.
"""

import json
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import typer

from quadmfc import scenario as scenario_mod
from quadmfc import sweep
from quadmfc.metrics import AXES, UNITS
from quadmfc.schema import ConfigError
from quadmfc.versions import versions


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


def definition(o: Options) -> tuple[sweep.Definition, scenario_mod.Scenario]:
    """The sweep's definition from the options and the file's ``[sweep]`` table; ConfigError
    on bad input."""
    base = scenario_mod.load(o.scenario, o.sets, seed=o.seed, fragments=o.fragments)
    path = scenario_mod.resolve_path(o.scenario)
    text = path.read_text(encoding="utf-8-sig")
    table = tomllib.loads(text).get("sweep", {})
    if not isinstance(table, dict):
        raise ConfigError(str(path), "sweep", "expected a table")
    kw = sweep.from_table(table, str(path))
    axes = {ax.key: ax for ax in kw.pop("axes")}
    axes.update({ax.key: ax for ax in map(sweep.parse_grid, o.grid)})
    axes.update({ax.key: ax for ax in map(sweep.parse_random, o.random)})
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
    if kw.get("seeds", 1) < 1:
        raise ConfigError("--seeds", "", "expected at least 1")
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
                         controllers=controllers, axes=tuple(axes.values()), **kw)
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


def run(o: Options) -> int:
    """The command; returns the exit code."""
    from quadmfc.cli import BadInput, _check_writable, _write_json, command_inputs

    try:
        d, base = definition(o)
        out = o.out or Path("runs") / f"{Path(o.scenario).stem}-sweep.parquet"
        inputs = command_inputs([o.scenario], list(o.fragments), [base])
        _check_writable("--out", out, (".parquet",), inputs)
        for option, p, suffixes in (("--json", o.json_path, (".json",)),
                                    ("--plot", o.plot, (".png", ".svg"))):
            if p is not None:
                _check_writable(option, p, suffixes, inputs)
        import tempfile

        with tempfile.TemporaryDirectory(prefix="quadmfc-sweep-") as folder:
            loader = sweep._Loader(d, Path(folder))
            budget = sweep.flight_budget(int(o.memory_gb * 2**30))
            all_chunks = sweep.chunks(d, loader, budget)
        if o.chunk_flights:
            all_chunks = sweep.rechunk(all_chunks, o.chunk_flights)
        sweep.prepare(d, out, all_chunks)
    except (ConfigError, BadInput) as err:
        typer.echo(f"quadmfc: error: {err}", err=True)
        return 2
    todo = sweep.pending(d, out, all_chunks)
    total = sum(len(c.flights) for c in all_chunks)
    left = sum(len(c.flights) for c in todo)
    if not o.quiet and left < total:
        typer.echo(f"resuming: {total - left} of {total} flights already in {out}.parts",
                   err=True)
    bar, progress = _progress(left, not o.quiet and sys.stderr.isatty())
    try:
        if bar is not None:
            bar.__enter__()
        if o.backend == "ray":
            sweep.run_ray(d, out, todo, o.address, progress)
        else:
            sweep.run_local(d, out, todo, None, progress)
    except KeyboardInterrupt:
        done = len(all_chunks) - len(sweep.pending(d, out, all_chunks))
        typer.echo(f"quadmfc: interrupted; {done} of {len(all_chunks)} chunks are in "
                   f"{out}.parts; run the same command again to continue", err=True)
        return 130
    except ConfigError as err:
        typer.echo(f"quadmfc: error: {err}", err=True)
        return 2
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)
    table = sweep.finish(d, out, all_chunks)
    stats = sweep.summary(table, d.metrics)
    if not o.quiet:
        typer.echo(text(stats, d.metrics))
        typer.echo(f"wrote {out} ({table.num_rows} flights)")
    if o.json_path is not None:
        _write_json(o.json_path, {"definition": json.loads(d.to_json()), "summary": stats,
                                  "file": str(out), "versions": versions()})
    if o.plot is not None:
        from quadmfc import sweepplot

        sweepplot.figure(table, d, o.plot)
    if o.record_worst:
        _record_worst(d, table, o)
    return 0


def _record_worst(d: sweep.Definition, table: Any, o: Options) -> None:
    from dataclasses import replace

    from quadmfc import recording

    logs = []
    for controller, indices in sweep.worst(table, d.metrics[0], o.record_worst).items():
        for f, log in sweep.iter_flights(d, indices):
            logs.append(replace(log, controller=f"{controller}_flight{f.index}"))
    path = Path("runs") / f"{Path(o.scenario).stem}-sweep-worst.rrd"
    recording.write(logs, path, title=f"{d.scenario}: the {o.record_worst} worst flights per "
                    f"controller by {d.metrics[0]}")
    if not o.quiet:
        typer.echo(f"wrote {path}")


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.4g}"


def text(stats: list[dict[str, Any]], metric_names) -> str:
    """The summary as a table: a row per controller (and group) and metric."""
    rows = [["controller", "group", "flights", "failed", "metric", "mean [95 % CI]", "median",
             "p95", "worst"]]
    for s in stats:
        for m in metric_names:
            st = s[m]
            ci = "-" if st["mean"] is None else (
                f"{_fmt(st['mean'])} [{_fmt(st['ci_low'])}, {_fmt(st['ci_high'])}]")
            unit = UNITS[m.partition(".")[0]]
            rows.append([s["controller"], str(s["group"]), str(s["count"]),
                         f"{100 * s['failure_rate']:.1f} %", f"{m} ({unit})" if unit else m,
                         ci, _fmt(st["median"]), _fmt(st["p95"]), _fmt(st["worst"])])
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
             for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
