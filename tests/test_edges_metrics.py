"""Metrics at the edges: a disturbance from t = 0, a flight that ended early, a failure to
compute, and the compare table's stars and rows."""

import dataclasses
import json
import subprocess
import sys
import types
import warnings

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.cli import fly, tables
from quadmfc.flight import sim
from quadmfc.flight.flightlog import Status
from quadmfc.outputs import metrics


@pytest.fixture(scope="module")
def template():
    """A 5 s hover at 1 m with a step to 2 m; the tests replace its z."""
    s = scenario.load("hover", ["duration_s=5", "disturbance=[]", "start.on_floor=false",
                                "start.position_m=[0, 0, 1]", "reference.target_m=[0, 0, 2]"])
    return sim.fly(s, "pd")


def with_z(log, z, status=None):
    pos = log.pos.copy()
    pos[0, :, 0:2] = 0.0
    pos[0, :, 2] = z
    out = log.with_data(pos=pos)
    return out if status is None else dataclasses.replace(out, status=(status,))


def test_a_disturbance_from_t0_leaves_no_step_response_and_the_rest_measured():
    s = scenario.load("hover", ["duration_s=2", "disturbance=[{start_s=0, force_n=[1, 0, 0]}]"])
    m = metrics.compute(sim.fly(s, "pd"))
    for name in ("overshoot_pct", "rise_time_s", "settling_time_s"):
        assert all(v is None for v in m[name].values())  # no sample precedes the force
    assert m["rmse"]["3d"] > 0 and m["disturbance_peak_m"]["3d"] > 0


@pytest.mark.parametrize(("z", "expected"), [
    # never arrived (stayed at 1 m, target 2 m): its worst over all it flew, the step itself
    (lambda t: np.ones_like(t), 1.0),
    # arrived at t = 1 s (z = 2), then drifted up 0.1 m/s until it crashed at t = 3 s
    (lambda t: np.where(t < 1, 1.0, 2.0 + 0.1 * (t - 1)), 0.1 * 1.99),
])
def test_a_flight_that_ended_early_keeps_its_worst_error_over_what_it_flew(template, z, expected):
    t = template.t
    zt = np.where(t < 3.0, z(t), np.nan)  # the log of a flight that ended at t = 3 s
    m = metrics.compute(with_z(template, zt, Status("crashed", 2.99, "crashed")))
    assert m["max_abs_error"]["z"] == pytest.approx(expected, rel=1e-9)
    assert m["max_abs_error"]["3d"] == pytest.approx(expected, rel=1e-9)
    assert all(v is None for name, row in m.items() if name != "max_abs_error"
               for v in row.values())


def test_metrics_that_cannot_be_computed_are_none_and_said(template, monkeypatch):
    def broken(log, flight):
        raise ValueError("zero-size array")

    monkeypatch.setattr(metrics, "_compute", broken)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        m = metrics.compute(template)
    assert all(v is None for row in m.values() for v in row.values())
    assert len(said) == 1 and issubclass(said[0].category, metrics.MetricsWarning)
    assert "zero-size array" in str(said[0].message)


BROKEN_METRICS = """
from quadmfc.outputs import metrics
def broken(log, flight):
    raise ValueError("zero-size array to reduction operation maximum")
metrics._compute = broken
from quadmfc.__main__ import main
main()
"""


def test_run_and_compare_write_everything_when_the_metrics_fail(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", BROKEN_METRICS, "compare", "hover", "--ctrl", "pd", "--ctrl",
         "ipd", "--set", "duration_s=0.5", "--no-record", "--json", "r.json"],
        capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()  # once per controller, each naming it
    assert len(lines) == 2 and all("zero-size array" in line for line in lines)
    for line, name in zip(lines, ("'pd'", "'ipd'"), strict=True):
        assert line.startswith("quadmfc: warning: the metrics of a flight of " + name)
    results = json.loads((tmp_path / "r.json").read_text())
    assert [r["metrics"]["rmse"]["3d"] for r in results] == [None, None]
    assert "wrote r.json" in proc.stdout


@pytest.mark.parametrize(("vals", "best"), [
    ([1.0, 1.1], 0), ([1.1, -1.0], 1), ([1.0, 1.0 + 1e-12], None), ([2.0, 2.0, 3.0], None),
    ([0.0, 1e-13], None), ([0.0, 1e-11], 0), ([5.0, 3.0, 4.0], 1),
])
def test_a_star_only_beyond_round_off(vals, best):
    assert tables.better(vals) == best


def _fake(name, status):
    return types.SimpleNamespace(controller=name, status=(status,))


def test_the_table_says_until_when_and_stars_no_failed_flight():
    ok = Status("ok", 5.0, "flew the whole scenario")
    crashed = Status("crashed", 1.25, "crashed at t = 1.25 s")
    row = {"x": None, "y": None, "z": 0.2, "3d": 0.2}
    ms = [{"rmse": {**row}, "max_abs_error": {**row, "z": 0.5, "3d": 0.5}},
          {"rmse": {a: None for a in row}, "max_abs_error": {**row, "z": 0.1, "3d": 0.1}}]
    text = fly.table([_fake("pd", ok), _fake("lee", crashed)], ms)
    assert "0.1 until t = 1.25 s" in text and "*" not in text.split("\n\n")[0]
    only = fly.table([_fake("pd", ok), _fake("lee", crashed)], ms, ["max_abs_error.3d"])
    body = only.split("\n\n")[0].splitlines()[2:]
    assert len(body) == 1 and body[0].split()[:3] == ["max_abs_error", "m", "3d"]


def test_compare_metric_names_a_bad_one_before_flying(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "quadmfc", "compare", "hover", "--metric",
                           "rmse.w"], capture_output=True, text=True, cwd=tmp_path, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--metric rmse.w" in lines[0]
    assert list(tmp_path.iterdir()) == []
