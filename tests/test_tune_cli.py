"""quadmfc tune under hostile input, Ctrl-C and kill -9; its fragment used as it is (--with);
no command writes over one of its own inputs."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

# a 0.2 m step in z from a hover, 1 s: a tuning of two values in a few seconds
STEP = ["--set", "start.on_floor=false", "--set", "start.position_m=[0, 0, 1]", "--set",
        "disturbance=[]", "--set", "reference.target_m=[0, 0, 1.2]", "--set", "duration_s=1"]
TWO = ["--ctrl", "pd", "--param", "kp.z", "--param", "kd.z", "--popsize", "4"]


def cli(*args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", "quadmfc", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout)


def inproc(monkeypatch, folder: Path, *args: str):
    """The command run in this process from ``folder`` (no interpreter to start: bad input
    is refused before any flying, so this is what a user sees, in milliseconds)."""
    from typer.testing import CliRunner

    from quadmfc.cli import app

    monkeypatch.chdir(folder)
    result = CliRunner().invoke(app, list(args))
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        result.exception)
    return subprocess.CompletedProcess(args, result.exit_code, result.stdout, result.stderr)


def one_line_error(proc, *words):
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in line, line
    return line


@pytest.mark.parametrize("args, words", [
    (["--seeds", "0"], ["--seeds", "0", ">= 1"]),
    (["--seeds", "-1"], ["--seeds", "-1", ">= 1"]),
    (["--popsize", "1"], ["--popsize", "1", ">= 3"]),
    (["--rng-seed", "-1"], ["--rng-seed", "-1", "2^32"]),
    (["--rng-seed", str(2**32)], ["--rng-seed", str(2**32), "2^32"]),
    (["--cma-seeds", "2"], ["--cma-seeds", "2", ">= 3"]),
    (["--effort-weight", "nan"], ["--effort-weight", "nan", "finite"]),
    (["--effort-weight", "inf"], ["--effort-weight", "inf", "finite"]),
    (["--effort-weight", "-1"], ["--effort-weight", "-1"]),
    (["--penalty", "0"], ["--penalty", "> 0"]),
    (["--flag-penalty", "nan"], ["--flag-penalty", "nan"]),
    (["--weight", "hover=-1"], ["--weight hover=-1", ">= 0"]),
    (["--weight", "hover=inf"], ["--weight hover=inf", "finite"]),
    (["--weight", "hover=0"], ["--weight", "every weight is 0"]),
    (["--weight", "square=1"], ["--weight square=1", "one of hover"]),
    (["--span", "1"], ["--span", "> 1"]),
    (["--span", "nan"], ["--span", "nan"]),
    (["--span", "1e300"], ["--span", "1e+300", "at most 1e+06"]),
    (["--tie", "xw"], ["--tie", "xw"]),
    (["--budget-per-param", "0"], ["--budget-per-param", "expected at least 2"]),
    (["--with", "missing.toml"], ["--with missing.toml", "cannot read"]),
    (["--with", "."], ["--with .", "is a folder"]),
    (["--out", "frag.txt"], ["--out frag.txt", ".toml"]),
    (["other.toml"], ["--ctrl", "pd", "is pd in hover but ipd in other"]),
    (["soft.toml", "--ctrl", "pd_soft"], ["--ctrl", "pd_soft", "unknown controller in "
                                          "scenario hover"]),
    (["hover"], ["hover", "given twice"]),
])
def test_bad_tune_input_is_one_line_and_nothing_flown(monkeypatch, tmp_path, args, words):
    (tmp_path / "other.toml").write_text('[controller.pd]\nkind = "ipd"\n')
    (tmp_path / "soft.toml").write_text('[controller.pd_soft]\nkind = "pd"\n')
    # the last --ctrl (or --out) is the one taken
    proc = inproc(monkeypatch, tmp_path, "tune", "hover", *STEP, "--ctrl", "pd", "--out",
                  "t.toml", *args)
    one_line_error(proc, *words)
    assert proc.stdout == "" and not (tmp_path / "runs").exists()
    assert not list(tmp_path.glob("t.toml*"))


def test_a_one_value_tuning_is_a_grid_refine_from_three_seeds(tmp_path):
    proc = cli("tune", "hover", *STEP, "--ctrl", "pd", "--param", "kp.z",
               "--budget-per-param", "8", "--out", "z.toml", "--json", "z.json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "1-D grid refine" in proc.stdout and "25 flights in all" in proc.stdout
    d = json.loads((tmp_path / "z.json").read_text())
    assert d["method"] == "grid-refine" and d["cma_seeds"] == [1, 2, 3]
    assert d["flights"] == 25 == sum(d["statuses"].values())
    assert d["spread"]["min"] == d["cost"] <= d["spread"]["median"] <= d["spread"]["max"]


def test_every_flight_failing_is_said_plainly(tmp_path):
    """Exit 0 (the tuning ran), a warning line on stderr, and the fragment's comment."""
    # every candidate climbs 5 cm within the second toward a reference 49 m up: diverged
    proc = cli("tune", "hover", *STEP, *TWO, "--set", "reference.target_m=[0, 0, 50]",
               "--set", "limits.max_distance_m=1.05",
               "--budget-per-param", "2", "--out", "t.toml", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "quadmfc: warning: every flight of the tuning failed" in proc.stderr
    assert "# WARNING: every flight of the tuning failed" in (tmp_path / "t.toml").read_text()


def _write_scenario(folder: Path, name: str) -> Path:
    from quadmfc import scenario

    path = folder / name
    path.write_bytes(scenario.resolve_path("hover").read_bytes())
    return path


@pytest.mark.parametrize("args, victim", [
    (["tune", "my.toml", *TWO, "--budget-per-param", "2", "--out", "my.toml"], "my.toml"),
    (["tune", "hover", *TWO, "--with", "frag.toml", "--out", "frag.toml"], "frag.toml"),
    (["tune", "my.toml", *TWO, "--out", "link.toml"], "my.toml"),
    (["tune", "hover", *TWO, "--out", "my.toml", "--json", "my.toml.state.json"],
     "my.toml.state.json"),
    (["run", "./scen.json", "--no-record", "--json", "scen.json"], "scen.json"),
    (["compare", "./scen.json", "--no-record", "--json", "scen.json"], "scen.json"),
    (["sweep", "./scen.parquet", "--out", "scen.parquet"], "scen.parquet"),
    (["sweep", "./scen.json", "--json", "scen.json"], "scen.json"),
])
def test_no_command_writes_over_its_own_input(monkeypatch, tmp_path, args, victim):
    for name in ("my.toml", "scen.json", "scen.parquet"):
        _write_scenario(tmp_path, name)
    (tmp_path / "frag.toml").write_text('[controller.pd_soft]\nkind = "pd"\n')
    (tmp_path / "link.toml").symlink_to(tmp_path / "my.toml")
    (tmp_path / "my.toml.state.json").write_text("{}")
    before = (tmp_path / victim).read_bytes()
    proc = inproc(monkeypatch, tmp_path, *args)
    if victim == "my.toml.state.json":  # two outputs of one command in one file
        one_line_error(proc, "--json my.toml.state.json", "the state file of --out my.toml")
    else:
        one_line_error(proc, "input of this command", "choose another path")
    assert (tmp_path / victim).read_bytes() == before


def _tune(folder: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "quadmfc", "tune", "hover", *STEP, *TWO, "--budget-per-param",
         "24", "--out", "t.toml", "--json", "t.json", *extra], cwd=folder,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_generations(folder: Path, proc: subprocess.Popen, n: int) -> None:
    state = folder / "t.toml.state.json"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if len(json.loads(state.read_text())["generations"]) >= n:
                return
        except (OSError, ValueError):
            pass
        time.sleep(0.02)
    raise AssertionError(f"the tuning did not reach generation {n}: {proc.communicate()[1]}")


@pytest.mark.slow
def test_kill_9_and_rerun_gives_the_same_fragment_and_json(tmp_path):
    """Killed with SIGKILL after some generations, the same command again resumes from the
    state file and writes byte for byte what an uninterrupted tuning writes (no timings are
    written). Ctrl-C says in one line what is kept. The fragment then flies as it is."""
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    whole.mkdir(), cut.mkdir()
    assert _tune(whole).wait(timeout=300) == 0
    proc = _tune(cut)
    _wait_for_generations(cut, proc, 3)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert not (cut / "t.toml").exists() and (cut / "t.toml.state.json").exists()
    proc = _tune(cut)
    _wait_for_generations(cut, proc, 5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    said, line = err.strip().splitlines()  # what it resumed from, and what it keeps
    assert said.startswith("resuming: 3 of 12 generations")
    assert "interrupted;" in line and "t.toml.state.json" in line and "same command" in line
    proc = _tune(cut)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "resuming:" in err
    for name in ("t.toml", "t.json"):
        assert (cut / name).read_bytes() == (whole / name).read_bytes()
    assert not (cut / "t.toml.state.json").exists()  # removed once the outputs are written

    proc = cli("compare", "hover", "--set", "duration_s=1", "--with", "t.toml", "--ctrl", "pd",
               "--ctrl", "pd_tuned", "--no-record", "--json", "c.json", cwd=cut)
    assert proc.returncode == 0, proc.stderr
    flown = json.loads((cut / "c.json").read_text())
    tuned = json.loads((cut / "t.json").read_text())["per_seed"]
    best = min(tuned, key=lambda s: s["cost"])
    assert flown[1]["resolved_scenario"]["controller"]["pd_tuned"]["kp"] == best["params"]["kp"]


def test_a_state_of_another_tuning_is_refused(monkeypatch, tmp_path):
    (tmp_path / "t.toml.state.json").write_text(json.dumps({"stamp": {}, "generations": []}))
    proc = inproc(monkeypatch, tmp_path, "tune", "hover", *STEP, *TWO, "--out", "t.toml")
    one_line_error(proc, "t.toml.state.json", "another tuning")


def test_sweep_takes_the_fragment_too(tmp_path):
    (tmp_path / "frag.toml").write_text('[controller.pd_soft]\nkind = "pd"\nkp = [1, 1, 2]\n')
    proc = cli("sweep", "hover", "--set", "duration_s=0.5", "--with", "frag.toml", "--ctrl",
               "pd_soft", "--grid", "payload.mass_kg=0:0.1:2", "--out", "s.parquet", "--json",
               "s.json", "-q", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    d = json.loads((tmp_path / "s.json").read_text())["definition"]
    assert "controller.pd_soft.kp=[1, 1, 2]" in d["sets"]


def test_flights_ended_by_the_controller_are_exit_3_outputs_written(monkeypatch, tmp_path):
    from quadmfc.flight.flightlog import CONTROLLER_ERROR, Status
    from quadmfc.studies import tune

    real = tune.sim.fly_flights

    def first_raises(flights, controller):  # the first flight of each batch: the controller's
        log = real(flights, controller)
        return dataclasses.replace(log, status=(Status(CONTROLLER_ERROR, 0.0, "raised"),
                                                *log.status[1:]))

    monkeypatch.setattr(tune.sim, "fly_flights", first_raises)
    proc = inproc(monkeypatch, tmp_path, "tune", "hover", *STEP, *TWO, "--budget-per-param",
                  "2", "--out", "t.toml", "--json", "t.json")
    assert proc.returncode == 3, proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith(
        "quadmfc: 2 flights ended in controller_error")  # the start's, a generation's
    assert json.loads((tmp_path / "t.json").read_text())["statuses"]["controller_error"] == 2
    assert (tmp_path / "t.toml").exists()


def test_a_full_disk_is_one_line_per_output_the_others_written(monkeypatch, tmp_path):
    """The .json outputs (--json and the state file) on a full disk: each said in one line,
    exit 1; the fragment is written, and the tuning ran to its end all the same."""
    import contextlib
    import errno

    from quadmfc.outputs import outfile

    real = outfile.replacing

    @contextlib.contextmanager
    def full(path):
        with real(path) as tmp:
            yield tmp
            if Path(path).suffix == ".json":
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(outfile, "replacing", full)
    proc = inproc(monkeypatch, tmp_path, "tune", "hover", *STEP, *TWO, "--budget-per-param",
                  "2", "--out", "t.toml", "--json", "t.json", "-q")
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines == [f"quadmfc: error: --json t.json: cannot write: {os.strerror(errno.ENOSPC)}",
                     f"quadmfc: error: t.toml.state.json: cannot write: "
                     f"{os.strerror(errno.ENOSPC)} (the finished generations could not be kept "
                     "for a resume)"]
    assert (tmp_path / "t.toml").exists() and not (tmp_path / "t.json").exists()
