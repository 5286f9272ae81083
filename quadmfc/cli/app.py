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


def _click_errors() -> tuple[type[Exception], type[Exception]]:
    """(UsageError, ClickException) of the click that typer runs on, read off typer's public
    ``BadParameter`` (typer 0.26 and later carry their own copy of click: ``click``'s classes
    would not catch them)."""
    mro = typer.BadParameter.__mro__
    return (next(c for c in mro if c.__name__ == "UsageError"),
            next(c for c in mro if c.__name__ == "ClickException"))


def main() -> None:
    """Run the command; a failed write to stdout is one line on stderr and exit 1, a warning
    one line on stderr, a usage error (an unknown option, a value of the wrong type, a missing
    argument) one line naming it and exit 2, click's own Ctrl-C a KeyboardInterrupt."""
    usage_error, click_error = _click_errors()
    if not isinstance(sys.stdout, Stdout):
        sys.stdout = Stdout(sys.stdout)
    warnings.showwarning = warning_line
    try:
        # not standalone: click would print its usage block (three lines and a blank) itself
        code = app(standalone_mode=False)
    except WriteFailed as err:
        error(str(err))
        sys.exit(1)
    except usage_error as err:
        if type(err).__name__ == "NoArgsIsHelpError":  # bare `quadmfc`: the help, as click does
            typer.echo(err.format_message(), err=True)
            sys.exit(2)
        where = err.ctx.command_path if err.ctx is not None else "quadmfc"
        error(f"{where}: {' '.join(err.format_message().split())} (see {where} --help)")
        sys.exit(2)
    except click_error as err:  # click's other errors (a file it could not open)
        error(" ".join(err.format_message().split()))
        sys.exit(err.exit_code)
    except typer.Abort:  # click turns a Ctrl-C at a prompt or in parsing into this
        raise KeyboardInterrupt from None
    sys.exit(code if isinstance(code, int) else 0)
