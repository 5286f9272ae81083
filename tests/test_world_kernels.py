"""The world's compiled kernels (quadmfc.world.kernels) against their numpy twins: on random
inputs (batches of 1 and 37 flights, per-flight constants, NaN rows), bit for bit; and on
bundled flights, where the numba path must call them (no silent numpy) and fly the numpy
flight bit for bit."""

import numpy as np
import pytest

pytest.importorskip("numba")

from quadmfc import scenario  # noqa: E402
from quadmfc.flight import sim  # noqa: E402
from quadmfc.world import kernels  # noqa: E402
from quadmfc.world.forces.wind import Dryden, WindField  # noqa: E402
from quadmfc.world.sensors.channels import Channel, quat_times_rotation  # noqa: E402


def dryden(rng, n, seeds):
    """A Dryden generator of random per-flight intensities (some rows still), scale lengths
    and airspeeds."""
    sigma = rng.uniform(0.0, 2.0, (n, 3))
    sigma[:: 5] = 0.0
    return Dryden(sigma, rng.uniform(0.5, 300.0, (n, 3)), rng.uniform(0.1, 30.0, n),
                  float(rng.uniform(1e-3, 0.05)), seeds)


@pytest.mark.parametrize("n", [1, 37])
def test_dryden_step_is_numpys_bit_for_bit(n):
    """1100 samples (across a block of 1024 draws): the same samples, the same states."""
    rng = np.random.default_rng(n)
    seeds = rng.integers(0, 2**31, n).tolist()
    ref, got = (dryden(np.random.default_rng(n), n, seeds) for _ in range(2))
    got.compile()
    for _ in range(1100):
        assert np.array_equal(got.step(), ref.step())
    assert all(np.array_equal(getattr(got, k), getattr(ref, k)) for k in ("_zu", "_z1", "_z2"))


@pytest.mark.parametrize("n", [1, 37])
def test_add_turbulence_is_numpys_bit_for_bit(n):
    rng = np.random.default_rng(100 + n)
    base, uvw = rng.normal(0.0, 5.0, (n, 3)), rng.normal(0.0, 2.0, (n, 3))
    angle = rng.uniform(-np.pi, np.pi, n)
    u = np.stack([np.cos(angle), np.sin(angle), np.zeros(n)], axis=1)
    v = np.stack([-u[:, 1], u[:, 0], np.zeros(n)], axis=1)
    base[0, 1], uvw[-1, 2] = np.nan, np.inf
    want = base + u * uvw[:, 0:1] + v * uvw[:, 1:2]
    want[:, 2] += uvw[:, 2]
    out = np.empty((n, 3))
    kernels.add_turbulence(base, u, v, uvw, out)
    assert np.array_equal(out, want, equal_nan=True)


def test_wind_field_with_gusts_and_turbulence_is_numpys():
    """Steady + two gusts of per-flight starts + turbulence, sampled as the loop does (each
    time twice: the log's sample, then the drag's), compiled against numpy."""
    n = 5
    rng = np.random.default_rng(7)
    seeds = list(range(n))
    steady = rng.normal(0.0, 3.0, (n, 3))
    u = np.array([[1.0, 0.0, 0.0]] * n)
    gusts = [(rng.uniform(0.0, 0.3, n), rng.uniform(0.1, 0.4, n), rng.normal(0.0, 4.0, (n, 3))),
             (0.2, 0.5, rng.normal(0.0, 4.0, (n, 3)))]
    fields = [WindField(steady, gusts, dryden(np.random.default_rng(3), n, seeds), u)
              for _ in range(2)]
    fields[1].compile()
    for t in np.arange(0, 1.0, 0.01):
        for _ in range(2):
            assert np.array_equal(fields[1].velocity(t), fields[0].velocity(t))


@pytest.fixture
def counted(monkeypatch):
    """Calls of each world kernel while a flight flies (compile() reads them from the module)."""
    calls = {"dryden_step": 0, "add_turbulence": 0, "add_channel": 0}
    for name in calls:
        kernel = getattr(kernels, name)

        def wrapper(*args, name=name, kernel=kernel):
            calls[name] += 1
            return kernel(*args)

        monkeypatch.setattr(kernels, name, wrapper)
    return calls


WIND_DRAG = ('forces=[{kind="drag", steady_mps=[1.0, 2.0, 0.0], '
             'turbulence={severity="light"}}]')


@pytest.mark.parametrize("overrides", [[], [WIND_DRAG, "wind.turbulence.sigma_mps=[0,0,0]"]],
                         ids=["wind table", "drag kind"])
def test_bundled_wind_flies_the_kernels_and_numpys_flight(counted, overrides):
    """The bundled wind (its [wind] table, or the same air as a [[forces]] drag), two seeds, 1 s:
    the numba path calls the compiled kernels once per wind sample and flies the numpy flight,
    every logged array bit for bit."""
    s = scenario.load("wind", ["duration_s=1", *overrides])
    a = sim.fly(s, "ipd", n=2, seeds=[3, 4], engine="numba")
    assert counted["dryden_step"] == counted["add_turbulence"] == 100  # aero.update_hz: 100 Hz
    b = sim.fly(s, "ipd", n=2, seeds=[3, 4], engine="numpy")
    assert counted["dryden_step"] == 100
    assert a.engine == "numba"
    for key in b.data:
        assert np.array_equal(a.data[key], b.data[key], equal_nan=True), key
    assert np.abs(a.data["wind"]).max() > 0


CHANNELS = {  # the effects of an additive channel, per flight where they may differ
    "delay": dict(delay=3),
    "per-flight delay, bias": dict(delay=[0, 2, 5], bias=[[0.1, -0.0, 0.2]] * 3),
    "walk": dict(walk=0.3),
    "bias, walk, white, drop-out": dict(bias=(0.5, -1.0, 0.0), walk=[0.0, 0.2, 0.1],
                                       std=[0.1, 0.0, 0.3], dropout=0.2),
    "white, delay": dict(std=0.05, delay=[1, 1, 0]),
}


@pytest.mark.parametrize("effects", CHANNELS.values(), ids=CHANNELS)
def test_additive_channel_is_numpys_bit_for_bit(effects):
    """1100 samples of 3 flights (across the draws' blocks of 500), -0.0 and NaN in the truth:
    the compiled channel gives numpy's measurements, bit for bit."""
    seeds = [5, 6, 7]
    ref, got = (Channel(3, seeds, 2, 0.01, **effects) for _ in range(2))
    got.compile()
    rng = np.random.default_rng(1)
    for i in range(1100):
        value = rng.normal(0.0, 3.0, (3, 3))
        value[0, 1], value[2, 2] = -0.0, (np.nan if i % 7 == 0 else value[2, 2])
        assert np.array_equal(got(i, value), ref(i, value), equal_nan=True)


def test_a_rotation_channel_stays_numpy():
    """The attitude's rotation is not compiled (a compiled sin or cos may be an ulp off), and
    an effect-free channel has nothing to compile: both keep numpy's path."""
    channels = [Channel(1, [0], 4, 0.002, std=0.01, combine=quat_times_rotation),
                Channel(1, [0], 2, 0.01, dropout=0.1)]
    for ch in channels:
        ch.compile()
    q = np.array([[1.0, 0.0, 0.0, 0.0]])
    want = Channel(1, [0], 4, 0.002, std=0.01, combine=quat_times_rotation)(0, q)
    assert np.array_equal(channels[0](0, q), want)
    assert channels[1](0, np.ones((1, 3))) is not None


GYRO = ["sensors.rates.std_radps=0.01", "sensors.rates.bias_radps=[0.01, 0.0, -0.02]",
        "sensors.rates.delay_s=0.004", "sensors.attitude.std_rad=0.002",
        "sensors.accelerometer.random_walk_mps2_per_sqrt_s=0.05"]


def test_bundled_sensors_fly_the_kernel_and_numpys_flight(counted):
    """The bundled sensors (position and velocity noise, 20 ms late) with a noisy, biased,
    delayed gyro and a noisy attitude, two seeds, 1 s: the numba path calls the channel kernel
    for the position, velocity and accelerometer at each position tick and the gyro at each
    attitude tick, and flies the numpy flight, every logged array bit for bit."""
    s = scenario.load("sensors", ["duration_s=1", *GYRO])
    a = sim.fly(s, "ipd", n=2, seeds=[1, 2], engine="numba")
    assert counted["add_channel"] == 3 * 100 + 500
    b = sim.fly(s, "ipd", n=2, seeds=[1, 2], engine="numpy")
    assert counted["add_channel"] == 800 and a.engine == "numba"
    for key in b.data:
        assert np.array_equal(a.data[key], b.data[key], equal_nan=True), key
