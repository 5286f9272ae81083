"""A tuned fragment flies as it is: ``--with`` on run and compare merges it into the scenario."""

import pytest
from typer.testing import CliRunner

from quadmfc.cli import app

FRAGMENT = '[controller.pd_soft]\nkind = "pd"\nkp = [1.0, 1.0, 2.0]\n'


@pytest.mark.parametrize("command", [["run", "--ctrl", "pd_soft"],
                                     ["compare", "--ctrl", "pd", "--ctrl", "pd_soft"]])
def test_with_merges_the_fragment_on_run_and_compare(tmp_path, monkeypatch, command):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "soft.toml").write_text(FRAGMENT)
    res = CliRunner().invoke(app, [command[0], "hover", *command[1:], "--with", "soft.toml",
                                   "--set", "duration_s=0.5", "--no-record", "-q"])
    assert res.exit_code == 0, (res.output, res.exception)
