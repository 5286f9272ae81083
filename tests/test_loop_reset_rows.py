"""Loop.reset(flights=mask): the reset flights are each the same flight flown alone from a fresh
Loop, bit for bit; the others go on as if nothing happened; bad masks and seeds are one
ConfigError naming them."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import quadmfc
from quadmfc.flight import sim
from quadmfc.flight.loop import FlightInterrupted, Loop
from quadmfc.schema import ConfigError
from quadmfc.world import actuators

AIR = ["start.on_floor=false", "start.position_m=[0,0,1]"]
PLUGINS = str(Path(__file__).resolve().parents[1] / "examples" / "side_force.toml")
SHORT = "duration_s=0.3"
KINDS = {
    "still air": ("hover", [SHORT, *AIR, "disturbance=[]", "aero.rotor_drag=false"], "ipd"),
    "wind, gust, Dryden": ("wind", [SHORT, "wind.gust=[{start_s=0.05, duration_s=0.2, "
                                            "peak_mps=[2.0, 0.0, 1.0]}]"], "ipd"),
    "sensors: noise, bias, delay": ("sensors", [SHORT, "sensors.position.bias_m=[0.01,0,-0.02]",
                                                "sensors.attitude.std_rad=0.002"], "ipd"),
    "motor fault from 0.12 s": ("motor-fault", [SHORT, *AIR, "motor_fault[0].start_s=0.12"],
                                "ipd"),
    "payload, floor start": ("payload", [SHORT], "ipd"),
    "pd": ("square", [SHORT], "pd"),
    "pid": ("square", [SHORT], "pid"),
    "lee": ("square", [SHORT], "lee"),
    "indi": ("sensors", [SHORT], "indi"),
    "a force model and a sensor effect by file": (PLUGINS, [SHORT], "ipd"),
}


def row_is(log, i, alone) -> None:
    """Row ``i`` of ``log`` is the one flight of ``alone``: every signal, status and event."""
    for sig in log.signals:
        got, want = log.data[sig.name], alone.data[sig.name]
        if not sig.shared:
            got, want = got[i], want[0]
        np.testing.assert_array_equal(got, want, err_msg=sig.name, strict=True)
    assert log.status[i] == alone.status[0]

    def own(lg, row):
        return sorted((e.t_s, e.kind, e.text) for e in lg.events if e.flight in (row, -1))

    assert own(log, i) == own(alone, 0)


@pytest.mark.parametrize("kind", list(KINDS))
def test_a_reset_flight_is_that_flight_alone_and_the_others_fly_on(kind):
    name, over, ctrl = KINDS[kind]
    resets_each_row_alone(quadmfc.load(name, over), ctrl, {})


@pytest.mark.parametrize("engine", ["numpy", "numba-callback"])
def test_the_other_engines_reset_flights_alike(engine):
    resets_each_row_alone(quadmfc.load("square", [SHORT]), "pd", {"engine": engine})


def test_given_rotors_are_each_reset_flights_own():
    s = quadmfc.load("hover", [SHORT, *AIR, "disturbance=[]"])
    flights = [dataclasses.replace(s, seed=i) for i in (1, 2, 3)]
    rotors = actuators.from_scenario(flights, 0.0125, 0.025)
    rotors = dataclasses.replace(rotors, k_f_scale=rotors.k_f_scale * [[0.9], [1.0], [1.1]])
    resets_each_row_alone(s, "pd", {"rotors": rotors},
                          alone=lambda i: {"rotors": rotors.rows(np.array([i]))})


def resets_each_row_alone(s, ctrl, options, alone=lambda i: {}) -> None:
    """Rows 1 then 0 and 1 of a batch of 3 reset at two ticks: each is its flight alone, row
    2 the flight it was flying."""
    masses = [0.0, 0.1, 0.05]
    loop = Loop(s, ctrl, n=3, seeds=[1, 2, 3], payload_mass_kg=masses, **options)
    untouched = sim.fly(s, ctrl, n=3, seeds=[1, 2, 3], payload_mass_kg=masses, **options)
    for _ in range(4):
        loop.step()
    loop.reset(seeds=[9], flights=np.array([False, True, False]))
    for _ in range(5):
        loop.step()
    # row 1 again (its part's only row) with row 0, at another tick: a part of two rows
    loop.reset(flights=[True, True, False])
    assert loop.t.tolist() == [0.0, 0.0, pytest.approx(9 * s.rates.pos_dt)]
    while not loop.done.all():
        loop.step()
    log = loop.log()
    assert [f.seed for f in log.flights] == [1, 9, 3]
    for i in (0, 1):
        row_is(log, i, sim.fly_flights([loop.flights[i]], ctrl, **{**options, **alone(i)}))
    row_is(log, 2, untouched.flight(2))


def test_a_partial_reset_in_a_period_of_thrusts_flies_its_own_periods():
    s = quadmfc.load("hover", [SHORT, *AIR, "disturbance=[]"])
    hover = np.full((2, 4), 0.3)
    loop, alone = Loop(s, "pd", n=2, seeds=[1, 2]), Loop(s, "pd", seeds=[5])
    for _ in range(3):  # a position period is several attitude periods: 3 is inside one
        loop.step(thrusts=hover)
    loop.reset(seeds=[5], flights=[False, True])
    for _ in range(3 * s.rates.attitude_per_position):
        loop.step(thrusts=hover)
        alone.step(thrusts=hover[:1])
    with pytest.raises(ConfigError, match="command"):  # row 0's part is mid-period
        loop.step()
    assert loop.t[1] == alone.t[0]
    np.testing.assert_array_equal(loop.measurement.pos[1], alone.measurement.pos[0])
    log, one = loop.log(), alone.log()
    np.testing.assert_array_equal(log.pos[1], one.pos[0])
    assert log.status[1].code == one.status[0].code == "interrupted"  # still flying


def test_a_given_command_reaches_each_row_where_it_flies():
    s = quadmfc.load("square", [SHORT])
    own = sim.fly(s, "pd", seeds=[4])
    loop = Loop(s, "pd", n=2, seeds=[1, 4])
    loop.step()
    loop.reset(flights=[False, True])
    for k in range(30):
        m, r = loop.measurement, loop.reference
        # row 0 flew its 0.3 s one step sooner: nothing left to measure (NaN), done
        first = pytest.approx((k + 1) * 0.01) if k < 29 else pytest.approx(np.nan, nan_ok=True)
        assert m.t.tolist() == [first, pytest.approx(k * 0.01)]
        np.testing.assert_array_equal(r.pos[1], own.ref_pos[k])
        cmd = (np.array([9.0, own.thrust_cmd[0, k]]),
               np.stack([np.zeros(3), own.attitude_cmd[0, k]]))
        loop.step(command=cmd)
    np.testing.assert_array_equal(loop.log().pos[1], own.pos[0])


def test_a_finished_flight_reset_flies_again_and_an_empty_mask_resets_nothing():
    s = quadmfc.load("square", ["duration_s=0.1"])
    loop = Loop(s, "pd", n=2, seeds=[1, 2])
    while not loop.done.all():
        loop.step()
    before = loop.log()
    loop.reset(flights=[False, False])
    assert loop.log() is before and loop.done.all()
    loop.reset(flights=[True, False])
    assert loop.done.tolist() == [False, True]
    while not loop.done.all():
        loop.step()
    log = loop.log()
    row_is(log, 0, sim.fly(s, "pd", seeds=[1]))
    row_is(log, 1, before.flight(1))


def test_ctrl_c_after_a_partial_reset_keeps_every_rows_flight(monkeypatch):
    s = quadmfc.load("square", [SHORT])
    loop = Loop(s, "pd", n=2)
    loop.step()
    loop.reset(flights=[True, False])
    loop.step()
    part = next(owner for owner, _, _ in loop._groups if owner is not loop)

    def interrupted(given):
        raise KeyboardInterrupt

    monkeypatch.setattr(part, "_tick", interrupted)
    with pytest.raises(FlightInterrupted) as info:
        loop.step()
    log = info.value.log
    assert [st.code for st in log.status] == ["interrupted", "interrupted"]
    assert np.isfinite(log.pos[0, :2]).all() and np.isfinite(log.pos[1, :3]).all()
    assert loop.done.all()


class _Push:
    """A force model given from Python: built for its whole batch."""

    SIGNALS = ()

    def update(self, t, plant):
        return None


@pytest.mark.parametrize("call, name", [
    (lambda lp: lp.reset(flights=[True]), "flights"),
    (lambda lp: lp.reset(flights=[1.0, 0.0, 0.0]), "flights"),
    (lambda lp: lp.reset(flights=[np.nan, 0.0, 1.0]), "flights"),
    (lambda lp: lp.reset(flights=[0, 1, 0]), "flights"),
    (lambda lp: lp.reset(flights="all"), "flights"),
    (lambda lp: lp.reset(flights=np.ones((3, 1), dtype=bool)), "flights"),
    (lambda lp: lp.reset(flights=[True, False, True], seeds=[1]), "seeds"),
    (lambda lp: lp.reset(flights=[True, False, False], seeds=[1, 2, 3]), "seeds"),
    (lambda lp: lp.reset(flights=[True, False, False], seeds="7"), "seeds"),
    (lambda lp: lp.reset(flights=[True, False, False], seeds=[1.5]), "seeds[0]"),
    (lambda lp: lp.reset(flights=[True, False, False], seeds=[-1]), "seeds[0]"),
    (lambda lp: lp.reset(flights=[False, True, False], seeds=[2**63]), "seeds[0]"),
])
def test_bad_masks_and_seeds_are_one_line_naming_them_and_change_nothing(call, name):
    s = quadmfc.load("square", [SHORT])
    loop = Loop(s, "pd", n=3)
    loop.step()
    with pytest.raises(ConfigError) as info:
        call(loop)
    assert name in str(info.value) and "\n" not in str(info.value)
    assert not loop._groups and loop.t.tolist() == [pytest.approx(0.01)] * 3


def test_a_partial_reset_of_given_objects_or_an_unbuilt_loop_is_refused_naming_flights():
    s = quadmfc.load("square", [SHORT])
    loop = Loop(s, "pd", n=2, force_models=[_Push()])
    with pytest.raises(ConfigError, match="flights.*force_models") as info:
        loop.reset(flights=[True, False])
    assert "\n" not in str(info.value)
    loop.reset(flights=[True, True])  # a whole reset builds them as before
    with pytest.raises(ConfigError, match="flights.*not built"):
        Loop.__new__(Loop).reset()


def test_a_whole_reset_after_partial_ones_is_one_batch_again():
    s = quadmfc.load("sensors", ["duration_s=0.1"])
    loop = Loop(s, "ipd", n=2, seeds=[1, 2])
    loop.step()
    loop.reset(seeds=[8], flights=[True, False])
    loop.step()
    loop.reset()  # every flight, each with its seed now: 8 and 2
    assert not loop._groups and loop.t.tolist() == [0.0, 0.0]
    while not loop.done.all():
        loop.step()
    log = loop.log()
    assert log is loop.log()
    want = sim.fly(s, "ipd", n=2, seeds=[8, 2])
    for name in want.data:
        np.testing.assert_array_equal(log.data[name], want.data[name], err_msg=name)
    assert log.status == want.status and log.events == want.events


def test_a_partial_reset_whose_part_flew_another_path_says_both(monkeypatch):
    """The joined log's engine names every path its flights flew, never the first part's alone
    (a part falls back to numba when the callback cannot take it)."""
    from quadmfc.flight import callback

    loop = Loop(quadmfc.load("square", [SHORT]), "pd", n=2, engine="numba-callback")
    loop.step()
    assert loop.log().engine == "numba-callback"
    monkeypatch.setattr(callback, "attach", lambda *args, **kwargs: None)
    loop.reset(flights=np.array([True, False]))
    loop.step()
    assert loop.log().engine == "numba+numba-callback"
