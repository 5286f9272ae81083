"""The plant: a batch of vehicles in one ``mujoco.batch.Batch``, the motor lag, and the external
wrenches of the force models, stepped one attitude tick at a time.

Motor lag: the model's actuators are first-order filters of the thrust command; before each
attitude tick the time constant of each rotor is set to the vehicle's ``tau_up_s`` if its
command is above its current thrust, else ``tau_down_s`` (RotorS's up/down constants), per
flight, through ``Batch.expand('actuator_dynprm')``. A command held constant is approached
without crossing it, so the choice made at the start of the tick holds over the whole tick: the
asymmetric lag is exact and costs MuJoCo nothing.

Rotors (:mod:`quadmfc.world.actuators`): per flight and rotor, the lag constants, and a thrust gain
(the real k_f over the nominal, times the effectiveness left by faults) as the actuators'
``gainprm`` through ``Batch.expand('actuator_gainprm')``, expanded only when some gain is not 1.
``act`` stays the lagged command (what a nominal rotor gives); :meth:`Plant.rotor_thrust` is the
thrust MuJoCo applies.

External wrenches: each force model (:mod:`quadmfc.world.forces`) is asked once per attitude tick
and its wrench is held for the tick's physics steps, unless it returns a schedule of runs within the
tick (a prescribed pulse of one physics step is applied exactly). Forces and torques act at the
body's centre of mass in the world frame (MuJoCo's ``xfrc_applied``).

Floor contacts: a flight far above the floor flies its position period with MuJoCo's contacts
off (:meth:`Plant.air_contacts`, per flight through the Batch's ``opt.disableflags``): no contact
can arise there, so the numbers are the same, and a physics step in the air is 12 % cheaper.
"""

import os
from collections.abc import Sequence

import mujoco
import numpy as np
from mujoco import batch as mjbatch
from mujoco.batch import MODEL_FIELDS

from quadmfc.flight.attitude import quat_from_euler
from quadmfc.flight.vehicle import BODY, PAYLOAD, G, Vehicle, build_model
from quadmfc.scenario import Scenario
from quadmfc.world import actuators as actuators_mod
from quadmfc.world.forces import ForceModel, Wrench, merge

# Up to this many flights the batch keeps one MjData per flight (persistent): a call then saves
# loading and saving each flight's state, which halves the cost of a small batch's step; above
# it, memory (about 0.2 MB a flight) wins. Results are bit-identical either way.
PERSISTENT_UP_TO = 256
SETTLE_S = 0.5  # a floor start first rests this long on its feet, rotors off
SETTLE_CHUNK = 50  # physics steps per call while settling: Ctrl-C is answered between calls
# Below this many flights a batch steps on one thread by default: a call's hand-over to the
# worker threads costs about 100 us (measured on 2 cores: 2 flights, 2 physics steps a call,
# 102 us of CPU on two threads against 22 us on one; 16 flights 247 against 164), more than
# the physics of a few flights. Results are bit-identical on any number of threads.
THREADED_FROM = 16
# A flight whose lowest collidable point is this far above the floor, more than it can fall in
# the coming position period at its vertical speed, flies that period with MuJoCo's contacts
# off: no contact can arise there, so the numbers are the same bit for bit (the collision pass
# is 12 % of a physics step in the air: benchmarks/speed.py). 0.2 m covers, beyond the speed
# term, a downward acceleration of 4000 m/s^2 over a 10 ms period.
FLOOR_CLEARANCE_M = 0.2
CONTACT_OFF = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)


def threads_available() -> int:
    """CPUs this process may run on (a cluster job's share, not the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def settle(b: mjbatch.Batch, steps: int) -> None:
    """Step the batch ``b`` ``steps`` physics steps, with each group of alike flights stepped
    once: flights whose state rows and per-flight model fields (every field the batch expanded,
    payload masses and what ``set_const`` derived from them, rotor gains and lags) are the same
    bytes are the same simulation, so one of each group is stepped and its state and warning
    counts copied to the others (MuJoCo is deterministic per flight, on any thread: the copies
    are what stepping each would give, bit for bit; ``tests/test_settle.py``)."""
    n = b.nsim
    parts = [b.state] + [x.reshape(n, -1) for x in (b.expanded(f) for f in MODEL_FIELDS)
                         if x is not None]
    rows = np.ascontiguousarray(np.concatenate([p.view(np.uint8).reshape(n, -1) for p in parts],
                                               axis=1))
    # compared as bytes: -0.0 and 0.0 (or two NaNs' payloads) are not taken for the same
    keys = rows.view(np.dtype((np.void, rows.shape[1]))).ravel()
    _, first, group = np.unique(keys, return_index=True, return_inverse=True)
    ids = None if first.size == n else np.sort(first).astype(np.int32)
    for done in range(0, steps, SETTLE_CHUNK):
        b.step(ids, nstep=min(SETTLE_CHUNK, steps - done))
    if ids is not None:
        b.state[:] = b.state[first[group]]
        b.warning[:] = b.warning[first[group]]


def floor_reach(model: mujoco.MjModel) -> tuple[float, float] | None:
    """``(floor height, reach)`` in m: the highest of the world's collidable planes (each
    horizontal, facing up) and how far below its free joint's origin any collidable geom of the
    vehicle can reach in any attitude (centre distance plus bounding radius, plus the largest
    contact margin); None when the model holds anything else that collides (explicit pairs, a
    world geom other than a flat floor, a second joint), where contacts stay on throughout."""
    if model.npair or model.njnt != 1 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
        return None
    collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    world = collides & (model.geom_bodyid == 0)
    up = np.array([1.0, 0.0, 0.0, 0.0])
    if not all(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE
               and np.array_equal(model.geom_quat[g], up) for g in np.flatnonzero(world)):
        return None
    moving = np.flatnonzero(collides & (model.geom_bodyid != 0))
    if not world.any() or not moving.size:
        return None
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    root = data.xpos[model.jnt_bodyid[0]]
    reach = max(float(np.linalg.norm(data.geom_xpos[g] - root)) + float(model.geom_rbound[g])
                for g in moving)
    return float(model.geom_pos[world, 2].max()), reach + float(model.geom_margin.max())


class Plant:
    """The batch of vehicles and its bound fields: the physical side of the loop.

    ``qpos`` (n,7), ``qvel`` (n,6), ``qacc`` (n,6), ``act`` (n,4) lagged rotor thrusts (N) and
    ``specific_force`` (n,3) (the accelerometer, body frame) are live views of the batch.
    """

    def __init__(self, s: Scenario, masses: np.ndarray, per_flight_mass: bool,
                 nthread: int | None, forces: Sequence[ForceModel] = (),
                 rotors: actuators_mod.PerFlight | None = None,
                 flights: Sequence[Scenario] | None = None, compiled: bool = False,
                 nuserdata: int = 0):
        """``s`` the batch's shared scenario (rates, model, start), ``masses`` (n,) payload kg
        (``per_flight_mass``: they differ from ``s``'s), ``rotors`` the flights' rotors (default:
        from ``flights``, one scenario per flight, each with its own ``[actuators]`` and
        ``[[motor_fault]]``; default ``s`` for every flight), ``nuserdata`` the size of each
        flight's ``userdata`` (the control callback's tag, :mod:`quadmfc.flight.callback`)."""
        r, n = s.rates, len(masses)
        self.model = build_model(r.sim_dt, s.payload.mass_kg, s.payload.offset_m, s.vehicle,
                                 nuserdata)
        self.vehicle = Vehicle.from_model(self.model)
        self.substeps, self.sim_dt = r.substeps, r.sim_dt
        threads = (nthread if nthread is not None else
                   1 if n < THREADED_FROM else min(n, threads_available()))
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
        self._tau_now = self._tau[:, :, 0]  # a view: the lag constants the next tick flies
        v = self.vehicle
        if rotors is None:
            rotors = actuators_mod.from_scenario(flights or [s] * n, v.tau_up_s, v.tau_down_s)
        self.rotors = rotors
        self._tau_up, self._tau_down = rotors.tau_up_s, rotors.tau_down_s
        self._lag = None  # the compiled up/down choice (``compiled``), else numpy's
        if compiled:
            from quadmfc.flight import kernels

            self._lag = kernels.lag_constants
            self._tau_up, self._tau_down = (np.ascontiguousarray(np.broadcast_to(
                x, (n, actuators_mod.N_ROTORS)), dtype=float) for x in (self._tau_up,
                                                                       self._tau_down))
        self._gains = (None if rotors.nominal_gain else
                       actuators_mod.Gains(rotors, b.expand("actuator_gainprm")[:, :, 0]))
        self._body = self.model.body(BODY).id
        # MuJoCo resets a flight whose position, velocity or acceleration is unusable (NaN,
        # inf or huge) and counts it: a reset flight must never read as one that flew
        self._bad = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS,
                                      mujoco.mjtWarning.mjWARN_BADQVEL,
                                      mujoco.mjtWarning.mjWARN_BADQACC)]
        self.forces = tuple(forces)
        self._force_sum = np.zeros((n, 3))  # N s of external force since the last take
        self._pushed = False  # some wrench is set in xfrc_applied
        self._applied: Wrench | None = None  # the wrench set there, if one alone

        self.rest_z = v.rest_height_m
        start = np.array(s.start.position_m)
        start[2] = self.rest_z if s.start.on_floor else start[2]
        self.start = start
        self.qpos[:, 0:3] = start
        self.qpos[:, 3:7] = quat_from_euler(np.array([[0.0, 0.0, np.deg2rad(s.start.yaw_deg)]]))
        total_mass = v.mass_kg + masses
        # hovering: the lagged commands that hold the vehicle's weight with its real rotors
        hold = (total_mass * G / 4.0)[:, None] / rotors.k_f_scale
        self.act[:] = 0.0 if s.start.on_floor else hold
        self.ctrl[:] = self.act
        if s.start.on_floor:
            # settle onto the soft floor contacts first, so that t = 0 is truly at rest
            settle(b, int(round(SETTLE_S / r.sim_dt)))
            self.qvel[:] = 0.0
        b.forward()
        floor = floor_reach(self.model)
        # each flight's MuJoCo options (contacts on or off: air_contacts), None: always on
        self._flags = b.expand("opt.disableflags") if floor is not None else None
        if floor is not None:
            self._contact_top = floor[0] + floor[1] + FLOOR_CLEARANCE_M
            self._flags_on = int(self.model.opt.disableflags)

    def air_contacts(self, period_s: float) -> None:
        """Before a position period of ``period_s`` s: MuJoCo's contacts off for the flights
        that cannot reach the floor within it (:data:`FLOOR_CLEARANCE_M`), on for the others."""
        if self._flags is None:
            return
        drop = np.maximum(-self.qvel[:, 2], 0.0)
        drop *= period_s
        air = self.qpos[:, 2] - drop > self._contact_top
        self._flags[:] = np.where(air, self._flags_on | CONTACT_OFF, self._flags_on)

    @property
    def lag_constants(self) -> tuple[np.ndarray, np.ndarray]:
        """The motor lag's up and down time constants (s), each (n, 4) per flight and rotor
        when ``compiled`` (else as the rotors give them)."""
        return self._tau_up, self._tau_down

    @property
    def force_sum(self) -> np.ndarray:
        """(n, 3) N s: the external force summed since the last :meth:`take_mean_force`
        (live: the control callback adds to it)."""
        return self._force_sum

    @property
    def body_id(self) -> int:
        """The vehicle body's id (its row of ``xfrc_applied``)."""
        return self._body

    def rotor_thrust(self) -> np.ndarray:
        """(n, 4) N: the thrust each rotor gives now, its gain times its lagged command."""
        return self.act if self._gains is None else self.act * self._gains.gain

    def bad_state(self) -> np.ndarray:
        """(n,) bool: MuJoCo found the position, velocity or acceleration unusable (and reset
        the flight's simulation) at some step so far."""
        return (self.batch.warning[:, self._bad, 1] > 0).any(axis=1)

    def step(self, t: float, thrusts: np.ndarray, ids) -> None:
        """From time ``t`` (s), command the rotor thrusts (n, 4) N and step the flights ``ids``
        (None: all) one attitude tick, with the motor lag's up/down constant chosen per rotor
        and the force models' wrenches."""
        self.ctrl[:] = thrusts
        if self._lag is None:
            self._tau_now[:] = np.where(thrusts > self.act, self._tau_up, self._tau_down)
        else:
            self._lag(thrusts, self.act, self._tau_up, self._tau_down, self._tau_now)
        if self._gains is not None:
            self._gains.update(t)
        if not self.forces:
            self.batch.step(ids, self.substeps)
            return
        runs = merge([f.update(t, self) for f in self.forces], self.substeps)
        if runs is None:
            self.clear_wrench()
            self.batch.step(ids, self.substeps)
            return
        for nstep, wrench in runs:
            self._apply(wrench, nstep)
            self.batch.step(ids, nstep)

    def clear_wrench(self) -> None:
        """No external wrench left in ``xfrc_applied`` from :meth:`step` (a pulse's, held to its
        last tick): when no model pushes, and before a period the control callback flies, which
        writes only the drag."""
        if self._pushed:
            self._xfrc[:, self._body] = 0.0
            self._pushed, self._applied = False, None

    def _apply(self, w: Wrench | None, nstep: int) -> None:
        xfrc = self._xfrc
        if w is None:
            xfrc[:, self._body] = 0.0
            self._applied = None
            return
        if w is not self._applied:  # a held wrench (the same object) is in place already
            xfrc[:, self._body, 0:3] = w.force
            xfrc[:, self._body, 3:6] = 0.0 if w.torque is None else w.torque
            self._applied = w
        self._force_sum += w.force * (nstep * self.sim_dt)
        self._pushed = True

    def take_mean_force(self, period_s: float) -> np.ndarray:
        """The mean external force (n,3) N since the last call, over ``period_s``."""
        out = self._force_sum / period_s
        self._force_sum[:] = 0.0
        return out
