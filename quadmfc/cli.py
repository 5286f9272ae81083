"""The ``quadmfc`` command (and ``python cli.py`` from a checkout): fly, compare, inspect.

Exit codes: 0 when the flights ran (a controller that diverged is a result, not an error),
1 for a failed write (one line per output on stderr naming it and the OS error; the other
outputs are still written), 2 for bad input (one line on stderr, no traceback; a controller
that is not built in and fails the quick contract's batch or population check is bad input),
3 when some flights ended by the controller's own fault (status ``controller_error``: it
raised, returned a malformed command, or NaN or inf from a finite measurement; one line on
stderr per such controller, the other controllers' flights and every output still written),
130 on Ctrl-C or SIGTERM (the flight so far is written; outputs are written to a temporary file
and renamed into place). ``quadmfc.__main__`` is the entry point, which handles Ctrl-C from the
first instant.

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
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from quadmfc import __version__
from quadmfc.versions import FORMAT, versions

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
    from quadmfc.schema import printable

    # escaped, not stripped (click strips ANSI codes off a non-terminal): it names the real file
    typer.echo(f"quadmfc: error: {printable(message)}", err=True)


def _fail(message: str) -> None:
    _error(message)
    raise typer.Exit(2)


def _out(text: str, nl: bool = True) -> None:
    """Print on stdout (a full device, a closed pipe or no stdout at all: WriteFailed, see
    :class:`_Stdout`)."""
    typer.echo(text, nl=nl)


class _Stdout:
    """The command's ``sys.stdout``: every write to it (the commands', click's help) that fails,
    on a full device, a closed pipe or a stdout closed at the start (``>&-``), raises
    WriteFailed, which :func:`main` says in one line with exit 1."""

    def __init__(self, real):
        self._real = real
        self.encoding = getattr(real, "encoding", "utf-8")
        self.errors = getattr(real, "errors", "strict")

    def isatty(self) -> bool:
        return self._real is not None and self._real.isatty()

    def fileno(self) -> int:
        if self._real is None:
            raise OSError("stdout is closed")
        return self._real.fileno()

    def write(self, text: str) -> int:
        # click probes with write(b"") and write(""), swallowing what they raise: a probe must
        # not be the write that fails (and is then silenced)
        if not isinstance(text, str):
            raise TypeError(f"write() argument must be str, not {type(text).__name__}")
        return self._call("write", text) if text else 0

    def flush(self) -> None:
        if self._real is not None:
            self._call("flush")

    def _call(self, name: str, *args):
        if self._real is None:
            raise WriteFailed("stdout: cannot write: it is closed")
        try:
            return getattr(self._real, name)(*args)
        except OSError as err:
            # what is still buffered cannot be written either: let it go, not fail again at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), self._real.fileno())
            raise WriteFailed(f"stdout: cannot write: {err.strerror or err}") from None


def _warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A Python warning (say, a flight whose metrics cannot be computed) as one line on stderr."""
    from quadmfc.schema import printable

    typer.echo(f"quadmfc: warning: {printable(str(message))}", err=True)


def _path(path: Path) -> str:
    """A path as printed: control, format and separator characters escaped (``\\x1b``), so
    the line stays one line and names the real file, never a stripped or recoloured one."""
    from quadmfc.schema import printable

    return printable(str(path))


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
    warnings.showwarning = _warning_line


def _warning_line(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning (say, a failed contract check that does not stop a flight) as one line."""
    typer.echo(f"quadmfc: warning: {message}", err=True)


SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", metavar="KEY=VALUE",
    help="Override a scenario key (dotted, as in the TOML; value parsed as TOML). Repeatable.")]
SeedOpt = Annotated[int | None, typer.Option(
    help="The flight's seed, an integer in [0, 2^63): it seeds every random stream of the "
         "flight, the measurement noise ([noise], [sensors]) and the wind's turbulence, each on "
         "a stream of its own; default the scenario's seed (0 unless set).")]
OutOpt = Annotated[Path | None, typer.Option(
    "--out", help="Recording path (.rrd); default runs/<scenario>-<ctrl>.rrd, <scenario> the "
                  "file's name.")]
CompareOutOpt = Annotated[Path | None, typer.Option(
    "--out", help="Recording of every controller overlaid (.rrd); default "
                  "runs/<scenario>-compare.rrd, <scenario> the file's name.")]
NoRecordOpt = Annotated[bool, typer.Option("--no-record", help="Do not write a recording.")]
JsonOpt = Annotated[Path | None, typer.Option(
    "--json", help="Write machine-readable results (.json): status, metrics, the resolved "
                   "scenario, versions; default none.")]
ExportOpt = Annotated[Path | None, typer.Option(
    "--export", help="Write the flight log, every logged signal at the position-loop rate, as "
                     "one long table (.parquet or .csv); default none.")]
PlotOpt = Annotated[Path | None, typer.Option(
    "--plot", help="Draw the paper's figures for this scenario (.png or .svg), every "
                   "controller overlaid: position against the reference per axis (an impulse's "
                   "close-up; waypoints: the path from above, desired tilt, tracking and "
                   "estimation errors); default none.")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")]
WithOpt = Annotated[list[Path] | None, typer.Option(
    "--with", metavar="FRAGMENT.toml",
    help="Merge a TOML fragment's tables into the scenario (say, a tuned [controller.NAME] from "
         "quadmfc tune), before --set. Repeatable.")]


def _load(name: str, sets: list[str] | None, seed: int | None,
          fragments: list[Path] | None = None):
    from quadmfc import scenario
    from quadmfc.schema import ConfigError

    try:
        return scenario.load(name, sets or [], seed=seed, fragments=fragments or ())
    except ConfigError as err:
        raise BadInput(str(err)) from None


def command_inputs(names: list[str], fragments: list[Path] | None,
                   scenarios: list) -> dict[Path, str]:
    """Every file the command reads, by resolved path: the scenario files, the ``--with``
    fragments, and the files of controller kinds given as ``path/file.py:Class``."""
    from quadmfc import scenario as scenario_mod
    from quadmfc.schema import ConfigError

    out = {}
    for name in names:
        with contextlib.suppress(ConfigError):
            out[scenario_mod.resolve_path(name).resolve()] = f"the scenario {name}"
    for f in fragments or ():
        out[Path(f).resolve()] = f"the fragment --with {f}"
    for s in scenarios:
        for entry in s.controller.values():
            where = entry.kind.rpartition(":")[0]
            if where.endswith(".py") or "/" in where or "\\" in where:
                out[Path(where).resolve()] = f"the file of controller kind {entry.kind}"
    return out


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


def _flown(scenario, names: list[str], source: str):
    """The scenario with the tables of the controllers to fly validated (and only theirs: the
    others' files are not executed), then the quick contract of each that is not built in,
    before any flies: a bad table, or a batch or population failure, is bad input; the other
    contract failures warn."""
    from quadmfc import controllers
    from quadmfc import scenario as scenario_mod
    from quadmfc.schema import ConfigError

    try:
        for name in names:
            scenario = scenario_mod.flown(scenario, name, source)
    except ConfigError as err:
        raise BadInput(str(err)) from None
    kinds = [scenario.controller[name].kind for name in names]
    if all(kind in controllers.BUILTIN for kind in kinds):
        return scenario
    from quadmfc.testing import ensure_contract

    for name, kind in zip(names, kinds, strict=True):
        if kind not in controllers.BUILTIN:
            try:
                ensure_contract(kind)
            except ConfigError as err:
                raise BadInput(f"[controller.{name}] {err}") from None
    return scenario


def _check_writable(option: str, path: Path, suffixes: tuple[str, ...] = (),
                    inputs: dict[Path, str] | None = None) -> None:
    """Before any flying: the path has the right suffix (``suffixes``, or the option's own),
    is none of the command's ``inputs`` (see :func:`command_inputs`) and its folder can take
    a file."""
    from quadmfc import export, plots
    from quadmfc.outfile import name_max

    suffixes = suffixes or {"--out": (".rrd",), "--json": (".json",),
                            "--export": tuple(export.FORMATS),
                            "--plot": tuple(plots.FORMATS)}[option]
    if path.suffix.lower() not in suffixes:
        raise BadInput(f"{option} {path}: expected a file ending in " + " or ".join(suffixes))
    most = name_max(path.parent)
    if len(path.name.encode()) > most:
        raise BadInput(f"{option} {path.name[:40]}...: a name of {len(path.name.encode())} "
                       f"bytes, more than the {most} a file name may have here")
    if os.path.isdir(path):  # never raises, however long or strange the path
        raise BadInput(f"{option} {path}: is a folder")
    target = path.resolve()
    for where, what in (inputs or {}).items():
        if target == where or (target.exists() and where.exists()
                               and os.path.samefile(target, where)):
            raise BadInput(f"{option} {path}: is {what}, an input of this command; writing it "
                           "would replace it: choose another path")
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
        "format": FORMAT,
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
# A value is starred only if it beats every other by more than round-off: this share of the
# larger magnitude, or, for values near 0, this much in the metric's own unit.
STAR_REL, STAR_ABS = 1e-9, 1e-12


def _better(vals: list[float]) -> int | None:
    """The index of the value of lowest magnitude if it beats every other beyond round-off."""
    mags = [abs(v) for v in vals]
    best = min(range(len(mags)), key=mags.__getitem__)
    beaten = all(m - mags[best] > max(STAR_REL * m, STAR_ABS)
                 for i, m in enumerate(mags) if i != best)
    return best if beaten else None


def _table(logs, metrics: list[dict], only: list[str] | None = None) -> str:
    """One flight: a metric a row, its axes across. Several: a metric and axis a row, the
    controllers across, the better (lower |value|, beyond round-off) starred, among flights
    that flew to the end. ``only`` (``NAME.AXIS``, default all) picks the rows. A flight that
    ended early has only its ``max_abs_error``, said with the time it ended."""
    from quadmfc.metrics import UNITS

    def cell(log, name: str, v: float | None) -> str:
        st = log.status[0]
        if v is not None and not st.completed:
            return f"{_fmt(v)} until t = {st.t_s:.4g} s"
        return _fmt(v)

    def wanted(name: str, axis: str) -> bool:
        return only is None or f"{name}.{axis}" in only

    if len(logs) == 1:
        axes = [a for a in AXES if any(wanted(n, a) for n in metrics[0])]
        rows = [["metric", "unit", *axes]]
        rows += [[name, UNITS[name], *(cell(logs[0], name, row[a]) for a in axes)]
                 for name, row in metrics[0].items() if any(wanted(name, a) for a in axes)]
    else:
        rows = [["metric", "unit", "axis"] + [log.controller for log in logs]]
        for name in metrics[0]:
            for axis in AXES:
                vals = [m[name][axis] for m in metrics]
                if all(v is None for v in vals) or not wanted(name, axis):
                    continue
                cells = [cell(log, name, v) for log, v in zip(logs, vals, strict=True)]
                comparable = all(v is not None and log.status[0].completed
                                 for log, v in zip(logs, vals, strict=True))
                best = _better(vals) if comparable else None
                if best is not None:
                    cells[best] += " *"
                rows.append([name, UNITS[name], axis, *cells])
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]

    def line(r: list[str]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()

    out = [line(rows[0]), line(["-" * w for w in widths])]
    out += [line(r) for r in rows[1:]]
    out.append("")
    out += [f"{log.controller}: {log.status[0].message}" for log in logs]
    if len(logs) > 1:
        out.append(f"* the better value (lower magnitude) beyond round-off ({STAR_REL:g} "
                   f"relative, {STAR_ABS:g} absolute), among flights that flew to the end")
    return "\n".join(out)


def _metric_names(option: list[str] | None) -> list[str] | None:
    """``--metric NAME.AXIS`` values, checked against the metrics' names and axes."""
    from quadmfc.metrics import UNITS

    if not option:
        return None
    for text in option:
        name, _, axis = text.rpartition(".")
        if name not in UNITS or axis not in AXES:
            raise BadInput(f"--metric {text}: expected NAME.AXIS, NAME one of "
                           + ", ".join(UNITS) + "; AXIS one of " + ", ".join(AXES))
    return list(option)


def _fly_and_report(name, controllers, sets, seed, out, no_record, json_path, export, plot,
                    quiet, default_out: str, metric: list[str] | None = None,
                    fragments: list[Path] | None = None) -> None:
    from quadmfc import scenario as scenario_mod

    try:
        only = _metric_names(metric)
        if no_record and out is not None:
            raise BadInput(f"--out {out}: contradicts --no-record; give one or the other")
        scenario = _load(name, sets, seed, fragments)
        _check_controllers(scenario, controllers)
        # named after the file, not the scenario's name: `run my_square.toml` keeps square's
        stem = scenario_mod.resolve_path(name).stem
        # what was flown differently from the file, for the titles of figures and recordings
        note = ", ".join(scenario_mod.differences(scenario, _load(name, None, None)))
        record_path = None if no_record else (out or Path("runs") / default_out.format(
            scenario=stem))
        inputs = command_inputs([name], fragments, [scenario])
        for option, path in (("--out", record_path), ("--json", json_path),
                             ("--export", export), ("--plot", plot)):
            if path is not None:
                _check_writable(option, path, inputs=inputs)
        source = str(scenario_mod.resolve_path(name)) + (" (with --set)" if sets else "")
        scenario = _flown(scenario, controllers, source)
    except BadInput as err:
        _fail(str(err))

    from quadmfc import metrics as metrics_mod
    from quadmfc import vehicle
    from quadmfc.schema import ConfigError

    vehicle.mujoco_log(console=not quiet)
    try:
        logs = _fly_all(scenario, controllers, quiet)
    except ConfigError as err:  # what the flights would need, found before flying
        _fail(str(err))
    metrics = [metrics_mod.compute(log) for log in logs]
    interrupted = any(log.status[0].code == "interrupted" for log in logs)
    outputs = _outputs(logs, metrics, record_path, json_path, export, plot,
                       many=len(controllers) > 1, note=note, overrides=sets or [])
    written, failed = _write_all(outputs)
    if not quiet:
        _out(_table(logs, metrics, only))
        for path in written:
            _out(f"wrote {_path(path)}")
        if record_path in written:
            _out(f"open the recording with: rerun {_path(record_path)}")
    if interrupted:
        typer.echo("quadmfc: interrupted; the flight so far is in the files above", err=True)
    faulty = [log for log in logs if log.status[0].code == "controller_error"]
    for log in faulty:
        _error(f"[controller.{log.controller}] ({log.kind}): {log.status[0].message}"
               + ("; the other controllers' flights and every output were written"
                  if len(logs) > 1 else "; every output was written"))
    if failed:
        raise typer.Exit(1)
    if interrupted:
        raise typer.Exit(130)
    if faulty:
        raise typer.Exit(3)


def _outputs(logs, metrics, record_path, json_path, export, plot, many: bool,
             note: str, overrides: list[str]) -> list[tuple[str, Path, Callable[[], Any]]]:
    """(option, path, write) of each output asked for, in the order they are written; ``note``
    says what was flown differently from the scenario's file, ``overrides`` the --set given."""
    def record() -> None:
        from quadmfc import recording

        title = f"{logs[0].scenario.name}: " + " vs ".join(log.controller for log in logs)
        recording.write(logs, record_path, title=title, note=note)

    def results() -> None:
        out = [_result(log, m) for log, m in zip(logs, metrics, strict=True)]
        _write_json(json_path, out if many else out[0])

    def table() -> None:
        from quadmfc.export import export as export_logs

        export_logs(logs, export, overrides)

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
        "--ctrl", help="The [controller.NAME] of the scenario to fly (default ipd).")] = None,
    sets: SetOpt = None, seed: SeedOpt = None, out: OutOpt = None,
    no_record: NoRecordOpt = False, json_path: JsonOpt = None, export: ExportOpt = None,
    plot: PlotOpt = None, quiet: QuietOpt = False, with_: WithOpt = None,
) -> None:
    """Fly one scenario with one controller: a recording, a metrics table, and more on request."""
    # a list, so that a second --ctrl is an error rather than silently the only one flown
    if ctrl and len(ctrl) > 1:
        _fail(f"--ctrl given {len(ctrl)} times; run flies one controller, compare flies "
              f"several: quadmfc compare {scenario} " + " ".join(f"--ctrl {c}" for c in ctrl))
    name = ctrl[0] if ctrl else "ipd"
    _fly_and_report(scenario, [name], sets, seed, out, no_record, json_path, export, plot,
                    quiet, "{scenario}-" + name + ".rrd", fragments=with_)


@app.command()
def compare(
    scenario: Annotated[str, typer.Argument(help="A bundled scenario's name or a TOML path.")],
    ctrl: Annotated[list[str] | None, typer.Option(
        "--ctrl", help="A controller to fly (repeatable); default the scenario's list.")] = None,
    sets: SetOpt = None, seed: SeedOpt = None, out: CompareOutOpt = None,
    no_record: NoRecordOpt = False, json_path: JsonOpt = None, export: ExportOpt = None,
    plot: PlotOpt = None, quiet: QuietOpt = False,
    metric: Annotated[list[str] | None, typer.Option(
        "--metric", metavar="NAME.AXIS",
        help="Show only this metric's row in the table, e.g. rmse.3d (repeatable; default all; "
             "--json has all).")] = None,
    with_: WithOpt = None,
) -> None:
    """Fly one scenario with several controllers: one overlaid recording, a side-by-side table."""
    controllers = ctrl
    if not controllers:
        try:
            controllers = list(_load(scenario, sets, seed, with_).controllers)
        except BadInput as err:
            _fail(str(err))
    _fly_and_report(scenario, controllers, sets, seed, out, no_record, json_path, export, plot,
                    quiet, "{scenario}-compare.rrd", metric, fragments=with_)


@app.command()
def scenarios() -> None:
    """List the bundled scenarios."""
    from quadmfc import scenario as scenario_mod
    from quadmfc.schema import printable

    files = scenario_mod.bundled()
    width = max(len(n) for n in files)
    for name in files:
        s = scenario_mod.load(name)
        _out(f"{name.ljust(width)}  {printable(s.description)}")


@app.command("controllers")
def controllers_cmd() -> None:
    """List the controller kinds known by name: built-in and installed (entry points, listed
    with their import path but not imported: that would execute them)."""
    from quadmfc import controllers as ctrl

    kinds = ctrl.available()
    width = max(len(k) for k in kinds)
    for kind, path in kinds.items():
        if kind in ctrl.BUILTIN:
            _out(f"{kind.ljust(width)}  {ctrl.summary(ctrl.resolve(kind))}")
        else:
            _out(f"{kind.ljust(width)}  not loaded: an installed plug-in  [{path}]")


@app.command()
def show(
    scenario: Annotated[str, typer.Argument(help="A bundled scenario's name or a TOML path.")],
    sets: SetOpt = None, seed: SeedOpt = None,
) -> None:
    """Print the fully resolved scenario, every default filled in, as TOML `run` accepts. A
    controller table of a kind that is not built in is printed as given, not validated (that
    would execute its code): a comment says so."""
    from quadmfc import scenario as scenario_mod
    from quadmfc.schema import printable

    try:
        s = _load(scenario, sets, seed)
    except BadInput as err:
        _fail(str(err))
    notes = [f"# [controller.{name}] (kind = {printable(repr(entry.kind))}) is as given, not "
             "validated: that would execute its code; it is when it flies"
             for name, entry in s.controller.items() if not scenario_mod.is_validated(entry)]
    _out("\n".join(notes) + "\n" if notes else "", nl=False)
    _out(scenario_mod.dump(s), nl=False)


@app.command()
def sweep(
    scenario: Annotated[str, typer.Argument(help="A bundled scenario's name or a TOML path.")],
    ctrl: Annotated[list[str] | None, typer.Option(
        "--ctrl", help="A controller to fly (repeatable); default the scenario's list.")] = None,
    sets: SetOpt = None, seed: SeedOpt = None,
    grid: Annotated[list[str] | None, typer.Option(
        "--grid", metavar="KEY=START:STOP:COUNT",
        help="A grid axis: COUNT values from START to STOP, both included, or KEY=[v1, v2] "
             "(repeatable).")] = None,
    random: Annotated[list[str] | None, typer.Option(
        "--random", metavar="KEY=DIST:A:B",
        help="A random axis: uniform:LO:HI, normal:MEAN:STD, loguniform:LO:HI, choice:A,B "
             "(repeatable).")] = None,
    samples: Annotated[int | None, typer.Option(
        help="Draws of the random axes (default the file's [sweep], else 0).")] = None,
    lhs: Annotated[bool, typer.Option(
        "--lhs", help="Draw the random axes by Latin hypercube, not independently.")] = False,
    seeds: Annotated[int | None, typer.Option(
        help="Flights per point, seeds the scenario's seed + 0, 1, ... (default 1).")] = None,
    combine: Annotated[str | None, typer.Option(
        help="How the grid axes combine: product (every combination, the default) or zip "
             "(the i-th values together).")] = None,
    rng_seed: Annotated[int | None, typer.Option(
        help="Seed of the random axes' draws, not of the flights (default 0).")] = None,
    metric: Annotated[list[str] | None, typer.Option(
        "--metric", metavar="NAME.AXIS",
        help="A metric to summarise, e.g. rmse.3d (repeatable; default rmse.3d; the result "
             "file has them all).")] = None,
    out: Annotated[Path | None, typer.Option(
        help="The result file (.parquet); default runs/<scenario>-sweep.parquet.")] = None,
    memory_gb: Annotated[float, typer.Option(
        help="Memory budget of the whole process, GB: batches are cut to fit (default 1).")] = 1.0,
    chunk_flights: Annotated[int | None, typer.Option(
        help="At most this many flights per batch (default: as many as the memory allows).")
    ] = None,
    backend: Annotated[str, typer.Option(
        help="Where the batches fly: local (this process, the default) or ray.")] = "local",
    address: Annotated[str | None, typer.Option(
        help="Ray cluster address (default RAY_ADDRESS, else a local Ray).")] = None,
    json_path: JsonOpt = None,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Draw each summarised metric against each swept numeric key, per "
                       "controller: the median, a 5-95 % band, the failures marked (seeds "
                       "alone: each metric's distribution) (.png or .svg); default none.")
    ] = None,
    record_worst: Annotated[int, typer.Option(
        help="Record the K worst flights per controller by the first --metric, failures "
             "first (default 0: none).")] = 0,
    quiet: QuietOpt = False, with_: WithOpt = None,
) -> None:
    """Fly a population of flights over scenario keys: one Parquet row per flight, a summary."""
    from quadmfc import sweeprun, vehicle

    vehicle.mujoco_log(console=not quiet)
    if backend not in ("local", "ray"):
        _fail(f"--backend: got {backend!r}, expected local or ray")
    code = sweeprun.run(sweeprun.Options(
        scenario, ctrl or [], sets or [], seed, grid or [], random or [], samples, lhs, seeds,
        combine, rng_seed, metric or [], out, memory_gb, chunk_flights, backend, address,
        json_path, plot, record_worst, quiet, tuple(with_ or ())))
    if code:
        raise typer.Exit(code)


@app.command()
def tune(
    scenarios: Annotated[list[str], typer.Argument(
        help="Bundled scenario names or TOML paths: the cost is their weighted mean.")],
    ctrl: Annotated[str, typer.Option(
        "--ctrl", help="The [controller.NAME] to tune (default ipd).")] = "ipd",
    budget_per_param: Annotated[int, typer.Option(
        help="Flights per tuned value per CMA-ES seed (the total is printed).")] = 100,
    budget: Annotated[int | None, typer.Option(
        hidden=True, help="Replaced by --budget-per-param.")] = None,
    cma_seeds: Annotated[int, typer.Option(
        help="Seeds to tune from (at least 3): the fragment is the best one's, the spread over "
             "them is printed.")] = 3,
    param: Annotated[list[str] | None, typer.Option(
        "--param", metavar="NAME[.AXIS]",
        help="A parameter (or one axis of it) to tune; default all numeric ones.")] = None,
    tie: Annotated[str | None, typer.Option(
        metavar="AXES",
        help="Tune these axes of every vector parameter as one value (say xy).")] = None,
    span: Annotated[float, typer.Option(
        help="Search each value within [start / SPAN, start * SPAN].")] = 10.0,
    weight: Annotated[list[str] | None, typer.Option(
        "--weight", metavar="SCENARIO=W",
        help="A scenario's weight in the cost (default 1 each). Repeatable.")] = None,
    effort_weight: Annotated[float, typer.Option(
        help="Weight of the control effort per second in the cost, s^4/m (default 0.01).")
    ] = 0.01,
    penalty: Annotated[float, typer.Option(
        help="Cost of a flight that failed, m (default 10).")] = 10.0,
    flag_penalty: Annotated[float, typer.Option(
        help="Added to the cost of a flight flagged as oscillating, m (default 1).")] = 1.0,
    seeds: Annotated[int, typer.Option(
        help="Flights per scenario and candidate, seeds the scenario's + 0, 1, ... (default 1).")
    ] = 1,
    popsize: Annotated[int | None, typer.Option(
        help="CMA-ES population size (default 4 + 3 ln(parameters)).")] = None,
    rng_seed: Annotated[int, typer.Option(
        help="The first CMA-ES seed (then +1, +2, ...; default 1).")] = 1,
    sets: SetOpt = None, with_: WithOpt = None,
    out: Annotated[Path | None, typer.Option(
        help="Write the tuned [controller.NAME_tuned] fragment here (.toml); default "
             "runs/<ctrl>_tuned.toml. Finished generations are kept in <out>.state.json "
             "until the end: the same command run again resumes from them.")] = None,
    json_path: JsonOpt = None,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Draw the cost per generation, the best and the median of the "
                       "population (.png or .svg); default none.")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Tune a controller's parameters on the weighted mean cost over scenarios, from several
    CMA-ES seeds; exit 3 if some flights ended in controller_error."""
    from quadmfc import tune as tune_mod
    from quadmfc import vehicle
    from quadmfc.schema import ConfigError

    vehicle.mujoco_log(console=not quiet)
    if budget is not None:  # the old option: its total cannot be read as the new one
        _fail(f"--budget {budget}: the budget is now flights per tuned value per CMA-ES seed: "
              "--budget-per-param (the total is printed)")
    out = out or Path("runs") / f"{ctrl}_tuned.toml"
    state_path = out.parent / f"{out.name}.state.json"
    try:
        loaded = [_load(name, sets, None, with_) for name in scenarios]
        # the tuned controller's table validated, its contract checked, before any flight
        loaded = [_flown(s, [ctrl], name) if ctrl in s.controller else s
                  for s, name in zip(loaded, scenarios, strict=True)]
        weights = _tune_weights(scenarios, loaded, weight or [])
        cost = tune_mod.Cost(effort_weight, penalty, flag_penalty)
        inputs = command_inputs(scenarios, with_, loaded)
        if json_path is not None and json_path.resolve() == state_path.resolve():
            raise BadInput(f"--json {json_path}: is the state file of --out {out}; choose "
                           "another path")
        for option, path, suffixes in (("--out", out, (".toml",)), ("--json", json_path, ()),
                                       ("--plot", plot, ()),
                                       ("--out", state_path, (".json",))):
            if path is not None:
                _check_writable(option, path, suffixes, inputs)
        args = (loaded, ctrl, budget_per_param, param or (), cost, popsize, rng_seed, seeds,
                cma_seeds, span, tie or "", weights)
        _, space = tune_mod.check(loaded, ctrl, param or (), tie or "", span, cma_seeds,
                                  rng_seed, seeds)
        lam, generations = tune_mod.plan(len(space), len(loaded), budget_per_param, popsize,
                                         seeds)
        state = tune_mod.State(state_path, tune_mod.stamp(*args))
        done = state.load()
    except (BadInput, ConfigError) as err:
        _fail(str(err))
    per_candidate = len(loaded) * seeds
    total = per_candidate * (1 + max(cma_seeds, 0) * generations * lam)
    if not quiet:
        method = "CMA-ES" if len(space) > 1 else "a 1-D grid refine (CMA-ES needs 2 values)"
        _out(f"tuning {ctrl} on {' + '.join(s.name for s in loaded)}: {len(space)} values ("
             + ", ".join(d.name for d in space) + f") by {method}, {cma_seeds} seeds from "
             f"{rng_seed}, {generations} generations of {lam} x {per_candidate} flights each; "
             f"{budget_per_param} flights per value per seed: {total} flights in all")
        _out("cost: weighted mean over scenarios (weights " + ", ".join(
            f"{s.name} {w:g}" for s, w in zip(loaded, weights, strict=True)) + ") of rmse_3d + "
             f"{effort_weight:g} x effort per second, + {flag_penalty:g} m if oscillating, "
             f"{penalty:g} m if failed")
        if done:
            typer.echo(f"resuming: {done} of {generations} generations from {state_path}",
                       err=True)
    show = not quiet and sys.stderr.isatty()
    bar = (typer.progressbar(length=total, label=f"tuning {ctrl}", file=sys.stderr,
                             show_eta=True) if show else contextlib.nullcontext())
    try:
        with bar:
            result = tune_mod.tune(*args, progress=bar.update if show else None, state=state)
    except ConfigError as err:
        _fail(str(err))
    except KeyboardInterrupt as stop:
        kept = tune_mod.State(state_path, state.stamp).load() if state_path.exists() else 0
        best = (f" (best cost so far {stop.best:.6g})"
                if isinstance(stop, tune_mod.Interrupted) and stop.best is not None else "")
        typer.echo(f"quadmfc: interrupted; {kept} of {generations} generations kept in "
                   f"{state_path}{best}; run the same command again to continue"
                   if kept else "quadmfc: interrupted before a generation finished; nothing "
                   "kept", err=True)
        raise typer.Exit(130) from None
    fragment = result.fragment()
    outputs = [("--out", out, lambda: _write_text(out, fragment))]
    if json_path is not None:
        outputs.append(("--json", json_path, lambda: _write_json(json_path, _tune_json(
            result, scenarios, sets, with_, param, tie, cost, popsize, lam, generations,
            rng_seed, seeds, fragment))))
    if plot is not None:
        outputs.append(("--plot", plot, lambda: tune_mod.figure(
            result, plot, " + ".join(result.scenarios))))
    written, failed = _write_all(outputs)
    if not quiet:
        _out(_tune_table(result))
        _out(fragment.rstrip())
        for path in written:
            _out(f"wrote {_path(path)}")
    for w in result.warnings:
        typer.echo(f"quadmfc: warning: {w}", err=True)
    if state.error is not None:
        _error(f"{state_path}: cannot write: {state.error.strerror or state.error} (the "
               "finished generations could not be kept for a resume)")
    if failed or state.error is not None:
        raise typer.Exit(1)
    state.remove()
    if dict(result.statuses).get("controller_error"):
        typer.echo(f"quadmfc: {dict(result.statuses)['controller_error']} flights ended in "
                   "controller_error (the controller's own fault; cost --penalty)", err=True)
        raise typer.Exit(3)


def _tune_weights(names: list[str], loaded: list, given: list[str]) -> list[float]:
    """``--weight SCENARIO=W`` (by the argument or the scenario's name) as one weight per
    scenario, 1 where not given; BadInput on a bad one."""
    import math

    weights = [1.0] * len(loaded)
    seen = set()
    for text in given:
        key, sep, raw = text.partition("=")
        where = [i for i, (n, s) in enumerate(zip(names, loaded, strict=True))
                 if key.strip() in (n, s.name)]
        if not sep or not where:
            raise BadInput(f"--weight {text}: expected SCENARIO=W with SCENARIO one of "
                           + ", ".join(s.name for s in loaded))
        try:
            value = float(raw)
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or value < 0:
            raise BadInput(f"--weight {text}: expected a finite weight >= 0")
        if where[0] in seen:
            raise BadInput(f"--weight {text}: {key.strip()} is given twice")
        seen.add(where[0])
        weights[where[0]] = value
    if not any(weights):
        raise BadInput("--weight: every weight is 0; expected at least one above 0")
    return weights


def _tune_table(result) -> str:
    """The costs: the weighted mean and each scenario, at the start and tuned, each seed."""
    rows = [["cost", "weight", "start", "tuned", *(f"seed {s.seed}" for s in result.seeds)]]
    rows.append(["mean", "-", _fmt(result.start_cost), _fmt(result.cost),
                 *(_fmt(s.cost) for s in result.seeds)])
    for i, name in enumerate(result.scenarios):
        rows.append([name, f"{result.weights[i]:g}", _fmt(result.start_costs[i]),
                     _fmt(result.costs[i]), *(_fmt(s.costs[i]) for s in result.seeds)])
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
             for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lo, med, hi = result.spread
    best = min(result.seeds, key=lambda s: s.cost).seed
    lines.append(f"over {len(result.seeds)} seeds: min {_fmt(lo)}, median {_fmt(med)}, max "
                 f"{_fmt(hi)} (the fragment is seed {best}'s); {result.flights} flights")
    if result.on_bound:
        lines.append("ON A BOUND: " + ", ".join(result.on_bound) + " (widen with --span)")
    return "\n".join(lines)


def _tune_json(result, scenarios, sets, fragments, param, tie, cost, popsize, lam,
               generations, rng_seed, seeds, fragment) -> dict[str, Any]:
    import dataclasses

    from quadmfc.schema import to_table

    def by_scenario(values) -> dict[str, Any]:
        return dict(zip(result.scenarios, values, strict=True))

    lo, med, hi = result.spread
    return {
        "controller": result.controller, "kind": result.kind, "scenarios": scenarios,
        "set": sets or [], "param": param or [],
        "with": [{"path": str(f), "text": Path(f).read_text(encoding="utf-8-sig")}
                 for f in fragments or ()],
        "tie": tie or "", "dims": list(result.dims), "method": result.method,
        "span": result.span, "weights": by_scenario(result.weights),
        "cost_terms": {**dataclasses.asdict(cost), "formula": (
            "weighted mean over scenarios of the mean over noise seeds of: rmse_3d + "
            "effort_weight * control_effort_3d / duration_s (+ flag_penalty if oscillating); "
            "penalty if failed")},
        "budget_per_param": result.budget_per_param, "popsize": popsize, "population": lam,
        "generations": generations, "cma_seeds": [s.seed for s in result.seeds],
        "rng_seed": rng_seed, "noise_seeds": seeds, "flights": result.flights,
        "start_cost": result.start_cost, "start_costs": by_scenario(result.start_costs),
        "cost": result.cost, "costs": by_scenario(result.costs),
        "spread": {"min": lo, "median": med, "max": hi},
        "per_seed": [{"seed": s.seed, "cost": s.cost, "costs": by_scenario(s.costs),
                      "failed": by_scenario(s.failed), "flagged": by_scenario(s.flagged),
                      "params": to_table(s.params),
                      "history": [{"best": b, "median": m} for b, m in s.history]}
                     for s in result.seeds],
        "on_bound": list(result.on_bound), "warnings": list(result.warnings),
        "statuses": dict(result.statuses), "fragment": fragment, "versions": versions(),
        "format": FORMAT}


@app.command()
def report(
    folder: Annotated[Path, typer.Argument(help="The folder to write the report into.")] = Path(
        "report"),
    quick: Annotated[bool, typer.Option(
        "--quick", help="Shorter flights, fewer seeds, a small tuning budget (under a minute): "
                        "checks the machinery, not the science.")] = False,
    quiet: QuietOpt = False,
) -> None:
    """Fly everything and write a self-contained HTML report (and its Markdown twin).

    Each finished section is kept in FOLDER/data; the same command rerun after an interruption
    (Ctrl-C, SIGTERM, kill -9, a full disk) resumes from there."""
    from quadmfc import report as report_mod
    from quadmfc import vehicle

    vehicle.mujoco_log(console=not quiet)
    if folder.exists() and not folder.is_dir():
        _fail(f"{folder}: is not a folder")
    show = not quiet and sys.stderr.isatty()
    kept = f"{folder / report_mod.DATA}: rerun the same command to resume"
    try:
        made = report_mod.build(
            folder, quick, progress=(lambda what: typer.echo(f"quadmfc: {what}", err=True))
            if show else (lambda what: None))
    except report_mod.BadFolder as err:
        _fail(str(err))
    except report_mod.WriteError as err:
        _error(f"{err}; the page was not written; {len(err.kept)} finished section(s) kept in "
               f"{kept}")
        raise typer.Exit(1) from None
    except report_mod.Interrupted as stop:
        typer.echo(f"quadmfc: interrupted; {len(stop.kept)} finished section(s) kept in "
                   f"{kept}", err=True)
        raise typer.Exit(130) from None
    if not quiet:
        again = (f" ({len(made.resumed)} section(s) kept from an earlier run)"
                 if made.resumed else "")
        _out(f"wrote {_path(made.html)} and {_path(made.markdown)} in {made.seconds:.0f} s"
             f"{again}")


def _write_text(path: Path, text: str) -> None:
    from quadmfc.outfile import replacing

    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def main() -> None:
    """Run the command; a failed write to stdout is one line on stderr and exit 1, a warning
    one line on stderr."""
    if not isinstance(sys.stdout, _Stdout):
        sys.stdout = _Stdout(sys.stdout)
    warnings.showwarning = _warning
    try:
        app()
    except WriteFailed as err:
        _error(str(err))
        sys.exit(1)
