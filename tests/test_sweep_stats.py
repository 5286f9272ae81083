"""The sweep's statistics per grid point: a seed axis flies its seeds, one summary entry per
controller and grid point over its replicates only, flagged flights apart from failures, no
interval from one replicate, and seeds on a scenario without a random stream said."""

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from sweep_helpers import NOISY, QUIET, sweep

from quadmfc import scenario
from quadmfc.cli.sweeprun import text
from quadmfc.flight import sim
from quadmfc.outputs import metrics
from quadmfc.studies import sweep as sweep_mod


def test_a_seed_axis_flies_the_seeds_it_names(tmp_path):
    code, _, _ = sweep(tmp_path, "hover", *NOISY, "--grid", "seed=[3, 5]", "--seeds", "2", "-q",
                       "--out", "s.parquet")
    assert code == 0
    rows = pq.read_table(tmp_path / "s.parquet").to_pylist()
    assert [(r["seed"], r["point"]) for r in rows] == [(3, 0), (4, 0), (5, 1), (6, 1)]
    s = scenario.load("hover", [a for a in NOISY if "=" in a])
    for r in rows:  # each row is the flight of its seed, flown alone
        alone = metrics.compute(sim.fly(s, "pd", seeds=[r["seed"]]))["rmse"]["3d"]
        assert r["rmse_3d"] == alone
    assert len({r["rmse_3d"] for r in rows}) == 4


def _table(d: sweep_mod.Definition, rows: list[dict]) -> pa.Table:
    return pa.Table.from_pylist(rows, schema=sweep_mod.table_schema(d, rows))


def _row(flight, point, mass, status, rmse, seed=0):
    return {"flight": flight, "controller": "pd", "point": point, "seed": seed,
            "payload.mass_kg": mass, "status": status, "rmse_3d": rmse}


def test_the_summary_is_per_grid_point_over_its_replicates_only():
    d = sweep_mod.Definition("hover", "", (), ("pd",),
                             (sweep_mod.parse_grid("payload.mass_kg=[0.0, 0.3]"),), seeds=4)
    rows = [_row(0, 0, 0.0, "ok", 1.0), _row(1, 0, 0.0, "ok", 2.0),
            _row(2, 0, 0.0, "oscillating", 6.0), _row(3, 0, 0.0, "crashed", None),
            _row(4, 1, 0.3, "ok", 100.0), _row(5, 1, 0.3, "ok", 100.0),
            _row(6, 1, 0.3, "ok", 101.0), _row(7, 1, 0.3, "ok", 103.0)]
    low, high = sweep_mod.summary(_table(d, rows), ["rmse.3d"])
    assert low["point"] == {"payload.mass_kg": 0.0} and high["point"] == {"payload.mass_kg": 0.3}
    assert (low["count"], low["failure_rate"], low["flagged_rate"]) == (4, 0.25, 0.25)
    assert (high["count"], high["failure_rate"], high["flagged_rate"]) == (4, 0.0, 0.0)
    st = low["rmse.3d"]  # the flagged flight counts in the metrics, the crashed one does not
    assert (st["n"], st["mean"], st["median"], st["worst"]) == (3, 3.0, 2.0, 6.0)
    # a bootstrap interval of the mean lies within the point's own values, never across points
    assert 1.0 <= st["ci_low"] <= 3.0 <= st["ci_high"] <= 6.0
    assert 100.0 <= high["rmse.3d"]["ci_low"] <= high["rmse.3d"]["ci_high"] <= 103.0
    assert low["replicates"] == "4 seeds"


def test_one_replicate_has_no_interval_and_says_so():
    st = sweep_mod.stats(np.array([0.5]))
    assert (st["mean"], st["ci_low"], st["ci_high"]) == (0.5, None, None)
    assert st["ci_note"] == "one replicate: no interval"
    d = sweep_mod.Definition("hover", "", (), ("pd",),
                             (sweep_mod.parse_grid("payload.mass_kg=[0.0]"),))
    out = text(sweep_mod.summary(_table(d, [_row(0, 0, 0.0, "ok", 0.5)]), ["rmse.3d"]),
               ["rmse.3d"])
    assert "0.5 [one replicate: no interval]" in out


def test_random_draws_are_replicates_of_their_grid_point(tmp_path):
    code, _, _ = sweep(tmp_path, "hover", *QUIET, "--grid", "limits.nominal_mass_kg=[0.7, 0.8]",
                       "--random", "payload.mass_kg=uniform:0:0.2", "--samples", "3",
                       "--seeds", "2", "--set", "noise.position_std_m=0.01", "-q",
                       "--json", "s.json", "--out", "s.parquet")
    assert code == 0
    summary = json.loads((tmp_path / "s.json").read_text())["summary"]
    assert [(s["point"], s["count"]) for s in summary] == [
        ({"limits.nominal_mass_kg": v, "payload.mass_kg": "random uniform:0:0.2"}, 6)
        for v in (0.7, 0.8)]
    assert summary[0]["replicates"] == "2 seeds x 3 random draws of payload.mass_kg"
    rows = pq.read_table(tmp_path / "s.parquet").to_pylist()
    assert [r["point"] for r in rows] == [0] * 6 + [1] * 6


@pytest.mark.parametrize("key, random", [
    ("noise.position_std_m=0.01", True), ("sensors.velocity.std_mps=0.01", True),
    ("sensors.position.dropout_prob=0.3", True),
    ("sensors.position.random_walk_m_per_sqrt_s=0.01", True),
    ("wind.turbulence.sigma_mps=[1, 1, 1]", True), ("sensors.position.bias_m=[0.01, 0, 0]", False),
    ("sensors.position.delay_s=0.02", False), ("wind.steady_mps=[2, 0, 0]", False),
])
def test_random_streams_are_what_changes_a_flight_with_its_seed(key, random):
    # a step, so that a dropped (held) sample differs from the one it replaces
    s = scenario.load("hover", [*(a for a in QUIET if "=" in a), key,
                                "reference.target_m=[0.3, 0, 1.2]"])
    assert bool(sweep_mod.random_streams(s)) is random
    log = sim.fly(s, "pd", n=2, seeds=[0, 1])  # the physics says whether the seed matters
    assert (not np.array_equal(log.pos[0], log.pos[1])) is random


def test_seeds_without_a_random_stream_are_one_warning_and_flown_as_asked(tmp_path):
    code, _, lines = sweep(tmp_path, "hover", *QUIET, "--seeds", "3", "-q", "--json", "s.json")
    assert code == 0
    (line,) = lines
    assert line.startswith("quadmfc: warning: hover has no random stream") and "3 seeds" in line
    (entry,) = json.loads((tmp_path / "s.json").read_text())["summary"]
    assert entry["count"] == 3 and "identical flights" in entry["replicates"]
    code, _, lines = sweep(tmp_path, "hover", *NOISY, "--seeds", "3", "-q", "--out", "n.parquet")
    assert (code, lines) == (0, [])
