"""The ``quadmfc`` command (and ``python cli.py`` from a checkout): fly, compare, inspect.

Exit codes: 0 when the flights ran (a controller that diverged is a result, not an error),
1 for a failed write (one line per output on stderr naming it and the OS error; the other
outputs are still written), 2 for bad input (one line on stderr, no traceback), 130 on Ctrl-C
or SIGTERM (the flight so far is written; outputs are written to a temporary file and renamed
into place). ``quadmfc.__main__`` is the entry point, which handles Ctrl-C from the first instant.

Start-up stays lean: rerun, matplotlib, pyarrow and mujoco are imported only by the commands
that use them.

With the environment variable ``QUADMFC_ANNOUNCE=1``, ``run`` and ``compare`` print
``quadmfc: flying <scenario> with <controller>`` on stderr as each flight's loop starts, for
tests and scripts that wait for a run to be in flight (say, before signalling it).
"""

import contextlib
import json
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from quadmfc import __version__
from quadmfc.versions import versions

app = typer.Typer(
    add_completion=False, no_args_is_help=True, rich_markup_mode=None,
    pretty_exceptions_enable=False,
    help="MuJoCo testbed for quadrotor position control: the paper's PD and model-free iPD.",
)


ANNOUNCE = "QUADMFC_ANNOUNCE"
class BadInput(Exception):
    """A one-line message for the user; exit code 2."""


class WriteFailed(Exception):
    """An output that could not be written, as one line for the user; exit code 1."""


def _error(message: str) -> None:
    typer.echo(f"quadmfc: error: {message}", err=True)


def _fail(message: str) -> None:
    _error(message)
    raise typer.Exit(2)


def _out(text: str, nl: bool = True) -> None:
    """Print on stdout; a full device or a closed pipe raises WriteFailed."""
    try:
        typer.echo(text, nl=nl)
    except OSError as err:
        # what is still buffered cannot be written either: let it go, not fail again at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise WriteFailed(f"stdout: cannot write: {err.strerror or err}") from None


def _version(value: bool) -> None:
    if value:
        others = ", ".join(f"{k} {v}" for k, v in versions().items() if k != "quadmfc")
        _out(f"quadmfc {__version__} ({others})")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """quadmfc: fly the paper's scenarios with PD, iPD and more; record, measure, plot."""


SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", metavar="KEY=VALUE",
    help="Override a scenario key (dotted, as in the TOML; value parsed as TOML). Repeatable.")]
SeedOpt = Annotated[int | None, typer.Option(help="Seed of the measurement noise.")]
OutOpt = Annotated[Path | None, typer.Option(
    "--out", help="Recording path (.rrd); default runs/<scenario>-<ctrl>.rrd.")]
NoRecordOpt = Annotated[bool, typer.Option("--no-record", help="Do not write a recording.")]
JsonOpt = Annotated[Path | None, typer.Option("--json", help="Write machine-readable results.")]
ExportOpt = Annotated[Path | None, typer.Option(
    "--export", help="Write the flight log as a table (.parquet or .csv).")]
PlotOpt = Annotated[Path | None, typer.Option(
    "--plot", help="Draw the paper's figures for this scenario (.png or .svg).")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")]


def _load(name: str, sets: list[str] | None, seed: int | None):
    from quadmfc import scenario
    from quadmfc.schema import ConfigError

    try:
        return scenario.load(name, sets or [], seed=seed)
    except ConfigError as err:
        raise BadInput(str(err)) from None


def _check_controllers(scenario, names: list[str]) -> None:
    """Each name is a ``[controller.NAME]`` of the scenario, and none is given twice."""
    seen = set()
    for name in names:
        if name not in scenario.controller:
            raise BadInput(f"--ctrl: unknown controller {name!r}; the scenario has "
                           + ", ".join(sorted(scenario.controller))
                           + " (add others as [controller.NAME] with kind = \"...\")")
        if name in seen:
            raise BadInput(f"--ctrl: {name!r} is given twice; to compare two tunings of one "
                           "kind, name them: [controller.NAME] with kind = \"...\"")
        seen.add(name)


def _check_writable(option: str, path: Path, suffixes: tuple[str, ...] = ()) -> None:
    """Before any flying: the path has the right suffix (``suffixes``, or the option's own)
    and its folder can take a file."""
    from quadmfc import export, plots

    suffixes = suffixes or {"--out": (".rrd",), "--json": (".json",),
                            "--export": tuple(export.FORMATS),
                            "--plot": tuple(plots.FORMATS)}[option]
    from quadmfc.outfile import name_max

    if path.suffix.lower() not in suffixes:
        raise BadInput(f"{option} {path}: expected a file ending in " + " or ".join(suffixes))
    most = name_max(path.parent)
    if len(path.name.encode()) > most:
        raise BadInput(f"{option} {path.name[:40]}...: a name of {len(path.name.encode())} "
                       f"bytes, more than the {most} a file name may have here")
    if os.path.isdir(path):  # never raises, however long or strange the path
        raise BadInput(f"{option} {path}: is a folder")
    # probe the nearest existing folder; create nothing until there is something to write
    folder = path.parent.resolve()
    while not folder.exists():
        folder = folder.parent
    try:
        if not folder.is_dir():
            raise NotADirectoryError(f"{folder} is not a folder")
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".quadmfc-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise BadInput(f"{option} {path}: cannot write there ({err.strerror or err})") from None


def _write_json(path: Path, data: Any) -> None:
    from quadmfc.outfile import replacing

    with replacing(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def _result(log, metrics: dict) -> dict[str, Any]:
    from quadmfc.schema import to_table

    st = log.status[0]
    return {
        "scenario": log.scenario.name,
        "controller": log.controller,
        "kind": log.kind,
        "status": st.code,
        "status_message": st.message,
        "end_time_s": st.t_s,
        "seed": log.seeds[0],
        "resolved_scenario": to_table(log.scenario),
        "versions": versions(),
        "metrics": metrics,
    }


def _fly_all(scenario, controllers: list[str], quiet: bool) -> list:
    """Fly each controller in turn; on Ctrl-C stop there, keeping the flights so far."""
    from quadmfc import sim

    show = not quiet and sys.stderr.isatty()
    announce = os.environ.get(ANNOUNCE) == "1"
    logs = []
    for name in controllers:
        bar = (typer.progressbar(length=1000, label=f"{scenario.name} {name}", file=sys.stderr)
               if show else contextlib.nullcontext())
        try:
            with bar:
                said = f"quadmfc: flying {scenario.name} with {name}" if announce else None
                logs.append(sim.fly(scenario, name,
                                    progress=_progress(bar if show else None, said)))
        except sim.FlightInterrupted as stop:
            logs.append(stop.log)
            break
    return logs


def _progress(bar, say: str | None) -> Callable[[float], None] | None:
    """The flight's progress callback: advances the bar, and says ``say`` on stderr once, as
    the loop starts; None when there is neither."""
    if bar is None and say is None:
        return None
    done = 0

    def progress(fraction: float) -> None:
        nonlocal done, say
        if say is not None:
            typer.echo(say, err=True)
            say = None
        step = int(fraction * 1000) - done
        if bar is not None and step > 0:
            bar.update(step)
            done += step

    return progress


def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    a = abs(v)
    return f"{v:.4g}" if a == 0 or 1e-3 <= a < 1e5 else f"{v:.3e}"


AXES = ("x", "y", "z", "3d")


def _table(logs, metrics: list[dict]) -> str:
    """One flight: a metric a row, its axes across. Several: a metric and axis a row, the
    controllers across, the better (lower |value|) starred."""
    from quadmfc.metrics import UNITS

    if len(logs) == 1:
        rows = [["metric", "unit", *AXES]]
        rows += [[name, UNITS[name], *(_fmt(row[a]) for a in AXES)]
                 for name, row in metrics[0].items()]
    else:
        rows = [["metric", "unit", "axis"] + [log.controller for log in logs]]
        for name in metrics[0]:
            for axis in AXES:
                vals = [m[name][axis] for m in metrics]
                if all(v is None for v in vals):
                    continue
                cells = [_fmt(v) for v in vals]
                known = [abs(v) for v in vals if v is not None]
                if len(known) == len(vals) and len(set(known)) > 1:
                    cells = [c + (" *" if abs(v) == min(known) else "") for c, v in
                             zip(cells, vals, strict=True)]
                rows.append([name, UNITS[name], axis, *cells])
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]

    def line(r: list[str]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()

    out = [line(rows[0]), line(["-" * w for w in widths])]
    out += [line(r) for r in rows[1:]]
    out.append("")
    out += [f"{log.controller}: {log.status[0].message}" for log in logs]
    if len(logs) > 1:
        out.append("* the better value (lower magnitude)")
    return "\n".join(out)


def _mujoco_log(quiet: bool) -> None:
    """MuJoCo's warnings (say, an unstable simulation) go to stderr, or nowhere with --quiet;
    never to a MUJOCO_LOG.TXT in the working directory."""
    import mujoco

    config = mujoco.MjLogConfig.get()
    config.logto_file = False
    config.logto_console = not quiet
    config.set()


def _fly_and_report(name, controllers, sets, seed, out, no_record, json_path, export, plot,
                    quiet, default_out: str) -> None:
    from quadmfc import scenario as scenario_mod

    try:
        if no_record and out is not None:
            raise BadInput(f"--out {out}: contradicts --no-record; give one or the other")
        scenario = _load(name, sets, seed)
        _check_controllers(scenario, controllers)
        # named after the file, not the scenario's name: `run my_square.toml` keeps square's
        stem = scenario_mod.resolve_path(name).stem
        # what was flown differently from the file, for the titles of figures and recordings
        note = ", ".join(scenario_mod.differences(scenario, _load(name, None, None)))
        record_path = None if no_record else (out or Path("runs") / default_out.format(
            scenario=stem))
        for option, path in (("--out", record_path), ("--json", json_path),
                             ("--export", export), ("--plot", plot)):
            if path is not None:
                _check_writable(option, path)
    except BadInput as err:
        _fail(str(err))

    from quadmfc import metrics as metrics_mod
    from quadmfc.schema import ConfigError

    _mujoco_log(quiet)
    try:
        logs = _fly_all(scenario, controllers, quiet)
    except ConfigError as err:  # what the flights would need, found before flying
        _fail(str(err))
    metrics = [metrics_mod.compute(log) for log in logs]
    interrupted = any(log.status[0].code == "interrupted" for log in logs)
    outputs = _outputs(logs, metrics, record_path, json_path, export, plot,
                       many=len(controllers) > 1, note=note)
    written, failed = _write_all(outputs)
    if not quiet:
        _out(_table(logs, metrics))
        for path in written:
            _out(f"wrote {path}")
        if record_path in written:
            _out(f"open the recording with: rerun {record_path}")
    if interrupted:
        typer.echo("quadmfc: interrupted; the flight so far is in the files above", err=True)
    if failed:
        raise typer.Exit(1)
    if interrupted:
        raise typer.Exit(130)


def _outputs(logs, metrics, record_path, json_path, export, plot, many: bool,
             note: str) -> list[tuple[str, Path, Callable[[], Any]]]:
    """(option, path, write) of each output asked for, in the order they are written; ``note``
    says what was flown differently from the scenario's file."""
    def record() -> None:
        from quadmfc import recording

        title = f"{logs[0].scenario.name}: " + " vs ".join(log.controller for log in logs)
        recording.write(logs, record_path, title=f"{title} ({note})" if note else title)

    def results() -> None:
        out = [_result(log, m) for log, m in zip(logs, metrics, strict=True)]
        _write_json(json_path, out if many else out[0])

    def table() -> None:
        from quadmfc.export import export as export_logs

        export_logs(logs, export)

    def figure() -> None:
        from quadmfc.plots import figure

        figure(logs, plot, note)

    return [(option, path, write) for option, path, write in (
        ("--out", record_path, record), ("--json", json_path, results),
        ("--export", export, table), ("--plot", plot, figure)) if path is not None]


def _write_all(outputs: list[tuple[str, Path, Callable[[], Any]]]) -> tuple[list, list]:
    """Write each output; one that fails is said in one line and the others still written.
    Ctrl-C here (a second one, or the first) stops the writing: what was and was not written is
    said, exit 130. Returns (paths written, paths failed)."""
    written, failed = [], []
    for i, (option, path, write) in enumerate(outputs):
        try:
            write()
        except OSError as err:
            _error(f"{option} {path}: cannot write: {err.strerror or err}")
            failed.append(path)
        except KeyboardInterrupt:
            done = ", ".join(str(p) for p in written) or "nothing"
            typer.echo(f"quadmfc: interrupted while writing; written: {done}; not written: "
                       + ", ".join(str(p) for _, p, _ in outputs[i:]), err=True)
            raise typer.Exit(130) from None
        else:
            written.append(path)
    return written, failed


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(help="A bundled scenario's name or a TOML path.")],
    ctrl: Annotated[list[str] | None, typer.Option(
        "--ctrl", help="The position controller (default ipd).")] = None,
    sets: SetOpt = None, seed: SeedOpt = None, out: OutOpt = None,
    no_record: NoRecordOpt = False, json_path: JsonOpt = None, export: ExportOpt = None,
    plot: PlotOpt = None, quiet: QuietOpt = False,
) -> None:
    """Fly one scenario with one controller: a recording, a metrics table, and more on request."""
    # a list, so that a second --ctrl is an error rather than silently the only one flown
    if ctrl and len(ctrl) > 1:
        _fail(f"--ctrl given {len(ctrl)} times; run flies one controller, compare flies "
              f"several: quadmfc compare {scenario} " + " ".join(f"--ctrl {c}" for c in ctrl))
    name = ctrl[0] if ctrl else "ipd"
    _fly_and_report(scenario, [name], sets, seed, out, no_record, json_path, export, plot,
                    quiet, "{scenario}-" + name + ".rrd")


@app.command()
def compare(
    scenario: Annotated[str, typer.Argument(help="A bundled scenario's name or a TOML path.")],
    ctrl: Annotated[list[str] | None, typer.Option(
        "--ctrl", help="A controller to fly (repeatable); default the scenario's list.")] = None,
    sets: SetOpt = None, seed: SeedOpt = None, out: OutOpt = None,
    no_record: NoRecordOpt = False, json_path: JsonOpt = None, export: ExportOpt = None,
    plot: PlotOpt = None, quiet: QuietOpt = False,
) -> None:
    """Fly one scenario with several controllers: one overlaid recording, a side-by-side table."""
    controllers = ctrl
    if not controllers:
        try:
            controllers = list(_load(scenario, sets, seed).controllers)
        except BadInput as err:
            _fail(str(err))
    _fly_and_report(scenario, controllers, sets, seed, out, no_record, json_path, export, plot,
                    quiet, "{scenario}-compare.rrd")


@app.command()
def scenarios() -> None:
    """List the bundled scenarios."""
    from quadmfc import scenario as scenario_mod

    files = scenario_mod.bundled()
    width = max(len(n) for n in files)
    for name in files:
        s = scenario_mod.load(name)
        _out(f"{name.ljust(width)}  {s.description}")


@app.command("controllers")
def controllers_cmd() -> None:
    """List the controller kinds known by name: built-in and installed (entry points)."""
    from quadmfc import controllers as ctrl

    kinds = ctrl.available()
    width = max(len(k) for k in kinds)
    for kind, path in kinds.items():
        try:
            line = ctrl.summary(ctrl.resolve(kind))
        except ctrl.UnknownKind as err:
            line = f"(cannot be loaded: {err})"
        where = "" if kind in ctrl.BUILTIN else f"  [{path}]"
        typer.echo(f"{kind.ljust(width)}  {line}{where}")


@app.command()
def show(
    scenario: Annotated[str, typer.Argument(help="A bundled scenario's name or a TOML path.")],
    sets: SetOpt = None, seed: SeedOpt = None,
) -> None:
    """Print the fully resolved scenario, every default filled in, as TOML `run` accepts."""
    from quadmfc import scenario as scenario_mod

    try:
        s = _load(scenario, sets, seed)
    except BadInput as err:
        _fail(str(err))
    _out(scenario_mod.dump(s), nl=False)


@app.command()
def sweep(
    scenario: Annotated[str, typer.Argument(help="A bundled scenario's name or a TOML path.")],
    ctrl: Annotated[list[str] | None, typer.Option(
        "--ctrl", help="A controller to fly (repeatable); default the scenario's list.")] = None,
    sets: SetOpt = None, seed: SeedOpt = None,
    grid: Annotated[list[str] | None, typer.Option(
        "--grid", metavar="KEY=START:STOP:COUNT",
        help="A grid axis, or KEY=[v1, v2] (repeatable).")] = None,
    random: Annotated[list[str] | None, typer.Option(
        "--random", metavar="KEY=DIST:A:B",
        help="A random axis: uniform:LO:HI, normal:MEAN:STD, loguniform:LO:HI, choice:A,B "
             "(repeatable).")] = None,
    samples: Annotated[int | None, typer.Option(help="Draws of the random axes.")] = None,
    lhs: Annotated[bool, typer.Option("--lhs", help="Draw by Latin hypercube.")] = False,
    seeds: Annotated[int | None, typer.Option(help="Seeds per point.")] = None,
    combine: Annotated[str | None, typer.Option(help="product or zip.")] = None,
    rng_seed: Annotated[int | None, typer.Option(help="Seed of the random draws.")] = None,
    metric: Annotated[list[str] | None, typer.Option(
        "--metric", metavar="NAME.AXIS", help="A metric to summarise (default rmse.3d).")] = None,
    out: Annotated[Path | None, typer.Option(
        help="The result file (.parquet); default runs/<scenario>-sweep.parquet.")] = None,
    memory_gb: Annotated[float, typer.Option(
        help="Memory budget of the whole process, GB: batches are cut to fit.")] = 1.0,
    chunk_flights: Annotated[int | None, typer.Option(
        help="At most this many flights per batch.")] = None,
    backend: Annotated[str, typer.Option(help="local or ray.")] = "local",
    address: Annotated[str | None, typer.Option(
        help="Ray cluster address (default RAY_ADDRESS, else a local Ray).")] = None,
    json_path: JsonOpt = None, plot: PlotOpt = None,
    record_worst: Annotated[int, typer.Option(
        help="Record the K worst flights per controller.")] = 0,
    quiet: QuietOpt = False,
) -> None:
    """Fly a population of flights over scenario keys: one Parquet row per flight, a summary."""
    from quadmfc import sweeprun

    if backend not in ("local", "ray"):
        _fail(f"--backend: got {backend!r}, expected local or ray")
    code = sweeprun.run(sweeprun.Options(
        scenario, ctrl or [], sets or [], seed, grid or [], random or [], samples, lhs, seeds,
        combine, rng_seed, metric or [], out, memory_gb, chunk_flights, backend, address,
        json_path, plot, record_worst, quiet))
    if code:
        raise typer.Exit(code)


@app.command()
def tune(
    scenarios: Annotated[list[str], typer.Argument(
        help="Bundled scenario names or TOML paths: the cost is their mean.")],
    ctrl: Annotated[str, typer.Option("--ctrl", help="The controller to tune.")] = "ipd",
    budget: Annotated[int, typer.Option(help="Flights to spend, in all.")] = 600,
    param: Annotated[list[str] | None, typer.Option(
        "--param", metavar="NAME[.AXIS]",
        help="A parameter (or one axis of it) to tune; default all numeric ones.")] = None,
    effort_weight: Annotated[float, typer.Option(
        help="Weight of the control effort per second in the cost, s^4/m.")] = 0.01,
    penalty: Annotated[float, typer.Option(help="Cost of a flight that failed, m.")] = 10.0,
    seeds: Annotated[int, typer.Option(help="Noise seeds per scenario.")] = 1,
    popsize: Annotated[int | None, typer.Option(help="CMA-ES population size.")] = None,
    rng_seed: Annotated[int, typer.Option(help="Seed of CMA-ES.")] = 1,
    sets: SetOpt = None,
    out: Annotated[Path | None, typer.Option(
        help="Write the tuned [controller.NAME_tuned] fragment here (.toml).")] = None,
    json_path: JsonOpt = None, plot: PlotOpt = None, quiet: QuietOpt = False,
) -> None:
    """Tune a controller's parameters by CMA-ES on the mean cost over scenarios."""
    from quadmfc import tune as tune_mod
    from quadmfc.schema import ConfigError

    try:
        loaded = [_load(name, sets, None) for name in scenarios]
        for option, path, suffixes in (("--out", out, (".toml",)), ("--json", json_path, ()),
                                       ("--plot", plot, ())):
            if path is not None:
                _check_writable(option, path, suffixes)
        show = not quiet and sys.stderr.isatty()
        bar = (typer.progressbar(length=budget, label=f"tuning {ctrl}", file=sys.stderr,
                                 show_eta=True) if show else contextlib.nullcontext())
        with bar:
            result = tune_mod.tune(
                loaded, ctrl, budget, param or (), tune_mod.Cost(effort_weight, penalty),
                popsize, rng_seed, seeds, progress=bar.update if show else None)
    except (BadInput, ConfigError) as err:
        _fail(str(err))
    fragment = result.fragment()
    what = " + ".join(scenarios)
    outputs = []
    if out is not None:
        outputs.append(("--out", out, lambda: _write_text(out, fragment)))
    if json_path is not None:
        outputs.append(("--json", json_path, lambda: _write_json(json_path, {
            "controller": ctrl, "kind": result.kind, "scenarios": scenarios,
            "cost": result.cost, "start_cost": result.start_cost, "flights": result.flights,
            "history": [{"best": b, "median": m} for b, m in result.history],
            "effort_weight": effort_weight, "penalty": penalty, "rng_seed": rng_seed,
            "fragment": fragment, "versions": versions()})))
    if plot is not None:
        outputs.append(("--plot", plot, lambda: tune_mod.figure(result, plot, what)))
    written, failed = _write_all(outputs)
    if not quiet:
        _out(fragment.rstrip())
        for path in written:
            _out(f"wrote {path}")
    if failed:
        raise typer.Exit(1)


@app.command()
def report(
    folder: Annotated[Path, typer.Argument(help="The folder to write the report into.")] = Path(
        "report"),
    quick: Annotated[bool, typer.Option(
        "--quick", help="Shorter flights, fewer seeds, a small tuning budget (under a minute): "
                        "checks the machinery, not the science.")] = False,
    quiet: QuietOpt = False,
) -> None:
    """Fly everything and write a self-contained HTML report (and its Markdown twin)."""
    from quadmfc import report as report_mod

    if folder.exists() and not folder.is_dir():
        _fail(f"{folder}: is not a folder")
    show = not quiet and sys.stderr.isatty()
    page, md, seconds = report_mod.build(
        folder, quick, progress=(lambda what: typer.echo(f"quadmfc: {what}", err=True))
        if show else (lambda what: None))
    if not quiet:
        _out(f"wrote {page} and {md} in {seconds:.0f} s")


def _write_text(path: Path, text: str) -> None:
    from quadmfc.outfile import replacing

    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def main() -> None:
    """Run the command; a failed write to stdout is one line on stderr and exit 1."""
    try:
        app()
    except WriteFailed as err:
        _error(str(err))
        sys.exit(1)
