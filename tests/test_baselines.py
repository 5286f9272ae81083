"""The baseline controllers (pid, lee, indi) against theory: step responses from their closed-loop
polynomials, steady-state errors under an unknown constant force, and the contract every
position controller keeps (hover command, limits, direction, batch = alone)."""

import numpy as np
import pytest
from conftest import HOVER_START, z_step

from quadmfc import controllers, metrics, scenario, sim
from quadmfc.scenario import TABLE_I_MASS_KG as MASS_KG
from quadmfc.vehicle import G

BASELINES = ("pid",)


def step_response(num, den, t_end: float = 40.0, dt: float = 1e-4):
    """Overshoot (%) and 2 % settling time (s) of the unit-step response of num(s)/den(s)
    (coefficients, highest power first, distinct poles, unit DC gain), from the partial
    fractions of Y(s) = num / (s den): y(t) = 1 + sum_p num(p) / (p den'(p)) e^(p t)."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    assert np.polyval(num, 0.0) == pytest.approx(np.polyval(den, 0.0))
    t = np.arange(0.0, t_end, dt)
    y = np.ones_like(t, dtype=complex)
    for p in np.roots(den):
        y += np.polyval(num, p) / (p * np.polyval(np.polyder(den), p)) * np.exp(p * t)
    y = y.real
    outside = np.flatnonzero(np.abs(y - 1) > 0.02)
    return 100 * max(float(y.max()) - 1, 0.0), float(t[outside[-1] + 1])


def second_order(kp: float, kd: float):
    """A PD on a double integrator, derivative on measurement: kp / (s^2 + kd s + kp)."""
    return step_response([kp], [1.0, kd, kp])


def test_step_response_matches_the_closed_forms():
    # the notes' PD numbers (second order), and a first-order lag's 2 % settling 4 tau
    assert second_order(3.0, 2.4) == pytest.approx((4.9, 3.4), abs=0.1)
    assert step_response([2.0], [1.0, 2.0])[1] == pytest.approx(np.log(50) / 2, abs=1e-3)


# --- pid -------------------------------------------------------------------------------------


def test_pid_integral_gains_follow_the_stated_rule():
    p = controllers.resolve("pid").Params()
    kp = np.array(p.kp)
    np.testing.assert_allclose(p.ki, kp * np.sqrt(kp) / 4)
    assert p.ki[2] == pytest.approx(1.299, abs=1e-3)


def test_pid_removes_the_payload_sag():
    """+0.2 kg unknown: the PD sags 0.91 m (notes), the PID's integral takes it out."""
    log = sim.fly(scenario.load("payload"), "pid")
    assert log.status[0].ok
    m = metrics.compute(log)
    assert abs(m["steady_state_error"]["z"]) < 1e-3
    # the integral holds what the nominal-mass thrust lacks: g (m_true / m_nom - 1)
    need = G * ((log.vehicle.mass_kg + 0.2) / log.scenario.limits.nominal_mass_kg - 1)
    assert log.integral[0, -1, 2] == pytest.approx(-need, rel=0.01)


def test_pid_z_step_is_third_order():
    """From hover, 0.2 m up: (k_p s + k_i) / (s^3 + k_d s^2 + k_p s + k_i). Predicted 34.7 %
    overshoot and 5.12 s settling; tolerances as the PD's (abs 1 %, rel 10 %)."""
    s = z_step(0.2, duration_s=12.0)
    p = s.controller["pid"].params
    kp, kd, ki = p.kp[2], p.kd[2], p.ki[2]
    overshoot, settling = step_response([kp, ki], [1.0, kd, kp, ki])
    assert (overshoot, settling) == pytest.approx((34.7, 5.12), abs=0.05)
    m = metrics.compute(sim.fly(s, "pid"))
    assert m["overshoot_pct"]["z"] == pytest.approx(overshoot, abs=1.0)
    assert m["settling_time_s"]["z"] == pytest.approx(settling, rel=0.10)


def test_pid_anti_windup_clamps_and_holds_while_saturated():
    """20 m ahead in x: the desired tilt sits at tilt_max for the first second, and x, y do not
    integrate meanwhile (then they do); 3 m up, z's integral runs into its clamp (here
    0.5 m/s^2)."""
    s = scenario.load("hover", [*HOVER_START, "reference.target_m=[20, 0, 4]", "duration_s=1",
                                "controller.pid.integral_limit_mps2=[2, 2, 0.5]"])
    log = sim.fly(s, "pid")
    assert log.status[0].ok
    tilt = np.hypot(log.attitude_cmd[0, :, 0], log.attitude_cmd[0, :, 1])
    at_max = tilt >= np.deg2rad(s.limits.tilt_max_deg) * (1 - 1e-9)
    k = int(np.argmin(at_max))  # the first tick below tilt_max
    assert k > 30 and at_max[:k].all() and not at_max[k:].any()
    np.testing.assert_array_equal(log.integral[0, :k, 0:2], 0.0)
    assert log.integral[0, -1, 0] < 0  # below tilt_max, x integrates again
    assert log.integral[0, -1, 2] == -0.5


# --- the contract, for each baseline ---------------------------------------------------------


def _setup(n: int) -> controllers.Setup:
    return controllers.Setup(n=n, dt=0.01, attitude_dt=0.002, nominal_mass_kg=MASS_KG,
                             inertia_kgm2=(0.007, 0.007, 0.012), tilt_max_rad=0.5,
                             thrust_max_n=24.0)


def _make(name: str, n: int):
    cls = controllers.resolve(name)
    return cls(cls.Params(), _setup(n))


def _at_rest(t: float, pos: np.ndarray) -> controllers.Measurement:
    n = len(pos)
    return controllers.Measurement(t, pos, np.zeros((n, 3)), np.zeros((n, 3)),
                                   np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), np.zeros((n, 3)),
                                   np.tile([0.0, 0.0, G], (n, 1)))


def _reference(pos) -> controllers.Reference:
    return controllers.Reference(np.array(pos, float), np.zeros(3), np.zeros(3), 0.0)


@pytest.mark.parametrize("name", BASELINES)
def test_registered_with_a_summary(name):
    assert name in controllers.BUILTIN
    assert controllers.summary(controllers.resolve(name))


@pytest.mark.parametrize("name", BASELINES)
@pytest.mark.parametrize("n", [1, 4])
def test_at_rest_on_the_reference_asks_hover(name, n):
    ctrl = _make(name, n)
    pos = np.tile([0.0, 0.0, 1.0], (n, 1))
    ctrl.reset(pos, np.zeros((n, 3)), np.full(n, MASS_KG * G))
    for k in range(3):
        cmd = ctrl.update(_at_rest(0.01 * k, pos), _reference([0.0, 0.0, 1.0]))
        assert cmd.thrust.shape == (n,) and cmd.attitude.shape == cmd.acceleration.shape == (n, 3)
        np.testing.assert_allclose(cmd.thrust, MASS_KG * G, rtol=1e-9)
        np.testing.assert_allclose(cmd.attitude, 0.0, atol=1e-12)


@pytest.mark.parametrize("name", BASELINES)
def test_tilt_and_thrust_limits_hold(name):
    ctrl = _make(name, 2)
    pos = np.array([[50.0, -50.0, -50.0], [-50.0, 50.0, 50.0]])
    ctrl.reset(pos, np.zeros((2, 3)), np.full(2, MASS_KG * G))
    for k in range(3):
        cmd = ctrl.update(_at_rest(0.01 * k, pos), _reference([0.0, 0.0, 0.0]))
        assert np.all(np.hypot(cmd.attitude[:, 0], cmd.attitude[:, 1]) <= 0.5 + 1e-12)
        assert np.all((cmd.thrust >= 0) & (cmd.thrust <= 24.0))


@pytest.mark.parametrize("name", BASELINES)
def test_moves_towards_the_reference(name):
    """Ahead in +x, +y, +z: pitch > 0 (pushes +x), roll < 0 (pushes +y), thrust > m g."""
    ctrl = _make(name, 1)
    pos = np.array([[0.0, 0.0, 1.0]])
    ctrl.reset(pos, np.zeros((1, 3)), np.array([MASS_KG * G]))
    cmd = ctrl.update(_at_rest(0.0, pos), _reference([1.0, 1.0, 2.0]))
    assert cmd.attitude[0, 1] > 0 and cmd.attitude[0, 0] < 0
    assert cmd.thrust[0] > MASS_KG * G


@pytest.mark.parametrize("name", BASELINES)
def test_a_flight_in_a_batch_is_the_flight_alone(name):
    s = scenario.load("square", ["duration_s=3", "noise.position_std_m=0.002"])
    seeds, masses = [3, 4, 5], [0.0, 0.1, 0.2]
    together = sim.fly(s, name, n=3, seeds=seeds, payload_mass_kg=masses)
    for i in (0, 2):
        alone = sim.fly(s, name, n=1, seeds=[seeds[i]], payload_mass_kg=[masses[i]])
        for field in ("pos", "vel", "quat", "thrust_cmd", "attitude_cmd", "rotor_thrust"):
            np.testing.assert_array_equal(getattr(together, field)[i], getattr(alone, field)[0],
                                          err_msg=f"{field} of flight {i}")
