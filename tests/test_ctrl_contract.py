"""The quick contract, enforced before a controller that is not built in flies: the README's
example in a sweep, the refusal of a controller that mixes the flights of a batch, the cache,
the warnings and the way around."""

import errno
import json
import os
import re
import sys
import textwrap
import warnings
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from quadmfc import scenario, testing
from quadmfc.cli import app
from quadmfc.controllers import contract
from quadmfc.flight import sim
from quadmfc.outputs import metrics
from quadmfc.schema import ConfigError

ROOT = Path(__file__).resolve().parents[1]
# the "Write your own controller" example, moved from the README to the site
EXAMPLE_PAGE = ROOT / "docs" / "controllers.md"


def _readme_example(text: str) -> tuple[str, str]:
    """The python and the toml block of a README's "Write your own controller" section."""
    section = text[text.index("## Write your own controller"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    toml = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    return code, toml


def _variant(code: str, *changes: tuple[str, str]) -> str:
    """The documented example with each ``(old, new)`` change made (each must apply)."""
    for old, new in changes:
        assert old in code, old
        code = code.replace(old, new)
    return code


# the README's example before it was fixed: an (n,) gain times the (n, 3) errors
MIXING = _variant(_readme_example(EXAMPLE_PAGE.read_text())[0],
                  ("column(params.gain), column(2 * params.gain**0.5)",
                   "params.gain, 2 * params.gain**0.5"))


@pytest.fixture
def invoke(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(warnings, "showwarning", warnings.showwarning)
    return lambda *args: CliRunner().invoke(app, list(args))


@pytest.fixture
def readme(tmp_path):
    code, toml = _readme_example(EXAMPLE_PAGE.read_text())
    assert "column(params.gain)" in code and code != MIXING
    (tmp_path / "stiff.py").write_text(code)
    (tmp_path / "mine.toml").write_text(toml)
    return tmp_path


@pytest.mark.parametrize("count", [3, 4])
def test_the_readme_example_sweeps_each_gain_as_flown_alone(readme, invoke, count):
    res = invoke("sweep", "mine.toml", "--ctrl", "mine", "--grid",
                 f"controller.mine.gain=2:6:{count}", "--set", "duration_s=2", "--out",
                 "s.parquet", "-q")
    assert res.exit_code == 0, (res.stderr, res.exception)
    rows = pq.read_table(readme / "s.parquet").to_pylist()
    assert len({r["rmse_3d"] for r in rows}) == count
    for r in rows:
        gain = r["controller.mine.gain"]
        s = scenario.load("mine.toml", ["duration_s=2", f"controller.mine.gain={gain!r}"])
        alone = metrics.compute(sim.fly(s, "mine"))
        assert r["rmse_3d"] == alone["rmse"]["3d"], gain


@pytest.mark.parametrize("command", [
    ["sweep", "old.toml", "--ctrl", "mine", "--grid", "controller.mine.gain=2:6:3", "--out",
     "s.parquet"],
    ["compare", "old.toml", "--ctrl", "pd", "--ctrl", "mine", "--json", "c.json"],
    ["run", "old.toml", "--ctrl", "mine", "--json", "c.json"],
    ["tune", "old.toml", "--ctrl", "mine", "--budget-per-param", "1", "--json", "c.json"],
], ids=lambda c: c[0])
def test_a_controller_that_mixes_flights_is_refused(tmp_path, invoke, command):
    (tmp_path / "old.py").write_text(MIXING)
    (tmp_path / "old.toml").write_text('duration_s = 1.0\n[controller.mine]\n'
                                       'kind = "./old.py:Stiff"\n')
    res = invoke(*command, "--set", "duration_s=1", "-q")
    assert res.exit_code == 2, (res.stdout, res.stderr, res.exception)
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("quadmfc: error: ")
    for words in ("./old.py:Stiff", "contract check 'population' failed",
                  "gain[:, None] * e", "QUADMFC_NO_CONTRACT_CHECK=1"):
        assert words in line
    assert [p.name for p in tmp_path.iterdir()] == ["old.py", "old.toml"] or not any(
        p.suffix in (".json", ".parquet", ".rrd") for p in tmp_path.iterdir())


def test_the_api_refuses_too_unless_told_not_to(tmp_path, monkeypatch):
    (tmp_path / "old.py").write_text(MIXING)
    monkeypatch.chdir(tmp_path)
    s = scenario.load("hover", ["duration_s=0.2", "controller.mine.kind='./old.py:Stiff'"])
    with pytest.raises(ConfigError, match="contract check 'population' failed"):
        sim.fly(s, "mine")
    assert sim.fly(s, "mine", contract=False).status[0].ok
    monkeypatch.setenv(contract.SKIP_ENV, "1")
    assert sim.fly(s, "mine").status[0].ok


def test_the_quick_contract_passes_every_built_in_and_catches_the_mixing_one(tmp_path,
                                                                              monkeypatch):
    (tmp_path / "old.py").write_text(MIXING)
    monkeypatch.chdir(tmp_path)
    for kind in ("pd", "ipd", "pid", "lee", "indi"):
        assert contract.quick_contract(kind) == (), kind
    (finding,) = contract.quick_contract("./old.py:Stiff")
    assert finding.check == "population" and finding.refuses
    assert "not bit-identical" in finding.message


# the documented example with no limit on its thrust: the limits check fails, the flights fly
UNCLIPPED = _variant(
    _readme_example(EXAMPLE_PAGE.read_text())[0],
    ("from quadmfc.schema import",
     "from quadmfc.flight.vehicle import G\nfrom quadmfc.schema import"),
    ("thrust = thrust_for(u[:, 2], tilt, self.setup)",
     "thrust = (G + u[:, 2]) * self.setup.nominal_mass_kg / tilt"))


def test_the_other_checks_warn_in_one_line_and_fly(tmp_path, invoke):
    (tmp_path / "unclipped.py").write_text(UNCLIPPED)
    (tmp_path / "u.toml").write_text('[controller.mine]\nkind = "./unclipped.py:Stiff"\n')
    res = invoke("run", "u.toml", "--ctrl", "mine", "--set", "duration_s=1", "--json",
                 "r.json", "--no-record", "-q")
    assert res.exit_code == 0, (res.stderr, res.exception)
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("quadmfc: warning: ./unclipped.py:Stiff: contract check "
                           "'limits' failed")
    assert json.loads((tmp_path / "r.json").read_text())["status"] == "ok"


def test_the_check_is_cached_by_the_file_and_survives_a_bad_cache(tmp_path, monkeypatch):
    (tmp_path / "old.py").write_text(MIXING)
    monkeypatch.chdir(tmp_path)
    cache = tmp_path / "cache"
    monkeypatch.setenv(contract.CACHE_ENV, str(cache))
    calls = []
    real = contract.quick_contract
    monkeypatch.setattr(contract, "quick_contract", lambda kind: calls.append(kind) or real(kind))
    monkeypatch.setattr(contract, "_DONE", {})
    kind = "./old.py:Stiff"
    for _ in range(2):
        with pytest.raises(ConfigError):
            contract.ensure_contract(kind)
    monkeypatch.setattr(contract, "_DONE", {})  # a new process: the file's cache answers
    with pytest.raises(ConfigError):
        contract.ensure_contract(kind)
    assert calls == [kind]
    (entry,) = cache.iterdir()
    entry.write_text("{not json")  # garbage: checked again
    monkeypatch.setattr(contract, "_DONE", {})
    with pytest.raises(ConfigError):
        contract.ensure_contract(kind)
    assert calls == [kind, kind]
    # the file fixed, in a new process: another key, checked again, and it passes
    (tmp_path / "old.py").write_text(MIXING.replace(
        "params.gain, 2 * params.gain**0.5", "column(params.gain), column(2 * params.gain**0.5)"))
    for name in [k for k, m in sys.modules.items()
                 if getattr(m, "__file__", None) == str(tmp_path / "old.py")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setattr(contract, "_DONE", {})
    assert contract.ensure_contract(kind) == ()
    assert len(calls) == 3 and len(list(cache.iterdir())) == 2


@pytest.mark.parametrize("where", ["file", "folder-is-a-file", "full", "fifo", "folder"])
def test_an_unwritable_cache_is_no_cache_not_an_error(tmp_path, monkeypatch, where):
    (tmp_path / "old.py").write_text(MIXING)
    monkeypatch.chdir(tmp_path)
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    cache = tmp_path / "cache"
    monkeypatch.setenv(contract.CACHE_ENV, str({"file": blocker, "folder-is-a-file": blocker / "x"
                                               }.get(where, cache)))
    if where == "full":  # a full disk: the entry's write fails, and leaves nothing behind
        real = json.dump
        monkeypatch.setattr(json, "dump", lambda *a, **k: (real(*a, **k), _full())[0])
    if where in ("fifo", "folder"):  # the entry's path taken by a pipe or a folder
        monkeypatch.setattr(contract, "_DONE", {})
        entry = contract.cache_file("./old.py:Stiff")
        cache.mkdir()
        os.mkfifo(entry) if where == "fifo" else entry.mkdir()
    monkeypatch.setattr(contract, "_DONE", {})
    with pytest.raises(ConfigError, match="population"):
        contract.ensure_contract("./old.py:Stiff")
    if where == "full":
        assert list(cache.iterdir()) == []


def _full():
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_check_contract_calls_a_raising_controller_a_failure(tmp_path, monkeypatch):
    (tmp_path / "boom.py").write_text(textwrap.dedent('''
        from quadmfc.controllers.pd import PD

        class Boom(PD):
            def update(self, meas, ref):
                raise ZeroDivisionError("division by zero")
    '''))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(AssertionError, match="'hover' failed: the controller raised "
                                             "ZeroDivisionError: division by zero"):
        testing.check_contract("./boom.py:Boom")
