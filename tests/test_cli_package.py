"""The command line as a package (quadmfc/cli/): its entry points, and ``run --with``."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from quadmfc.cli import app

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("command", [["-m", "quadmfc"], [str(ROOT / "cli.py")]],
                         ids=["python -m quadmfc", "python cli.py"])
def test_entry_points_run_the_command(command):
    proc = subprocess.run([sys.executable, *command, "--version"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.startswith("quadmfc "), proc.stderr


@pytest.mark.parametrize("command", ["run", "compare"])
def test_a_fragment_given_to_run_or_compare_is_flown(tmp_path, command):
    # run's --with used to arrive as --metric: a traceback instead of a flight
    fragment = tmp_path / "f.toml"
    fragment.write_text('[controller.ipd]\nkind = "ipd"\nkp = [1.5, 2.5, 3.5]\n')
    out = tmp_path / "r.json"
    result = CliRunner().invoke(app, [command, "hover", "--set", "duration_s=0.3", "--ctrl",
                                      "ipd", "--no-record", "--json", str(out), "--with",
                                      str(fragment), "-q"])
    assert result.exit_code == 0, result.output
    flown = json.loads(out.read_text())
    flown = flown if isinstance(flown, dict) else flown[0]
    assert flown["resolved_scenario"]["controller"]["ipd"]["kp"] == [1.5, 2.5, 3.5]
