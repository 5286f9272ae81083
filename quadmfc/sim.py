"""The closed loop: a sequence of stages, each at its own fixed rate, over a batch of flights.

Rates (scenario ``[rates]``): physics ``sim_dt`` = 1/physics_hz; the attitude loop runs every
``substeps`` physics steps (``ctrl_dt``); the position loop every ``attitude_per_position``
attitude ticks. Each loop measures at its own rate and its command is held until its next
update. One flight is a batch of one: the same code flies one flight or thousands.

Each position tick k, at t[k]:
1. the true state is logged (:mod:`quadmfc.signals` declares every signal);
2. the sensors turn the truth into what the controller measures (:mod:`quadmfc.sensors`):
   the attitude-rate effects first (the attitude and body rates that the attitude loop also
   reads at t_k), then the position-rate ones; both are logged beside the truth;
3. the position controller turns measurement and reference into a command
   (:mod:`quadmfc.controllers`), logged with its diagnostics;
4. the monitor decides which flights end (:mod:`quadmfc.monitor`);
5. for each attitude tick of the period, the attitude-rate sensors (if any) give the attitude
   loop its measurement, the attitude loop and mixer turn the command into rotor thrusts and
   the plant steps the physics with the rotors' faults and the force models' wrenches
   (:mod:`quadmfc.plant`, :mod:`quadmfc.actuators`, :mod:`quadmfc.forces`).
"""

import contextlib
import math
import numbers
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from quadmfc import actuators, controllers, forces, sensors
from quadmfc.attitude import euler_from_quat
from quadmfc.flightlog import CONTROLLER_ERROR, Event, FlightLog, Status
from quadmfc.mixer import Mixer
from quadmfc.monitor import Monitor
from quadmfc.plant import Plant
from quadmfc.population import per_flight, same_structure, stack_params
from quadmfc.reference import sample
from quadmfc.scenario import SEED_END, Scenario, flown, is_validated, validate
from quadmfc.schema import ConfigError
from quadmfc.signals import LOGGED, Signal
from quadmfc.vehicle import G

# A batch may take at most this share of the memory available when its log is allocated.
MEMORY_SHARE = 0.5
# What MuJoCo's data of one flight of the batch takes, bytes (resident memory over 200 flights of
# models/quadrotor.xml: 0.2 MB each); not counted by NumPy's arrays.
MUJOCO_FLIGHT_BYTES = 200_000
# What a batch allocates whatever its length, bytes (tracemalloc over batches of 1 to 12 flights
# of 0.5 to 2 s): its own objects (the model's arrays, the stages) about 0.15 MB, and each
# flight's state (controller, monitor, sensors) about 6 kB.
BATCH_OBJECT_BYTES = 150_000
FLIGHT_OBJECT_BYTES = 6_000
# The signals the [noise] table's pre-drawn noise is added to: (n, K, width) each, held for the
# whole flight and stacked from per-flight draws (twice the size while stacking).
_NOISED = ("meas_pos", "meas_vel", "meas_specific_force")


class FlightInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`fly`: ``log`` holds the flights so far (status ``interrupted``)."""

    def __init__(self, log: FlightLog):
        super().__init__("interrupted")
        self.log = log


def available_memory() -> int | None:
    """Bytes this process may still allocate, or None where that cannot be told: the smaller
    of the machine's available memory (Linux MemAvailable, else the free pages sysconf gives)
    and the room under the process's own limits (RLIMIT_AS over its virtual size, RLIMIT_DATA
    over its data size, as ``ulimit -v`` or ``-d`` set them)."""
    import os

    found = []
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            found += [int(line.split()[1]) * 1024 for line in f
                      if line.startswith("MemAvailable:")]
    except (OSError, ValueError, IndexError):
        pass
    if not found:
        with contextlib.suppress(ValueError, OSError, AttributeError):  # macOS has no such name
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    try:
        import resource
    except ImportError:  # not a Unix: no process limits to read
        return min(found) if found else None
    used = _process_sizes()
    for limit, now in ((resource.RLIMIT_AS, used[0]), (resource.RLIMIT_DATA, used[1])):
        soft = resource.getrlimit(limit)[0]
        if soft != resource.RLIM_INFINITY:
            found.append(max(soft - now, 0))
    return min(found) if found else None


def _process_sizes() -> tuple[int, int]:
    """(virtual size, data size) of this process, bytes (Linux /proc/self/statm; else the
    peak resident size for both, which falls short of them: a limit is then only approached)."""
    import os
    import resource

    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            fields = f.read().split()
        page = os.sysconf("SC_PAGE_SIZE")
        return int(fields[0]) * page, int(fields[5]) * page
    except (OSError, ValueError, IndexError):
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return (peak if sys.platform == "darwin" else peak * 1024,) * 2


def _signal_bytes(s: Signal, per: int) -> int:
    return per * math.prod(s.shape) * (1 if s.kind == "bool" else 8)


def batch_bytes(s: Scenario, controller: str, n: int) -> int:
    """The memory a batch of ``n`` flights of ``s`` takes while it flies and its metrics are
    computed, bytes, from the signal declarations (:mod:`quadmfc.signals`, and the controller's
    ``DIAGNOSTICS``): the log (n, K, ...) per flight and (K, ...) shared, the reference sampled
    beside the shared log, the ``[noise]`` table's pre-drawn noise, MuJoCo's data, the objects
    of the batch and of each flight, and one flight's log again for the metrics' copies (K
    position ticks)."""
    ticks = int(round(s.duration_s * s.rates.position_hz))
    signals = _signals(s, controller)
    log = sum(_signal_bytes(sig, ticks) for sig in signals if not sig.shared)
    shared = sum(_signal_bytes(sig, ticks) for sig in signals if sig.shared)
    # what the controller holds beside the log (the iPD's algebraic window), if it says
    entry = s.controller[controller]
    cls = controllers.resolve(entry.kind)
    held = (cls.memory_bytes(entry.params, n, s.rates.pos_dt)
            if hasattr(cls, "memory_bytes") and is_validated(entry) else 0)
    q = s.noise
    noise = (sum(_signal_bytes(sig, ticks) for sig in signals if sig.name in _NOISED)
             if q.position_std_m or q.velocity_std_mps or q.accel_std_mps2 else 0)
    # the peak: the noise while it is stacked (twice), or later beside the metrics' copies
    return (BATCH_OBJECT_BYTES + 2 * shared + n * (log + FLIGHT_OBJECT_BYTES + MUJOCO_FLIGHT_BYTES)
            + held + max(2 * n * noise, n * noise + log))


def _signals(s: Scenario, controller: str) -> tuple[Signal, ...]:
    cls = controllers.resolve(s.controller[controller].kind)
    return LOGGED + tuple(getattr(cls, "DIAGNOSTICS", ()))


class Log:
    """The flight log's arrays while they fill: (n, K, ...) per flight, (K, ...) shared; NaN
    (False) until written. ``need`` (bytes: :func:`batch_bytes`) is checked against
    :func:`available_memory` first."""

    def __init__(self, signals: Sequence[Signal], n: int, n_ticks: int, source: str, need: int):
        self.signals = tuple(signals)
        available = available_memory()
        allowed = None if available is None else int(available * MEMORY_SHARE)
        if allowed is not None and need > allowed:
            raise ConfigError(source, "duration_s", f"{n} flight(s) of {n_ticks} position ticks "
                              f"need {need / 2**30:.3g} GiB of flight log and working "
                              "memory, more than the "
                              f"{allowed / 2**30:.3g} GiB this process can be given")
        self.data: dict[str, np.ndarray] = {}
        for s in self.signals:
            shape = (n_ticks, *s.shape) if s.shared else (n, n_ticks, *s.shape)
            self.data[s.name] = (np.zeros(shape, dtype=bool) if s.kind == "bool"
                                 else np.full(shape, s.fill))

    def end(self, flight: int, after: int) -> None:
        """Flight ``flight`` ended at sample ``after - 1``: later samples are NaN (False)."""
        for s in self.signals:
            if not s.shared:
                self.data[s.name][flight, after:] = False if s.kind == "bool" else np.nan


@dataclass(frozen=True)
class _Loop:
    """What one position tick needs, built once per flight batch."""

    plant: Plant
    ctrl: controllers.PositionController
    attitude: controllers.AttitudeLoop
    mixer: Mixer
    effects: tuple[sensors.SensorEffect, ...]
    attitude_effects: tuple[sensors.AttitudeEffect, ...] = ()


def fly(
    scenario: Scenario,
    controller: str = "ipd",
    n: int = 1,
    seeds: Sequence[int] | None = None,
    payload_mass_kg: Sequence[float] | None = None,
    **options: Any,
) -> FlightLog:
    """Fly ``n`` flights of ``scenario`` with its controller named ``controller`` (a key of
    ``scenario.controller``: ``[controller.NAME]``).

    ``seeds`` (default: the scenario's seed for every flight) seed each flight's measurement
    noise; ``payload_mass_kg`` (default: the scenario's) gives each flight its own payload, a
    per-flight model field of the batch. ``options`` are :func:`fly_flights`'s (``nthread``,
    ``progress``, ``force_models``, ``sensor_effects``, ``attitude_effects``, ``rotors``,
    ``contract``).
    """
    validate(scenario, "fly: scenario")
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ConfigError("fly", "n", f"got {n!r}, expected a whole number of flights >= 1")
    seeds = _per_flight_values("seeds", seeds, n, scenario.seed)
    masses = _per_flight_values("payload_mass_kg", payload_mass_kg, n, scenario.payload.mass_kg)
    for i, seed in enumerate(seeds):
        if (isinstance(seed, bool) or not isinstance(seed, numbers.Integral)
                or not 0 <= seed < SEED_END):
            raise ConfigError("fly", f"seeds[{i}]", f"got {seed!r}, expected an integer in "
                              "[0, 2^63 - 1]")
    for i, m in enumerate(masses):
        if (isinstance(m, bool) or not isinstance(m, numbers.Real)
                or not 0 <= m <= sys.float_info.max):
            raise ConfigError("fly", f"payload_mass_kg[{i}]", f"got {m!r}, expected a finite "
                              "mass >= 0, kg")
    flights = [replace(scenario, seed=int(seed), payload=replace(scenario.payload,
                                                                 mass_kg=float(m)))
               for seed, m in zip(seeds, masses, strict=True)]
    for i, f in enumerate(flights):
        validate(f, f"fly: flight {i} (seeds[{i}], payload_mass_kg[{i}])", scenario)
    return fly_flights(flights, controller, **options)


def fly_flights(
    flights: Sequence[Scenario],
    controller: str = "ipd",
    nthread: int | None = None,
    progress: Callable[[float], None] | None = None,
    force_models: Sequence[forces.ForceModel] = (),
    sensor_effects: Sequence[sensors.SensorEffect] = (),
    attitude_effects: Sequence[sensors.AttitudeEffect] = (),
    rotors: actuators.PerFlight | None = None,
    contract: bool = True,
) -> FlightLog:
    """Fly one batch: flight i flies ``flights[i]``, which may differ from the others only in
    per-flight keys (:mod:`quadmfc.population`: seed, payload mass, nominal mass, tilt limit,
    the controller's numeric parameters), with their controller named ``controller``.

    ``force_models`` and ``sensor_effects`` are added to the scenario's own (see
    :mod:`quadmfc.forces`, :mod:`quadmfc.sensors`), and ``attitude_effects`` to its
    attitude-rate ones. ``rotors`` (default: the scenario's ``[actuators]`` and
    ``[[motor_fault]]`` for every flight) gives each flight its own rotors
    (:class:`quadmfc.actuators.PerFlight`). ``progress(fraction)`` is called now and then.
    Ctrl-C ends the flights where they are and raises :class:`FlightInterrupted`, whose ``log``
    holds them (status ``interrupted``). Bad arguments raise one :class:`ConfigError` naming
    them, before anything is built: every flight is validated (the first in full, the others in
    their per-flight keys, :func:`quadmfc.scenario.validate`).

    A controller kind that is not built in first passes the quick contract check
    (:func:`quadmfc.testing.ensure_contract`: a ConfigError if its batch or population identity
    fails, a warning for the rest), unless ``contract`` is false or the environment sets
    ``QUADMFC_NO_CONTRACT_CHECK=1``. A controller that raises (SystemExit too, not
    KeyboardInterrupt) in ``__init__``, ``reset``, ``update`` or its attitude loop, returns a
    command of a wrong shape or not a Command, ends every flight of the batch with status
    ``controller_error``; one whose command is NaN or inf in some rows from a finite
    measurement ends those flights. The measurement and reference it gets are read-only.
    """
    if (isinstance(flights, Scenario | str | bytes) or not isinstance(flights, Sequence)
            or not flights):
        raise ConfigError("fly_flights", "flights", f"got {type(flights).__name__}, expected "
                          "a non-empty sequence of Scenario")
    for i, f in enumerate(flights):
        validate(f, f"fly_flights: flights[{i}]", flights[0] if i else None)
    s, r, n = flights[0], flights[0].rates, len(flights)
    if not isinstance(controller, str) or controller not in s.controller:
        raise ConfigError("fly_flights", "controller", f"got {controller!r}, expected a "
                          f"[controller.NAME] of scenario {s.name!r}: " + ", ".join(s.controller))
    flights = _flown(flights, controller)
    s = flights[0]
    if not all(same_structure(s, f) for f in flights[1:]):
        raise ValueError("the flights of one batch may differ only in per-flight keys "
                         "(quadmfc.population.PER_FLIGHT); group the others into batches")
    entry = s.controller[controller]
    seeds = tuple(f.seed for f in flights)
    masses = np.array([f.payload.mass_kg for f in flights])
    cls = controllers.resolve(entry.kind)
    if contract and entry.kind not in controllers.BUILTIN:
        from quadmfc.testing import ensure_contract

        ensure_contract(entry.kind)
    n_ticks = int(round(s.duration_s * r.position_hz))
    log = Log(_signals(s, controller), n, n_ticks, s.name, batch_bytes(s, controller, n))

    models = [*forces.from_scenario(s, n, seeds), *force_models]
    plant = Plant(s, masses, bool(np.any(masses != s.payload.mass_kg)), nthread, models, rotors)
    v = plant.vehicle
    setup = controllers.Setup(
        n=n, dt=r.pos_dt, attitude_dt=r.ctrl_dt,
        nominal_mass_kg=per_flight(flights, lambda f: f.limits.nominal_mass_kg),
        inertia_kgm2=v.inertia_kgm2,
        tilt_max_rad=np.deg2rad(per_flight(flights, lambda f: f.limits.tilt_max_deg)),
        thrust_max_n=4 * v.thrust_max_n,
    )
    t = np.arange(n_ticks) * r.pos_dt
    traj = sample(s.reference, plant.start, t)
    mon = Monitor(s, n, plant.rest_z, s.start.on_floor, reference=traj.pos,
                  weight_n=(v.mass_kg + masses) * G, thrust_max_n=v.thrust_max_n)
    mon.events += _scenario_events(s, masses)
    hook = "__init__"
    try:
        ctrl = cls(stack_params([f.controller[controller].params for f in flights]), setup)
        hook = "reset"
        ctrl.reset(plant.qpos[:, 0:3].copy(), plant.qvel[:, 0:3].copy(), plant.act.sum(axis=1))
        hook = "attitude_loop"
        att = controllers.attitude_loop(ctrl, s.attitude, setup)
    except controllers.CONTAINED as err:
        _controller_error(mon, range(n), 0.0, f"{controllers.error_summary(err)} in {hook}")
    else:
        loop = _Loop(plant, ctrl, att, Mixer(v.geometry),
                     (*sensors.from_scenario(s, seeds, n_ticks), *sensor_effects),
                     (*sensors.attitude_from_scenario(s, seeds, n_ticks), *attitude_effects))

    log.data["t"][:] = t
    log.data["ref_pos"][:], log.data["ref_vel"][:], log.data["ref_acc"][:] = (
        traj.pos, traj.vel, traj.acc)

    interrupted, tick = False, [0]
    try:
        if mon.alive.any():
            with np.errstate(all="ignore"):
                _run(loop, log, mon, traj, t, s, progress, tick)
    except KeyboardInterrupt:
        mon.interrupt(float(t[tick[0]]))
        interrupted = True
    if progress is not None:
        progress(1.0)
    for i, st in enumerate(mon.status):
        if st is not None:
            log.end(i, int(round(st.t_s * r.position_hz)) + 1)
    out = FlightLog(
        flights=tuple(flights), controller=controller, kind=entry.kind, vehicle=v,
        signals=log.signals, data=MappingProxyType(log.data),
        status=mon.final(float(s.duration_s)),
        events=tuple(sorted(mon.events, key=lambda e: e.t_s)),
    )
    if interrupted:
        raise FlightInterrupted(out)
    return out


def _per_flight_values(name: str, values: Any, n: int, default: Any) -> list:
    """``values`` (one per flight, or None: ``default`` for each) as a list of ``n``."""
    if values is None:
        return [default] * n
    if isinstance(values, str | bytes) or not isinstance(values, Iterable):
        raise ConfigError("fly", name, f"got {type(values).__name__}, expected one value per "
                          "flight (a list)")
    values = list(values)
    if len(values) != n:
        raise ConfigError("fly", name, f"got {len(values)} values, expected one per flight: "
                          f"n = {n}")
    return values


def _flown(flights: Sequence[Scenario], controller: str) -> list[Scenario]:
    """The flights with their controller's table validated (:func:`quadmfc.scenario.flown`),
    once per controller table that flights share."""
    done: dict[int, Scenario] = {}
    out = []
    for f in flights:
        key = id(f.controller)
        if key not in done:
            done[key] = flown(f, controller)
        ready = done[key]
        out.append(f if ready is f else replace(f, controller=ready.controller))
    return out


def _controller_error(mon: Monitor, rows, t: float, why: str) -> None:
    """End the flights ``rows`` still alive at ``t`` (s) by the controller's fault."""
    for i in rows:
        if mon.alive[i]:
            message = f"{CONTROLLER_ERROR}: {why} at t = {t:.2f} s"
            mon.status[i] = Status(CONTROLLER_ERROR, float(t), message)
            mon.events.append(Event(float(t), int(i), CONTROLLER_ERROR, message))
            mon.alive[i] = False


def _read_only(a: np.ndarray) -> np.ndarray:
    """A view of ``a`` that raises on a write (``a`` itself stays writeable)."""
    view = a.view()
    view.flags.writeable = False
    return view


MEASURED = ("pos", "vel", "euler", "quat", "omega", "specific_force")


def _frozen(meas: controllers.Measurement) -> controllers.Measurement:
    """``meas`` with each array a sensor effect made read-only too."""
    changed = {name: _read_only(getattr(meas, name)) for name in MEASURED
               if getattr(meas, name).flags.writeable}
    return replace(meas, **changed) if changed else meas


def _scenario_events(s: Scenario, masses: np.ndarray) -> list[Event]:
    out = [Event(0.0, i, "payload", f"payload {m:.3g} kg attached")
           for i, m in enumerate(masses) if m > 0]
    for f in s.motor_fault:
        out.append(Event(f.start_s, -1, "motor_fault",
                         f"rotor {f.rotor} keeps {100 * f.effectiveness:.3g} % of its thrust"))
    for d in s.disturbance:
        kind = "impulse" if d.duration_s <= 0.05 else "force"
        out.append(Event(d.start_s, -1, kind,
                         f"force {[f'{x:.4g}' for x in d.force_n]} N for {d.duration_s:g} s "
                         f"({np.linalg.norm(d.force_n) * d.duration_s:.4g} N s)"))
    return out


def _run(loop: _Loop, log: Log, mon: Monitor, traj, t: np.ndarray, s: Scenario,
         progress: Callable[[float], None] | None, tick: list[int]) -> None:
    """The position ticks; ``tick[0]`` follows the tick being flown."""
    r = s.rates
    plant, ctrl, att, mixer = loop.plant, loop.ctrl, loop.attitude, loop.mixer
    qpos, qvel = plant.qpos, plant.qvel
    # live views of the batch's state, read-only for a controller's own attitude loop
    body_quat, body_rates = _read_only(qpos[:, 3:7]), _read_only(qvel[:, 3:6])
    d = log.data
    pos_log, vel_log, quat_log, euler_log = d["pos"], d["vel"], d["quat"], d["euler"]
    omega_log = d["omega"]
    # what the controller reads is read-only: a write raises (a controller_error), never
    # changes the logged truth, the plant's state or the reference
    ro_pos, ro_vel, ro_quat, ro_euler, ro_omega, ro_force = map(_read_only, (
        pos_log, vel_log, quat_log, euler_log, omega_log, plant.specific_force))
    ref_pos, ref_vel, ref_acc = map(_read_only, (traj.pos, traj.vel, traj.acc))
    check = controllers.CommandCheck(len(qpos), getattr(ctrl, "DIAGNOSTICS", ()))
    att_effects = loop.attitude_effects
    n_ticks, A = len(t), r.attitude_per_position
    sat_now = np.zeros(len(qpos), dtype=bool)
    every = max(1, n_ticks // 100)
    diagnostics = [sig.name for sig in getattr(ctrl, "DIAGNOSTICS", ())]
    samplers = [m for m in plant.forces if hasattr(m, "sample")]
    ids = None  # all flights, until some end
    for k in range(n_ticks):
        tick[0], tk = k, float(t[k])
        # 1. the truth at t_k, straight into the log
        pos_log[:, k], vel_log[:, k] = qpos[:, 0:3], qvel[:, 0:3]
        quat_log[:, k], omega_log[:, k] = qpos[:, 3:7], qvel[:, 3:6]
        euler = euler_from_quat(quat_log[:, k])
        euler_log[:, k] = euler
        d["acc"][:, k] = plant.qacc[:, 0:3]
        d["rotor_thrust"][:, k] = plant.rotor_thrust()
        d["specific_force"][:, k] = plant.specific_force
        # 2. what the controllers measure: the attitude-rate sample of t_k, then the rest
        quat, rates = ro_quat[:, k], ro_omega[:, k]
        if att_effects:
            for effect in att_effects:
                quat, rates = effect.apply(k * A, quat, rates)
            meas_euler = euler_from_quat(quat)
        else:
            meas_euler = ro_euler[:, k]
        meas = controllers.Measurement(tk, ro_pos[:, k], ro_vel[:, k], meas_euler, quat,
                                       rates, ro_force)
        if loop.effects or att_effects:
            for effect in loop.effects:
                meas = effect.apply(k, meas)
            meas = _frozen(meas)
        d["meas_pos"][:, k], d["meas_vel"][:, k] = meas.pos, meas.vel
        d["meas_quat"][:, k], d["meas_euler"][:, k] = meas.quat, meas.euler
        d["meas_omega"][:, k] = meas.omega
        d["meas_specific_force"][:, k] = meas.specific_force
        # 3. the position controller; what it breaks ends its flights (controller_error)
        try:
            cmd = ctrl.update(meas, controllers.Reference(ref_pos[k], ref_vel[k], ref_acc[k],
                                                          traj.yaw))
            problem = check.shape(cmd)
        except controllers.CONTAINED as err:
            problem = f"{controllers.error_summary(err)} in update"
        if problem is not None:
            _controller_error(mon, range(len(qpos)), tk, problem)
            return
        bad = check.non_finite(cmd, meas)
        if bad is not None:
            for i, why in bad.items():
                _controller_error(mon, (i,), tk, why)
            if not mon.alive.any():
                return
            ids = np.flatnonzero(mon.alive)
        d["thrust_cmd"][:, k], d["attitude_cmd"][:, k] = cmd.thrust, cmd.attitude
        d["accel_cmd"][:, k] = cmd.acceleration
        for name in diagnostics:
            d[name][:, k] = cmd.diagnostics[name]
        # 4. the monitor
        if mon.check(k, tk, qpos, qvel, plant.bad_state(), cmd.thrust, cmd.attitude):
            if not mon.alive.any():
                return
            ids = np.flatnonzero(mon.alive)
        # what the force models log at t_k (the wind), before its attitude ticks use it
        for model in samplers:
            for name, value in model.sample(tk).items():
                d[name][:, k] = value
        # 5. the attitude loop, mixer and physics, the command held for the position period
        sat_now[:] = False
        try:
            att.set_target(cmd)
        except controllers.CONTAINED as err:
            _controller_error(mon, range(len(qpos)), tk,
                              f"{controllers.error_summary(err)} in attitude_loop")
            return
        for j in range(A):
            if j or not att_effects:  # tick 0's measured sample was taken above
                quat, rates = body_quat, body_rates
                for effect in att_effects:
                    quat, rates = effect.apply(k * A + j, quat, rates)
            try:
                torque = att.update(quat, rates)
            except controllers.CONTAINED as err:
                _controller_error(mon, range(len(qpos)), tk + j * r.ctrl_dt,
                                  f"{controllers.error_summary(err)} in attitude_loop")
                return
            thrusts = mixer.mix(cmd.thrust, torque)
            if mixer.any_saturated:
                sat_now |= mixer.saturated
            plant.step(tk + j * r.ctrl_dt, thrusts, ids)
        if plant.forces:
            d["ext_force"][:, k] = plant.take_mean_force(r.pos_dt)
        else:
            d["ext_force"][:, k] = 0.0
        if sat_now.any():
            d["saturated"][:, k] = sat_now & mon.alive
        mon.saturation(tk, sat_now)
        if progress is not None and k % every == 0:
            progress(k / n_ticks)
