"""The built-in position controllers' compiled twins (quadmfc.controllers.kernels) against their
numpy updates on random inputs: within 1e-15 of the twin and in fact bit for bit, the command,
the diagnostics and the state they carry to the next tick, over a few ticks; batches of 1 and of
37 flights with per-flight gains and limits, saturating and NaN rows included. Then whole short
flights on the numba path with the estimators no bundled scenario flies (the bundled ones are
tests/test_numba_path.py's), and which class each path flies. Last, the two attitude-rate
kernels added with them (quadmfc.flight.kernels): the attitude loops' set_target and the
callback's tick of Lee's own law."""

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("numba")

from test_numba_kernels import close, quats  # noqa: E402
from test_numba_path import same_flights  # noqa: E402

from quadmfc import scenario  # noqa: E402
from quadmfc.contracts import Command, Measurement, Reference, Setup  # noqa: E402
from quadmfc.controllers.ipd import IPD, CompiledIPD, IPDParams  # noqa: E402
from quadmfc.controllers.lee import CompiledLeeAttitude, LeeAttitude  # noqa: E402
from quadmfc.controllers.pd import PD, CompiledPD, PDParams  # noqa: E402
from quadmfc.controllers.pid import PID, CompiledPID, PIDParams  # noqa: E402
from quadmfc.flight import (
    kernels,  # noqa: E402
    sim,  # noqa: E402
)
from quadmfc.flight.attitude import (  # noqa: E402
    conjugate_product_matrix,
    euler_from_quat,
    quat_from_euler,
)
from quadmfc.flight.loop import Loop  # noqa: E402
from quadmfc.flight.mixer import CompiledMixer, Mixer  # noqa: E402
from quadmfc.flight.vehicle import default  # noqa: E402


def setup(n, rng):
    """Per-flight limits for a batch (a sweep's), numbers for one flight."""
    if n == 1:
        return Setup(1, 0.01, 0.002, 0.716, (0.007, 0.007, 0.012), np.deg2rad(30.0), 20.0)
    return Setup(n, 0.01, 0.002, rng.uniform(0.5, 1.0, n), (0.007, 0.007, 0.012),
                 rng.uniform(0.2, 0.6, n), 20.0)


def measurement(rng, n, k):
    """Random measurements; row 0 NaN on tick 2, the last rows far away (saturating)."""
    q = quats(rng, n)
    pos, vel = rng.uniform(-2, 2, (n, 3)), rng.uniform(-3, 3, (n, 3))
    if n > 2:
        pos[-2:] *= 50.0
    if k == 2:
        pos[0, 1] = np.nan
    return Measurement(0.01 * k, pos, vel, euler_from_quat(q), q, rng.uniform(-5, 5, (n, 3)),
                       rng.uniform(-2, 12, (n, 3)))


def reference(rng):
    return Reference(rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3),
                     float(rng.uniform(-np.pi, np.pi)))


def per_flight_gains(params, n, rng, names):
    """``params`` with each of ``names`` one (3,) row per flight (n, 3), as a sweep stacks."""
    if n == 1:
        return params
    return replace(params, **{name: np.asarray(getattr(params, name))
                              * rng.uniform(0.5, 1.5, (n, 3)) for name in names})


CASES = [
    (PD, CompiledPD, PDParams(), ("kp", "kd")),
    (PID, CompiledPID, PIDParams(integral_limit_mps2=(0.3, 0.3, 0.5)), ("kp", "ki")),
    (IPD, CompiledIPD, IPDParams(), ("kp", "lam")),
    (IPD, CompiledIPD, IPDParams(estimator="algebraic", window_s=0.04), ("kd",)),
    (IPD, CompiledIPD, IPDParams(estimator="accelerometer"), ("lam",)),
]


@pytest.mark.parametrize("n", [1, 37])
@pytest.mark.parametrize(("numpy_cls", "compiled_cls", "params", "varied"), CASES,
                         ids=["pd", "pid", "ipd-fd", "ipd-algebraic", "ipd-accelerometer"])
def test_compiled_controller_is_its_numpy_twin(n, numpy_cls, compiled_cls, params, varied):
    rng = np.random.default_rng(n)
    s = setup(n, rng)
    params = per_flight_gains(params, n, rng, varied)
    twins = numpy_cls(params, s), compiled_cls(params, s)
    start = rng.uniform(-1, 1, (n, 3)), rng.uniform(-1, 1, (n, 3)), rng.uniform(2, 9, n)
    for c in twins:
        c.reset(*(a.copy() for a in start))
    identical = True
    for k in range(6):
        meas, ref = measurement(rng, n, k), reference(rng)
        want, got = (c.update(meas, ref) for c in twins)
        for name in ("thrust", "attitude", "acceleration"):
            identical &= close(getattr(got, name), getattr(want, name))
        assert got.diagnostics.keys() == want.diagnostics.keys()
        for name in want.diagnostics:
            identical &= close(got.diagnostics[name], want.diagnostics[name])
    # the state carried to the next tick (the numpy layout, written in place)
    for name in ("_u", "_integral"):
        if hasattr(twins[0], name):
            identical &= close(getattr(twins[1], name), getattr(twins[0], name))
    for a, b in zip(twins[1].estimator.kernel_state() if hasattr(twins[1], "estimator") else (),
                    twins[0].estimator.kernel_state() if hasattr(twins[0], "estimator") else (),
                    strict=True):
        identical &= close(a, b)
    assert identical, "within 1e-15 but not bit for bit"


def test_the_saturating_rows_saturated():
    # the cases above must reach the PID's held integral and the tilt limit, or they test less
    rng = np.random.default_rng(37)
    s = setup(37, rng)
    pid = PID(PIDParams(integral_limit_mps2=(0.3, 0.3, 0.5)), s)
    cmd = pid.update(measurement(rng, 37, 0), reference(rng))
    tilt = np.hypot(cmd.attitude[:, 0], cmd.attitude[:, 1])
    assert (tilt[-2:] >= s.tilt_max_rad[-2:] * (1 - 1e-12)).all()
    assert (tilt[:-2] < s.tilt_max_rad[:-2]).any()


@pytest.mark.parametrize("estimator", ["algebraic", "accelerometer"])
def test_a_flight_with_each_estimator_is_the_numpy_flight(estimator):
    s = scenario.load("square", ["duration_s=1.0", f'controller.ipd.estimator="{estimator}"'])
    logs = [sim.fly(s, "ipd", n=2, seeds=[1, 2], engine=e) for e in ("numba", "numpy")]
    same_flights(*logs)


class Mine(IPD):
    """A user's subclass: its own update must fly, never the built-in's compiled one."""

    def update(self, meas, ref):
        cmd = super().update(meas, ref)
        return replace(cmd, thrust=cmd.thrust * 1.0)


@pytest.mark.parametrize(("engine", "cls"), [("numba", CompiledIPD), ("numpy", IPD)])
def test_each_path_flies_its_class_and_a_subclass_its_own(engine, cls):
    loop = Loop(scenario.load("hover", ["duration_s=0.1"]), "ipd", engine=engine)
    assert type(loop._ctrl) is cls
    assert Mine.compiled_twin() is Mine
    assert PID.compiled_twin() is CompiledPID and CompiledPD.compiled_twin() is CompiledPD


@pytest.mark.parametrize("n", [1, 37])
def test_target_from_euler_is_the_numpy_target(n):
    # the attitude loops' set_target on the compiled path (quadmfc.flight.kernels)
    rng = np.random.default_rng(n)
    euler = rng.uniform(-4.0, 4.0, (n, 3))
    euler[0, 1] = np.nan if n > 1 else euler[0, 1]
    want = conjugate_product_matrix(quat_from_euler(euler))
    got = np.empty((n, 4, 4))
    kernels.target_from_euler(euler, got)
    assert close(got, want), "within 1e-15 but not bit for bit"


@pytest.mark.parametrize("n", [1, 37])
def test_lee_tick_is_lees_law_then_the_mixer(n):
    # the callback's tick for Lee's controller against the numpy law and mixer in turn, on
    # random states with large torques (some rows saturate)
    rng = np.random.default_rng(n + 8)
    v = default()
    k_r, k_w, inertia = (0.8, 0.8, 0.025), (0.2, 0.2, 0.01), np.array(v.inertia_kgm2)
    ref, att = LeeAttitude(k_r, k_w, inertia, n), CompiledLeeAttitude(k_r, k_w, inertia, n)
    mixer, cmixer = Mixer(v.geometry), CompiledMixer(v.geometry, n)
    for _ in range(5):
        cmd = Command(np.zeros(n), rng.uniform(-1.5, 1.5, (n, 3)), np.zeros((n, 3)))
        ref.set_target(cmd)
        att.set_target(cmd)
        quat, rates, thrust = quats(rng, n), rng.uniform(-30, 30, (n, 3)), rng.uniform(0, 30, n)
        sat, thrusts = np.zeros(n, dtype=bool), np.empty((n, 4))
        anysat = kernels.lee_tick(quat, rates, thrust, sat, thrusts, *att.kernel_args,
                                  *cmixer.kernel_args)
        assert close(thrusts, mixer.mix(thrust, ref.update(quat, rates)))
        assert np.array_equal(sat, mixer.saturated) and anysat == mixer.any_saturated
    assert anysat or n == 1


@pytest.mark.parametrize(("numpy_cls", "compiled_cls", "params", "varied"), CASES,
                         ids=["pd", "pid", "ipd-fd", "ipd-algebraic", "ipd-accelerometer"])
@pytest.mark.parametrize("bad", ["short", "float32", "list"])
def test_a_measurement_a_kernel_cannot_read_gets_the_numpy_answer(numpy_cls, compiled_cls,
                                                                  params, varied, bad):
    # a user's sensor effect may hand the controller arrays of another shape or type: the
    # compiled twin must never read past them, but answer (or raise) as the numpy update does
    rng = np.random.default_rng(3)
    s = setup(4, rng)
    twins = numpy_cls(params, s), compiled_cls(params, s)
    meas, ref = measurement(rng, 4, 0), reference(rng)
    pos = {"short": meas.pos[:3], "float32": meas.pos.astype(np.float32),
           "list": meas.pos.tolist()}[bad]
    meas = replace(meas, pos=pos)
    outcomes = []
    for c in twins:
        c.reset(np.zeros((4, 3)), np.zeros((4, 3)), np.full(4, 7.0))
        try:
            outcomes.append(c.update(meas, ref))
        except (ValueError, TypeError, IndexError, AttributeError) as err:
            outcomes.append(type(err))
    want, got = outcomes
    if isinstance(want, type):
        assert got is want
    else:
        assert np.array_equal(got.thrust, want.thrust, equal_nan=True)
        assert np.array_equal(got.attitude, want.attitude, equal_nan=True)
