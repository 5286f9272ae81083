"""Metrics on signals whose metrics are known in closed form."""

import dataclasses

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.flight.flightlog import Status
from quadmfc.outputs import metrics


@pytest.fixture(scope="module")
def template():
    s = scenario.load("hover", ["duration_s=10", "disturbance=[]",
                                "start.on_floor=false", "start.position_m=[0, 0, 1]",
                                "reference.target_m=[0, 0, 2]"])
    return sim.fly(s, "pd")


def with_z(log, z):
    pos = log.pos.copy()
    pos[0, :, 0:2] = 0.0
    pos[0, :, 2] = z
    return log.with_data(pos=pos)


def test_second_order_step(template):
    """z = 1 + y(t), y the underdamped unit step: overshoot, 2 % settling, rise by formula."""
    t = template.t
    wn, zeta = 2.0, 0.5
    wd = wn * np.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2)
                                      * np.sin(wd * t))
    m = metrics.compute(with_z(template, 1.0 + y))
    assert m["overshoot_pct"]["z"] == pytest.approx(
        100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), abs=0.05)
    fine = np.arange(0, 10, 1e-5)
    yf = 1 - np.exp(-zeta * wn * fine) * (np.cos(wd * fine) + zeta / np.sqrt(1 - zeta**2)
                                          * np.sin(wd * fine))
    settle = fine[np.flatnonzero(np.abs(yf - 1) > 0.02)[-1]]
    assert m["settling_time_s"]["z"] == pytest.approx(settle, abs=0.011)
    rise = fine[np.argmax(yf >= 0.9)] - fine[np.argmax(yf >= 0.1)]
    assert m["rise_time_s"]["z"] == pytest.approx(rise, abs=0.011)
    assert m["overshoot_pct"]["x"] is None  # an axis that does not move


def test_integral_metrics_of_an_exponential(template):
    """e = -exp(-t/tau): IAE -> tau, ISE -> tau/2, ITAE -> tau^2. Sampled at dt with the
    rectangle rule they are geometric series: IAE = dt / (1 - r), ISE = dt / (1 - r^2),
    ITAE = dt^2 r / (1 - r)^2 with r = exp(-dt/tau) (the tail past 10 s is negligible)."""
    t, tau = template.t, 0.5
    m = metrics.compute(with_z(template, 2.0 - np.exp(-t / tau)))
    dt = t[1] - t[0]
    r = np.exp(-dt / tau)
    assert m["iae"]["z"] == pytest.approx(dt / (1 - r), rel=1e-7)
    assert m["ise"]["z"] == pytest.approx(dt / (1 - r**2), rel=1e-7)
    assert m["itae"]["z"] == pytest.approx(dt**2 * r / (1 - r) ** 2, rel=1e-7)
    assert m["iae"]["z"] == pytest.approx(tau, rel=dt / tau)
    assert m["rmse"]["z"] == pytest.approx(np.sqrt(tau / 2 / t[-1]), rel=0.02)
    # counted from the first arrival, progress 1 - exp(-t/tau) >= 0.9: not the start's 1 m
    k90 = np.flatnonzero(1 - np.exp(-t / tau) >= 0.9)[0]
    assert m["max_abs_error"]["z"] == pytest.approx(np.exp(-t[k90] / tau), rel=1e-12)
    assert m["steady_state_error"]["z"] == pytest.approx(0.0, abs=1e-6)


def test_windows_come_from_the_reference():
    """hover: its settling time is the same with and without the impulse at 10 s; the square's
    steady state is not measured (it ends 1 s after its last move); setpoint's largest error is
    the controllers' own, not the 2.6 m they all start from."""
    base = ["duration_s=14"]
    with_impulse = metrics.compute(sim.fly(scenario.load("hover", base), "pd"))
    without = metrics.compute(sim.fly(scenario.load("hover", [*base, "disturbance=[]"]), "pd"))
    assert with_impulse["settling_time_s"] == without["settling_time_s"]
    assert with_impulse["settling_time_s"]["z"] < 10.0
    square = metrics.compute(sim.fly(scenario.load("square"), "pd"))
    assert square["steady_state_error"]["3d"] is None
    s = scenario.load("setpoint", ["duration_s=10"])
    peaks = [metrics.compute(sim.fly(s, c))["max_abs_error"]["3d"] for c in ("pd", "ipd")]
    assert peaks[0] != peaks[1] and max(peaks) < 0.5 * np.linalg.norm([1, 1, 1.95])


def test_constant_offset_is_steady_state_error(template):
    m = metrics.compute(with_z(template, np.full(len(template.t), 1.9)))
    assert m["steady_state_error"]["z"] == pytest.approx(-0.1)
    assert m["steady_state_error"]["3d"] == pytest.approx(0.1)
    assert m["settling_time_s"]["z"] is None  # it never settles


def test_a_failed_flight_has_no_numbers_but_its_worst_error(template):
    failed = dataclasses.replace(template, status=(Status("crashed", 3.0, "crashed"),))
    m = metrics.compute(failed)
    assert all(v is None for name, row in m.items() if name != "max_abs_error"
               for v in row.values())
    assert m["max_abs_error"]["3d"] is not None  # test_edges_metrics.py checks its value


def test_rotor_energy_is_drag_torque_times_speed(template):
    m = metrics.compute(template)
    from conftest import K_F, K_M, MASS_KG, G

    # near hover all along: 4 rotors at m g / 4, speed sqrt(T / k_f)
    hover_power = 4 * K_M * (MASS_KG * G / 4) * np.sqrt(MASS_KG * G / 4 / K_F)
    assert m["rotor_energy_j"]["3d"] == pytest.approx(hover_power * template.t[-1], rel=0.1)
