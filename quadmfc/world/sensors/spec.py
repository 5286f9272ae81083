"""The scenario's ``[sensors]`` table: one sub-table per measured signal, the same five effects
in each, in that signal's unit.

========================  ===========  ===========  ==========================================
sub-table                 signal       frame        read by (so sampled, and delayed, at)
========================  ===========  ===========  ==========================================
``sensors.position``      pos, m       world ENU    the position loop (``rates.position_hz``)
``sensors.velocity``      vel, m/s     world ENU    the position loop
``sensors.accelerometer`` specific     body         the position loop (the iPD's
                          force, m/s^2              ``accelerometer`` estimator)
``sensors.attitude``      quat, rad    body         the attitude loop (``rates.attitude_hz``);
                                                    the position loop sees its sample at t_k
``sensors.rates``         omega, rad/s body         the attitude loop, likewise
========================  ===========  ===========  ==========================================

Each sub-table (``<u>`` the signal's unit suffix: ``m``, ``mps``, ``mps2``, ``rad``, ``radps``):

- ``std_<u>``: white Gaussian noise, the std of each axis of each sample;
- ``bias_<u>``: a constant bias, per axis;
- ``random_walk_<u>_per_sqrt_s``: a bias that starts at 0 and walks, b(t_i) = b(t_{i-1}) +
  rate sqrt(dt) N(0, 1) per axis (dt the sampling period), so its variance is rate^2 t;
- ``delay_s``: the sample delivered at t_i is the one taken at t_i - delay (the first one
  until then); a whole number of the reading loop's periods, else a :class:`ConfigError`;
- ``dropout_prob``: the probability that a sample is lost; the reader then keeps the last
  value it got (the first sample is always delivered).

For the attitude, noise, bias and walk are a small rotation vector e (body axes, rad): the
measured attitude is q exp(e / 2) (Hamilton product, q the true body-to-world quaternion).
The ``[noise]`` table's keys are the white noise of the position, velocity and accelerometer
(kept for old scenario files, with their old draws); a signal's white noise is set in one of
the two places.
"""

import dataclasses
import math
from typing import Any

from quadmfc.schema import ConfigError, Variant, Vec3, non_negative, param
from quadmfc.world.sensors import GROUP

# (sub-table, unit suffix, unit in words, stream id): the stream id keys the signal's random
# streams, fixed so that configuring one signal never changes another's draws.
SIGNALS = (
    ("position", "m", "m", 1),
    ("velocity", "mps", "m/s", 2),
    ("accelerometer", "mps2", "m/s^2", 3),
    ("attitude", "rad", "rad", 4),
    ("rates", "radps", "rad/s", 5),
)
ATTITUDE_RATE = ("attitude", "rates")  # read by the attitude loop
# The [noise] key that is the same white noise as sensors.<signal>.std_<u>.
LEGACY_STD = {"position": "position_std_m", "velocity": "velocity_std_mps",
              "accelerometer": "accel_std_mps2"}


def _probability(v: float) -> bool:
    return 0.0 <= v < 1.0


def _signal_table(name: str, suffix: str, unit: str) -> type:
    fields = [
        (f"std_{suffix}", float, param(0.0, f"white noise std per axis, {unit}", non_negative,
                                       "a number >= 0")),
        (f"bias_{suffix}", Vec3, param((0.0, 0.0, 0.0), f"constant bias per axis, {unit}")),
        (f"random_walk_{suffix}_per_sqrt_s", float,
         param(0.0, f"random-walk bias rate, {unit}/sqrt(s) (variance rate^2 t)", non_negative,
               "a number >= 0")),
        ("delay_s", float, param(0.0, "delay, s (whole periods of the loop that reads it)",
                                 non_negative, "a time >= 0")),
        ("dropout_prob", float, param(0.0, "probability a sample is lost (the last one is "
                                      "held)", _probability, "a probability in [0, 1)")),
    ]
    cls = dataclasses.make_dataclass(name.capitalize() + "Sensor", fields, frozen=True)
    cls.__doc__ = f"The {name} sensor's effects, {unit}."
    cls.__module__ = __name__
    return cls


TABLES = {name: _signal_table(name, suffix, unit) for name, suffix, unit, _ in SIGNALS}
"""Each signal's sub-table class, by sub-table name."""
PositionSensor = TABLES["position"]
VelocitySensor = TABLES["velocity"]
AccelerometerSensor = TABLES["accelerometer"]
AttitudeSensor = TABLES["attitude"]
RatesSensor = TABLES["rates"]


@dataclasses.dataclass(frozen=True)
class Sensors:
    """Per-signal sensor effects (see :mod:`quadmfc.world.sensors.spec`)."""

    position: PositionSensor = param(PositionSensor(), "position (world), read at position_hz")
    velocity: VelocitySensor = param(VelocitySensor(), "velocity (world), read at position_hz")
    accelerometer: AccelerometerSensor = param(AccelerometerSensor(),
                                               "accelerometer (body), read at position_hz")
    attitude: AttitudeSensor = param(AttitudeSensor(), "attitude (body rotation vector), read "
                                     "at attitude_hz")
    rates: RatesSensor = param(RatesSensor(), "body-rate gyro (body), read at attitude_hz")
    effects: tuple[Variant, ...] = param(
        (), "more sensor effects, in order after the channels of the sub-tables above: each "
        "[[sensors.effects]] names its kind and params", variants=GROUP.variants(
            "a sensor effect: a built-in or entry-point name, package.module:Class, or "
            "path/file.py:Class"))


@dataclasses.dataclass(frozen=True)
class Effects:
    """One signal's effects in plain numbers: ``std``, ``bias`` (3,), ``walk`` (unit/sqrt(s)),
    ``delay_s``, ``dropout`` (probability)."""

    std: float
    bias: tuple[float, float, float]
    walk: float
    delay_s: float
    dropout: float

    @property
    def any(self) -> bool:
        return bool(self.std or any(self.bias) or self.walk or self.delay_s or self.dropout)


def effects(sensors: Any, name: str) -> Effects:
    """The effects of signal ``name`` (a sub-table of ``[sensors]``, or of a channels kind's
    params)."""
    table = getattr(sensors, name)
    suffix = next(s for n, s, _, _ in SIGNALS if n == name)
    return Effects(std=getattr(table, f"std_{suffix}"), bias=getattr(table, f"bias_{suffix}"),
                   walk=getattr(table, f"random_walk_{suffix}_per_sqrt_s"),
                   delay_s=table.delay_s, dropout=table.dropout_prob)


def delay_steps(delay_s: float, period_s: float) -> int | None:
    """``delay_s`` in whole periods, or None if it is not a whole number of them."""
    steps = delay_s / period_s
    return int(round(steps)) if math.isclose(steps, round(steps), abs_tol=1e-6) else None


def check(s: Any, source: str) -> None:
    """The constraints between ``[sensors]``, ``[noise]`` and ``[rates]``: delays representable
    at the rate of the loop that reads the signal and no longer than the flight; one white noise
    per signal."""
    r = s.rates
    for name, suffix, _, _ in SIGNALS:
        e = effects(s.sensors, name)
        fast = name in ATTITUDE_RATE
        period, rate, hz = ((r.attitude_dt, "attitude_hz", r.attitude_hz) if fast
                            else (r.position_dt, "position_hz", r.position_hz))
        if e.delay_s > s.duration_s:  # nothing would arrive (and 1e308 s is no whole period)
            raise ConfigError(source, f"sensors.{name}.delay_s",
                              f"got {e.delay_s:g}, expected at most the flight's duration, "
                              f"{s.duration_s:g} s")
        if delay_steps(e.delay_s, period) is None:
            raise ConfigError(source, f"sensors.{name}.delay_s",
                              f"got {e.delay_s:g}, expected a multiple of {period:g} s at "
                              f"{rate} = {hz} (the loop that reads it)")
        legacy = LEGACY_STD.get(name)
        if legacy and e.std and getattr(s.noise, legacy):
            raise ConfigError(source, f"sensors.{name}.std_{suffix}",
                              f"expected 0 when noise.{legacy} is set (the same white noise; "
                              "set one of them)")
