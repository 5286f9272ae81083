"""``quadmfc report``: fly everything and write the self-contained HTML report and its
Markdown twin (the work is :mod:`quadmfc.studies.report`'s), resumable section by section."""

import sys
from pathlib import Path
from typing import Annotated

import typer

from quadmfc.cli.app import app
from quadmfc.cli.io import echo, error, fail, path_text
from quadmfc.cli.options import QuietOpt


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
    from quadmfc.flight import vehicle
    from quadmfc.studies import report as report_mod

    vehicle.mujoco_log(console=not quiet)
    if folder.exists() and not folder.is_dir():
        fail(f"{folder}: is not a folder")
    show = not quiet and sys.stderr.isatty()
    kept = f"{folder / report_mod.DATA}: rerun the same command to resume"
    try:
        made = report_mod.build(
            folder, quick, progress=(lambda what: typer.echo(f"quadmfc: {what}", err=True))
            if show else (lambda what: None))
    except report_mod.BadFolder as err:
        fail(str(err))
    except report_mod.WriteError as err:
        error(f"{err}; the page was not written; {len(err.kept)} finished section(s) kept in "
              f"{kept}")
        raise typer.Exit(1) from None
    except report_mod.Interrupted as stop:
        typer.echo(f"quadmfc: interrupted; {len(stop.kept)} finished section(s) kept in "
                   f"{kept}", err=True)
        raise typer.Exit(130) from None
    if not quiet:
        again = (f" ({len(made.resumed)} section(s) kept from an earlier run)"
                 if made.resumed else "")
        echo(f"wrote {path_text(made.html)} and {path_text(made.markdown)} in {made.seconds:.0f} s"
             f"{again}")
