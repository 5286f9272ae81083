"""The engine chosen per use (quadmfc.flight.engine's default): with no engine asked, a Loop whose
stages the callback covers flies ``numba-callback`` and its ``step(thrusts=...)`` ticks fly the
``numba`` path (the callback idle), bit for bit what a ``numba`` Loop stepped alike flies, its
log naming both paths; asked for by name (the option or ``QUADMFC_ENGINE``), the callback keeps
refusing thrusts. The table of docs/speed.md is the one the suite flies
(``test_numba_callback.DEFAULT_PATH``).
"""

import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")

from test_numba_callback import DEFAULT_PATH  # noqa: E402

from quadmfc import scenario  # noqa: E402
from quadmfc.flight import engine  # noqa: E402
from quadmfc.flight.engine import CALLBACK, ENV  # noqa: E402
from quadmfc.flight.loop import Loop  # noqa: E402
from quadmfc.schema import ConfigError  # noqa: E402

DOCS = Path(__file__).resolve().parents[1] / "docs" / "speed.md"
SHORT = ["duration_s=0.4"]


def test_docs_list_the_paths_the_suite_flies():
    rows = re.findall(r"^\| `([a-z0-9-]+)` +\| `([a-z+-]+)` ", DOCS.read_text(), re.M)
    assert dict(rows) == DEFAULT_PATH


def fly_mixed(engine_option, plan: str):
    """Two square flights stepped by ``plan``: ``p`` a position step, ``t`` a period of given
    rotor thrusts (uneven, so the attitude moves), then position steps to the end."""
    loop = Loop(scenario.load("square", SHORT), "ipd", n=2, engine=engine_option)
    for what in plan:
        if what == "p":
            loop.step()
            continue
        for j in range(loop._A):
            loop.step(thrusts=np.full((2, 4), 2.4) + 0.05 * np.arange(4) * (j % 2))
    while not loop.done.all():
        loop.step()
    return loop.log()


@pytest.mark.parametrize(("plan", "label"), [("pptptp", "numba+numba-callback"),
                                             ("t" * 40, "numba")])
def test_a_default_callback_loop_flies_thrusts_as_the_numba_path(monkeypatch, plan, label):
    monkeypatch.delenv(ENV, raising=False)
    got, want = fly_mixed(None, plan), fly_mixed("numba", plan)
    assert (got.engine, want.engine) == (label, "numba")
    assert got.data.keys() == want.data.keys()
    for name in want.data:
        assert np.array_equal(got.data[name], want.data[name], equal_nan=True), name
    assert got.status == want.status and got.events == want.events


@pytest.mark.parametrize("how", ["option", "environment"])
def test_the_callback_asked_for_by_name_refuses_thrusts_naming_them(monkeypatch, how):
    monkeypatch.setenv(ENV, CALLBACK) if how == "environment" else monkeypatch.delenv(
        ENV, raising=False)
    loop = Loop(scenario.load("square", SHORT), "pd", engine=CALLBACK if how == "option" else None)
    loop.step()
    with pytest.raises(ConfigError, match=r"^Loop.step: thrusts: the numba-callback engine asked"):
        loop.step(thrusts=np.full((1, 4), 2.0))
    assert loop.log().engine == CALLBACK


@pytest.mark.parametrize(("labels", "want"), [
    (["numba-callback"], "numba-callback"), (["numba-callback", "numba"], "numba+numba-callback"),
    (["numba+numba-callback", "numba"], "numba+numba-callback"),
    (["numpy", "numba+numba-callback"], "numba+numba-callback+numpy")])
def test_a_joined_label_names_each_path_once_sorted(labels, want):
    assert engine.joined(labels) == want
