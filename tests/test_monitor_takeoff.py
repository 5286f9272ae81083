"""Flights that never leave the floor end ``no_takeoff``, with when and why from the vehicle's
own figures; a reference that keeps the vehicle on the floor is not one."""

import re

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.flight.monitor import NO_TAKEOFF_MIN_S, NO_TAKEOFF_S, Monitor
from quadmfc.flight.vehicle import G
from quadmfc.outputs import metrics

HEAVY = ["payload.mass_kg=5", "disturbance=[]", "duration_s=7"]


def figures(message: str) -> dict[str, float]:
    found = re.search(r"thrust command ([\d.]+) N .*4 x ([\d.]+) N = ([\d.]+) N\) against a "
                      r"weight of ([\d.]+) N", message)
    assert found, message
    return dict(zip(["thrust", "rotor", "limit", "weight"], map(float, found.groups()),
                    strict=True))


@pytest.mark.parametrize("controller, at_limit", [("ipd", True), ("pd", False)])
def test_a_vehicle_too_heavy_to_lift_is_no_takeoff_with_thrust_against_weight(controller,
                                                                             at_limit):
    """5 kg on a 0.716 kg vehicle whose rotors give 4 x 6.0 N: 56 N of weight against 24 N. The
    iPD's thrust winds up to its limit; the PD (no integral) asks for far less."""
    log = sim.fly(scenario.load("hover", HEAVY), controller)
    st, v = log.status[0], log.vehicle
    assert st.code == "no_takeoff" and not st.completed
    assert st.t_s == pytest.approx(NO_TAKEOFF_S)
    f = figures(st.message)
    assert f["weight"] == pytest.approx((v.mass_kg + 5.0) * G, rel=1e-3)
    assert f["rotor"] == pytest.approx(v.thrust_max_n, rel=1e-3)
    assert f["limit"] == pytest.approx(4 * v.thrust_max_n, rel=1e-3)
    assert ("at its limit" in st.message) == at_limit
    assert (f["thrust"] == pytest.approx(f["limit"], rel=0.01)) == at_limit
    end = int(round(st.t_s * 100))
    assert np.isnan(log.pos[0, end + 1:]).all() and metrics.compute(log)["iae"]["z"] is None
    assert [e.kind for e in log.events if e.kind == "no_takeoff"] == ["no_takeoff"]


def test_a_flight_shorter_than_the_wait_is_decided_at_its_end():
    log = sim.fly(scenario.load("hover", [*HEAVY[:2], "duration_s=2"]), "ipd")
    st = log.status[0]
    assert st.code == "no_takeoff" and st.t_s == 2.0
    assert "by the end of the flight" in st.message and "in the 1.99 s since" in st.message


def test_a_flight_that_ends_within_a_second_of_the_climb_is_too_short_to_say():
    """Even 10 % of excess thrust lifts 5 cm in 0.32 s; 0.5 s of a hopeless flight is still no
    evidence the monitor may state."""
    assert NO_TAKEOFF_MIN_S == 1.0
    st = sim.fly(scenario.load("hover", [*HEAVY[:2], "duration_s=0.5"]), "ipd").status[0]
    assert st.code == "ok", st.message


@pytest.mark.parametrize("target_z", [0.0, 0.05])
def test_a_reference_that_stays_on_the_floor_is_not_a_failed_takeoff(target_z):
    st = sim.fly(scenario.load("hover", [*HEAVY, f"reference.target_m=[0, 0, {target_z}]"]),
                 "ipd").status[0]
    assert st.code == "ok", st.message


def test_a_batch_ends_the_flights_it_ends_alone():
    """Flight 1 (5 kg) never lifts; flight 0 (none) flies: each as it does alone."""
    s = scenario.load("hover", HEAVY)
    both = sim.fly(s, "pd", n=2, payload_mass_kg=[0.0, 5.0])
    assert [st.code for st in both.status] == ["ok", "no_takeoff"]
    alone = sim.fly(s, "pd", payload_mass_kg=[5.0])
    assert both.status[1] == alone.status[0]


def test_an_interrupted_flight_on_the_floor_stays_interrupted():
    s = scenario.load("hover", HEAVY)
    ticks = int(s.duration_s * 100)
    mon = Monitor(s, 1, rest_z=0.05, on_floor=True, reference=np.tile([0, 0, 1.0], (ticks, 1)))
    qpos, qvel = np.array([[0.0, 0.0, 0.05, 1.0, 0.0, 0.0, 0.0]]), np.zeros((1, 6))
    for k in range(50):
        mon.check(k, k / 100, qpos, qvel, np.zeros(1, bool), np.zeros(1), np.zeros((1, 3)))
    mon.interrupt(0.49)
    assert mon.final(s.duration_s)[0].code == "interrupted"
