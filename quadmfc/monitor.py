"""The monitor: decides when a flight must end, and keeps the events of the recording.

Checked every position tick: non-finite state or MuJoCo's bad-acceleration warning, farther than
``limits.max_distance_m`` (diverged), body z pointing down (flipped), back on the floor faster
than ``limits.crash_speed_mps`` after take-off or sunk through the floor (crashed). Every
``CHATTER_EVERY`` ticks: the mean change per tick of the thrust and tilt commands over the last
second beyond ``limits.chatter_*`` (diverged: an unstable position loop, which the motor lag
can hide from the state for a long while). The monitor keeps its own second of command history,
so it needs no flight log. A flight shorter than that second cannot be found chattering.
"""

import numpy as np

from quadmfc.flightlog import INTERRUPTED, OK, Event, Status
from quadmfc.scenario import Scenario

TAKEOFF_HEIGHT_M = 0.05  # above the resting height: airborne
THROUGH_FLOOR_M = 0.02  # below the resting height: the floor did not hold (crashed)


class Monitor:
    CHATTER_EVERY = 10

    def __init__(self, s: Scenario, n: int, rest_z: float, on_floor: bool):
        self.s, self.rest_z = s, rest_z
        self.alive = np.ones(n, dtype=bool)
        self.airborne = np.full(n, not on_floor)
        self._all_airborne = not on_floor
        self.status: list[Status | None] = [None] * n
        self.events: list[Event] = []
        self._vz = np.zeros(n)
        self._far2 = s.limits.max_distance_m**2
        self._window = max(1, s.rates.position_hz)
        # ring of the last window + 1 commands: slot k % len holds tick k
        self._thrust = np.zeros((self._window + 1, n))
        self._tilt = np.zeros((self._window + 1, n, 2))
        self._was_saturated = np.zeros(n, dtype=bool)
        self._any_was_saturated = False

    def check(self, k: int, t: float, qpos: np.ndarray, qvel: np.ndarray, bad_qacc: np.ndarray,
              thrust: np.ndarray, attitude: np.ndarray) -> bool:
        """Update the status at tick ``k`` from the true state and this tick's command (thrust
        (n,) N, attitude (n,3) rad); True if some flight ended now."""
        slot = k % (self._window + 1)
        self._thrust[slot] = thrust
        self._tilt[slot] = attitude[:, :2]
        pos = qpos[:, 0:3]
        # the common case in few operations: a NaN anywhere fails `fine` (comparisons with NaN
        # are false); tilt past 90 degrees is qx^2 + qy^2 > 1/2 (body z . world z < 0)
        fine = ((pos * pos).sum(axis=1) <= self._far2) & np.isfinite(qvel.sum(axis=1))
        fine &= (qpos[:, 4:6] ** 2).sum(axis=1) <= 0.5
        fine &= ~bad_qacc
        low = pos[:, 2] < self.rest_z + 0.02
        if low.any():
            fine &= ~(self.airborne & low & (self._vz < -self.s.limits.crash_speed_mps))
            fine &= pos[:, 2] >= self.rest_z - THROUGH_FLOOR_M
        self._vz = qvel[:, 2].copy()
        if not self._all_airborne:
            lift = ~self.airborne & (pos[:, 2] > self.rest_z + TAKEOFF_HEIGHT_M) & self.alive
            for i in np.flatnonzero(lift):
                self.events.append(Event(t, int(i), "takeoff", "airborne"))
            self.airborne |= lift
            self._all_airborne = bool(self.airborne.all())
        codes = {}
        for i in np.flatnonzero(~fine & self.alive):
            codes[i] = self._reason(qpos[i], qvel[i], bool(bad_qacc[i]))
        if k >= self._window and k % self.CHATTER_EVERY == 0:
            codes.update(self._chatter(k, codes))
        for i, (code, why) in codes.items():
            self.status[i] = Status(code, float(t), f"{code} at t = {t:.2f} s: {why}")
            self.events.append(Event(float(t), int(i), code, self.status[i].message))
            self.alive[i] = False
        return bool(codes)

    def _reason(self, qpos: np.ndarray, qvel: np.ndarray, bad_qacc: bool) -> tuple[str, str]:
        """Why flight with state ``qpos`` (7,), ``qvel`` (6,) failed ``check``."""
        if bad_qacc or not (np.isfinite(qpos).all() and np.isfinite(qvel).all()):
            return "diverged", "the state went non-finite (MuJoCo: bad acceleration)"
        distance = float(np.linalg.norm(qpos[0:3]))
        if distance ** 2 > self._far2:
            return "diverged", (f"{distance:.1f} m from the origin, beyond "
                                f"limits.max_distance_m = {self.s.limits.max_distance_m}")
        if qpos[4] ** 2 + qpos[5] ** 2 > 0.5:
            return "flipped", "tilted past 90 degrees"
        if qpos[2] < self.rest_z - THROUGH_FLOOR_M:
            return "crashed", (f"sank through the floor (z = {qpos[2]:.2f} m): the vehicle is "
                               "too heavy for the floor contacts")
        return "crashed", f"hit the floor faster than {self.s.limits.crash_speed_mps} m/s"

    def _chatter(self, k: int, known) -> dict:
        lim = self.s.limits
        order = (np.arange(k - self._window, k + 1)) % (self._window + 1)
        d_thrust = np.abs(np.diff(self._thrust[order], axis=0)).mean(axis=0)
        d_tilt = np.linalg.norm(np.diff(self._tilt[order], axis=0), axis=2).mean(axis=0)
        bad = (d_thrust > lim.chatter_thrust_n) | (d_tilt > np.deg2rad(lim.chatter_tilt_deg))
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

    def final(self, duration: float) -> tuple[Status, ...]:
        return tuple(st if st is not None else Status(OK, duration, "flew the whole scenario")
                     for st in self.status)
