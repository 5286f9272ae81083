"""Contract tests over every registered position controller."""

import numpy as np
import pytest
from conftest import HOVER_START

from quadmfc import controllers, scenario, sim
from quadmfc.vehicle import MASS_KG, G

NAMES = sorted(controllers.REGISTRY)


def at_rest(t, pos):
    """What a vehicle at rest, level, at ``pos`` (n,3) measures."""
    n = len(pos)
    return controllers.Measurement(t, pos, np.zeros((n, 3)), np.zeros((n, 3)),
                                   np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
                                   np.tile([0.0, 0.0, G], (n, 1)))


def setup(n):
    return controllers.Setup(n=n, dt=0.01, nominal_mass_kg=MASS_KG, tilt_max_rad=0.5,
                             thrust_max_n=24.0)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("n", [1, 5])
def test_shapes_and_hover_command(name, n):
    params = scenario.Scenario().controller[name]
    ctrl = controllers.make(name, params, setup(n))
    pos = np.tile([0.0, 0.0, 1.0], (n, 1))
    ctrl.reset(pos, np.zeros((n, 3)), np.full(n, MASS_KG * G))
    ref = controllers.Reference(np.array([0.0, 0.0, 1.0]), np.zeros(3), np.zeros(3), 0.0)
    for k in range(3):
        cmd = ctrl.update(at_rest(k * 0.01, pos), ref)
        assert cmd.thrust.shape == (n,)
        assert cmd.attitude.shape == (n, 3)
        assert cmd.u.shape == (n, 3)
        # at rest on the reference with the hover thrust applied, every controller asks hover
        np.testing.assert_allclose(cmd.thrust, MASS_KG * G, rtol=1e-9)
        np.testing.assert_allclose(cmd.attitude, 0.0, atol=1e-12)
    if ctrl.f_hat is not None:
        assert ctrl.f_hat.shape == ctrl.f_input.shape == (n, 3)


@pytest.mark.parametrize("name", NAMES)
def test_tilt_and_thrust_limits_hold(name):
    ctrl = controllers.make(name, scenario.Scenario().controller[name], setup(2))
    pos = np.array([[50.0, -50.0, -50.0], [-50.0, 50.0, 50.0]])
    ctrl.reset(pos, np.zeros((2, 3)), np.full(2, MASS_KG * G))
    ref = controllers.Reference(np.zeros(3), np.zeros(3), np.zeros(3), 0.0)
    cmd = ctrl.update(at_rest(0.0, pos), ref)
    assert np.all(np.hypot(cmd.attitude[:, 0], cmd.attitude[:, 1]) <= 0.5 + 1e-12)
    assert np.all((cmd.thrust >= 0) & (cmd.thrust <= 24.0))


@pytest.mark.parametrize("name", NAMES)
def test_moves_towards_the_reference(name):
    """A reference ahead in +x, +y, +z: pitch forward (+theta pushes +x), roll negative (-phi
    pushes +y, world ENU, body z up) and more thrust than hover."""
    ctrl = controllers.make(name, scenario.Scenario().controller[name], setup(1))
    pos = np.array([[0.0, 0.0, 1.0]])
    ctrl.reset(pos, np.zeros((1, 3)), np.array([MASS_KG * G]))
    ref = controllers.Reference(np.array([1.0, 1.0, 2.0]), np.zeros(3), np.zeros(3), 0.0)
    cmd = ctrl.update(at_rest(0.0, pos), ref)
    assert cmd.attitude[0, 1] > 0 and cmd.attitude[0, 0] < 0
    assert cmd.thrust[0] > MASS_KG * G


@pytest.mark.parametrize("name", NAMES)
def test_batch_of_one_equals_batch_of_several(name):
    """Flight i of a batch is the flight flown alone: same seed, same payload, same bits."""
    s = scenario.load("square", ["duration_s=3", "noise.position_std_m=0.002"])
    seeds, masses = [3, 4, 5], [0.0, 0.1, 0.2]
    together = sim.fly(s, name, n=3, seeds=seeds, payload_mass_kg=masses)
    for i in (0, 2):
        alone = sim.fly(s, name, n=1, seeds=[seeds[i]], payload_mass_kg=[masses[i]])
        for field in ("pos", "vel", "quat", "u", "thrust_cmd", "rotor_thrust", "e_est"):
            np.testing.assert_array_equal(getattr(together, field)[i], getattr(alone, field)[0],
                                          err_msg=f"{field} of flight {i}")


@pytest.mark.parametrize("name", NAMES)
def test_hover_start_stays_put(name):
    s = scenario.load("hover", [*HOVER_START, "reference.target_m=[0, 0, 1]", "duration_s=2"])
    log = sim.fly(s, name)
    assert log.status[0].ok
    np.testing.assert_allclose(log.pos[0, -1], [0, 0, 1], atol=1e-3)


def test_persistent_and_plain_batches_fly_the_same_bits(monkeypatch):
    s = scenario.load("hover", ["duration_s=11"])
    persistent = sim.fly(s, "ipd", n=2, seeds=[1, 2])
    monkeypatch.setattr(sim, "PERSISTENT_UP_TO", 0)
    plain = sim.fly(s, "ipd", n=2, seeds=[1, 2])
    for field in ("pos", "quat", "rotor_thrust", "acc_true", "e_est"):
        np.testing.assert_array_equal(getattr(persistent, field), getattr(plain, field))
