"""The flight log: numpy arrays at the position-loop rate, over a batch of flights.

Per-flight arrays have shape (n, K, ...) with K position ticks; shared ones (time, reference,
disturbance) are (K, ...). Sample k is taken at t[k], just before the position controller's
update of that tick; the command of sample k is what that update returned. After a flight ends
early its samples are NaN (False for ``saturated``). World ENU, SI units, angles in rad,
quaternions w x y z (MuJoCo's order).
"""

from dataclasses import dataclass, fields, replace

import numpy as np

from quadmfc.scenario import Scenario
from quadmfc.vehicle import K_F

OK = "ok"
INTERRUPTED = "interrupted"


@dataclass(frozen=True)
class Status:
    """How a flight ended: ``ok`` (it flew the whole scenario), or ``diverged``, ``flipped``,
    ``crashed``, ``interrupted``, with the time ``t_s`` and a human-readable ``message``."""

    code: str
    t_s: float
    message: str

    @property
    def ok(self) -> bool:
        return self.code == OK


@dataclass(frozen=True)
class Event:
    """Something worth a line in the recording: take-off, impulse, payload, saturation, end."""

    t_s: float
    flight: int  # -1: every flight
    kind: str
    text: str


@dataclass(frozen=True)
class FlightLog:
    scenario: Scenario
    controller: str
    seeds: tuple[int, ...]
    payload_mass_kg: np.ndarray  # (n,)
    t: np.ndarray  # (K,) s
    ref_pos: np.ndarray  # (K, 3) m
    ref_vel: np.ndarray  # (K, 3) m/s
    ref_acc: np.ndarray  # (K, 3) m/s^2
    disturbance: np.ndarray  # (K, 3) N, mean external force over the period after t[k]
    pos: np.ndarray  # (n, K, 3) m, true (the controller saw pos + noise)
    vel: np.ndarray  # (n, K, 3) m/s
    quat: np.ndarray  # (n, K, 4) w x y z
    euler: np.ndarray  # (n, K, 3) roll, pitch, yaw
    omega: np.ndarray  # (n, K, 3) rad/s, body angular velocity, body frame
    thrust_cmd: np.ndarray  # (n, K) N, collective asked by the position loop
    attitude_cmd: np.ndarray  # (n, K, 3) desired roll, pitch, yaw
    u: np.ndarray  # (n, K, 3) position-loop input as applied (x, y m/s^2; z controller's own)
    rotor_thrust: np.ndarray  # (n, K, 4) N, lagged thrust of each rotor at t[k]
    acc_true: np.ndarray  # (n, K, 3) m/s^2, the simulator's acceleration
    f_hat: np.ndarray  # (n, K, 3) ultra-local model's F estimate (NaN if none)
    e_est: np.ndarray  # (n, K, 3) F - F_hat, F from the true acceleration (paper Fig. 11)
    saturated: np.ndarray  # (n, K) bool, a rotor hit a limit during the period after t[k]
    status: tuple[Status, ...]
    events: tuple[Event, ...]

    @property
    def n(self) -> int:
        return self.pos.shape[0]

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = x - x_d, (n, K, 3) m."""
        return self.pos - self.ref_pos

    @property
    def rotor_speed(self) -> np.ndarray:
        """Rotor speeds, rad/s, from thrust = k_f w^2."""
        return np.sqrt(np.maximum(self.rotor_thrust, 0.0) / K_F)

    def flight(self, i: int) -> "FlightLog":
        """Flight ``i`` alone, as a batch of one."""
        n = self.n
        per_flight = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == n and (
                f.name not in ("t", "ref_pos", "ref_vel", "ref_acc", "disturbance")
            ):
                per_flight[f.name] = v[i : i + 1]
        events = tuple(
            replace(e, flight=0 if e.flight == i else e.flight)
            for e in self.events if e.flight in (-1, i)
        )
        return replace(
            self, seeds=(self.seeds[i],), status=(self.status[i],), events=events, **per_flight
        )
