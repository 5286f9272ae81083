"""Actuators: the rotors as they are, against the nominal ones that the controllers and the
mixer believe in.

The thrust of rotor i (N) is T_i = g_i(t) a_i: a_i is the motor-lagged command (the actuator's
activation ``act``, what a nominal rotor would give), and the gain g_i(t) = k_f_scale x the
product of the effectiveness of every fault of rotor i started by t. MuJoCo applies it as the
actuator's ``gainprm``, given per flight (``Batch.expand('actuator_gainprm')``); the yaw
reaction torque, k_M T_i, follows it. The motor lag's constants are per flight and rotor too
(``actuator_dynprm``, chosen up or down every attitude tick by :class:`quadmfc.flight.plant.Plant`).

Scenario keys: ``[actuators]`` and ``[[motor_fault]]`` (a rotor loses effectiveness from a
time on), each flight's own (:func:`from_scenario` takes one scenario per flight; a caller may
give :class:`PerFlight` itself, ``sim.fly_flights(..., rotors=...)``). The controllers, the
mixer and the monitor are not told: the monitor reports what follows (crashed, flipped,
diverged or ok).
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from quadmfc.schema import non_negative, param, positive

N_ROTORS = 4
TIME_TOL_S = 1e-9  # a fault at start_s acts from the first attitude tick at t >= start_s - this


@dataclass(frozen=True)
class ActuatorParams:
    """The real rotors against the model's nominal ones."""

    k_f_scale: float = param(1.0, "thrust constant k_f of the rotors over the nominal: each "
                             "gives this times the thrust asked", positive, "a positive number")
    tau_up_scale: float = param(1.0, "the motor lag's time constant speeding up, times the "
                                "model's 0.0125 s", positive, "a positive number")
    tau_down_scale: float = param(1.0, "the motor lag's time constant slowing down, times the "
                                  "model's 0.025 s", positive, "a positive number")


@dataclass(frozen=True)
class MotorFault:
    """Rotor ``rotor`` gives ``effectiveness`` times its thrust from ``start_s`` on (from the
    first attitude tick at or after it). Faults of one rotor multiply."""

    rotor: int = param(0, "which rotor: 0 front (+x), 1 left (+y), 2 back (-x), 3 right (-y)",
                       lambda v: 0 <= v < N_ROTORS, "0, 1, 2 or 3")
    start_s: float = param(0.0, "from when, s", non_negative, "a time >= 0")
    effectiveness: float = param(1.0, "the share of its thrust it keeps: 0.7 loses 30 %, 0 "
                                 "stops it", lambda v: 0.0 <= v <= 1.0, "a fraction in [0, 1]")


@dataclass(frozen=True)
class Fault:
    """One fault per flight: ``rotor`` (n,) int, ``start_s`` (n,) (inf: none for that flight),
    ``effectiveness`` (n,)."""

    rotor: np.ndarray
    start_s: np.ndarray
    effectiveness: np.ndarray


@dataclass(frozen=True)
class PerFlight:
    """Each flight's actuators: ``k_f_scale``, ``tau_up_s``, ``tau_down_s`` (n, 4) and its
    ``faults``."""

    k_f_scale: np.ndarray
    tau_up_s: np.ndarray
    tau_down_s: np.ndarray
    faults: tuple[Fault, ...] = ()

    def rows(self, rows: np.ndarray) -> "PerFlight":
        """The actuators of the flights ``rows`` (indices) only, as a batch of their own."""
        return PerFlight(self.k_f_scale[rows], self.tau_up_s[rows], self.tau_down_s[rows],
                         tuple(Fault(f.rotor[rows], f.start_s[rows], f.effectiveness[rows])
                               for f in self.faults))

    @property
    def nominal_gain(self) -> bool:
        """The model's own gain (1) on every rotor, at every time."""
        return bool((self.k_f_scale == 1.0).all()) and not self.faults


class Gains:
    """The per-flight rotor gains over time: ``gain`` (n, 4) now; ``update(t)`` at each attitude
    tick (one comparison unless a fault starts) writes them to ``out`` (the batch's expanded
    ``actuator_gainprm[..., 0]``) when they change."""

    def __init__(self, per_flight: PerFlight, out: np.ndarray | None):
        self._pf, self._out = per_flight, out
        self._rows = np.arange(len(per_flight.k_f_scale))
        self.gain = per_flight.k_f_scale.copy()
        self._next = -np.inf
        self.update(-np.inf)
        if out is not None:
            out[:] = self.gain

    def update(self, t: float) -> bool:
        """Apply the faults started by ``t`` (s); True if a gain changed."""
        if t < self._next:
            return False
        gain = self._pf.k_f_scale.copy()
        later = [np.inf]
        for f in self._pf.faults:
            on = f.start_s <= t + TIME_TOL_S
            np.multiply.at(gain, (self._rows[on], f.rotor[on]), f.effectiveness[on])
            later.append(float(np.min(f.start_s, initial=np.inf, where=~on)))
        self._next = min(later) - TIME_TOL_S
        changed = not np.array_equal(gain, self.gain)
        self.gain = gain
        if changed and self._out is not None:
            self._out[:] = gain
        return changed


def from_scenario(flights: Sequence, tau_up_s: float, tau_down_s: float) -> PerFlight:
    """Each flight with its own scenario's ``[actuators]`` and ``[[motor_fault]]`` (``flights``
    one scenario each, with as many faults as the first: a batch shares their count); the
    model's lag constants ``tau_up_s``, ``tau_down_s`` (s) scaled per flight."""
    def rotors(get) -> np.ndarray:
        return np.repeat(np.array([get(f) for f in flights], dtype=float)[:, None], N_ROTORS,
                         axis=1)

    faults = tuple(
        Fault(np.array([f.motor_fault[j].rotor for f in flights]),
              np.array([f.motor_fault[j].start_s for f in flights], dtype=float),
              np.array([f.motor_fault[j].effectiveness for f in flights], dtype=float))
        for j in range(len(flights[0].motor_fault)))
    return PerFlight(rotors(lambda f: f.actuators.k_f_scale),
                     rotors(lambda f: tau_up_s * f.actuators.tau_up_scale),
                     rotors(lambda f: tau_down_s * f.actuators.tau_down_scale), faults)
