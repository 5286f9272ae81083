"""The command line's I/O policy, shared by every command.

Bad input is :class:`BadInput` (one line on stderr, exit 2, nothing flown or written: see
:func:`fail`); an output that cannot be written is one line naming it and the OS error, the
others still written (:func:`write_all`, exit 1); stdout that cannot take a write (a full
device, a closed pipe, ``>&-``) is :class:`WriteFailed` from :class:`Stdout` (exit 1, see
:func:`quadmfc.cli.app.main`). Outputs are checked before anything flies
(:func:`check_writable`) and written to a temporary file renamed into place
(:func:`quadmfc.outputs.outfile.replacing`), so that a Ctrl-C or a full disk never leaves half a
file.
"""

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer


class BadInput(Exception):
    """A one-line message for the user; exit code 2."""


class WriteFailed(Exception):
    """An output that could not be written, as one line for the user; exit code 1."""


def error(message: str) -> None:
    """``quadmfc: error: <message>`` on stderr, one line."""
    from quadmfc.schema import printable

    # escaped, not stripped (click strips ANSI codes off a non-terminal): it names the real file
    typer.echo(f"quadmfc: error: {printable(message)}", err=True)


def fail(message: str) -> None:
    """Bad input: ``message`` as one line on stderr, exit 2."""
    error(message)
    raise typer.Exit(2)


def echo(text: str, nl: bool = True) -> None:
    """Print on stdout (a full device, a closed pipe or no stdout at all: WriteFailed, see
    :class:`Stdout`)."""
    typer.echo(text, nl=nl)


class Stdout:
    """The command's ``sys.stdout``: every write to it (the commands', click's help) that fails,
    on a full device, a closed pipe or a stdout closed at the start (``>&-``), raises
    WriteFailed, which :func:`quadmfc.cli.app.main` says in one line with exit 1."""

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


def warning_line(message, category, filename, lineno, file=None, line=None) -> None:
    """A Python warning (say, a flight whose metrics cannot be computed, a failed contract
    check that does not stop a flight) as one line on stderr: ``warnings.showwarning``."""
    warn(str(message))


def path_text(path: Path) -> str:
    """A path as printed: control, format and separator characters escaped (``\\x1b``), so
    the line stays one line and names the real file, never a stripped or recoloured one."""
    from quadmfc.schema import printable

    return printable(str(path))


def check_writable(option: str, path: Path, suffixes: tuple[str, ...] = (),
                   inputs: dict[Path, str] | None = None) -> None:
    """Before any flying: the path has the right suffix (``suffixes``, or the option's own),
    is none of the command's ``inputs`` (see :func:`quadmfc.cli.inputs.command_inputs`) and
    its folder can take a file; :class:`BadInput` naming the option if not."""
    from quadmfc.outputs import export, plots
    from quadmfc.outputs.outfile import name_max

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


def write_json(path: Path, data: Any) -> None:
    """``data`` as JSON at ``path`` (replaced whole: never half a file); NaN and inf refused."""
    from quadmfc.outputs.outfile import replacing

    with replacing(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def write_all(outputs: list[tuple[str, Path, Callable[[], Any]]]) -> tuple[list, list]:
    """Write each output; one that fails is said in one line and the others still written.
    Ctrl-C here (a second one, or the first) stops the writing: what was and was not written is
    said, exit 130. Returns (paths written, paths failed)."""
    written, failed = [], []
    for i, (option, path, write) in enumerate(outputs):
        try:
            write()
        except OSError as err:
            error(f"{option} {path}: cannot write: {err.strerror or err}")
            failed.append(path)
        except KeyboardInterrupt:
            done = ", ".join(str(p) for p in written) or "nothing"
            typer.echo(f"quadmfc: interrupted while writing; written: {done}; not written: "
                       + ", ".join(str(p) for _, p, _ in outputs[i:]), err=True)
            raise typer.Exit(130) from None
        else:
            written.append(path)
    return written, failed


def write_text(path: Path, text: str) -> None:
    """``text`` (UTF-8) at ``path``, replaced whole."""
    from quadmfc.outputs.outfile import replacing

    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def warn(message: str) -> None:
    """``quadmfc: warning: <message>`` on stderr, one line."""
    from quadmfc.schema import printable

    typer.echo(f"quadmfc: warning: {printable(message)}", err=True)
