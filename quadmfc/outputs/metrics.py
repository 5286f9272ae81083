"""Metrics of a flight, per axis (x, y, z) and in 3D, from a flight log.

Definitions (e = x - x_d, world frame, sampled at the position-loop rate, integrals by the
rectangle rule over the samples):
Each metric has a window, set by the reference, not by the controller:
- ``rmse`` sqrt(mean e^2) over the whole flight; 3D: sqrt(mean |e|^2).
- ``max_abs_error`` max |e| (3D: max |e|) after the reference is first reached: for a step, from
  the first sample at which the 3D progress (below) reaches 0.9, so that the start's own
  distance to the target, the same for every controller, is not the answer; for waypoints, the
  whole flight (the reference starts where the vehicle is).
- Step responses (``reference.kind = "step"``), measured from the start position x_0 towards
  the target, progress p = (x - x_0) / (x_d - x_0) (3D: projected on the step direction), over
  the samples before the first external force starts (an impulse is not part of the step;
  with one at t = 0 no sample precedes it, and these three are None):
  ``overshoot_pct`` 100 max(p - 1, 0); ``rise_time_s`` from p = 0.1 to p = 0.9;
  ``settling_time_s`` the time after which |e| stays within 2 % of |x_d - x_0|. An axis that does
  not move (|x_d - x_0| < 1 cm) or a waypoint reference gives None for these.
- ``steady_state_error`` the mean error (per axis signed; 3D the norm) over the last second, and
  only over samples at least ``SETTLE_S`` after the reference's last change: None if the flight
  has no such samples (the square ends one second after its last move).
- ``iae`` int |e| dt, ``ise`` int e^2 dt, ``itae`` int t |e| dt (3D with |e|).
- ``control_effort`` int a_c^2 dt, a_c the commanded acceleration as applied (``accel_cmd``, in
  one unit for every controller: x, y the horizontal acceleration command, z what the thrust
  command gives the nominal mass at the measured tilt, minus g), m^2/s^3; 3D their sum.
- ``rotor_energy_j`` int sum_i k_M T_i w_i dt, the shaft work against the rotors' drag torque
  (3D only).
- ``saturation_fraction`` the fraction of position periods in which a rotor hit a limit.
- With disturbances: ``disturbance_peak_m`` the largest |e| from the disturbance's start to the
  next one (or the end), and ``recovery_time_s`` the time from its start until |e| is back within
  ``RECOVERY_BAND_M`` and stays (None if it never is).
A flight that did not fly to the end (status neither ok nor flagged) gets None everywhere but
``max_abs_error``, its worst error over what it flew (from its arrival; if it never arrived, over
all it flew, so at least its distance to the target at the start): the other numbers would
describe a different flight from the one asked for, but how far it strayed before it failed is
what ranks the worst controllers.

Computing the metrics never raises: if a flight's numbers cannot be computed, they are all None
and a :class:`MetricsWarning` says why (once per reason, Python's default warning filter).
"""

import math
import warnings

import numpy as np

from quadmfc.flight.flightlog import FlightLog

AXES = ("x", "y", "z", "3d")
RECOVERY_BAND_M = 0.02
SETTLING_BAND = 0.02
SETTLE_S = 3.0  # steady state: no sooner than this after the reference's last change
UNITS = {
    "rmse": "m", "max_abs_error": "m", "overshoot_pct": "%", "rise_time_s": "s",
    "settling_time_s": "s", "steady_state_error": "m", "iae": "m s", "ise": "m^2 s",
    "itae": "m s^2", "control_effort": "m^2/s^3", "rotor_energy_j": "J",
    "saturation_fraction": "", "disturbance_peak_m": "m", "recovery_time_s": "s",
}
Metrics = dict[str, dict[str, float | None]]


class MetricsWarning(UserWarning):
    """A flight's metrics could not be computed: they are None."""


def _clean(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _row(per_axis, total=None) -> dict[str, float | None]:
    values = list(per_axis) + [total]
    return {a: (None if v is None else _clean(v)) for a, v in zip(AXES, values, strict=True)}


def _settling(t: np.ndarray, err: np.ndarray, band: float) -> float:
    outside = np.flatnonzero(np.abs(err) > band)
    if len(outside) == 0:
        return 0.0
    if outside[-1] == len(t) - 1:
        return math.nan
    return float(t[outside[-1] + 1])


def _step(t: np.ndarray, progress: np.ndarray, err: np.ndarray, size: float) -> tuple:
    if len(t) == 0:  # a disturbance from t = 0: no step response to measure
        return math.nan, math.nan, math.nan
    over = 100.0 * max(float(progress.max()) - 1.0, 0.0)
    i10 = np.flatnonzero(progress >= 0.1)
    i90 = np.flatnonzero(progress >= 0.9)
    rise = float(t[i90[0]] - t[i10[0]]) if len(i10) and len(i90) else math.nan
    settle = _settling(t, err, SETTLING_BAND * size)
    return over, rise, settle


def compute(log: FlightLog, flight: int = 0) -> Metrics:
    """The metrics of one flight of ``log``; all None, with a :class:`MetricsWarning`, if they
    cannot be computed."""
    names = ("rmse", "max_abs_error", "overshoot_pct", "rise_time_s", "settling_time_s",
             "steady_state_error", "iae", "ise", "itae", "control_effort", "rotor_energy_j",
             "saturation_fraction")
    s = log.flights[flight]
    if s.disturbance:
        names += ("disturbance_peak_m", "recovery_time_s")
    try:
        if not log.status[flight].completed:
            out = {name: _row([None] * 3) for name in names}
            out["max_abs_error"] = _max_abs_error(log, flight)
            return out
        return _compute(log, flight)
    except Exception as err:  # noqa: BLE001 -- a flight's numbers must not lose the flights
        warnings.warn(MetricsWarning(
            f"the metrics of a flight of {log.controller!r} in {s.name!r} cannot be computed "
            f"({type(err).__name__}: {err}); they are None"), stacklevel=2)
        return {name: _row([None] * 3) for name in names}


def _arrival(log: FlightLog, flight: int) -> np.ndarray | None:
    """For a step, the samples from the first at which the 3D progress reaches 0.9 (none if it
    never does); None for a waypoint reference or a step of less than 1 cm (every sample)."""
    s = log.flights[flight]
    if s.reference.kind != "step":
        return None
    x0 = log.pos[flight, 0]
    delta = np.asarray(s.reference.target_m) - x0
    size = float(np.linalg.norm(delta))
    if size < 0.01:
        return None
    progress = (log.pos[flight] - x0) @ (delta / size) / size
    reached = np.flatnonzero(progress >= 0.9)
    return log.t >= (log.t[reached[0]] if len(reached) else math.inf)


def _max_abs_error(log: FlightLog, flight: int) -> dict[str, float | None]:
    """A flight that ended early: max |e| over what it flew, from its arrival if it arrived."""
    e = log.error[flight]
    flown = np.all(np.isfinite(e), axis=1)
    arrived = _arrival(log, flight)
    window = flown if arrived is None or not (arrived & flown).any() else arrived & flown
    if not window.any():
        return _row([None] * 3)
    return _row(np.abs(e[window]).max(axis=0), np.linalg.norm(e[window], axis=1).max())


def _compute(log: FlightLog, flight: int) -> Metrics:
    s = log.flights[flight]
    t, dt = log.t, s.rates.position_dt
    e = log.error[flight]
    norm = np.linalg.norm(e, axis=1)
    out: Metrics = {}
    out["rmse"] = _row(np.sqrt(np.mean(e**2, axis=0)), np.sqrt(np.mean(norm**2)))
    out["max_abs_error"] = {}  # filled below, once the window is known; keeps the order

    starts = [d.start_s for d in s.disturbance if d.start_s <= t[-1]]
    before = t < min(starts) if starts else np.ones(len(t), dtype=bool)
    arrived = _arrival(log, flight)
    arrived = np.ones(len(t), dtype=bool) if arrived is None else arrived
    step = [None] * 4, [None] * 4, [None] * 4
    if s.reference.kind == "step":
        x0 = log.pos[flight, 0]
        delta = np.asarray(s.reference.target_m) - x0
        rows = ([], [], [])
        for a in range(3):
            if abs(delta[a]) < 0.01:
                vals = (None, None, None)
            else:
                progress = (log.pos[flight, :, a] - x0[a]) / delta[a]
                vals = _step(t[before], progress[before], e[before, a], abs(delta[a]))
            for r, v in zip(rows, vals, strict=True):
                r.append(v)
        size = float(np.linalg.norm(delta))
        if size >= 0.01:
            progress = (log.pos[flight] - x0) @ (delta / size) / size
            vals = _step(t[before], progress[before], norm[before], size)
        else:
            vals = (None, None, None)
        for r, v in zip(rows, vals, strict=True):
            r.append(v)
        step = rows
    out["overshoot_pct"] = _row(step[0][:3], step[0][3])
    out["rise_time_s"] = _row(step[1][:3], step[1][3])
    out["settling_time_s"] = _row(step[2][:3], step[2][3])
    if arrived.any():
        out["max_abs_error"] = _row(np.abs(e[arrived]).max(axis=0), norm[arrived].max())
    else:
        out["max_abs_error"] = _row([None] * 3)

    moved = np.flatnonzero(np.any(log.ref_pos != log.ref_pos[-1], axis=1))
    changed = t[moved[-1] + 1] if len(moved) else 0.0
    last = (t >= t[-1] + dt - 1.0) & (t >= changed + SETTLE_S)
    if last.any():
        mean_e = e[last].mean(axis=0)
        out["steady_state_error"] = _row(mean_e, np.linalg.norm(mean_e))
    else:
        out["steady_state_error"] = _row([None] * 3)
    out["iae"] = _row(np.abs(e).sum(axis=0) * dt, norm.sum() * dt)
    out["ise"] = _row((e**2).sum(axis=0) * dt, (norm**2).sum() * dt)
    out["itae"] = _row((t[:, None] * np.abs(e)).sum(axis=0) * dt, (t * norm).sum() * dt)

    effort = (log.accel_cmd[flight] ** 2).sum(axis=0) * dt
    out["control_effort"] = _row(effort, effort.sum())
    thrust = log.rotor_thrust[flight]
    power = (log.vehicle.k_m * thrust * log.vehicle.rotor_speed(thrust)).sum(axis=1)
    out["rotor_energy_j"] = _row([None] * 3, power.sum() * dt)
    out["saturation_fraction"] = _row([None] * 3, log.saturated[flight].mean())

    if s.disturbance:
        peaks, recoveries = [], []
        starts = sorted(d.start_s for d in s.disturbance)
        for i, t0 in enumerate(starts):
            t1 = starts[i + 1] if i + 1 < len(starts) else math.inf
            window = (t >= t0) & (t < t1)
            if not window.any():
                continue
            peaks.append(norm[window].max())
            rec = _settling(t[window] - t0, norm[window], RECOVERY_BAND_M)
            recoveries.append(rec)
        out["disturbance_peak_m"] = _row([None] * 3, max(peaks) if peaks else math.nan)
        out["recovery_time_s"] = _row([None] * 3, max(recoveries) if recoveries else math.nan)
    return out

