"""``quadmfc tune``: a controller's parameters tuned on the weighted mean cost over scenarios,
from several CMA-ES seeds (the work is :mod:`quadmfc.studies.tune`'s); the costs as a table, the
tuned fragment, the state kept for a resume."""

import contextlib
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from quadmfc.cli.app import app
from quadmfc.cli.inputs import checked_flown, command_inputs, load_scenario
from quadmfc.cli.io import (
    BadInput,
    check_writable,
    echo,
    error,
    fail,
    path_text,
    warn,
    write_all,
    write_json,
    write_text,
)
from quadmfc.cli.options import JsonOpt, QuietOpt, SetOpt, WithOpt
from quadmfc.cli.tables import fmt, render
from quadmfc.versions import FORMAT, versions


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
        help="Search each value within [start / SPAN, start * SPAN]; SPAN in (1, 1e6].")] = 10.0,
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
    from quadmfc.flight import vehicle
    from quadmfc.schema import ConfigError
    from quadmfc.studies import tune as tune_mod

    vehicle.mujoco_log(console=not quiet)
    if budget is not None:  # the old option: its total cannot be read as the new one
        fail(f"--budget {budget}: the budget is now flights per tuned value per CMA-ES seed: "
             "--budget-per-param (the total is printed)")
    out = out or Path("runs") / f"{ctrl}_tuned.toml"
    state_path = out.parent / f"{out.name}.state.json"
    try:
        loaded = [load_scenario(name, sets, None, with_) for name in scenarios]
        # the tuned controller's table validated, its contract checked, before any flight
        loaded = [checked_flown(s, [ctrl], name) if ctrl in s.controller else s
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
                check_writable(option, path, suffixes, inputs)
        args = (loaded, ctrl, budget_per_param, param or (), cost, popsize, rng_seed, seeds,
                cma_seeds, span, tie or "", weights)
        _, space = tune_mod.check(loaded, ctrl, param or (), tie or "", span, cma_seeds,
                                  rng_seed, seeds)
        lam, generations = tune_mod.plan(len(space), len(loaded), budget_per_param, popsize,
                                         seeds)
        state = tune_mod.State(state_path, tune_mod.stamp(*args))
        done = state.load()
    except (BadInput, ConfigError) as err:
        fail(str(err))
    per_candidate = len(loaded) * seeds
    total = per_candidate * (1 + max(cma_seeds, 0) * generations * lam)
    if not quiet:
        method = "CMA-ES" if len(space) > 1 else "a 1-D grid refine (CMA-ES needs 2 values)"
        echo(f"tuning {ctrl} on {' + '.join(s.name for s in loaded)}: {len(space)} values ("
             + ", ".join(d.name for d in space) + f") by {method}, {cma_seeds} seeds from "
             f"{rng_seed}, {generations} generations of {lam} x {per_candidate} flights each; "
             f"{budget_per_param} flights per value per seed: {total} flights in all")
        echo("cost: weighted mean over scenarios (weights " + ", ".join(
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
        fail(str(err))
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
    outputs = [("--out", out, lambda: write_text(out, fragment))]
    if json_path is not None:
        outputs.append(("--json", json_path, lambda: write_json(json_path, _tune_json(
            result, scenarios, sets, with_, param, tie, cost, popsize, lam, generations,
            rng_seed, seeds, fragment))))
    if plot is not None:
        outputs.append(("--plot", plot, lambda: tune_mod.figure(
            result, plot, " + ".join(result.scenarios))))
    written, failed = write_all(outputs)
    if not quiet:
        echo(_tune_table(result))
        echo(fragment.rstrip())
        for path in written:
            echo(f"wrote {path_text(path)}")
    for w in result.warnings:
        warn(w)
    if state.error is not None:
        error(f"{state_path}: cannot write: {state.error.strerror or state.error} (the "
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
    rows.append(["mean", "-", fmt(result.start_cost), fmt(result.cost),
                 *(fmt(s.cost) for s in result.seeds)])
    for i, name in enumerate(result.scenarios):
        rows.append([name, f"{result.weights[i]:g}", fmt(result.start_costs[i]),
                     fmt(result.costs[i]), *(fmt(s.costs[i]) for s in result.seeds)])
    lines = render(rows)
    lo, med, hi = result.spread
    best = min(result.seeds, key=lambda s: s.cost).seed
    lines.append(f"over {len(result.seeds)} seeds: min {fmt(lo)}, median {fmt(med)}, max "
                 f"{fmt(hi)} (the fragment is seed {best}'s); {result.flights} flights")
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
