"""The Euler angles of the compiled sensing (quadmfc.flight.kernels.log_tick) against numpy's
(quadmfc.flight.attitude.euler_from_quat): bit for bit, because they call numpy's own arctan2 and
arcsin loops (quadmfc.flight.ufuncs), which a compiled ``math.atan2`` is not (it differs by an ulp
on about 7 % of random inputs on AVX-512 machines); then the log copies of one tick against the
numpy statements of Loop._sense, and the angles against theory at the gimbal edge."""

import math

import numpy as np
import pytest

pytest.importorskip("numba")

from quadmfc.flight import kernels, sensing, ufuncs  # noqa: E402
from quadmfc.flight.attitude import euler_from_quat, quat_from_euler  # noqa: E402

same = sensing.same_bits  # bit for bit, signed zeros too, any NaN as NaN


def test_numpys_loops_are_found_and_checked_here():
    # a silent fallback to the numpy statements on this platform would fail here
    assert ufuncs.ATAN2 is not None and ufuncs.ASIN is not None
    assert sensing.euler_loops() == (*ufuncs.ATAN2, *ufuncs.ASIN)


@pytest.mark.parametrize("n", [1, 2, 7, 37, 1000])
def test_compiled_euler_angles_are_numpys_bit_for_bit(n):
    q = sensing.probe_quaternions(np.random.default_rng(n), n)
    q = np.concatenate([q, -q, 3.0 * q])  # the other sign, and unnormalised
    with np.errstate(all="ignore"):
        want = euler_from_quat(q)
    assert same(kernels.euler_from_quat(q, sensing.euler_loops()), want)


def test_numpys_loops_called_directly_are_the_ufuncs():
    rng = np.random.default_rng(5)
    y, x = rng.normal(size=999), rng.normal(size=999)
    s = rng.uniform(-1.0, 1.0, 999)
    special = [0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 1.0, -1.0]
    y[:81] = np.repeat(special, 9)
    x[:81] = np.tile(special, 9)
    s[:9] = special
    out = np.empty((2, 999))
    call = kernels.numba.njit(lambda a, b, c, o, p: (
        ufuncs.loop(a[0], a[1], 999, b, c, o), ufuncs.loop(a[2], a[3], 999, s, p, None)))
    with np.errstate(all="ignore"):
        call(sensing.euler_loops(), y, x, out[0], out[1])
        assert same(out[0], np.arctan2(y, x)) and same(out[1], np.arcsin(s))


def test_the_gimbal_edge_gives_plus_or_minus_half_pi():
    # theory: pitch = asin(2 (w y - z x)), clipped to [-1, 1]; at pitch +-90 deg the rounding of
    # 2 (w y - z x) may pass 1, which must give exactly +-pi/2, never NaN
    h = np.nextafter(math.sqrt(0.5), 1.0)
    q = np.array([[h, 0.0, h, 0.0], [h, 0.0, -h, 0.0], [math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0]])
    assert 2.0 * (h * h) > 1.0  # the edge is reached: beyond 1 before the clip
    e = kernels.euler_from_quat(q, sensing.euler_loops())
    assert e[:, 1].tolist() == [math.pi / 2, -math.pi / 2, math.pi / 2]
    # away from it, the angles of a known rotation come back (ZYX, roll within +-pi/2 pitch)
    rng = np.random.default_rng(2)
    euler = rng.uniform([-3.1, -1.5, -3.1], [3.1, 1.5, 3.1], (50, 3))
    np.testing.assert_allclose(kernels.euler_from_quat(quat_from_euler(euler),
                                                       sensing.euler_loops()), euler, atol=1e-12)


@pytest.mark.parametrize("measured", [True, False])
@pytest.mark.parametrize("n", [1, 5])
def test_log_tick_writes_what_the_numpy_statements_write(n, measured):
    rng = np.random.default_rng(n)
    K, k = 4, 2
    qpos = np.concatenate([rng.normal(size=(n, 3)), sensing.probe_quaternions(rng, n)[:n]], 1)
    qvel, qacc = rng.normal(size=(n, 6)), rng.normal(size=(n, 6))
    rotor, force = rng.uniform(0, 5, (n, 4)), rng.normal(size=(n, 3))
    names = ("pos", "vel", "quat", "omega", "acc", "rotor_thrust", "specific_force", "euler")
    width = {"quat": 4, "rotor_thrust": 4}

    def logs(prefix, which):
        return {m: np.full((n, K, width.get(m, 3)), np.nan) for m in which}

    truth, meas = logs("", names), logs("meas_", ("pos", "vel", "quat", "euler", "omega",
                                                  "specific_force"))
    kernels.log_tick(k, measured, qpos, qvel, qacc, rotor, force, tuple(truth.values()),
                     tuple(meas.values()), sensing.euler_loops())
    want = {"pos": qpos[:, :3], "vel": qvel[:, :3], "quat": qpos[:, 3:], "omega": qvel[:, 3:],
            "acc": qacc[:, :3], "rotor_thrust": rotor, "specific_force": force,
            "euler": euler_from_quat(qpos[:, 3:])}
    for name, a in truth.items():
        assert same(a[:, k], np.ascontiguousarray(want[name])), name
        assert np.isnan(np.delete(a, k, axis=1)).all(), name  # the other ticks untouched
    for name, a in meas.items():
        if measured:
            assert same(a[:, k], np.ascontiguousarray(want[name])), name
        else:
            assert np.isnan(a).all(), name
