"""The position tick's glue on the numba engines: a built-in's compiled twin writes its command
straight into the log's rows of the tick (``update_into``) and says whether it is finite, instead
of the loop allocating, shape-checking and copying it. Against the numpy update (bit for bit, a
NaN as any NaN, on the strided rows the loop hands it), the finiteness flag against numpy's, and a
flight whose command turns NaN from a finite measurement ending as the numpy flight does."""

import numpy as np
import pytest

pytest.importorskip("numba")

from test_compiled_controllers import CASES, measurement, per_flight_gains, reference, setup
from test_numba_path import same_flights

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.flight.loop import Loop


@pytest.mark.parametrize(("numpy_cls", "compiled_cls", "params", "varied"), CASES,
                         ids=["pd", "pid", "ipd-fd", "ipd-algebraic", "ipd-accelerometer"])
def test_update_into_the_logs_rows_is_the_numpy_update(numpy_cls, compiled_cls, params, varied):
    n, K = 5, 6
    rng = np.random.default_rng(11)
    s = setup(n, rng)
    params = per_flight_gains(params, n, rng, varied)
    twins = numpy_cls(params, s), compiled_cls(params, s)
    for c in twins:
        c.reset(np.zeros((n, 3)), np.zeros((n, 3)), np.full(n, 7.0))
    names = [sig.name for sig in getattr(numpy_cls, "DIAGNOSTICS", ())]
    logs = [np.full((n, K), np.nan)] + [np.full((n, K, 3), np.nan) for _ in range(2 + len(names))]
    flags = []
    for k in range(K):  # tick 2's row 0 is measured NaN (measurement())
        meas, ref = measurement(rng, n, k), reference(rng)
        want = twins[0].update(meas, ref)
        rows = tuple(a[:, k] for a in logs)
        finite = twins[1].update_into(meas, ref.pos, ref.vel, ref.acc, ref.yaw, rows)
        wanted = (want.thrust, want.attitude, want.acceleration,
                  *(want.diagnostics[m] for m in names))
        for got, w in zip(rows, wanted, strict=True):  # bit for bit, any NaN as NaN
            assert np.array_equal(got, w, equal_nan=True)
        assert finite == all(np.isfinite(w).all() for w in wanted[:3])
        flags.append(finite)
    assert True in flags and not flags[2]


def test_the_loop_hands_a_twin_its_rows_only_without_sensor_effects():
    hover = scenario.load("hover", ["duration_s=0.1"])
    assert Loop(hover, "ipd", engine="numba")._into is not None
    assert Loop(hover, "ipd", engine="numpy")._into is None
    noisy = scenario.load("hover", ["duration_s=0.1", "sensors.position.delay_s=0.02"])
    assert Loop(noisy, "ipd", engine="numba")._into is None  # a sensor effect: update()


def test_a_non_finite_command_ends_its_flight_as_on_numpy():
    # lambda_x = 1e-308 makes u_x = inf, the tilt mapping NaN: a controller_error, from a
    # finite measurement, on flight 0 only
    s = scenario.load("hover", ["duration_s=0.2"])
    lam = {"controller.ipd.lam": [[1e-308, 10.0, 5.0], [10.0, 10.0, 5.0]]}
    numba, numpy = (sim.fly(s, "ipd", n=2, vary=lam, engine=e) for e in ("numba", "numpy"))
    same_flights(numba, numpy)
    assert [st.message for st in numba.status] == [st.message for st in numpy.status]
    assert numba.status[0].code == "controller_error" and "Command.attitude" in \
        numba.status[0].message
    assert numba.status[1].code == "ok"
