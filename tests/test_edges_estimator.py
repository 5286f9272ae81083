"""The iPD's algebraic window at the edges: bounded by the flight, its memory counted, its
ring buffer exact over many wraps."""

import subprocess
import sys
import types

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.controllers.estimators import Algebraic
from quadmfc.flight import memory, sim
from quadmfc.schema import ConfigError

ALGEBRAIC = ['controller.ipd.estimator="algebraic"']


@pytest.mark.parametrize("window", ["1e6", "300", "20.02"])
def test_a_window_longer_than_the_flight_is_refused_with_the_bound(window):
    s = scenario.load("hover", [*ALGEBRAIC, f"controller.ipd.window_s={window}"])
    with pytest.raises(ConfigError) as err:  # checked for the controllers that fly
        scenario.flown(s, "ipd")
    assert err.value.key == "controller.ipd.window_s"
    assert "at most the flight's duration_s = 20 s (2000 position periods at 100 Hz)" in str(
        err.value)


def test_the_cli_refuses_it_in_one_line_without_hanging(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "quadmfc", "run", "hover", "--set", ALGEBRAIC[0],
                           "--set", "controller.ipd.window_s=1e6"], capture_output=True,
                          text=True, cwd=tmp_path, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "controller.ipd.window_s: got 1000000.0" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_the_window_as_long_as_the_flight_is_allowed():
    s = scenario.load("hover", [*ALGEBRAIC, "duration_s=0.5", "controller.ipd.window_s=0.5"])
    assert sim.fly(s, "ipd").status[0].code in ("ok", "oscillating", "no_takeoff")


def test_the_estimators_memory_is_counted_with_the_log(monkeypatch):
    """The algebraic window's three (1001, 3) float arrays of a 10 s window count in a batch's
    memory (``memory.batch_bytes``): with room between the two figures, the finite-difference iPD
    flies and the algebraic one is refused."""
    sets = ["duration_s=10", "controller.ipd.window_s=10"]
    fd = scenario.flown(scenario.load("hover", sets), "ipd")
    alg = scenario.flown(scenario.load("hover", [*ALGEBRAIC, *sets]), "ipd")
    need_fd, need_alg = memory.batch_bytes(fd, "ipd", 1), memory.batch_bytes(alg, "ipd", 1)
    assert need_alg - need_fd >= 3 * 1001 * 3 * 8
    room = (need_fd + need_alg) / 2
    monkeypatch.setattr(memory, "available_memory", lambda: int(room / memory.MEMORY_SHARE))
    sim.fly(fd, "ipd")
    with pytest.raises(ConfigError, match="flight log and working memory"):
        sim.fly(alg, "ipd")


def test_the_ring_buffer_is_exact_for_a_quadratic_over_many_wraps():
    """y = F t^2 / 2 with u = 0: the window's estimate is F exactly, whatever the slot."""
    dt, f = 0.01, np.array([[0.3, -1.2, 2.5]])
    est = Algebraic(np.ones(3), dt, 1, 0.06)  # 7 samples
    est.reset(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
    for k in range(40):
        t = k * dt
        out = est.update(types.SimpleNamespace(pos=0.5 * f * t**2), np.zeros((1, 3)))
        if k >= 6:  # the window holds only flown samples
            np.testing.assert_allclose(out, f, rtol=1e-9, atol=1e-9)
