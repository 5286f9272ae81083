"""The monitor finds an oscillating attitude loop in the body rates, at the frequency the
attitude loop's theory predicts (quadmfc.studies.stability's sampled model: angle and rate loops
every attitude period, the motor lag on the torque, MuJoCo's 1 ms step), and leaves a
well-damped one alone."""

import re

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.flight.monitor import RATE_MIN_AMPLITUDE, Monitor
from quadmfc.flight.vehicle import default
from quadmfc.studies.stability import xy_axis

ATTITUDE_DT = 1 / 500  # the bundled attitude period, s
CRAZYFLIE_TAU = 0.045  # models/crazyflie.xml: up and down alike
HUMMINGBIRD_TAU = 0.5 * (default().tau_up_s + default().tau_down_s)  # the lag's describing mean
# hovering, then a 10 cm step along x: the pitch loop is excited, nothing else is
KICK = ["start.on_floor=false", "start.position_m=[0, 0, 1]", "disturbance=[]",
        "reference.target_m=[0.1, 0, 1]", "duration_s=8"]


def attitude_mode(tau: float, wn: float) -> tuple[float, float]:
    """(frequency Hz, growth rate 1/s) of the attitude loop's least damped pole pair."""
    phi, _ = xy_axis(tau, (wn, 1.0, ATTITUDE_DT)).sampled(ATTITUDE_DT)
    poles = np.linalg.eigvals(phi)
    poles = poles[np.abs(poles - 1.0) > 1e-6]  # the position and velocity's open integrators
    s = np.log(poles[np.argmax(np.abs(poles))]) / ATTITUDE_DT
    return abs(s.imag) / (2 * np.pi), s.real


@pytest.mark.parametrize("tau, critical_rps", [(CRAZYFLIE_TAU, 38.5), (HUMMINGBIRD_TAU, 78.1)])
def test_the_sampled_attitude_loop_goes_unstable_below_the_continuous_routh_bound(tau,
                                                                                 critical_rps):
    """Continuous, tau s^3 + s^2 + 2 zeta w_n s + w_n^2 is stable iff w_n < 2 zeta / tau (Routh),
    oscillating at w_n there (sampled, within 15 %); the 500 Hz attitude period and the 1 ms
    step's extra delay bring the bound down (Crazyflie 44.4 -> 38.5 rad/s, hummingbird
    106.7 -> 78.1 rad/s)."""
    below, above = (attitude_mode(tau, critical_rps + d)[1] for d in (-0.5, 0.5))
    assert below < 0 < above
    assert critical_rps < 2.0 / tau
    f_hz, _ = attitude_mode(tau, critical_rps)
    assert 0.85 < 2 * np.pi * f_hz / critical_rps < 1.15  # w_n itself, continuous


def rate_cycle(log) -> tuple[str, float, float]:
    """The flagged channel, its frequency (Hz) and amplitude (deg/s) of a flight's status."""
    st = log.status[0]
    assert st.code == "oscillating", st.message
    name, freq, amp = re.search(r": (\w+ \w+) ([\d.]+) Hz, amplitude ([\d.]+) deg/s \(the "
                                r"attitude loop; body rates sampled at 100 Hz\)",
                                st.message).groups()
    return name, float(freq), float(amp)


@pytest.mark.parametrize("name, tau, wn", [("crazyflie-hover", CRAZYFLIE_TAU, 38.0),
                                           ("hover", HUMMINGBIRD_TAU, 82.0)])
def test_a_barely_damped_or_unstable_attitude_loop_is_flagged_at_its_predicted_frequency(
        name, tau, wn):
    """Near the bound (damping ratio +0.003, decaying at 0.12 /s, and -0.012, growing at
    1.1 /s) the swing stays small and linear: its frequency is the theory's within 4 %, in the
    pitch rate (the x step pitches)."""
    log = sim.fly(scenario.load(name, [*KICK, f"attitude.roll_pitch_natural_freq_rps={wn}"]),
                  "pd")
    channel, freq, amp = rate_cycle(log)
    predicted, _ = attitude_mode(tau, wn)
    assert channel == "pitch rate" and abs(freq / predicted - 1) < 0.04, (freq, predicted)
    assert amp >= np.rad2deg(RATE_MIN_AMPLITUDE)


def test_the_crazyflie_at_45_rps_grows_into_a_saturated_limit_cycle_and_is_flagged():
    """The case that read ok: unstable (predicted 7.15 Hz, growing 1.5 /s), it grows into the
    rotors' limits, where the cycle slows (a saturation's describing function adds lag)."""
    s = scenario.load("crazyflie-hover", ["duration_s=14",
                                          "attitude.roll_pitch_natural_freq_rps=45"])
    predicted, growth = attitude_mode(CRAZYFLIE_TAU, 45.0)
    assert growth > 1.0
    channel, freq, amp = rate_cycle(sim.fly(s, "pd"))
    assert channel in ("roll rate", "pitch rate") and amp > 200
    assert 0.7 * predicted < freq < predicted


@pytest.mark.parametrize("name, wn", [("crazyflie-hover", 30.0), ("crazyflie-hover", 36.0),
                                      ("hover", 40.0)])
def test_a_damped_attitude_loop_is_not_flagged(name, wn):
    """The defaults (Crazyflie 30 rad/s: decays at 2.1 /s; hummingbird 40: 11.6 /s) and 36
    rad/s (0.6 /s) take the same kick and fly ok."""
    assert attitude_mode(CRAZYFLIE_TAU if name != "hover" else HUMMINGBIRD_TAU, wn)[1] < -0.5
    log = sim.fly(scenario.load(name, [*KICK, f"attitude.roll_pitch_natural_freq_rps={wn}"]),
                  "pd")
    assert log.status[0].ok, log.status[0].message


def feed_rates(rates, hz: int = 100, duration_s: float = 8.0):
    """Monitor a hover whose body rate p follows each function of ``rates`` (t s -> rad/s)."""
    s = scenario.load("hover", ["start.on_floor=false", "start.position_m=[0, 0, 1]",
                                f"rates.position_hz={hz}", f"duration_s={duration_s}"])
    n, ticks = len(rates), int(duration_s * hz)
    mon = Monitor(s, n, 0.05, False, reference=np.tile([0.0, 0.0, 1.0], (ticks, 1)))
    qpos = np.tile([0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0], (n, 1))
    qvel = np.zeros((n, 6))
    for k in range(ticks):
        qvel[:, 3] = [f(k / hz) for f in rates]
        mon.check(k, k / hz, qpos, qvel, np.zeros(n, bool), np.full(n, 7.0), np.zeros((n, 3)))
    return mon.final(duration_s)


def test_body_rate_cycles_are_found_up_to_a_quarter_of_the_sampling_rate_and_noise_is_not():
    """At 100 Hz: 7, 24 and 30 Hz sustained swings are found (30 Hz, past a quarter of the
    rate, warned as near what the samples resolve), a decaying one, one under the amplitude
    floor and noise are not."""
    rng = np.random.default_rng(1)
    noise = rng.normal(0.0, 1.0, 800)
    big = 3 * RATE_MIN_AMPLITUDE
    status = feed_rates([
        lambda t: big * np.sin(2 * np.pi * 7.0 * t),
        lambda t: big * np.sin(2 * np.pi * 24.0 * t),
        lambda t: big * np.sin(2 * np.pi * 30.0 * t),
        lambda t: big * np.exp(-1.0 * t) * np.sin(2 * np.pi * 7.0 * t),
        lambda t: 0.5 * RATE_MIN_AMPLITUDE * np.sin(2 * np.pi * 7.0 * t),
        lambda t: noise[int(round(t * 100))],
    ])
    assert [st.code for st in status] == ["oscillating"] * 3 + ["ok"] * 3
    for st, f_hz in zip(status[:3], (7.0, 24.0, 30.0), strict=True):
        freq = float(re.search(r"roll rate ([\d.]+) Hz", st.message).group(1))
        assert abs(freq / f_hz - 1) < 0.02, st.message
    assert ["may be an alias" in st.message for st in status[:3]] == [False, False, True]


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["pd", "pid", "indi"])
def test_the_crazyflies_rotor_fault_rings_its_attitude_loop_without_a_flag(controller):
    """The bundled scenario most likely to be newly flagged: rotor 0 losing 30 % kicks the
    Crazyflie's lightly damped attitude loop (30 rad/s: decays at 2.1 /s), which rings down in
    well under the 2 s window. (All 70 bundled flights keep their statuses and messages; the
    iPD's flags there are its position-loop cycle, and Lee flips.)"""
    st = sim.fly(scenario.load("crazyflie-motor-fault"), controller).status[0]
    assert st.ok, st.message
