"""The attitude loop and its angle conversions against rotation theory and second-order
dynamics."""

import numpy as np
import pytest
from conftest import INERTIA_KGM2, MASS_KG, TAU_DOWN_S, TAU_UP_S, G
from mujoco import batch as mjbatch

from quadmfc.controllers import Command
from quadmfc.flight.attitude import (
    AttitudeController,
    AttitudeParams,
    euler_from_quat,
    quat_from_euler,
)
from quadmfc.flight.mixer import Mixer
from quadmfc.flight.vehicle import RotorGeometry, build_model


def rot_zyx(roll, pitch, yaw):
    cx, sx, cy, sy, cz, sz = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def rot_of_quat(q):
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def test_euler_quaternion_conversions_agree_with_rotation_matrices():
    rng = np.random.default_rng(0)
    e = np.column_stack([rng.uniform(-1.5, 1.5, 40), rng.uniform(-1.4, 1.4, 40),
                         rng.uniform(-3.1, 3.1, 40)])
    q = quat_from_euler(e)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    for qi, ei in zip(q, e, strict=True):
        np.testing.assert_allclose(rot_of_quat(qi), rot_zyx(*ei), atol=1e-14)
    np.testing.assert_allclose(euler_from_quat(q), e, atol=1e-12)


def roll_step(amp, lag, seconds=0.6):
    """A roll step from hover, attitude loop and mixer only; roll / amp at each attitude tick."""
    model = build_model()
    if not lag:
        model.actuator_dynprm[:, 0] = 1e-6  # an ideal motor
    b = mjbatch.Batch(model, 1, nthread=1)
    b.reset(keyframe=model.key("hover").id)
    tau = b.expand("actuator_dynprm")
    params = AttitudeParams()
    ctrl = AttitudeController(params, np.array(INERTIA_KGM2), 1, 0.002)
    ctrl.set_target(Command(np.array([MASS_KG * G]), np.array([[amp, 0.0, 0.0]]),
                            np.zeros((1, 3))))
    mixer = Mixer(RotorGeometry.from_model(model))
    out = []
    for _ in range(int(seconds / 0.002)):
        out.append(euler_from_quat(b.qpos[:, 3:7])[0, 0] / amp)
        f = mixer.mix(np.array([MASS_KG * G]), ctrl.update(b.qpos[:, 3:7], b.qvel[:, 3:6]))
        b.ctrl[:] = f
        tau[:, :, 0] = np.where(f > b.act, TAU_UP_S, TAU_DOWN_S) if lag else 1e-6
        b.step(nstep=2)
    return np.arange(len(out)) * 0.002, np.array(out), params


def test_ideal_motor_roll_step_is_the_designed_second_order_response():
    t, y, p = roll_step(0.02, lag=False)
    wn, zeta = p.roll_pitch_natural_freq_rps, p.roll_pitch_damping
    assert zeta == 1.0
    ideal = 1 - (1 + wn * t) * np.exp(-wn * t)  # critically damped
    # one attitude period of measurement delay is the only difference
    assert np.abs(y - ideal).max() < 0.03
    assert y.max() < 1.0 + 1e-3


def test_motor_lag_costs_a_little_damping_not_stability():
    t, y, _ = roll_step(0.02, lag=True)
    assert 1.0 < y.max() < 1.05
    assert np.all(np.abs(y[t >= 0.3] - 1) < 0.02)


@pytest.mark.parametrize("amp", [0.3, 0.5])
def test_large_steps_are_rate_limited_and_settle(amp):
    """Unlimited, the angle loop would ask k_angle * amp (10 rad/s at 0.5 rad); the limit asks
    at most max_rate, which the rate loop, lagged by the motors, overshoots by some 20 %."""
    t, y, p = roll_step(amp, lag=True, seconds=1.0)
    limit = np.deg2rad(p.max_rate_dps)
    k_angle = p.roll_pitch_natural_freq_rps / (2 * p.roll_pitch_damping)
    rate = np.diff(y * amp) / 0.002
    assert rate.max() < 1.25 * limit < k_angle * amp
    assert t[np.argmax(y >= 0.9)] >= 0.9 * amp / (1.25 * limit)
    assert np.all(np.abs(y[t >= 0.8] - 1) < 0.02)
