"""Helpers of the sweep tests: the command run in this process (fast: no start-up per case),
its exit code and its stderr lines."""

import os
from pathlib import Path

from typer.testing import CliRunner

from quadmfc.cli import app

QUIET = ["--set", "start.on_floor=false", "--set", "start.position_m=[0, 0, 1]",
         "--set", "disturbance=[]", "--set", "duration_s=0.3", "--ctrl", "pd"]
NOISY = [*QUIET, "--set", "noise.position_std_m=0.01"]


def sweep(folder: Path, *args: str):
    """``quadmfc sweep ARGS`` in ``folder``; (exit code, stdout, stderr lines)."""
    here = os.getcwd()
    os.chdir(folder)
    try:
        result = CliRunner().invoke(app, ["sweep", *args])
    finally:
        os.chdir(here)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result.exit_code, result.stdout, result.stderr.strip().splitlines()


def one_line(lines: list[str], *words: str) -> str:
    """The single stderr line, a quadmfc error naming every one of ``words``."""
    assert len(lines) == 1, lines
    assert lines[0].startswith("quadmfc: error: "), lines
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]
