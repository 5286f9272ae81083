"""The monitor: decides when a flight must end, flags the flights that fly to the end in a
sustained oscillation or never take off, and keeps the events of the recording.

Checked every position tick: non-finite state or MuJoCo's bad-acceleration warning, farther than
``limits.max_distance_m`` (diverged), body z pointing down (flipped), back on the floor faster
than ``limits.crash_speed_mps`` after take-off or sunk through the floor (crashed). Every
``CHATTER_EVERY`` ticks: the mean change per tick of the thrust and tilt commands over the last
second beyond ``limits.chatter_*`` (diverged: an unstable position loop, which the motor lag
can hide from the state for a long while), once that second was flown off the floor (there
the floor holds the weight, and INDI's command points where the noise does). The monitor keeps
its own history of the commands and the position, so it needs no flight log. A flight shorter
than a second cannot be found chattering.

Never left the floor (``no_takeoff``, the flight ends): from a floor start, ``NO_TAKEOFF_S``
after the reference first asks to be more than ``TAKEOFF_HEIGHT_M`` above the resting height,
or at the end of a shorter flight, the vehicle has not risen that high. A reference that keeps
the vehicle on the floor is not a failed take-off, and a flight that ends less than
``NO_TAKEOFF_MIN_S`` after the climb was asked is too short to say (any vehicle that can lift
itself rises 5 cm well within it: 0.32 s at 10 % of excess thrust).

Oscillating (``oscillating``, flagged: the flight flies to its end and keeps its metrics):
every ``OSC_EVERY_S`` the last ``OSC_WINDOW_S`` of the thrust and tilt commands and of the
position error, sampled at about ``OSC_RATE_HZ``, go through :func:`oscillation`; a cycle found
in every look for ``OSC_SUSTAIN_S`` (so seen over ``OSC_WINDOW_S + OSC_SUSTAIN_S``) is
sustained. The message gives the signal, its frequency (:func:`peak_frequency`), its amplitude
and whether it swings between its limits, and when it began (the first whole upward swing in
the first window that found it: up to a period late, or early by a transient's swing). A flight
shorter than 7 s cannot be found oscillating, nor an oscillation slower than about 0.85 Hz
(``MIN_PERIODS`` whole periods in the window) or smaller than ``OSC_MIN_AMPLITUDE``.

The attitude loop (``roll rate``, ``pitch rate``: the measured body rates p, q, MuJoCo's
``qvel[3:5]``, body frame). Its oscillations are faster than the 25 Hz channels can see: with the
motor lag tau on the torque, J phi'' = J w_n^2 (phi_d - phi) - J 2 zeta w_n phi' becomes
tau s^3 + s^2 + 2 zeta w_n s + w_n^2 = 0, unstable beyond w_n = 2 zeta / tau (Routh), at a
frequency near w_n; sampled as flown (500 Hz attitude period, 1 ms physics step:
:class:`quadmfc.studies.stability.Axis`) the bound is lower: the Crazyflie (tau = 45 ms) goes
unstable at w_n = 38.5 rad/s (6.5 Hz; 7.1 Hz at 45 rad/s), the hummingbird (mean tau 18.75 ms) at
78 rad/s (14.2 Hz), and the faster its gains the faster the oscillation (17 Hz and 29 Hz at
200 rad/s). So the body rates are sampled every position tick, alias-free up to half
``rates.position_hz`` (50 Hz at the bundled 100 Hz), and go through :func:`oscillation` over the
last ``RATE_WINDOW_S`` at each look (its periods must be regular to a sample: found up to a
quarter of the position rate, beyond it only where the period falls evenly on the samples; the
message says the rate and warns above a quarter of it). A body-rate swing whose angle swing
(amplitude / 2 pi f) is less than twice its tilt command's swing in the same look follows the
command (the position loop's cycle, found in the commands); the attitude loop's own oscillation
is asked nothing. An unstable attitude loop grows into the rotors' limits and settles into a limit
cycle, slower than its linear frequency (the Crazyflie at 45 rad/s: 7.3 Hz while it grows,
5.4 Hz saturated): flagged ``oscillating``; one that tips the vehicle over ends ``flipped``.

On a moving reference the commands swing with it (a figure eight's thrust at its harmonics): a
swing at a frequency at which the reference's own demand or position swings in the same window
is driven, not flagged (:class:`Monitor`'s ``demand``).

Why above 400 lines: every way a flight ends or is flagged reads the same per-tick history
(commands, position, reference) kept here once, and the oscillation detector is that history's
main reader; split, each part would keep its own copy of it.

The iPD's limit cycle (bundled ``setpoint``; ``square`` at a 500 Hz position loop). Its
estimate F_hat = x''_meas - lambda u_{k-1} makes the command an integrator of the acceleration
error, u_k = u_{k-1} - (x'' - x''_d + k_p e + k_d e') / lambda, with a time constant of
lambda x the position period (0.1 s at lambda_xy = 10 and 100 Hz; 0.02 s at 500 Hz). The
attitude loop tilts at most at its rate limit (``AttitudeParams.max_rate_dps``, 180 deg/s):
0.33 s from one 30 deg tilt limit to the other. So once the desired tilt reaches
``limits.tilt_max_deg``, the command winds to the opposite limit before the vehicle has turned,
and bangs between the limits while the roll ramps between them at the rate limit: a period of
about 4 x tilt limit / rate limit (measured 1.45 Hz at 30 deg, predicted 1.5; 1.00 Hz at 45 deg),
with 5 cm of position error. It needs no drag (a 0.25 N s kick at hover starts it with the
rotor drag off); lambda_xy = 20 at 100 Hz (or 50 at 250 Hz: the same lambda x period doubled)
avoids it (tests/test_monitor_oscillation.py).
"""

from dataclasses import dataclass

import numpy as np

from quadmfc.flight.flightlog import INTERRUPTED, NO_TAKEOFF, OK, OSCILLATING, Event, Status
from quadmfc.scenario import Scenario

TAKEOFF_HEIGHT_M = 0.05  # above the resting height: airborne
THROUGH_FLOOR_M = 0.02  # below the resting height: the floor did not hold (crashed)
NO_TAKEOFF_S = 5.0  # after the reference asks to climb, still on the floor: no take-off
NO_TAKEOFF_MIN_S = 1.0  # a flight that ends sooner after the climb was asked: too short to say

# --- the oscillation detector (a limit cycle, or a growing or non-decaying oscillation) ------
OSC_WINDOW_S = 5.0  # each look at the signals covers this much of the flight
OSC_RATE_HZ = 25  # the window's samples (every D-th position tick): oscillations up to 6 Hz
OSC_EVERY_S = 1.0  # a look this often
OSC_SUSTAIN_S = 2.0  # found in every look over this long (3 looks): sustained, flagged
MIN_PERIODS = 3  # whole periods in a window: found at any phase from 0.85 Hz (4.25 in 5 s)
MAX_PERIOD_SPREAD = 0.15  # std / mean of the periods: irregular swings are not a cycle
MAX_MISMATCH = 0.25  # sum (y(t + P) - y(t))^2 / sum (y(t)^2 + y(t + P)^2): noise gives ~1
MIN_RETAINED = 0.8  # last third's amplitude / first third's: below it the swing is dying out
HYSTERESIS = 0.3  # a swing counts when it crosses +- this share of the window's amplitude
# smallest amplitude worth a flag: thrust command N, tilt commands rad, position error m
OSC_CHANNELS = ("thrust command", "roll command", "pitch command",
                "x error", "y error", "z error")
OSC_MIN_AMPLITUDE = np.array([0.3, np.deg2rad(2.0), np.deg2rad(2.0), 0.01, 0.01, 0.01])
# the attitude loop's channels: the body rates p, q (rad/s), every position tick
RATE_CHANNELS = ("roll rate", "pitch rate")
RATE_WINDOW_S = 2.0  # 3 periods from 1.5 Hz: an attitude-loop oscillation is faster (3-30 Hz)
RATE_MIN_AMPLITUDE = np.deg2rad(20.0)  # rad/s: 0.5 deg of tilt at 6.5 Hz
CHANNELS = OSC_CHANNELS + RATE_CHANNELS
MIN_AMPLITUDE = np.append(OSC_MIN_AMPLITUDE, [RATE_MIN_AMPLITUDE] * 2)
DRIVEN_FREQ_TOL = 0.25  # a command swing within 25 % of the demand's frequency is driven


@dataclass(frozen=True)
class Swing:
    """What :func:`oscillation` finds in each column of a window: ``found`` (bool), its
    frequency ``freq_hz`` (from the mean period; 0 where not found), ``amplitude`` (half the
    peak-to-peak of the window's last third as flown, in the signal's unit) and ``start`` (the
    sample of its first upward swing; -1 where not found)."""

    found: np.ndarray
    freq_hz: np.ndarray
    amplitude: np.ndarray
    start: np.ndarray


def oscillation(x: np.ndarray, dt: float, min_amplitude: np.ndarray | float = 0.0) -> Swing:
    """The sustained or growing oscillations of the columns of ``x`` (S, m), sampled every
    ``dt`` s, of amplitude (half the peak-to-peak of the last third) at least ``min_amplitude``
    ((m,) or a number, in x's unit).

    Each column, less its straight-line trend, is a cycle if it swings across +-``HYSTERESIS``
    of its amplitude at least ``MIN_PERIODS`` times with regular periods (spread at most
    ``MAX_PERIOD_SPREAD``), repeats itself one mean period later (``MAX_MISMATCH``) and does not
    die out (``MIN_RETAINED``). Only the columns big enough are looked at (the common case is
    none). Column by column, element-wise operations only: a column's answer does not depend
    on the others (batch identity)."""
    n_s, m = x.shape
    third = n_s // 3
    amplitude = 0.5 * (x[-third:].max(axis=0) - x[-third:].min(axis=0))
    found = amplitude >= min_amplitude  # NaN (an ended flight) is not
    freq, start = np.zeros(m), np.full(m, -1)
    cand = np.flatnonzero(found)
    if len(cand) == 0:
        return Swing(found, freq, amplitude, start)
    x = x[:, cand]
    rows = np.arange(n_s, dtype=np.int32)[:, None]
    tau = rows - (n_s - 1) / 2
    slope = (tau * x).sum(axis=0) / (tau * tau).sum()
    y = x - x.mean(axis=0) - slope * tau
    band = HYSTERESIS * 0.5 * (y.max(axis=0) - y.min(axis=0))
    side = (y > band).astype(np.int8) - (y < -band)
    # the side it was last on (0 before it first left the band), then the upward swings
    last = np.maximum.accumulate(np.where(side != 0, rows, -1), axis=0)
    side = np.take_along_axis(side, np.maximum(last, 0), axis=0) * (last >= 0)
    up = (side[1:] == 1) & (side[:-1] == -1)  # row i: a swing up at sample i + 1
    before = np.maximum.accumulate(np.where(up, rows[1:], -1), axis=0)[:-1]
    counted = up[1:] & (before >= 0)  # a swing with one before it: a whole period
    period = np.where(counted, rows[2:] - before, 0).astype(float)
    periods = counted.sum(axis=0)
    mean = period.sum(axis=0) / np.maximum(periods, 1)
    spread = np.sqrt(np.maximum((period * period).sum(axis=0) / np.maximum(periods, 1)
                                - mean * mean, 0.0)) / np.maximum(mean, 1.0)
    first = 0.5 * (y[:third].max(axis=0) - y[:third].min(axis=0))
    recent = 0.5 * (y[-third:].max(axis=0) - y[-third:].min(axis=0))
    ok = ((periods >= MIN_PERIODS) & (spread <= MAX_PERIOD_SPREAD)
          & (recent >= MIN_RETAINED * first))
    # does it repeat itself one mean period later?
    p = np.rint(mean).astype(np.int32)
    valid = rows < n_s - p
    a = np.where(valid, y, 0.0)
    b = np.where(valid, np.take_along_axis(y, np.minimum(rows + p, n_s - 1), axis=0), 0.0)
    ok &= ((b - a) ** 2).sum(axis=0) <= MAX_MISMATCH * (a * a + b * b).sum(axis=0)
    found[cand] = ok
    freq[cand] = np.where(ok, 1.0 / (np.maximum(mean, 1.0) * dt), 0.0)
    start[cand] = np.where(ok, np.argmax(up, axis=0) + 1, -1)
    return Swing(found, freq, amplitude, start)


def peak_frequency(y: np.ndarray, dt: float, guess_hz: float) -> float:
    """The frequency (Hz) of the largest Hann-windowed Fourier component of ``y`` (S,) within
    -20 % / +25 % of ``guess_hz``: on a grid of a hundredth of the guess, then a parabola through
    the peak."""
    n_s = len(y)
    y = (y - y.mean()) * np.hanning(n_s)
    f = guess_hz * np.linspace(0.8, 1.25, 46)
    phase = 2.0 * np.pi * dt * np.arange(n_s)[:, None] * f
    power = (y @ np.cos(phase)) ** 2 + (y @ np.sin(phase)) ** 2
    i = int(np.clip(np.argmax(power), 1, len(f) - 2))
    lo, mid, hi = power[i - 1 : i + 2]
    shift = 0.5 * (lo - hi) / (lo - 2 * mid + hi) if lo - 2 * mid + hi < 0 else 0.0
    return float(f[i] + shift * (f[1] - f[0]))


class Monitor:
    """``reference`` (K, 3) m: the reference position at each position tick (world ENU), for the
    position error and the take-off; ``demand`` (K, 3): the thrust (N), roll and pitch (rad)
    that the reference itself asks of a vehicle that tracks it exactly
    (:func:`quadmfc.flight.reference.demand`). A swing of a command or of the position error
    at a frequency (within ``DRIVEN_FREQ_TOL``) at which the demand or the reference position
    swings in the same window is driven by the reference (a figure eight's thrust, the lag
    behind a fast circle), not a limit cycle, and is not flagged: a limit cycle at the
    reference's own frequency cannot be told from it. ``weight_n`` (n,) N each
    flight's weight with its payload, ``thrust_max_n`` one rotor's largest thrust (N), for the
    no-take-off message."""

    CHATTER_EVERY = 10

    def __init__(self, s: Scenario, n: int, rest_z: float, on_floor: bool,
                 reference: np.ndarray | None = None, weight_n: np.ndarray | None = None,
                 thrust_max_n: float | None = None, demand: np.ndarray | None = None,
                 compiled: bool = False):
        self.s, self.rest_z = s, rest_z
        self.alive = np.ones(n, dtype=bool)
        self.airborne = np.full(n, not on_floor)
        self._all_airborne = not on_floor
        # the tick each flight left the floor (0 for an airborne start; past the end: not yet)
        self._airborne_at = np.full(n, 0 if not on_floor else np.iinfo(np.int64).max // 2)
        self.status: list[Status | None] = [None] * n
        self.events: list[Event] = []
        self._vz = np.zeros(n)
        self._far2 = s.limits.max_distance_m**2
        hz = s.rates.position_hz
        self._window = max(1, hz)
        # ring of the last window + 1 commands: slot k % len holds tick k
        self._thrust = np.zeros((self._window + 1, n))
        self._tilt = np.zeros((self._window + 1, n, 2))
        self._was_saturated = np.zeros(n, dtype=bool)
        self._any_was_saturated = False
        self._weight = weight_n
        self._thrust_max = thrust_max_n
        self._reference = reference
        # what the reference swings in: its demand and its position, (K, 6)
        self._demand = (np.hstack([demand, reference]) if demand is not None
                        and reference is not None else None)
        climb = (np.flatnonzero(reference[:, 2] > rest_z + TAKEOFF_HEIGHT_M)
                 if on_floor and reference is not None else ())
        self._climb_tick = int(climb[0]) if len(climb) else None
        self._no_takeoff_ticks = int(round(NO_TAKEOFF_S * hz))
        # the oscillation ring: every `_osc_step`-th tick, thrust, roll and pitch commands and
        # the position, (samples, n, 6); `_osc_tick` the tick of each sample
        self._osc_step = max(1, int(round(hz / OSC_RATE_HZ)))
        self._osc_dt = self._osc_step / hz
        self._osc_len = max(2, int(round(OSC_WINDOW_S / self._osc_dt)))
        self._osc = np.zeros((self._osc_len, n, 6))
        self._osc_tick = np.zeros(self._osc_len, dtype=int)
        self._osc_every = max(1, int(round(OSC_EVERY_S * hz)))
        self._osc_min = np.tile(OSC_MIN_AMPLITUDE, n)
        # the body-rate ring: every tick, p and q (rad/s), (ticks, n, 2); slot k % len: tick k
        self._rate_len = max(2, int(round(RATE_WINDOW_S * hz)))
        self._rates = np.zeros((self._rate_len, n, 2))
        self._swing_since = np.full(n, np.nan)  # time of the first look of the current run
        self._swing_start = np.full(n, np.nan)  # when that look's cycle began
        # per flight, the last look that found a sustained cycle: its time (NaN: never), and
        # its window, found, amplitude and frequency per channel (allocated at the first): the
        # final message describes the latest cycle
        self._swing_until = np.full(n, np.nan)
        self._last: tuple[np.ndarray, ...] | None = None
        # this tick's answers: fine (False: a live flight ends, to be named), lifted off now
        self._fine = np.ones(n, dtype=bool)
        self._lift = np.zeros(n, dtype=bool)
        self._kernel = None  # the numba engines: the common case in one compiled call
        self._changes = None  # and the chatter check's changes per tick
        if compiled:
            from quadmfc.flight import monitorkernels as mk

            limits = np.empty(5)
            limits[[mk.FAR2, mk.LOW_Z, mk.CRASH_VZ, mk.FLOOR_Z, mk.LIFT_Z]] = (
                self._far2, rest_z + 0.02, -s.limits.crash_speed_mps, rest_z - THROUGH_FLOOR_M,
                rest_z + TAKEOFF_HEIGHT_M)
            self._kernel = mk.common_tick
            self._kernel_args = (limits, self._thrust, self._tilt, self._rates, self._vz,
                                 self.airborne, self._airborne_at, self.alive, self._fine,
                                 self._lift, self._osc, self._osc_tick, self._osc_step)
            self._changes = mk.chatter_changes
            self._change_buffers = (np.empty((self._window, n)), np.empty((self._window, n)))

    def check(self, k: int, t: float, qpos: np.ndarray, qvel: np.ndarray, bad_state: np.ndarray,
              thrust: np.ndarray, attitude: np.ndarray) -> bool:
        """Update the status at tick ``k`` from the true state and this tick's command (thrust
        (n,) N, attitude (n,3) rad); True if some flight ended now."""
        if (self._kernel is not None and thrust.dtype == np.float64
                and attitude.dtype == np.float64):
            not_fine, lifted = self._kernel(k, qpos, qvel, bad_state, thrust, attitude,
                                            self._all_airborne, *self._kernel_args)
        else:
            not_fine, lifted = self._common(k, qpos, qvel, bad_state, thrust, attitude)
        if lifted:
            for i in np.flatnonzero(self._lift):
                self.events.append(Event(t, int(i), "takeoff", "airborne"))
            self._all_airborne = bool(self.airborne.all())
        codes = {}
        if not_fine:
            for i in np.flatnonzero(~self._fine & self.alive):
                codes[i] = self._reason(qpos[i], qvel[i], bool(bad_state[i]))
        if k >= self._window and k % self.CHATTER_EVERY == 0:
            codes.update(self._chatter(k, codes))
        if k % self._osc_step == 0:
            j = k // self._osc_step
            if j >= self._osc_len - 1 and k % self._osc_every == 0:
                self._swings(j, k, t)
        if self._climb_tick is not None and not self._all_airborne and (
                k == self._climb_tick + self._no_takeoff_ticks):
            codes.update(self._no_takeoff(k, codes))
        for i, (code, why) in codes.items():
            self.status[i] = Status(code, float(t), f"{code} at t = {t:.2f} s: {why}")
            self.events.append(Event(float(t), int(i), code, self.status[i].message))
            self.alive[i] = False
        return bool(codes)

    def _common(self, k: int, qpos: np.ndarray, qvel: np.ndarray, bad_state: np.ndarray,
                thrust: np.ndarray, attitude: np.ndarray) -> tuple[bool, bool]:
        """The per-tick common case in numpy (the numba engines' kernel is its twin,
        :func:`quadmfc.flight.monitorkernels.common_tick`): the rings, ``_fine``, ``_vz``, the
        take-off into ``_lift``; (some flight not fine, some lifted off now)."""
        slot = k % (self._window + 1)
        self._thrust[slot] = thrust
        self._tilt[slot] = attitude[:, :2]
        pos = qpos[:, 0:3]
        # the common case in few operations: a NaN anywhere fails `fine` (comparisons with NaN
        # are false); tilt past 90 degrees is qx^2 + qy^2 > 1/2 (body z . world z < 0)
        fine = np.less_equal((pos * pos).sum(axis=1), self._far2, out=self._fine)
        fine &= np.isfinite(qvel.sum(axis=1))
        fine &= (qpos[:, 4:6] ** 2).sum(axis=1) <= 0.5
        np.greater(fine, bad_state, out=fine)  # fine and not bad, in one operation
        low = pos[:, 2] < self.rest_z + 0.02
        if low.any():
            fine &= ~(self.airborne & low & (self._vz < -self.s.limits.crash_speed_mps))
            fine &= pos[:, 2] >= self.rest_z - THROUGH_FLOOR_M
        self._vz[:] = qvel[:, 2]  # in place: the kernel's buffer too
        self._rates[k % self._rate_len] = qvel[:, 3:5]
        lifted = False
        if not self._all_airborne:
            lift = np.greater(pos[:, 2], self.rest_z + TAKEOFF_HEIGHT_M, out=self._lift)
            lift &= ~self.airborne
            lift &= self.alive
            self.airborne |= lift
            self._airborne_at[lift] = k
            lifted = bool(lift.any())
        if k % self._osc_step == 0:
            row = self._osc[(k // self._osc_step) % self._osc_len]
            row[:, 0], row[:, 1:3], row[:, 3:6] = thrust, attitude[:, :2], pos
            self._osc_tick[(k // self._osc_step) % self._osc_len] = k
        return not fine.all(), lifted

    def _reason(self, qpos: np.ndarray, qvel: np.ndarray, bad_state: bool) -> tuple[str, str]:
        """Why flight with state ``qpos`` (7,), ``qvel`` (6,) failed ``check``."""
        if bad_state or not (np.isfinite(qpos).all() and np.isfinite(qvel).all()):
            return "diverged", ("the state went non-finite or huge (MuJoCo reset it: bad "
                                "position, velocity or acceleration)")
        distance = float(np.linalg.norm(qpos[0:3]))
        if distance ** 2 > self._far2:
            return "diverged", (f"{distance:.1f} m from the origin, beyond "
                                f"limits.max_distance_m = {self.s.limits.max_distance_m}")
        if qpos[4] ** 2 + qpos[5] ** 2 > 0.5:
            return "flipped", "tilted past 90 degrees"
        if qpos[2] < self.rest_z - THROUGH_FLOOR_M:
            if qvel[2] < -self.s.limits.crash_speed_mps:  # driven through it, not too heavy
                return "crashed", (f"went through the floor at {-qvel[2]:.1f} m/s (z = "
                                   f"{qpos[2]:.2f} m): faster than the floor contacts stop")
            return "crashed", (f"sank through the floor (z = {qpos[2]:.2f} m): the vehicle is "
                               "too heavy for the floor contacts")
        return "crashed", f"hit the floor faster than {self.s.limits.crash_speed_mps} m/s"

    def _mean_changes(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The mean absolute change per tick over the last second (the ticks k - W to k) of
        the thrust command (n,) N and of the tilt command (n,) rad, sqrt(droll^2 + dpitch^2)."""
        if self._changes is not None:  # the changes compiled, into arrays laid out as numpy's
            self._changes(k, self._thrust, self._tilt, *self._change_buffers)
            return self._change_buffers[0].mean(axis=0), self._change_buffers[1].mean(axis=0)
        order = (np.arange(k - self._window, k + 1)) % (self._window + 1)
        d_thrust = np.abs(np.diff(self._thrust[order], axis=0)).mean(axis=0)
        # |d tilt| as sqrt(dx^2 + dy^2) with the two columns added: what norm(axis=2) gives,
        # bit for bit, without its reduction over a length-2 axis (8 times slower at n = 100)
        d = np.diff(self._tilt[order], axis=0)
        d *= d
        return d_thrust, np.sqrt(d[..., 0] + d[..., 1]).mean(axis=0)

    def _chatter(self, k: int, known) -> dict:
        lim = self.s.limits
        d_thrust, d_tilt = self._mean_changes(k)
        bad = (d_thrust > lim.chatter_thrust_n) | (d_tilt > np.deg2rad(lim.chatter_tilt_deg))
        # a whole window airborne: on the floor the floor holds the weight, and the command of
        # a controller that inverts the measured acceleration (INDI) points where the noise
        # does (quadmfc.controllers.indi): no position loop to judge yet
        bad &= k - self._airborne_at >= self._window
        return {
            i: ("diverged", f"the position loop is unstable: its commands chatter (mean change "
                f"per tick over the last second {d_thrust[i]:.2f} N thrust, "
                f"{np.rad2deg(d_tilt[i]):.1f} deg tilt)")
            for i in np.flatnonzero(bad & self.alive) if i not in known
        }

    def saturation(self, t: float, now: np.ndarray) -> None:
        """An event when a flight's rotors start saturating (``now``: this period, (n,))."""
        any_now = bool(now.any())
        if not (any_now or self._any_was_saturated):
            return
        for i in np.flatnonzero(now & ~self._was_saturated & self.alive):
            self.events.append(Event(t, int(i), "saturation", "a rotor hit its limit"))
        self._was_saturated = now.copy()
        self._any_was_saturated = any_now

    def interrupt(self, t: float) -> None:
        for i in np.flatnonzero(self.alive):
            self.status[i] = Status(INTERRUPTED, t, f"interrupted at t = {t:.2f} s")
            self.events.append(Event(t, int(i), INTERRUPTED, self.status[i].message))

    def _swings(self, j: int, k: int, t: float) -> None:
        """A look at the last windows (the newest sample ``j`` of the 25 Hz ring, tick ``k``,
        at time ``t``) for cycles."""
        order = np.arange(j + 1 - self._osc_len, j + 1) % self._osc_len
        x = self._osc[order]  # (S, n, 6), oldest first
        if self._reference is not None:
            x[:, :, 3:6] -= self._reference[self._osc_tick[order]][:, None, :]
        n = x.shape[1]
        first_tick = k + 1 - self._rate_len  # of the body-rate window
        rates = self._rates[np.arange(first_tick, k + 1) % self._rate_len]  # (R, n, 2)
        swing = oscillation(x.reshape(len(order), n * 6), self._osc_dt, self._osc_min)
        fast = oscillation(rates.reshape(self._rate_len, n * 2), 1.0 / self.s.rates.position_hz,
                           RATE_MIN_AMPLITUDE)
        found = np.hstack([swing.found.reshape(n, 6), fast.found.reshape(n, 2)])
        freq = np.hstack([swing.freq_hz.reshape(n, 6), fast.freq_hz.reshape(n, 2)])
        amplitude = np.hstack([swing.amplitude.reshape(n, 6), fast.amplitude.reshape(n, 2)])
        # a body rate swinging A rad/s at f swings its angle A / (2 pi f): a tilt command
        # (roll for p, pitch for q) that swings half as much or more leads it (the position
        # loop's cycle, found in the commands); the attitude loop's own swing is asked nothing
        swung = amplitude[:, 6:] / (2 * np.pi * np.maximum(freq[:, 6:], 1e-9))
        found[:, 6:] &= amplitude[:, 1:3] < 0.5 * swung
        if self._demand is not None:
            found &= ~self._driven(order, freq)
        now = found.any(axis=1) & self.alive
        flagged = ~np.isnan(self._swing_until)
        lost = ~now & ~flagged  # a run not yet sustained is over (a flagged one stays)
        self._swing_since[lost] = self._swing_start[lost] = np.nan
        begin = now & np.isnan(self._swing_since)
        if begin.any():
            # each channel's first upward swing as a tick (never: a tick past the window)
            start_ticks = np.hstack([
                self._osc_tick[order[np.maximum(swing.start, 0)]].reshape(n, 6),
                (first_tick + fast.start).reshape(n, 2)])
            ticks = np.where(found, start_ticks, k + 1).min(axis=1)
            self._swing_since[begin] = t
            self._swing_start[begin] = ticks[begin] / self.s.rates.position_hz
        keep = now & (flagged | (t - self._swing_since >= OSC_SUSTAIN_S - 1e-9))
        if not keep.any():
            return
        if self._last is None:
            m = len(CHANNELS)
            self._last = (np.zeros_like(x), np.zeros_like(rates), np.zeros((n, m), dtype=bool),
                          np.zeros((n, m)), np.zeros((n, m)))
        self._swing_until[keep] = t
        for last, new in zip(self._last, (x, rates, found, amplitude, freq), strict=True):
            if last.ndim == 3:
                last[:, keep] = new[:, keep]
            else:
                last[keep] = new[keep]
        for i in np.flatnonzero(keep & ~flagged):
            start = float(self._swing_start[i])
            self.events.append(Event(start, int(i), OSCILLATING,
                                     f"oscillating from t = {start:.2f} s: " + self._describe(i)))

    def _driven(self, order: np.ndarray, freq_hz: np.ndarray) -> np.ndarray:
        """(n, m): the channels whose swing (at ``freq_hz`` (n, m)) is at a frequency at which
        the reference (its demand or position) swings in the same window."""
        # half the flag's amplitude: a demand just under it still drives a command over it
        ask = oscillation(self._demand[self._osc_tick[order]], self._osc_dt,
                          0.5 * OSC_MIN_AMPLITUDE)
        f = ask.freq_hz[ask.found]
        if len(f) == 0:
            return np.zeros(freq_hz.shape, dtype=bool)
        near = np.abs(freq_hz[..., None] - f) <= DRIVEN_FREQ_TOL * f
        return near.any(axis=-1)

    def _describe(self, i: int) -> str:
        """What flight ``i`` oscillates in, from the last look that found it: the biggest
        swing (against its channel's ``MIN_AMPLITUDE``), its frequency, amplitude, limits."""
        x, rates, found, amp, freq = (a[:, i] if a.ndim == 3 else a[i] for a in self._last)
        c = int(np.argmax(np.where(found, amp / MIN_AMPLITUDE, -1.0)))
        hz = self.s.rates.position_hz
        if c >= len(OSC_CHANNELS):
            f = peak_frequency(rates[:, c - len(OSC_CHANNELS)], 1.0 / hz, float(freq[c]))
        else:
            f = peak_frequency(x[:, c], self._osc_dt, float(freq[c]))
        lim = self.s.limits
        if c >= len(OSC_CHANNELS):
            # sampled every position tick: alias-free below hz / 2, periods regular to ~hz / 4
            near = (f", near what {hz} Hz samples resolve: it may be an alias"
                    if f > hz / 4 else "")
            size, low, high, limits = f"{np.rad2deg(amp[c]):.0f} deg/s", False, False, ""
            size += f" (the attitude loop; body rates sampled at {hz} Hz{near})"
        elif c == 0:
            top = 4 * self._thrust_max if self._thrust_max is not None else np.inf
            size, low, high = f"{amp[c]:.2f} N", x[:, c].min() <= 1e-9, x[:, c].max() >= top
            limits = f"0 and {top:.3g} N"
        elif c < 3:
            tilt = np.deg2rad(lim.tilt_max_deg) * (1 - 1e-6)
            size, low, high = f"{np.rad2deg(amp[c]):.1f} deg", x[:, c].min() <= -tilt, (
                x[:, c].max() >= tilt)
            limits = f"+-{lim.tilt_max_deg:g} deg"
        else:
            size, low, high, limits = f"{100 * amp[c]:.1f} cm", False, False, ""
        where = (f", between its limits {limits}" if low and high
                 else f", reaching its limit ({limits})" if low or high else "")
        also = [CHANNELS[j] for j in np.flatnonzero(found) if j != c]
        return (f"{CHANNELS[c]} {f:.2f} Hz, amplitude {size}{where}"
                + (f" (also in the {', '.join(also)})" if also else ""))

    def _no_takeoff(self, k: int, known) -> dict:
        """The flights still on the floor at tick ``k``: why."""
        out = {}
        for i in np.flatnonzero(~self.airborne & self.alive):
            if i in known:
                continue
            asked = (k - self._climb_tick) / self.s.rates.position_hz
            ticks = min(k + 1, self._window + 1)
            thrust = float(self._thrust[:ticks, i].mean())
            why = (f"never left the floor in the {asked:.2f} s since the reference asked to "
                   f"climb: thrust command {thrust:.3g} N")
            if self._thrust_max is not None:
                top = 4 * self._thrust_max
                why += (" (at its limit, " if thrust >= 0.99 * top else " (the rotors' limit: "
                        ) + f"4 x {self._thrust_max:.3g} N = {top:.3g} N)"
            if self._weight is not None:
                why += f" against a weight of {self._weight[i]:.3g} N"
            out[i] = (NO_TAKEOFF, why)
        return out

    def final(self, duration: float) -> tuple[Status, ...]:
        """Each flight's status at the end of a flight of ``duration`` s: the flights still on
        the floor that were asked to climb end ``no_takeoff``; the flagged ones ``oscillating``."""
        n_ticks = int(round(duration * self.s.rates.position_hz))
        soon = int(round(NO_TAKEOFF_MIN_S * self.s.rates.position_hz))
        if (self._climb_tick is not None and self._climb_tick + soon <= n_ticks
                and not self._all_airborne):
            known = {i for i, st in enumerate(self.status) if st is not None}
            for i, (code, why) in self._no_takeoff(n_ticks - 1, known).items():
                self.status[i] = Status(code, duration, f"{code} by the end of the flight "
                                        f"(t = {duration:.2f} s): {why}")
                self.events.append(Event(duration, int(i), code, self.status[i].message))
        out = []
        for i, st in enumerate(self.status):
            if st is None and not np.isnan(self._swing_until[i]):
                start, until = float(self._swing_start[i]), float(self._swing_until[i])
                end = ("to the end" if until >= duration - OSC_EVERY_S - 1e-9
                       else f"found until t = {until:.2f} s; as it was then")
                st = Status(OSCILLATING, duration, f"oscillating from t = {start:.2f} s "
                            f"({end}): {self._describe(i)}")
            out.append(st if st is not None else Status(OK, duration, "flew the whole scenario"))
        return tuple(out)
