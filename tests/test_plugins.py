"""Controllers from outside the package: a file, an installed package's entry point, named
variants of one kind; and the examples, run as a user would."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from quadmfc import controllers, scenario
from quadmfc.flight import sim

ROOT = Path(__file__).resolve().parents[1]

CONTROLLER = '''
from dataclasses import dataclass

import numpy as np

from quadmfc.controllers.common import column, command, errors, thrust_for, tilt_factor
from quadmfc.controllers.common import tilt_from_acceleration
from quadmfc.schema import param, positive


@dataclass(frozen=True)
class StiffParams:
    gain: float = param(4.0, "proportional gain, 1/s^2", positive, "a positive number")


class Stiff:
    """A stiff critically damped PD, from outside quadmfc."""

    Params = StiffParams

    def __init__(self, params, setup):
        # (n,) gains in a sweep: (n, 1) against the (n, 3) errors
        self.kp, self.kd = column(params.gain), column(2 * params.gain ** 0.5)
        self.setup = setup

    def reset(self, pos, vel, thrust):
        pass

    def update(self, meas, ref):
        e, e_dot = errors(meas, ref)
        u = -(self.kp * e + self.kd * e_dot)
        roll, pitch, u_xy = tilt_from_acceleration(u[:, :2], meas.euler[:, 2],
                                                   self.setup.tilt_max_rad)
        tilt = tilt_factor(meas)
        return command(thrust_for(u[:, 2], tilt, self.setup), roll, pitch, ref.yaw, u_xy,
                       tilt, self.setup)
'''


def cli(*args, cwd=None, env=None):
    return subprocess.run([sys.executable, "-m", "quadmfc", *args], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=300)


@pytest.fixture
def outside(tmp_path):
    """A folder outside the repo with a controller file and a scenario that names it."""
    (tmp_path / "stiff.py").write_text(CONTROLLER)
    (tmp_path / "mine.toml").write_text(textwrap.dedent('''
        duration_s = 2.0
        controllers = ["ipd", "mine"]

        [controller.mine]
        kind = "./stiff.py:Stiff"
        gain = 5.0
    '''))
    return tmp_path


def test_a_controller_in_a_file_flies_through_run_and_compare(outside):
    ran = cli("run", "mine.toml", "--ctrl", "mine", "--no-record", "--json", "r.json",
              cwd=outside)
    assert ran.returncode == 0, ran.stderr
    result = json.loads((outside / "r.json").read_text())
    assert result["controller"] == "mine" and result["kind"] == "./stiff.py:Stiff"
    assert result["status"] == "ok"
    compared = cli("compare", "mine.toml", "--out", "c.rrd", "--json", "c.json", cwd=outside)
    assert compared.returncode == 0, compared.stderr
    assert [r["controller"] for r in json.loads((outside / "c.json").read_text())] == [
        "ipd", "mine"]
    assert (outside / "c.rrd").stat().st_size > 0


@pytest.mark.parametrize("line, words", [
    ("gain = -1.0", ["controller.mine.gain", "got -1.0", "expected a positive number"]),
    ("speed = 3", ["controller.mine.speed", "unknown key; allowed: gain"]),
    ('kind = "./missing.py:Stiff"', ["controller.mine.kind", "no such file"]),
    ('kind = "./stiff.py:Nope"', ["controller.mine.kind", "has no Nope"]),
    ('kind = "lqr"', ["controller.mine.kind", "expected a controller kind"]),
])
def test_a_bad_outside_table_is_one_line(outside, line, words):
    (outside / "bad.toml").write_text(
        f'[controller.mine]\nkind = "./stiff.py:Stiff"\n{line}\n'.replace(
            'kind = "./stiff.py:Stiff"\nkind', "kind"))
    proc = cli("run", "bad.toml", "--ctrl", "mine", "--no-record", cwd=outside)
    assert proc.returncode == 2, proc.stderr
    (err,) = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr and err.startswith("quadmfc: error: bad.toml: ")
    for w in words:
        assert w in err


def test_an_entry_point_of_an_installed_package(tmp_path):
    """A tiny distribution on the path (its dist-info with entry_points.txt), found through
    importlib.metadata's real entry-point lookup."""
    (tmp_path / "stiffpkg").mkdir()
    (tmp_path / "stiffpkg" / "__init__.py").write_text(CONTROLLER)
    info = tmp_path / "stiffpkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: stiffpkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[quadmfc.controllers]\nstiff = stiffpkg:Stiff\n")
    env = {**__import__("os").environ, "PYTHONPATH": str(tmp_path)}
    listed = cli("controllers", env=env)
    assert listed.returncode == 0, listed.stderr
    line = next(x for x in listed.stdout.splitlines() if x.startswith("stiff "))
    assert "not loaded: an installed plug-in" in line and "stiffpkg:Stiff" in line
    ran = cli("run", "hover", "--ctrl", "stiff", "--set", "duration_s=2", "--set",
              "controller.stiff.gain=3.0", "--no-record", "--json", str(tmp_path / "r.json"),
              env=env)
    assert ran.returncode == 0, ran.stderr
    assert json.loads((tmp_path / "r.json").read_text())["kind"] == "stiff"


def test_two_tunings_of_one_kind_and_no_twice_the_same(tmp_path):
    ok = cli("compare", "payload", "--ctrl", "pd", "--ctrl", "pd_soft", "--set",
             "controller.pd_soft.kind=pd", "--set", "controller.pd_soft.kp=[1, 1, 1.5]",
             "--set", "duration_s=2", "--no-record", "--json", str(tmp_path / "c.json"))
    assert ok.returncode == 0, ok.stderr
    results = json.loads((tmp_path / "c.json").read_text())
    assert [(r["controller"], r["kind"]) for r in results] == [("pd", "pd"), ("pd_soft", "pd")]
    assert results[1]["resolved_scenario"]["controller"]["pd_soft"]["kp"] == [1.0, 1.0, 1.5]
    twice = cli("compare", "payload", "--ctrl", "pd", "--ctrl", "pd", "--no-record")
    assert twice.returncode == 2 and "given twice" in twice.stderr


def test_every_kind_known_by_name_is_listed():
    proc = cli("controllers")
    assert proc.returncode == 0
    listed = {line.split()[0] for line in proc.stdout.splitlines()}
    assert set(controllers.BUILTIN) <= listed


def test_library_ctrl_c_reaches_the_caller_with_the_partial_log(monkeypatch):
    """A script gets KeyboardInterrupt (sim.FlightInterrupted), the flights so far inside."""
    s = scenario.load("hover", ["duration_s=3"])
    calls = []

    def progress(fraction):
        calls.append(fraction)
        if len(calls) == 20:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as info:
        sim.fly(s, "pd", progress=progress)
    log = info.value.log
    assert log.status[0].code == "interrupted"
    assert 0.5 < log.status[0].t_s < 1.0


# train_policy.py trains for minutes with the rl extra: tests/test_policy_training.py runs it short
@pytest.mark.parametrize("script", sorted(p for p in (ROOT / "examples").glob("*.py")
                                          if p.name != "train_policy.py"),
                         ids=lambda p: p.name)
def test_examples_run(script, tmp_path):
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip()
