"""The command line as a user meets it: real processes, exit codes, one-line errors."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

QUICK = ["--set", "duration_s=1.5"]


def cli(*args, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "quadmfc", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout)


def one_line_error(proc, *words):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0]
    return lines[0]


def test_help_does_not_import_rerun_or_matplotlib():
    code = ("import sys\nfrom quadmfc.cli import app\ntry:\n    app(['--help'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in ('rerun', 'matplotlib', 'pyarrow', 'mujoco') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_version():
    proc = cli("--version")
    assert proc.returncode == 0 and proc.stdout.startswith("quadmfc ")


def test_scenarios_lists_the_bundled_ones():
    proc = cli("scenarios")
    assert proc.returncode == 0
    names = [line.split()[0] for line in proc.stdout.splitlines()]
    assert {"hover", "setpoint", "payload", "square"} <= set(names)


def test_show_prints_toml_that_run_accepts(tmp_path):
    proc = cli("show", "payload", "--set", "duration_s=1")
    assert proc.returncode == 0
    assert "mass_kg = 0.2" in proc.stdout and "[controller.ipd]" in proc.stdout
    path = tmp_path / "resolved.toml"
    path.write_text(proc.stdout)
    again = cli("show", str(path))
    assert again.returncode == 0
    assert again.stdout == proc.stdout
    ran = cli("run", str(path), "--no-record", "--quiet")
    assert ran.returncode == 0, ran.stderr


@pytest.mark.parametrize("args, words", [
    (["run", "hoover"], ["unknown scenario", "hover, motor-fault, payload, sensors, setpoint"]),
    (["run", "hover", "--set", "durration_s=3"], ["durration_s", "unknown key; allowed:",
                                                   "duration_s"]),
    (["run", "hover", "--set", "payload.mass_kg=-2"], ["payload.mass_kg", "got -2",
                                                       "expected a mass >= 0"]),
    (["run", "hover", "--set", "rates.attitude_hz=300"], ["rates.attitude_hz", "divisor"]),
    (["run", "hover", "--set", "nonsense"], ["--set", "expected KEY=VALUE"]),
    (["run", "hover", "--ctrl", "lqr"], ["unknown controller 'lqr'", "ipd, pd"]),
    (["compare", "hover", "--ctrl", "pd", "--ctrl", "mpc"], ["unknown controller 'mpc'"]),
    (["run", "hover", "--plot", "fig.jpg"], ["--plot fig.jpg", ".png or .svg"]),
    (["run", "hover", "--export", "log.xlsx"], ["--export", ".parquet or .csv"]),
    (["run", "hover", "--out", "/proc/none/x.rrd"], ["--out /proc/none/x.rrd",
                                                      "cannot write there"]),
    (["run", "hover", "--no-record", "--json", "/proc/none/r.json"], ["--json",
                                                                      "cannot write there"]),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, words):
    one_line_error(cli(*args, cwd=tmp_path), *words)


def test_toml_syntax_error_names_file_and_line(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text('description = "x"\nduration_s = = 3\n')
    one_line_error(cli("run", str(bad), "--no-record"), "broken.toml", "TOML syntax error",
                   "line 2")


def test_unwritable_output_is_said_before_flying(tmp_path):
    t0 = time.perf_counter()
    proc = cli("run", "square", "--set", "duration_s=600", "--plot", "/proc/none/f.png",
               cwd=tmp_path)
    one_line_error(proc, "--plot")
    assert time.perf_counter() - t0 < 30  # a 600 s flight would take far longer
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_compare_writes_everything_and_json_has_the_keys(tmp_path):
    proc = cli("compare", "payload", *QUICK, "--json", "r.json", "--export", "log.csv",
               "--plot", "fig.png", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "rerun runs/payload-compare.rrd" in proc.stdout
    assert (tmp_path / "runs" / "payload-compare.rrd").stat().st_size > 0
    assert (tmp_path / "log.csv").stat().st_size > 0
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    results = json.loads((tmp_path / "r.json").read_text())
    assert [r["controller"] for r in results] == ["pd", "ipd"]
    for r in results:
        assert {"scenario", "controller", "status", "seed", "resolved_scenario", "versions",
                "metrics"} <= set(r)
        assert r["scenario"] == "payload" and r["status"] == "ok"
        assert r["resolved_scenario"]["duration_s"] == 1.5
        for name in ("rmse", "max_abs_error", "overshoot_pct", "settling_time_s",
                     "steady_state_error", "iae", "control_effort"):
            assert set(r["metrics"][name]) == {"x", "y", "z", "3d"}
    assert [f.name for f in tmp_path.iterdir() if f.name.startswith(".")] == []


@pytest.mark.slow
def test_a_diverging_controller_is_a_result_not_an_error(tmp_path):
    proc = cli("run", "hover", "--ctrl", "ipd", "--set", "controller.ipd.lam=[10, 10, 0.5]",
               "--set", "duration_s=5", "--json", "r.json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["status"] == "diverged" and "diverged at t =" in r["status_message"]
    assert r["metrics"]["rmse"]["3d"] is None
    assert (tmp_path / "runs" / "hover-ipd.rrd").stat().st_size > 0


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_leaves_valid_files(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "quadmfc", "run", "square", "--set", "duration_s=3000",
         "--json", "r.json"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    time.sleep(4.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["status"] == "interrupted"
    assert (tmp_path / "runs" / "square-ipd.rrd").stat().st_size > 0
    leftovers = [f for f in os.listdir(tmp_path) if f.startswith(".")]
    assert leftovers == []
