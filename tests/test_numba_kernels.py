"""Each compiled kernel (quadmfc.flight.kernels) against its numpy twin on random inputs: within
1e-15 (relative to the values' scale), and in fact bit for bit; batches of 1 and of 37 flights,
NaN rows included for the stages whose NaN handling matters (the mixer's saturation); and the
fused attitude tick against the numpy stages in turn."""

import numpy as np
import pytest

pytest.importorskip("numba")

from quadmfc.flight import kernels  # noqa: E402
from quadmfc.flight.attitude import (  # noqa: E402
    AttitudeController,
    AttitudeParams,
)
from quadmfc.flight.mixer import Mixer  # noqa: E402
from quadmfc.flight.vehicle import default  # noqa: E402
from quadmfc.world.forces import aero  # noqa: E402

TOL = 1e-15


def close(a, b):
    """Within TOL of the twin relative to its scale, NaN where it is NaN."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    assert np.array_equal(np.isnan(a), np.isnan(b))
    scale = max(1.0, float(np.nanmax(np.abs(b), initial=0.0)))
    assert np.nanmax(np.abs(a - b), initial=0.0) <= TOL * scale
    return bool(np.array_equal(a, b, equal_nan=True))


def quats(rng, n):
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def rows(x, n):
    return np.ascontiguousarray(np.broadcast_to(x, (n, *np.shape(x))), dtype=float)


@pytest.mark.parametrize("n", [1, 37])
@pytest.mark.parametrize("integral", [0.0, 2.0])
def test_attitude_torque(n, integral):
    from quadmfc.flight.attitude import CompiledAttitudeController

    rng = np.random.default_rng(n)
    v = default()
    params = AttitudeParams(roll_pitch_integral_rps=integral)
    ref = AttitudeController(params, np.array(v.inertia_kgm2), n, 0.002)
    att = CompiledAttitudeController(params, np.array(v.inertia_kgm2), n, 0.002)
    integ = att.kernel_args[6]
    for _ in range(20):
        cmd = type("C", (), {"attitude": rng.uniform(-1.5, 1.5, (n, 3))})()
        ref.set_target(cmd)
        att.set_target(cmd)
        quat, rates = quats(rng, n), rng.uniform(-8, 8, (n, 3))
        before = integ.copy()
        assert close(att.update(quat, rates), ref.update(quat, rates))
        assert np.any(integ != before) == (integral > 0)  # the integral advanced, if any


@pytest.mark.parametrize("n", [1, 37])
def test_mix_saturating_and_nan(n):
    rng = np.random.default_rng(n + 1)
    geometry = default().geometry
    mixer = Mixer(geometry)
    inv = geometry.thrusts_of_wrench
    saturated_seen = 0
    for scale in (0.05, 0.3, 1.0, 5.0):
        thrust = rng.uniform(-5, 40, n)
        torque = rng.standard_normal((n, 3)) * scale
        if n > 1:
            thrust[3], torque[5, 1] = np.nan, np.nan
        out, sat = np.empty((n, 4)), np.empty(n, dtype=bool)
        anysat = kernels.mix(thrust, torque, rows(inv[:, 0], n), rows(inv[:, 1:].T, n),
                             rows(geometry.thrust_max_n, n), out, sat)
        assert close(out, mixer.mix(thrust, torque))
        assert np.array_equal(sat, mixer.saturated) and anysat == mixer.any_saturated
        saturated_seen += int(sat.sum())
    assert saturated_seen > 0  # the saturating branch was exercised


@pytest.mark.parametrize("n", [1, 37])
def test_lag_constants(n):
    rng = np.random.default_rng(n + 2)
    thrusts, act = rng.uniform(0, 8, (n, 4)), rng.uniform(0, 8, (n, 4))
    up, down = rng.uniform(0.01, 0.02, (n, 4)), rng.uniform(0.02, 0.03, (n, 4))
    out = np.empty((n, 4))
    kernels.lag_constants(thrusts, act, up, down, out)
    assert close(out, np.where(thrusts > act, up, down))


@pytest.mark.parametrize("n", [1, 37])
def test_rotor_wrench(n):
    rng = np.random.default_rng(n + 3)
    v = default()
    drag = aero.AirDrag(n, v.geometry.positions_m, v.k_f,
                        rotor_drag_ns2pm=rng.uniform(0, 2e-4, n),
                        rolling_moment_ns2=rng.uniform(0, 2e-6, n))
    act, quat = rng.uniform(0, 8, (n, 4)), quats(rng, n)
    air, rates = rng.uniform(-15, 15, (n, 3)), rng.uniform(-8, 8, (n, 3))
    out = np.empty((n, 2, 3))
    kernels.rotor_wrench(act, quat, air, rates, drag._map, aero.QUAT_TO_R, out)
    assert close(out, drag.rotor_wrench(act, quat, air, rates))



@pytest.mark.parametrize("n", [1, 37])
def test_attitude_tick_is_the_two_stages(n):
    """The fused tick: the numpy attitude loop then mixer, on random states (large torques
    included, so some rows saturate): its thrusts and flags, and the integral advanced alike."""
    from quadmfc.flight.attitude import CompiledAttitudeController
    from quadmfc.flight.mixer import CompiledMixer

    rng = np.random.default_rng(n + 6)
    v = default()
    params = AttitudeParams(roll_pitch_integral_rps=1.0)
    ref = AttitudeController(params, np.array(v.inertia_kgm2), n, 0.002)
    att = CompiledAttitudeController(params, np.array(v.inertia_kgm2), n, 0.002)
    mixer, cmixer = Mixer(v.geometry), CompiledMixer(v.geometry, n)
    for _ in range(10):
        cmd = type("C", (), {"attitude": rng.uniform(-1.5, 1.5, (n, 3))})()
        ref.set_target(cmd)
        att.set_target(cmd)
        quat, rates = quats(rng, n), rng.uniform(-8, 8, (n, 3))
        thrust = rng.uniform(0, 30, n)
        sat, thrusts = np.zeros(n, dtype=bool), np.empty((n, 4))
        anysat = kernels.attitude_tick(quat, rates, thrust, sat, thrusts, *att.kernel_args,
                                       *cmixer.kernel_args)
        assert close(thrusts, mixer.mix(thrust, ref.update(quat, rates)))
        assert np.array_equal(sat, mixer.saturated) and anysat == mixer.any_saturated
        assert close(att.update(quat, rates), ref.update(quat, rates))  # the same integral


@pytest.mark.parametrize("n", [1, 37])
def test_lee_torque(n):
    from quadmfc.controllers.lee import CompiledLeeAttitude, LeeAttitude

    rng = np.random.default_rng(n + 7)
    k_r, k_w = rng.uniform(0, 2, (n, 3)), rng.uniform(0, 0.3, (n, 3))
    inertia = np.array(default().inertia_kgm2)
    ref = LeeAttitude(k_r, k_w, inertia, n)
    att = ref.compiled()
    assert type(att) is CompiledLeeAttitude
    for _ in range(10):
        cmd = type("C", (), {"attitude": rng.uniform(-1.5, 1.5, (n, 3))})()
        ref.set_target(cmd)
        att.set_target(cmd)
        quat, rates = quats(rng, n), rng.uniform(-8, 8, (n, 3))
        assert close(att.update(quat, rates), ref.update(quat, rates))
