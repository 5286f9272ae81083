"""The ``quadmfc`` command (and ``python cli.py`` from a checkout): fly, compare, inspect,
sweep, tune, report.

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

The modules: :mod:`~quadmfc.cli.app` (the typer app, its callback, :func:`main`),
:mod:`~quadmfc.cli.io` (bad input, failed writes, stdout, the output writing and the exit-code
policy), :mod:`~quadmfc.cli.inputs` (the scenario and the files a command reads),
:mod:`~quadmfc.cli.options` (the shared options), :mod:`~quadmfc.cli.tables` (the one number
format and table layout), and one module per command family: :mod:`~quadmfc.cli.fly` (run,
compare), :mod:`~quadmfc.cli.info` (show, scenarios, controllers, vehicles),
:mod:`~quadmfc.cli.sweep` (with :mod:`~quadmfc.cli.sweeprun`), :mod:`~quadmfc.cli.tune`,
:mod:`~quadmfc.cli.report`.

Start-up stays lean: rerun, matplotlib, pyarrow and mujoco are imported only by the commands
that use them (this package imports the command modules, which register themselves on
:data:`app`, and nothing heavy).
"""

from quadmfc.cli.app import app, main

# the command modules register their commands on the app as they are imported, in the order
# --help lists them
# isort: off
from quadmfc.cli import fly, info, sweep, tune, report  # noqa: E402, F401
# isort: on

__all__ = ["app", "main"]
