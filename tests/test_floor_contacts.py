"""MuJoCo's contacts off for a flight far above the floor (quadmfc.flight.plant.air_contacts):
the same flights bit for bit as with contacts on throughout, landings and crashes included."""

import mujoco
import numpy as np
import pytest
from conftest import HOVER_START

from quadmfc import scenario
from quadmfc.flight import plant, sim
from quadmfc.flight.loop import Loop
from quadmfc.flight.vehicle import build_model


@pytest.mark.parametrize("vehicle, foot, radius", [("hummingbird", (0.12, 0, -0.04), 0.01),
                                                   ("crazyflie", (0.03253, 0.03253, -0.012),
                                                    0.003)])
def test_the_reach_is_the_farthest_foot_and_the_floor_is_at_zero(vehicle, foot, radius):
    # only the feet collide (the MJCFs' visual geoms have contype 0); payload geoms neither
    assert plant.floor_reach(build_model(vehicle=vehicle, payload_mass_kg=0.2)) == (
        0.0, pytest.approx(np.linalg.norm(foot) + radius, abs=1e-12))


def test_a_world_with_more_than_a_flat_floor_keeps_contacts_on():
    spec = mujoco.MjSpec.from_string(
        "<mujoco><worldbody><geom type='plane' size='5 5 .1'/><geom type='box' size='.1 .1 .1'"
        " pos='0 0 2'/><body><freejoint/><geom size='.01'/></body></worldbody></mujoco>")
    assert plant.floor_reach(spec.compile()) is None
    tilted = mujoco.MjSpec.from_string(
        "<mujoco><worldbody><geom type='plane' size='5 5 .1' euler='10 0 0'/><body><freejoint/>"
        "<geom size='.01'/></body></worldbody></mujoco>")
    assert plant.floor_reach(tilted.compile()) is None


FLIGHTS = {
    # take-off, a 100 N downward impulse at hover (paper Fig. 5), back up
    "hover": ("hover", ["duration_s=4", "disturbance=[{start_s = 3.0, duration_s = 0.01, "
                        "force_n = [0.0, 0.0, -100.0]}]"]),
    # from 1 m down onto its feet: a landing
    "landing": ("hover", [*HOVER_START, "reference.target_m=[0, 0, 0.05]", "duration_s=3"]),
    # slammed into the floor from the air: crashed
    "crash": ("hover", [*HOVER_START, "duration_s=1.5", "disturbance=[{start_s = 0.5, "
                        "duration_s = 0.05, force_n = [0.0, 0.0, -400.0]}]"]),
    "square": ("square", ["duration_s=4"]),
}


@pytest.mark.parametrize("flight", FLIGHTS)
def test_contacts_off_in_the_air_fly_the_same_flights_bit_for_bit(flight, monkeypatch):
    name, overrides = FLIGHTS[flight]
    s = scenario.load(name, overrides)
    off = sim.fly(s, "pd")
    monkeypatch.setattr(plant, "FLOOR_CLEARANCE_M", np.inf)  # contacts on throughout
    on = sim.fly(s, "pd")
    assert [st.code for st in off.status] == [st.code for st in on.status]
    assert (flight == "crash") == (off.status[0].code == "crashed")
    for key, value in on.data.items():
        np.testing.assert_array_equal(off.data[key], value, err_msg=key)


def test_contacts_are_off_only_while_far_from_the_floor():
    s = scenario.load("hover", ["duration_s=3"])
    loop = Loop(s, "pd")
    flags, states = loop._plant.batch.expanded("opt.disableflags"), []
    while not loop.done.all():
        loop.step()
        states.append((float(loop._plant.qpos[0, 2]), bool(flags[0] & plant.CONTACT_OFF)))
    z, off = np.array(states).T
    top = sum(plant.floor_reach(loop._plant.model)) + plant.FLOOR_CLEARANCE_M
    assert off[:10].sum() == 0 and off.sum() > 0.8 * len(off)  # on the floor on; in the air off
    # off for a period only when the state it started from was above the clearance
    assert np.all(z[:-1][off[1:].astype(bool)] > top)


def test_a_flight_driven_through_the_floor_says_so_not_that_it_is_too_heavy():
    # the largest pulse a scenario allows (100x the weight) for 0.1 s from 1 m: through the
    # floor at over 20 m/s; the vehicle itself sits on its feet with any payload it may carry
    s = scenario.load("hover", [*HOVER_START, "duration_s=1.5", "disturbance=[{start_s = 1.0, "
                                "duration_s = 0.1, force_n = [0.0, 0.0, -700.0]}]"])
    message = sim.fly(s, "pd").status[0].message
    assert "went through the floor at" in message and "too heavy" not in message, message
