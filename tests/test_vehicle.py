"""The MuJoCo model against Table I and rigid-body theory, without any controller."""

import mujoco
import numpy as np
import pytest
from conftest import ARM_M, INERTIA_KGM2, K_F, K_M, MASS_KG, SPIN, TAU_DOWN_S, TAU_UP_S, W_MAX, G
from mujoco import batch as mjbatch

from quadmfc.flight import vehicle as v


@pytest.fixture(scope="module")
def model():
    return v.build_model()


def hover_data(model, thrusts):
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, model.key("hover").id)
    d.act[:] = thrusts
    d.ctrl[:] = thrusts
    return d


def test_mass_and_inertia_are_table_one(model):
    body = model.body(v.BODY)
    assert model.body_subtreemass[body.id] == pytest.approx(0.716)
    np.testing.assert_allclose(model.body_inertia[body.id], [0.007, 0.007, 0.012])
    np.testing.assert_allclose(np.linalg.norm(v.RotorGeometry.from_model(model).positions_m,
                                              axis=1), 0.17)


def test_rotor_limit_is_the_speed_limit(model):
    # 838 rad/s with k_f = 8.54858e-6: 6.0 N per rotor, thrust/weight about 3.4
    np.testing.assert_allclose(model.actuator_ctrlrange[:, 1], K_F * W_MAX**2, rtol=1e-4)
    assert 4 * model.actuator_ctrlrange[0, 1] / (0.716 * 9.81) == pytest.approx(3.42, abs=0.01)


def test_hover_thrust_holds_still(model):
    d = hover_data(model, [0.716 * 9.81 / 4] * 4)
    for _ in range(2000):
        mujoco.mj_step(model, d)
    np.testing.assert_allclose(d.qpos[:3], [0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(d.qvel, 0, atol=1e-6)


@pytest.mark.parametrize("rotor, axis, sign", [(0, 1, -1), (1, 0, 1), (2, 1, 1), (3, 0, -1)])
def test_thrust_difference_gives_torque_over_inertia(model, rotor, axis, sign):
    """Extra thrust dT on one rotor at arm l: angular acceleration l dT / J about x or y, with the
    sign of r x F ('+' layout, body z up)."""
    dT = 0.2
    thrusts = np.full(4, 0.716 * 9.81 / 4)
    thrusts[rotor] += dT
    d = hover_data(model, thrusts)
    mujoco.mj_forward(model, d)
    expected = sign * 0.17 * dT / 0.007
    assert d.qacc[3 + axis] == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("rotor", range(4))
def test_yaw_reaction_sign_per_rotor(model, rotor):
    """A cw rotor (RotorS direction -1) spins about -z, so its drag twists the body about +z;
    a ccw rotor the other way. Yaw acceleration k_M dT / J_z."""
    dT = 0.2
    thrusts = np.full(4, 0.716 * 9.81 / 4)
    thrusts[rotor] += dT
    d = hover_data(model, thrusts)
    mujoco.mj_forward(model, d)
    expected = -SPIN[rotor] * 0.016 * dT / 0.012
    assert d.qacc[5] == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("tau, target", [(TAU_UP_S, 3.0), (TAU_DOWN_S, 0.5)])
def test_motor_lag_is_first_order(model, tau, target):
    """Held command, thrust T(t) = T_c + (T_0 - T_c) exp(-t / tau), with the up/down constant
    chosen as the simulation does."""
    b = mjbatch.Batch(model, 1, nthread=1)
    b.reset(keyframe=model.key("hover").id)
    t0 = float(b.act[0, 0])
    b.expand("actuator_dynprm")[:, :, 0] = tau
    b.ctrl[:] = target
    nstep = 20
    b.step(nstep=nstep)
    expected = target + (t0 - target) * np.exp(-nstep * model.opt.timestep / tau)
    np.testing.assert_allclose(b.act[0], expected, rtol=1e-6)


def test_mixer_geometry_inverts(model):
    g = v.RotorGeometry.from_model(model)
    np.testing.assert_allclose(g.wrench_of_thrusts @ g.thrusts_of_wrench, np.eye(4), atol=1e-12)
    # collective row, and the yaw row from the spin directions
    np.testing.assert_allclose(g.wrench_of_thrusts[0], 1.0)
    np.testing.assert_allclose(g.yaw_per_newton_m, [-0.016 * s for s in SPIN])


def test_vehicle_constants_read_from_the_model_are_table_one(model):
    c = v.Vehicle.from_model(model)
    assert c.mass_kg == pytest.approx(MASS_KG)
    np.testing.assert_allclose(c.inertia_kgm2, INERTIA_KGM2)
    assert (c.arm_m, c.k_f, c.k_m) == pytest.approx((ARM_M, K_F, K_M))
    assert (c.tau_up_s, c.tau_down_s) == (TAU_UP_S, TAU_DOWN_S)
    assert c.thrust_max_n == pytest.approx(K_F * W_MAX**2, rel=1e-4)
    assert c.rotor_speed(np.array([MASS_KG * G / 4])) == pytest.approx(453.2, abs=0.1)
    np.testing.assert_allclose(model.opt.gravity, [0, 0, -v.G])
    assert v.G == G
