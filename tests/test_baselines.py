"""The baseline controllers (pid, lee, indi) against theory: step responses from their closed-loop
polynomials, steady-state errors under an unknown constant force, and the contract every
position controller keeps (hover command, limits, direction, batch = alone)."""


import numpy as np
import pytest
from conftest import HOVER_START, z_step
from mujoco import batch as mjbatch

from quadmfc import controllers, scenario
from quadmfc.controllers.indi import Butterworth2
from quadmfc.controllers.lee import LeeAttitude, LeeParams
from quadmfc.flight import sim
from quadmfc.flight.attitude import quat_from_euler
from quadmfc.flight.mixer import Mixer
from quadmfc.flight.vehicle import G, Vehicle, build_model
from quadmfc.outputs import metrics
from quadmfc.scenario import TABLE_I_MASS_KG as MASS_KG

BASELINES = ("pid", "lee", "indi")
FORCE_1N_X = ("disturbance=[{start_s=0.0, duration_s=30.0, force_n=[1.0, 0, 0]}]",)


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


# --- lee ------------------------------------------------------------------------------------


def _lee_loop():
    """k_x / m, k_v / m (1/s^2, 1/s) of the default Lee gains with the nominal mass."""
    p = LeeParams()
    return p.position_gain[2] / MASS_KG, p.velocity_gain[2] / MASS_KG


def test_lee_z_step_is_its_normalised_second_order_loop():
    """x'' = -(k_x/m) e - (k_v/m) e' with m = 0.716: w_n 1.67 rad/s, zeta 0.63, 8.0 %
    overshoot, 3.58 s settling; tolerances as the PD's (abs 1 %, rel 10 %)."""
    kp, kd = _lee_loop()
    assert (np.sqrt(kp), kd / (2 * np.sqrt(kp))) == pytest.approx((1.671, 0.627), abs=1e-3)
    overshoot, settling = second_order(kp, kd)
    assert (overshoot, settling) == pytest.approx((7.99, 3.58), abs=0.01)
    m = metrics.compute(sim.fly(z_step(0.2, duration_s=10.0), "lee"))
    assert m["overshoot_pct"]["z"] == pytest.approx(overshoot, abs=1.0)
    assert m["settling_time_s"]["z"] == pytest.approx(settling, rel=0.10)


def test_lee_x_step_is_the_same_loop_behind_its_attitude_law():
    """0.2 m in x from hover. The second-order formula alone misses the attitude level's lag
    (its slow pole is 4.8 1/s, against the loop's 1.67 rad/s): stated tolerance abs 15 %
    overshoot, rel 25 % settling. With the linearised attitude law in the loop,
    x'' = g theta, (J s^2 + k_w s + k_R) theta = k_R theta_d, g theta_d = u:
    X / X_d = k_R k_x/m / (J s^4 + k_w s^3 + k_R s^2 + k_R k_v/m s + k_R k_x/m), 19.2 % and
    4.16 s, within the PD's tolerances. Rotor drag (0.146 N per m/s at hover) is a damping the
    formula leaves out, so it is off here."""
    kp, kd = _lee_loop()
    p = LeeParams()
    J, k_r, k_w = 0.007, p.attitude_gain[1], p.angular_rate_gain[1]
    s = scenario.load("hover", [*HOVER_START, "reference.target_m=[0.2, 0, 1]",
                                "duration_s=10", "aero.rotor_drag=false"])
    assert s.rates.position_hz == 100
    m = metrics.compute(sim.fly(s, "lee"))
    overshoot, settling = second_order(kp, kd)
    assert m["overshoot_pct"]["x"] == pytest.approx(overshoot, abs=15.0)
    assert m["settling_time_s"]["x"] == pytest.approx(settling, rel=0.25)
    overshoot, settling = step_response([k_r * kp], [J, k_w, k_r, k_r * kd, k_r * kp])
    assert (overshoot, settling) == pytest.approx((19.2, 4.16), abs=0.01)
    assert m["overshoot_pct"]["x"] == pytest.approx(overshoot, abs=1.0)
    assert m["settling_time_s"]["x"] == pytest.approx(settling, rel=0.10)


@pytest.mark.parametrize("case", ["payload", "force"])
def test_lee_sags_by_its_force_gain(case):
    """No integral: an unknown constant force hangs on k_x (N/m), e = F / k_x: the payload's
    0.2 kg, 0.2 g / k_x = 0.981 m; 1 N in x, 0.5 m (exact: its tilt is not small-angle)."""
    if case == "payload":
        s, axis, force = scenario.load("payload"), "z", -0.2 * G
    else:
        s = scenario.load("hover", [*HOVER_START, "duration_s=10", *FORCE_1N_X])
        axis, force = "x", 1.0
    log = sim.fly(s, "lee")
    assert log.status[0].ok
    offset = force / LeeParams().position_gain[2]
    assert metrics.compute(log)["steady_state_error"][axis] == pytest.approx(offset, rel=0.01)


def test_lee_attitude_error_is_the_matrix_formula():
    """e_R = 1/2 vee(R_d^T R - R^T R_d), computed as 2 w_e v_e of the error quaternion."""
    rng = np.random.default_rng(1)
    e, e_d = (np.column_stack([rng.uniform(-1.5, 1.5, 20), rng.uniform(-1.4, 1.4, 20),
                               rng.uniform(-3.1, 3.1, 20)]) for _ in range(2))
    att = LeeAttitude(LeeParams().attitude_gain, LeeParams().angular_rate_gain,
                      (0.007, 0.007, 0.012), 20)
    att.set_target(controllers.Command(np.zeros(20), e_d, np.zeros((20, 3))))
    got = att.attitude_error(quat_from_euler(e))
    for i in range(20):
        r, r_d = _rot_zyx(*e[i]), _rot_zyx(*e_d[i])
        skew = 0.5 * (r_d.T @ r - r.T @ r_d)
        np.testing.assert_allclose(got[i], [skew[2, 1], skew[0, 2], skew[1, 0]], atol=1e-14)


def _rot_zyx(roll, pitch, yaw):
    """R = R_z(yaw) R_y(pitch) R_x(roll), the product of the three elementary rotations."""
    c, s = np.cos([roll, pitch, yaw]), np.sin([roll, pitch, yaw])
    about = [np.array([[1, 0, 0], [0, c[0], -s[0]], [0, s[0], c[0]]]),
             np.array([[c[1], 0, s[1]], [0, 1, 0], [-s[1], 0, c[1]]]),
             np.array([[c[2], -s[2], 0], [s[2], c[2], 0], [0, 0, 1]])]
    return about[2] @ about[1] @ about[0]


def test_lee_attitude_law_alone_is_its_second_order():
    """A 0.05 rad roll step at hover, ideal motors, the attitude law and mixer only:
    J phi'' = -k_R (phi - phi_d) - k_w phi', overdamped (poles -4.8, -23.8 1/s): no overshoot,
    2 % settling 0.86 s."""
    model = build_model()
    model.actuator_dynprm[:, 0] = 1e-6  # an ideal motor
    v = Vehicle.from_model(model)
    b = mjbatch.Batch(model, 1, nthread=1)
    b.reset(keyframe=model.key("hover").id)
    p = LeeParams()
    att = LeeAttitude(p.attitude_gain, p.angular_rate_gain, v.inertia_kgm2, 1)
    amp, dt = 0.05, 0.002
    att.set_target(controllers.Command(np.zeros(1), np.array([[amp, 0.0, 0.0]]),
                                       np.zeros((1, 3))))
    mixer = Mixer(v.geometry)
    roll = []
    for _ in range(int(2.0 / dt)):
        q = b.qpos[:, 3:7]
        roll.append(2 * np.arctan2(q[0, 1], q[0, 0]))  # pitch and yaw stay 0
        b.ctrl[:] = mixer.mix(np.array([v.mass_kg * G]), att.update(q, b.qvel[:, 3:6]))
        b.step(nstep=2)
    y = np.array(roll) / amp
    t = np.arange(len(y)) * dt
    overshoot, settling = step_response([p.attitude_gain[0]],
                                        [v.inertia_kgm2[0], p.angular_rate_gain[0],
                                         p.attitude_gain[0]])
    assert overshoot == 0.0 and settling == pytest.approx(0.86, abs=0.01)
    assert 100 * max(y.max() - 1, 0) < 0.5
    outside = np.flatnonzero(np.abs(y - 1) > 0.02)
    assert t[outside[-1] + 1] == pytest.approx(settling, rel=0.05)


# --- indi -----------------------------------------------------------------------------------


@pytest.mark.parametrize("axis, target", [(2, "[0, 0, 1.2]"), (0, "[0.2, 0, 1]")])
def test_indi_step_is_its_outer_pd(axis, target):
    """From hover, 0.2 m in z or in x: x'' = a_ref, so e'' + k_d e' + k_p e = 0 with the iPD's
    gains (z: 1.55 % overshoot, 1.30 s settling; x, overdamped: 0 %, 6.45 s); tolerances as
    the PD's (abs 1 %, rel 10 %)."""
    s = scenario.load("hover", [*HOVER_START, f"reference.target_m={target}",
                                "duration_s=10"])
    p = s.controller["indi"].params
    overshoot, settling = second_order(p.kp[axis], p.kd[axis])
    assert (overshoot, settling) == pytest.approx(
        {2: (1.55, 1.30), 0: (0.0, 6.45)}[axis], abs=0.01)
    m = metrics.compute(sim.fly(s, "indi"))
    name = "xyz"[axis]
    assert m["overshoot_pct"][name] == pytest.approx(overshoot, abs=1.0)
    assert m["settling_time_s"][name] == pytest.approx(settling, rel=0.10)


@pytest.mark.parametrize("name, case", [
    ("indi", "force"), ("indi", "payload"), ("pd", "force"), ("pd", "payload")])
def test_indi_removes_a_constant_unknown_force_where_the_pd_cannot(name, case):
    """1 N along x for the whole of a 20 s hover, or the payload scenario's 0.2 kg: INDI ends
    within 1 mm; the PD (same flights) sits off by what its gain needs to hold the force:
    x: g atan(F / (m g)) / k_p = 0.925 m (its tilt mapping asks g theta, the thrust gives
    g tan theta), z: g (m_true / m_nom - 1) / k_p = 0.913 m."""
    if case == "force":
        s = scenario.load("hover", [*HOVER_START, "duration_s=20", *FORCE_1N_X])
        axis, offset = "x", G * np.arctan(1.0 / (MASS_KG * G)) / 1.5
    else:
        s = scenario.load("payload")
        axis, offset = "z", -G * ((MASS_KG + 0.2) / MASS_KG - 1) / 3.0
    log = sim.fly(s, name)
    assert log.status[0].ok
    ss = metrics.compute(log)["steady_state_error"][axis]
    if name == "indi":
        assert abs(ss) < 1e-3
    else:
        assert ss == pytest.approx(offset, rel=0.01)


def test_indi_filter_is_the_prewarped_butterworth():
    """Unit gain at DC, 1/sqrt(2) at the cutoff (prewarped), a zero at Nyquist; at rest on its
    input it stays there."""
    dt, fc = 0.01, 5.0
    f = Butterworth2(fc, dt, 1)

    def gain(hz):
        z = np.exp(-1j * 2 * np.pi * hz * dt)
        return abs(f.b0 * (1 + 2 * z + z * z) / (1 + f.a1 * z + f.a2 * z * z))

    assert gain(0.0) == pytest.approx(1.0, abs=1e-14)
    assert gain(fc) == pytest.approx(1 / np.sqrt(2), abs=1e-12)
    assert gain(50.0) == pytest.approx(0.0, abs=1e-12)
    x = np.array([[0.3, -0.2, 9.81]])
    f.settle(x)
    for _ in range(5):
        np.testing.assert_allclose(f.update(x), x, rtol=1e-14)
    # and it is that filter: a unit step against the difference equation's own recursion
    f.settle(np.zeros((1, 3)))
    y = [f.update(np.ones((1, 3)))[0, 0] for _ in range(200)]
    assert max(y) - 1 == pytest.approx(0.043, abs=0.005)  # a Butterworth's 4.3 % overshoot
    assert y[-1] == pytest.approx(1.0, abs=1e-9)


def test_indi_cutoff_must_lie_below_nyquist():
    s = scenario.load("hover", ["controller.indi.filter_cutoff_hz=50"])  # checked when it flies
    with pytest.raises(scenario.ConfigError, match="filter_cutoff_hz"):
        scenario.flown(s, "indi")


# --- registered, with the contract checks in tests/test_controller_contract.py --------------


@pytest.mark.parametrize("name", BASELINES)
def test_registered_with_a_summary(name):
    assert name in controllers.BUILTIN
    assert controllers.summary(controllers.resolve(name))
