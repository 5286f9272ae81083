"""The mixer's saturation keeps thrusts feasible and degrades in the documented order."""

import numpy as np
import pytest

from quadmfc.flight.mixer import Mixer
from quadmfc.flight.vehicle import RotorGeometry, build_model


@pytest.fixture(scope="module")
def geometry():
    return RotorGeometry.from_model(build_model())


def test_unsaturated_mix_is_the_inverse(geometry):
    m = Mixer(geometry)
    thrust, torque = np.array([7.0]), np.array([[0.05, -0.03, 0.01]])
    f = m.mix(thrust, torque)
    np.testing.assert_allclose(geometry.wrench_of_thrusts @ f[0], [7.0, 0.05, -0.03, 0.01],
                               atol=1e-12)
    assert not m.saturated[0]


def test_saturating_one_flight_leaves_the_others_bit_identical(geometry):
    m = Mixer(geometry)
    thrust = np.array([7.0, 23.0])
    torque = np.array([[0.05, -0.03, 0.01], [0.5, 0.0, 0.05]])
    together = m.mix(thrust, torque)
    alone = m.mix(thrust[:1], torque[:1])
    np.testing.assert_array_equal(together[0], alone[0])


def test_saturation_keeps_thrusts_in_range_and_attitude_first(geometry):
    m = Mixer(geometry)
    tmax = geometry.thrust_max_n[0]
    # near full thrust with a roll torque: collective gives way, roll torque is kept
    f = m.mix(np.array([23.0]), np.array([[0.3, 0.0, 0.05]]))
    assert m.saturated[0]
    assert np.all((f >= 0) & (f <= tmax + 1e-12))
    wrench = geometry.wrench_of_thrusts @ f[0]
    assert wrench[1] == pytest.approx(0.3)
    assert wrench[0] < 23.0
    # yaw is the first to go
    assert abs(wrench[3]) < 0.05


def test_low_thrust_never_raises_the_collective(geometry):
    m = Mixer(geometry)
    f = m.mix(np.array([0.2]), np.array([[0.5, 0.0, 0.0]]))
    assert np.all(f >= 0)
    assert f.sum() == pytest.approx(0.2)
    assert (geometry.wrench_of_thrusts @ f[0])[1] == pytest.approx(0.17 * 0.1)
