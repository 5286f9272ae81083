"""The closed loop: MuJoCo physics, the attitude loop and mixer, a position controller, each at
its own fixed rate, over a batch of flights stepped by ``mujoco.batch.Batch``.

Rates (scenario ``[rates]``): physics ``sim_dt`` = 1/physics_hz; the attitude loop runs every
``substeps`` physics steps (ctrl_dt); the position loop every ``attitude_per_position`` attitude
ticks. Each loop measures at its own rate and its command is held until its next update. One
flight is a batch of one: the same code flies one flight or thousands.

Motor lag: the model's actuators are first-order filters of the thrust command; before each
attitude tick the time constant of each rotor is set to 0.0125 s if its command is above its
current thrust, else 0.025 s (RotorS's up/down constants), per flight, through
``Batch.expand('actuator_dynprm')``. A command held constant is approached without crossing it,
so the choice made at the start of the tick holds over the whole tick: the asymmetric lag is
exact and costs MuJoCo nothing.
"""

import os
from collections.abc import Callable, Sequence

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from quadmfc import controllers
from quadmfc.attitude import AttitudeController, euler_from_quat, quat_from_euler
from quadmfc.flightlog import INTERRUPTED, OK, Event, FlightLog, Status
from quadmfc.mixer import Mixer
from quadmfc.reference import sample
from quadmfc.scenario import Scenario
from quadmfc.vehicle import (
    BODY,
    INERTIA_KGM2,
    PAYLOAD,
    TAU_DOWN_S,
    TAU_UP_S,
    G,
    RotorGeometry,
    build_model,
)

TAKEOFF_HEIGHT_M = 0.05  # above the resting height: airborne
# Up to this many flights the batch keeps one MjData per flight (persistent): a call then saves
# loading and saving each flight's state, which halves the cost of a small batch's step; above
# it, memory (about 0.2 MB a flight) wins. Results are bit-identical either way.
PERSISTENT_UP_TO = 256
SETTLE_S = 0.5  # a floor start first rests this long on its feet, rotors off


def _disturbance_runs(
    s: Scenario, n_ticks: int
) -> tuple[dict[int, list[tuple[np.ndarray, int]]], np.ndarray]:
    """Attitude ticks whose physics steps see a force change -> runs of (force, nstep), and the
    mean force over each position period (the log's: it keeps every impulse, however short)."""
    r = s.rates
    steps = n_ticks * r.substeps
    force = np.zeros((steps + 1, 3))
    for d in s.disturbance:
        a = int(round(d.start_s / r.sim_dt))
        b = a + max(1, int(round(d.duration_s / r.sim_dt)))
        force[a:min(b, steps)] += d.force_n
    changes = np.flatnonzero(np.any(np.diff(force, axis=0, prepend=0.0) != 0, axis=1))
    runs: dict[int, list[tuple[np.ndarray, int]]] = {}
    for tick in sorted({int(c) // r.substeps for c in changes if c < steps}):
        seq = force[tick * r.substeps : (tick + 1) * r.substeps]
        out: list[tuple[np.ndarray, int]] = []
        for f in seq:
            if out and np.array_equal(out[-1][0], f):
                out[-1] = (out[-1][0], out[-1][1] + 1)
            else:
                out.append((f, 1))
        runs[tick] = out
    per_period = r.substeps * r.attitude_per_position
    return runs, force[:steps].reshape(-1, per_period, 3).mean(axis=1)


class _Monitor:
    """Decides when a flight must end, and collects the events of the recording.

    Checked every position tick: non-finite state or MuJoCo's bad-acceleration warning,
    farther than ``limits.max_distance_m`` (diverged), body z pointing down (flipped), back on
    the floor faster than ``limits.crash_speed_mps`` after take-off (crashed). Every
    ``CHATTER_EVERY`` ticks: the mean change per tick of the thrust and tilt commands over the
    last second beyond ``limits.chatter_*`` (diverged: an unstable position loop, which the
    motor lag can hide from the state for a long while).
    """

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
        self._was_saturated = np.zeros(n, dtype=bool)
        self._any_was_saturated = False

    def check(self, k: int, t: float, qpos: np.ndarray, qvel: np.ndarray, bad_qacc: np.ndarray,
              thrust_log: np.ndarray, attitude_log: np.ndarray) -> bool:
        """Update the status at tick ``k``; True if some flight ended now."""
        pos = qpos[:, 0:3]
        # the common case in few operations: a NaN anywhere fails `fine` (comparisons with NaN
        # are false); tilt past 90 degrees is qx^2 + qy^2 > 1/2 (body z . world z < 0)
        fine = ((pos * pos).sum(axis=1) <= self._far2) & np.isfinite(qvel.sum(axis=1))
        fine &= (qpos[:, 4:6] ** 2).sum(axis=1) <= 0.5
        fine &= ~bad_qacc
        low = pos[:, 2] < self.rest_z + 0.02
        if low.any():
            fine &= ~(self.airborne & low & (self._vz < -self.s.limits.crash_speed_mps))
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
            codes.update(self._chatter(k, thrust_log, attitude_log, codes))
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
        return "crashed", f"hit the floor faster than {self.s.limits.crash_speed_mps} m/s"

    def _chatter(self, k, thrust_log, attitude_log, known) -> dict:
        lim = self.s.limits
        span = slice(k - self._window, k + 1)
        d_thrust = np.abs(np.diff(thrust_log[:, span], axis=1)).mean(axis=1)
        d_tilt = np.linalg.norm(np.diff(attitude_log[:, span, :2], axis=1), axis=2).mean(axis=1)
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


class _Vehicles:
    """The batch of vehicles and its bound fields: the physical side of the loop."""

    def __init__(self, s: Scenario, masses: np.ndarray, per_flight_mass: bool,
                 nthread: int | None):
        r, n = s.rates, len(masses)
        self.model = build_model(r.sim_dt, s.payload.mass_kg, s.payload.offset_m)
        self.geometry = RotorGeometry.from_model(self.model)
        threads = nthread if nthread is not None else min(n, os.cpu_count() or 1)
        b = mjbatch.Batch(self.model, n, nthread=threads, persistent=n <= PERSISTENT_UP_TO)
        if per_flight_mass:
            b.body(PAYLOAD).mass = masses[:, None]
            b.set_const()
        b.reset()
        self.batch = b
        self.qpos, self.qvel, self.act = b.bind("qpos"), b.bind("qvel"), b.bind("act")
        self.ctrl, self.qacc, self._xfrc = b.bind("ctrl"), b.bind("qacc"), b.bind("xfrc_applied")
        # the accelerometer's reading, like qacc that of the last physics step
        self.specific_force = b.sensor("accelerometer").data
        self._tau = b.expand("actuator_dynprm")
        self._body = self.model.body(BODY).id
        self._bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)

        self.rest_z = float(self.model.body(BODY).pos[2])
        start = np.array(s.start.position_m)
        start[2] = self.rest_z if s.start.on_floor else start[2]
        self.start = start
        self.qpos[:, 0:3] = start
        self.qpos[:, 3:7] = quat_from_euler(np.array([[0.0, 0.0, np.deg2rad(s.start.yaw_deg)]]))
        total_mass = float(self.model.body(BODY).mass[0]) + masses
        self.act[:] = 0.0 if s.start.on_floor else (total_mass * G / 4.0)[:, None]
        self.ctrl[:] = self.act
        if s.start.on_floor:
            # settle onto the soft floor contacts first, so that t = 0 is truly at rest
            b.step(nstep=int(round(SETTLE_S / r.sim_dt)))
            self.qvel[:] = 0.0
        b.forward()

    def bad_qacc(self) -> np.ndarray:
        """(n,) bool: MuJoCo found the acceleration unusable (and reset the simulation)."""
        return self.batch.warning[:, self._bad_qacc, 1] > 0

    def actuate(self, thrusts: np.ndarray, ids, nstep: int,
                runs: list[tuple[np.ndarray, int]] | None) -> None:
        """Command the rotor thrusts (n, 4) N and step the flights ``ids`` ``nstep`` physics
        steps, with the motor lag's up/down constant chosen per rotor, and the disturbance
        force changing where ``runs`` says (per run: force, steps)."""
        self.ctrl[:] = thrusts
        self._tau[:, :, 0] = np.where(thrusts > self.act, TAU_UP_S, TAU_DOWN_S)
        if runs is None:
            self.batch.step(ids, nstep)
            return
        for force, steps in runs:
            self._xfrc[:, self._body, 0:3] = force
            self.batch.step(ids, steps)


class _Buffers:
    """The flight log's arrays while they fill, (n, K, ...), NaN until written."""

    def __init__(self, n: int, n_ticks: int):
        def nan(*shape: int) -> np.ndarray:
            return np.full((n, n_ticks, *shape), np.nan)

        self.qpos, self.qvel, self.euler, self.acc = nan(7), nan(6), nan(3), nan(3)
        self.thrust, self.attitude, self.u, self.rotor = nan(), nan(3), nan(3), nan(4)
        self.f_hat, self.e_est = nan(3), nan(3)
        self.saturated = np.zeros((n, n_ticks), dtype=bool)

    def end(self, flight: int, after: int) -> None:
        """Flight ``flight`` ended at sample ``after - 1``: later samples are NaN."""
        for arr in (self.qpos, self.qvel, self.euler, self.acc, self.thrust, self.attitude,
                    self.u, self.rotor, self.f_hat, self.e_est):
            arr[flight, after:] = np.nan


def fly(
    scenario: Scenario,
    controller: str,
    n: int = 1,
    seeds: Sequence[int] | None = None,
    payload_mass_kg: Sequence[float] | None = None,
    nthread: int | None = None,
    progress: Callable[[float], None] | None = None,
) -> FlightLog:
    """Fly ``n`` flights of ``scenario`` with the registered ``controller``.

    ``seeds`` (default: the scenario's seed for every flight) seed each flight's measurement
    noise; ``payload_mass_kg`` (default: the scenario's) gives each flight its own payload, a
    per-flight model field of the batch. ``progress(fraction)`` is called now and then.
    Ctrl-C ends the flights where they are, status ``interrupted``, and returns the log so far.
    """
    s, r = scenario, scenario.rates
    seeds = tuple(seeds) if seeds is not None else (s.seed,) * n
    masses = np.asarray(
        payload_mass_kg if payload_mass_kg is not None else [s.payload.mass_kg] * n, dtype=float
    )
    if len(seeds) != n or masses.shape != (n,):
        raise ValueError("seeds and payload_mass_kg need one value per flight")
    v = _Vehicles(s, masses, payload_mass_kg is not None, nthread)
    qpos, qvel = v.qpos, v.qvel

    n_ticks = int(round(s.duration_s * r.position_hz))
    t = np.arange(n_ticks) * r.pos_dt
    traj = sample(s.reference, v.start, t)
    runs, mean_force = _disturbance_runs(s, n_ticks * r.attitude_per_position)
    noise = _noise(s, seeds, n_ticks)

    setup = controllers.Setup(
        n=n, dt=r.pos_dt, nominal_mass_kg=s.limits.nominal_mass_kg,
        tilt_max_rad=float(np.deg2rad(s.limits.tilt_max_deg)),
        thrust_max_n=float(v.geometry.thrust_max_n.sum()),
    )
    pos_ctrl = controllers.make(controller, s.controller[controller], setup)
    pos_ctrl.reset(qpos[:, 0:3].copy(), qvel[:, 0:3].copy(), v.act.sum(axis=1))
    att_ctrl = AttitudeController(s.attitude, np.array(INERTIA_KGM2), n, r.ctrl_dt)
    mixer = Mixer(v.geometry)
    has_f = pos_ctrl.f_hat is not None

    log = _Buffers(n, n_ticks)
    mon = _Monitor(s, n, v.rest_z, s.start.on_floor)
    if s.payload.mass_kg > 0 or payload_mass_kg is not None:
        mon.events.append(Event(0.0, -1, "payload", f"payload {masses.max():.3g} kg attached"))
    for d in s.disturbance:
        mon.events.append(Event(d.start_s, -1, "impulse",
                                f"force {list(d.force_n)} N for {d.duration_s} s "
                                f"({np.linalg.norm(d.force_n) * d.duration_s:.3g} N s)"))
    sat_now = np.zeros(n, dtype=bool)
    A, substeps = r.attitude_per_position, r.substeps
    every = max(1, n_ticks // 100)
    ids = None  # all flights, until some end
    tick = k = 0
    try:
        with np.errstate(all="ignore"):
            for k in range(n_ticks):
                tk = t[k]
                # measure: the state at t_k, straight into the log
                log.qpos[:, k] = qpos
                log.qvel[:, k] = qvel
                pos, vel = log.qpos[:, k, 0:3], log.qvel[:, k, 0:3]
                euler = euler_from_quat(log.qpos[:, k, 3:7])
                log.euler[:, k] = euler
                log.acc[:, k] = v.qacc[:, 0:3]
                log.rotor[:, k] = v.act
                force = v.specific_force
                if noise is not None:
                    pos, vel = pos + noise[0][:, k], vel + noise[1][:, k]
                    force = force + noise[2][:, k]
                cmd = pos_ctrl.update(
                    controllers.Measurement(tk, pos, vel, euler, log.qpos[:, k, 3:7], force),
                    controllers.Reference(traj.pos[k], traj.vel[k], traj.acc[k], traj.yaw),
                )
                log.thrust[:, k], log.attitude[:, k], log.u[:, k] = (cmd.thrust, cmd.attitude,
                                                                     cmd.u)
                if has_f:
                    log.f_hat[:, k] = pos_ctrl.f_hat
                    log.e_est[:, k] = log.acc[:, k] - pos_ctrl.f_input - pos_ctrl.f_hat

                if mon.check(k, tk, log.qpos[:, k], log.qvel[:, k], v.bad_qacc(),
                             log.thrust, log.attitude):
                    if not mon.alive.any():
                        break
                    ids = np.flatnonzero(mon.alive)

                # the attitude loop, its command held for the position period
                sat_now[:] = False
                att_ctrl.set_target(cmd.attitude)
                for _ in range(A):
                    thrusts = mixer.mix(cmd.thrust, att_ctrl.update(qpos[:, 3:7], qvel[:, 3:6]))
                    if mixer.any_saturated:
                        sat_now |= mixer.saturated
                    v.actuate(thrusts, ids, substeps, runs.get(tick))
                    tick += 1
                if sat_now.any():
                    log.saturated[:, k] = sat_now & mon.alive
                mon.saturation(tk, sat_now)
                if progress is not None and k % every == 0:
                    progress(k / n_ticks)
    except KeyboardInterrupt:
        mon.interrupt(float(t[k]))
    if progress is not None:
        progress(1.0)
    for i, st in enumerate(mon.status):
        if st is not None:
            log.end(i, int(round(st.t_s * r.position_hz)) + 1)
    return FlightLog(
        scenario=s, controller=controller, seeds=seeds, payload_mass_kg=masses, t=t,
        ref_pos=traj.pos, ref_vel=traj.vel, ref_acc=traj.acc,
        disturbance=mean_force, pos=log.qpos[..., 0:3], vel=log.qvel[..., 0:3],
        quat=log.qpos[..., 3:7], euler=log.euler, omega=log.qvel[..., 3:6], thrust_cmd=log.thrust,
        attitude_cmd=log.attitude, u=log.u, rotor_thrust=log.rotor, acc_true=log.acc,
        f_hat=log.f_hat, e_est=log.e_est, saturated=log.saturated,
        status=mon.final(float(s.duration_s)),
        events=tuple(sorted(mon.events, key=lambda e: e.t_s)),
    )


def _noise(s: Scenario, seeds: Sequence[int], n_ticks: int):
    """Per-flight measurement noise (position, velocity, specific force), (n, K, 3) each, or
    None. Each flight draws from its own seed, so its noise does not depend on its batch."""
    n = s.noise
    if n.position_std_m == 0 and n.velocity_std_mps == 0 and n.accel_std_mps2 == 0:
        return None
    out = [], [], []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        for arr, std in zip(out, (n.position_std_m, n.velocity_std_mps, n.accel_std_mps2),
                            strict=True):
            arr.append(rng.normal(0.0, std, (n_ticks, 3)))
    return tuple(np.stack(a) for a in out)
