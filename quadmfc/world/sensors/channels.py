"""The ``[sensors]`` effects at run time: one :class:`Channel` per measured signal.

A channel turns each sample of the true signal into what its reader gets: the true value taken
``delay`` samples earlier, with bias + random walk + white noise added (for the attitude: the
rotation exp(e / 2) applied on the right, e in body axes), then possibly lost, in which case the
reader keeps its last value. Every parameter is a per-flight array (n, ...), so one batch can
fly a population of sensors; :func:`from_scenario` gives every flight its own scenario's.

Random numbers: each flight has its own stream per signal and per effect (white, walk, drop-out),
``SeedSequence(seed, spawn_key=(signal, effect))`` for the ``[sensors]`` table and
``SeedSequence(seed, spawn_key=(signal, effect, stream))`` for the ``stream``-th
``[[sensors.effects]]`` entry, drawn :data:`CHUNK` samples at a time. A flight's draws therefore
depend only on its seed, not on its batch or on the other effects.

The ``[noise]`` table is another name for the position, velocity and accelerometer channels'
white noise, kept with its own stream so that old scenario files fly as before: its draws
come from ``default_rng(seed)``, all ticks of position, then velocity, then accelerometer,
and are added to the sample before the channel's delay (as the old separate effect did; the
``std_`` white noise is added after it: both are white, so either order gives the same
statistics). :func:`quadmfc.world.sensors.spec.check` refuses both set for one signal.
"""

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from quadmfc.contracts import Measurement
from quadmfc.flight.stacking import unstack
from quadmfc.schema import param
from quadmfc.world.sensors import ATTITUDE, POSITION, spec
from quadmfc.world.setup import WorldSetup

CHUNK = 500  # samples drawn at a time, per flight and stream
WHITE, WALK, DROP = 0, 1, 2  # effect ids of the random streams
# what the channel kernel gets for a term the channel lacks (quadmfc.world.kernels.add_channel)
_NONE, _NONE3, _NO_DELAY = np.empty((0, 0)), np.empty((0, 0, 0)), np.empty(0, dtype=np.int64)


def quat_times_rotation(q: np.ndarray, e: np.ndarray) -> np.ndarray:
    """q exp(e / 2): quaternions (n, 4) w x y z turned by rotation vectors e (n, 3), body axes,
    normalised."""
    angle = np.sqrt((e * e).sum(axis=1, keepdims=True))
    half = 0.5 * angle
    scale = np.where(angle > 0, np.sin(half) / np.where(angle > 0, angle, 1.0), 0.5)
    w2, v2 = np.cos(half), e * scale
    w1, v1 = q[:, :1], q[:, 1:]
    out = np.empty_like(q)
    out[:, :1] = w1 * w2 - (v1 * v2).sum(axis=1, keepdims=True)
    out[:, 1:] = w1 * v2 + w2 * v1 + np.cross(v1, v2)
    return out / np.sqrt((out * out).sum(axis=1, keepdims=True))


def _add(value: np.ndarray, e: np.ndarray) -> np.ndarray:
    return value + e


class _Draws:
    """Per-flight random samples of one stream, ``CHUNK`` at a time: ``at(i)`` (n, ...) is the
    i-th sample of each flight's own generator. ``walk``: the running sum of the samples before
    i (0 at i = 0) instead of the sample."""

    def __init__(self, seeds: Sequence[int], signal: int, effect: int, shape: tuple[int, ...],
                 uniform: bool = False, walk: bool = False, stream: int = 0):
        key = (signal, effect) if not stream else (signal, effect, stream)
        self._gens = [np.random.default_rng(np.random.SeedSequence(int(s), spawn_key=key))
                      for s in seeds]
        self._shape, self._uniform, self._walk = shape, uniform, walk
        self._start = -CHUNK
        self._block = np.empty(0)
        self._carry = np.zeros((len(seeds), *shape))

    def at(self, i: int) -> np.ndarray:
        j = i - self._start
        if j >= CHUNK:
            self._refill(i)
            j = i - self._start
        return self._block[:, j]

    def _refill(self, i: int) -> None:
        size = (CHUNK, *self._shape)
        block = np.stack([g.random(size) if self._uniform else g.standard_normal(size)
                          for g in self._gens])
        if self._walk:
            total = np.cumsum(block, axis=1)
            block, self._carry = self._carry[:, None] + total - block, self._carry + total[:, -1]
        self._block, self._start = block, i


class Channel:
    """One signal's sensor, called once per sample of its reader: ``channel(i, value)`` with
    ``i`` the sample index (0, 1, ...) and ``value`` the truth (n, m), returns the measurement.

    ``std``, ``walk`` (unit/sqrt(s)) and ``dropout`` are (n,) or scalars, ``bias`` (n, 3) or
    (3,), ``delay`` whole samples (n,) or a scalar, ``period_s`` the reader's sampling period.
    ``combine(value, e)`` applies the error e (n, 3) (default: adds it). ``legacy`` (n, K, 3):
    the ``[noise]`` table's pre-drawn white noise, added to sample i before the delay;
    ``stream`` the entry's random streams (0: the ``[sensors]`` table's).
    """

    def __init__(self, n: int, seeds: Sequence[int], signal: int, period_s: float, *, std=0.0,
                 bias=(0.0, 0.0, 0.0), walk=0.0, delay=0, dropout=0.0,
                 combine: Callable[[np.ndarray, np.ndarray], np.ndarray] = _add,
                 legacy: np.ndarray | None = None, stream: int = 0):
        def per_flight(x, shape=()) -> np.ndarray:
            return np.broadcast_to(np.asarray(x, dtype=float), (n, *shape)).copy()

        self._combine, self._legacy = combine, legacy
        # rows without error keep their value exactly: a rotation by zero still renormalises
        quiet = ((per_flight(std) == 0) & (per_flight(walk) == 0)
                 & (per_flight(bias, (3,)) == 0).all(axis=1))
        self._quiet = (quiet[:, None] if combine is not _add and quiet.any() and not quiet.all()
                       else None)
        self._bias = per_flight(bias, (3,)) if np.any(bias) else None
        self._std = per_flight(std)[:, None] if np.any(std) else None
        self._walk = (per_flight(walk)[:, None] * np.sqrt(period_s)) if np.any(walk) else None
        self._dropout = per_flight(dropout) if np.any(dropout) else None
        self._white_draws = (_Draws(seeds, signal, WHITE, (3,), stream=stream)
                             if self._std is not None else None)
        self._walk_draws = (_Draws(seeds, signal, WALK, (3,), walk=True, stream=stream)
                            if self._walk is not None else None)
        self._drop_draws = (_Draws(seeds, signal, DROP, (), uniform=True, stream=stream)
                            if self._dropout is not None else None)
        delay = np.broadcast_to(np.asarray(delay, dtype=int), (n,))
        self._delay = delay.copy() if delay.any() else None
        self._uniform_delay = int(delay[0]) if (delay == delay[0]).all() else None
        self._buffer: np.ndarray | None = None
        self._rows = np.arange(n)
        self._held: np.ndarray | None = None
        self._errors = self._numpy  # the delay and error; compiled, after compile()

    def compile(self) -> None:
        """The delay and the error of an additive channel compiled from now on
        (:func:`quadmfc.world.kernels.add_channel`: the same samples, bit for bit; the noise
        still drawn here, the same streams). A rotation (the attitude's combine) stays numpy:
        a compiled sin or cos may differ from numpy's by an ulp."""
        if self._combine is not _add or (self._delay is None and self._bias is None
                                         and self._walk is None and self._std is None):
            return
        from quadmfc.world import kernels

        self._kernel, self._errors = kernels.add_channel, self._compiled

    def __call__(self, i: int, value: np.ndarray) -> np.ndarray:
        if self._legacy is not None:
            value = value + self._legacy[:, i]
        value = self._errors(i, value)
        if self._drop_draws is not None:
            if self._held is not None:
                lost = self._drop_draws.at(i) < self._dropout
                value = np.where(lost[:, None], self._held, value)
            self._held = np.array(value)
        return value

    def _numpy(self, i: int, value: np.ndarray) -> np.ndarray:
        """The delayed value with its error (before the drop-out), numpy."""
        if self._delay is not None:
            value = self._delayed(i, value)
        e = self._bias
        if self._walk_draws is not None:
            w = self._walk * self._walk_draws.at(i)
            e = w if e is None else e + w
        if self._white_draws is not None:
            w = self._std * self._white_draws.at(i)
            e = w if e is None else e + w
        if e is not None:
            turned = self._combine(value, e)
            value = turned if self._quiet is None else np.where(self._quiet, value, turned)
        return value

    def _compiled(self, i: int, value: np.ndarray) -> np.ndarray:
        """What :meth:`_numpy` gives, in one compiled call (an additive channel)."""
        out = np.array(value, dtype=float)  # the kernel's in-place argument
        if self._delay is not None:
            self._ring(out)
        walk, white, none = self._walk_draws, self._white_draws, _NONE
        self._kernel(i, out, _NONE3 if self._buffer is None else self._buffer,
                     _NO_DELAY if self._delay is None else self._delay,
                     none if self._bias is None else self._bias,
                     none if walk is None else self._walk, none if walk is None else walk.at(i),
                     none if white is None else self._std, none if white is None else white.at(i))
        return out

    def _ring(self, value: np.ndarray) -> None:
        """The delay's ring of samples, made at the first (which it holds until there is
        one)."""
        if self._buffer is None:
            self._buffer = np.repeat(np.asarray(value, dtype=float)[None],
                                     int(self._delay.max()) + 1, axis=0)

    def _delayed(self, i: int, value: np.ndarray) -> np.ndarray:
        """The value ``delay`` samples ago (the first sample until there is one)."""
        self._ring(value)
        size = len(self._buffer)
        self._buffer[i % size] = value
        if self._uniform_delay is not None:
            return self._buffer[max(i - self._uniform_delay, 0) % size].copy()
        return self._buffer[np.maximum(i - self._delay, 0) % size, self._rows]


def _tables(names: Sequence[str], doc: str) -> type:
    """A frozen dataclass of the ``[sensors]`` sub-tables ``names``: a channels kind's
    ``Params``."""
    fields = [(name, spec.TABLES[name], param(spec.TABLES[name](), text))
              for name, text in ((f.name, f.metadata["doc"])
                                 for f in dataclasses.fields(spec.Sensors)) if name in names]
    cls = dataclasses.make_dataclass("".join(n.capitalize() for n in names[:1]) + "Channels",
                                     fields, frozen=True)
    cls.__module__, cls.__doc__ = __name__, doc
    return cls


# the Measurement field each position-rate signal replaces
_FIELDS = {"position": "pos", "velocity": "vel", "accelerometer": "specific_force"}
PositionChannels = _tables(tuple(_FIELDS), "The position-rate channels' effects: position, "
                           "velocity, accelerometer (as ``[sensors]``'s sub-tables).")
AttitudeChannels = _tables(spec.ATTITUDE_RATE, "The attitude-rate channels' effects: attitude, "
                           "rates (as ``[sensors]``'s sub-tables).")


class _Channels:
    """What the two channels kinds share: built from their sub-tables (``Params``) at the rate
    of the loop that reads them, or from channels made already (:meth:`of`)."""

    RATE: str
    NAMES: tuple[str, ...]
    SIGNALS = ()

    def __init__(self, params, setup: WorldSetup):
        r = setup.rates
        period = r.attitude_dt if self.RATE == ATTITUDE else r.position_dt
        self._set(_channels(unstack(params, setup.n), setup.seeds, self.NAMES, period, None,
                            setup.stream))

    @classmethod
    def of(cls, channels: dict[str, Channel]) -> "_Channels":
        """The effect of ``channels`` (by ``[sensors]`` sub-table name), made already."""
        out = cls.__new__(cls)
        out._set(channels)
        return out

    def _set(self, channels: dict[str, Channel]) -> None:
        raise NotImplementedError

    def compile(self) -> None:
        """Its additive channels compiled from now on (:meth:`Channel.compile`)."""
        for channel in self._all():
            channel.compile()

    def _all(self) -> list[Channel]:
        raise NotImplementedError


class PositionSensors(_Channels):
    """Kind ``position_channels`` (position rate): ``apply(k, meas)`` replaces the
    measurement's position, velocity and specific force by what their channels give at
    position tick ``k``."""

    RATE = POSITION
    Params = PositionChannels
    NAMES = tuple(_FIELDS)

    def _set(self, channels: dict[str, Channel]) -> None:
        self.channels = {_FIELDS[k]: ch for k, ch in channels.items()}

    def _all(self) -> list[Channel]:
        return list(self.channels.values())

    def apply(self, k: int, meas: Measurement) -> Measurement:
        return replace(meas, **{f: ch(k, getattr(meas, f)) for f, ch in self.channels.items()})


class AttitudeSensors(_Channels):
    """Kind ``attitude_channels`` (attitude rate): ``apply(i, quat (n,4), rates (n,3)) ->
    (quat, rates)`` at attitude tick ``i``, what the attitude loop (and, at t_k, the position
    loop) reads."""

    RATE = ATTITUDE
    Params = AttitudeChannels
    NAMES = spec.ATTITUDE_RATE

    def _set(self, channels: dict[str, Channel]) -> None:
        self.attitude, self.rates = channels.get("attitude"), channels.get("rates")

    def _all(self) -> list[Channel]:
        return [ch for ch in (self.attitude, self.rates) if ch is not None]

    def apply(self, i: int, quat: np.ndarray, rates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.attitude is not None:
            quat = self.attitude(i, quat)
        if self.rates is not None:
            rates = self.rates(i, rates)
        return quat, rates


def legacy_noise(noises: Sequence, seeds: Sequence[int], n_ticks: int) -> dict[str, np.ndarray]:
    """The ``[noise]`` tables' white noise by signal, (n, K, 3) each, one table per flight,
    drawn as it always was: per flight ``default_rng(seed)``, position, then velocity, then
    accelerometer, K ticks each (all three drawn when any is set, so each keeps its draws
    whatever the others' std); a signal no flight's table sets is left out."""
    stds = [{name: getattr(noise, key) for name, key in spec.LEGACY_STD.items()}
            for noise in noises]
    if not any(any(s.values()) for s in stds):
        return {}
    out: dict[str, list] = {name: [] for name in spec.LEGACY_STD}
    for seed, own in zip(seeds, stds, strict=True):
        rng = np.random.default_rng(seed)
        for name, std in own.items():
            out[name].append(rng.normal(0.0, std, (n_ticks, 3)))
    return {name: np.stack(a) for name, a in out.items() if any(s[name] for s in stds)}


def _channels(tables: Sequence, seeds: Sequence[int], names: Sequence[str], period_s: float,
              legacy: dict[str, np.ndarray] | None = None, stream: int = 0) -> dict:
    """A channel per signal of ``names`` that some flight has effects on, from ``tables`` (one
    per flight: its ``[sensors]`` table, or a channels kind's params), each flight with its own
    (zero for those without: their numbers are what they would be alone)."""
    legacy = legacy or {}
    out = {}
    for name, _, _, signal in spec.SIGNALS:
        if name not in names:
            continue
        per = [spec.effects(x, name) for x in tables]
        if not (any(e.any for e in per) or name in legacy):
            continue
        out[name] = Channel(
            len(seeds), seeds, signal, period_s, std=[e.std for e in per],
            bias=[e.bias for e in per], walk=[e.walk for e in per],
            delay=[spec.delay_steps(e.delay_s, period_s) for e in per],
            dropout=[e.dropout for e in per],
            combine=quat_times_rotation if name == "attitude" else _add,
            legacy=legacy.get(name), stream=stream,
        )
    return out


def from_scenario(flights: Sequence, n_ticks: int) -> PositionSensors | None:
    """The position-rate channels of ``flights`` (one scenario each: ``[sensors]`` and
    ``[noise]``), or None if none has any."""
    seeds = [f.seed for f in flights]
    found = _channels([f.sensors for f in flights], seeds, tuple(_FIELDS),
                      flights[0].rates.position_dt,
                      legacy_noise([f.noise for f in flights], seeds, n_ticks))
    return PositionSensors.of(found) if found else None


def attitude_from_scenario(flights: Sequence, n_ticks: int) -> AttitudeSensors | None:
    """The attitude-rate channels of ``flights`` (one scenario each), or None if none has
    any."""
    found = _channels([f.sensors for f in flights], [f.seed for f in flights],
                      spec.ATTITUDE_RATE, flights[0].rates.attitude_dt)
    return AttitudeSensors.of(found) if found else None
