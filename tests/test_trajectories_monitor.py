"""The oscillation flag on a moving reference: a swing the reference itself drives (a figure
eight's thrust, at the reference's harmonics) is not a limit cycle; one at another frequency
still is."""

import re

import numpy as np

import quadmfc
from quadmfc.flight import monitor, reference
from quadmfc.flight.vehicle import G


def test_the_demand_is_what_an_exact_tracker_commands():
    s = quadmfc.load("figure8")
    t = np.arange(0.0, 10.0, 0.01)
    traj = reference.sample(s.reference, np.zeros(3), t)
    d = reference.demand(traj, 0.716, G)
    # the thrust along body z, rotated by roll and pitch (ZYX, yaw 0), is m (a + g z)
    roll, pitch = d[:, 1], d[:, 2]
    z = np.stack([np.cos(roll) * np.sin(pitch), -np.sin(roll), np.cos(roll) * np.cos(pitch)], 1)
    np.testing.assert_allclose(d[:, :1] * z, 0.716 * (traj.acc + [0, 0, G]), atol=1e-12)


def test_a_figure_eight_s_thrust_swing_is_driven_not_a_limit_cycle():
    log = quadmfc.fly(quadmfc.load("figure8", ["duration_s=15"]), "indi")
    assert log.status[0].code == "ok"
    # the command does swing, sustained and regular: without the demand it would be flagged
    last = slice(1000, 1500, 4)  # 10..15 s at 25 Hz, as the monitor samples it
    thrust = log.data["thrust_cmd"][0, last, None]
    swing = monitor.oscillation(thrust, 0.04, monitor.OSC_MIN_AMPLITUDE[0])
    assert swing.found[0] and abs(swing.freq_hz[0] - 4 / 3.4) < 0.1  # the 4th harmonic


def test_a_limit_cycle_at_another_frequency_is_still_flagged():
    # the iPD's limit cycle on `setpoint` (1.45 Hz) while the reference's height wiggles at
    # 3 Hz: the reference swings, but not at the cycle's frequency
    target = np.array([-1.0, 1.0, 2.0])
    w = 2 * np.pi * 3.0

    def wiggle(t):
        k = np.stack([0 * t, 0 * t, np.sin(w * t)], 1)
        pos = target + 0.02 * k
        vel = 0.02 * w * np.stack([0 * t, 0 * t, np.cos(w * t)], 1)
        return pos, vel, -w**2 * (pos - target)

    s = quadmfc.with_reference(quadmfc.load("setpoint", ["duration_s=8"]), wiggle)
    log = quadmfc.fly(s, "ipd")
    status = log.status[0]
    assert status.code == "oscillating", status.message
    hz = float(re.search(r"command (\d+\.\d+) Hz", status.message).group(1))
    assert 1.3 < hz < 1.7  # 4 x 30 deg / 180 deg/s: 1.5 Hz, not the wiggle's 3 Hz
