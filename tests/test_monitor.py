"""How flights end: each way is detected, said with its time, and the log stops there."""

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.flight.monitor import Monitor
from quadmfc.outputs import metrics


def test_flying_into_the_floor_is_a_crash_with_its_time():
    """From 3 m, a set point 5 m below the floor: free fall plus thrust cut hits the floor at
    more than the 2 m/s limit within a second."""
    s = scenario.load("hover", ["start.on_floor=false", "start.position_m=[0, 0, 3]",
                                "reference.target_m=[0, 0, -5]", "disturbance=[]",
                                "duration_s=5"])
    log = sim.fly(s, "pd")
    st = log.status[0]
    assert st.code == "crashed"
    # falling at least under gravity from 3 m: no earlier than sqrt(2 h / g)
    assert np.sqrt(2 * 2.95 / 9.81) - 0.05 <= st.t_s < 1.0
    end = int(round(st.t_s * 100))
    assert np.isfinite(log.pos[0, end]).all() and np.isnan(log.pos[0, end + 1:]).all()
    assert [e.kind for e in log.events if e.kind == "crashed"] == ["crashed"]
    assert metrics.compute(log)["iae"]["z"] is None


@pytest.fixture
def monitor():
    s = scenario.load("hover")
    return Monitor(s, 3, rest_z=0.05, on_floor=False)


def state(n=3):
    qpos = np.tile([0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0], (n, 1))
    return qpos, np.zeros((n, 6))


def upside_down(qpos, qvel):
    qpos[0, 3:7] = [0.0, 1.0, 0.0, 0.0]  # rolled by 180 degrees


def far_away(qpos, qvel):
    qpos[1, 0] = 150.0


def non_finite(qpos, qvel):
    qvel[2, 1] = np.nan


@pytest.mark.parametrize("flight, change, code", [
    (0, upside_down, "flipped"), (1, far_away, "diverged"), (2, non_finite, "diverged"),
])
def test_each_way_to_end_is_named(monitor, flight, change, code):
    qpos, qvel = state()
    cmd = np.zeros(3), np.zeros((3, 3))
    assert not monitor.check(0, 0.0, qpos, qvel, np.zeros(3, bool), *cmd)
    change(qpos, qvel)
    assert monitor.check(1, 0.01, qpos, qvel, np.zeros(3, bool), *cmd)
    assert monitor.status[flight].code == code
    assert monitor.alive.tolist() == [i != flight for i in range(3)]
    assert "t = 0.01 s" in monitor.status[flight].message


def test_chattering_commands_are_a_divergence(monitor):
    """The monitor keeps its own second of commands: no flight log needed."""
    qpos, qvel = state()
    for k in range(101):
        thrust = np.full(3, 7.0)
        thrust[1] = 0.0 if k % 2 else 7.0  # flight 1 bangs between 0 and 7 N every tick
        monitor.check(k, k / 100, qpos, qvel, np.zeros(3, bool), thrust, np.zeros((3, 3)))
    assert monitor.alive.tolist() == [True, False, True]
    assert "chatter" in monitor.status[1].message


class _Press:
    """A force model pressing the vehicle down with 1e6 N (a scenario's payload and forces are
    bounded; a force model is code, and may be anything)."""

    def update(self, t, plant):
        from quadmfc.world.forces import Wrench

        return Wrench(np.array([[0.0, 0.0, -1e6]]))


def test_sinking_through_the_floor_is_a_crash():
    """A force far beyond the weight pushes the vehicle through the floor contacts: a crash."""
    s = scenario.load("hover", ["duration_s=2", "disturbance=[]"])
    st = sim.fly(s, "pd", force_models=[_Press()]).status[0]
    assert st.code == "crashed" and "through the floor" in st.message
