"""Aerodynamics and wind against closed forms: RotorS's rotor drag at hover, the PD's offset in a
steady wind, no drag from axial motion, the Dryden spectra, a gust's integral, the cost of
holding the drag for a position period, and seeds bit for bit."""

import numpy as np
import pytest
from conftest import HOVER_START, K_F, MASS_KG, G

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.flight.vehicle import default
from quadmfc.outputs import metrics
from quadmfc.world.forces.aero import AirDrag
from quadmfc.world.forces.wind import Dryden, WindField, dryden_psd

C_D = 8.06428e-5  # RotorS rotor_drag_coefficient, N s^2/m
W_HOVER = float(np.sqrt(MASS_KG * G / 4 / K_F))  # 453.2 rad/s


class _Plant:
    """What a force model reads, at rest and level: hover thrust, velocity ``vel``."""

    def __init__(self, n, vel, rates=(0.0, 0.0, 0.0), thrust=MASS_KG * G / 4):
        self.qpos = np.tile([0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0], (n, 1))
        self.qvel = np.tile([*vel, *rates], (n, 1)).astype(float)
        self.act = np.full((n, 4), thrust)


def drag_model(n=1, wind=None):
    v = default()
    return AirDrag(n, v.geometry.positions_m, v.k_f, np.full(n, C_D), np.full(n, 1e-6),
                   wind=wind)


def test_hover_rotor_speed_is_the_notes():
    w_hover = W_HOVER
    assert w_hover == pytest.approx(453.2, abs=0.05)


@pytest.mark.parametrize("wind", [(2.0, 0.0, 0.0), (0.0, -3.0, 0.0), (1.0, 1.0, 0.0)])
def test_hover_drag_in_steady_wind_is_four_rotors_worth(wind):
    """At hover, level, in wind w: F = 4 c_d w_hover w downwind (notes: 0.146 w N)."""
    field = WindField(np.array([wind]), [])
    w = drag_model(wind=field).update(0.0, _Plant(1, (0.0, 0.0, 0.0)))
    expected = 4 * C_D * W_HOVER * np.array(wind)
    np.testing.assert_allclose(w.force[0], expected, rtol=1e-12, atol=1e-15)
    hover_drag = 4 * C_D * W_HOVER
    assert hover_drag == pytest.approx(0.146, abs=5e-4)
    # the rolling moment, a world-frame torque along the airspeed: -4 c_m w_hover (v - w);
    # the rotors' r x F cancel in the symmetric '+' layout
    np.testing.assert_allclose(w.torque[0], 4 * 1e-6 * W_HOVER * np.array(wind), rtol=1e-12,
                               atol=1e-15)


@pytest.mark.parametrize("vz", [-2.0, 0.5, 3.0])
def test_axial_motion_gives_no_rotor_drag(vz):
    """Along the rotor axis v_perp = 0 at every hub: no force, no torque."""
    w = drag_model().update(0.0, _Plant(1, (0.0, 0.0, vz)))
    assert np.all(w.force == 0.0) and np.all(w.torque == 0.0)


def test_yaw_rate_drags_each_hub_tangentially():
    """Spinning at r rad/s: hub i moves at r x r_i, drag opposes it, net force 0, yaw torque
    -c_d w sum |r_i|^2 r."""
    r = 2.0
    w = drag_model().update(0.0, _Plant(1, (0.0, 0.0, 0.0), rates=(0.0, 0.0, r)))
    np.testing.assert_allclose(w.force[0], 0.0, atol=1e-15)
    np.testing.assert_allclose(w.torque[0], [0.0, 0.0, -C_D * W_HOVER * 4 * 0.17**2 * r],
                               rtol=1e-12)


@pytest.fixture(scope="module")
def steady_wind_logs():
    s = scenario.load("hover", [*HOVER_START, "duration_s=20", "wind.steady_mps=[2, 0, 0]"])
    return s, {c: sim.fly(s, c) for c in ("pd", "ipd")}


def test_pd_sits_downwind_by_drag_over_kp(steady_wind_logs):
    """Steady x offset = 4 c_d w_hover w / (m k_p): 0.146 * 2 / (0.716 * 1.5) = 0.2722 m. The
    tilt into the wind (about 2.3 deg) turns 0.08 % of the drag out of x and the rolling moment
    tilts the vehicle a little; both well inside 1 %."""
    s, logs = steady_wind_logs
    kp = s.controller["pd"].params.kp[0]
    closed = 4 * C_D * W_HOVER * 2.0 / (MASS_KG * kp)
    assert closed == pytest.approx(0.2722, abs=1e-4)
    ss = metrics.compute(logs["pd"])["steady_state_error"]["x"]
    assert ss == pytest.approx(closed, rel=0.01)
    np.testing.assert_array_equal(logs["pd"].wind[0], np.tile([2.0, 0.0, 0.0], (2000, 1)))


def test_ipd_has_no_steady_offset_in_wind(steady_wind_logs):
    _, logs = steady_wind_logs
    assert abs(metrics.compute(logs["ipd"])["steady_state_error"]["x"]) < 1e-3


def test_dryden_spectra_and_variance_match_the_forms():
    """The generator alone (no flight): 2^16 samples at 500 Hz (131 s) of 32 flights, V = 1 m/s,
    the default scale lengths; Welch (Hann, 2^14 samples, half overlap: 7 segments a flight).
    The PSD averaged over 5 bands from 1 to 30 rad/s is within 10 % of the analytic forms
    (measured within 3.1 %); below 1 rad/s a 33 s segment's window leaks the u spectrum's
    power from its 0.13 rad/s corner upwards. The variance is within 10 % of sigma^2 (measured
    0.95, 0.94, 1.03: a 131 s run holds only 17 of the u axis's 7.8 s correlation times)."""
    n, dt, k = 32, 0.002, 2**16
    sigma, scale, speed = np.array([1.0, 0.7, 0.4]), np.array([7.84, 7.84, 1.0]), 1.0
    gen = Dryden(np.tile(sigma, (n, 1)), np.tile(scale, (n, 1)), np.full(n, speed), dt,
                 seeds=range(n))
    x = np.stack([gen.step() for _ in range(k)], axis=1)  # (n, k, 3)
    seg = 2**14
    win = np.hanning(seg)
    starts = range(0, k - seg + 1, seg // 2)
    spec = np.zeros((seg // 2 + 1, 3))
    for a in starts:
        chunk = x[:, a:a + seg] - x[:, a:a + seg].mean(axis=1, keepdims=True)
        f = np.fft.rfft(chunk * win[None, :, None], axis=1)
        spec += (np.abs(f) ** 2).mean(axis=0)
    # one-sided PSD over omega (rad/s): 2 |X|^2 dt / (sum win^2) / (2 pi)
    psd = spec / len(starts) * 2 * dt / (win**2).sum() / (2 * np.pi)
    omega = 2 * np.pi * np.fft.rfftfreq(seg, dt)
    edges = np.geomspace(1.0, 30.0, 6)
    for j in range(3):
        analytic = dryden_psd(omega, sigma[j], scale[j], speed, first_order=j == 0)
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            band = (omega >= lo) & (omega < hi)
            ratio = psd[band, j].mean() / analytic[band].mean()
            print(f"axis {j} {lo:5.2f}-{hi:5.2f} rad/s: measured / analytic = {ratio:.3f}")
            assert ratio == pytest.approx(1.0, abs=0.10), (j, lo, hi, ratio)
        print(f"axis {j} variance / sigma^2 = {x[..., j].var() / sigma[j] ** 2:.3f}")
        assert x[..., j].var() == pytest.approx(sigma[j] ** 2, rel=0.10)


@pytest.mark.parametrize("first_order", [True, False])
def test_dryden_forms_integrate_to_sigma_squared(first_order):
    omega = np.linspace(0.0, 2e4, 2_000_001)
    area = np.trapezoid(dryden_psd(omega, 0.5, 3.0, 2.0, first_order), omega)
    assert area == pytest.approx(0.25, rel=1e-3)


@pytest.mark.parametrize("duration_s", [2.0, 0.5])
def test_a_gust_integrates_to_peak_duration_over_two(duration_s):
    """Sampled at the attitude period (held), over its window and around it: the integral of
    peak / 2 (1 - cos) is peak * duration / 2 (the sampled cosine sums to zero over a period)."""
    peak = np.array([[5.0, 0.0, -1.0]])
    field = WindField(np.zeros((1, 3)), [(1.0, duration_s, peak)])
    dt = 0.002
    t = np.arange(int(round(4.0 / dt))) * dt
    w = np.array([field.velocity(float(x))[0] for x in t])
    np.testing.assert_allclose((w * dt).sum(axis=0), peak[0] * duration_s / 2, rtol=1e-9)
    assert np.all(w[t < 1.0] == 0) and np.all(w[t >= 1.0 + duration_s] == 0)
    assert np.abs(w[:, 0]).max() == pytest.approx(5.0, rel=1e-6)


def turbulent(extra=()):
    return scenario.load("hover", [*HOVER_START, "duration_s=2", "wind.steady_mps=[3, 0, 0]",
                                   "wind.turbulence.sigma_mps=[0.5, 0.5, 0.3]",
                                   "noise.position_std_m=0.01", *extra])


def test_turbulence_seeds_reproduce_bit_for_bit_in_a_batch_and_alone():
    s = turbulent()
    batch = sim.fly(s, "pd", n=3, seeds=[4, 5, 6])
    alone = sim.fly(s, "pd", seeds=[5])
    for sig in batch.signals:
        if not sig.shared:
            np.testing.assert_array_equal(getattr(batch, sig.name)[1],
                                          getattr(alone, sig.name)[0], err_msg=sig.name)
    assert not np.array_equal(batch.wind[0], batch.wind[1])
    np.testing.assert_array_equal(sim.fly(s, "pd", seeds=[5]).wind, alone.wind)


def test_turbulence_has_its_own_stream():
    """The measurement noise of a seed is the same with and without turbulence."""
    still = sim.fly(turbulent(["wind.turbulence.sigma_mps=[0, 0, 0]", "wind.steady_mps=[0,0,0]",
                               "aero.rotor_drag=false"]), "pd", seeds=[5])
    windy = sim.fly(turbulent(), "pd", seeds=[5])
    np.testing.assert_array_equal(still.meas_pos[0, 0] - still.pos[0, 0],
                                  windy.meas_pos[0, 0] - windy.pos[0, 0])


@pytest.mark.slow
def test_drag_held_for_a_position_period_against_every_physics_step():
    """The square in a 3 m/s wind, PD: what the drag does to the flight (drag on minus drag
    off) with the drag evaluated once per 10 ms position period and held (the default), against
    the same evaluated every physics step (1 kHz, with the attitude loop at 1 kHz too). The
    drag moves the vehicle by decimetres; holding it for 10 ms changes that by under 1 % of
    it."""
    base = ["duration_s=30", "wind.steady_mps=[3, 0, 0]", "rates.attitude_hz=1000"]
    effect = {}
    for rate in (0, 1000):
        on = sim.fly(scenario.load("square", [*base, f"aero.update_hz={rate}"]), "pd")
        off = sim.fly(scenario.load("square", [*base, "aero.rotor_drag=false"]), "pd")
        effect[rate] = on.pos[0] - off.pos[0]
    size = np.abs(effect[1000]).max()
    diff = np.abs(effect[0] - effect[1000]).max()
    assert size > 0.1  # the drag matters: about 0.4 m downwind
    assert diff < 0.01 * size, (diff, size)


def pd_gust_peak(b_n_per_mps: float, m_kg: float, kp: float, kd: float, peak_mps: float,
                 duration_s: float) -> float:
    """Largest |x| of the linear PD x loop under the drag b (w - x') of a 1-cos gust:
    x'' = -kp x - kd x' + b (w(t) - x') / m (semi-implicit Euler, 0.1 ms)."""
    dt, x, v, top = 1e-4, 0.0, 0.0, 0.0
    for k in range(int(round(5 * duration_s / dt))):
        t = k * dt
        w = peak_mps / 2 * (1 - np.cos(2 * np.pi * t / duration_s)) if t < duration_s else 0.0
        v += (-kp * x - kd * v + b_n_per_mps * (w - v) / m_kg) * dt
        x += v * dt
        top = max(top, abs(x))
    return top


@pytest.fixture(scope="module")
def gust_logs():
    s = scenario.load("gust")
    return s, {c: sim.fly(s, c) for c in s.controllers}


def test_gust_pd_peak_is_the_linear_loop_under_rotor_drag(gust_logs):
    """The PD's peak deviation during the 5 m/s, 2 s gust against the linear x loop driven by
    the hover drag 0.146 (w - x') N: 0.189 m predicted, within 5 % (measured 0.193 m: the tilt
    and the attitude loop's lag are what the linear loop leaves out)."""
    s, logs = gust_logs
    g = s.wind.gust[0]
    gains = s.controller["pd"].params
    bound = pd_gust_peak(4 * C_D * W_HOVER, MASS_KG, gains.kp[0], gains.kd[0], g.peak_mps[0],
                         g.duration_s)
    assert bound == pytest.approx(0.189, abs=1e-3)
    k = int(round(g.start_s * s.rates.position_hz))
    peak = np.abs(logs["pd"].error[0, k:]).max()
    assert peak == pytest.approx(bound, rel=0.05)
    assert np.abs(logs["pd"].error[0, :k]).max() < 1e-3  # nothing before the gust


def test_gust_both_recover_and_ipd_deviates_less(gust_logs):
    _, logs = gust_logs
    peaks = {}
    for c in ("pd", "ipd"):  # the paper's two; the baselines are in the README's table
        log = logs[c]
        assert log.status[0].ok
        e = np.linalg.norm(log.error[0], axis=1)
        peaks[c] = e[1000:].max()
        assert e[-100:].max() < 0.02  # back within 2 cm by the last second (8 s after)
    assert peaks["ipd"] < 0.1 * peaks["pd"]
    w = logs["pd"].wind[0, :, 0]
    assert w.max() == pytest.approx(5.0, rel=1e-3) and w[:1000].max() == 0.0


@pytest.mark.slow
def test_wind_square_both_fly_and_ipd_holds_closer():
    """The square in 3 m/s with light turbulence: both controllers fly it (finite RMSE) and the
    iPD's error along the wind over the last hold (the last second, the square closed) is
    smaller than the PD's, which sits downwind by 0.146 * 3 / (0.716 * 1.5) = 0.41 m in the
    steady wind (measured 0.44 m: the turbulence's u component, 7.8 s correlation time, adds
    its slow part; seed 0)."""
    s = scenario.load("wind")
    x_err = {}
    for c in s.controllers:
        log = sim.fly(s, c)
        assert log.status[0].ok, log.status[0].message
        assert np.isfinite(metrics.compute(log)["rmse"]["3d"])
        x_err[c] = log.error[0, -100:, 0].mean()
    assert x_err["pd"] == pytest.approx(0.41, abs=0.1)
    assert abs(x_err["ipd"]) < 0.1 * x_err["pd"]


def test_recording_draws_the_wind_at_the_vehicle(gust_logs, tmp_path):
    from test_recording import Recording, ns

    from quadmfc.outputs import recording

    _, logs = gust_logs
    log = logs["pd"]
    path = recording.write([log], tmp_path / "gust.rrd", title="gust")
    t, vec = Recording(path).rows("world/pd/wind", "Arrows3D:vectors")
    k = np.flatnonzero(np.any(log.wind[0] != 0, axis=1))
    # an arrow while the gust blows, then an empty one: gone as soon as it stops
    np.testing.assert_array_equal(t, ns(log.t[[*k, k[-1] + 1]]))
    np.testing.assert_allclose(np.array([r[0] for r in vec]),
                               np.vstack([log.wind[0, k], [[0, 0, 0]]])
                               * recording.ARROW_M_PER_MPS)
