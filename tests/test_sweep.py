"""Sweeps: the rows they should have, theory on every row, equality with single runs, resume
after a kill, bad input, and the Ray backend."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import MASS_KG, G

from quadmfc import scenario
from quadmfc.studies import sweep

HOVER = ["--set", "start.on_floor=false", "--set", "start.position_m=[0, 0, 1]",
         "--set", "disturbance=[]"]


def cli(*args, cwd=None, **kw):
    return subprocess.run([sys.executable, "-m", "quadmfc", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600, **kw)


def definition(**kw) -> sweep.Definition:
    base = {"scenario": "hover", "scenario_text": "", "sets": (), "controllers": ("pd",),
            "axes": ()}
    return sweep.Definition(**{**base, **kw})


def test_grid_parsing_and_empty_ranges():
    assert sweep.parse_grid("payload.mass_kg=0:0.3:4").values == pytest.approx(
        (0.0, 0.1, 0.2, 0.3))
    assert sweep.parse_grid("rates.position_hz=50:200:4").values == (50, 100, 150, 200)
    assert sweep.parse_grid("controller.pd.kp=[[1, 1, 2], [2, 2, 4]]").values == (
        [1, 1, 2], [2, 2, 4])
    for bad in ("payload.mass_kg=0:1:0", "payload.mass_kg=0:1:1", "payload.mass_kg=0:1",
                "payload.mass_kg=[]", "payload.mass_kg"):
        with pytest.raises(scenario.ConfigError):
            sweep.parse_grid(bad)


@pytest.mark.parametrize("lhs", [False, True])
def test_random_draws_are_within_their_laws_and_lhs_stratifies(lhs):
    axes = (sweep.parse_random("payload.mass_kg=uniform:0.1:0.3"),
            sweep.parse_random("limits.nominal_mass_kg=loguniform:0.5:1.0"),
            sweep.parse_random("controller.pd.kd=choice:[1, 1, 1],[2, 2, 2]"))
    pts = sweep.points(definition(axes=axes, samples=200, lhs=lhs, rng_seed=3))
    mass = np.array([p["payload.mass_kg"] for p in pts])
    nominal = np.array([p["limits.nominal_mass_kg"] for p in pts])
    assert len(pts) == 200 and mass.min() >= 0.1 and mass.max() <= 0.3
    assert nominal.min() >= 0.5 and nominal.max() <= 1.0
    assert {tuple(p["controller.pd.kd"]) for p in pts} == {(1, 1, 1), (2, 2, 2)}
    strata = np.floor((mass - 0.1) / 0.2 * 200).astype(int)
    if lhs:  # one draw in each of the 200 strata
        assert sorted(strata) == list(range(200))
    assert sweep.points(definition(axes=axes, samples=200, lhs=lhs, rng_seed=3)) == pts
    normal = sweep.points(definition(axes=(sweep.parse_random("payload.mass_kg=normal:1:0.1"),),
                                     samples=4000, lhs=True))
    v = np.array([p["payload.mass_kg"] for p in normal])
    assert v.mean() == pytest.approx(1.0, abs=0.005) and v.std() == pytest.approx(0.1, rel=0.02)


def test_product_and_zip():
    a, b = sweep.parse_grid("payload.mass_kg=[0.0, 0.1]"), sweep.parse_grid("seed=[5, 6]")
    assert len(sweep.points(definition(axes=(a, b)))) == 4
    assert sweep.points(definition(axes=(a, b), combine="zip")) == [
        {"payload.mass_kg": 0.0, "seed": 5}, {"payload.mass_kg": 0.1, "seed": 6}]
    with pytest.raises(scenario.ConfigError, match="same length"):
        sweep.points(definition(axes=(a, sweep.parse_grid("seed=[1, 2, 3]")), combine="zip"))


@pytest.fixture(scope="module")
def payload_sweep(tmp_path_factory):
    """PD and PID over five payloads and two seeds, from hover: 20 flights, 2 batches."""
    folder = tmp_path_factory.mktemp("sweep")
    proc = cli("sweep", "hover", *HOVER, "--set", "duration_s=12", "--grid",
               "payload.mass_kg=0:0.2:5", "--seeds", "2", "--ctrl", "pd", "--ctrl", "pid",
               "--metric", "steady_state_error.z", "--json", "s.json", "--plot", "s.png",
               cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return folder, pq.read_table(folder / "runs" / "hover-sweep.parquet")


def test_the_rows_are_the_plan(payload_sweep):
    folder, table = payload_sweep
    rows = table.to_pylist()
    assert [r["flight"] for r in rows] == list(range(20))
    assert [(r["controller"], r["payload.mass_kg"], r["seed"]) for r in rows[:4]] == [
        ("pd", 0.0, 0), ("pd", 0.0, 1), ("pd", 0.05, 0), ("pd", 0.05, 1)]
    assert {r["controller"] for r in rows[10:]} == {"pid"}
    assert all(r["status"] == "ok" for r in rows)
    assert table.schema.field("rmse_3d").metadata[b"unit"] == b"m"
    definition = json.loads(table.schema.metadata[b"quadmfc.sweep"])
    assert definition["controllers"] == ["pd", "pid"]
    summary = json.loads((folder / "s.json").read_text())["summary"]
    # one entry per controller and grid point; its count the point's seeds
    assert [(s["controller"], s["point"], s["count"], s["failure_rate"], s["flagged_rate"])
            for s in summary] == [(c, {"payload.mass_kg": m}, 2, 0.0, 0.0)
                                  for c in ("pd", "pid") for m in (0.0, 0.05, 0.1, 0.15, 0.2)]
    # hover without noise: the seeds are said to fly identical flights
    assert {s["replicates"] for s in summary} == {
        "2 seeds (the scenario has no random stream: its seeds fly identical flights)"}
    assert (folder / "s.png").read_bytes()[:4] == b"\x89PNG"
    assert not (folder / "runs" / "hover-sweep.parquet.parts").exists()


def test_every_row_sags_as_the_closed_form(payload_sweep):
    """PD: (m_true / m_nominal - 1) g / k_p for each payload; PID: none."""
    _, table = payload_sweep
    for r in table.to_pylist():
        sag = -r["steady_state_error_z"]
        if r["controller"] == "pd":
            theory = ((MASS_KG + r["payload.mass_kg"]) / MASS_KG - 1) * G / 3.0
            assert sag == pytest.approx(theory, abs=2e-4), r
        else:
            assert abs(sag) < 1e-3, r


def test_a_row_is_the_flight_flown_alone(payload_sweep, tmp_path):
    _, table = payload_sweep
    row = next(r for r in table.to_pylist() if r["controller"] == "pid"
               and r["payload.mass_kg"] == 0.15 and r["seed"] == 1)
    proc = cli("run", "hover", *HOVER, "--set", "duration_s=12", "--set",
               "payload.mass_kg=0.15", "--seed", "1", "--ctrl", "pid", "--no-record",
               "--json", "r.json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    alone = json.loads((tmp_path / "r.json").read_text())["metrics"]
    for name, per_axis in alone.items():
        for axis, v in per_axis.items():
            assert row[f"{name}_{axis}"] == v, (name, axis)


def test_a_structural_key_splits_the_sweep_into_groups(tmp_path):
    proc = cli("sweep", "hover", *HOVER, "--set", "duration_s=1", "--grid",
               "rates.position_hz=[50, 100]", "--grid", "payload.mass_kg=[0.0, 0.1]",
               "--ctrl", "pd", "-q", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = pq.read_table(tmp_path / "runs" / "hover-sweep.parquet").to_pylist()
    assert [(r["rates.position_hz"], r["group"]) for r in rows] == [
        (50, 0), (50, 0), (100, 1), (100, 1)]


def test_chunks_follow_the_memory_budget():
    d = definition(axes=(sweep.parse_grid("payload.mass_kg=0:0.3:7"),), seeds=3,
                   scenario_text=scenario.resolve_path("hover").read_text())
    loader = sweep.Loader(d)
    fixed, each = sweep.batch_bytes(loader(()), "pd")
    assert [len(c.flights) for c in sweep.chunks(d, fixed + 8 * each)] == [8, 8, 5]
    assert [len(c.flights) for c in sweep.chunks(d, fixed + 8 * each - 1)] == [7, 7, 7]
    assert [len(c.flights) for c in sweep.chunks(d, 1 << 40)] == [21]


def test_resume_after_a_kill_gives_the_same_file(tmp_path):
    args = ["sweep", "hover", *HOVER, "--set", "duration_s=3", "--grid",
            "payload.mass_kg=0:0.1:6", "--ctrl", "pd", "--chunk-flights", "1", "-q"]
    whole = cli(*args, "--out", "whole.parquet", cwd=tmp_path)
    assert whole.returncode == 0, whole.stderr
    proc = subprocess.Popen([sys.executable, "-m", "quadmfc", *args, "--out", "cut.parquet"],
                            cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    parts = tmp_path / "cut.parquet.parts"
    deadline = time.monotonic() + 300
    while len(list(parts.glob("chunk-*.parquet"))) < 2 and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "cut.parquet").exists()
    resumed = cli(*args[:-1], "--out", "cut.parquet", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming: " in resumed.stderr
    assert (pq.read_table(tmp_path / "cut.parquet").to_pylist()
            == pq.read_table(tmp_path / "whole.parquet").to_pylist())
    assert (tmp_path / "cut.parquet").read_bytes() == (tmp_path / "whole.parquet").read_bytes()


@pytest.mark.parametrize("args, words", [
    (["--grid", "payload.mass_gk=0:1:3"], ["payload.mass_gk", "unknown key"]),
    (["--grid", "payload.mass_kg=0:1:0"], ["payload.mass_kg", "empty range"]),
    (["--grid", "payload.mass_kg=-1:1:3"], ["payload.mass_kg", "expected a mass >= 0"]),
    (["--random", "payload.mass_kg=uniform:0.3:0.1"], ["payload.mass_kg", "empty range"]),
    (["--random", "payload.mass_kg=gauss:0:1"], ["payload.mass_kg", "uniform:..."]),
    (["--metric", "rmse.w"], ["--metric", "rmse.w", "NAME.AXIS"]),
    (["--ctrl", "lqr"], ["--ctrl", "lqr", "unknown controller"]),
    (["--out", "x.csv"], ["--out x.csv", ".parquet"]),
])
def test_bad_sweep_input_is_one_line(tmp_path, args, words):
    proc = cli("sweep", "hover", "--set", "duration_s=1", *args, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in line
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_the_ray_backend_gives_the_local_rows(tmp_path):
    pytest.importorskip("ray")
    args = ["sweep", "hover", *HOVER, "--set", "duration_s=2", "--grid",
            "payload.mass_kg=0:0.1:4", "--seeds", "2", "--ctrl", "pd", "--ctrl", "ipd",
            "--chunk-flights", "3", "-q"]
    local = cli(*args, "--out", "local.parquet", cwd=tmp_path)
    assert local.returncode == 0, local.stderr
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    ray = cli(*args, "--backend", "ray", "--out", "ray.parquet", cwd=tmp_path,
              env=env)
    assert ray.returncode == 0, ray.stderr
    assert (pq.read_table(tmp_path / "ray.parquet").to_pylist()
            == pq.read_table(tmp_path / "local.parquet").to_pylist())


def test_record_worst_flies_the_worst_again(tmp_path):
    """--record-worst 1: per controller the flight with the largest RMSE, flown again into one
    recording, named by its row."""
    from rerun.chunk import RrdReader

    proc = cli("sweep", "hover", *HOVER, "--set", "duration_s=1", "--grid",
               "payload.mass_kg=[0.0, 0.2]", "--ctrl", "pd", "--record-worst", "1", "-q",
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = pq.read_table(tmp_path / "runs" / "hover-sweep.parquet").to_pylist()
    worst = max(rows, key=lambda r: r["rmse_3d"])["flight"]
    entities = {c.entity_path.lstrip("/") for c in
                RrdReader(tmp_path / "runs" / "hover-sweep-worst.rrd").stream()}
    assert f"world/pd_flight{worst}/quad" in entities
    assert not any(e.startswith(f"world/pd_flight{1 - worst}/") for e in entities)
