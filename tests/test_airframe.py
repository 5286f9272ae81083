"""Both airframes against rigid-body theory and their stated numbers; the Crazyflie's closed
forms (hover thrust, payload sag, motor-fault sag) in flight; the ``vehicle`` key's hostile
input; every controller flies the Crazyflie's hover and square without a flag."""

import math
import os

import mujoco
import numpy as np
import pytest
from sweep_helpers import one_line
from test_vehicle import hover_data
from typer.testing import CliRunner

from quadmfc import scenario
from quadmfc.cli import app
from quadmfc.flight import sim
from quadmfc.flight import vehicle as v
from quadmfc.outputs import metrics
from quadmfc.resources import MODELS
from quadmfc.schema import ConfigError

G = 9.81
# What each airframe is stated to be (the hummingbird: paper Table I, RotorS; the Crazyflie: the
# sources cited in models/crazyflie.xml), typed in here rather than read from the model.
STATED = {
    "hummingbird": dict(layout="+", mass=0.716, inertia=(0.007, 0.007, 0.012), arm=0.17,
                        k_m=0.016, thrust_max=8.54858e-6 * 838.0**2, tau=(0.0125, 0.025)),
    "crazyflie": dict(layout="x", mass=0.027, inertia=(1.4e-5, 1.4e-5, 2.17e-5), arm=0.046,
                      k_m=0.005964552, thrust_max=0.091492681 + 0.067673604, tau=(0.045, 0.045)),
}
SPIN = (-1, 1, -1, 1)  # cw, ccw, cw, ccw: a cw rotor's drag twists the body about +z
FIRST_ROTOR_DEG = {"+": 0.0, "x": -45.0}  # rotor 0's bearing; the others follow at +90 deg


def stated_positions(name: str) -> np.ndarray:
    s = STATED[name]
    a = np.deg2rad(FIRST_ROTOR_DEG[s["layout"]] + 90.0 * np.arange(4))
    return s["arm"] * np.stack([np.cos(a), np.sin(a), np.zeros(4)], axis=1)


@pytest.fixture(scope="module", params=list(MODELS))
def airframe(request):
    return request.param, v.build_model(vehicle=request.param)


def test_every_model_has_its_stated_numbers():
    assert set(MODELS) == set(STATED)


def test_constants_are_the_stated_ones(airframe):
    name, model = airframe
    s, c = STATED[name], v.Vehicle.from_model(model)
    assert c.layout == s["layout"]
    assert c.mass_kg == pytest.approx(s["mass"])
    np.testing.assert_allclose(c.inertia_kgm2, s["inertia"])
    assert (c.arm_m, c.k_m) == pytest.approx((s["arm"], s["k_m"]), rel=1e-5)
    assert c.thrust_max_n == pytest.approx(s["thrust_max"], rel=1e-4)
    assert (c.tau_up_s, c.tau_down_s) == s["tau"]
    np.testing.assert_allclose(c.geometry.positions_m, stated_positions(name), atol=1e-6)
    # the rotor-speed limit behind the thrust limit: thrust_max = k_f w_max^2
    assert c.k_f * c.rotor_speed_max_radps**2 == pytest.approx(c.thrust_max_n, rel=1e-4)


def test_the_crazyflie_hovers_at_40_to_60_percent():
    assert 0.4 <= v.default("crazyflie").hover_fraction <= 0.6


def test_hover_thrust_holds_still(airframe):
    name, model = airframe
    d = hover_data(model, [STATED[name]["mass"] * G / 4] * 4)
    for _ in range(2000):
        mujoco.mj_step(model, d)
    np.testing.assert_allclose(d.qpos[:3], [0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(d.qvel, 0, atol=1e-6)


@pytest.mark.parametrize("rotor", range(4))
def test_thrust_difference_gives_torque_over_inertia(airframe, rotor):
    """Extra thrust dT on one rotor at r: angular acceleration (r x dT e3) / J, i.e. roll
    r_y dT / J_x and pitch -r_x dT / J_y, and the yaw reaction -spin k_M dT / J_z."""
    name, model = airframe
    s = STATED[name]
    dT = 0.05 * s["thrust_max"]
    thrusts = np.full(4, s["mass"] * G / 4)
    thrusts[rotor] += dT
    d = hover_data(model, thrusts)
    mujoco.mj_forward(model, d)
    r = stated_positions(name)[rotor]
    expected = np.array([r[1], -r[0], -SPIN[rotor] * s["k_m"]]) * dT / np.array(s["inertia"])
    np.testing.assert_allclose(d.qacc[3:], expected, rtol=1e-5, atol=1e-9 * abs(expected).max())


def test_mixer_geometry_inverts_the_wrench(airframe):
    _, model = airframe
    g = v.RotorGeometry.from_model(model)
    np.testing.assert_allclose(g.wrench_of_thrusts @ g.thrusts_of_wrench, np.eye(4), atol=1e-9)


# --- the Crazyflie in flight ---------------------------------------------------------------


@pytest.fixture(scope="module")
def crazyflie_flights():
    """Every controller on the Crazyflie's hover and square; the PD on its payload and motor
    fault."""
    out = {}
    for name in ("crazyflie-hover", "crazyflie-square"):
        s = scenario.load(name)
        out[name] = (s, {c: sim.fly(s, c) for c in s.controllers})
    for name in ("crazyflie-payload", "crazyflie-motor-fault"):
        s = scenario.load(name)
        out[name] = (s, {"pd": sim.fly(s, "pd")})
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["crazyflie-hover", "crazyflie-square"])
def test_every_controller_flies_the_crazyflie_cleanly(crazyflie_flights, name):
    s, logs = crazyflie_flights[name]
    assert s.vehicle == "crazyflie" and set(logs) == set(s.controllers)
    for c, log in logs.items():
        assert log.status[0].ok, (c, log.status[0].message)  # not even flagged
        assert log.t[-1] == pytest.approx(s.duration_s, abs=0.02), c


@pytest.mark.slow
def test_crazyflie_hover_thrust_is_a_quarter_of_its_weight(crazyflie_flights):
    _, logs = crazyflie_flights["crazyflie-hover"]
    thrust = logs["pd"].rotor_thrust[0, -100:].mean(axis=0)
    np.testing.assert_allclose(thrust, STATED["crazyflie"]["mass"] * G / 4, rtol=1e-4)


@pytest.mark.slow
def test_crazyflie_pd_payload_sag_is_the_closed_form(crazyflie_flights):
    """PD: z error g (m_true / m_nominal - 1) / k_p,z, whatever the airframe."""
    s, logs = crazyflie_flights["crazyflie-payload"]
    m = STATED["crazyflie"]["mass"]
    assert s.limits.nominal_mass_kg == m
    sag = G * ((m + s.payload.mass_kg) / m - 1) / s.controller["pd"].params.kp[2]
    assert sag == pytest.approx(0.913, abs=1e-3)
    ss = metrics.compute(logs["pd"])["steady_state_error"]["z"]
    assert -ss == pytest.approx(sag, rel=0.005)


@pytest.mark.slow
def test_crazyflie_pd_motor_fault_sag_is_the_closed_form(crazyflie_flights):
    """Rotor 0 at effectiveness eta: every rotor really gives m g / 4 = eta T_0 and the PD sags
    g (1 - eta) / (4 eta k_p,z) (tests/test_actuators.py derives it for the '+' layout; the 'x'
    layout's torque balance gives the same T_1 = T_2 = T_3 = eta T_0)."""
    s, logs = crazyflie_flights["crazyflie-motor-fault"]
    eta = s.motor_fault[0].effectiveness
    sag = G * (1 - eta) / (4 * eta * s.controller["pd"].params.kp[2])
    ss = metrics.compute(logs["pd"])["steady_state_error"]["z"]
    assert -ss == pytest.approx(sag, rel=0.01)
    thrust = logs["pd"].rotor_thrust[0, -100:].mean(axis=0)
    np.testing.assert_allclose(thrust, STATED["crazyflie"]["mass"] * G / 4, rtol=0.005)


# --- the vehicle key's hostile input -------------------------------------------------------


@pytest.mark.parametrize("value", ['"blimp"', '""', "3", "nan", '"Crazyflie"', "[1]", "true"])
def test_an_unknown_vehicle_is_one_error_naming_the_key_and_the_known_ones(value):
    with pytest.raises(ConfigError) as e:
        scenario.load("hover", overrides=[f"vehicle={value}"])
    text = str(e.value)
    assert "vehicle" in text and "\n" not in text
    if value.startswith('"'):
        assert all(repr(n) in text for n in MODELS), text


def cli(folder, *args):
    here = os.getcwd()
    os.chdir(folder)
    try:
        result = CliRunner().invoke(app, list(args))
    finally:
        os.chdir(here)
    return result.exit_code, result.stderr.strip().splitlines()


@pytest.mark.parametrize("sets, key", [
    (['vehicle="blimp"'], "vehicle"),
    # the hummingbird's nominal mass on the Crazyflie: refused, not flown at 26 times its mass
    (['vehicle="crazyflie"'], "limits.nominal_mass_kg"),
])
def test_cli_refuses_a_bad_vehicle_in_one_line(tmp_path, sets, key):
    code, err = cli(tmp_path, "run", "hover", "--ctrl", "pd",
                    *[a for s in sets for a in ("--set", s)])
    assert code == 2
    one_line(err, key)
    assert list(tmp_path.iterdir()) == []


def test_vehicles_lists_every_airframe_with_its_figures(tmp_path):
    result = CliRunner().invoke(app, ["vehicles"])
    assert result.exit_code == 0
    lines = result.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines] == list(MODELS)
    cf = lines[list(MODELS).index("crazyflie")]
    for figure in ("'x'", "27 g", "arm 46 mm", "0.1592 N per rotor", "hover at 42%",
                   "45 / 45 ms"):
        assert figure in cf, (figure, cf)
    assert math.isclose(v.default("crazyflie").hover_fraction, 0.027 * G / 4 / 0.159166,
                        rel_tol=1e-5)
