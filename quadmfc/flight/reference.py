"""Reference trajectories sampled at the position-loop ticks: position, velocity, acceleration,
jerk and snap, and yaw.

World ENU, m, m/s, m/s^2, m/s^3, m/s^4; yaw in rad. The kinds (``[reference] kind``):

- ``step``: the target from t = 0;
- ``waypoints``: straight moves with the quintic (minimum-jerk) profile s(tau) = 10 tau^3 -
  15 tau^4 + 6 tau^5, whose velocity and acceleration vanish at both ends (so position,
  velocity and acceleration are continuous and the iPD's x''_d is defined; its jerk jumps at
  the ends of each move);
- ``circle`` and ``lemniscate``: a move from the start to the shape's first point (the degree-9
  smooth step, ``segment_s``), a hold (``hold_s``), then the shape flown to the end of the
  flight, its phase ramped in over ``ramp_s`` (:mod:`quadmfc.flight.trajectories`), continuous
  to snap;
- ``minsnap``: minimum-snap polynomials from the start through the waypoints, at rest at both
  ends, derivatives free (and continuous to snap) at the interior waypoints;
- ``csv``: a file's rows fitted and differentiated as :func:`quadmfc.flight.trajectories.
  smoothing_fit` states;
- ``callable``: a Python function of the time (``quadmfc.with_reference``).

``yaw = "tangent"`` points the yaw along the horizontal velocity (held where the reference is
at rest, and before it first moves the direction it first moves in); ``"fixed"`` holds
``yaw_deg`` (a CSV file's yaw column, if it has one, replaces either).
"""

import math
from dataclasses import dataclass

import numpy as np

from quadmfc.flight import trajectories as tr
from quadmfc.scenario import ReferenceSpec
from quadmfc.schema import ConfigError


@dataclass(frozen=True)
class Trajectory:
    t: np.ndarray  # (K,) s
    pos: np.ndarray  # (K, 3) m
    vel: np.ndarray  # m/s
    acc: np.ndarray  # m/s^2
    jerk: np.ndarray | None  # m/s^3; None: unknown (a callable that gives none)
    snap: np.ndarray | None  # m/s^4
    yaw: np.ndarray  # (K,) rad, in (-pi, pi]


def _waypoints(spec: ReferenceSpec, start: np.ndarray, t: np.ndarray) -> np.ndarray:
    k = len(t)
    out = np.zeros((5, k, 3))
    pos, vel, acc, jerk, snap = out
    points = np.vstack([start, np.array(spec.waypoints_m)])
    pos[:] = points[-1]
    leg = spec.segment_s + spec.hold_s
    for i in range(len(points) - 1):
        t0 = i * leg
        tau = (t - t0) / spec.segment_s
        moving = (tau >= 0) & (tau < 1)
        holding = (tau >= 1) & (t < t0 + leg)
        a, delta = points[i], points[i + 1] - points[i]
        x = tau[moving]
        s = x**3 * (10 - 15 * x + 6 * x**2)
        ds = 30 * x**2 * (1 - x) ** 2 / spec.segment_s
        dds = 60 * x * (1 - 3 * x + 2 * x**2) / spec.segment_s**2
        pos[moving] = a + s[:, None] * delta
        vel[moving] = ds[:, None] * delta
        acc[moving] = dds[:, None] * delta
        jerk[moving] = (60 * (1 - 6 * x + 6 * x**2) / spec.segment_s**3)[:, None] * delta
        snap[moving] = (360 * (2 * x - 1) / spec.segment_s**4)[:, None] * delta
        pos[holding] = points[i + 1]
        if i == 0:
            pos[t < t0] = a
    return out


def _periodic(spec: ReferenceSpec, start: np.ndarray, t: np.ndarray) -> np.ndarray:
    """A circle or lemniscate after the move to its first point and the hold."""
    centre = np.array(spec.centre_m, dtype=float)
    if spec.kind == "circle":
        omega = (2 * math.pi / spec.period_s if spec.period_s > 0
                 else spec.speed_mps / spec.radius_m)

        def shape(theta):
            return tr.circle_shape(theta, spec.radius_m)
    else:
        omega = 2 * math.pi / spec.period_s

        def shape(theta):
            return tr.lemniscate_shape(theta, spec.size_m)
    phase = math.radians(spec.phase_deg)
    first = tr.in_plane(shape(np.array([phase])), centre, spec.plane)[0, 0]
    t0 = spec.segment_s + spec.hold_s
    out = tr.smooth_move(t, start, first, 0.0, spec.segment_s)
    late = t >= t0
    theta = tr.ramped_phase(t[late] - t0, omega, phase, spec.ramp_s)
    out[:, late] = tr.in_plane(tr.compose(shape(theta[0]), theta), centre, spec.plane)
    return out


def _minsnap(spec: ReferenceSpec, start: np.ndarray, t: np.ndarray) -> np.ndarray:
    points = np.vstack([start, np.array(spec.waypoints_m, dtype=float)])
    if spec.times_s:
        times, key = np.concatenate([[0.0], spec.times_s]), "times_s"
    else:
        # each segment's time its length at the mean speed (1 cm at least: a waypoint where
        # the vehicle already is still takes a moment)
        lengths = np.maximum(np.linalg.norm(np.diff(points, axis=0), axis=1), 0.01)
        times = np.concatenate([[0.0], np.cumsum(lengths / spec.mean_speed_mps)])
        key = "mean_speed_mps"
    try:
        return tr.minimum_snap(points, times)(t)
    except np.linalg.LinAlgError as err:
        # the segment time from the start depends on the start: known here, not at load
        durations = np.diff(times)
        raise ConfigError("reference", key, f"got {getattr(spec, key)}: segments of "
                          f"{durations.min():.3g} to {durations.max():.3g} s, which the "
                          f"minimum-snap solve cannot meet ({err}); expected times of a "
                          "similar scale, well above 1e-77 s") from None


def _csv(spec: ReferenceSpec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    times, pos, yaw = tr.read_csv(spec.file)
    out = tr.smoothing_fit(times, pos, spec.smoothing_hz)(t)
    return out, (None if yaw is None else np.interp(t, times, np.unwrap(yaw)))


def _callable(spec: ReferenceSpec, t: np.ndarray) -> tuple[np.ndarray, bool]:
    """What a Python reference function gives: (5, K, 3), and whether jerk and snap are known.
    ConfigError naming the function for an error or a wrong shape."""
    fn = getattr(spec, "fn", None)
    if not callable(fn):
        raise ConfigError("reference", "kind", "got \"callable\" without a function: a callable "
                          "reference is given from Python (quadmfc.with_reference)")
    where = spec.function
    try:
        got = tuple(fn(np.array(t)))
    except Exception as err:  # the user's code: its error, in one line
        raise ConfigError("reference", where, f"raised {type(err).__name__}: {err}") from None
    if len(got) not in (3, 5):
        raise ConfigError("reference", where, f"returned {len(got)} arrays, expected (pos, vel, "
                          "acc) or (pos, vel, acc, jerk, snap)")
    out = np.zeros((5, len(t), 3))
    for i, x in enumerate(got):
        a = np.asarray(x, dtype=float)
        if a.shape != (len(t), 3) or not np.all(np.isfinite(a)):
            raise ConfigError("reference", where, f"returned {a.shape} for array {i}, expected "
                              f"finite numbers of shape ({len(t)}, 3)")
        out[i] = a
    return out, len(got) == 5


def tangent_yaw(vel: np.ndarray, fallback: float) -> np.ndarray:
    """The direction of the horizontal velocity (K,) rad, held where it is undefined (at rest),
    the first defined one before it; ``fallback`` if it never moves."""
    speed = np.hypot(vel[:, 0], vel[:, 1])
    moving = speed > 1e-9
    if not moving.any():
        return np.full(len(vel), fallback)
    yaw = np.arctan2(vel[:, 1], vel[:, 0])
    index = np.where(moving, np.arange(len(vel)), 0)
    np.maximum.accumulate(index, out=index)
    index[: int(np.argmax(moving))] = int(np.argmax(moving))
    return yaw[index]


def demand(traj: Trajectory, mass_kg: float, g: float) -> np.ndarray:
    """(K, 3): the collective thrust (N) and the roll and pitch (rad, ZYX) that a vehicle of
    ``mass_kg`` tracking ``traj`` exactly needs: thrust m |a + g z|, body z along a + g z, at
    the reference's yaw (body z in the yaw frame is (cos roll sin pitch, -sin roll,
    cos roll cos pitch))."""
    f = traj.acc + np.array([0.0, 0.0, g])
    norm = np.linalg.norm(f, axis=1)
    z = f / norm[:, None]
    c, s = np.cos(traj.yaw), np.sin(traj.yaw)
    along, across = c * z[:, 0] + s * z[:, 1], -s * z[:, 0] + c * z[:, 1]
    return np.stack([mass_kg * norm, np.arcsin(np.clip(-across, -1.0, 1.0)),
                     np.arctan2(along, z[:, 2])], axis=1)


def sample(spec: ReferenceSpec, start: np.ndarray, t: np.ndarray) -> Trajectory:
    """The reference at times ``t`` (K,) s, starting from ``start`` (3,) m."""
    t = np.asarray(t, dtype=float)
    known, yaw = True, None
    if spec.kind == "step":
        out = np.zeros((5, len(t), 3))
        out[0] = spec.target_m
    elif spec.kind == "waypoints":
        out = _waypoints(spec, start, t)
    elif spec.kind in ("circle", "lemniscate"):
        out = _periodic(spec, start, t)
    elif spec.kind == "minsnap":
        out = _minsnap(spec, start, t)
    elif spec.kind == "csv":
        out, yaw = _csv(spec, t)
    else:
        out, known = _callable(spec, t)
    if yaw is None:
        fixed = math.radians(spec.yaw_deg)
        yaw = tangent_yaw(out[1], fixed) if spec.yaw == "tangent" else np.full(len(t), fixed)
    # wrapped to (-pi, pi]; a yaw already within it is kept exactly
    yaw = np.where(np.abs(yaw) <= math.pi, yaw, np.angle(np.exp(1j * yaw)))
    pos, vel, acc, jerk, snap = out
    return Trajectory(t, pos, vel, acc, jerk if known else None, snap if known else None, yaw)
