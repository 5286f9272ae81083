"""quadmfc.Loop: stepping it is fly, a given command is the controller's, rotor thrusts obey
Newton, reset starts the episode again, and bad input is one ConfigError naming it."""

import dataclasses

import numpy as np
import pytest

import quadmfc
from quadmfc import controllers
from quadmfc.flight import sim
from quadmfc.flight.vehicle import G
from quadmfc.schema import ConfigError

# in the air, level, no rotor drag: the rotors' thrust is the only force besides gravity
AIR = ["duration_s=0.3", "start.on_floor=false", "start.position_m=[0,0,1]",
       "aero.rotor_drag=false"]


def same(a, b) -> None:
    """Every signal, status and event of two logs identical, bit for bit."""
    assert a.data.keys() == b.data.keys()
    for name in a.data:
        np.testing.assert_array_equal(a.data[name], b.data[name], err_msg=name, strict=True)
    assert a.status == b.status and a.events == b.events


@pytest.fixture(scope="module")
def square():
    return quadmfc.load("square", ["duration_s=0.6"])


@pytest.mark.parametrize("controller", ["pd", "ipd", "indi"])
def test_stepping_a_loop_to_its_end_is_fly(square, controller):
    loop = quadmfc.Loop(square, controller, n=2, seeds=[3, 4], payload_mass_kg=[0.0, 0.2])
    steps = 0
    while not loop.done.all():
        loop.step()
        steps += 1
    assert steps == 60 and np.all(loop.t == pytest.approx(0.6))
    same(loop.log(), quadmfc.fly(square, controller, n=2, seeds=[3, 4],
                                 payload_mass_kg=[0.0, 0.2]))
    assert loop.log() is loop.log()  # the final log, built once (no events added twice)


def test_a_flight_of_a_batch_is_the_same_flight_alone(square):
    together = sim.fly(square, "ipd", n=2, seeds=[5, 6], payload_mass_kg=[0.1, 0.3]).flight(1)
    alone = sim.fly(square, "ipd", seeds=[6], payload_mass_kg=[0.3])
    for name in ("pos", "vel", "quat", "thrust_cmd", "meas_pos"):
        np.testing.assert_array_equal(together.data[name], alone.data[name], err_msg=name)


@pytest.mark.parametrize("controller", ["pd", "ipd"])
def test_the_controllers_own_command_given_back_is_the_same_flight(square, controller):
    own = sim.fly(square, controller, n=2, seeds=[1, 2])
    names = [sig.name for sig in getattr(controllers.resolve(controller), "DIAGNOSTICS", ())]
    loop = quadmfc.Loop(square, controller, n=2, seeds=[1, 2])
    for k in range(60):
        loop.step(command=controllers.Command(
            own.thrust_cmd[:, k], own.attitude_cmd[:, k], own.accel_cmd[:, k],
            {name: own.data[name][:, k] for name in names}))
    same(loop.log(), own)
    with pytest.raises(RuntimeError, match="no tick is left"):
        _ = loop.measurement


def test_a_given_thrust_and_attitude_pair_flies_and_logs_no_acceleration(square):
    own = sim.fly(square, "pd")
    loop = quadmfc.Loop(square, "pd")
    for k in range(60):
        loop.step(command=(own.thrust_cmd[:, k], own.attitude_cmd[:, k]))
    got = loop.log()
    np.testing.assert_array_equal(got.pos, own.pos)
    assert np.isnan(got.accel_cmd).all() and got.status == own.status


def test_a_nan_row_of_a_given_command_ends_that_flight_only(square):
    loop = quadmfc.Loop(square, "pd", n=2)
    m = loop.measurement
    thrust, attitude = np.array([np.nan, 7.0]), np.zeros((2, 3))
    assert m.pos.shape == (2, 3)
    loop.step(command=(thrust, attitude))
    assert loop.done.tolist() == [True, False]
    st = loop.log().status
    assert st[0].code == "controller_error" and "thrust" in st[0].message
    assert st[1].code == "interrupted" and "still flying" in st[1].message


def test_hover_thrusts_hold_the_vehicle_still_and_log_a_position_tick_per_period():
    s = quadmfc.load("hover", AIR)
    loop = quadmfc.Loop(s, "pd")
    weight = loop.flights[0].payload.mass_kg + quadmfc.fly(s, "pd").vehicle.mass_kg
    hold = np.full((1, 4), weight * G / 4)
    A = s.rates.attitude_per_position
    for _ in range(3 * A - 1):
        loop.step(thrusts=hold)
    # 2 periods and all but one attitude tick of the third: the third's start is its tick
    assert loop.t[0] == pytest.approx(2 * s.rates.pos_dt)
    with pytest.raises(ConfigError, match="thrusts"):
        loop.step()  # a position step in the middle of a period
    loop.step(thrusts=hold)
    log = loop.log()
    # the log so far: the 3 ticks flown (the 4th, sensed, is not flown yet)
    np.testing.assert_allclose(log.pos[0, :3], [[0, 0, 1]] * 3, atol=1e-9)
    np.testing.assert_allclose(log.vel[0, :3], 0.0, atol=1e-9)
    np.testing.assert_allclose(log.thrust_cmd[0, :3], 4 * hold[0, 0])
    assert np.isnan(log.attitude_cmd[0, :3]).all() and np.isnan(log.pos[0, 3:]).all()
    np.testing.assert_allclose(loop.measurement.pos, [[0, 0, 1]], atol=1e-9)


def test_more_thrust_climbs_at_the_rotors_thrust_over_the_mass():
    s = quadmfc.load("hover", AIR)
    loop = quadmfc.Loop(s, "pd")
    mass = quadmfc.fly(s, "pd").vehicle.mass_kg + s.payload.mass_kg
    for _ in range(10 * s.rates.attitude_per_position):
        loop.step(thrusts=np.full((1, 4), 1.2 * mass * G / 4))
    log = loop.log()
    k = 9  # the motors' lag has settled: the rotors give what they are told
    lift = log.rotor_thrust[0, k].sum()
    assert lift == pytest.approx(1.2 * mass * G, rel=1e-3)
    # Newton: (6e-5 apart at tick 9: the lag still moves the thrust within the last step)
    assert log.acc[0, k, 2] == pytest.approx(lift / mass - G, rel=1e-3)


def test_thrusts_beyond_the_rotors_range_are_clipped_and_logged_saturated():
    s = quadmfc.load("hover", AIR)
    loop = quadmfc.Loop(s, "pd")
    for _ in range(s.rates.attitude_per_position):
        loop.step(thrusts=np.full((1, 4), 1e6))
    assert loop.log().saturated[0, 0]


def test_reset_starts_the_same_episode_again_or_with_new_seeds():
    s = quadmfc.load("sensors", ["duration_s=0.3"])
    loop = quadmfc.Loop(s, "ipd", n=2, seeds=[1, 2])
    for _ in range(12):
        loop.step()
    first = loop.log()
    loop.reset()
    assert loop.t.tolist() == [0.0, 0.0] and not loop.done.any()
    while not loop.done.all():
        loop.step()
    same(loop.log(), sim.fly(s, "ipd", n=2, seeds=[1, 2]))
    assert first.status[0].code == "interrupted"  # the earlier episode's log is its own
    loop.reset(seeds=[7, 8], flights=[True, True])
    while not loop.done.all():
        loop.step()
    same(loop.log(), sim.fly(s, "ipd", n=2, seeds=[7, 8]))


@pytest.mark.parametrize("call, name", [
    (lambda lp: lp.step(thrusts=np.full((2, 4), np.nan)), "thrusts"),
    (lambda lp: lp.step(thrusts=np.ones((2, 3))), "thrusts"),
    (lambda lp: lp.step(thrusts="fast"), "thrusts"),
    (lambda lp: lp.step(thrusts=np.ones((2, 4)), command=(np.ones(2), np.zeros((2, 3)))),
     "thrusts"),
    (lambda lp: lp.step(command="up"), "command"),
    (lambda lp: lp.step(command=(np.ones(3), np.zeros((3, 3)))), "command"),
    (lambda lp: lp.step(command=("a", "b")), "command"),
    (lambda lp: lp.reset(seeds=[1]), "seeds"),
    (lambda lp: lp.reset(seeds=[-1, 2]), "seeds[0]"),
    (lambda lp: lp.reset(flights=[5]), "flights"),
    (lambda lp: lp.reset(flights="all"), "flights"),
])
def test_bad_input_is_one_line_naming_it_and_flies_nothing(square, call, name):
    loop = quadmfc.Loop(square, "pd", n=2)
    with pytest.raises(ConfigError) as info:
        call(loop)
    assert name in str(info.value) and "\n" not in str(info.value)
    assert loop.t.tolist() == [0.0, 0.0] and not np.isfinite(loop.log().pos[:, 1]).any()


def test_the_measurement_and_reference_are_read_only_and_those_of_the_tick(square):
    loop = quadmfc.Loop(square, "pd")
    loop.step()
    m, r = loop.measurement, loop.reference
    assert m.t == pytest.approx(square.rates.pos_dt)
    for a in (m.pos, m.vel, m.quat, r.pos):
        with pytest.raises(ValueError):
            a[...] = 0.0
    seen = m.pos.copy()
    while not loop.done.all():
        loop.step()
    np.testing.assert_array_equal(loop.log().meas_pos[:, 1], seen)


def test_a_controller_failing_in_init_leaves_every_flight_done(square, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("no")

    monkeypatch.setattr(controllers.resolve("pd"), "__init__", broken)
    loop = quadmfc.Loop(square, "pd", n=2)
    assert loop.done.all()
    assert loop.step().all()
    assert [st.code for st in loop.log().status] == ["controller_error"] * 2


def test_ctrl_c_in_fly_keeps_the_log_so_far(square, monkeypatch):
    real, calls = sim.Loop._tick, [0]

    def tick(self, given):
        calls[0] += 1
        if calls[0] == 20:
            raise KeyboardInterrupt
        real(self, given)

    monkeypatch.setattr(sim.Loop, "_tick", tick)
    with pytest.raises(sim.FlightInterrupted) as info:
        sim.fly(square, "pd")
    log = info.value.log
    assert log.status[0].code == "interrupted" and log.status[0].t_s == pytest.approx(0.19)
    assert np.isfinite(log.pos[0, :19]).all() and np.isnan(log.pos[0, 20:]).all()
    assert dataclasses.is_dataclass(log)


def test_ctrl_c_in_a_step_ends_the_flights_interrupted_until_reset(square, monkeypatch):
    loop = quadmfc.Loop(square, "pd")
    loop.step()

    def interrupted(*args):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(sim.Loop, "_tick", interrupted)
        with pytest.raises(sim.FlightInterrupted) as info:
            loop.step()
    assert info.value.log.status[0].code == "interrupted" and loop.done.all()
    assert np.isfinite(info.value.log.pos[0, 0]).all()
    loop.reset()
    assert not loop.done.any()


@pytest.mark.parametrize("kwargs, name", [
    ({"n": 0}, "n"), ({"n": 2.5}, "n"), ({"seeds": [1, 2]}, "seeds"),
    ({"seeds": [float("nan")]}, "seeds[0]"), ({"payload_mass_kg": [float("inf")]},
                                             "payload_mass_kg[0]"),
    ({"controller": "nope"}, "controller"),
])
def test_a_loop_refuses_what_fly_refuses_in_one_line(square, kwargs, name):
    with pytest.raises(ConfigError) as info:
        quadmfc.Loop(square, **kwargs)
    assert name in str(info.value) and "\n" not in str(info.value)


def test_a_loop_from_flights_refuses_a_scenario_alone(square):
    with pytest.raises(ConfigError, match="flights"):
        sim.Loop.from_flights(square, "pd")
