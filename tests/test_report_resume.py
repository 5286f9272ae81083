"""quadmfc report under hostile input: bad folders refused before flying, a full disk, Ctrl-C,
SIGTERM and kill -9 keep the finished sections, and the same command resumes from them.

The report's sections are replaced by two cheap ones (a short real flight each, drawn and
measured), in-process through the CLI, or in a subprocess for the signals; the stale sweep
parts are tested on the report's own sweep section, cut to two short points."""

import dataclasses
import errno
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from quadmfc import cli, scenario
from quadmfc.flight import sim
from quadmfc.outputs import metrics, outfile, plots
from quadmfc.schema import ConfigError
from quadmfc.studies import report

FLOWN: list[str] = []  # the keys of the sections flown, in order
STOP = {"at": "", "how": ""}  # section key -> what happens when it starts (see _stop)


def _stop(key: str) -> None:
    if STOP["at"] != key:
        return
    if STOP["how"] == "ctrl-c":
        raise KeyboardInterrupt
    os.kill(os.getpid(), {"sigterm": signal.SIGTERM, "kill": signal.SIGKILL}[STOP["how"]])


def _flight(key: str, controller: str) -> report.Section:
    def make(page: report.Page, results: dict) -> dict:
        _stop(key)
        FLOWN.append(key)
        s = scenario.load("setpoint", ["duration_s=0.4"])
        log = sim.fly(s, controller)
        rmse = metrics.compute(log)["rmse"]["3d"]
        page.text(f"{key}: {controller} RMSE {rmse!r} m, `exactly`; before: {results}")
        page.figure(Path(f"{key}.png"), f"{key} flown", lambda path: _draw(log, path))
        return {"rmse": rmse}

    return report.Section(key, make, (f"{key}.png",), f"Section {key}")


def _draw(log, path: Path) -> None:
    """A small figure of the flight's height, saved as the report saves its figures."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 1.5))
    FigureCanvasAgg(fig)
    fig.add_subplot().plot(log.t, log.pos[0, :, 2])
    plots.save(fig, path, dpi=40)


def cheap_sections(plan, quick, progress) -> list[report.Section]:
    return [_flight("one", "pd"), _flight("two", "ipd")]


# the CLI in a subprocess with the cheap sections, stopped as STOP says at a section's start
SCRIPT = """
import importlib.util, sys
spec = importlib.util.spec_from_file_location("cheap", sys.argv.pop(1))
cheap = importlib.util.module_from_spec(spec)
spec.loader.exec_module(cheap)
cheap.STOP.update(at=sys.argv.pop(1), how=sys.argv.pop(1))
cheap.report.sections = cheap.cheap_sections
from quadmfc.__main__ import main
main()
"""


@pytest.fixture
def cheap(monkeypatch):
    monkeypatch.setattr(report, "sections", cheap_sections)
    FLOWN.clear()
    monkeypatch.setitem(STOP, "at", "")
    return FLOWN


def invoke(*args):
    return CliRunner().invoke(cli.app, ["report", *map(str, args)])


def one_line(result, code: int, *words: str) -> str:
    assert result.exit_code == code, (result.stdout, result.stderr, result.exception)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def body(folder: Path) -> str:
    """report.md without its last line (the seconds it took)."""
    return (folder / "report.md").read_text().rsplit("This report took", 1)[0]


def test_ctrl_c_keeps_the_finished_section_and_the_rerun_equals_an_uninterrupted_run(
        tmp_path, cheap):
    assert invoke(tmp_path / "whole").exit_code == 0
    assert cheap == ["one", "two"]
    cheap.clear()
    STOP.update(at="two", how="ctrl-c")
    r = invoke(tmp_path / "r")
    one_line(r, 130, "interrupted", "1 finished section", str(tmp_path / "r" / "data"),
             "rerun the same command")
    assert (tmp_path / "r" / "data" / "section-one.json").is_file()
    assert not (tmp_path / "r" / "index.html").exists()
    STOP["at"] = ""
    r = invoke(tmp_path / "r")
    assert r.exit_code == 0, r.stderr
    assert cheap == ["one", "two"]  # one was flown once: the second run took it from data/
    assert "1 section(s) kept from an earlier run" in r.stdout
    assert body(tmp_path / "r") == body(tmp_path / "whole")
    assert "1 of 2 sections kept" in (tmp_path / "r" / "report.md").read_text()


def test_a_section_kept_by_another_plan_is_flown_again(tmp_path, cheap):
    assert invoke(tmp_path, "--quick").exit_code == 0
    assert invoke(tmp_path).exit_code == 0  # not quick: neither section is taken
    assert cheap == ["one", "two", "one", "two"]
    # a kept section that cannot be read back is flown again, not trusted
    (tmp_path / "data" / "section-one.json").write_text("{not json")
    assert invoke(tmp_path).exit_code == 0
    assert cheap[4:] == ["one"]


@pytest.mark.parametrize("make, words", [
    (lambda f: f.write_text("x"), ["is not a folder"]),
    (lambda f: (f / "data").write_text("x"), ["data", "is not a folder"]),
    (lambda f: (f / "index.html").mkdir(), ["index.html", "is a folder"]),
    (lambda f: (f / "report.md").mkdir(), ["report.md", "is a folder"]),
    (lambda f: (f / "two.png").mkdir(), ["two.png", "is a folder"]),
    (lambda f: (f / "data" / "section-one.json").mkdir(parents=True),
     ["section-one.json", "is a folder"]),
])
def test_a_bad_folder_is_one_line_before_flying(tmp_path, cheap, make, words):
    folder = tmp_path / "r"
    if words != ["is not a folder"]:  # the first case: the folder itself is a file
        folder.mkdir()
    make(folder)
    one_line(invoke(folder), 2, *words)
    assert cheap == []


def test_a_read_only_folder_is_one_line_before_flying(tmp_path, cheap, monkeypatch):
    # root writes into a chmod 555 folder: the probe is made to fail as it would for a user
    def refuse(**kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))

    monkeypatch.setattr(report.tempfile, "mkstemp", refuse)
    one_line(invoke(tmp_path / "r"), 2, str(tmp_path), "cannot write there", "Permission")
    assert cheap == []


@pytest.mark.parametrize("name, kept", [("two.png", 1), ("index.html", 2),
                                        ("section-one.json", 0)])
def test_a_full_disk_is_one_line_and_keeps_the_finished_sections(tmp_path, cheap, monkeypatch,
                                                                  name, kept):
    """The write of ``name`` fails (a figure, the page, a section's data); what was finished
    is kept, and the rerun resumes from it."""
    real = outfile.replacing

    def full(path):
        if Path(path).name == name:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(path)

    folder = tmp_path / "r"
    folder.mkdir()
    (folder / "index.html").write_text("an old page")
    for module in (report, plots):
        monkeypatch.setattr(module, "replacing", full)
    one_line(invoke(folder), 1, name, "No space left on device", "the page was not written",
             f"{kept} finished section(s) kept in {folder / 'data'}", "rerun the same command")
    assert not (folder / "index.html").exists()  # the old page is gone with its figures
    assert len(list((folder / "data").glob("section-*.json"))) == kept
    monkeypatch.undo()
    monkeypatch.setattr(report, "sections", cheap_sections)
    r = invoke(folder)
    assert r.exit_code == 0 and (folder / "index.html").is_file()
    assert f"{kept} section(s) kept" in r.stdout or kept == 0


def test_code_spans_render_as_code(tmp_path, cheap):
    assert invoke(tmp_path).exit_code == 0
    page = (tmp_path / "index.html").read_text()
    assert "<code>exactly</code>" in page and "`" not in page.split("<body>")[1]
    assert "<code>quadmfc report</code>" in page
    assert "`exactly`" in (tmp_path / "report.md").read_text()


def _run(tmp_path, stop: str, how: str):
    return subprocess.run([sys.executable, "-c", SCRIPT, __file__, stop, how, "report",
                           str(tmp_path / "r")], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("how", ["sigterm", "kill"])
def test_sigterm_and_kill_9_keep_the_finished_section_and_the_rerun_resumes(tmp_path, cheap,
                                                                             how):
    proc = _run(tmp_path, "two", how)
    if how == "kill":
        assert proc.returncode == -signal.SIGKILL
    else:
        assert proc.returncode == 130, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "1 finished section(s) kept" in lines[0], proc.stderr
    assert (tmp_path / "r" / "data" / "section-one.json").is_file()
    assert not (tmp_path / "r" / "index.html").exists()
    r = invoke(tmp_path / "r")
    assert r.exit_code == 0, r.stderr
    assert cheap == ["two"]
    assert "1 section(s) kept" in r.stdout


def test_a_stale_sweep_parts_folder_is_flown_again(tmp_path, monkeypatch):
    """An earlier report killed mid-sweep with another plan left ``data/*.parts``; the sweep
    section flies its own instead of failing after the flying before it."""
    small = report.Plan(duration_s=0.3, budget=4, seeds=1, scenario_seeds=1, points=2,
                        sweep_duration_s=0.3, popsize=4)
    real = report.sections
    monkeypatch.setattr(report.Plan, "of", classmethod(lambda cls, quick: small))
    monkeypatch.setattr(report, "SWEEPS", report.SWEEPS[:1])
    monkeypatch.setattr(report, "sections", lambda plan, quick, progress: [
        s for s in real(plan, quick, progress) if s.key.startswith("sweep-")])
    key = report.SWEEPS[0][3]
    parts = tmp_path / "data" / f"sweep-{key}.parquet.parts"
    parts.mkdir(parents=True)
    (parts / "definition.json").write_text('{"another": "sweep"}')
    r = invoke(tmp_path)
    assert r.exit_code == 0, (r.stderr, r.exception)
    assert not parts.exists() and (tmp_path / "data" / f"sweep-{key}.parquet").is_file()
    assert "the hardest point" in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize("damage", [
    lambda kept: kept["blocks"].append(["img", ["../../etc/passwd", "not ours"]]),
    lambda kept: kept["blocks"].append(["script", "<script>"]),
    lambda kept: kept["blocks"].__setitem__(0, ["p", 3]),
    lambda kept: kept.__setitem__("result", {"rmse": "not a number"}),
    lambda kept: kept.pop("result"),
])
def test_a_damaged_kept_section_is_flown_again_not_trusted(tmp_path, cheap, monkeypatch, damage):
    """The stamp matches, but what was kept is not what the section makes: flown again."""
    def read(result):
        if not isinstance(result["rmse"], float):
            raise TypeError("rmse")

    def checked(plan, quick, progress):
        return [dataclasses.replace(s, read=read) for s in cheap_sections(plan, quick, progress)]

    monkeypatch.setattr(report, "sections", checked)
    assert invoke(tmp_path).exit_code == 0
    path = tmp_path / "data" / "section-one.json"
    kept = json.loads(path.read_text())
    damage(kept)
    path.write_text(json.dumps(kept))
    r = invoke(tmp_path)
    assert r.exit_code == 0, r.stderr
    assert cheap == ["one", "two", "one"]
    assert "passwd" not in (tmp_path / "report.md").read_text()


def test_kept_tuning_with_a_kind_not_built_in_is_flown_again():
    """The tuning section's read-back check: no import path from a data file is resolved."""
    check = next(s.read for s in report.sections(report.Plan.of(True), True, print)
                 if s.key == "tuning")
    good = {"pd_tuned": {"controller": "pd", "kind": "pd", "params": {"kp": [1.0, 1.0, 2.0],
            "kd": [1.0, 1.0, 1.0]}, "cost": 1.0, "start_cost": 2.0, "history": [[1.0, 1.5]],
            "flights": 4}}
    check(good)
    with pytest.raises(ValueError, match="not a built-in"):
        check({"x_tuned": {**good["pd_tuned"], "kind": "os:system"}})
    with pytest.raises(ConfigError):
        check({"pd_tuned": {**good["pd_tuned"], "params": {"kp": "fast"}}})
