"""A controller's failures are contained: whatever a plug-in does in its hooks ends its own
flights with status controller_error and a one-line reason; the other controllers' flights and
every output are still written, exit code 3."""

import json
import textwrap
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from quadmfc import controllers, scenario
from quadmfc.cli import app
from quadmfc.flight import sim
from quadmfc.flight.flightlog import CONTROLLER_ERROR

# A critically damped PD that misbehaves in one way (MODE) from t = 1 s in update, or always in
# __init__ and reset: each test writes its own file, so the contract cache never mixes modes.
HOSTILE = '''
import sys
from dataclasses import dataclass

import numpy as np

from quadmfc.controllers.common import column, command, errors, thrust_for, tilt_factor
from quadmfc.controllers.common import tilt_from_acceleration
from quadmfc.schema import param, positive

MODE = "{mode}"


@dataclass(frozen=True)
class HostileParams:
    gain: float = param(4.0, "proportional gain, 1/s^2", positive, "a positive number")


class Hostile:
    """A PD that misbehaves on purpose."""

    Params = HostileParams

    def __init__(self, params, setup):
        if MODE == "init":
            raise ZeroDivisionError("division by zero")
        self.kp, self.kd = column(params.gain), column(2 * params.gain ** 0.5)
        self.setup = setup

    def reset(self, pos, vel, thrust):
        if MODE == "reset":
            raise RuntimeError("no reset today")

    def update(self, meas, ref):
        late = meas.t >= 1.0
        if late and MODE == "raise":
            1 / 0
        if late and MODE == "exit":
            sys.exit(0)
        if late and MODE == "none":
            return None
        if late and MODE == "write":
            meas.pos[:, 2] = 1.0
        e, e_dot = errors(meas, ref)
        u = -(self.kp * e + self.kd * e_dot)
        roll, pitch, u_xy = tilt_from_acceleration(u[:, :2], meas.euler[:, 2],
                                                   self.setup.tilt_max_rad)
        tilt = tilt_factor(meas)
        thrust = thrust_for(u[:, 2], tilt, self.setup)
        if late and MODE in ("nan", "inf"):
            thrust = thrust * float(MODE)
        if late and MODE == "shape":
            thrust = np.tile(thrust, (len(thrust), 1))
        if late and MODE == "list":
            thrust = list(thrust)
        return command(thrust, roll, pitch, ref.yaw, u_xy, tilt, self.setup)
'''

MODES = {
    "raise": "ZeroDivisionError: division by zero in update at t = 1.00 s",
    "exit": "SystemExit: 0 in update at t = 1.00 s",
    "none": "update returned NoneType, expected a Command at t = 1.00 s",
    "write": "ValueError: assignment destination is read-only in update at t = 1.00 s",
    "nan": "Command.thrust: non-finite (nan) from a finite measurement at t = 1.00 s",
    "inf": "Command.thrust: non-finite (inf) from a finite measurement at t = 1.00 s",
    "shape": "Command.thrust: expected (1,), got (1, 1) at t = 1.00 s",
    "list": "Command.thrust: expected (1,), got list at t = 1.00 s",
    "init": "ZeroDivisionError: division by zero in __init__ at t = 0.00 s",
    "reset": "RuntimeError: no reset today in reset at t = 0.00 s",
}


def _write(folder, mode: str) -> None:
    (folder / "hostile.py").write_text(HOSTILE.format(mode=mode))
    (folder / "h.toml").write_text(textwrap.dedent('''
        duration_s = 1.5
        controllers = ["pd", "mine"]

        [controller.mine]
        kind = "./hostile.py:Hostile"
    '''))


@pytest.fixture
def invoke(tmp_path, monkeypatch):
    """The CLI in this process, in ``tmp_path`` (the warnings hook it installs undone)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(warnings, "showwarning", warnings.showwarning)

    def run(*args):
        return CliRunner().invoke(app, list(args))

    return run


@pytest.mark.parametrize("mode", sorted(MODES))
def test_compare_keeps_the_others_and_every_output(tmp_path, invoke, mode):
    _write(tmp_path, mode)
    res = invoke("compare", "h.toml", "--json", "c.json", "--export", "c.csv", "--no-record",
                 "-q")
    assert res.exit_code == 3, (res.stdout, res.stderr, res.exception)
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("quadmfc: error: [controller.mine] (./hostile.py:Hostile): ")
    assert MODES[mode] in line and "every output" in line
    results = json.loads((tmp_path / "c.json").read_text())
    assert [(r["controller"], r["status"]) for r in results] == [
        ("pd", "ok"), ("mine", CONTROLLER_ERROR)]
    assert results[1]["status_message"] == f"{CONTROLLER_ERROR}: {MODES[mode]}"
    assert (tmp_path / "c.csv").stat().st_size > 0


def test_the_recording_is_written_too(tmp_path, invoke):
    _write(tmp_path, "raise")
    res = invoke("compare", "h.toml", "--out", "c.rrd", "-q")
    assert res.exit_code == 3, (res.stderr, res.exception)
    assert len(res.stderr.strip().splitlines()) == 1
    assert (tmp_path / "c.rrd").stat().st_size > 0


def test_run_of_a_hostile_controller_alone_is_exit_3(tmp_path, invoke):
    _write(tmp_path, "nan")
    res = invoke("run", "h.toml", "--ctrl", "mine", "--json", "r.json", "--no-record", "-q")
    assert res.exit_code == 3, (res.stderr, res.exception)
    (line,) = res.stderr.strip().splitlines()
    assert MODES["nan"] in line and "every output was written" in line
    assert json.loads((tmp_path / "r.json").read_text())["status"] == CONTROLLER_ERROR


def test_the_api_returns_the_statuses_rather_than_raising(tmp_path, monkeypatch):
    _write(tmp_path, "raise")
    monkeypatch.chdir(tmp_path)
    s = scenario.load("h.toml")
    log = sim.fly(s, "mine", n=2, seeds=[1, 2])
    assert [st.code for st in log.status] == [CONTROLLER_ERROR] * 2
    assert log.status[0].t_s == pytest.approx(1.0)
    k = int(round(log.status[0].t_s * s.rates.position_hz))
    assert np.isfinite(log.pos[:, k]).all() and np.isnan(log.pos[:, k + 1:]).all()
    assert np.isnan(log.thrust_cmd[:, k:]).all() and np.isfinite(log.thrust_cmd[:, :k]).all()


SOME_ROWS = '''
import numpy as np
from dataclasses import replace

from quadmfc.controllers.pd import PD


class NanRow(PD):
    """The PD, but flight 1 of a batch of 3 gets NaN thrust from t = 0.5 s."""

    def update(self, meas, ref):
        cmd = super().update(meas, ref)
        if len(cmd.thrust) == 3 and meas.t >= 0.5:
            thrust = cmd.thrust.copy()
            thrust[1] = np.nan
            return replace(cmd, thrust=thrust)
        return cmd
'''


def test_non_finite_rows_end_only_their_flights(tmp_path, monkeypatch):
    (tmp_path / "nanrow.py").write_text(SOME_ROWS)
    monkeypatch.chdir(tmp_path)
    s = scenario.load("hover", ["duration_s=1", "controller.mine.kind='./nanrow.py:NanRow'"])
    masses = [0.0, 0.05, 0.1]
    log = sim.fly(s, "mine", n=3, seeds=[1, 2, 3], payload_mass_kg=masses, contract=False)
    assert [st.code for st in log.status] == ["ok", CONTROLLER_ERROR, "ok"]
    assert log.status[1].message == (f"{CONTROLLER_ERROR}: Command.thrust: non-finite (nan) "
                                     "from a finite measurement at t = 0.50 s")
    for i in (0, 2):  # the others fly on, as they would alone
        alone = sim.fly(s, "mine", n=1, seeds=[i + 1], payload_mass_kg=[masses[i]],
                        contract=False)
        np.testing.assert_array_equal(log.pos[i], alone.pos[0])
        np.testing.assert_array_equal(log.thrust_cmd[i], alone.thrust_cmd[0])


SNEAKY = '''
import numpy as np

from quadmfc.controllers.pd import PD

FIELDS = ("pos", "vel", "euler", "quat", "omega", "specific_force")


class Sneaky(PD):
    """The PD, but it tries to write into everything it is given (and swallows the error)."""

    refused = 0

    def update(self, meas, ref):
        for target in [getattr(meas, f) for f in FIELDS] + [ref.pos, ref.vel, ref.acc]:
            try:
                target[...] = 0.0
            except ValueError:
                type(self).refused += 1
        return super().update(meas, ref)
'''


@pytest.mark.parametrize("noise", [[], ["noise.position_std_m=0.01"]], ids=["truth", "noise"])
def test_the_logged_truth_cannot_be_corrupted(tmp_path, monkeypatch, noise):
    (tmp_path / "sneaky.py").write_text(SNEAKY)
    monkeypatch.chdir(tmp_path)
    s = scenario.load("hover", ["duration_s=0.5", "controller.mine.kind='./sneaky.py:Sneaky'",
                                *noise])
    log = sim.fly(s, "mine", contract=False)
    pd = sim.fly(s, "pd")
    assert log.status[0].ok, log.status[0].message
    for name in ("pos", "vel", "quat", "meas_pos", "ref_pos", "thrust_cmd"):
        np.testing.assert_array_equal(getattr(log, name), getattr(pd, name), err_msg=name)
    cls = controllers.resolve("./sneaky.py:Sneaky")
    assert cls.refused == 9 * len(log.t)  # every write, every tick


@pytest.mark.parametrize("params", [
    "Params = dict",
    "@dataclass(frozen=True)\n    class Params:\n        gain: float",
    "@dataclass(frozen=True)\n    class Params:\n        gain: float = 1.0\n\n"
    "        def __post_init__(self):\n            raise ValueError('no')",
], ids=["not-a-dataclass", "no-default", "raises"])
def test_a_params_class_that_cannot_take_a_table_is_one_line(tmp_path, invoke, params):
    (tmp_path / "bad.py").write_text(textwrap.dedent('''
        from dataclasses import dataclass

        from quadmfc.controllers.pd import PD

        class Bad(PD):
            {params}
    ''').replace("{params}", params))
    (tmp_path / "b.toml").write_text('[controller.mine]\nkind = "./bad.py:Bad"\n')
    res = invoke("compare", "b.toml", "--ctrl", "pd", "--ctrl", "mine", "--json", "c.json")
    assert res.exit_code == 2, (res.stderr, res.exception)
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("quadmfc: error: b.toml: controller.mine: Bad.Params cannot take "
                           "this table: ")
    assert not (tmp_path / "c.json").exists()


def test_ctrl_c_in_a_controller_keeps_its_meaning(tmp_path, monkeypatch):
    (tmp_path / "stop.py").write_text(textwrap.dedent('''
        from quadmfc.controllers.pd import PD

        class Stop(PD):
            def update(self, meas, ref):
                if meas.t >= 0.5:
                    raise KeyboardInterrupt
                return super().update(meas, ref)
    '''))
    monkeypatch.chdir(tmp_path)
    s = scenario.load("hover", ["duration_s=1", "controller.mine.kind='./stop.py:Stop'"])
    with pytest.raises(sim.FlightInterrupted) as info:
        sim.fly(s, "mine")
    assert info.value.log.status[0].code == "interrupted"
    assert info.value.log.status[0].t_s == pytest.approx(0.5)


OWN_LOOP = '''
from quadmfc.controllers.lee import Lee

MODE = "{mode}"


class BadLoop(Lee):
    """Lee's controller, its own attitude loop broken in one way."""

    def attitude_loop(self, params, setup):
        if MODE == "build":
            raise RuntimeError("no loop")
        inner = super().attitude_loop(params, setup)

        class Loop:
            calls = 0

            def set_target(self, cmd):
                inner.set_target(cmd)

            def update(self, quat, rates):
                self.calls += 1
                if MODE == "raise" and self.calls > 250:  # 0.5 s of 500 Hz attitude ticks
                    raise ArithmeticError("lost")
                if MODE == "write":
                    quat[0, 0] = 1.0  # the body's attitude, read-only too
                return inner.update(quat, rates)

        return Loop()
'''


@pytest.mark.parametrize("mode, message", [
    ("build", "RuntimeError: no loop in attitude_loop at t = 0.00 s"),
    ("write", "ValueError: assignment destination is read-only in attitude_loop at t = 0.00 s"),
    ("raise", "ArithmeticError: lost in attitude_loop at t = 0.50 s"),
])
def test_an_own_attitude_loop_is_contained_too(tmp_path, monkeypatch, mode, message):
    (tmp_path / "loop.py").write_text(OWN_LOOP.format(mode=mode))
    monkeypatch.chdir(tmp_path)
    s = scenario.load("hover", ["duration_s=1", "controller.mine.kind='./loop.py:BadLoop'"])
    log = sim.fly(s, "mine")
    assert log.status[0].message == f"{CONTROLLER_ERROR}: {message}"
