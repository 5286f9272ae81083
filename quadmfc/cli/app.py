"""The ``quadmfc`` typer app: its callback (``--version``, warnings as one line) and
:func:`main`, which runs it under the I/O policy of :mod:`quadmfc.cli.io`.

The commands register themselves on :data:`app` from their modules (:mod:`quadmfc.cli`
imports them all); this module imports none of them.
"""

import sys
import warnings
from typing import Annotated

import typer

from quadmfc import __version__
from quadmfc.cli.io import Stdout, WriteFailed, echo, error, warning_line
from quadmfc.versions import versions

app = typer.Typer(
    add_completion=False, no_args_is_help=True, rich_markup_mode=None,
    pretty_exceptions_enable=False,
    help="MuJoCo testbed for quadrotor position control: the paper's PD and model-free iPD.",
)


def _version(value: bool) -> None:
    if value:
        others = ", ".join(f"{k} {v}" for k, v in versions().items() if k != "quadmfc")
        echo(f"quadmfc {__version__} ({others})")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """quadmfc: fly the paper's scenarios with PD, iPD and more; record, measure, plot."""
    warnings.showwarning = warning_line


def main() -> None:
    """Run the command; a failed write to stdout is one line on stderr and exit 1, a warning
    one line on stderr."""
    if not isinstance(sys.stdout, Stdout):
        sys.stdout = Stdout(sys.stdout)
    warnings.showwarning = warning_line
    try:
        app()
    except WriteFailed as err:
        error(str(err))
        sys.exit(1)
