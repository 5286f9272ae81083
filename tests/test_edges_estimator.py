"""The iPD's algebraic window at the edges: bounded by the flight, its memory counted, its
ring buffer exact over many wraps."""

import math
import subprocess
import sys
import types

import numpy as np
import pytest

from quadmfc import scenario, sim
from quadmfc.controllers.estimators import Algebraic
from quadmfc.controllers.ipd import IPD
from quadmfc.schema import ConfigError
from quadmfc.signals import LOGGED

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
    """Room for the log of one 10 s iPD flight and half its 10 s window's three (1001, 3)
    arrays: the finite-difference iPD flies, the algebraic one is refused."""
    sets = ["duration_s=10", "controller.ipd.window_s=10"]
    signals = LOGGED + IPD.DIAGNOSTICS
    log_bytes = sum(1000 * math.prod(g.shape) * (1 if g.kind == "bool" else 8) for g in signals)
    window_bytes = 3 * 1001 * 3 * 8
    monkeypatch.setattr(sim, "_available_memory",
                        lambda: int(2 * (log_bytes + window_bytes / 2)))
    sim.fly(scenario.load("hover", sets), "ipd")
    with pytest.raises(ConfigError, match="flight log and controller state"):
        sim.fly(scenario.load("hover", [*ALGEBRAIC, *sets]), "ipd")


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
