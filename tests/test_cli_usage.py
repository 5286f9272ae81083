"""Usage errors of the real command (an unknown option or command, a value of the wrong type,
a missing argument): one line on stderr naming the input, exit 2, nothing on stdout; click's
usage block is not printed."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize(("args", "names"), [
    (["run", "hover", "--seed", "abc"], ["quadmfc run", "'--seed'", "valid integer"]),
    (["sweep", "hover", "--seeds", "1.5"], ["quadmfc sweep", "'--seeds'"]),
    (["tune", "square", "--ctrl", "pd", "--span", "wide"], ["quadmfc tune", "'--span'"]),
    (["run", "hover", "--bogus"], ["quadmfc run", "--bogus"]),
    (["run"], ["quadmfc run", "'scenario'"]),
    (["fly"], ["No such command 'fly'"]),
])
def test_a_usage_error_is_one_line_naming_it(args, names):
    proc = subprocess.run([sys.executable, "-m", "quadmfc", *args], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("quadmfc: error: ") and "--help" in lines[0]
    for name in names:
        assert name in lines[0], lines[0]


def test_help_and_version_still_exit_0():
    for args in (["--help"], ["run", "--help"], ["--version"]):
        proc = subprocess.run([sys.executable, "-m", "quadmfc", *args], capture_output=True,
                              text=True, timeout=60)
        assert proc.returncode == 0 and proc.stdout and not proc.stderr, (args, proc.stderr)
