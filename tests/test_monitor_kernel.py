"""The monitor's compiled common case (quadmfc.flight.monitorkernels.common_tick, the numba
engines') against its numpy twin (Monitor._common): two monitors fed the same ticks end, flag and
say the same flights at the same times, and hold the same rings, bit for bit. The ticks mix
hover states with the edges of every test: NaN and inf, a velocity sum that overflows, tilt at
and past 90 degrees, the distance limit, the floor's bottom, the crash speed and the take-off
height exactly and one ulp either side, MuJoCo's bad state."""

import numpy as np
import pytest

pytest.importorskip("numba")

from quadmfc import scenario  # noqa: E402
from quadmfc.flight import monitor  # noqa: E402
from quadmfc.flight.monitor import TAKEOFF_HEIGHT_M, THROUGH_FLOOR_M, Monitor  # noqa: E402

REST = 0.05
S = scenario.load("hover")
FAR = S.limits.max_distance_m
CRASH = S.limits.crash_speed_mps


def _at(x: float) -> list[float]:
    """x and its neighbours one ulp below and above."""
    return [np.nextafter(x, -np.inf), x, np.nextafter(x, np.inf)]


# the edges, each a change of one flight's (qpos (7,), qvel (6,)): z values around the floor's
# tests, vertical speeds around the crash speed, and state that ends a flight
HEIGHTS = [*_at(REST + 0.02), *_at(REST - THROUGH_FLOOR_M), *_at(REST + TAKEOFF_HEIGHT_M),
           REST, np.nan, np.inf]
SPEEDS = [*_at(-CRASH), 0.0, -5.0, np.nan]
FLOOR_P = [0.64, 0.1, 0.1, 0.1, 0.02, 0.02, 0.02]


def _edge(rng, qpos, qvel):
    case = rng.integers(7)
    if case == 0:
        qpos[rng.integers(7)] = rng.choice([np.nan, np.inf, -np.inf])
    elif case == 1:
        qvel[rng.integers(6)] = rng.choice([np.nan, np.inf, -np.inf])
    elif case == 2:
        qvel[:2] = 1e308  # each finite, their sum is not
    elif case == 3:  # tilt: qx^2 + qy^2 at 1/2 (exactly: 90 degrees, not past) or either side
        qy = rng.choice(_at(0.5))
        qpos[3:7] = [np.sqrt(0.75 - qy * qy), 0.5, qy, 0.0]
    elif case == 4:  # at the distance limit, straight up
        qpos[0:3] = [0.0, 0.0, rng.choice(_at(FAR))]
    elif case == 5:
        qpos[2] = rng.choice(HEIGHTS)
    else:
        qvel[2] = rng.choice(SPEEDS)


def _ticks(n: int, seed: int, ticks: int, p_edge: float):
    """(qpos, qvel, bad_state, thrust, attitude) for each tick: flights rising off the floor
    with some vertical speed, each flight's tick an edge with probability ``p_edge``."""
    rng = np.random.default_rng(seed)
    for k in range(ticks):
        qpos = np.zeros((n, 7))
        qpos[:, 3] = 1.0
        qpos[:, 0:2] = rng.normal(0.0, 0.1, (n, 2))
        qvel = rng.normal(0.0, 0.5, (n, 6))
        if k < 30:  # on the floor, at its bottom, or lifting off at the take-off height (each
            # exactly and an ulp either side)
            qpos[:, 2] = rng.choice([REST, *_at(REST + TAKEOFF_HEIGHT_M),
                                     *_at(REST - THROUGH_FLOOR_M)], n, p=FLOOR_P)
            qvel[:, 2] = rng.choice(SPEEDS[:-1], n, p=[0.02, 0.02, 0.02, 0.9, 0.04])
        else:
            qpos[:, 2] = 1.0 + rng.normal(0, 0.1, n)
            qvel[:, 2] = rng.choice(SPEEDS[:-1], n)
        for i in np.flatnonzero(rng.random(n) < p_edge):
            _edge(rng, qpos[i], qvel[i])
        bad = rng.random(n) < p_edge / 4
        yield qpos, qvel, bad, rng.uniform(0.0, 0.6, n), rng.uniform(-0.5, 0.5, (n, 3))


# what a tick writes, compared after each; the rings too, every RINGS_EVERY ticks and at the end
TICK = ("_fine", "_lift", "_vz", "airborne", "_airborne_at", "alive")
RINGS = ("_thrust", "_tilt", "_rates", "_osc", "_osc_tick")
RINGS_EVERY = 37


def _same(a: Monitor, b: Monitor, names) -> None:
    for name in names:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert a._all_airborne == b._all_airborne


def _fly_both(n: int, seed: int, p_edge: float, ticks: int = 240) -> list[str]:
    """The two monitors through the same ticks, the same after each; their messages."""
    ref = np.tile([0.0, 0.0, 1.0], (ticks, 1))
    mons = [Monitor(S, n, REST, True, reference=ref, compiled=c) for c in (False, True)]
    assert mons[0]._kernel is None and mons[1]._kernel is not None
    with np.errstate(over="ignore"):  # numpy's sum of 1e308 + 1e308 warns; the kernel's not
        for k, (qpos, qvel, bad, thrust, attitude) in enumerate(
                _ticks(n, seed, ticks, p_edge)):
            ended = [m.check(k, k / 100, qpos, qvel, bad, thrust, attitude) for m in mons]
            assert ended[0] == ended[1], k
            _same(*mons, TICK + (RINGS if k % RINGS_EVERY == 0 else ()))
    _same(*mons, RINGS)
    assert mons[1].events == mons[0].events
    assert mons[1].final(ticks / 100) == mons[0].final(ticks / 100)
    return [e.text for e in mons[0].events]


def test_the_kernel_is_the_numpy_monitor_at_every_edge():
    """37 flights, each tick of each an edge one time in 50: every way to end is reached."""
    said = " | ".join(_fly_both(37, 1, 0.02))
    for what in ("airborne", "non-finite", "from the origin", "tilted past 90",
                 "sank through the floor", "went through the floor", "hit the floor faster"):
        assert what in said, what


@pytest.mark.parametrize("n, seed", [(1, 2), (37, 3)])
def test_the_kernel_is_the_numpy_monitor_in_the_common_case(n, seed, monkeypatch):
    """Mostly the common tick, the chatter check and the oscillation looks included; the
    oscillation and body-rate windows shortened to 1 s and 0.5 s, so that every ring wraps
    round at least twice in the 3.5 s."""
    monkeypatch.setattr(monitor, "OSC_WINDOW_S", 1.0)
    monkeypatch.setattr(monitor, "RATE_WINDOW_S", 0.5)
    _fly_both(n, seed, 0.0005, ticks=350)


@pytest.mark.parametrize("dtype", [np.float32, np.int64])
def test_other_command_dtypes_take_the_numpy_lines(dtype):
    """A controller's command of another dtype (float32, int) is monitored with numpy (what the
    ring's float64 slot makes of it), not compiled for it."""
    mons = [Monitor(S, 3, REST, True, compiled=c) for c in (False, True)]
    for k, (qpos, qvel, bad, thrust, attitude) in enumerate(_ticks(3, 3, 30, 0.0)):
        for m in mons:
            m.check(k, k / 100, qpos, qvel, bad, (10 * thrust).astype(dtype),
                    attitude.astype(dtype))
        _same(*mons, TICK + RINGS)


@pytest.mark.parametrize("n", [1, 37])
def test_the_chatter_checks_changes_are_numpys(n):
    """The compiled changes per tick (quadmfc.flight.monitorkernels.chatter_changes), then
    numpy's means: the numpy lines' means bit for bit, at every phase of the ring, NaN and inf
    commands included (in flights of their own: a NaN makes the whole mean NaN)."""
    mons = [Monitor(S, n, REST, False, compiled=c) for c in (False, True)]
    rng = np.random.default_rng(n)
    thrust, tilt = rng.uniform(0, 0.6, mons[0]._thrust.shape), rng.normal(0, 0.2,
                                                                        mons[0]._tilt.shape)
    if n > 1:  # NaN and inf in two flights' commands (their means are NaN or inf)
        thrust[5, 0] = np.nan
        tilt[7, 1, 1] = np.inf
    for m in mons:
        m._thrust[:], m._tilt[:] = thrust, tilt
    window = mons[0]._window
    for k in range(window, 3 * window + 3, 7):
        with np.errstate(invalid="ignore"):  # numpy's inf - inf warns; the kernel's not
            a, b = mons[0]._mean_changes(k), mons[1]._mean_changes(k)
        for x, y in zip(a, b, strict=True):
            assert np.array_equal(x, y, equal_nan=True), k
