"""Actuators against the physics and closed forms: a fault scales its rotor's force exactly, k_f
and lag constants per flight, the PD's sag after a fault, a stopped rotor, and the noise that
the asymmetric motor lag turns into a mean thrust excess."""

import math

import numpy as np
import pytest
from conftest import HOVER_START, K_M, MASS_KG, TAU_DOWN_S, TAU_UP_S, G

from quadmfc import scenario
from quadmfc.flight import engine, sim
from quadmfc.flight import plant as plant_mod
from quadmfc.outputs import metrics
from quadmfc.world import actuators


def hover(extra=(), duration_s=15.0) -> scenario.Scenario:
    return scenario.load("hover", [*HOVER_START, f"duration_s={duration_s}", *extra])


def fault(rotor: int, start_s: float, effectiveness: float) -> str:
    return (f"motor_fault=[{{rotor = {rotor}, start_s = {start_s}, "
            f"effectiveness = {effectiveness}}}]")


@pytest.mark.parametrize("rotor, eff", [(0, 0.7), (1, 0.0), (3, 0.25)])
def test_loss_of_effectiveness_scales_that_rotor_s_force_exactly(rotor, eff):
    """The force MuJoCo applies (actuator_force) is eff times the lagged command of that rotor,
    from the first attitude tick at the fault's start; the others are untouched."""
    s = hover([fault(rotor, 0.004, eff)], duration_s=1.0)
    p = plant_mod.Plant(s, np.zeros(2), False, 1)
    force = p.batch.bind("actuator_force")
    hold = p.act.copy()
    for j, t in enumerate((0.0, 0.002, 0.004, 0.006)):
        p.step(t, hold, None)
        gain = np.ones(4)
        if t >= 0.004:
            gain[rotor] = eff
        np.testing.assert_array_equal(force, p.act * gain, err_msg=f"tick {j}")
        np.testing.assert_array_equal(p.rotor_thrust(), p.act * gain)


def test_k_f_scale_moves_the_pd_by_the_closed_form():
    """Rotors k times stronger: the PD holds T = m g / k, u_z = g (1/k - 1), e = g (1 - 1/k) /
    k_p,z above the set point; the iPD holds it."""
    k = 1.1
    s = hover([f"actuators.k_f_scale={k}"])
    kp = s.controller["pd"].params.kp[2]
    for c, expect in (("pd", G * (1 - 1 / k) / kp), ("ipd", 0.0)):
        ss = metrics.compute(sim.fly(s, c))["steady_state_error"]["z"]
        assert ss == pytest.approx(expect, abs=2e-3), c


def test_lag_constants_per_flight_in_one_batch():
    """Two flights, lags 1x and 2x: one attitude tick (two physics steps) of filterexact from a
    held command of +1 N (up) and -1 N (down) on different rotors."""
    s = hover(duration_s=1.0)
    n = 2
    scale = np.array([[1.0], [2.0]])
    rotors = actuators.PerFlight(np.ones((n, 4)), np.full((n, 4), TAU_UP_S) * scale,
                                 np.full((n, 4), TAU_DOWN_S) * scale)
    p = plant_mod.Plant(s, np.zeros(n), False, 1, rotors=rotors)
    a0 = p.act.copy()
    cmd = a0 + np.array([1.0, -1.0, 0.0, 0.0])
    p.step(0.0, cmd, None)
    h = 2 * s.rates.sim_dt
    for i in range(n):
        up = 1 - math.exp(-h / (TAU_UP_S * scale[i, 0]))
        down = -(1 - math.exp(-h / (TAU_DOWN_S * scale[i, 0])))
        np.testing.assert_allclose(p.act[i, :2] - a0[i, :2], [up, down], rtol=1e-12)


def test_faults_per_flight_in_one_batch():
    """Effectiveness 1 and 0.7 in one batch: the PD sags 0 and g (1 - eta) / (4 eta k_p)."""
    s = hover(duration_s=20.0)
    n = 2
    base = actuators.from_scenario([s] * n, TAU_UP_S, TAU_DOWN_S)
    rotors = actuators.PerFlight(
        base.k_f_scale, base.tau_up_s, base.tau_down_s,
        (actuators.Fault(np.zeros(n, dtype=int), np.full(n, 5.0), np.array([1.0, 0.7])),))
    log = sim.fly(s, "pd", n=n, rotors=rotors)
    kp = s.controller["pd"].params.kp[2]
    ss = [metrics.compute(log, i)["steady_state_error"]["z"] for i in range(n)]
    assert ss == pytest.approx([0.0, -G * 0.3 / (4 * 0.7 * kp)], abs=2e-3)


@pytest.mark.parametrize("ctrl", ["pd", "ipd"])
def test_a_stopped_rotor_flips_the_vehicle(ctrl):
    """Rotor 0 stops at 10 s: neither the mixer nor the controllers know; with three rotors
    the yaw torque cannot be balanced and pitch authority about the dead arm is one-sided, and
    the monitor ends the flight flipped within about two seconds."""
    log = sim.fly(hover([fault(0, 10.0, 0.0)], duration_s=14.0), ctrl)
    st = log.status[0]
    assert st.code == "flipped", st.message
    assert 10.0 < st.t_s < 13.0
    assert st.message == f"flipped at t = {st.t_s:.2f} s: tilted past 90 degrees"
    assert [e.kind for e in log.events if e.kind == "motor_fault"] == ["motor_fault"]
    assert metrics.compute(log)["rmse"]["3d"] is None


# --- the bundled motor-fault scenario -----------------------------------------------------------


@pytest.fixture(scope="module")
def motor_fault():
    s = scenario.load("motor-fault")
    return s, {c: sim.fly(s, c) for c in ("pd", "ipd")}


def steady(eta: float, kp_z: float) -> dict:
    """The steady state with rotor 0 at effectiveness eta, the others sound, at hover: zero
    pitch and yaw torque need T_1 = T_2 = T_3 = eta T_0, so the real collective is 4 eta T_0
    = m g while the mixer was asked (1 + 3 eta) T_0; the PD's z error follows from its gain;
    the yaw loop (no integrator) holds the torque it must ask, k_M (1 - eta) T_0, with an
    angle error of that over J_z w_n^2."""
    t0 = MASS_KG * G / (4 * eta)
    return {"t0": t0, "sag": G * (1 - eta) / (4 * eta * kp_z),
            "yaw": K_M * (1 - eta) * t0 / (0.012 * 6.0**2)}


def test_motor_fault_pd_sags_as_the_closed_form(motor_fault):
    s, logs = motor_fault
    f = s.motor_fault[0]
    pred = steady(f.effectiveness, s.controller["pd"].params.kp[2])
    assert pred["sag"] == pytest.approx(0.350, abs=1e-3)
    ss = metrics.compute(logs["pd"])["steady_state_error"]["z"]
    assert -ss == pytest.approx(pred["sag"], rel=0.01)
    # every rotor really gives m g / 4 = eta T_0: rotor 0 commanded T_0, the others eta T_0
    thrust = logs["pd"].rotor_thrust[0, -100:].mean(axis=0)
    np.testing.assert_allclose(thrust, f.effectiveness * pred["t0"], rtol=0.005)


def test_motor_fault_ipd_recovers_within_2_cm(motor_fault):
    s, logs = motor_fault
    log = logs["ipd"]
    assert log.status[0].ok
    t, err = log.t, np.linalg.norm(log.error[0], axis=1)
    after = t >= s.motor_fault[0].start_s
    outside = np.flatnonzero(after & (err > 0.02))
    back = t[outside[-1] + 1] - s.motor_fault[0].start_s if len(outside) else 0.0
    assert back < 3.0
    assert abs(metrics.compute(log)["steady_state_error"]["3d"]) < 1e-3


@pytest.mark.parametrize("ctrl", ["pd", "ipd"])
def test_motor_fault_steady_yaw_error(motor_fault, ctrl):
    s, logs = motor_fault
    pred = steady(s.motor_fault[0].effectiveness, 3.0)["yaw"]
    yaw = logs[ctrl].euler[0, -100:, 2].mean()
    assert abs(yaw) == pytest.approx(pred, rel=0.01)


# --- noise through the asymmetric lag -----------------------------------------------------------


def _lag(u: np.ndarray, h: float, tau_up: float, tau_down: float) -> np.ndarray:
    """The scalar asymmetric lag alone, exact per held tick: y -> u + (y - u) exp(-h / tau),
    tau_up if u > y else tau_down (as the plant chooses it)."""
    y, cur = np.empty_like(u), u[0].copy()
    up, down = math.exp(-h / tau_up), math.exp(-h / tau_down)
    for i in range(len(u)):
        cur = u[i] + (cur - u[i]) * np.where(u[i] > cur, up, down)
        y[i] = cur
    return y


def _noisy_hover(monkeypatch, std: float, ctrl: str = "pd", extra=()):
    """A 20 s hover with velocity noise ``std``: the hover-height offset over the last 15 s and
    the rotor commands (attitude ticks, 4) of the same span."""
    commands = []
    step = plant_mod.Plant.step

    def recording(self, t, thrusts, ids):
        commands.append(thrusts[0].copy())
        return step(self, t, thrusts, ids)

    monkeypatch.setattr(plant_mod.Plant, "step", recording)
    # Plant.step sees each attitude tick's commands on numba and numpy (QUADMFC_ENGINE's), not
    # on the default callback, which flies them inside MuJoCo's step
    path = engine.choose()
    log = sim.fly(hover([f"noise.velocity_std_mps={std}", *extra], duration_s=20.0), ctrl,
                  engine="numba" if path == engine.CALLBACK else path)
    monkeypatch.undo()
    return log.pos[0, 500:, 2].mean() - 1.0, np.array(commands)


@pytest.mark.parametrize("std", [0.005, 0.01])
def test_noise_through_the_asymmetric_lag_lifts_the_pd(monkeypatch, std):
    """The lag rectifies zero-mean command noise: the mean thrust exceeds the mean command by
    the scalar lag's own rectification of the rotor commands, and the PD, which holds the mean
    thrust at m g, sits higher by that excess / (m k_p,z). Linear in the noise."""
    dz, u = _noisy_hover(monkeypatch, std)
    u = u[2500:]  # the last 15 s, as dz
    excess = (_lag(u, 0.002, TAU_UP_S, TAU_DOWN_S) - u).mean(axis=0).sum()
    kp = 3.0
    assert dz == pytest.approx(excess / (MASS_KG * kp), rel=0.03)
    assert dz / std == pytest.approx(7.85, rel=0.05)  # m per m/s: docs/sensors-actuators.md


def test_a_symmetric_lag_or_the_ipd_shows_no_lift(monkeypatch):
    dz_sym, _ = _noisy_hover(monkeypatch, 0.01, extra=["actuators.tau_down_scale=0.5"])
    dz_ipd, _ = _noisy_hover(monkeypatch, 0.01, ctrl="ipd")
    assert abs(dz_sym) < 1e-3 and abs(dz_ipd) < 1e-3
