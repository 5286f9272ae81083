"""The attitude period inside MuJoCo's step (engine ``numba-callback``, quadmfc.flight.callback):
every bundled scenario with every built-in controller flies, by default (no engine asked), the
path :data:`DEFAULT_PATH` lists for it (the table of docs/speed.md) and the numpy path's flights
bit for bit (every logged signal): the callback, or ``numba`` for the flights whose per-tick work
is not all compiled built-ins, and the log says which; a batch flight is the flight alone (a
persistent batch and one of shared MjDatas); the process-wide hook dispatches by each flight's
own tag (loops interleaved, batches in threads, a model quadmfc did not build untouched) and
falls back, said once, when it cannot be installed or its offsets not verified.
"""

import ctypes
import warnings
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
import pytest

pytest.importorskip("numba")

from quadmfc import scenario  # noqa: E402
from quadmfc.controllers import COMPARED  # noqa: E402
from quadmfc.flight import callback, sim  # noqa: E402
from quadmfc.flight.engine import CALLBACK, ENV  # noqa: E402
from quadmfc.flight.loop import Loop  # noqa: E402
from quadmfc.flight.plant import PERSISTENT_UP_TO  # noqa: E402
from quadmfc.outputs import metrics  # noqa: E402
from quadmfc.schema import ConfigError  # noqa: E402

SHORT = ["duration_s=0.6"]
# the path each bundled scenario flies by default, with every built-in controller (Lee's own
# attitude law the callback flies too): numba where the callback cannot fly a stage, a wind
# (gust, wind), prescribed pulses (hover, crazyflie-hover), rotor faults (motor-fault,
# crazyflie-motor-fault); docs/speed.md lists the same (test_engine_default.py checks it)
DEFAULT_PATH = {
    # a pulse's own position period flies numba, the others the callback
    "circle": CALLBACK, "crazyflie-hover": "numba+numba-callback",
    "crazyflie-motor-fault": "numba", "crazyflie-payload": CALLBACK, "crazyflie-square": CALLBACK,
    "figure8": CALLBACK, "gust": "numba", "hover": "numba+numba-callback", "motor-fault": "numba",
    "payload": CALLBACK,
    "sensors": CALLBACK, "setpoint": CALLBACK, "square": CALLBACK, "wind": "numba",
}


def same_flights(a, b) -> None:
    assert a.data.keys() == b.data.keys()
    for name in a.data:
        assert np.array_equal(a.data[name], b.data[name], equal_nan=True), name
    assert [str(s) for s in a.status] == [str(s) for s in b.status]


def test_the_table_lists_every_bundled_scenario():
    assert sorted(DEFAULT_PATH) == sorted(scenario.bundled())


@pytest.mark.parametrize("name", sorted(scenario.bundled()))
@pytest.mark.parametrize("controller", [*COMPARED, "ars"])
def test_the_default_path_flies_the_numpy_flights(monkeypatch, name, controller):
    monkeypatch.delenv(ENV, raising=False)
    # the scenario's pulses moved into the short flight, so that it meets them as the whole one
    pulses = ", ".join(f"{{start_s = 0.3, duration_s = {d.duration_s!r}, force_n = "
                       f"{list(d.force_n)!r}}}" for d in scenario.load(name).disturbance)
    s = scenario.load(name, [*SHORT, *([f"disturbance=[{pulses}]"] if pulses else [])])
    got, want = sim.fly(s, controller), sim.fly(s, controller, engine="numpy")
    assert got.engine == DEFAULT_PATH[name]  # no silent fallback
    same_flights(got, want)
    assert str(metrics.compute(got, 0)) == str(metrics.compute(want, 0))


@pytest.mark.parametrize("drag", ["true", "false"])
@pytest.mark.parametrize("thrusts", [False, True])
def test_a_pulse_leaves_nothing_behind_for_the_callback(monkeypatch, drag, thrusts):
    # the pulse's period flies numba (a whole period of force: 0.01 s); without the rotor drag
    # the callback writes no wrench, so the pulse's must be gone when it flies again
    monkeypatch.delenv(ENV, raising=False)
    s = scenario.load("hover", ["duration_s=1.2", f"aero.rotor_drag={drag}", "disturbance=[{"
                                "start_s = 0.5, duration_s = 0.01, force_n = [0, 0, -20.0]}]"])
    flown = {}
    for engine in (None, "numba"):
        loop, ticks = Loop(s, "pd", engine=engine), 0
        while not loop.done.all():
            for _ in range(10 if thrusts and ticks == 49 else 0):  # the pulse's two periods
                loop.step(thrusts=np.full((1, 4), 1.8))
            loop.step()
            ticks += 1
        flown[engine] = loop.log()
    assert flown[None].engine == "numba+numba-callback"
    same_flights(flown[None], flown["numba"])


@pytest.mark.parametrize("n", [3, PERSISTENT_UP_TO + 1])  # one MjData per flight, or shared
def test_a_batch_flight_is_the_flight_alone_on_the_callback(n):
    s = scenario.load("payload", ["duration_s=0.3"])
    masses = np.linspace(0.0, 0.4, n)
    batch = sim.fly(s, "ipd", n=n, payload_mass_kg=masses, engine=CALLBACK)
    assert batch.engine == CALLBACK
    for i in (1, n - 1):
        alone = sim.fly(s, "ipd", payload_mass_kg=[masses[i]], engine="numpy")
        for key, value in alone.data.items():
            row = batch.data[key]
            assert np.array_equal(row[i:i + 1] if row.shape[:1] == (n,) else row, value,
                                  equal_nan=True), key


def test_two_loops_interleaved_and_two_batches_in_threads_keep_their_own_flights():
    a_s, b_s = scenario.load("square", SHORT), scenario.load("figure8", SHORT)
    a, b = Loop(a_s, "ipd", engine=CALLBACK), Loop(b_s, "pd", n=2, engine=CALLBACK)
    while not (a.done.all() and b.done.all()):
        for loop in (a, b):
            if not loop.done.all():
                loop.step()
    a_want, b_want = sim.fly(a_s, "ipd", engine="numpy"), sim.fly(b_s, "pd", n=2,
                                                                   engine="numpy")
    same_flights(a.log(), a_want)
    same_flights(b.log(), b_want)
    with ThreadPoolExecutor(2) as pool:
        logs = list(pool.map(lambda job: sim.fly(*job, engine=CALLBACK),
                             [(a_s, "ipd", 1), (b_s, "pd", 2)]))
    assert [log.engine for log in logs] == [CALLBACK, CALLBACK]
    same_flights(logs[0], a_want)
    same_flights(logs[1], b_want)


def test_a_model_quadmfc_did_not_build_is_left_untouched():
    sim.fly(scenario.load("square", ["duration_s=0.1"]), "pd", engine=CALLBACK)
    assert mujoco.get_mjcb_control() is not None  # the hook stays, process-wide
    spec = mujoco.MjSpec()
    spec.nuserdata = callback.NUSERDATA  # the size of quadmfc's tag, values of its own
    body = spec.worldbody.add_body(pos=[0, 0, 1])
    body.add_freejoint()
    body.add_geom(size=[0.1, 0.1, 0.1])
    model = spec.compile()

    def flown() -> np.ndarray:
        data = mujoco.MjData(model)
        data.userdata[:] = [0.0, 0.0, 0.0, 0.0]  # as an idle quadmfc flight's, key aside
        for _ in range(50):
            mujoco.mj_step(model, data)
        return np.concatenate([data.qpos, data.qvel, data.userdata])

    with_hook = flown()
    hook = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    try:
        without = flown()
    finally:
        mujoco.set_mjcb_control(hook)
    assert np.array_equal(with_hook, without)


def test_a_thrusts_step_on_the_callback_is_refused_naming_it():
    loop = Loop(scenario.load("square", SHORT), "pd", engine=CALLBACK)
    with pytest.raises(ConfigError, match="thrusts"):
        loop.step(thrusts=np.full((1, 4), 2.0))


@pytest.mark.parametrize("why", ["offsets", "another hook"])
def test_the_callback_falls_back_to_numba_and_says_so_once(monkeypatch, why):
    s = scenario.load("square", ["duration_s=0.1"])
    hook = mujoco.get_mjcb_control()
    monkeypatch.setattr(callback, "_said", set())
    other = None
    if why == "offsets":
        def broken():
            raise RuntimeError("mjData/mjModel fields not found")

        monkeypatch.setattr(callback, "_state", {})
        monkeypatch.setattr(callback, "_offsets", broken)
    else:
        sim.fly(s, "pd", engine=CALLBACK)  # the hook installed, then a user's own instead
        hook = mujoco.get_mjcb_control()
        other = ctypes.CFUNCTYPE(None, ctypes.c_ssize_t, ctypes.c_ssize_t)(lambda m, d: None)
        mujoco.set_mjcb_control(other)
    try:
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter("always")
            logs = [sim.fly(s, "pd", engine=CALLBACK) for _ in range(2)]
    finally:
        mujoco.set_mjcb_control(hook)
    assert [log.engine for log in logs] == ["numba", "numba"]
    assert len([w for w in said if f"{CALLBACK} not available" in str(w.message)]) == 1
    same_flights(logs[0], sim.fly(s, "pd", engine="numpy"))


def test_a_flight_mujoco_resets_within_a_period_ends_diverged_and_stays_tagged():
    """MuJoCo resets a non-finite state, userdata included: the flight ends diverged at the
    same tick as on the numpy path (its logged state at that tick may differ: the rest of its
    period flew the last thrusts held) and its tag is put back."""
    s = scenario.load("square", SHORT)
    logs = {}
    for engine in (CALLBACK, "numpy"):
        loop = Loop(s, "pd", n=2, engine=engine)
        loop.step()
        loop._plant.qvel[1, 0] = np.nan  # flight 1 only
        while not loop.done.all():
            loop.step()
        logs[engine] = loop.log()
        if engine == CALLBACK:
            user = loop._plant.batch.bind("userdata")
            assert np.array_equal(user[:, 1:3], [[user[0, 1], 0], [user[0, 1], 1]])
            assert user[0, 0] == user[1, 0] != 0.0
    got, want = logs[CALLBACK], logs["numpy"]
    assert [str(x) for x in got.status] == [str(x) for x in want.status]
    assert got.status[1].code == "diverged"
    for name in want.data:  # the other flight is untouched
        row = want.data[name]
        if row.shape[:1] == (2,):
            assert np.array_equal(got.data[name][0], row[0], equal_nan=True), name


def test_every_slot_taken_flies_numba_and_says_so(monkeypatch):
    monkeypatch.setattr(callback, "_free", [])
    monkeypatch.setattr(callback, "_said", set())
    s = scenario.load("square", ["duration_s=0.1"])
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        log = sim.fly(s, "pd", engine=CALLBACK)
    assert log.engine == "numba"
    assert [str(w.message) for w in said if CALLBACK in str(w.message)] == [
        f"quadmfc: {CALLBACK} not available (more than {callback.MAX_SLOTS} loops on the "
        f"{CALLBACK} path at once): flying the numba path"]
