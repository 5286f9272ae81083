"""The ultra-local model's estimators against exact answers."""

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.controllers import Measurement
from quadmfc.controllers.estimators import (
    Accelerometer,
    Algebraic,
    FiniteDifference,
    algebraic_weights,
)
from quadmfc.flight import sim
from quadmfc.flight.attitude import quat_from_euler
from quadmfc.flight.vehicle import G


@pytest.mark.parametrize("samples", [3, 11, 21])
def test_algebraic_weights_are_exact_for_polynomials(samples):
    """Kernel moments: the y part ignores constants and ramps and returns F for y = F s^2 / 2;
    the u part returns -lambda u for a constant input (the window of u holds samples - 1
    intervals)."""
    dt = 0.01
    w_y, w_u = algebraic_weights(samples, dt)
    s = np.arange(samples) * dt
    assert w_y @ np.ones(samples) == pytest.approx(0.0, abs=1e-9)
    assert w_y @ s == pytest.approx(0.0, abs=1e-9)
    assert w_y @ (0.5 * 3.0 * s**2) == pytest.approx(3.0, rel=1e-9)
    # and a cubic term shifts it by its mean over the window only
    assert w_y @ (s**3) == pytest.approx(3.0 * s[-1], rel=1e-9)
    assert w_u.sum() == pytest.approx(-1.0, rel=1e-12)


def test_algebraic_weights_need_an_even_window():
    with pytest.raises(ValueError):
        algebraic_weights(4, 0.01)


@pytest.mark.parametrize("cls", [FiniteDifference, Algebraic, Accelerometer])
def test_estimators_recover_constant_F(cls):
    """x'' = F + lambda u with F and u constant: every estimator lands on F once its window has
    filled (the window holds the motion itself: the ring buffer is exercised over 3 turns).
    The vehicle is tilted and yawed, so the accelerometer's body-frame reading must be turned
    into the world frame: f = R^T (x'' - g)."""
    dt, lam, u, F = 0.01, np.array([10.0, 10.0, 5.0]), np.array([[0.1, -0.2, 2.0]]), np.array(
        [[0.5, -1.0, -9.0]])
    acc = F + lam * u
    euler = np.array([[0.2, -0.3, 1.0]])
    quat = quat_from_euler(euler)
    rot = Rotation(euler)
    specific_force = (rot.T @ (acc[0] - [0.0, 0.0, -G]))[None]
    est = cls(lam, dt, 1, 0.1)
    est.reset(np.zeros((1, 3)), np.zeros((1, 3)), u)
    for k in range(1, 40):
        t = k * dt
        meas = Measurement(t, 0.5 * acc * t**2, acc * t, euler, quat, np.zeros_like(euler),
                           specific_force)
        f_hat = est.update(meas, u)
    np.testing.assert_allclose(f_hat, F, rtol=1e-6)


def Rotation(euler):  # noqa: N802 - reads as the matrix it is
    """R = R_z(yaw) R_y(pitch) R_x(roll), body to world."""
    r, p, y = euler[0]
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def test_accelerometer_ipd_estimates_what_the_simulator_does():
    """The accelerometer reads the same physics step as the true acceleration, but like any
    sensor sample it is one physics step older than the attitude it is turned with: the only
    error is the specific force turned by the rotation of that step, |f| |omega| sim_dt."""
    s = scenario.load("square", ["duration_s=8", 'controller.ipd.estimator="accelerometer"'])
    log = sim.fly(s, "ipd")
    assert log.status[0].ok
    airborne = log.t >= 2.0  # on the floor, contact forces are not part of the model
    specific_force = np.linalg.norm(log.acc[0] - [0.0, 0.0, -G], axis=1)
    turn = np.linalg.norm(log.omega[0], axis=1) * s.rates.sim_dt
    bound = specific_force * turn * 1.05 + 1e-9
    err = np.linalg.norm(log.e_est[0], axis=1)
    assert np.all(err[airborne] <= bound[airborne])
    assert np.linalg.norm(log.error[0, airborne], axis=1).max() < 0.03


def test_algebraic_ipd_tracks_and_is_batch_invariant():
    s = scenario.load("square", ["duration_s=8", 'controller.ipd.estimator="algebraic"'])
    both = sim.fly(s, "ipd", n=2, payload_mass_kg=[0.0, 0.1])
    alone = sim.fly(s, "ipd", n=1, payload_mass_kg=[0.0])
    np.testing.assert_array_equal(both.pos[0], alone.pos[0])
    # past the take-off (ground contact is outside any ultra-local model), it tracks to 3 cm
    airborne = both.t >= 3.0
    assert np.linalg.norm(both.error[:, airborne], axis=2).max() < 0.03
