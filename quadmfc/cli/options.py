"""The options several commands share, as typer annotations."""

from pathlib import Path
from typing import Annotated

import typer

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
