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
from quadmfc.attitude import AttitudeController, euler_from_quat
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


def _quat_from_yaw(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _disturbance_runs(
    s: Scenario, n_ticks: int
) -> tuple[dict[int, list[tuple[np.ndarray, int]]], np.ndarray]:
    """Attitude ticks whose physics steps see a force change -> runs of (force, nstep), and the
    force at each physics step that starts an attitude tick."""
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
    return runs, force[: steps : r.substeps]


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

    model = build_model(r.sim_dt, s.payload.mass_kg, s.payload.offset_m)
    geometry = RotorGeometry.from_model(model)
    threads = nthread if nthread is not None else min(n, os.cpu_count() or 1)
    b = mjbatch.Batch(model, n, nthread=threads)
    if payload_mass_kg is not None:
        b.body(PAYLOAD).mass = masses[:, None]
        b.set_const()
    b.reset()
    qpos, qvel, act, ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("act"), b.bind("ctrl")
    qacc, xfrc = b.bind("qacc"), b.bind("xfrc_applied")
    dynprm = b.expand("actuator_dynprm")
    body_id = model.body(BODY).id

    # initial state
    rest_z = float(model.body(BODY).pos[2])
    start = np.array(s.start.position_m)
    start[2] = rest_z if s.start.on_floor else start[2]
    qpos[:, 0:3] = start
    qpos[:, 3:7] = _quat_from_yaw(np.deg2rad(s.start.yaw_deg))
    total_mass = float(model.body(BODY).mass[0]) + masses
    hover = total_mass * G / 4.0
    act[:] = 0.0 if s.start.on_floor else hover[:, None]
    ctrl[:] = act
    b.forward()

    n_ticks = int(round(s.duration_s * r.position_hz))
    t = np.arange(n_ticks) * r.pos_dt
    traj = sample(s.reference, start, t)
    runs, dist_at_tick = _disturbance_runs(s, n_ticks * r.attitude_per_position)
    dist_log = dist_at_tick[:: r.attitude_per_position]

    setup = controllers.Setup(
        n=n, dt=r.pos_dt, nominal_mass_kg=s.limits.nominal_mass_kg,
        tilt_max_rad=float(np.deg2rad(s.limits.tilt_max_deg)),
        thrust_max_n=float(geometry.thrust_max_n.sum()),
    )
    pos_ctrl = controllers.make(controller, s.controller[controller], setup)
    pos_ctrl.reset(qpos[:, 0:3].copy(), qvel[:, 0:3].copy(), act.sum(axis=1))
    att_ctrl = AttitudeController(s.attitude, np.array(INERTIA_KGM2), n, r.ctrl_dt)
    mixer = Mixer(geometry)
    has_f = pos_ctrl.f_hat is not None

    noise = _noise(s, seeds, n_ticks)

    def nan(*shape: int) -> np.ndarray:
        return np.full(shape, np.nan)

    L = {
        "pos": nan(n, n_ticks, 3), "vel": nan(n, n_ticks, 3), "quat": nan(n, n_ticks, 4),
        "euler": nan(n, n_ticks, 3), "thrust_cmd": nan(n, n_ticks),
        "attitude_cmd": nan(n, n_ticks, 3), "u": nan(n, n_ticks, 3),
        "rotor_thrust": nan(n, n_ticks, 4), "acc_true": nan(n, n_ticks, 3),
        "f_hat": nan(n, n_ticks, 3), "e_est": nan(n, n_ticks, 3),
    }
    saturated = np.zeros((n, n_ticks), dtype=bool)
    events: list[Event] = []
    status: list[Status | None] = [None] * n
    alive = np.ones(n, dtype=bool)
    airborne = np.zeros(n, dtype=bool) if s.start.on_floor else np.ones(n, dtype=bool)
    vz_prev = np.zeros(n)
    ids = None  # all flights
    bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
    if s.payload.mass_kg > 0 or payload_mass_kg is not None:
        events.append(Event(0.0, -1, "payload", f"payload {masses.max():.3g} kg attached"))
    for d in s.disturbance:
        events.append(Event(d.start_s, -1, "impulse",
                            f"force {list(d.force_n)} N for {d.duration_s} s "
                            f"({np.linalg.norm(d.force_n) * d.duration_s:.3g} N s)"))

    # chatter: mean |change per tick| of the thrust and tilt commands over the last second
    window = max(1, r.position_hz)
    chatter = np.zeros((window, n, 2))
    chatter_sum = np.zeros((n, 2))
    chatter_limit = np.array([s.limits.chatter_thrust_n, np.deg2rad(s.limits.chatter_tilt_deg)])
    prev_cmd = None

    sat_now = np.zeros(n, dtype=bool)
    was_saturated = np.zeros(n, dtype=bool)
    A, substeps = r.attitude_per_position, r.substeps
    every = max(1, n_ticks // 100)
    tick = 0
    k = 0
    try:
        with np.errstate(all="ignore"):
            for k in range(n_ticks):
                tk = t[k]
                pos = qpos[:, 0:3].copy()
                vel = qvel[:, 0:3].copy()
                quat = qpos[:, 3:7].copy()
                euler = euler_from_quat(quat)
                acc_true = qacc[:, 0:3].copy()

                ended = _check(s, pos, vel, quat, vz_prev, airborne, rest_z,
                               b.warning[:, bad_qacc, 1] > 0)
                vz_prev = vel[:, 2]
                lift = ~airborne & (pos[:, 2] > rest_z + TAKEOFF_HEIGHT_M) & alive
                if lift.any():
                    for i in np.flatnonzero(lift):
                        events.append(Event(tk, int(i), "takeoff", "airborne"))
                    airborne |= lift

                meas_pos, meas_vel = pos, vel
                if noise is not None:
                    meas_pos = pos + noise[0][:, k]
                    meas_vel = vel + noise[1][:, k]
                cmd = pos_ctrl.update(
                    controllers.Measurement(tk, meas_pos, meas_vel, euler),
                    controllers.Reference(traj.pos[k], traj.vel[k], traj.acc[k], traj.yaw),
                )
                L["pos"][:, k], L["vel"][:, k], L["quat"][:, k] = pos, vel, quat
                L["euler"][:, k], L["acc_true"][:, k] = euler, acc_true
                L["thrust_cmd"][:, k], L["attitude_cmd"][:, k] = cmd.thrust, cmd.attitude
                L["u"][:, k], L["rotor_thrust"][:, k] = cmd.u, act
                if has_f:
                    L["f_hat"][:, k] = pos_ctrl.f_hat
                    L["e_est"][:, k] = acc_true - pos_ctrl.f_input - pos_ctrl.f_hat

                now = np.column_stack([cmd.thrust, cmd.attitude[:, 0], cmd.attitude[:, 1]])
                if prev_cmd is not None:
                    slot = chatter[k % window]
                    chatter_sum -= slot
                    slot[:, 0] = np.abs(now[:, 0] - prev_cmd[:, 0])
                    slot[:, 1] = np.hypot(*(now[:, 1:] - prev_cmd[:, 1:]).T)
                    chatter_sum += slot
                prev_cmd = now
                chattering = (chatter_sum / window > chatter_limit).any(axis=1)
                ended |= chattering

                for i in np.flatnonzero(ended & alive) if ended.any() else ():
                    if chattering[i]:
                        mean = chatter_sum[i] / window
                        reason = ("diverged", f"the position loop is unstable: its commands "
                                  f"chatter (mean change per tick over the last second "
                                  f"{mean[0]:.2f} N thrust, {np.rad2deg(mean[1]):.1f} deg tilt)")
                    else:
                        reason = ended_reason(s, pos[i], vel[i], quat[i],
                                              b.warning[i, bad_qacc, 1] > 0)
                    status[i] = ended_status(reason, tk)
                    events.append(Event(tk, int(i), status[i].code, status[i].message))
                if ended.any():
                    alive &= ~ended
                    if not alive.any():
                        break
                    ids = np.flatnonzero(alive)

                sat_now[:] = False
                att_ctrl.set_target(cmd.attitude)
                for _ in range(A):
                    torque = att_ctrl.update(qpos[:, 3:7], qvel[:, 3:6])
                    f = mixer.mix(cmd.thrust, torque)
                    if mixer.any_saturated:
                        sat_now |= mixer.saturated
                    ctrl[:] = f
                    dynprm[:, :, 0] = np.where(f > act, TAU_UP_S, TAU_DOWN_S)
                    run = runs.get(tick)
                    if run is None:
                        b.step(ids, substeps)
                    else:
                        for force, nstep in run:
                            xfrc[:, body_id, 0:3] = force
                            b.step(ids, nstep)
                    tick += 1
                if sat_now.any() or was_saturated.any():
                    saturated[:, k] = sat_now & alive
                    for i in np.flatnonzero(sat_now & ~was_saturated & alive):
                        events.append(Event(tk, int(i), "saturation", "a rotor hit its limit"))
                    was_saturated[:] = sat_now
                if progress is not None and k % every == 0:
                    progress(k / n_ticks)
    except KeyboardInterrupt:
        for i in np.flatnonzero(alive):
            status[i] = Status(INTERRUPTED, float(t[k]), f"interrupted at t = {t[k]:.2f} s")
            events.append(Event(float(t[k]), int(i), INTERRUPTED, status[i].message))
    if progress is not None:
        progress(1.0)
    final = tuple(
        st if st is not None else Status(OK, float(s.duration_s), "flew the whole scenario")
        for st in status
    )
    return FlightLog(
        scenario=s, controller=controller, seeds=seeds, payload_mass_kg=masses, t=t,
        ref_pos=traj.pos, ref_vel=traj.vel, ref_acc=traj.acc, disturbance=dist_log,
        saturated=saturated, status=final, events=tuple(sorted(events, key=lambda e: e.t_s)),
        **L,
    )


def _noise(s: Scenario, seeds: Sequence[int], n_ticks: int):
    """Per-flight measurement noise (position, velocity), (n, K, 3) each, or None."""
    if s.noise.position_std_m == 0 and s.noise.velocity_std_mps == 0:
        return None
    pos, vel = [], []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        pos.append(rng.normal(0.0, s.noise.position_std_m, (n_ticks, 3)))
        vel.append(rng.normal(0.0, s.noise.velocity_std_mps, (n_ticks, 3)))
    return np.stack(pos), np.stack(vel)


def _check(s, pos, vel, quat, vz_prev, airborne, rest_z, bad_qacc) -> np.ndarray:
    """(n,) bool: the flight must end now (see ``ended_reason``)."""
    finite = np.isfinite(pos).all(axis=1) & np.isfinite(vel).all(axis=1)
    up = 1.0 - 2.0 * (quat[:, 1] ** 2 + quat[:, 2] ** 2)  # body z . world z
    far = np.linalg.norm(pos, axis=1) > s.limits.max_distance_m
    crash = airborne & (pos[:, 2] < rest_z + 0.02) & (vz_prev < -s.limits.crash_speed_mps)
    return ~finite | bad_qacc | (up < 0) | far | crash


def ended_reason(s, pos, vel, quat, bad_qacc) -> tuple[str, str]:
    if not (np.isfinite(pos).all() and np.isfinite(vel).all()) or bad_qacc:
        return "diverged", "the state went non-finite (MuJoCo: bad acceleration)"
    if np.linalg.norm(pos) > s.limits.max_distance_m:
        return "diverged", (f"{np.linalg.norm(pos):.1f} m from the origin, beyond "
                            f"limits.max_distance_m = {s.limits.max_distance_m}")
    if 1.0 - 2.0 * (quat[1] ** 2 + quat[2] ** 2) < 0:
        return "flipped", "tilted past 90 degrees"
    return "crashed", f"hit the floor faster than {s.limits.crash_speed_mps} m/s"


def ended_status(reason: tuple[str, str], t: float) -> Status:
    code, why = reason
    return Status(code, float(t), f"{code} at t = {t:.2f} s: {why}")
