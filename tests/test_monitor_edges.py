"""Edges that gave a traceback or a wrong answer: a force model plug-in that raises mid-flight,
a sweep over an array of tables or with a plug-in force entry."""

import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.schema import ConfigError

PLUGIN = '''
from dataclasses import dataclass

import numpy as np

from quadmfc.world.forces import Wrench


class Calm:
    @dataclass(frozen=True)
    class Params:
        pass

    def __init__(self, params, setup):
        self.n = setup.n

    def update(self, t, plant):
        return Wrench(np.zeros((self.n, 3)))


class Boom(Calm):
    def update(self, t, plant):
        if t > 0.2:
            raise RuntimeError("no table beyond 0.2 s")
        return super().update(t, plant)
'''


def cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "quadmfc", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def forces(tmp_path, cls: str) -> str:
    path = tmp_path / "plugin.py"
    path.write_text(PLUGIN)
    return f'forces=[{{kind = "{path}:{cls}"}}]'


def test_a_force_model_that_raises_mid_flight_is_one_config_error_naming_it(tmp_path):
    s = scenario.load("hover", [forces(tmp_path, "Boom"), "duration_s=0.5"])
    with pytest.raises(ConfigError, match=r"^scenario 'hover': forces\[0\]: Boom.update failed "
                       r"at t = 0\.20\d s: RuntimeError: no table beyond 0\.2 s"):
        sim.fly(s, "pd")


def test_the_cli_says_it_in_one_line_exit_2_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    proc = cli("run", "hover", "--set", forces(tmp_path, "Boom"), "--set", "duration_s=0.5",
               "--out", str(out / "f.rrd"), "--json", str(out / "f.json"), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "forces[0]: Boom.update failed at t = 0.20" in lines[0]
    assert "Traceback" not in proc.stderr and list(out.iterdir()) == []


def test_a_sweep_over_an_array_of_tables_with_a_plugin_force_flies_each_point(tmp_path):
    """The planner's point keys held the tables (unhashable), the parquet column wanted
    numbers, and each point's plug-in [[forces]] entry failed its revalidation (its params as a
    nested table): the faults' column is their TOML text."""
    proc = cli("sweep", "hover", "--ctrl", "pd", "--set", forces(tmp_path, "Calm"), "--set",
               "duration_s=0.3", "--grid",
               "motor_fault=[[{rotor = 0, effectiveness = 0.5, start_s = 0.1}], []]",
               "--out", "s.parquet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    table = pq.read_table(tmp_path / "s.parquet")
    assert table.column("motor_fault").to_pylist() == [
        "[{rotor = 0, effectiveness = 0.5, start_s = 0.1}]", "[]"]
    rmse = table.column("rmse_3d").to_pylist()
    assert table.column("status").to_pylist() == ["ok", "ok"] and rmse[0] > rmse[1]


@pytest.mark.parametrize("key, value", [
    ("radius_m", "1e308"), ("radius_m", "1.000001e6"), ("size_m", "inf"),
    ("target_m", "[0, -2e6, 1]"), ("centre_m", "[1e300, 0, 1]"),
    ("waypoints_m", "[[0, 0, 1], [0, 0, 1e7]]"),
])
def test_a_reference_length_beyond_1e6_m_is_refused_naming_it(key, value):
    """1e308 flew to controller_error (the errors overflowed into NaN commands)."""
    with pytest.raises(ConfigError, match=rf"reference\.{key}: got .*, expected "):
        scenario.load("circle", [f"reference.{key}={value}"])


def test_a_far_reference_within_the_bound_still_flies():
    """A target past limits.max_distance_m is a divergence to fly, not bad input (the tune
    tests fly a 50 m target with a 1.05 m limit)."""
    s = scenario.load("hover", ["reference.target_m=[1e6, 0, 1]", "limits.max_distance_m=2",
                                "start.on_floor=false", "start.position_m=[0, 0, 1]",
                                "duration_s=3"])
    assert sim.fly(s, "pd").status[0].code == "diverged"


def test_the_cli_refuses_a_huge_radius_in_one_line(tmp_path):
    proc = cli("run", "circle", "--set", "reference.radius_m=1e308", "--no-record",
               cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "reference.radius_m: got 1e+308, expected a positive length up to 1e6 m" in proc.stderr
    assert list(tmp_path.iterdir()) == []


CRAZYFLIE_ON_HOVER = ['vehicle="crazyflie"', "limits.nominal_mass_kg=0.027", "disturbance=[]"]
CRAZYFLIE_OWN = ["limits.chatter_thrust_n=0.132", "aero.rotor_drag_ns2pm=9.1785e-7",
                 "aero.rolling_moment_ns2=0"]


@pytest.mark.parametrize("left", range(len(CRAZYFLIE_OWN)))
def test_the_hummingbirds_chatter_and_drag_defaults_on_the_crazyflie_are_refused(left):
    """hover.toml with vehicle = "crazyflie": the hummingbird's 3.5 N chatter threshold is past
    the Crazyflie's whole thrust (0.64 N: the check never fires) and its drag coefficients give
    88 and 1700 times the drag per weight and the rolling acceleration; each one left is one
    error naming it (the nominal mass already was)."""
    sets = [*CRAZYFLIE_ON_HOVER, *CRAZYFLIE_OWN[:left]]
    key = CRAZYFLIE_OWN[left].split("=")[0]
    with pytest.raises(ConfigError, match=rf"{key}: got .*, expected at most"):
        scenario.load("hover", sets)


def test_the_crazyflie_with_its_own_values_loads_and_so_does_every_bundled_scenario():
    s = scenario.load("hover", [*CRAZYFLIE_ON_HOVER, *CRAZYFLIE_OWN])
    assert s.vehicle == "crazyflie" and s.limits.chatter_thrust_n == 0.132
    for name in scenario.bundled():
        scenario.load(name)


def test_chatter_on_the_floor_is_not_an_unstable_position_loop():
    """INDI on `sensors` was `diverged` at t = 1.00 s while still on its feet: on the floor its
    thrust direction is a near-zero vector's (the floor holds the weight; quadmfc.controllers
    .indi), so its tilt command bangs +-30 deg with the noise. The chatter check now waits for
    a whole second airborne: the same banging ends the flight one second after take-off."""
    from quadmfc.flight.monitor import Monitor

    hz, rest = 100, 0.05
    s = scenario.load("hover", ["duration_s=5"])
    mon = Monitor(s, 1, rest, True, reference=np.tile([0.0, 0.0, 1.0], (500, 1)))
    qpos, qvel = np.array([[0.0, 0.0, rest, 1.0, 0.0, 0.0, 0.0]]), np.zeros((1, 6))
    for k in range(500):
        qpos[0, 2] = rest if k < 200 else 1.0  # lifted at tick 200
        tilt = np.deg2rad(30.0) * (-1) ** k
        if mon.check(k, k / hz, qpos, qvel, np.zeros(1, bool), np.full(1, 1.0),
                     np.array([[tilt, 0.0, 0.0]])):
            break
    assert k == 300 and mon.status[0].code == "diverged", mon.status[0]
    assert "commands chatter" in mon.status[0].message


def test_indi_flies_the_noisy_square_from_the_floor():
    s = scenario.load("sensors", ["duration_s=3"])
    assert sim.fly(s, "indi").status[0].ok


@pytest.mark.parametrize("vehicle_name", ["hummingbird", "crazyflie"])
def test_the_recordings_arms_end_at_the_models_rotors(vehicle_name):
    """The arms were drawn along x and y whatever the frame: 45 deg off the Crazyflie's 'x'."""
    from quadmfc.flight.attitude import rotate
    from quadmfc.flight.vehicle import default
    from quadmfc.outputs.recording import arms

    centres = default(vehicle_name).visual.rotor_centers_m
    lengths, xyzw = arms(centres)
    tips = rotate(xyzw[:, [3, 0, 1, 2]], np.array(lengths)[:, None] * [0.0, 0.0, 1.0])
    np.testing.assert_allclose(tips[:, :2], centres[:, :2], atol=1e-12)
    np.testing.assert_allclose(tips[:, 2], 0.0, atol=1e-12)
    diagonal = vehicle_name == "crazyflie"  # 'x': every rotor off the body axes
    assert (np.abs(centres[:, :2]).min(axis=1) > 0.01).all() == diagonal


@pytest.mark.parametrize("name, sets, key", [
    ("circle", ["reference.speed_mps=1e308"], "speed_mps"),
    ("circle", ["reference.speed_mps=315"], "speed_mps"),  # 1 m: a lap of 0.0199 s
    ("figure8", ["reference.period_s=0.019"], "period_s"),
    ("figure8", ["reference.period_s=0.1", "rates.position_hz=10", "rates.attitude_hz=500"],
     "period_s"),
])
def test_a_lap_faster_than_the_position_loops_nyquist_is_refused(name, sets, key):
    """speed_mps = 1e308 flew as a chattering position loop (diverged): a lap shorter than two
    position periods is sampled into another path."""
    with pytest.raises(ConfigError, match=rf"reference\.{key}: got .*expected at least two "
                                          "position-loop periods"):
        scenario.load(name, sets)


def test_a_lap_of_two_position_periods_loads():
    assert scenario.load("circle", ["reference.speed_mps=314"]).reference.speed_mps == 314
