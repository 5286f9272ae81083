"""The sweep under hostile input: each case is the right result or one line naming the input
(exit 2 bad input, 1 a failed write), never a traceback, and what was finished is kept."""

import contextlib
import errno
import math
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from sweep_helpers import QUIET, one_line, sweep

from quadmfc import scenario
from quadmfc.flight import memory, sim
from quadmfc.outputs import outfile
from quadmfc.studies import sweep as sweep_mod

THREE = [*QUIET, "--grid", "payload.mass_kg=[0.0, 0.1, 0.2]", "--chunk-flights", "1", "-q"]


@pytest.mark.parametrize("args, words", [
    (["--samples", "-1", "--random", "payload.mass_kg=uniform:0:1"], ["--samples", "-1"]),
    (["--samples", "0", "--random", "payload.mass_kg=uniform:0:1"], ["--samples", ">= 1"]),
    (["--samples", "3"], ["--samples", "no random axis"]),
    (["--rng-seed", "-1"], ["--rng-seed", "-1"]),
    (["--chunk-flights", "-1"], ["--chunk-flights", "-1"]),
    (["--chunk-flights", "0"], ["--chunk-flights", ">= 1"]),
    (["--record-worst", "-1"], ["--record-worst", "-1"]),
    (["--seeds", "0"], ["--seeds", ">= 1"]),
    *[(["--memory-gb", v], ["--memory-gb", f"got {float(v)!r}"])
      for v in ("nan", "inf", "-1", "0", "1e300")],
    (["--memory-gb", "0.1"], ["--memory-gb", "0.1", "before any flight"]),
    (["--grid", "payload.mass_kg=[0, 0.1]", "--grid", "payload.mass_kg=[0.2]"],
     ["--grid", "payload.mass_kg", "twice"]),
    (["--grid", "payload.mass_kg=[0, 0.1]", "--random", "payload.mass_kg=uniform:0:1"],
     ["--random", "payload.mass_kg", "twice"]),
    (["--seeds", "1000000000"], ["1000000000 flights", "1000000"]),
    (["--grid", "payload.mass_kg=0:1:1000000000"], ["payload.mass_kg", "COUNT 1000000000"]),
    (["--grid", "payload.mass_kg=0:1:1000", "--grid", "limits.nominal_mass_kg=0.5:1:1000"],
     ["1000000 points", "100000"]),
    (["--seed", "9223372036854775806", "--seeds", "3"], ["--seed", "9223372036854775808"]),
    (["--grid", "seed=[9223372036854775807]", "--seeds", "2"], ["--seed", "2^63"]),
    (["--grid", "seed=[-1]"], ["seed", "-1"]),
    (["--json", "a" * 300 + ".json"], ["--json", "305 bytes"]),
    (["--out", "o" * 245 + ".parquet"], ["--out", ".parts", "bytes"]),
    (["--backend", "ray", "--address", "127.0.0.1:1"], ["--address 127.0.0.1:1", "cannot reach"]),
    (["--backend", "ray", "--address", "nowhere"], ["--address", "nowhere", "HOST:PORT"]),
])
def test_bad_input_is_one_line_naming_it_and_nothing_is_written(tmp_path, args, words):
    code, out, lines = sweep(tmp_path, "hover", *QUIET, *args)
    assert code == 2
    one_line(lines, *words)
    assert list(tmp_path.iterdir()) == []  # no runs/, no .parts folder


@pytest.mark.parametrize("table, words", [
    ("grid = 5", ["sweep.grid", "expected a table"]),
    ("random = [1]", ["sweep.random", "expected a table"]),
    ("random = {'payload.mass_kg' = 3}", ["sweep.random.payload.mass_kg", "string"]),
    ("metrics = 5", ["sweep.metrics", "NAME.AXIS"]),
    ("metrics = [5]", ["sweep.metrics", "NAME.AXIS"]),
    ("lhs = 3", ["sweep.lhs", "true or false"]),
    ("combine = 1", ["sweep.combine", "product"]),
    ("samples = true", ["sweep.samples", "integer"]),
    ("seeds = 9223372036854775807", ["9223372036854775807 flights"]),
])
def test_a_bad_sweep_table_is_one_line_naming_the_file_and_key(tmp_path, table, words):
    text = scenario.resolve_path("hover").read_text()
    (tmp_path / "h.toml").write_text(f"{text}\n[sweep]\n{table}\n")
    code, _, lines = sweep(tmp_path, "h.toml", *QUIET)
    assert code == 2
    line = one_line(lines, *words)
    assert "Traceback" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.toml"]


def test_an_error_in_a_point_names_the_users_file(tmp_path):
    text = scenario.resolve_path("hover").read_text()
    (tmp_path / "h.toml").write_text(text)
    code, _, lines = sweep(tmp_path, "h.toml", *QUIET, "--grid", "rates.position_hz=[100, 7]")
    assert code == 2
    line = one_line(lines, "h.toml", "rates.position_hz")
    assert "quadmfc-sweep-" not in line  # no deleted temporary file


def test_vector_valued_axes_fly(tmp_path):
    code, _, _ = sweep(tmp_path, "hover", *QUIET, "--grid", "controller.pd.kp=[[1,1,2],[2,2,4]]",
                       "--grid", "wind.steady_mps=[[0, 0, 0], [2, 0, 0]]", "--json", "s.json",
                       "--out", "s.parquet", "-q")
    assert code == 0
    rows = pq.read_table(tmp_path / "s.parquet").to_pylist()
    assert [(r["controller.pd.kp"], r["wind.steady_mps"]) for r in rows] == [
        ([1, 1, 2], [0, 0, 0]), ([1, 1, 2], [2, 0, 0]), ([2, 2, 4], [0, 0, 0]),
        ([2, 2, 4], [2, 0, 0])]
    still, windy = rows[0::2], rows[1::2]  # the wind pushes; the stiffer kp holds better
    assert all(w["rmse_3d"] > 10 * s["rmse_3d"] for s, w in zip(still, windy, strict=True))
    assert windy[1]["rmse_3d"] < windy[0]["rmse_3d"]


def test_a_flight_whose_metrics_fail_keeps_its_row_and_the_sweep(tmp_path, monkeypatch):
    from quadmfc.outputs import metrics

    real = metrics.compute

    def compute(log, i=0):
        if log.flights[i].payload.mass_kg == 0.1:
            raise ValueError("zero-size array to reduction operation maximum")
        return real(log, i)

    monkeypatch.setattr(metrics, "compute", compute)
    code, _, lines = sweep(tmp_path, "hover", *THREE, "--out", "s.parquet")
    assert code == 0
    (line,) = lines
    assert line.startswith("quadmfc: warning: the metrics of 1 flight(s)") and "flight 1" in line
    rows = pq.read_table(tmp_path / "s.parquet").to_pylist()
    assert [r["status"] for r in rows] == ["ok"] * 3
    assert [r["rmse_3d"] is None for r in rows] == [False, True, False]
    assert "zero-size array" in rows[1]["metrics_error"]


def _failing(monkeypatch, matches):
    """outfile.replacing failing with a full disk for the paths ``matches(path)`` accepts."""
    real = outfile.replacing

    @contextlib.contextmanager
    def replacing(path):
        with real(path) as tmp:
            yield tmp
            if matches(Path(path)):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(outfile, "replacing", replacing)


def test_a_full_disk_while_writing_a_chunk_keeps_the_others_and_resumes(tmp_path, monkeypatch):
    code, _, _ = sweep(tmp_path, "hover", *THREE, "--out", "whole.parquet")
    assert code == 0
    _failing(monkeypatch, lambda p: p.name == "chunk-000001.parquet")
    code, _, lines = sweep(tmp_path, "hover", *THREE, "--out", "s.parquet")
    assert code == 1
    one_line(lines, "--out s.parquet", "No space left", "1 of 3 chunks", "s.parquet.parts")
    assert (tmp_path / "s.parquet.parts" / "chunk-000000.parquet").is_file()
    monkeypatch.undo()
    assert sweep(tmp_path, "hover", *THREE, "--out", "s.parquet")[0] == 0
    assert (tmp_path / "s.parquet").read_bytes() == (tmp_path / "whole.parquet").read_bytes()


def test_a_full_disk_at_the_join_keeps_the_parts_and_writes_the_other_outputs(tmp_path,
                                                                            monkeypatch):
    _failing(monkeypatch, lambda p: p.name == "s.parquet")
    code, _, lines = sweep(tmp_path, "hover", *THREE, "--out", "s.parquet", "--json", "s.json",
                           "--plot", "s.png")
    assert code == 1
    one_line(lines, "--out s.parquet", "No space left", "s.parquet.parts")
    assert (tmp_path / "s.json").is_file() and (tmp_path / "s.png").is_file()
    assert len(list((tmp_path / "s.parquet.parts").glob("chunk-*"))) == 3
    monkeypatch.undo()
    assert sweep(tmp_path, "hover", *THREE, "--out", "s.parquet")[0] == 0
    assert pq.read_table(tmp_path / "s.parquet").num_rows == 3


def test_a_failed_json_still_tries_the_plot(tmp_path, monkeypatch):
    _failing(monkeypatch, lambda p: p.name == "s.json")
    code, _, lines = sweep(tmp_path, "hover", *THREE, "--out", "s.parquet", "--json", "s.json",
                           "--plot", "s.png")
    assert code == 1
    one_line(lines, "--json s.json", "No space left")
    assert (tmp_path / "s.png").is_file() and (tmp_path / "s.parquet").is_file()
    assert not (tmp_path / "s.json").exists()


def test_record_worst_into_an_unwritable_runs_is_said_before_flying(tmp_path):
    (tmp_path / "runs").write_text("a file, not a folder")
    code, _, lines = sweep(tmp_path, "hover", *THREE, "--out", "s.parquet", "--record-worst", "1")
    assert code == 2
    one_line(lines, "--record-worst", "runs/hover-sweep-worst.rrd")
    assert not (tmp_path / "s.parquet").exists() and not (tmp_path / "s.parquet.parts").exists()


def test_a_failed_recording_of_the_worst_is_one_line_the_rest_kept(tmp_path, monkeypatch):
    from quadmfc.outputs import recording

    def write(*args, **kw):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(recording, "write", write)
    code, _, lines = sweep(tmp_path, "hover", *THREE, "--out", "s.parquet", "--json", "s.json",
                           "--record-worst", "1")
    assert code == 1
    one_line(lines, "--record-worst", "No space left")
    assert (tmp_path / "s.parquet").is_file() and (tmp_path / "s.json").is_file()


def test_stdout_on_a_full_device_is_one_line_and_the_files_are_written(tmp_path):
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "quadmfc", "sweep", "hover", *QUIET,
                               "--out", "s.parquet", "--json", "s.json"], cwd=tmp_path,
                              stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    assert proc.returncode == 1
    one_line(proc.stderr.strip().splitlines(), "stdout")
    assert (tmp_path / "s.parquet").is_file() and (tmp_path / "s.json").is_file()


def test_a_long_legal_name_is_written(tmp_path):
    name = "j" * 245 + ".json"
    code, _, lines = sweep(tmp_path, "hover", *QUIET, "--out", "s.parquet", "--json", name, "-q")
    assert (code, lines) == (0, [])
    assert (tmp_path / name).is_file()
    assert outfile.temporary_name(tmp_path / name).name.encode().__len__() <= 255


def _parts_of(tmp_path, monkeypatch, out, *args):
    """A sweep whose join failed: its parts are left in ``out``.parts."""
    _failing(monkeypatch, lambda p: p.name == out)
    assert sweep(tmp_path, "hover", *THREE, *args, "--out", out)[0] == 1
    monkeypatch.undo()
    return tmp_path / f"{out}.parts"


@pytest.mark.parametrize("tamper, words", [
    ("foreign", ["chunk-000001.parquet", "another sweep"]),
    ("duplicate", ["chunk-000001.parquet", "holds chunk 0 of this sweep, not chunk 1"]),
    ("folder", ["chunk-000001.parquet", "not a file"]),
    ("garbage", ["chunk-000001.parquet", "cannot be read"]),
])
def test_a_part_that_is_not_its_chunk_is_refused(tmp_path, monkeypatch, tamper, words):
    parts = _parts_of(tmp_path, monkeypatch, "s.parquet")
    chunk = parts / "chunk-000001.parquet"
    chunk.unlink()
    if tamper == "foreign":  # the same chunk of a sweep over other payloads
        other = _parts_of(tmp_path, monkeypatch, "o.parquet", "--set",
                          "limits.nominal_mass_kg=0.8")
        shutil.copy(other / "chunk-000001.parquet", chunk)
    elif tamper == "duplicate":
        shutil.copy(parts / "chunk-000000.parquet", chunk)
    elif tamper == "folder":
        chunk.mkdir()
    else:
        chunk.write_bytes(b"not parquet")
    code, _, lines = sweep(tmp_path, "hover", *THREE, "--out", "s.parquet")
    assert code == 2
    one_line(lines, *words)
    assert not (tmp_path / "s.parquet").exists()
    assert (parts / "chunk-000000.parquet").is_file()  # nothing finished is removed


def test_a_changed_controller_file_is_another_sweep(tmp_path, monkeypatch):
    (tmp_path / "mine.py").write_text("from quadmfc.controllers.pd import PD as Mine\n")
    args = ["--set", 'controller.mine.kind="mine.py:Mine"', "--ctrl", "mine"]
    parts = _parts_of(tmp_path, monkeypatch, "s.parquet", *args)
    (tmp_path / "mine.py").write_text("from quadmfc.controllers.pd import PD as Mine  # v2\n")
    code, _, lines = sweep(tmp_path, "hover", *THREE, *args, "--out", "s.parquet")
    assert code == 2
    one_line(lines, "s.parquet.parts", "6 of 6 chunks (6 flights)", "not this sweep's",
             "remove the folder to discard them")
    assert len(list(parts.glob("chunk-*"))) == 6


def test_a_second_sweep_on_the_same_out_is_refused_naming_the_first(tmp_path):
    folder = tmp_path / "s.parquet.parts"
    folder.mkdir()
    lock = sweep_mod.Lock(folder)  # another process flies it (flock: per open file)
    try:
        code, _, lines = sweep(tmp_path, "hover", *THREE, "--out", "s.parquet")
    finally:
        lock.release()
    assert code == 2
    one_line(lines, "s.parquet.parts", f"pid {os.getpid()}", "wait for it")
    assert sweep(tmp_path, "hover", *THREE, "--out", "s.parquet")[0] == 0


def test_the_chunks_depend_on_the_definition_and_budget_alone(monkeypatch):
    d = sweep_mod.Definition("hover", scenario.resolve_path("hover").read_text(), (), ("pd",),
                             (sweep_mod.parse_grid("payload.mass_kg=0:0.3:40"),), seeds=5)
    before = sweep_mod.plan_chunks(d, 1 << 30)
    monkeypatch.setattr(sweep_mod, "resident_bytes", lambda: 1 << 40)
    monkeypatch.setattr(memory, "available_memory", lambda: 1 << 20)
    assert sweep_mod.plan_chunks(d, 1 << 30) == before


def test_the_memory_of_a_batch_is_what_it_allocates():
    """batch_bytes against tracemalloc's peak over a batch's flight and metrics (NumPy's
    arrays; MuJoCo's data is outside: its measured share is left out)."""
    import tracemalloc

    from quadmfc.outputs import metrics

    for noise in ("0", "0.01"):
        s = scenario.load("hover", [*(a for a in QUIET if "=" in a), "duration_s=2",
                                    f"noise.position_std_m={noise}"])
        for n in (4, 12):
            # what a first flight of n imports and compiles (numba's kernels for its array
            # shapes, once a process) is not the batch's: the test run alone measured it
            sim.fly(s, "pd", n=n)
            tracemalloc.start()
            log = sim.fly(s, "pd", n=n, seeds=range(n))
            for i in range(n):
                metrics.compute(log, i)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            counted = memory.batch_bytes(s, "pd", n) - n * memory.MUJOCO_FLIGHT_BYTES
            assert 0.9 * peak <= counted <= 1.25 * peak, (noise, n, peak, counted)


def test_the_memory_guard_reads_the_process_limits(monkeypatch):
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    size = memory._process_sizes()[0]
    monkeypatch.setattr(resource, "getrlimit", lambda which: (
        (size + (64 << 20), hard) if which == resource.RLIMIT_AS else (soft, hard)))
    assert memory.available_memory() <= 64 << 20
    s = scenario.load("hover", ["duration_s=200"])
    with pytest.raises(scenario.ConfigError, match="this process can be given"):
        sim.fly(s, "pd", n=20)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS as on Linux")
def test_under_ulimit_v_a_sweep_too_big_is_one_line(tmp_path):
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (1 << 30, resource.getrlimit(
            resource.RLIMIT_AS)[1]))

    proc = subprocess.run([sys.executable, "-m", "quadmfc", "sweep", "hover", *QUIET,
                           "--set", "duration_s=200", "--seeds", "60", "--memory-gb", "4",
                           "--set", "noise.position_std_m=0.01"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120, preexec_fn=limit)
    assert proc.returncode == 2
    one_line(proc.stderr.strip().splitlines(), "--memory-gb", "this process can be given")
    assert list(tmp_path.iterdir()) == []


def test_without_proc_the_guard_falls_back_or_says_it_is_off(monkeypatch):
    import builtins

    real = builtins.open

    def no_proc(path, *a, **kw):
        if str(path).startswith("/proc"):
            raise FileNotFoundError(path)
        return real(path, *a, **kw)

    monkeypatch.setattr(builtins, "open", no_proc)
    free = memory.available_memory()  # sysconf's free pages on a Unix without /proc
    assert free is None or 0 < free < 1 << 50
    held = sweep_mod.resident_bytes()  # the peak resident size: an upper bound
    assert held is None or held > 50 << 20
    assert math.isfinite(memory.batch_bytes(scenario.load("hover"), "pd", 1))


def test_two_identical_sweeps_at_once_give_one_file_and_no_traceback(tmp_path):
    args = [sys.executable, "-m", "quadmfc", "sweep", "hover", *THREE, "--out", "s.parquet"]
    procs = [subprocess.Popen(args, cwd=tmp_path, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    for code, err in results:
        assert "Traceback" not in err
        assert code == 0 or (code == 2 and len(err.strip().splitlines()) == 1
                             and "s.parquet.parts" in err), err
    assert 0 in [code for code, _ in results]
    assert pq.read_table(tmp_path / "s.parquet").num_rows == 3
    assert not (tmp_path / "s.parquet.parts").exists()


@pytest.mark.slow
def test_a_killed_raylet_is_one_line_and_the_sweep_resumes(tmp_path):
    """kill -9 of the local raylet mid-sweep: one line on stderr (Ray's own report of it goes
    to stdout, from a thread of Ray's), exit 1, the chunks so far kept; the same command on
    the local backend then finishes it with the rows a local sweep gives."""
    pytest.importorskip("ray")
    psutil = pytest.importorskip("psutil")
    # enough work left after the first chunk that the sweep cannot finish before Ray notices
    # the dead node (with 12 chunks of 2 s, today's faster flights sometimes did: exit 0)
    args = ["sweep", "hover", *QUIET, "--set", "duration_s=4", "--grid",
            "payload.mass_kg=0:0.2:24", "--chunk-flights", "1", "-q"]
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    # Ray notices a dead node after its missed health checks: seconds, not half a minute
    env.update(RAY_health_check_period_ms="200", RAY_health_check_failure_threshold="2",
               RAY_health_check_initial_delay_ms="0")
    proc = subprocess.Popen([sys.executable, "-m", "quadmfc", *args, "--backend", "ray",
                             "--out", "s.parquet"], cwd=tmp_path, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    parts = tmp_path / "s.parquet.parts"
    deadline = time.monotonic() + 120
    while not list(parts.glob("chunk-*")) and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    raylets = [c for c in psutil.Process(proc.pid).children(recursive=True)
               if c.name() == "raylet"]
    assert raylets
    for r in raylets:
        r.kill()
    assert proc.wait(timeout=120) == 1
    one_line(proc.stderr.read().strip().splitlines(), "--backend ray", "s.parquet.parts",
             "run the same command again")
    kept = len(list(parts.glob("chunk-*")))
    assert 0 < kept < 24
    code, _, lines = sweep(tmp_path, "hover", *args[2:], "--out", "s.parquet")
    assert code == 0
    assert sweep(tmp_path, "hover", *args[2:], "--out", "local.parquet")[0] == 0
    assert (pq.read_table(tmp_path / "s.parquet").to_pylist()
            == pq.read_table(tmp_path / "local.parquet").to_pylist())


@pytest.mark.slow
def test_a_killed_ray_worker_is_retried_without_losing_or_duplicating_rows(tmp_path):
    pytest.importorskip("ray")
    psutil = pytest.importorskip("psutil")
    args = ["sweep", "hover", *QUIET, "--set", "duration_s=3", "--grid",
            "payload.mass_kg=0:0.2:8", "--chunk-flights", "1", "-q"]
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    proc = subprocess.Popen([sys.executable, "-m", "quadmfc", *args, "--backend", "ray",
                             "--out", "s.parquet"], cwd=tmp_path, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    killed = 0
    while not killed and proc.poll() is None:  # a worker while it flies a chunk
        assert time.monotonic() < deadline
        for c in psutil.Process(proc.pid).children(recursive=True):
            with contextlib.suppress(psutil.Error):
                if "fly_chunk" in " ".join(c.cmdline()) or "fly_chunk" in c.name():
                    c.kill()
                    killed += 1
        time.sleep(0.05)
    assert killed
    assert proc.wait(timeout=180) == 0, proc.stderr.read()
    assert sweep(tmp_path, "hover", *args[2:], "--out", "local.parquet")[0] == 0
    assert (pq.read_table(tmp_path / "s.parquet").to_pylist()
            == pq.read_table(tmp_path / "local.parquet").to_pylist())


def test_a_controller_error_is_exit_3_with_every_output_written(tmp_path, monkeypatch):
    import dataclasses

    from quadmfc.flight.flightlog import CONTROLLER_ERROR, Status

    real = sim.fly_flights

    def fly_flights(flights, controller, **kw):  # the flight of payload 0.1: its controller
        log = real(flights, controller, **kw)  # raised (as the monitor will say)
        status = tuple(Status(CONTROLLER_ERROR, 0.1, "pd raised ValueError") if
                       f.payload.mass_kg == 0.1 else st for f, st in
                       zip(flights, log.status, strict=True))
        return dataclasses.replace(log, status=status)

    monkeypatch.setattr(sim, "fly_flights", fly_flights)
    code, _, lines = sweep(tmp_path, "hover", *THREE, "--out", "s.parquet", "--json", "s.json")
    assert code == 3
    assert lines == ["quadmfc: 1 flight(s) ended by the controller's own fault "
                     "(controller_error; flight 1: pd raised ValueError)"]
    assert (tmp_path / "s.parquet").is_file() and (tmp_path / "s.json").is_file()
    rows = pq.read_table(tmp_path / "s.parquet").to_pylist()
    assert [r["status"] for r in rows] == ["ok", CONTROLLER_ERROR, "ok"]
