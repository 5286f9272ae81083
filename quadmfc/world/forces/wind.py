"""The air's motion (``[wind]``): a steady wind, 1-cos gusts and Dryden turbulence, summed into
the wind velocity that the drag models subtract from the vehicle's velocity (airspeed = vehicle
velocity - wind, world ENU, m/s); and RotorS's wind *force* (``[wind.force]``), a force pushed
directly on the body as ``gazebo_wind_plugin`` does, for parity with RotorS scenarios.

Everything is per flight: the steady wind, the gusts' starts, durations and peaks, the
turbulence's intensities, scale lengths and airspeed floor, RotorS's wind force and directions
are (n, ...) arrays, each flight's own (the builders take one scenario per flight, see
:mod:`quadmfc.flight.population`).

Rates: the wind velocity is a function of time sampled ``aero.update_hz`` times a second (at
the start of an attitude tick, held until the next sample, like the drag it feeds); the loop
logs the sample of each position tick (signal ``wind``). The wind force is prescribed, so it
is applied exactly at physics-step resolution, as the scenario's pulses are.

Dryden turbulence (MIL-F-8785C / MIL-HDBK-1797, the low-altitude forms) is the output of the
shaping filters, with T = L / V,

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2   (w alike)

driven by unit white noise, whose one-sided power spectra over omega (rad/s) are
:func:`dryden_psd`: Phi_u = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u omega / V)^2) and
Phi_v = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v omega / V)^2) / (1 + (L_v omega / V)^2)^2; each
integrates to sigma^2. The filters are discretised exactly at that sampling period (the states'
transition matrix and the noise covariance that keeps the stationary covariance), and start
from their stationary distribution. u is along the steady wind's horizontal direction (world x
when there is none), v horizontal to its left, w up. V is the mean airspeed the forms are
written for; a hovering vehicle sees the frozen turbulence carried past it by the mean wind
(Taylor), so V = max(|steady wind|, ``turbulence.min_airspeed_mps``): the floor keeps the forms
finite in still air. The noise of each flight comes from its seed, on a stream of its own
(``SeedSequence(seed, spawn_key=(DRYDEN_STREAM,))``), so it changes neither the measurement
noise nor with the batch.

The low-altitude forms relate the scale lengths to the height h: L_w = h and L_u = L_v =
h / (0.177 + 0.000823 h)^1.2 (h in ft); the defaults are their values at the paper's 1 m
(below the 10 ft the handbook specifies them for: an extrapolation). MIL-HDBK-1797's
low-altitude model (:func:`low_altitude`) sets the intensities from the wind at 20 ft, W20
(``severity``: light 15 kt, moderate 30 kt, severe 45 kt, or ``w20_mps``), and both from the
height (``altitude_m``, evaluated at 10 ft below it, with a warning): sigma_w = 0.1 W20, so
the handbook's light turbulence has sigma_w = 0.77 m/s and, at 10 ft, sigma_u = sigma_v =
1.52 m/s.

Why above 400 lines: the steady wind, the gusts, the Dryden turbulence with the handbook's
intensities and scale lengths, and RotorS's wind force are the parts of one ``[wind]`` table,
validated and built together per flight; each is a class of its own here.
"""

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from quadmfc.flight.signals import XYZ, Signal
from quadmfc.flight.stacking import unstack
from quadmfc.schema import Vec3, all_non_negative, all_positive, non_negative, param, positive
from quadmfc.world.forces import Schedule, Wrench
from quadmfc.world.setup import WorldSetup

WIND = Signal("wind", "m/s", "wind velocity at the vehicle at t, world ENU (the drag sees the "
              "airspeed vel - wind; 0 in still air)", XYZ, fill=0.0)
"""The signal a model that moves the air logs (the drag's, :class:`WindField`'s sample)."""

DRYDEN_STREAM = 0xD12D  # the turbulence's spawn key: its own random stream per flight seed
_BLOCK = 1024  # attitude ticks of white noise drawn at a time per flight


@dataclass(frozen=True)
class Gust:
    """A 1-cos gust: w(t) = peak / 2 (1 - cos(2 pi (t - start) / duration)) on
    [start, start + duration), zero elsewhere; its integral is peak * duration / 2."""

    start_s: float = param(0.0, "when it starts, s", non_negative, "a time >= 0")
    duration_s: float = param(1.0, "how long, s", positive, "a positive duration")
    peak_mps: Vec3 = param((0.0, 0.0, 0.0), "peak wind velocity, m/s, world ENU")


FT_M = 0.3048  # a foot, m
KNOT_MPS = 1852.0 / 3600.0  # a knot, m/s
SEVERITY_W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}  # MIL-HDBK-1797
FLOOR_FT = 10.0  # the low-altitude model's lowest height
TOP_FT = 1000.0  # ... and its highest: above, the handbook's medium/high-altitude model
DEFAULT_SCALE_M = (7.84, 7.84, 1.0)  # the low-altitude forms at 1 m, below the floor: unclamped


class TurbulenceFloorWarning(UserWarning):
    """The handbook's model was asked below its 10 ft floor: it is evaluated at 10 ft."""


def low_altitude(w20_mps: float, altitude_m: float) -> tuple[Vec3, Vec3, bool]:
    """MIL-HDBK-1797's low-altitude Dryden intensities and scale lengths from the wind at 20 ft
    ``w20_mps`` and the height ``altitude_m`` (h, clamped to 10 ft): sigma_w = 0.1 W20,
    sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4, L_u = L_v = h / (0.177 + 0.000823
    h)^1.2 and L_w = h (h in ft; the forms of this module, MIL-F-8785C's notation: the
    handbook writes the v and w forms with 2 L_v and 2 L_w, its L_v and L_w being half of
    these, the same spectra). Returns (sigma_u, sigma_v, sigma_w) m/s, (L_u, L_v, L_w) m, and
    whether h was clamped."""
    h = max(altitude_m / FT_M, FLOOR_FT)
    base = 0.177 + 0.000823 * h
    sigma_w = 0.1 * w20_mps
    sigma_uv = sigma_w / base**0.4
    scale_uv = h / base**1.2 * FT_M
    return ((sigma_uv, sigma_uv, sigma_w), (scale_uv, scale_uv, h * FT_M),
            altitude_m / FT_M < FLOOR_FT)


@dataclass(frozen=True)
class Turbulence:
    """Dryden turbulence: the intensities and scale lengths as given (``sigma_mps``,
    ``scale_m``), or MIL-HDBK-1797's low-altitude model (:func:`low_altitude`) from a named
    ``severity`` or the wind at 20 ft ``w20_mps``, at ``altitude_m``."""

    sigma_mps: Vec3 = param((0.0, 0.0, 0.0), "Dryden intensities sigma_u, sigma_v, sigma_w "
                            "(along the wind, across it, up), m/s; 0: none (or from severity, "
                            "w20_mps)", all_non_negative, "3 numbers >= 0")
    scale_m: Vec3 = param(DEFAULT_SCALE_M, "Dryden scale lengths L_u, L_v, L_w, m (defaults: "
                          "the low-altitude forms at h = 1 m, below the handbook's 10 ft)",
                          all_positive, "3 positive numbers")
    severity: str = param("", "MIL-HDBK-1797 low altitude: light (W20 = 15 kt), moderate "
                          "(30 kt), severe (45 kt); sigmas and scale lengths from W20 and "
                          "altitude_m", choices=("", "light", "moderate", "severe"))
    w20_mps: float = param(0.0, "the wind at 20 ft (6.1 m) of the handbook's model, m/s (0: from "
                           "severity, or none)", non_negative, "a speed >= 0")
    altitude_m: float = param(1.0, "height h of the handbook's model, m (below 10 ft = 3.048 m "
                              "it is evaluated at 10 ft, with a warning)",
                              lambda v: 0 < v <= TOP_FT * FT_M,
                              f"a height in (0, {TOP_FT * FT_M:g}] m (the low-altitude model)")
    min_airspeed_mps: float = param(1.0, "floor of the mean airspeed V of the Dryden forms, m/s "
                                    "(V = max(|steady wind|, this))", positive,
                                    "a positive speed")

    @property
    def w20(self) -> float:
        """The handbook's W20, m/s: ``w20_mps``, else the severity's, else 0 (not used)."""
        return self.w20_mps or SEVERITY_W20_KT.get(self.severity, 0.0) * KNOT_MPS

    def resolved(self) -> tuple[Vec3, Vec3]:
        """The intensities (m/s) and scale lengths (m) that fly."""
        if self.w20 > 0:
            sigma, scale, _ = low_altitude(self.w20, self.altitude_m)
            return sigma, scale
        return self.sigma_mps, self.scale_m

    @property
    def active(self) -> bool:
        return any(self.resolved()[0])

    @property
    def source_key(self) -> str:
        """The key that sets the intensities, for messages."""
        if self.w20_mps:
            return "wind.turbulence.w20_mps"
        return "wind.turbulence.severity" if self.severity else "wind.turbulence.sigma_mps"

    def problem(self) -> tuple[str, str] | None:
        """(key, message) for keys that contradict each other, else None; a height below the
        handbook's floor is warned of (:class:`TurbulenceFloorWarning`)."""
        if self.severity and self.w20_mps:
            return "w20_mps", (f"got w20_mps = {self.w20_mps:g} and severity = "
                               f"{self.severity!r}, expected one of them")
        if self.w20 > 0:
            if any(self.sigma_mps):
                return "sigma_mps", (f"got sigma_mps with {self.source_key.split('.')[-1]}, "
                                     "expected the sigmas or the handbook's model, not both")
            if self.scale_m != DEFAULT_SCALE_M:
                return "scale_m", ("got scale_m with the handbook's model, which sets them "
                                   "from altitude_m")
            if self.altitude_m / FT_M < FLOOR_FT:
                warnings.warn(TurbulenceFloorWarning(
                    f"wind.turbulence.altitude_m: {self.altitude_m:g} m is below MIL-HDBK-1797's "
                    f"10 ft ({FLOOR_FT * FT_M:.3f} m) floor of the low-altitude model: it is "
                    "evaluated at 10 ft"), stacklevel=1)  # one place: said once
        return None


@dataclass(frozen=True)
class WindForce:
    """RotorS's ``gazebo_wind_plugin``: a constant force ``mean_n`` along ``direction`` and,
    over [gust_start_s, gust_start_s + gust_duration_s), a further ``gust_n`` along
    ``gust_direction``, on the body's centre of mass, world frame (directions normalised)."""

    mean_n: float = param(0.0, "constant wind force, N (RotorS windForceMean)")
    direction: Vec3 = param((1.0, 0.0, 0.0), "its direction, world ENU (windDirection)")
    gust_n: float = param(0.0, "gust force, N (windGustForceMean)")
    gust_direction: Vec3 = param((0.0, 1.0, 0.0), "its direction, world ENU "
                                 "(windGustDirection)")
    gust_start_s: float = param(10.0, "gust start, s (windGustStart)", non_negative, "a time >= 0")
    gust_duration_s: float = param(
        0.0, "gust duration, s (windGustDuration)", non_negative, "a duration >= 0")


@dataclass(frozen=True)
class Wind:
    """The air's velocity, world ENU, seen by the drag models (airspeed = velocity - wind):
    steady + gusts + turbulence; and RotorS's wind force, pushed on the body directly."""

    steady_mps: Vec3 = param((0.0, 0.0, 0.0), "steady wind velocity, m/s, world ENU")
    gust: tuple[Gust, ...] = param((), "1-cos gusts")
    turbulence: Turbulence = param(Turbulence(), "Dryden turbulence")
    force: WindForce = param(WindForce(), "RotorS-style wind force on the body")

    @property
    def moves_air(self) -> bool:
        return (any(self.steady_mps) or any(any(g.peak_mps) for g in self.gust)
                or self.turbulence.active)


def dryden_psd(omega: np.ndarray, sigma: float, scale_m: float, airspeed_mps: float,
               first_order: bool) -> np.ndarray:
    """The Dryden one-sided power spectrum over omega >= 0 (rad/s), (m/s)^2 per rad/s: the u
    form (``first_order``) or the v/w form; each integrates to sigma^2."""
    x = scale_m * np.asarray(omega) / airspeed_mps
    k = scale_m / (np.pi * airspeed_mps)
    if first_order:
        return sigma**2 * 2 * k / (1 + x**2)
    return sigma**2 * k * (1 + 3 * x**2) / (1 + x**2) ** 2


class Dryden:
    """Turbulence for n flights, one sample per call of :meth:`step` (every ``dt_s``): (n, 3)
    in the u, v, w axes, m/s. ``sigma_mps`` and ``scale_m`` are (n, 3), ``airspeed_mps`` (n,).

    States per flight: z_u (the u filter, an exact Ornstein-Uhlenbeck step) and, for v and w,
    the pair z1 = n / (1 + T s), z2 = z1 / (1 + T s) of unit-variance stationary noise
    (covariance P = [[1, 1/2], [1/2, 1/2]]), whose output sigma / sqrt(2) (sqrt(3) z1 +
    (1 - sqrt(3)) z2) has the transfer function (1 + sqrt(3) T s) / (1 + T s)^2 and variance
    sigma^2. The per-flight constants are made with ``math`` one flight at a time, so a flight's
    numbers never depend on its batch.
    """

    def __init__(self, sigma_mps: np.ndarray, scale_m: np.ndarray, airspeed_mps: np.ndarray,
                 dt_s: float, seeds: Sequence[int]):
        n = len(seeds)
        self.sigma = np.broadcast_to(np.asarray(sigma_mps, dtype=float), (n, 3)).copy()
        scale = np.broadcast_to(np.asarray(scale_m, dtype=float), (n, 3))
        speed = np.broadcast_to(np.asarray(airspeed_mps, dtype=float), (n,))
        # per flight and axis: e = exp(-dt/T), r = dt/T
        e = np.empty((n, 3))
        r = np.empty((n, 3))
        for i in range(n):
            for j in range(3):
                r[i, j] = dt_s * float(speed[i]) / float(scale[i, j])
                e[i, j] = math.exp(-r[i, j])
        self._e = e
        self._gain_u = np.sqrt(1.0 - e[:, 0] ** 2)
        # v, w: transition e [[1, 0], [r, 1]]; noise covariance Q = P - Phi P Phi^T, Cholesky L
        ev, rv = e[:, 1:], r[:, 1:]
        q11 = 1.0 - ev**2
        q12 = 0.5 - ev**2 * (rv + 0.5)
        q22 = 0.5 - ev**2 * (rv**2 + rv + 0.5)
        self._l11 = np.sqrt(q11)
        self._l21 = q12 / self._l11
        self._l22 = np.sqrt(np.maximum(q22 - self._l21**2, 0.0))
        self._er = ev * rv
        self._out = self.sigma[:, 1:] / math.sqrt(2.0)
        self._rngs = [np.random.default_rng(np.random.SeedSequence(int(s),
                                                                   spawn_key=(DRYDEN_STREAM,)))
                      for s in seeds]
        self._noise = np.empty((n, 0, 5))
        self._at = 0
        first = self._draw()
        self._zu = first[:, 0].copy()  # stationary start: z_u ~ N(0, 1), (z1, z2) ~ N(0, P)
        self._z1 = first[:, 1:3].copy()
        self._z2 = 0.5 * first[:, 1:3] + 0.5 * first[:, 3:5]
        self._kernel = None  # the compiled step, after compile()

    def compile(self) -> None:
        """Step compiled from now on (:func:`quadmfc.world.kernels.dryden_step`: the same
        samples and states, bit for bit; the noise still drawn here, the same stream)."""
        from quadmfc.world import kernels

        self._kernel = kernels.dryden_step
        self._consts = tuple(np.ascontiguousarray(x) for x in (
            self.sigma, self._out, self._e, self._gain_u, self._l11, self._l21, self._l22,
            self._er))

    def _draw(self) -> np.ndarray:
        """The next tick's 5 unit normals per flight (u; v1, w1; v2, w2), drawn in blocks."""
        if self._at == self._noise.shape[1]:
            self._noise = np.stack([g.standard_normal((_BLOCK, 5)) for g in self._rngs])
            self._at = 0
        out = self._noise[:, self._at]
        self._at += 1
        return out

    def step(self) -> np.ndarray:
        """The turbulence now (n, 3), u, v, w; then advance one period."""
        out = np.empty((len(self._zu), 3))
        if self._kernel is not None:  # the states advance in place
            self._kernel(self._draw(), self._zu, self._z1, self._z2, *self._consts, out)
            return out
        out[:, 0] = self.sigma[:, 0] * self._zu
        out[:, 1:] = self._out * (math.sqrt(3.0) * self._z1 + (1.0 - math.sqrt(3.0)) * self._z2)
        nz = self._draw()
        e = self._e
        self._zu = e[:, 0] * self._zu + self._gain_u * nz[:, 0]
        z1 = self._z1
        self._z1 = e[:, 1:] * z1 + self._l11 * nz[:, 1:3]
        self._z2 = self._er * z1 + e[:, 1:] * self._z2 + self._l21 * nz[:, 1:3] \
            + self._l22 * nz[:, 3:5]
        return out


class WindField:
    """The wind velocity (n, 3), m/s, world ENU, of n flights: ``steady_mps`` (n, 3), gusts
    as (start_s, duration_s, peak_mps (n, 3)), start and duration scalars or (n,) (each
    flight's own), and turbulence (a :class:`Dryden` and its u axis per flight, (n, 3) unit
    horizontal vectors). :meth:`velocity` is asked once per attitude tick with a non-decreasing
    time; asking the same time again gives the same sample (the loop logs the sample the drag
    uses)."""

    def __init__(self, steady_mps: np.ndarray, gusts: Sequence[tuple[float, float, np.ndarray]],
                 turbulence: Dryden | None = None, u_axis: np.ndarray | None = None):
        self.steady = np.asarray(steady_mps, dtype=float)
        self.gusts = [_Gust(a, d, p) for a, d, p in gusts]
        self.turbulence = turbulence
        if turbulence is not None:
            u = np.asarray(u_axis, dtype=float)
            self._u = u
            self._v = np.stack([-u[:, 1], u[:, 0], np.zeros(len(u))], axis=1)
        self._t: float | None = None
        self._now = self.steady
        self._turn = None  # the compiled turn of the turbulence into the world, after compile()

    def compile(self) -> None:
        """The turbulence compiled from now on (:meth:`Dryden.compile`,
        :func:`quadmfc.world.kernels.add_turbulence`: the same wind, bit for bit)."""
        if self.turbulence is None:
            return
        from quadmfc.world import kernels

        self.turbulence.compile()
        if self.steady.shape == self._u.shape:  # (n, 3), as the scenario's builder makes it
            self.steady = np.array(self.steady)  # writable, as the kernel's signature takes
            self._turn = kernels.add_turbulence

    def velocity(self, t: float) -> np.ndarray:
        if t == self._t:
            return self._now
        w = self.steady
        for gust in self.gusts:
            shape = gust.shape(t)
            if shape is not None:
                w = w + gust.peak * shape
        if self.turbulence is not None:
            uvw = self.turbulence.step()
            if self._turn is not None:
                out = np.empty_like(self._u)
                self._turn(w, self._u, self._v, uvw, out)
                w = out
            else:
                w = w + self._u * uvw[:, 0:1] + self._v * uvw[:, 1:2]
                w[:, 2] += uvw[:, 2]
        self._t, self._now = t, w
        return w

    def sample(self, t: float) -> dict[str, np.ndarray]:
        """What the loop logs at position tick t: the signal ``wind``."""
        return {"wind": self.velocity(t)}


class _Gust:
    """One 1-cos gust of n flights: ``peak`` (n, 3) m/s; ``start_s`` and ``duration_s`` one
    value, or (n,) when the flights' differ. The shape 1/2 (1 - cos(2 pi (t - start) /
    duration)) is computed with ``math`` once per distinct (start, duration), so a flight's
    wind is the same number in any batch."""

    def __init__(self, start_s, duration_s, peak_mps: np.ndarray):
        self.peak = np.asarray(peak_mps, dtype=float)
        starts = np.broadcast_to(np.asarray(start_s, dtype=float), (len(self.peak),))
        durations = np.broadcast_to(np.asarray(duration_s, dtype=float), (len(self.peak),))
        pairs = np.stack([starts, durations], axis=1)
        self._pairs, self._which = np.unique(pairs, axis=0, return_inverse=True)
        self._which = self._which.reshape(-1)
        self._first = float(self._pairs[:, 0].min())
        self._end = float((self._pairs[:, 0] + self._pairs[:, 1]).max())

    def shape(self, t: float) -> float | np.ndarray | None:
        """The gust's factor at ``t``: a number for all flights, (n, 1) per flight, or None
        where no flight's gust blows."""
        if not self._first <= t < self._end:
            return None
        values = [0.5 * (1.0 - math.cos(2.0 * math.pi * (t - a) / d)) if a <= t < a + d
                  else 0.0 for a, d in self._pairs]
        if len(values) == 1:
            return values[0]
        return np.array(values)[self._which][:, None]


def _steady(flights: Sequence) -> np.ndarray:
    return np.array([f.wind.steady_mps for f in flights], dtype=float)


def field_from_scenario(flights: Sequence) -> WindField | None:
    """The wind field of ``flights`` (one scenario each: their own steady wind, gusts and
    turbulence; None: still air for all)."""
    if not any(f.wind.moves_air for f in flights):
        return None
    steady = _steady(flights)
    gusts = [(np.array([f.wind.gust[j].start_s for f in flights]),
              np.array([f.wind.gust[j].duration_s for f in flights]),
              np.array([f.wind.gust[j].peak_mps for f in flights], dtype=float))
             for j in range(len(flights[0].wind.gust))]
    resolved = [f.wind.turbulence.resolved() for f in flights]  # (sigma, scale) each
    if not any(any(sigma) for sigma, _ in resolved):
        return WindField(steady, gusts)
    horizontal = [math.hypot(float(x), float(y)) for x, y in steady[:, :2]]
    u_axis = np.array([[x / h, y / h, 0.0] if h > 0 else [1.0, 0.0, 0.0]
                       for (x, y), h in zip(steady[:, :2], horizontal, strict=True)])
    speed = np.array([max(math.sqrt(float(x * x + y * y + z * z)),
                          f.wind.turbulence.min_airspeed_mps)
                      for (x, y, z), f in zip(steady, flights, strict=True)])
    s = flights[0]
    dryden = Dryden(np.array([sigma for sigma, _ in resolved], dtype=float),
                    np.array([scale for _, scale in resolved], dtype=float), speed,
                    1.0 / s.aero.rate_hz(s.rates), [f.seed for f in flights])
    return WindField(steady, gusts, dryden, u_axis)


def _unit(v: Sequence[float]) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    norm = float(np.linalg.norm(v))
    return v / norm if norm > 0 else v


class RotorsWindForce:
    """RotorS's wind force: ``mean_n`` (n, 3) N always, plus ``gust_n`` (n, 3) N over the
    physics steps [first, last) of the gust, on the centre of mass, world frame. Prescribed, so
    exact at physics-step resolution: a tick the gust starts or ends in is a schedule."""

    kind = "wind.force"  # a given model of this kind replaces it (forces.combined)
    SIGNALS = ()

    def __init__(self, mean_n: np.ndarray, gust_n: np.ndarray, first: int, last: int,
                 substeps: int, sim_dt: float):
        self._calm = Wrench(np.asarray(mean_n, dtype=float))
        self._gusty = Wrench(self._calm.force + np.asarray(gust_n, dtype=float))
        self._first, self._last = first, last
        self._substeps, self._dt = substeps, sim_dt
        self._calm_is_zero = not np.any(self._calm.force)

    def _at(self, gusty: bool) -> Wrench | None:
        if gusty:
            return self._gusty
        return None if self._calm_is_zero else self._calm

    def update(self, t: float, plant) -> Wrench | Schedule | None:
        a = int(round(t / self._dt))
        b = a + self._substeps
        lo, hi = max(a, self._first), min(b, self._last)
        if hi <= lo:
            return self._at(False)
        if lo == a and hi == b:
            return self._at(True)
        runs = [(lo - a, self._at(False)), (hi - lo, self._at(True)), (b - hi, self._at(False))]
        return [(steps, w) for steps, w in runs if steps > 0]


def _wind_force(forces: Sequence[WindForce], r) -> tuple:
    """:class:`RotorsWindForce`'s arguments for each flight's force at rates ``r`` (each its
    own force and directions; the gust's start and duration are the first's, shared, as its
    physics-step schedule is)."""
    first = int(round(forces[0].gust_start_s / r.sim_dt))
    last = first + int(round(forces[0].gust_duration_s / r.sim_dt))
    return (np.array([f.mean_n * _unit(f.direction) for f in forces]),
            np.array([f.gust_n * _unit(f.gust_direction) for f in forces]),
            first, last, r.substeps, r.sim_dt)


class WindForceModel(RotorsWindForce):
    """Kind ``wind_force``: RotorS's wind force (``Params``: :class:`WindForce`)."""

    Params = WindForce

    def __init__(self, params: WindForce, setup: WorldSetup):
        super().__init__(*_wind_force(unstack(params, setup.n), setup.rates))


def force_from_scenario(flights: Sequence) -> RotorsWindForce | None:
    """RotorS's wind force of ``flights`` (each its own force and directions; the gust's start
    and duration are shared, as its physics-step schedule is); None if none has one."""
    forces = [f.wind.force for f in flights]
    if all(f.mean_n == 0 and (f.gust_n == 0 or f.gust_duration_s == 0) for f in forces):
        return None
    return RotorsWindForce(*_wind_force(forces, flights[0].rates))
