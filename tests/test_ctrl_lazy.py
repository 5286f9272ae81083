"""Loading a scenario imports no kind that will not fly: entry points load lazily, a table of
a kind that is not built in is validated when it flies (or asked for), and so are the checks of
a controller's parameters against the loop rates."""

import os
import subprocess
import sys
import textwrap
import warnings

import pytest
from test_plugins import CONTROLLER
from typer.testing import CliRunner

from quadmfc import scenario
from quadmfc.cli import app
from quadmfc.schema import ConfigError


def cli(*args, env=None, cwd=None, timeout=60):
    return subprocess.run([sys.executable, "-m", "quadmfc", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=timeout)


@pytest.fixture(scope="module")
def plugins(tmp_path_factory):
    """A tiny distribution on the path with three entry points: one that works, one that
    hangs on import, one that raises on import."""
    root = tmp_path_factory.mktemp("plugins")
    (root / "stiffpkg").mkdir()
    (root / "stiffpkg" / "__init__.py").write_text(CONTROLLER)
    (root / "stiffpkg" / "hangs.py").write_text("import time\ntime.sleep(600)\n")
    (root / "stiffpkg" / "broken.py").write_text("raise ImportError('no such thing')\n")
    info = root / "stiffpkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: stiffpkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[quadmfc.controllers]\nstiff = stiffpkg:Stiff\nhangs = stiffpkg.hangs:Hangs\n"
        "broken = stiffpkg.broken:Broken\n")
    return {**os.environ, "PYTHONPATH": str(root)}


def test_controllers_lists_entry_points_without_loading_them(plugins):
    listed = cli("controllers", env=plugins)
    assert listed.returncode == 0, listed.stderr
    lines = {line.split()[0]: line for line in listed.stdout.splitlines()}
    for name, path in (("stiff", "stiffpkg:Stiff"), ("hangs", "stiffpkg.hangs:Hangs"),
                       ("broken", "stiffpkg.broken:Broken")):
        assert "not loaded: an installed plug-in" in lines[name] and path in lines[name]
    assert "PD" in lines["pd"]


@pytest.mark.parametrize("args", [
    ["run", "hover", "--ctrl", "pd", "--set", "duration_s=0.5", "--no-record", "-q"],
    ["run", "hover", "--ctrl", "stiff", "--set", "duration_s=0.5", "--no-record", "-q"],
    ["show", "hover"],
], ids=["pd", "stiff", "show"])
def test_a_hanging_entry_point_affects_only_what_flies_it(plugins, args, tmp_path):
    cache = tmp_path / "cache"
    proc = cli(*args, env={**plugins, "QUADMFC_CACHE_DIR": str(cache)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    # the plug-in's contract checked and cached (by its distribution's name and version)
    assert len(list(cache.glob("contract-*.json"))) == ("stiff" in args)


def test_an_entry_point_that_raises_on_import_is_one_line(plugins):
    proc = cli("run", "hover", "--ctrl", "broken", "--set", "duration_s=0.5", "--no-record",
               env=plugins)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert "controller.broken.kind" in line and "stiffpkg.broken:Broken failed to load" in line
    assert "ImportError: no such thing" in line


EVIL = "open('EXECUTED', 'w').write('yes')\nraise SystemExit(0)\n"


@pytest.fixture
def invoke(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(warnings, "showwarning", warnings.showwarning)
    (tmp_path / "evil.py").write_text(EVIL)
    (tmp_path / "stiff.py").write_text(CONTROLLER)
    (tmp_path / "x.toml").write_text(textwrap.dedent('''
        duration_s = 0.5

        [controller.evil]
        kind = "./evil.py:X"
        gain = [1, 2]

        [controller.mine]
        kind = "./stiff.py:Stiff"
        gain = -1.0
    '''))
    return lambda *args: CliRunner().invoke(app, list(args))


def test_run_never_executes_another_tables_file(tmp_path, invoke):
    res = invoke("run", "x.toml", "--ctrl", "pd", "--no-record", "-q")
    assert res.exit_code == 0, (res.stderr, res.exception)
    assert not (tmp_path / "EXECUTED").exists()


def test_show_prints_a_user_table_as_given_and_says_it_was_not_validated(tmp_path, invoke):
    res = invoke("show", "x.toml")
    assert res.exit_code == 0, (res.stderr, res.exception)
    assert not (tmp_path / "EXECUTED").exists()
    assert ("# [controller.evil] (kind = './evil.py:X') is as given, not validated: that would "
            "execute its code") in res.stdout
    assert '[controller.evil]\nkind = "./evil.py:X"' in res.stdout
    assert "gain = [1, 2]" in res.stdout and "gain = -1.0" in res.stdout
    (tmp_path / "shown.toml").write_text(res.stdout)  # and it loads back, the same
    assert scenario.load("shown.toml") == scenario.load("x.toml")


@pytest.mark.parametrize("ctrl, words", [
    ("evil", "controller.evil.kind: got './evil.py:X': importing ./evil.py failed: "
             "SystemExit: 0"),
    ("mine", "controller.mine.gain: got -1.0, expected a positive number"),
])
def test_a_table_is_validated_when_it_flies(tmp_path, invoke, ctrl, words):
    res = invoke("compare", "x.toml", "--ctrl", "pd", "--ctrl", ctrl, "--json", "c.json", "-q")
    assert res.exit_code == 2, (res.stderr, res.exception)
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("quadmfc: error: x.toml: ") and words in line
    assert not (tmp_path / "c.json").exists()  # nothing flown, nothing written


@pytest.mark.parametrize("ctrl, code", [("pd", 0), ("ipd", 0), ("indi", 2)])
def test_only_the_flown_controllers_rate_checks_apply(invoke, ctrl, code):
    res = invoke("run", "hover", "--ctrl", ctrl, "--set", "rates.position_hz=1", "--set",
                 "duration_s=2", "--no-record", "-q")
    assert res.exit_code == code, (res.stderr, res.exception)
    if code:
        (line,) = res.stderr.strip().splitlines()
        assert "hover.toml (with --set): controller.indi.filter_cutoff_hz: got 5.0, expected " \
               "below half the position-loop rate (0.5 Hz)" in line


def test_the_api_checks_the_rates_of_what_flies(tmp_path):
    path = tmp_path / "w.toml"
    path.write_text("[controller.ipd]\nestimator = 'algebraic'\nwindow_s = 0.05\n")
    s = scenario.load(str(path))  # loads: ipd does not fly yet
    with pytest.raises(ConfigError) as err:
        scenario.flown(s, "ipd", str(path))
    assert str(err.value).startswith(f"{path}: controller.ipd.window_s: ")
    assert "expected an even number" in str(err.value)
    assert scenario.flown(s, "pd") is s
