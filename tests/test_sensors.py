"""The [sensors] effects against closed forms: a bias moves the PD by minus the bias, a delay
shifts the measurement by exactly the delay, a random walk's variance grows as rate^2 t,
drop-outs hold the last value, seeds reproduce; bad delays are one-line errors."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import HOVER_START

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.outputs import metrics
from quadmfc.schema import ConfigError
from quadmfc.world.sensors import channels


def hover(extra=(), duration_s=15.0) -> scenario.Scenario:
    return scenario.load("hover", [*HOVER_START, f"duration_s={duration_s}", *extra])


def last_second_mean(log, name: str) -> np.ndarray:
    return getattr(log, name)[0, -100:].mean(axis=0)


@pytest.mark.parametrize("bias", [(0.0, 0.0, 0.05), (0.1, -0.05, 0.02)])
def test_position_bias_moves_the_pd_by_minus_the_bias(bias):
    """The PD holds the measured position on the reference: the truth is off by -bias, and the
    metrics (on the truth) say so."""
    log = sim.fly(hover([f"sensors.position.bias_m={list(bias)}"]), "pd")
    err = last_second_mean(log, "pos") - (0.0, 0.0, 1.0)
    np.testing.assert_allclose(err, -np.array(bias), atol=2e-3)
    ss = metrics.compute(log)["steady_state_error"]
    assert ss["z"] == pytest.approx(-bias[2], abs=1e-3)


def test_velocity_bias_moves_the_pd_by_kd_over_kp():
    """u = -(k_p e + k_d v_meas) = 0 with v_true = 0: e = -k_d b / k_p per axis."""
    b = np.array([0.02, 0.0, 0.05])
    s = hover([f"sensors.velocity.bias_mps={b.tolist()}"])
    g = s.controller["pd"].params
    err = last_second_mean(sim.fly(s, "pd"), "pos") - (0.0, 0.0, 1.0)
    np.testing.assert_allclose(err, -np.array(g.kd) * b / np.array(g.kp), atol=2e-3)


def test_roll_bias_moves_the_pd_sideways():
    """The attitude loop holds the measured roll on the desired one; hovering needs a true
    roll of 0, so the position loop asks roll_d = b: u_y = -g b, e_y = g b / k_p,y."""
    b = 0.01
    s = hover([f"sensors.attitude.bias_rad=[{b}, 0, 0]"])
    err = last_second_mean(sim.fly(s, "pd"), "pos")
    assert err[1] == pytest.approx(9.81 * b / s.controller["pd"].params.kp[1], rel=0.02)


@pytest.mark.parametrize("name, truth, key, delay_s", [
    ("meas_pos", "pos", "position", 0.03), ("meas_vel", "vel", "velocity", 0.01),
    ("meas_quat", "quat", "attitude", 0.02), ("meas_omega", "omega", "rates", 0.01),
])
def test_delay_shifts_the_measurement_bit_for_bit(name, truth, key, delay_s):
    log = sim.fly(hover([f"sensors.{key}.delay_s={delay_s}"], duration_s=3.0), "ipd")
    d = int(round(delay_s * log.scenario.rates.position_hz))
    meas, true = getattr(log, name)[0], getattr(log, truth)[0]
    np.testing.assert_array_equal(meas[d:], true[:-d])
    np.testing.assert_array_equal(meas[:d], np.repeat(true[:1], d, axis=0))


def test_attitude_rate_delay_is_in_attitude_ticks():
    """0.004 s is two attitude ticks: representable though not a position period; at the
    position ticks the measured attitude is the one of 4 ms before (between two samples)."""
    log = sim.fly(hover(["sensors.attitude.delay_s=0.004"], duration_s=2.0), "pd")
    assert not np.array_equal(log.meas_quat[0, 1:], log.quat[0, 1:])
    assert np.abs(log.meas_quat[0] - log.quat[0]).max() < 1e-3


def test_random_walk_variance_grows_as_rate_squared_t():
    """200 flights in one batch: the measured-minus-true position is the walk itself."""
    rate, n = 0.1, 200
    s = hover([f"sensors.position.random_walk_m_per_sqrt_s={rate}"], duration_s=2.0)
    log = sim.fly(s, "ipd", n=n, seeds=range(n))
    walk = log.meas_pos - log.pos  # (n, K, 3)
    t = log.t
    var = (walk**2).mean(axis=(0, 2))  # zero mean: mean square over flights and axes
    later = t >= 0.5
    np.testing.assert_allclose(var[later] / (rate**2 * t[later]), 1.0, atol=0.2)
    assert np.all(walk[:, 0] == 0.0)  # it starts at 0
    # the fit over time: slope of var against t
    slope = np.polyfit(t, var, 1)[0]
    assert slope == pytest.approx(rate**2, rel=0.1)


def test_dropouts_hold_the_last_value():
    p = 0.3
    s = hover(["sensors.position.std_m=0.01", f"sensors.position.dropout_prob={p}"],
              duration_s=20.0)
    log = sim.fly(s, "ipd")
    meas = log.meas_pos[0]
    held = np.all(meas[1:] == meas[:-1], axis=1)
    assert held.mean() == pytest.approx(p, abs=0.03)
    # a delivered sample is fresh: the noise never repeats a value otherwise
    assert not np.any(meas[1:][~held] == meas[:-1][~held])


ALL = ["sensors.position.std_m=0.01", "sensors.velocity.random_walk_mps_per_sqrt_s=0.01",
       "sensors.attitude.std_rad=0.002", "sensors.rates.dropout_prob=0.1",
       "sensors.accelerometer.std_mps2=0.1", "sensors.position.delay_s=0.02"]


def test_seeds_reproduce_in_a_batch_and_alone():
    s = hover(ALL, duration_s=2.0)
    batch = sim.fly(s, "ipd", n=3, seeds=[4, 5, 6])
    alone = sim.fly(s, "ipd", seeds=[5])
    again = sim.fly(s, "ipd", seeds=[5])
    for name in ("pos", "meas_pos", "meas_vel", "meas_quat", "meas_omega",
                 "meas_specific_force"):
        np.testing.assert_array_equal(getattr(batch, name)[1], getattr(alone, name)[0])
        np.testing.assert_array_equal(getattr(again, name)[0], getattr(alone, name)[0])
    assert not np.array_equal(batch.meas_pos[0], batch.meas_pos[1])


def test_one_effect_does_not_change_another_s_draws():
    """The position noise's draws are the same with or without other effects configured."""
    def position_noise(extra):
        s = hover(["sensors.position.std_m=0.01", *extra], duration_s=1.0)
        effect = channels.from_scenario([replace(s, seed=3), replace(s, seed=4)], 100)
        zero = np.zeros((2, 3))
        return np.stack([effect.channels["pos"](k, zero) for k in range(100)])

    base = position_noise([])
    assert np.array_equal(base, position_noise(["sensors.velocity.std_mps=0.1",
                                                "sensors.position.dropout_prob=0.0",
                                                "sensors.position.bias_m=[0, 0, 0]"]))
    assert base.std() == pytest.approx(0.01, rel=0.1)


def test_chunked_draws_are_one_stream():
    """Samples drawn CHUNK at a time are the generator's one stream: as if drawn at once."""
    draws = channels._Draws([7], 1, channels.WHITE, (3,))
    got = np.stack([draws.at(i)[0] for i in range(2 * channels.CHUNK + 3)])
    gen = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(1, channels.WHITE)))
    np.testing.assert_array_equal(got, gen.standard_normal((3 * channels.CHUNK, 3))[:len(got)])


def test_no_effect_no_attitude_stage():
    s = hover(duration_s=1.0)
    from quadmfc.world import sensors

    assert sensors.attitude_from_scenario([s], 100) == []
    assert sensors.from_scenario([s], 100) == []
    log = sim.fly(s, "pd")
    np.testing.assert_array_equal(log.meas_quat, log.quat)
    np.testing.assert_array_equal(log.meas_omega, log.omega)


@pytest.mark.parametrize("key, value, expect", [
    ("position", 0.015, "multiple of 0.01 s at position_hz = 100"),
    ("accelerometer", 0.005, "multiple of 0.01 s at position_hz = 100"),
    ("attitude", 0.003, "multiple of 0.002 s at attitude_hz = 500"),
    ("rates", 0.0101, "multiple of 0.002 s at attitude_hz = 500"),
])
def test_a_delay_that_cannot_be_represented_is_a_one_line_error(key, value, expect):
    with pytest.raises(ConfigError) as err:
        scenario.load("hover", [f"sensors.{key}.delay_s={value}"])
    text = str(err.value)
    assert "\n" not in text
    assert f"sensors.{key}.delay_s: got {value:g}, expected a {expect}" in text


def test_one_white_noise_per_signal():
    with pytest.raises(ConfigError, match="sensors.position.std_m: expected 0 when "
                                          "noise.position_std_m is set"):
        scenario.load("hover", ["noise.position_std_m=0.01", "sensors.position.std_m=0.01"])


def test_attitude_noise_is_a_rotation_of_the_given_size():
    q = np.tile([1.0, 0.0, 0.0, 0.0], (2000, 1))
    ch = channels.Channel(2000, range(2000), 4, 0.002, std=0.01,
                          combine=channels.quat_times_rotation)
    out = ch(0, q)
    np.testing.assert_allclose((out**2).sum(axis=1), 1.0, rtol=0, atol=1e-15)
    angle = 2 * np.arccos(np.clip(out[:, 0], -1, 1))
    # |e| of a 3-axis Gaussian of std 0.01: rms 0.01 sqrt(3)
    assert np.sqrt((angle**2).mean()) == pytest.approx(0.01 * np.sqrt(3), rel=0.05)


@pytest.mark.slow
def test_sensors_scenario_rmse_and_what_the_delay_costs():
    """RotorS's odometry noise on the square: both finite; the 20 ms delay costs the iPD
    (whose estimator differentiates the late velocity) about ten times its RMSE, the PD
    almost nothing."""
    s = scenario.load("sensors")
    prompt = scenario.load("sensors", ["sensors.position.delay_s=0", "sensors.velocity.delay_s=0"])
    rmse = {(c, late): metrics.compute(sim.fly(x, c))["rmse"]["3d"]
            for c in ("pd", "ipd") for late, x in ((True, s), (False, prompt))}
    assert all(v is not None and np.isfinite(v) for v in rmse.values())
    assert rmse["ipd", True] / rmse["ipd", False] > 5
    assert rmse["pd", True] == pytest.approx(rmse["pd", False], rel=0.1)
    assert rmse["ipd", True] < rmse["pd", True]
