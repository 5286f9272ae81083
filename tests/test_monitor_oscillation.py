"""The oscillation detector: on synthetic signals (sustained, growing, decaying, noise), through
the monitor's own ring and looks, and on the flights it was made for (the iPD's limit cycle)."""

import re

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.flight.attitude import AttitudeParams
from quadmfc.flight.monitor import OSC_RATE_HZ, OSC_WINDOW_S, Monitor, oscillation, peak_frequency
from quadmfc.outputs import metrics

DT = 1.0 / OSC_RATE_HZ
T = np.arange(int(OSC_WINDOW_S * OSC_RATE_HZ)) * DT  # one window, as the monitor looks at it


def window(signal) -> np.ndarray:
    """(S, 1) samples of ``signal(t)`` over one window."""
    return np.asarray(signal(T), dtype=float)[:, None]


@pytest.mark.parametrize("freq_hz", [0.9, 1.0, 1.5, 2.3, 5.0])
@pytest.mark.parametrize("kind", ["sine", "square", "growing"])
def test_a_sustained_or_growing_cycle_is_found_with_its_frequency(freq_hz, kind):
    wave = {"sine": lambda t: np.sin(2 * np.pi * freq_hz * t + 0.4),
            "square": lambda t: np.sign(np.sin(2 * np.pi * freq_hz * t + 0.4)),
            "growing": lambda t: np.exp(0.3 * t) * np.sin(2 * np.pi * freq_hz * t + 0.4)}[kind]
    x = window(wave)
    swing = oscillation(x, DT)
    assert swing.found[0]
    assert abs(swing.freq_hz[0] / freq_hz - 1) < 0.1  # the mean period, to a sample
    assert abs(peak_frequency(x[:, 0], DT, swing.freq_hz[0]) / freq_hz - 1) < 0.05


@pytest.mark.parametrize("decay_per_s", [0.15, 0.5, 2.0])
@pytest.mark.parametrize("freq_hz", [1.0, 3.0])
def test_a_decaying_oscillation_is_not_found(decay_per_s, freq_hz):
    """Even a slow decay (0.15 1/s: a damping ratio of 0.008 at 3 Hz) loses more than the
    allowed fifth of its amplitude over the window."""
    x = window(lambda t: np.exp(-decay_per_s * t) * np.sin(2 * np.pi * freq_hz * t))
    assert not oscillation(x, DT).found[0]


def test_noise_alone_is_not_found():
    """White noise, its running mean and a random walk, 500 windows of each."""
    rng = np.random.default_rng(7)
    white = rng.normal(size=(len(T) + 10, 500))
    smooth = np.cumsum(white, axis=0)
    smooth = (smooth[10:] - smooth[:-10]) / 10
    walk = np.cumsum(white[: len(T)], axis=0)
    for x in (white[: len(T)], smooth, walk):
        assert not oscillation(x, DT).found.any()


def test_small_swings_and_a_batch_do_not_change_the_answer():
    """Below its column's smallest amplitude a cycle is not reported, and each column's answer
    is the one it gets alone (the batch identity of the statuses)."""
    rng = np.random.default_rng(3)
    x = np.column_stack([np.sin(2 * np.pi * 1.5 * T), 0.01 * np.sin(2 * np.pi * 1.5 * T),
                         rng.normal(size=len(T)), np.exp(0.2 * T) * np.sin(2 * np.pi * 2 * T)])
    together = oscillation(x, DT, np.array([0.5, 0.5, 0.5, 0.5]))
    assert together.found.tolist() == [True, False, False, True]
    for j in range(4):
        alone = oscillation(x[:, j : j + 1], DT, 0.5)
        assert alone.found[0] == together.found[j] and alone.freq_hz[0] == together.freq_hz[j]


def feed(signals: np.ndarray, duration_s: float = 12.0, hz: int = 100) -> tuple:
    """Fly a monitor of len(signals) flights at rest in the air whose desired roll is
    ``signals[i](t)`` (rad); the final statuses and the events."""
    s = scenario.load("hover", ["start.on_floor=false", "start.position_m=[0, 0, 1]",
                                "disturbance=[]",
                                f"duration_s={duration_s}"])
    n, ticks = len(signals), int(duration_s * hz)
    mon = Monitor(s, n, rest_z=0.05, on_floor=False, reference=np.tile([0, 0, 1.0], (ticks, 1)))
    qpos, qvel = np.tile([0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0], (n, 1)), np.zeros((n, 6))
    attitude = np.zeros((n, 3))
    for k in range(ticks):
        attitude[:, 0] = [f(k / hz) for f in signals]
        mon.check(k, k / hz, qpos, qvel, np.zeros(n, bool), np.full(n, 7.0), attitude)
    return mon.final(duration_s), mon.events


def test_the_monitor_flags_a_sustained_roll_cycle_and_says_how():
    """A roll command banging between +-30 deg at 1.5 Hz from t = 2 s, a growing one, a decaying
    one, and noise: only the first two are flagged; the flight is not ended."""
    rng = np.random.default_rng(0)
    tilt = np.deg2rad(30.0)
    noise = rng.normal(0.0, 0.05, 1200)
    signals = [
        lambda t: tilt * np.sign(np.sin(2 * np.pi * 1.5 * (t - 2))) if t >= 2 else 0.0,
        lambda t: 0.01 * np.exp(0.3 * t) * np.sin(2 * np.pi * 2.0 * t),
        lambda t: 0.3 * np.exp(-0.4 * t) * np.sin(2 * np.pi * 2.0 * t),
        lambda t: noise[int(round(t * 100))],
    ]
    status, events = feed(signals)
    assert [st.code for st in status] == ["oscillating", "oscillating", "ok", "ok"]
    assert all(st.completed and st.t_s == 12.0 for st in status)
    msg = status[0].message
    began, freq, amp = (float(v) for v in re.search(
        r"from t = ([\d.]+) s .*roll command ([\d.]+) Hz, amplitude ([\d.]+) deg", msg).groups())
    # began: its first whole upward swing, so at most a period (and a sample) late
    assert 2.0 <= began <= 2.0 + 1 / 1.5 + DT and abs(freq / 1.5 - 1) < 0.05 and amp == 30.0
    assert "between its limits +-30 deg" in msg
    assert [e.flight for e in events if e.kind == "oscillating"] == [0, 1]


def test_a_batch_flags_the_flights_it_flags_alone():
    s = scenario.load("setpoint", ["duration_s=9"])
    both = sim.fly(s, "ipd", n=2, payload_mass_kg=[0.0, 1.0])
    for i, mass in enumerate([0.0, 1.0]):
        alone = sim.fly(s, "ipd", payload_mass_kg=[mass])
        assert both.status[i] == alone.status[0]
    assert [st.code for st in both.status] == ["oscillating", "ok"]


# --- the iPD's limit cycle, flown -------------------------------------------------------------

def cycle(log) -> tuple[str, float, float]:
    """The flagged signal, its frequency (Hz) and its amplitude of a flight's message."""
    st = log.status[0]
    assert st.code == "oscillating", st.message
    name, freq, amp = re.search(r": (\w+ \w+) ([\d.]+) Hz, amplitude ([\d.]+)", st.message).groups()
    return name, float(freq), float(amp)


@pytest.mark.slow
@pytest.mark.parametrize("tilt_deg", [30, 45])
def test_the_ipd_limit_cycle_period_is_four_tilt_limits_over_the_rate_limit(tilt_deg):
    """setpoint: the desired roll bangs between the tilt limits while the roll ramps between
    them at the attitude loop's rate limit: a period of 4 x tilt / rate (1.5 Hz, 1.0 Hz)."""
    log = sim.fly(scenario.load("setpoint", [f"limits.tilt_max_deg={tilt_deg}",
                                             "duration_s=10"]), "ipd")
    name, freq, amp = cycle(log)
    rate = AttitudeParams().max_rate_dps
    assert name == "roll command" and abs(freq / (rate / (4 * tilt_deg)) - 1) < 0.05
    assert amp == pytest.approx(tilt_deg, abs=0.1) and "between its limits" in log.status[0].message
    # the roll itself ramps at the rate limit in the middle of its swings (past the take-off)
    roll = log.euler[0, 500:, 0]
    roll_rate = np.abs(np.diff(roll)) * log.scenario.rates.position_hz
    middle = np.abs(roll[1:] + roll[:-1]) / 2 < np.deg2rad(tilt_deg) / 2
    assert np.median(roll_rate[middle]) == pytest.approx(np.deg2rad(rate), rel=0.02)
    assert metrics.compute(log)["rmse"]["3d"] is not None  # flagged, its metrics kept


@pytest.mark.slow
def test_the_ipd_square_at_500_hz_is_flagged():
    log = sim.fly(scenario.load("square", ["rates.position_hz=500", "duration_s=15"]), "ipd")
    name, freq, amp = cycle(log)
    assert name in ("roll command", "pitch command") and amp == pytest.approx(30.0, abs=0.1)
    assert abs(freq / 1.5 - 1) < 0.1


@pytest.mark.slow
@pytest.mark.parametrize("impulse_ns, cycles", [(0.1, False), (0.25, True)])
def test_a_lateral_kick_at_hover_enters_it_without_drag(impulse_ns, cycles):
    """From hover, rotor drag off: 0.25 N s sideways at t = 2 s starts the cycle, 0.1 N s does
    not (small signals are stable: it takes the tilt limit); with lambda_xy = 20 neither."""
    base = ["start.on_floor=false", "start.position_m=[0, 0, 1]", "aero.rotor_drag=false",
            "duration_s=10"]
    kick = [f"disturbance=[{{start_s = 2.0, duration_s = 0.01, "
            f"force_n = [{impulse_ns / 0.01}, 0.0, 0.0]}}]"]
    log = sim.fly(scenario.load("hover", base + kick), "ipd")
    if cycles:
        assert cycle(log)[0] == "pitch command"
        assert float(re.search(r"from t = ([\d.]+)", log.status[0].message).group(1)) >= 2.0
        calm = sim.fly(scenario.load("hover", base + kick + ["controller.ipd.lam=[20, 20, 5]"]),
                       "ipd")
        assert calm.status[0].ok, calm.status[0].message
    else:
        assert log.status[0].ok, log.status[0].message


@pytest.mark.slow
def test_lambda_xy_20_avoids_the_setpoint_cycle():
    log = sim.fly(scenario.load("setpoint", ["controller.ipd.lam=[20, 20, 5]",
                                             "duration_s=10"]), "ipd")
    assert log.status[0].ok, log.status[0].message


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hover", "payload", "square"])
@pytest.mark.parametrize("controller", ["pd", "pid", "lee"])
def test_the_model_based_controllers_fly_the_bundled_scenarios_unflagged(name, controller):
    st = sim.fly(scenario.load(name), controller).status[0]
    assert st.ok, st.message
