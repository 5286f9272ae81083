"""Reference trajectories sampled at the position-loop ticks: position, velocity, acceleration.

World ENU, m, m/s, m/s^2. A ``waypoints`` reference moves along straight segments with the
quintic (minimum-jerk) profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, whose velocity and
acceleration vanish at both ends, so position, velocity and acceleration are continuous
everywhere and the iPD's x''_d is defined.
"""

from dataclasses import dataclass

import numpy as np

from quadmfc.scenario import ReferenceSpec


@dataclass(frozen=True)
class Trajectory:
    t: np.ndarray  # (K,) s
    pos: np.ndarray  # (K, 3)
    vel: np.ndarray
    acc: np.ndarray
    yaw: float  # rad


def sample(spec: ReferenceSpec, start: np.ndarray, t: np.ndarray) -> Trajectory:
    """The reference at times ``t`` (K,), starting from ``start`` (3,) m."""
    k = len(t)
    pos, vel, acc = np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3))
    if spec.kind == "step":
        pos[:] = spec.target_m
    else:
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
            pos[holding] = points[i + 1]
            if i == 0:
                pos[t < t0] = a
    return Trajectory(t, pos, vel, acc, float(np.deg2rad(spec.yaw_deg)))
