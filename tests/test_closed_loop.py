"""Closed-loop flights against theory: second-order step responses, the payload sag of the
notes, the iPD's lambda bounds, impulse rejection, determinism."""

import numpy as np
import pytest
from conftest import MASS_KG, G, z_step

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.outputs import metrics


def second_order(kp: float, kd: float) -> tuple[float, float]:
    """Overshoot (%) and 2 % settling time (s) of e'' + kd e' + kp e = 0 from rest (a step)."""
    wn, zeta = np.sqrt(kp), kd / (2 * np.sqrt(kp))
    t = np.arange(0.0, 20.0, 1e-4)
    wd = wn * np.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2)
                                      * np.sin(wd * t))
    outside = np.flatnonzero(np.abs(y - 1) > 0.02)
    return 100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), float(t[outside[-1] + 1])


def test_theory_matches_the_notes():
    assert second_order(3.0, 2.4) == pytest.approx((4.9, 3.4), abs=0.1)
    assert second_order(8.3, 4.6) == pytest.approx((1.5, 1.3), abs=0.1)


@pytest.fixture(scope="module")
def z_steps():
    s = z_step()
    return s, {c: metrics.compute(sim.fly(s, c)) for c in ("pd", "ipd")}


def test_pd_z_step_is_second_order(z_steps):
    s, m = z_steps
    gains = s.controller["pd"].params
    overshoot, settling = second_order(gains.kp[2], gains.kd[2])
    assert m["pd"]["overshoot_pct"]["z"] == pytest.approx(overshoot, abs=1.0)
    assert m["pd"]["settling_time_s"]["z"] == pytest.approx(settling, rel=0.10)


def test_ipd_z_step_is_the_ideal_loop_plus_lambda_lag(z_steps):
    s, m = z_steps
    gains = s.controller["ipd"].params
    _, settling = second_order(gains.kp[2], gains.kd[2])
    assert m["ipd"]["overshoot_pct"]["z"] < 3.0
    assert m["ipd"]["settling_time_s"]["z"] == pytest.approx(settling, rel=0.15)


@pytest.fixture(scope="module")
def payload_logs():
    s = scenario.load("payload")
    return s, {c: sim.fly(s, c) for c in ("pd", "ipd")}


def test_pd_sags_under_payload_as_the_notes_say(payload_logs):
    s, logs = payload_logs
    kp_z = s.controller["pd"].params.kp[2]
    sag = ((MASS_KG + s.payload.mass_kg) / s.limits.nominal_mass_kg - 1) * G / kp_z
    assert sag == pytest.approx(0.913, abs=0.001)
    ss = metrics.compute(logs["pd"])["steady_state_error"]["z"]
    assert -ss == pytest.approx(sag, rel=0.02)


def test_ipd_rejects_payload(payload_logs):
    _, logs = payload_logs
    ss = metrics.compute(logs["ipd"])["steady_state_error"]
    assert logs["ipd"].status[0].ok
    assert abs(ss["3d"]) < 0.01


def test_per_flight_payload_masses_in_one_batch():
    """Batch's per-flight model fields: one batch, payloads 0 and 0.2 kg, PD sags accordingly."""
    s = z_step(0.0, duration_s=12)
    log = sim.fly(s, "pd", n=2, payload_mass_kg=[0.0, 0.2])
    ss = [metrics.compute(log, i)["steady_state_error"]["z"] for i in range(2)]
    assert ss[0] == pytest.approx(0.0, abs=1e-3)
    assert -ss[1] == pytest.approx(0.913, rel=0.02)


def test_ipd_with_large_lambda_is_slower_but_converges():
    base = metrics.compute(sim.fly(z_step(), "ipd"))
    slow_log = sim.fly(z_step(extra=["controller.ipd.lam=[10, 10, 50]"]), "ipd")
    slow = metrics.compute(slow_log)
    assert slow_log.status[0].ok
    assert slow["settling_time_s"]["z"] > base["settling_time_s"]["z"]
    assert abs(slow["steady_state_error"]["z"]) < 1e-3


def test_ipd_with_lambda_below_half_the_input_gain_diverges():
    """a / lambda > 2 (notes): with a = 1/m = 1.4 per N, lambda_z = 0.5 gives r = 2.8."""
    a = 1.0 / MASS_KG
    lam = 0.5
    assert a / lam > 2
    log = sim.fly(z_step(extra=[f"controller.ipd.lam=[10, 10, {lam}]"]), "ipd")
    st = log.status[0]
    assert not st.ok and st.code in ("diverged", "flipped", "crashed")
    assert f"t = {st.t_s:.2f} s" in st.message
    assert metrics.compute(log)["rmse"]["3d"] is None
    assert np.isnan(log.pos[0, -1]).all()


@pytest.fixture(scope="module")
def hover_logs():
    # rotor drag off: these tests read the impulse alone in ext_force (the drag would add its
    # own small force at every sample)
    s = scenario.load("hover", ["aero.rotor_drag=false"])
    return s, {c: sim.fly(s, c) for c in ("pd", "ipd")}


def test_impulse_is_one_newton_second(hover_logs):
    s, logs = hover_logs
    d = s.disturbance[0]
    assert np.linalg.norm(d.force_n) * d.duration_s == pytest.approx(1.0)
    # the impulse shows in the log at exactly one sample (10 physics steps = one position tick)
    hit = np.flatnonzero(np.any(logs["pd"].ext_force[0] != 0, axis=1))
    assert logs["pd"].t[hit].tolist() == [pytest.approx(10.0)]


def test_both_recover_from_the_impulse_and_ipd_deviates_less(hover_logs):
    _, logs = hover_logs
    m = {c: metrics.compute(log) for c, log in logs.items()}
    for c in logs:
        assert logs[c].status[0].ok
        assert m[c]["recovery_time_s"]["3d"] is not None
    # The velocity change 1 N s / 0.716 kg shows in the true velocity just after the impulse.
    k = int(round(10.01 * 100))
    dv = logs["pd"].vel[0, k, 2] - logs["pd"].vel[0, k - 2, 2]
    assert dv == pytest.approx(-1.0 / MASS_KG, rel=0.1)
    assert m["ipd"]["disturbance_peak_m"]["3d"] < m["pd"]["disturbance_peak_m"]["3d"]


@pytest.mark.parametrize("ctrl", ["pd", "ipd"])
def test_same_scenario_and_seed_same_bits(ctrl):
    s = scenario.load("square", ["duration_s=4", "noise.position_std_m=0.01"], seed=7)
    a, b = sim.fly(s, ctrl), sim.fly(s, ctrl)
    for sig in a.all_signals:
        np.testing.assert_array_equal(getattr(a, sig.name), getattr(b, sig.name))
    c = sim.fly(scenario.load("square", ["duration_s=4", "noise.position_std_m=0.01"], seed=8),
                ctrl)
    assert not np.array_equal(a.pos, c.pos)


def test_a_short_impulse_between_ticks_is_applied_and_logged_whole():
    """50 N for one physics step (1 ms) at t = 2.003 s, inside a position period: the vehicle's
    momentum jumps by 0.05 N s, and the log's mean force over that period keeps the impulse."""
    # rotor drag off: the log's mean external force is then the impulse alone
    s = scenario.load("hover", ["start.on_floor=false", "start.position_m=[0, 0, 1]",
                                "aero.rotor_drag=false",
                                "disturbance=[{start_s = 2.003, duration_s = 0.001, "
                                "force_n = [50.0, 0.0, 0.0]}]", "duration_s=2.05"])
    log = sim.fly(s, "pd")
    impulse = (log.ext_force[0] * s.rates.pos_dt).sum(axis=0)
    np.testing.assert_allclose(impulse, [0.05, 0.0, 0.0], rtol=1e-12)
    assert np.flatnonzero(log.ext_force[0, :, 0]).tolist() == [200]
    dv = log.vel[0, 201, 0] - log.vel[0, 200, 0]
    assert dv == pytest.approx(0.05 / MASS_KG, rel=0.05)


def test_each_flight_of_a_batch_has_its_own_payload_event():
    s = z_step(0.0, duration_s=0.5)
    log = sim.fly(s, "pd", n=3, payload_mass_kg=[0.0, 0.1, 0.2])
    payload = [(e.flight, e.text) for e in log.events if e.kind == "payload"]
    assert payload == [(1, "payload 0.1 kg attached"), (2, "payload 0.2 kg attached")]
    assert [e.text for e in log.flight(2).events if e.kind == "payload"] == [
        "payload 0.2 kg attached"]


def test_a_flight_log_bigger_than_memory_is_refused_before_flying():
    from quadmfc.schema import ConfigError

    s = scenario.load("hover", ["duration_s=1e9"])
    with pytest.raises(ConfigError, match="GiB of flight log"):
        sim.fly(s, "pd")
