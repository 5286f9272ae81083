"""The closed loop: a sequence of stages, each at its own fixed rate, over a batch of flights.

Rates (scenario ``[rates]``): physics ``sim_dt`` = 1/physics_hz; the attitude loop runs every
``substeps`` physics steps (``ctrl_dt``); the position loop every ``attitude_per_position``
attitude ticks. Each loop measures at its own rate and its command is held until its next
update. One flight is a batch of one: the same code flies one flight or thousands.

Each position tick k, at t[k]:
1. the true state is logged (:mod:`quadmfc.flight.signals` declares every signal);
2. the sensors turn the truth into what the controller measures (:mod:`quadmfc.world.sensors`):
   the attitude-rate effects first (the attitude and body rates that the attitude loop also
   reads at t_k), then the position-rate ones; both are logged beside the truth;
3. the position controller turns measurement and reference into a command
   (:mod:`quadmfc.controllers`), logged with its diagnostics;
4. the monitor decides which flights end (:mod:`quadmfc.flight.monitor`);
5. for each attitude tick of the period, the attitude-rate sensors (if any) give the attitude
   loop its measurement, the attitude loop and mixer turn the command into rotor thrusts and
   the plant steps the physics with the rotors' faults and the force models' wrenches
   (:mod:`quadmfc.flight.plant`, :mod:`quadmfc.world.actuators`, :mod:`quadmfc.world.forces`).

:class:`Loop` holds these stages; one :meth:`Loop.step` flies stages 3 to 5 of tick k, then
stages 1 and 2 of tick k + 1 (so that its ``measurement`` is there to read between steps: the
order of the operations is the same). :func:`quadmfc.flight.sim.fly` and
:func:`~quadmfc.flight.sim.fly_flights` step a Loop to its end (:func:`run_to_end`).

Why above 400 lines: the stages share one batch's state (the log's arrays, the plant, the
command held for the period, the flights still flying), and the order in which they read and
write it is the loop's contract (bit-identical flights); :class:`Loop` keeps that order in one
place, with the checks of what a user gives :meth:`Loop.step`, and after a partial
:meth:`Loop.reset` gathers row by row what the batches of its flights (its parts) give.
"""

import numbers
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from quadmfc import controllers
from quadmfc.controllers.contract import ensure_contract
from quadmfc.flight import population
from quadmfc.flight.attitude import euler_from_quat
from quadmfc.flight.engine import CALLBACK, CALLBACK_USERDATA, attitude_tick, is_default, joined
from quadmfc.flight.engine import choose as choose_engine
from quadmfc.flight.flightlog import CONTROLLER_ERROR, INTERRUPTED, Event, FlightLog, Status
from quadmfc.flight.memory import Log, batch_bytes, logged_signals
from quadmfc.flight.mixer import CompiledMixer, Mixer
from quadmfc.flight.monitor import Monitor
from quadmfc.flight.plant import Plant
from quadmfc.flight.reference import demand, sample
from quadmfc.flight.stacking import per_flight, stack_params
from quadmfc.flight.vehicle import G, default
from quadmfc.scenario import SEED_END, Scenario, flown, validate
from quadmfc.schema import ConfigError
from quadmfc.world import actuators, forces, sensors
from quadmfc.world.contract import ensure_world_contract
from quadmfc.world.setup import WorldSetup
from quadmfc.world.setup import signals as signals_of


class FlightInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`fly`: ``log`` holds the flights so far (status ``interrupted``)."""

    def __init__(self, log: FlightLog):
        super().__init__("interrupted")
        self.log = log


def run_to_end(loop: "Loop") -> FlightLog:
    """``loop`` stepped until every flight is done, then its log (what :func:`fly` returns);
    Ctrl-C raises FlightInterrupted (from the step, or between two)."""
    try:
        while not loop._over or (loop._groups and not loop.done.all()):
            loop.step()
    except FlightInterrupted:
        raise
    except KeyboardInterrupt:
        loop._interrupt()
        raise FlightInterrupted(loop.log()) from None
    return loop.log()


class Loop:
    """The closed loop of a batch of ``n`` flights, one position period per :meth:`step`: what
    :func:`fly` runs to the end, for those who drive it themselves (a learned policy, a live
    viewer, a stage of their own).

    ``Loop(scenario, controller="ipd", n=1, seeds=None, payload_mass_kg=None, vary=None,
    **options)`` takes :func:`fly`'s arguments (``vary``: each flight's own values of
    per-flight keys, one batch), ``Loop.from_flights(flights, controller, **options)``
    :func:`fly_flights`'s; they are validated alike (one :class:`ConfigError` naming the bad
    one). A controller that fails in ``__init__``, ``reset`` or its attitude loop ends every
    flight ``controller_error`` at once (``done`` all true).

    Rates: ``Setup.dt`` = ``Rates.pos_dt`` (s) is the position period, one :meth:`step`;
    ``Setup.attitude_dt`` = ``Rates.ctrl_dt`` (s) is the attitude period, one
    ``step(thrusts=...)``; ``attitude_per_position`` attitude periods make a position period.
    Frames: world ENU (m, m/s), body z up, MuJoCo quaternions w x y z.

    - :meth:`step` flies one position period of every flight that is not ``done``: the
      controller (or the given command), the monitor, then the attitude loop, mixer and
      physics for each attitude period, the command held. The next tick's truth is then logged
      and the sensors give its ``measurement``.
    - ``step(command=...)`` uses the given :class:`~quadmfc.controllers.Command` (or a
      ``(thrust (n,) N, attitude (n, 3) rad)`` pair) instead of calling the controller, whose
      state then does not advance. The log's ``thrust_cmd``, ``attitude_cmd``, ``accel_cmd``
      and diagnostics are the given command's (NaN for what it does not give: a pair has no
      ``accel_cmd``). Rows that are NaN or inf from a finite measurement end those flights
      ``controller_error``, as the controller's own would; a command of a wrong shape raises
      ConfigError.
    - ``step(thrusts=...)``: rotor thrusts (n, 4) N, clipped to the rotors' range (the clipped
      ones logged as ``saturated``), applied for ONE attitude period; the attitude loop and
      mixer are skipped (their state and the attitude-rate sensor effects do not advance).
      The position-rate stages run once every ``attitude_per_position`` such steps: at the
      first of a period the monitor checks the tick (with the commanded thrust = the sum of the
      given rotor thrusts, and the measured attitude in place of an attitude command) and the
      log's ``thrust_cmd`` is that sum, ``attitude_cmd`` and ``accel_cmd`` NaN; after the last
      the next tick's truth and measurement are taken. ``step(command=...)`` and ``step()``
      are refused in the middle of a period. On the control callback (the default where it
      can fly) these periods fly the ``numba`` path; asked for by name
      (``engine="numba-callback"``), it refuses them (a ConfigError naming ``thrusts``).
    - ``done`` (n,) bool: the flight ended (the monitor, the controller's fault, or its
      duration flown). ``t`` (n,) s: each flight's time since its reset (the tick the next
      step flies). ``measurement`` and ``reference``: what the controller sees at that tick
      (read-only arrays).
    - :meth:`reset` starts every flight again from the scenario's start, optionally with new
      seeds (each flight's noise, sensors and turbulence re-seeded); ``reset(flights=mask)``
      only the flights of a boolean mask (n,), each then at its own time since its reset: they
      fly as a batch of their own (a part: its own stages, controller and ``Batch``), so each
      is bit for bit that flight alone from a fresh Loop and the others fly on untouched.
      ``t``, ``done``, ``measurement``, ``reference``, ``step`` and ``log`` are then row by
      row those of each flight's part; :func:`fly` never resets partially.
    - :meth:`log` returns the :class:`FlightLog` of each flight since its last reset. Once every
      flight is done it is the final log (statuses ``ok``, ``oscillating``... as :func:`fly`
      gives); before that it is a copy of the ticks flown so far (NaN after them), and the
      flights still flying have status ``interrupted`` ("still flying at t = ...").

    Stepping a Loop to its end with ``step()`` is :func:`fly`, bit for bit.
    """

    def __init__(self, scenario: Scenario, controller: str = "ipd", n: int = 1,
                 seeds: Sequence[int] | None = None,
                 payload_mass_kg: Sequence[float] | None = None,
                 vary: Mapping[str, Sequence[Any]] | None = None, **options: Any):
        validate(scenario, "fly: scenario")
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise ConfigError("fly", "n", f"got {n!r}, expected a whole number of flights >= 1")
        vary, names = _with_shorthands(vary, n, seeds, payload_mass_kg)
        self._build(population.flights(scenario, int(n), vary, names), controller, **options)

    @classmethod
    def from_flights(cls, flights: Sequence[Scenario], controller: str = "ipd",
                     **options: Any) -> "Loop":
        """A Loop of the batch ``flights`` (see :func:`fly_flights`: its arguments)."""
        loop = cls.__new__(cls)
        loop._build(flights, controller, **options)
        return loop

    def _build(
        self,
        flights: Sequence[Scenario],
        controller: str = "ipd",
        nthread: int | None = None,
        progress: Callable[[float], None] | None = None,
        force_models: Sequence[forces.ForceModel] = (),
        sensor_effects: Sequence[sensors.SensorEffect] = (),
        attitude_effects: Sequence[sensors.AttitudeEffect] = (),
        rotors: actuators.PerFlight | None = None,
        contract: bool = True,
        replace_forces: bool = True,
        engine: str | None = None,
    ) -> None:
        """Build every stage for ``flights`` (see :func:`fly_flights`), up to tick 0."""
        if (isinstance(flights, Scenario | str | bytes) or not isinstance(flights, Sequence)
                or not flights):
            raise ConfigError("fly_flights", "flights", f"got {type(flights).__name__}, "
                              "expected a non-empty sequence of Scenario")
        for i, f in enumerate(flights):
            validate(f, f"fly_flights: flights[{i}]", flights[0] if i else None)
        s, r, n = flights[0], flights[0].rates, len(flights)
        if not isinstance(controller, str) or controller not in s.controller:
            raise ConfigError("fly_flights", "controller", f"got {controller!r}, expected a "
                              f"[controller.NAME] of scenario {s.name!r}: "
                              + ", ".join(s.controller))
        flights = _flown(flights, controller)
        s = flights[0]
        if not population.one_batch(flights):
            raise ConfigError("fly_flights", "flights", "the flights of one batch may differ "
                              "only in per-flight keys (quadmfc.flight.population.PER_FLIGHT); "
                              "fly the others in separate batches (a sweep groups them)")
        # what reset() builds again
        self._again = dict(controller=controller, nthread=nthread, progress=progress,
                           force_models=force_models, sensor_effects=sensor_effects,
                           attitude_effects=attitude_effects, rotors=rotors, contract=contract,
                           replace_forces=replace_forces, engine=engine)
        asked, engine = not is_default(engine), choose_engine(engine)
        compiled = engine != "numpy"
        entry = s.controller[controller]
        masses = np.array([f.payload.mass_kg for f in flights])
        cls = controllers.resolve(entry.kind)
        twin = cls
        if compiled and cls.__module__.startswith("quadmfc.") and hasattr(cls, "compiled_twin"):
            twin = cls.compiled_twin()  # a built-in's compiled twin: the same commands
        cls, shaped = twin, twin is not cls
        if contract and entry.kind not in controllers.BUILTIN:
            ensure_contract(entry.kind)
        if contract:
            _world_contracts(s)
        n_ticks = int(round(s.duration_s * r.position_hz))
        given = (*force_models, *sensor_effects, *attitude_effects)
        log = Log(logged_signals(s, controller, given), n, n_ticks, s.name,
                  batch_bytes(s, controller, n, given))

        world = WorldSetup(n, tuple(f.seed for f in flights), r, s.duration_s, n_ticks,
                           default(s.vehicle))
        built = forces.build(flights, world)
        for model in built if compiled else ():
            if hasattr(model, "compile"):  # a built-in model's compiled twin
                model.compile()
        models = forces.combined(built, force_models, replace_forces)
        plant = Plant(s, masses, bool(np.any(masses != s.payload.mass_kg)), nthread, models,
                      rotors, flights, compiled,
                      CALLBACK_USERDATA if engine == CALLBACK else 0)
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
                      weight_n=(v.mass_kg + masses) * G, thrust_max_n=v.thrust_max_n,
                      demand=demand(traj, s.limits.nominal_mass_kg, G), compiled=compiled)
        mon.events += _scenario_events(flights, masses)
        hook, ctrl, att = "__init__", None, None
        try:
            ctrl = cls(stack_params([f.controller[controller].params for f in flights]), setup)
            hook = "reset"
            ctrl.reset(plant.qpos[:, 0:3].copy(), plant.qvel[:, 0:3].copy(),
                       plant.act.sum(axis=1))
            hook = "attitude_loop"
            att = controllers.attitude_loop(ctrl, s.attitude, setup, compiled)
        except controllers.CONTAINED as err:
            _controller_error(mon, range(n), 0.0, f"{controllers.error_summary(err)} in {hook}")
        log.data["t"][:] = t
        log.data["ref_pos"][:], log.data["ref_vel"][:], log.data["ref_acc"][:] = (
            traj.pos, traj.vel, traj.acc)

        self._flights, self._controller, self._kind = tuple(flights), controller, entry.kind
        self._s, self._n, self._n_ticks, self._A = s, n, n_ticks, r.attitude_per_position
        self._pos_dt, self._ctrl_dt = r.pos_dt, r.ctrl_dt
        self._log, self._d, self._mon, self._traj, self._time = log, log.data, mon, traj, t
        self._plant, self._ctrl, self._att = plant, ctrl, att
        self._mixer = CompiledMixer(v.geometry, n) if compiled else Mixer(v.geometry)
        self._engine = engine
        self._fused = attitude_tick(att, self._mixer) if compiled else None
        self._thrust_max = v.thrust_max_n
        self._effects: tuple = ()
        self._att_effects: tuple = ()
        if att is not None:
            position, attitude = sensors.build(flights, world, compiled)
            self._effects = (*position, *sensor_effects)
            self._att_effects = (*attitude, *attitude_effects)
        self._period = None  # the attitude period inside MuJoCo's step (quadmfc.flight.callback)
        if engine == CALLBACK:
            from quadmfc.flight import callback

            self._period = callback.attach(plant, att, self._mixer, self._fused,
                                           self._att_effects, self._A * r.substeps, r.ctrl_dt)
            self._engine = engine if self._period is not None else "numba"
        # the callback chosen by default flies step(thrusts=...) on the numba path, asked for
        # it refuses them; what flew is the log's engine (engine.joined)
        self._thrusts_refused = asked and self._period is not None
        self._flew: set[str] = set()
        self._progress, self._every = progress, max(1, n_ticks // 100)
        qpos, qvel = plant.qpos, plant.qvel
        self._qpos, self._qvel = qpos, qvel
        # live views of the batch's state, read-only for a controller's own attitude loop
        self._body_quat, self._body_rates = _read_only(qpos[:, 3:7]), _read_only(qvel[:, 3:6])
        # what the controller reads is read-only: a write raises (a controller_error), never
        # changes the logged truth, the plant's state or the reference
        d = log.data
        self._ro = tuple(map(_read_only, (d["pos"], d["vel"], d["quat"], d["euler"],
                                          d["omega"], plant.specific_force)))
        self._ref = tuple(_read_only(a) if a is not None else None
                          for a in (traj.pos, traj.vel, traj.acc, traj.jerk, traj.snap))
        diagnostics = getattr(ctrl, "DIAGNOSTICS", ())
        self._check = controllers.CommandCheck(n, diagnostics)
        # a built-in's compiled twin allocates its command's arrays in their shapes itself:
        # only their finiteness is checked per tick
        self._shaped = shaped
        self._given_check = controllers.CommandCheck(n)
        self._diagnostics = [sig.name for sig in diagnostics]
        # such a twin on the loop's own measurement (no sensor effect: arrays of known shapes)
        # writes its command straight into the log's rows (_update_into)
        self._into = (ctrl.update_into, tuple(d[name] for name in (
            "thrust_cmd", "attitude_cmd", "accel_cmd", *self._diagnostics))) if (
            shaped and ctrl is not None and not (self._effects or self._att_effects)) else None
        # what declares signals gives them (sample(t)); the effects' once the tick is measured
        self._samplers = [m for m in plant.forces if signals_of(type(m))]
        self._effect_samplers = [e for e in (*self._effects, *self._att_effects)
                                 if signals_of(type(e))]
        self._log_copies = None  # _sense's copies into the log, compiled on the numba engines
        if compiled:
            from quadmfc.flight import sensing

            self._log_copies = sensing.log_copies(d)
        self._sat_now = np.zeros(n, dtype=bool)
        self._ids = None  # all flights, until some end
        self._k, self._j = 0, 0  # the position tick flown next, the attitude tick in it
        self._meas: controllers.Measurement | None = None  # tick k's, once sensed
        self._cmd: controllers.Command | None = None  # held for the period
        self._over = not mon.alive.any() or n_ticks == 0
        self._final: FlightLog | None = None
        # after a partial reset (empty before): each owner (this Loop or a part), the rows it
        # flies and their rows there
        self._groups: list[tuple[Loop, np.ndarray, np.ndarray]] = []
        self._current = list(flights)

    # -- what a user reads --------------------------------------------------------------------

    @property
    def n(self) -> int:
        """The number of flights of the batch."""
        return self._n

    @property
    def flights(self) -> tuple[Scenario, ...]:
        """Each flight's scenario (seed and payload included): since its last reset."""
        return tuple(self._current) if self._groups else self._flights

    @property
    def done(self) -> np.ndarray:
        """(n,) bool: the flight has ended (monitor, controller's fault, duration flown or
        Ctrl-C): ``step`` no longer flies it."""
        if self._groups:
            return self._gathered(Loop._own_done)
        return self._own_done()

    def _own_done(self) -> np.ndarray:
        if self._over:
            return np.ones(self._n, dtype=bool)
        return ~self._mon.alive

    @property
    def t(self) -> np.ndarray:
        """(n,) s: each flight's time since its reset, at the tick the next step flies (its
        duration once flown)."""
        if self._groups:
            return self._gathered(Loop._own_t)
        return self._own_t()

    def _own_t(self) -> np.ndarray:
        k = self._k
        tk = self._time[k] if k < self._n_ticks else self._n_ticks * self._pos_dt
        return np.full(self._n, tk)

    @property
    def measurement(self) -> controllers.Measurement:
        """What the controller measures at the current tick (read-only arrays, the sensors'
        effects applied), taken once per tick. Once every flight is done: the last tick's, if
        the flights ended within it (the monitor, a fault, Ctrl-C); a RuntimeError when their
        duration was flown or nothing flew (there is no tick left to measure). After a partial
        reset the rows are at their own ticks: ``t`` is then each row's time (n,) s, and a row
        with no tick left to measure is NaN (the RuntimeError only when no row has one)."""
        if self._groups:
            return self._joined_measurement()
        return self._own_measurement()

    def _own_measurement(self) -> controllers.Measurement:
        if self._meas is None and not self._over:
            with np.errstate(all="ignore"):
                self._sense()
        if self._meas is None:
            raise RuntimeError("Loop.measurement: every flight is done and no tick is left to "
                               "measure (its duration flown, or its controller failed before "
                               "the first tick): reset() to fly again")
        return self._meas

    @property
    def reference(self) -> controllers.Reference:
        """The reference at the current tick: position (3,) m, velocity (3,) m/s,
        acceleration (3,) m/s^2, jerk and snap (or None) (world ENU, read-only) and yaw (rad).
        After a partial reset, each row's at its own tick: (n, 3) arrays (jerk and snap None
        unless every row has them), yaw a number if the rows' agree, else (n,) rad."""
        if self._groups:
            return self._joined_reference()
        return self._own_reference()

    def _own_reference(self) -> controllers.Reference:
        return self._reference_at(min(self._k, self._n_ticks - 1))

    def _reference_at(self, k: int) -> controllers.Reference:
        pos, vel, acc, jerk, snap = self._ref
        return controllers.Reference(pos[k], vel[k], acc[k], float(self._traj.yaw[k]),
                                     None if jerk is None else jerk[k],
                                     None if snap is None else snap[k])

    # -- stepping -----------------------------------------------------------------------------

    def step(self, command: Any = None, thrusts: Any = None) -> np.ndarray:
        """One position period (``command``: None for the controller's own, a Command or a
        ``(thrust, attitude)`` pair), or with ``thrusts`` (n, 4) N one attitude period. Flights
        that are done are not flown; returns ``done``. Ctrl-C ends the flights still flying
        ``interrupted`` and raises :class:`FlightInterrupted` with the log (the Loop is then
        done until :meth:`reset`)."""
        if command is not None and thrusts is not None:
            raise ConfigError("Loop.step", "thrusts", "got both a command and thrusts, "
                              "expected one of them")
        if thrusts is not None:
            thrusts = self._given_thrusts(thrusts)
        elif command is not None:
            command = self._given_command(command)
        owners = self._groups or ((self, None, None),)
        for loop, rows, _ in owners:  # what a part still flying refuses, before any flies
            if rows is None or not loop._over:
                loop._steppable(thrusts is not None)
        try:
            with np.errstate(all="ignore"):
                for loop, rows, local in owners:
                    if loop._over:
                        continue
                    if rows is not None:
                        given = (_rows_of(command, rows, local, loop._n) if thrusts is None
                                 else _rows_of(thrusts, rows, local, loop._n))
                    else:
                        given = command if thrusts is None else thrusts
                    if thrusts is None:
                        loop._tick(given)
                    else:
                        loop._thrust_tick(given)
        except KeyboardInterrupt:
            self._interrupt()
            raise FlightInterrupted(self.log()) from None
        return self.done

    def _steppable(self, thrusts: bool) -> None:
        """A ConfigError if this batch cannot fly the step asked (thrusts or a position step)."""
        if thrusts and self._thrusts_refused:
            raise ConfigError("Loop.step", "thrusts", f"the {CALLBACK} engine asked for flies "
                              "whole position periods only: fly thrusts with engine='numba' "
                              "or the default (engine=None)")
        if not thrusts and self._j:
            raise ConfigError("Loop.step", "command", f"got a position step {self._j} of "
                              f"{self._A} attitude periods into a period of thrusts: finish "
                              "it with step(thrusts=...)")

    def reset(self, seeds: Sequence[int] | None = None, flights: Any = None) -> None:
        """Flights back to the scenario's start, each at time zero since its own reset:
        every flight (``flights`` None), or those of the boolean mask ``flights`` (n,); with
        the given ``seeds`` (one per flight reset, in row order; default: each keeps its own).

        A partial reset flies the reset flights as a batch of their own, built from their
        scenarios as a fresh Loop would (stages, controller and random streams anew), in its
        own ``mujoco.batch.Batch``; the other flights go on in theirs, untouched. So a reset
        flight is bit for bit that flight flown alone from a fresh Loop, and the others bit for
        bit as if no reset had happened. A mask of no flight resets nothing. Refused (one
        ConfigError naming ``flights``) for a Loop given ``force_models``, ``sensor_effects``
        or ``attitude_effects`` objects: they are built for the whole batch (name them in the
        scenario's ``[[forces]]`` and ``[[sensors.effects]]`` instead)."""
        if "_again" not in self.__dict__:
            raise ConfigError("Loop.reset", "flights", "got a Loop that is not built, expected "
                              "one made by Loop(scenario, ...) or Loop.from_flights(...)")
        mask = self._mask(flights)
        rows = np.arange(self._n) if mask is None else np.flatnonzero(mask)
        seeds = _per_flight_values("seeds", seeds, len(rows), None, "Loop.reset",
                                   "one per flight reset")
        current = self.flights
        if seeds and seeds[0] is None:
            seeds = [current[i].seed for i in rows]
        _check_seeds("Loop.reset", seeds)
        again = [replace(current[i], seed=int(seed)) for i, seed in zip(rows, seeds, strict=True)]
        if len(rows) == self._n:
            self._build(again, **self._again)
        elif len(rows):
            self._reset_rows(rows, again)

    def _mask(self, flights: Any) -> np.ndarray | None:
        """``flights`` as a boolean mask (n,), None for every flight; a ConfigError naming
        ``flights`` if it is not one."""
        if flights is None:
            return None
        try:
            mask = np.asarray(flights)
        except (TypeError, ValueError):
            mask = None
        if mask is None or mask.dtype != bool or mask.shape != (self._n,):
            got = (f"dtype {mask.dtype}, shape {mask.shape}" if mask is not None
                   else type(flights).__name__)
            raise ConfigError("Loop.reset", "flights", f"got {got}, expected a boolean mask "
                              f"of shape ({self._n},) (True: reset that flight)")
        return mask

    def _reset_rows(self, rows: np.ndarray, flights: list[Scenario]) -> None:
        """The flights ``rows`` start again as a part of their own (see :meth:`reset`)."""
        given = self._again
        objects = [name for name in ("force_models", "sensor_effects", "attitude_effects")
                   if given[name]]
        if objects:
            raise ConfigError("Loop.reset", "flights", "got a partial reset of a Loop given "
                              f"{' and '.join(objects)} objects, built for its whole batch: "
                              "reset every flight (flights=None), or name them in the "
                              "scenario's [[forces]] / [[sensors.effects]]")
        options = dict(given, progress=None, contract=False)
        if given["rotors"] is not None:
            options["rotors"] = given["rotors"].rows(rows)
        part = Loop.from_flights(flights, **options)
        if not self._groups:  # every row its own here
            self._owner = [self] * self._n
            self._local = np.arange(self._n)
        for j, i in enumerate(rows):
            self._owner[i]._retire(int(self._local[i]))
            self._owner[i], self._local[i] = part, j
            self._current[i] = flights[j]
        groups: dict[int, tuple[Loop, list[int]]] = {}
        for i, owner in enumerate(self._owner):
            groups.setdefault(id(owner), (owner, []))[1].append(i)
        self._groups = [(owner, np.array(members), self._local[members])
                        for owner, members in groups.values()]

    def _retire(self, row: int) -> None:
        """Row ``row`` of this batch flies no more (it was reset into another part): it is
        not stepped again and its status is never read."""
        alive = self._mon.alive
        alive[row] = False
        self._ids = np.flatnonzero(alive)
        if not alive.any():
            self._over = True

    def _gathered(self, get: Callable[["Loop"], np.ndarray]) -> np.ndarray:
        """``get(owner)``'s rows of each row's owner, as one (n, ...) array."""
        out = None
        for loop, rows, local in self._groups:
            values = np.asarray(get(loop))[local]
            if out is None:
                out = np.empty((self._n, *values.shape[1:]), dtype=values.dtype)
            out[rows] = values
        return out

    def _joined_measurement(self) -> controllers.Measurement:
        got, out = {}, {}
        for loop, _, _ in self._groups:
            try:
                got[id(loop)] = loop._own_measurement()
            except RuntimeError:
                got[id(loop)] = None
        if not any(m is not None for m in got.values()):
            raise RuntimeError("Loop.measurement: every flight is done and no tick is left to "
                               "measure: reset() to fly again")
        for name in ("t", *MEASURED):
            def field(loop, name=name):
                m = got[id(loop)]
                if m is None:
                    width = () if name == "t" else np.shape(getattr(
                        next(x for x in got.values() if x is not None), name))[1:]
                    return np.full((loop._n, *width), np.nan)
                value = getattr(m, name)
                return np.full(loop._n, value) if name == "t" else value
            out[name] = _read_only(self._gathered(field))
        return controllers.Measurement(**out)

    def _joined_reference(self) -> controllers.Reference:
        refs = {id(loop): loop._own_reference() for loop, _, _ in self._groups}
        out = {}
        for name in ("pos", "vel", "acc", "jerk", "snap"):
            if any(getattr(r, name) is None for r in refs.values()):
                out[name] = None
                continue
            out[name] = _read_only(self._gathered(lambda lp, name=name: np.broadcast_to(
                getattr(refs[id(lp)], name), (lp._n, 3))))
        yaw = {r.yaw for r in refs.values()}
        out["yaw"] = (yaw.pop() if len(yaw) == 1 else
                      _read_only(self._gathered(lambda lp: np.full(lp._n, refs[id(lp)].yaw))))
        return controllers.Reference(**out)

    def log(self) -> FlightLog:
        """The :class:`FlightLog` of each flight since its last reset (see the class
        docstring: final once every flight is done, else a copy of the ticks so far). After a
        partial reset each row holds its own flight from its reset: its samples from its own
        time zero (``t`` and the reference are the scenario's, the same for every row), its
        status and events; ``flights`` the scenarios flown (their seeds)."""
        if self._groups:
            return self._joined_log()
        return self._own_log()

    def _own_log(self) -> FlightLog:
        if self._over:
            if self._final is None:
                self._final = self._finish()
            return self._final
        k = self._k
        data = {name: a.copy() for name, a in self._d.items()}
        per_flight = [sig for sig in self._log.signals if not sig.shared]
        status = []
        for i, st in enumerate(self._mon.status):
            after = k if st is None else int(round(st.t_s * self._s.rates.position_hz)) + 1
            for sig in per_flight:
                data[sig.name][i, after:] = False if sig.kind == "bool" else np.nan
            tk = float(self._time[k])
            status.append(st if st is not None else Status(
                INTERRUPTED, tk, f"still flying at t = {tk:.2f} s (Loop.log before the end)"))
        return self._flight_log(data, tuple(status))

    def _joined_log(self) -> FlightLog:
        """Each row's flight from the log of the part that flies it (see :meth:`log`)."""
        logs = {id(loop): loop._own_log() for loop, _, _ in self._groups}
        first = next(iter(logs.values()))
        data = {}
        for sig in self._log.signals:
            name = sig.name
            data[name] = (first.data[name] if sig.shared else
                          self._gathered(lambda lp, name=name: logs[id(lp)].data[name]))
        status: list[Status | None] = [None] * self._n
        events: list[Event] = []
        alike: dict[Event, list[int]] = {}  # an event of all a part's flights: their rows
        for loop, rows, local in self._groups:
            lg = logs[id(loop)]
            to_row = dict(zip(local.tolist(), rows.tolist(), strict=True))
            for j, i in to_row.items():
                status[i] = lg.status[j]
            events += [replace(e, flight=to_row[e.flight]) for e in lg.events
                       if e.flight in to_row]
            for e in lg.events:
                if e.flight == -1:
                    alike.setdefault(e, []).extend(to_row.values())
        for e, rows in alike.items():  # one for all if every row has it, else one per row
            events += [e] if len(rows) == self._n else [replace(e, flight=i) for i in rows]
        # a part may have flown another path (the callback's slots all taken): never one label
        # for flights it does not describe
        engine = joined(lg.engine for lg in logs.values())
        return replace(first, flights=tuple(self._current), data=MappingProxyType(data),
                       status=tuple(status), events=tuple(sorted(events, key=lambda e: e.t_s)),
                       engine=engine)

    # -- the stages ---------------------------------------------------------------------------

    def _sense(self) -> None:
        """Stages 1 and 2 of tick k: the truth at t_k into the log, and what the controllers
        measure (the attitude-rate sample of t_k, then the rest)."""
        k, d, plant, qpos, qvel = self._k, self._d, self._plant, self._qpos, self._qvel
        copies, att_effects = self._log_copies, self._att_effects
        effects = bool(self._effects or att_effects)
        if copies is not None:  # the numba engines: one compiled call, the Euler angles in it
            # (numpy's own loops) and, with no sensor effect, the measurement (the truth)
            kernel, truth, measured, loops = copies
            kernel(k, not effects, qpos, qvel, plant.qacc, plant.rotor_thrust(),
                   plant.specific_force, truth, measured, loops)
        else:
            d["pos"][:, k], d["vel"][:, k] = qpos[:, 0:3], qvel[:, 0:3]
            d["quat"][:, k], d["omega"][:, k] = qpos[:, 3:7], qvel[:, 3:6]
            d["acc"][:, k] = plant.qacc[:, 0:3]
            d["rotor_thrust"][:, k] = plant.rotor_thrust()
            d["specific_force"][:, k] = plant.specific_force
            d["euler"][:, k] = euler_from_quat(d["quat"][:, k])
        ro_pos, ro_vel, ro_quat, ro_euler, ro_omega, ro_force = self._ro
        quat, rates = ro_quat[:, k], ro_omega[:, k]
        if att_effects:
            for effect in att_effects:
                quat, rates = effect.apply(k * self._A, quat, rates)
            meas_euler = euler_from_quat(quat)
        else:
            meas_euler = ro_euler[:, k]
        self._tk = tk = float(self._time[k])  # what the position tick's stages read
        meas = controllers.Measurement(tk, ro_pos[:, k], ro_vel[:, k], meas_euler, quat, rates,
                                       ro_force)
        if effects:
            for effect in self._effects:
                meas = effect.apply(k, meas)
            meas = _frozen(meas)
        if effects or copies is None:
            d["meas_pos"][:, k], d["meas_vel"][:, k] = meas.pos, meas.vel
            d["meas_quat"][:, k], d["meas_euler"][:, k] = meas.quat, meas.euler
            d["meas_omega"][:, k] = meas.omega
            d["meas_specific_force"][:, k] = meas.specific_force
        for effect in self._effect_samplers:
            for name, value in effect.sample(tk).items():
                d[name][:, k] = value
        self._meas = meas

    def _tick(self, given: controllers.Command | None) -> None:
        """Position tick k: stages 3 to 5, then stages 1 and 2 of tick k + 1."""
        if self._meas is None:
            self._sense()
        if not self._command(given, None if given is None else _for_check(given), None):
            return
        cmd, att, mixer, plant = self._cmd, self._att, self._mixer, self._plant
        tk, ctrl_dt, ids = self._tk, self._ctrl_dt, self._ids
        k_att, att_effects, sat_now = self._k * self._A, self._att_effects, self._sat_now
        body_quat, body_rates = self._body_quat, self._body_rates
        sat_now[:] = False
        try:
            att.set_target(cmd)
        except controllers.CONTAINED as err:
            self._all_failed(tk, f"{controllers.error_summary(err)} in attitude_loop")
            return
        quat, rates = self._meas.quat, self._meas.omega
        fused, thrust, n = self._fused, np.asarray(cmd.thrust, dtype=float), self._n
        plant.air_contacts(self._pos_dt)
        if self._period is not None:
            inside = self._period.covers(tk)  # a pulse's period flies the numba path
            self._flown(CALLBACK if inside else "numba")
            if inside:  # the whole period inside one Batch.step
                plant.clear_wrench()
                self._period.fly(tk, thrust, ids, sat_now)
                self._end_period(tk)
                return
        for j in range(self._A):
            if j or not att_effects:  # tick 0's measured sample was taken when sensing
                quat, rates = body_quat, body_rates
                for effect in att_effects:
                    quat, rates = effect.apply(k_att + j, quat, rates)
            if fused is not None:  # the compiled built-ins in one call, then the physics
                thrusts = np.empty((n, 4))
                fused(quat, rates, thrust, sat_now, thrusts)
                plant.step(tk + j * ctrl_dt, thrusts, ids)
                continue
            try:
                torque = att.update(quat, rates)
            except controllers.CONTAINED as err:
                self._all_failed(tk + j * ctrl_dt,
                                 f"{controllers.error_summary(err)} in attitude_loop")
                return
            thrusts = mixer.mix(cmd.thrust, torque)
            if mixer.any_saturated:
                sat_now |= mixer.saturated
            plant.step(tk + j * ctrl_dt, thrusts, ids)
        self._end_period(tk)

    def _flown(self, path: str) -> None:
        """A position period of a loop that has the callback flew ``path``: the log's engine
        names every path its flights flew (engine.joined)."""
        if path not in self._flew:
            self._flew.add(path)
            self._engine = joined(self._flew)

    def _thrust_tick(self, thrusts: np.ndarray) -> None:
        """One attitude period of ``thrusts`` (n, 4) N, clipped; the position-rate stages at
        the first and after the last of a period."""
        if self._j == 0:
            if self._meas is None:
                self._sense()
            held = controllers.Command(thrusts.sum(axis=1), self._nan3, self._nan3)
            if not self._command(held, None, self._meas.euler):
                return
            self._sat_now[:] = False
            self._plant.air_contacts(self._pos_dt)
            if self._period is not None:  # thrust ticks fly numba, the callback idle
                self._flown("numba")
        tk = float(self._time[self._k])
        clipped = np.clip(thrusts, 0.0, self._thrust_max)
        self._sat_now |= (clipped != thrusts).any(axis=1)
        self._plant.step(tk + self._j * self._ctrl_dt, clipped, self._ids)
        self._j += 1
        if self._j == self._A:
            self._j = 0
            self._end_period(tk)

    def _command(self, given: controllers.Command | None, checked: controllers.Command | None,
                 attitude: np.ndarray | None) -> bool:
        """Stages 3 and 4 of tick k: the command (the controller's, or ``given``, whose
        finiteness is checked on ``checked``: None for none) logged, the monitor's check
        (``attitude``: what it takes for the attitude command, default the command's), the
        force models' samples; False when no flight is left."""
        k, d, mon, meas, tk = self._k, self._d, self._mon, self._meas, self._tk
        logged = finite = False
        if given is None:
            # the position controller; what it breaks ends its flights (controller_error)
            check = self._check
            try:
                if self._into is not None:
                    cmd, finite = self._update_into(meas, k)
                    logged = True
                else:
                    cmd = self._ctrl.update(meas, self._reference_at(k))
                problem = None if self._shaped else check.shape(cmd)
            except controllers.CONTAINED as err:
                problem = f"{controllers.error_summary(err)} in update"
            if problem is not None:
                self._all_failed(tk, problem)
                return False
            checked = cmd
        else:
            cmd, check = given, self._given_check
        # a compiled twin says whether its command is finite; the rows are looked at if not
        bad = None if checked is None or finite else check.non_finite(checked, meas)
        if bad is not None:
            for i, why in bad.items():
                _controller_error(mon, (i,), tk, why)
            if not mon.alive.any():
                self._over = True
                return False
            self._ids = np.flatnonzero(mon.alive)
        if not logged:  # (a compiled twin's kernel wrote them in place)
            d["thrust_cmd"][:, k], d["attitude_cmd"][:, k] = cmd.thrust, cmd.attitude
            d["accel_cmd"][:, k] = cmd.acceleration
        if given is None:
            for name in () if logged else self._diagnostics:
                d[name][:, k] = cmd.diagnostics[name]
        else:  # a given command's diagnostics, those it gives in the declared shape
            for name in self._diagnostics:
                value = cmd.diagnostics.get(name) if isinstance(cmd.diagnostics, Mapping) else None
                if value is not None and np.shape(value) == d[name][:, k].shape:
                    d[name][:, k] = value
        if mon.check(k, tk, self._qpos, self._qvel, self._plant.bad_state(), cmd.thrust,
                     cmd.attitude if attitude is None else attitude):
            if not mon.alive.any():
                self._over = True
                return False
            self._ids = np.flatnonzero(mon.alive)
        # what the force models log at t_k (the wind), before its attitude ticks use it
        for model in self._samplers:
            for name, value in model.sample(tk).items():
                d[name][:, k] = value
        self._cmd = cmd
        return True

    def _update_into(self, meas: controllers.Measurement, k: int
                     ) -> tuple[controllers.Command, bool]:
        """A built-in's compiled twin's command of tick ``k``, written by its kernel straight
        into the log's rows (thrust, attitude and acceleration commands, its diagnostics), and
        whether it is finite."""
        update_into, logs = self._into
        rows = tuple(a[:, k] for a in logs)
        pos, vel, acc, _, _ = self._ref
        finite = update_into(meas, pos[k], vel[k], acc[k], float(self._traj.yaw[k]), rows)
        return controllers.Command(rows[0], rows[1], rows[2],
                                   dict(zip(self._diagnostics, rows[3:], strict=True))), finite

    def _end_period(self, tk: float) -> None:
        """The end of position tick k: the period's external force and saturation logged,
        progress; then tick k + 1's truth and measurement."""
        d, k, mon, sat_now = self._d, self._k, self._mon, self._sat_now
        if self._plant.forces:
            d["ext_force"][:, k] = self._plant.take_mean_force(self._pos_dt)
        else:
            d["ext_force"][:, k] = 0.0
        if sat_now.any():
            d["saturated"][:, k] = sat_now & mon.alive
        mon.saturation(tk, sat_now)
        if self._progress is not None and k % self._every == 0:
            self._progress(k / self._n_ticks)
        self._k = k = k + 1
        self._meas = None
        if k >= self._n_ticks:
            self._over = True
        else:
            self._sense()

    def _all_failed(self, t: float, why: str) -> None:
        _controller_error(self._mon, range(self._n), t, why)
        self._over = True

    def _interrupt(self) -> None:
        """Ctrl-C: the flights still flying end ``interrupted`` at the tick being flown (each
        part's at its own)."""
        for loop in (self, *(owner for owner, _, _ in self._groups if owner is not self)):
            if not loop._over:
                loop._mon.interrupt(float(loop._time[min(loop._k, loop._n_ticks - 1)]))
                loop._over = True

    def _finish(self) -> FlightLog:
        if self._progress is not None:
            self._progress(1.0)
        log, rate = self._log, self._s.rates.position_hz
        for i, st in enumerate(self._mon.status):
            if st is not None:
                log.end(i, int(round(st.t_s * rate)) + 1)
        return self._flight_log(self._d, self._mon.final(float(self._s.duration_s)))

    def _flight_log(self, data: dict, status: tuple[Status, ...]) -> FlightLog:
        return FlightLog(
            flights=self._flights, controller=self._controller, kind=self._kind,
            vehicle=self._plant.vehicle, signals=self._log.signals,
            data=MappingProxyType(data), status=status,
            events=tuple(sorted(self._mon.events, key=lambda e: e.t_s)), engine=self._engine,
        )

    # -- the given inputs ---------------------------------------------------------------------

    @property
    def _nan3(self) -> np.ndarray:
        return np.full((self._n, 3), np.nan)

    def _given_command(self, command: Any) -> controllers.Command:
        if isinstance(command, tuple | list) and len(command) == 2:
            try:
                thrust, attitude = (np.asarray(a, dtype=float) for a in command)
            except (TypeError, ValueError):
                raise ConfigError("Loop.step", "command", "got a pair that is not numbers, "
                                  "expected (thrust (n,) N, attitude (n, 3) rad)") from None
            command = _Pair(thrust, attitude, self._nan3)
        problem = self._given_check.shape(command)
        if problem is not None:
            raise ConfigError("Loop.step", "command", problem.replace(
                "update returned", "got"))
        return command

    def _given_thrusts(self, thrusts: Any) -> np.ndarray:
        try:
            out = np.array(thrusts, dtype=float)
        except (TypeError, ValueError):
            out = None
        if out is None or out.shape != (self._n, 4) or not np.isfinite(out).all():
            got = (f"shape {out.shape}" + ("" if out.shape != (self._n, 4) else ", not finite")
                   if out is not None else type(thrusts).__name__)
            raise ConfigError("Loop.step", "thrusts", f"got {got}, expected finite rotor "
                              f"thrusts ({self._n}, 4) N")
        return out


def _for_check(cmd: controllers.Command) -> controllers.Command:
    """A given command as its finiteness is checked: a ``(thrust, attitude)`` pair
    (:class:`_Pair`, no acceleration: NaN) on its thrust and attitude only."""
    if isinstance(cmd, _Pair):
        return controllers.Command(cmd.thrust, cmd.attitude, np.zeros_like(cmd.acceleration))
    return cmd


@dataclass(frozen=True)
class _Pair(controllers.Command):
    """A command given as ``(thrust, attitude)``: its acceleration is NaN."""


def _check_seeds(where: str, seeds: Sequence[Any]) -> None:
    for i, seed in enumerate(seeds):
        if (isinstance(seed, bool) or not isinstance(seed, numbers.Integral)
                or not 0 <= seed < SEED_END):
            raise ConfigError(where, f"seeds[{i}]", f"got {seed!r}, expected an integer in "
                              "[0, 2^63 - 1]")


def _per_flight_values(name: str, values: Any, n: int, default: Any, where: str = "fly",
                       each: str = "one per flight") -> list:
    """``values`` (one per flight, or None: ``default`` for each) as a list of ``n``."""
    if values is None:
        return [default] * n
    if isinstance(values, str | bytes) or not isinstance(values, Iterable):
        raise ConfigError(where, name, f"got {type(values).__name__}, expected one value per "
                          "flight (a list)")
    values = list(values)
    if len(values) != n:
        raise ConfigError(where, name, f"got {len(values)} values, expected {each}: "
                          f"n = {n}")
    return values


def _rows_of(given: Any, rows: np.ndarray, local: np.ndarray, n: int) -> Any:
    """The rows ``rows`` of a given command or thrusts (n, ...) as the batch of ``n`` flights
    that flies them at its rows ``local`` (its other rows, which fly no more, zero)."""
    if given is None:
        return None

    def part(a: np.ndarray) -> np.ndarray:
        out = np.zeros((n, *np.shape(a)[1:]))
        out[local] = np.asarray(a)[rows]
        return out

    if isinstance(given, np.ndarray):
        return part(given)
    diagnostics = given.diagnostics
    if isinstance(diagnostics, Mapping) and diagnostics:
        diagnostics = {name: part(v) for name, v in diagnostics.items()
                       if np.ndim(v) and np.shape(v)[0] == len(np.asarray(given.thrust))}
    return replace(given, thrust=part(given.thrust), attitude=part(given.attitude),
                   acceleration=part(given.acceleration), diagnostics=diagnostics)


def _with_shorthands(vary: Any, n: int, seeds: Any, payload_mass_kg: Any
                     ) -> tuple[Any, dict[str, str]]:
    """``vary`` with ``seeds`` and ``payload_mass_kg`` as its ``seed`` and ``payload.mass_kg``
    entries (ConfigError if both name one key), and the argument each entry came from."""
    vary = {} if vary is None else vary
    if not isinstance(vary, Mapping):
        return vary, {}  # population.flights says what it expected
    names: dict[str, str] = {}
    out = dict(vary)
    for key, name, values in (("seed", "seeds", seeds),
                              ("payload.mass_kg", "payload_mass_kg", payload_mass_kg)):
        if values is None:
            continue
        if key in vary:
            raise ConfigError("fly", name, f"got both {name}= and vary[{key!r}], expected one "
                              f"of them ({name} is the shorthand of vary[{key!r}])")
        values = _per_flight_values(name, values, n, None)
        if key == "seed":
            _check_seeds("fly", values)
        for i, m in enumerate(values if key != "seed" else ()):
            if (isinstance(m, bool) or not isinstance(m, numbers.Real)
                    or not 0 <= m <= sys.float_info.max):
                raise ConfigError("fly", f"{name}[{i}]", f"got {m!r}, expected a finite mass "
                                  ">= 0, kg")
        out[key], names[key] = values, name
    return out, names


def _flown(flights: Sequence[Scenario], controller: str) -> list[Scenario]:
    """The flights with their controller's table, ``[[forces]]`` and ``[[sensors.effects]]``
    validated (:func:`quadmfc.scenario.flown`), once per such tables that flights share."""
    done: dict[tuple[int, int, int], Scenario] = {}
    out = []
    for f in flights:
        key = (id(f.controller), id(f.forces), id(f.sensors))
        if key not in done:
            done[key] = flown(f, controller)
        ready = done[key]
        out.append(f if ready is f else replace(f, controller=ready.controller,
                                                forces=ready.forces, sensors=ready.sensors))
    return out


def _world_contracts(s: Scenario) -> None:
    """The contract of each ``[[forces]]`` and ``[[sensors.effects]]`` entry of a kind that is
    not built in (:func:`quadmfc.world.contract.ensure_world_contract`)."""
    for group, key, entries in ((forces.GROUP, "forces", s.forces),
                                (sensors.GROUP, "sensors.effects", s.sensors.effects)):
        for i, entry in enumerate(entries):
            if entry.kind not in group.builtin():
                ensure_world_contract(group, entry.kind, entry.params, f"scenario {s.name!r}",
                                      f"{key}[{i}]")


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


def _scenario_events(flights: Sequence[Scenario], masses: np.ndarray) -> list[Event]:
    """The payloads, faults and pulses of ``flights`` as events: a fault every flight has alike
    is one event for all (flight -1), else one per flight."""
    s = flights[0]
    out = [Event(0.0, i, "payload", f"payload {m:.3g} kg attached")
           for i, m in enumerate(masses) if m > 0]
    for j, f in enumerate(s.motor_fault):
        own = [g.motor_fault[j] for g in flights]
        alike = all(x == f for x in own)
        for i, x in ((-1, f),) if alike else enumerate(own):
            out.append(Event(x.start_s, i, "motor_fault", f"rotor {x.rotor} keeps "
                             f"{100 * x.effectiveness:.3g} % of its thrust"))
    for d in s.disturbance:
        kind = "impulse" if d.duration_s <= 0.05 else "force"
        out.append(Event(d.start_s, -1, kind,
                         f"force {[f'{x:.4g}' for x in d.force_n]} N for {d.duration_s:g} s "
                         f"({np.linalg.norm(d.force_n) * d.duration_s:.4g} N s)"))
    return out
