"""``quadmfc sweep``: the command's options; the work is :mod:`quadmfc.cli.sweeprun`'s (imported
when the command runs: it needs pyarrow)."""

from pathlib import Path
from typing import Annotated

import typer

from quadmfc.cli.app import app
from quadmfc.cli.io import fail
from quadmfc.cli.options import JsonOpt, QuietOpt, SeedOpt, SetOpt, WithOpt


@app.command("sweep")
def sweep_command(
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
    from quadmfc.cli import sweeprun
    from quadmfc.flight import vehicle

    vehicle.mujoco_log(console=not quiet)
    if backend not in ("local", "ray"):
        fail(f"--backend: got {backend!r}, expected local or ray")
    code = sweeprun.run(sweeprun.Options(
        scenario, ctrl or [], sets or [], seed, grid or [], random or [], samples, lhs, seeds,
        combine, rng_seed, metric or [], out, memory_gb, chunk_flights, backend, address,
        json_path, plot, record_worst, quiet, tuple(with_ or ())))
    if code:
        raise typer.Exit(code)
