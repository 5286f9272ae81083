"""The command line as a user meets it: real processes, exit codes, one-line errors."""

import json
import os
import queue
import resource
import signal
import subprocess
import sys
import threading
from importlib.metadata import version

import pytest

QUICK = ["--set", "duration_s=1.5"]
ANNOUNCE = {**os.environ, "QUADMFC_ANNOUNCE": "1"}
LONG = ["--set", "duration_s=600"]  # minutes of flying: still in flight when signalled
# `python -c FAULTY_WRITES ARGS` is the command with outputs whose suffix is in FAIL_SUFFIXES
# failing at their end with FAIL (a full disk, or a Ctrl-C while writing)
FAULTY_WRITES = """
import contextlib, errno, os
from pathlib import Path
from quadmfc.outputs import outfile

real = outfile.replacing

@contextlib.contextmanager
def replacing(path):
    with real(path) as tmp:
        yield tmp
        if Path(path).suffix in os.environ["FAIL_SUFFIXES"].split():
            raise eval(os.environ["FAIL"])

outfile.replacing = replacing
from quadmfc.__main__ import main
main()
"""
ENOSPC = "OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))"
# a Ctrl-C while the command's modules are imported (the way the console script starts, or -m)
INTERRUPTED_IMPORTS = """
import sys
class Interrupt:
    def find_spec(self, name, path=None, target=None):
        if name == "typer":
            raise KeyboardInterrupt
sys.meta_path.insert(0, Interrupt())
"""
ENTRY_POINTS = {
    "console script": "from importlib.metadata import entry_points\n"
                      "sys.exit(entry_points(group='console_scripts')['quadmfc'].load()())",
    "python -m": "import runpy\nrunpy.run_module('quadmfc', run_name='__main__')",
}


def cli(*args, cwd=None, timeout=120, env=None, stdout=subprocess.PIPE):
    return subprocess.run([sys.executable, "-m", "quadmfc", *args], stdout=stdout,
                          stderr=subprocess.PIPE, text=True, cwd=cwd, timeout=timeout, env=env)


def faulty_cli(fail: str, suffixes: str, *args, cwd):
    env = {**os.environ, "FAIL": fail, "FAIL_SUFFIXES": suffixes}
    return subprocess.run([sys.executable, "-c", FAULTY_WRITES, *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120, env=env)


class Flying:
    """A run in flight: started with QUADMFC_ANNOUNCE=1, it has said that it flies once
    ``wait()`` returns. No clock is involved; the timeouts only stop a test that would hang."""

    def __init__(self, *args, cwd):
        self.proc = subprocess.Popen([sys.executable, "-m", "quadmfc", *args], cwd=cwd,
                                     env=ANNOUNCE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.lines: queue.Queue = queue.Queue()
        self.stderr: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.stderr.append(line)
            self.lines.put(line)
        self.lines.put(None)

    def wait(self) -> None:
        while (line := self.lines.get(timeout=120)) is not None:
            if line.startswith("quadmfc: flying "):
                return
        raise AssertionError("the run ended before flying: " + "".join(self.stderr))

    def signal_and_finish(self, sig: int) -> tuple[str, str]:
        self.proc.send_signal(sig)
        self.proc.wait(timeout=120)  # its stdout (a table) fits in the pipe meanwhile
        out = self.proc.stdout.read()
        while self.lines.get(timeout=120) is not None:
            pass
        return out, "".join(self.stderr)


def dot_files(folder):
    return [p.name for p in folder.rglob(".*")]


def one_line_error(proc, *words):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0]
    return lines[0]


@pytest.mark.parametrize("option", ["--help", "--version"])
def test_help_and_version_do_not_import_rerun_or_matplotlib(option):
    code = (f"import sys\nfrom quadmfc.cli import app\ntry:\n    app(['{option}'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in ('rerun', 'matplotlib', 'pyarrow', 'mujoco') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_version():
    proc = cli("--version")
    assert proc.returncode == 0 and proc.stdout.startswith("quadmfc ")
    for package in ("mujoco", "numpy", "rerun-sdk", "matplotlib", "pyarrow"):
        assert f"{package} {version(package)}" in proc.stdout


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
    (["run", "hover", "--ctrl", "lqr"], ["unknown controller 'lqr'", "indi, ipd, lee, pd, pid"]),
    (["compare", "hover", "--ctrl", "pd", "--ctrl", "mpc"], ["unknown controller 'mpc'"]),
    (["run", "hover", "--plot", "fig.jpg"], ["--plot fig.jpg", ".png or .svg"]),
    (["run", "hover", "--export", "log.xlsx"], ["--export", ".parquet or .csv"]),
    (["run", "hover", "--out", "/proc/none/x.rrd"], ["--out /proc/none/x.rrd",
                                                      "cannot write there"]),
    (["run", "hover", "--no-record", "--json", "/proc/none/r.json"], ["--json",
                                                                      "cannot write there"]),
    (["run", "hover", "--seed", "9223372036854775808"], ["(with --seed): seed:",
                                                         "expected an integer in [0, 2^63)"]),
    (["run", "hover", "--ctrl", "pd", "--ctrl", "ipd"], ["--ctrl given 2 times",
                                                         "quadmfc compare hover --ctrl pd"]),
    (["run", "hover", "--no-record", "--out", "x.rrd"], ["--out x.rrd", "--no-record"]),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, words):
    one_line_error(cli(*args, cwd=tmp_path), *words)


def test_toml_syntax_error_names_file_and_line(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text('description = "x"\nduration_s = = 3\n')
    one_line_error(cli("run", str(bad), "--no-record"), "broken.toml", "TOML syntax error",
                   "line 2")


def test_a_bad_name_in_a_file_is_exit_2_naming_file_and_key(tmp_path):
    """A NUL in the name used to crash after the flight; the other bad names (a path, empty, a
    newline...) are in test_scenario.py."""
    path = tmp_path / "named.toml"
    path.write_text('name = "a\\u0000b"\nduration_s = 0.05\n')
    one_line_error(cli("run", str(path), cwd=tmp_path), "named.toml: name: got", "expected a name")
    assert list(tmp_path.iterdir()) == [path]


def test_default_recording_is_named_after_the_file(tmp_path):
    (tmp_path / "my_square.toml").write_text(cli("show", "square").stdout)
    proc = cli("run", "my_square.toml", "--set", "duration_s=0.05", "-q", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert [p.name for p in (tmp_path / "runs").iterdir()] == ["my_square-ipd.rrd"]


def test_unwritable_output_is_said_before_flying(tmp_path):
    proc = cli("run", "square", *LONG, "--plot", "/proc/none/f.png", cwd=tmp_path, env=ANNOUNCE)
    one_line_error(proc, "--plot")  # the only line: no "quadmfc: flying"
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
    assert [r["controller"] for r in results] == ["pd", "ipd", "pid", "lee", "indi"]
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


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_or_sigterm_stops_cleanly_and_leaves_valid_files(tmp_path, sig):
    run = Flying("run", "square", *LONG, "--json", "r.json", cwd=tmp_path)
    run.wait()
    out, err = run.signal_and_finish(sig)
    assert run.proc.returncode == 130, err
    assert "Traceback" not in err
    assert "interrupted; the flight so far is in the files above" in err
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["status"] == "interrupted"
    assert (tmp_path / "runs" / "square-ipd.rrd").stat().st_size > 0
    assert dot_files(tmp_path) == []


def test_ctrl_c_while_writing_says_what_was_and_was_not_written(tmp_path):
    proc = faulty_cli("KeyboardInterrupt()", ".json", "run", "hover", "--set", "duration_s=0.5",
                      "--json", "r.json", "--export", "log.csv", cwd=tmp_path)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.splitlines() == ["quadmfc: interrupted while writing; written: "
                                        "runs/hover-ipd.rrd; not written: r.json, log.csv"]
    assert [p.name for p in tmp_path.rglob("*") if p.is_file()] == ["hover-ipd.rrd"]


@pytest.mark.parametrize("entry", ENTRY_POINTS)
def test_ctrl_c_while_starting_up_is_quiet(entry):
    proc = subprocess.run([sys.executable, "-c", INTERRUPTED_IMPORTS + ENTRY_POINTS[entry],
                           "--version"], capture_output=True, text=True, timeout=120)
    assert (proc.returncode, proc.stderr) == (130, "quadmfc: interrupted\n")


def test_a_full_disk_fails_one_output_and_the_others_are_written(tmp_path):
    # Parquet: a CSV export's sidecar (log.csv.json) would fail with the .json suffix too
    proc = faulty_cli(ENOSPC, ".json", "run", "hover", "--set", "duration_s=0.5", "--json",
                      "r.json", "--export", "log.parquet", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr == "quadmfc: error: --json r.json: cannot write: No space left on device\n"
    assert "rmse" in proc.stdout and "wrote log.parquet" in proc.stdout  # the table is printed
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["hover-ipd.rrd",
                                                                            "log.parquet"]


def test_a_file_size_limit_fails_the_big_outputs_and_the_run_goes_on(tmp_path):
    """Real failing writes (RLIMIT_FSIZE: the kernel refuses to grow a file past 20 kB) in the
    recording, the export and the figure, and only the JSON fits. The recording used to hang
    in rerun's own file sink."""
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past it fails with EFBIG

    proc = subprocess.run([sys.executable, "-m", "quadmfc", "run", "hover", "--set",
                           "duration_s=0.5", "--json", "r.json", "--export", "log.csv", "--plot",
                           "fig.svg"], capture_output=True, text=True, cwd=tmp_path, timeout=120,
                          preexec_fn=limit)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.splitlines()
    assert [line.split(": cannot write: ")[0] for line in lines] == [
        "quadmfc: error: --out runs/hover-ipd.rrd", "quadmfc: error: --export log.csv",
        "quadmfc: error: --plot fig.svg"]
    assert all("File too large" in line for line in lines)
    assert json.loads((tmp_path / "r.json").read_text())["status"] == "ok"
    assert "wrote r.json" in proc.stdout and "rerun runs/" not in proc.stdout
    assert [p.name for p in tmp_path.rglob("*") if p.is_file()] == ["r.json"]


@pytest.mark.parametrize("args", [["show", "square"], ["run", "hover", "--set", "duration_s=0.5",
                                                     "--no-record", "--json", "r.json"]])
def test_stdout_on_a_full_device_is_one_line_and_exit_1(tmp_path, args):
    with open("/dev/full", "w") as full:
        proc = cli(*args, cwd=tmp_path, stdout=full)
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr == "quadmfc: error: stdout: cannot write: No space left on device\n"
    if "--json" in args:
        assert json.loads((tmp_path / "r.json").read_text())["status"] == "ok"


def test_mujoco_warnings_go_to_stderr_or_with_quiet_nowhere_and_never_to_a_log_file(tmp_path):
    # a force of 1e30 N is refused (beyond 100x the weight): an absurd drag coefficient is not
    unstable = ["run", "hover", "--set", "duration_s=0.5", "--no-record", "--set",
                "aero.body_drag_linear_nspm=1e30"]
    loud = cli(*unstable, cwd=tmp_path)
    assert loud.returncode == 0 and "diverged" in loud.stdout
    assert "The simulation is unstable" in loud.stderr
    quiet = cli(*unstable, "-q", cwd=tmp_path)
    assert (quiet.returncode, quiet.stdout, quiet.stderr) == (0, "", "")
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT
