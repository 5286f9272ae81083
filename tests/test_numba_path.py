"""The compiled path (QUADMFC_ENGINE=numba, the default) flies the same flights as the numpy path:
every bundled scenario with the iPD and the square with every built-in controller, shortened to
3 s, bit for bit in every logged signal (so the metrics agree far inside the issue's 1e-9); the
path that flew is in the log and the results; a bad choice is refused in one line; numba missing
flies numpy and says so; two loops of different scenarios stepped in turn give each one's flights.
"""

import json
import warnings

import numpy as np
import pytest

pytest.importorskip("numba")

from quadmfc import scenario  # noqa: E402
from quadmfc.controllers import COMPARED  # noqa: E402
from quadmfc.flight import engine, sim  # noqa: E402
from quadmfc.flight.loop import Loop  # noqa: E402
from quadmfc.outputs import metrics  # noqa: E402
from quadmfc.schema import ConfigError  # noqa: E402

SHORT = ["duration_s=3.0"]
BUNDLED = ("gust", "hover", "motor-fault", "payload", "sensors", "setpoint", "square", "wind")


def same_flights(a, b) -> None:
    assert a.data.keys() == b.data.keys()
    for name in a.data:
        assert np.array_equal(a.data[name], b.data[name], equal_nan=True), name
    assert [s.code for s in a.status] == [s.code for s in b.status]


def both(s, controller, **options):
    logs = {e: sim.fly(s, controller, engine=e, **options) for e in engine.ENGINES}
    assert {e: log.engine for e, log in logs.items()} == {e: e for e in engine.ENGINES}
    return logs["numba"], logs["numpy"]


@pytest.mark.parametrize(("name", "controller"),
                         [(n, "ipd") for n in BUNDLED]
                         + [("square", c) for c in (*COMPARED, "ars") if c != "ipd"])
def test_compiled_path_flies_the_numpy_flights(name, controller):
    compiled, reference = both(scenario.load(name, SHORT), controller)
    same_flights(compiled, reference)
    got, want = metrics.compute(compiled, 0), metrics.compute(reference, 0)
    assert got.keys() == want.keys()
    for key in want:
        for axis, value in want[key].items():
            if value is None or got[key][axis] is None or np.isnan(value):
                assert str(got[key][axis]) == str(value), (key, axis)
            else:
                assert abs(got[key][axis] - value) <= 1e-9 * max(1.0, abs(value)), (key, axis)


def test_a_batch_flight_is_the_flight_alone_compiled():
    s = scenario.load("payload", SHORT)
    batch = sim.fly(s, "ipd", n=3, payload_mass_kg=[0.0, 0.2, 0.4], seeds=[1, 2, 3],
                    engine="numba")
    alone = sim.fly(s, "ipd", seeds=[2], payload_mass_kg=[0.2], engine="numba")
    for name, value in alone.data.items():
        row = batch.data[name]
        assert np.array_equal(row[1:2] if row.shape[:1] == (3,) else row, value,
                              equal_nan=True), name


def test_bundled_flight_is_compiled_by_default(monkeypatch):
    """No silent fallback: with numba installed a bundled flight flies the compiled path."""
    monkeypatch.delenv(engine.ENV, raising=False)
    # the hover's pulse (at 10 s) lies beyond the short flight: all of it on the callback
    assert sim.fly(scenario.load("hover", SHORT), "pd").engine == "numba-callback"
    monkeypatch.setenv(engine.ENV, "numpy")
    assert sim.fly(scenario.load("hover", SHORT), "pd").engine == "numpy"
    assert sim.fly_flights([scenario.load("hover", SHORT)], "pd",
                           engine="numba").engine == "numba"  # the option beats the variable


@pytest.mark.parametrize("bad", ["", "jax", "NUMBA", 3, None.__class__])
def test_a_bad_engine_option_is_refused_naming_it(bad):
    with pytest.raises(ConfigError, match="engine: got"):
        sim.fly(scenario.load("hover", SHORT), "pd", engine=bad)


@pytest.mark.parametrize("bad", ["jax", "NUMBA", "3", "numpy "])
def test_a_bad_engine_variable_is_refused_in_one_line(monkeypatch, bad):
    from typer.testing import CliRunner

    from quadmfc.cli.app import app

    monkeypatch.setenv(engine.ENV, bad)
    with pytest.raises(ConfigError, match=engine.ENV):
        sim.fly(scenario.load("hover", SHORT), "pd")
    result = CliRunner().invoke(app, ["run", "hover", "--set", "duration_s=0.2", "--quiet",
                                      "--no-record"])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and engine.ENV in lines[0], result.stderr


def test_numba_missing_flies_numpy_and_says_so_once(monkeypatch):
    monkeypatch.setattr(engine, "available", lambda: False)
    monkeypatch.setattr(engine, "_said", set())
    s = scenario.load("hover", SHORT)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        logs = [sim.fly(s, "pd") for _ in range(2)]
    assert [log.engine for log in logs] == ["numpy", "numpy"]
    assert len([w for w in said if "numba is not importable" in str(w.message)]) == 1


def test_two_loops_stepped_in_turn_keep_their_own_flights():
    a_s, b_s = scenario.load("square", SHORT), scenario.load("gust", SHORT)
    a, b = Loop(a_s, "ipd", engine="numba"), Loop(b_s, "pd", engine="numba")
    while not (a.done.all() and b.done.all()):
        for loop in (a, b):
            if not loop.done.all():
                loop.step()
    same_flights(a.log(), sim.fly(a_s, "ipd", engine="numpy"))
    same_flights(b.log(), sim.fly(b_s, "pd", engine="numpy"))


def test_the_json_and_parquet_say_which_path_flew(tmp_path, monkeypatch):
    pq = pytest.importorskip("pyarrow.parquet")
    from typer.testing import CliRunner

    from quadmfc.cli.app import app

    monkeypatch.setenv(engine.ENV, "numpy")
    out = tmp_path / "r.json"
    result = CliRunner().invoke(app, ["run", "hover", "--set", "duration_s=0.5", "--json",
                                      str(out), "--quiet", "--no-record"])
    assert result.exit_code == 0, result.output
    assert json.loads(out.read_text())["engine"] == "numpy"
    from quadmfc.outputs import export

    logs = [sim.fly(scenario.load("hover", ["duration_s=0.2"]), "pd", n=2, engine=e)
            for e in engine.ENGINES]
    meta = pq.read_schema(export.export(logs, tmp_path / "x.parquet")).metadata
    assert json.loads(meta[b"quadmfc.engine"]) == ["numba", "numba", "numpy", "numpy"]


def test_two_batches_in_threads_keep_their_own_flights():
    """The kernels keep no process-wide state: two batches flown at once in threads (the
    kernels release the GIL, so they do interleave) give the flights each gives alone."""
    from concurrent.futures import ThreadPoolExecutor

    jobs = [(scenario.load("square", SHORT), "ipd", [1, 2]), (scenario.load("wind", SHORT),
                                                             "pd", [3, 4, 5])]
    with ThreadPoolExecutor(2) as pool:
        logs = list(pool.map(lambda j: sim.fly(j[0], j[1], n=len(j[2]), seeds=j[2],
                                               engine="numba"), jobs))
    for (s, controller, seeds), log in zip(jobs, logs, strict=True):
        same_flights(log, sim.fly(s, controller, n=len(seeds), seeds=seeds, engine="numpy"))
