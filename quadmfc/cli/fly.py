"""``quadmfc run`` and ``quadmfc compare``: fly one scenario with one controller or several,
print the metrics table, write the recording, results, flight log and figures asked for.

With the environment variable ``QUADMFC_ANNOUNCE=1``, both print
``quadmfc: flying <scenario> with <controller>`` on stderr as each flight's loop starts, for
tests and scripts that wait for a run to be in flight (say, before signalling it).
"""

import contextlib
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from quadmfc.cli.app import app
from quadmfc.cli.inputs import (
    check_controllers,
    checked_flown,
    command_inputs,
    load_scenario,
    metric_names,
)
from quadmfc.cli.io import (
    BadInput,
    check_writable,
    echo,
    error,
    fail,
    path_text,
    write_all,
    write_json,
)
from quadmfc.cli.options import (
    CompareOutOpt,
    ExportOpt,
    JsonOpt,
    NoRecordOpt,
    OutOpt,
    PlotOpt,
    QuietOpt,
    SeedOpt,
    SetOpt,
    WithOpt,
)
from quadmfc.cli.tables import STAR_ABS, STAR_REL, better, fmt, render
from quadmfc.versions import FORMAT, versions

ANNOUNCE = "QUADMFC_ANNOUNCE"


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
        "engine": log.engine,
        "resolved_scenario": to_table(log.scenario),
        "versions": versions(),
        "metrics": metrics,
    }


def _fly_all(scenario, controllers: list[str], quiet: bool) -> list:
    """Fly each controller in turn; on Ctrl-C stop there, keeping the flights so far."""
    from quadmfc.flight import sim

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


def table(logs, metrics: list[dict], only: list[str] | None = None) -> str:
    """The metrics table ``run`` and ``compare`` print. One flight: a metric a row, its axes
    across. Several: a metric and axis a row, the controllers across, the better (lower
    |value|, beyond round-off) starred, among flights that flew to the end. ``only``
    (``NAME.AXIS``, default all) picks the rows. A flight that ended early has only its
    ``max_abs_error``, said with the time it ended."""
    from quadmfc.outputs.metrics import AXES, UNITS

    def cell(log, name: str, v: float | None) -> str:
        st = log.status[0]
        if v is not None and not st.completed:
            return f"{fmt(v)} until t = {st.t_s:.4g} s"
        return fmt(v)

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
                best = better(vals) if comparable else None
                if best is not None:
                    cells[best] += " *"
                rows.append([name, UNITS[name], axis, *cells])
    out = [*render(rows), ""]
    out += [f"{log.controller}: {log.status[0].message}" for log in logs]
    if len(logs) > 1:
        out.append(f"* the better value (lower magnitude) beyond round-off ({STAR_REL:g} "
                   f"relative, {STAR_ABS:g} absolute), among flights that flew to the end")
    return "\n".join(out)


def _fly_and_report(name, controllers, sets, seed, out, no_record, json_path, export, plot,
                    quiet, default_out: str, metric: list[str] | None = None,
                    fragments: list[Path] | None = None) -> None:
    from quadmfc import scenario as scenario_mod

    try:
        only = metric_names(metric)
        if no_record and out is not None:
            raise BadInput(f"--out {out}: contradicts --no-record; give one or the other")
        scenario = load_scenario(name, sets, seed, fragments)
        check_controllers(scenario, controllers)
        # named after the file, not the scenario's name: `run my_square.toml` keeps square's
        stem = scenario_mod.resolve_path(name).stem
        # what was flown differently from the file, for the titles of figures and recordings
        note = ", ".join(scenario_mod.differences(scenario, load_scenario(name, None, None)))
        record_path = None if no_record else (out or Path("runs") / default_out.format(
            scenario=stem))
        inputs = command_inputs([name], fragments, [scenario])
        for option, path in (("--out", record_path), ("--json", json_path),
                             ("--export", export), ("--plot", plot)):
            if path is not None:
                check_writable(option, path, inputs=inputs)
        source = str(scenario_mod.resolve_path(name)) + (" (with --set)" if sets else "")
        scenario = checked_flown(scenario, controllers, source)
    except BadInput as err:
        fail(str(err))

    from quadmfc.flight import vehicle
    from quadmfc.outputs import metrics as metrics_mod
    from quadmfc.schema import ConfigError

    vehicle.mujoco_log(console=not quiet)
    try:
        logs = _fly_all(scenario, controllers, quiet)
    except ConfigError as err:  # what the flights would need, found before flying
        fail(str(err))
    metrics = [metrics_mod.compute(log) for log in logs]
    interrupted = any(log.status[0].code == "interrupted" for log in logs)
    outputs = _outputs(logs, metrics, record_path, json_path, export, plot,
                       many=len(controllers) > 1, note=note, overrides=sets or [])
    written, failed = write_all(outputs)
    if not quiet:
        echo(table(logs, metrics, only))
        for path in written:
            echo(f"wrote {path_text(path)}")
        if record_path in written:
            echo(f"open the recording with: rerun {path_text(record_path)}")
    if interrupted:
        typer.echo("quadmfc: interrupted; the flight so far is in the files above", err=True)
    faulty = [log for log in logs if log.status[0].code == "controller_error"]
    for log in faulty:
        error(f"[controller.{log.controller}] ({log.kind}): {log.status[0].message}"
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
        from quadmfc.outputs import recording

        title = f"{logs[0].scenario.name}: " + " vs ".join(log.controller for log in logs)
        recording.write(logs, record_path, title=title, note=note)

    def results() -> None:
        out = [_result(log, m) for log, m in zip(logs, metrics, strict=True)]
        write_json(json_path, out if many else out[0])

    def long_table() -> None:
        from quadmfc.outputs.export import export as export_logs

        export_logs(logs, export, overrides)

    def figure() -> None:
        from quadmfc.outputs.plots import figure

        figure(logs, plot, note)

    return [(option, path, write) for option, path, write in (
        ("--out", record_path, record), ("--json", json_path, results),
        ("--export", export, long_table), ("--plot", plot, figure)) if path is not None]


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
        fail(f"--ctrl given {len(ctrl)} times; run flies one controller, compare flies "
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
            controllers = list(load_scenario(scenario, sets, seed, with_).controllers)
        except BadInput as err:
            fail(str(err))
    _fly_and_report(scenario, controllers, sets, seed, out, no_record, json_path, export, plot,
                    quiet, "{scenario}-compare.rrd", metric, fragments=with_)
