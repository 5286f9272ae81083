"""The attitude period inside MuJoCo's step: the compiled attitude tick as ``mjcb_control``.

The default path where it can fly (:mod:`quadmfc.flight.engine`; ``QUADMFC_ENGINE=numba-callback``
or ``engine="numba-callback"`` asks for it): a loop flies it when every per-attitude-tick stage is
a compiled built-in: the built-in attitude loop (or Lee's own law,
:func:`~quadmfc.flight.kernels.lee_tick`) and the mixer
(:func:`quadmfc.flight.engine.attitude_tick`), the motor lag's up/down choice, nominal rotors (no
``[[motor_fault]]``, no gain other than 1), no attitude-rate sensor effect and, as the only force
model, the scenario's RotorS rotor drag in still air without body drag. Otherwise it flies the
``numba`` path (:mod:`quadmfc.flight.kernels` called from Python per tick) and its log says
``engine = "numba"``; a callback flight says ``engine = "numba-callback"``.

How one position period flies: Python writes the command thrust and the period's start time into
this batch's slot, sets each flight's step counter to 0 and calls ``Batch.step(ids, nstep)`` once,
``nstep`` = physics steps per position period. MuJoCo calls the callback at each physics step
(before the actuation stage, on the Batch's worker threads, without the GIL); at every
``substeps``-th step it runs, for that flight's row only, the very kernels of the ``numba`` path:
:func:`~quadmfc.flight.kernels.attitude_tick` or ``lee_tick`` (its thrusts written into
``ctrl``, its saturation or-ed into the slot's buffer), the lag's constants written into the
flight's expanded ``actuator_dynprm``, and (every ``hold`` ticks)
:func:`~quadmfc.flight.kernels.rotor_wrench` into ``xfrc_applied``, its force added to the
plant's N s sum as :meth:`Plant.step` adds it. So
the same numbers are computed from the same state in the same order: the flights are those of
the ``numba`` path (hence of ``numpy``) bit for bit (``tests/test_numba_callback.py``).

Dispatch by ``mjData``: the hook is process-wide, so each flight carries its tag in its own
``userdata`` (part of the state a Batch saves per flight, so it follows the flight through
shared ``MjData``s): ``[key, slot, row, counter]``. The callback acts only on a model with
``nuserdata == 4`` whose ``userdata[0]`` is the key of a live slot and whose counter is within
the period; every other model (one quadmfc did not build, a ``fly`` on the other paths, a
Gymnasium env's) is left untouched. The ``mjData``/``mjModel`` field offsets it reads are found
once per process on a probe model and verified on a second one of other sizes; if they cannot be
verified, or another ``mjcb_control`` is installed, the ``numba`` path flies and a warning says
so once.

The callback is compiled once, after an install, into numba's on-disk cache (``cache=True``):
what it must know at run time (the verified offsets, the slot table's addresses, MuJoCo's
``mjNDYN``) it reads from a small C block of this process's (``_CONFIG``), not from constants
baked into its machine code, so the cached code serves every process. numba's cache does not see
edits of the kernels it compiles in (``flight/kernels.py``), so a digest of their source is kept
beside it and a different one compiles it anew (:mod:`quadmfc.flight.cfunc_cache`).

Why above 400 lines: the callback reads raw memory, so what it reads (the verified struct
offsets, the run-time block, the slot table's layout) and what writes it (:class:`Period`) must
change together; split, an index renumbered in one file would fly wrong flights silently.
"""

import ctypes
import threading
import warnings
import weakref

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from quadmfc.controllers.lee import CompiledLeeAttitude
from quadmfc.flight import kernels
from quadmfc.flight.cfunc_cache import cached_cfunc
from quadmfc.flight.engine import CALLBACK as NAME
from quadmfc.flight.engine import CALLBACK_USERDATA
from quadmfc.flight.mixer import CompiledMixer

NUSERDATA = CALLBACK_USERDATA  # key, slot, row, step counter in the period (-1: idle)
MAX_SLOTS = 256  # loops flying on this path at once in one process

# the slot table: per slot, the addresses of its arrays and its sizes (int64), and its floats
(I_TARGET, I_KRATE, I_MKANGLE, I_MAXRATE, I_KIDT, I_ILIMIT, I_INTEGRAL, I_COLL, I_TORQ, I_TMAX,
 I_TAUUP, I_TAUDN, I_THRUST, I_SAT, I_MAP, I_FSUM, I_HELD, I_N, I_SUB, I_TOTAL, I_USEINT,
 I_DRAG, I_HOLD, I_BODY, I_LEE, I_LEE_KR, I_LEE_KW, I_LEE_J) = range(28)
NINTS = 28  # I_LEE: Lee's own attitude law (its -k_R, k_w, inertia) instead of the PID
F_KEY, F_TK, F_CTRLDT, F_TICKS, F_DTTICK = range(5)
_INTS = np.zeros((MAX_SLOTS, NINTS), dtype=np.int64)
_FLOATS = np.zeros((MAX_SLOTS, 5))
_free = list(range(MAX_SLOTS))[::-1]
_lock = threading.Lock()
_state: dict = {}  # "cfunc", "hook", or "failed": why the path cannot fly in this process
_said: set[str] = set()
_rng = np.random.default_rng()


def _say_once(why: str) -> None:
    if why not in _said:
        _said.add(why)
        warnings.warn(f"quadmfc: {NAME} not available ({why}): flying the numba path",
                      RuntimeWarning, stacklevel=4)


_DATA_FIELDS = ("qpos", "qvel", "act", "ctrl", "xfrc_applied", "userdata")
CHUNK = 4096  # words scanned at a time: the scan stops at the first chunk holding every field


def _scan(address: int, want: dict[str, int], limit: int) -> dict[str, int] | None:
    """Word offsets at which the struct at ``address`` holds each pointer of ``want``, reading
    no further than the chunk that holds the last one; None if not found within ``limit``."""
    found: dict[str, int] = {}
    for start in range(0, limit, CHUNK):
        words = np.frombuffer((ctypes.c_uint64 * CHUNK).from_address(address + 8 * start),
                              dtype=np.uint64)
        for name, value in want.items():
            hit = np.flatnonzero(words == np.uint64(value))
            if name not in found and hit.size:
                found[name] = start + int(hit[0])
        if len(found) == len(want):
            return found
    return None


def _offsets() -> dict[str, int]:
    """The offsets of the fields the callback reads, found on one probe model and verified on
    another of other sizes (raises RuntimeError when they do not agree)."""
    from quadmfc.flight.vehicle import build_model

    models = [build_model(0.001, 0.0, (0.0, 0.0, -0.03), nuserdata=u) for u in (NUSERDATA, 7)]
    datas = [mujoco.MjData(m) for m in models]
    found = []
    for m, d in zip(models, datas, strict=True):
        fields = _scan(d._address, {k: getattr(d, k).ctypes.data for k in _DATA_FIELDS}, 1 << 17)
        dyn = _scan(m._address, {"dynprm": m.actuator_dynprm.ctypes.data}, 1 << 13)
        if fields is None or dyn is None:
            raise RuntimeError("mjData/mjModel fields not found")
        # nuserdata: the one int32 of the model's size header that reads 4, then 7
        ints = np.frombuffer((ctypes.c_int32 * (2 * dyn["dynprm"])).from_address(m._address),
                             dtype=np.int32)
        found.append((fields | dyn, ints == m.nuserdata))
    (a, a_ints), (b, b_ints) = found
    nuser = np.flatnonzero(a_ints & b_ints)
    if a != b or nuser.size != 1:
        raise RuntimeError("mjData/mjModel offsets differ between two models")
    return a | {"nuserdata": int(nuser[0])}


def _pointer(dtype):
    @intrinsic
    def to_pointer(typingctx, address):
        sig = types.CPointer(dtype)(types.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(dtype)))

        return sig, codegen

    return to_pointer


_f64, _i64, _i32, _u8 = (_pointer(t) for t in (types.float64, types.int64, types.int32,
                                                 types.uint8))


# The callback's run-time constants, read by the compiled callback at every call rather than
# baked into it, so that numba caches it on disk (cache=True): the verified struct offsets, the
# slot table's addresses and MuJoCo's mjNDYN. The block is a C global the cached machine code
# refers to by name (llvmlite's add_symbol resolves it when the code is loaded in a process).
(C_QPOS, C_QVEL, C_ACT, C_CTRL, C_XFRC, C_USER, C_DYN, C_NUSER, C_TOP, C_INTS, C_FLOATS, C_NDYN,
 C_QUAT_TO_R) = range(13)
NCONFIG = 13
_CONFIG_SYMBOL = "quadmfc_callback_config"
_CONFIG = (ctypes.c_int64 * NCONFIG)()
llvm.add_symbol(_CONFIG_SYMBOL, ctypes.addressof(_CONFIG))


@intrinsic
def _config(typingctx):
    """A pointer to the run-time constants' block (``_CONFIG``), by its symbol."""
    sig = types.CPointer(types.int64)()

    def codegen(context, builder, signature, args):
        block = cgutils.add_global_variable(builder.module, ir.ArrayType(ir.IntType(64), NCONFIG),
                                            _CONFIG_SYMBOL)
        block.linkage = "external"
        return builder.bitcast(block, context.get_value_type(types.CPointer(types.int64)))

    return sig, codegen


def _control(m, d):
    """mjcb_control: the attitude tick of the flight ``d`` (an ``mjData*``) of ``m`` (an
    ``mjModel*``), when it is a live slot's flight at an attitude tick of its period."""
    c = numba.carray(_config(), (NCONFIG,))
    o_nuser = c[C_NUSER]
    if numba.carray(_i32(m), (o_nuser + 1,))[o_nuser] != NUSERDATA:
        return
    words = numba.carray(_i64(d), (c[C_TOP],))
    user = numba.carray(_f64(words[c[C_USER]]), (NUSERDATA,))
    if not (user[1] >= 0.0 and user[1] < MAX_SLOTS and user[3] >= 0.0):
        return
    slot = int(user[1])
    floats = numba.carray(_f64(c[C_FLOATS]), (MAX_SLOTS, 5))
    if user[0] == 0.0 or floats[slot, F_KEY] != user[0]:  # a free slot's key is 0
        return
    t = numba.carray(_i64(c[C_INTS]), (MAX_SLOTS, NINTS))[slot]
    count, n, sub = int(user[3]), t[I_N], t[I_SUB]
    user[3] = count + 1.0 if count + 1 < t[I_TOTAL] else -1.0
    if count % sub:
        return
    row, j = int(user[2]), count // sub
    qpos = numba.carray(_f64(words[c[C_QPOS]]), (1, 7))
    qvel = numba.carray(_f64(words[c[C_QVEL]]), (1, 6))
    act = numba.carray(_f64(words[c[C_ACT]]), (1, 4))
    ctrl = numba.carray(_f64(words[c[C_CTRL]]), (1, 4))
    quat, rates = qpos[:, 3:7], qvel[:, 3:6]
    r = slice(row, row + 1)
    thrust = numba.carray(_f64(t[I_THRUST]), (n,))[r]
    sat = numba.carray(_u8(t[I_SAT]), (n,))[r]
    target = numba.carray(_f64(t[I_TARGET]), (n, 4, 4))[r]
    coll = numba.carray(_f64(t[I_COLL]), (n, 4))[r]
    torq = numba.carray(_f64(t[I_TORQ]), (n, 3, 4))[r]
    tmax = numba.carray(_f64(t[I_TMAX]), (n, 4))[r]
    if t[I_LEE]:
        kernels.lee_tick(quat, rates, thrust, sat, ctrl, target,
                         numba.carray(_f64(t[I_LEE_KR]), (n, 3))[r],
                         numba.carray(_f64(t[I_LEE_KW]), (n, 3))[r],
                         numba.carray(_f64(t[I_LEE_J]), (n, 3))[r], coll, torq, tmax)
    else:
        kernels.attitude_tick(quat, rates, thrust, sat, ctrl, target,
                              numba.carray(_f64(t[I_KRATE]), (n, 3))[r],
                              numba.carray(_f64(t[I_MKANGLE]), (n, 3))[r],
                              numba.carray(_f64(t[I_MAXRATE]), (n,))[r],
                              numba.carray(_f64(t[I_KIDT]), (n, 3))[r],
                              numba.carray(_f64(t[I_ILIMIT]), (n, 3))[r],
                              numba.carray(_f64(t[I_INTEGRAL]), (n, 3))[r], t[I_USEINT] != 0,
                              coll, torq, tmax)
    # the motor lag's constant per rotor, chosen at the tick's start as Plant.step does
    ndyn, o_dyn = c[C_NDYN], c[C_DYN]
    dyn = numba.carray(_f64(numba.carray(_i64(m), (o_dyn + 1,))[o_dyn]), (4 * ndyn,))
    up = numba.carray(_f64(t[I_TAUUP]), (n, 4))
    down = numba.carray(_f64(t[I_TAUDN]), (n, 4))
    for k in range(4):
        dyn[k * ndyn] = up[row, k] if ctrl[0, k] > act[0, k] else down[row, k]
    if not t[I_DRAG]:
        return
    held = numba.carray(_f64(t[I_HELD]), (n, 2, 3))
    tick_t = floats[slot, F_TK] + j * floats[slot, F_CTRLDT]
    if int(round(tick_t / floats[slot, F_TICKS])) % t[I_HOLD] == 0:
        kernels.rotor_wrench(act, quat, qvel[:, 0:3], rates,
                             numba.carray(_f64(t[I_MAP]), (n, 24, 6))[r],
                             numba.carray(_f64(c[C_QUAT_TO_R]), (16, 9)), held[r])
        xfrc = numba.carray(_f64(words[c[C_XFRC]]), (t[I_BODY] + 1, 6))
        for k in range(3):
            xfrc[t[I_BODY], k] = held[row, 0, k]
            xfrc[t[I_BODY], 3 + k] = held[row, 1, k]
    fsum = numba.carray(_f64(t[I_FSUM]), (n, 3))
    dt = floats[slot, F_DTTICK]
    for k in range(3):
        fsum[row, k] += held[row, 0, k] * dt


def _compile(off: dict[str, int]):
    """The control callback (numba's cached machine code after the first process), its
    run-time constants set for these offsets and this process's slot table."""
    from quadmfc.world.forces.aero import QUAT_TO_R

    quat_to_r = np.ascontiguousarray(QUAT_TO_R, dtype=float)
    _state["quat_to_r"] = quat_to_r  # kept alive: the callback reads it by address
    top = max(off[k] for k in _DATA_FIELDS) + 1
    for i, v in ((C_QPOS, off["qpos"]), (C_QVEL, off["qvel"]), (C_ACT, off["act"]),
                 (C_CTRL, off["ctrl"]), (C_XFRC, off["xfrc_applied"]),
                 (C_USER, off["userdata"]), (C_DYN, off["dynprm"]),
                 (C_NUSER, off["nuserdata"]), (C_TOP, top), (C_INTS, _INTS.ctypes.data),
                 (C_FLOATS, _FLOATS.ctypes.data), (C_NDYN, mujoco.mjNDYN),
                 (C_QUAT_TO_R, quat_to_r.ctypes.data)):
        _CONFIG[i] = v
    return cached_cfunc(_control, types.void(types.intp, types.intp), (kernels,),
                        nopython=True, error_model="numpy")


def _hook():
    """The installed callback, or None (and why, said once) when this process cannot fly it."""
    with _lock:
        if "hook" not in _state and "failed" not in _state:
            try:
                off = _offsets()
            except (RuntimeError, ValueError, AttributeError) as err:
                _state["failed"] = f"struct offsets not verified: {err}"
            else:
                cfunc = _compile(off)
                _state["cfunc"] = cfunc
                _state["hook"] = ctypes.CFUNCTYPE(None, ctypes.c_ssize_t,
                                                  ctypes.c_ssize_t)(cfunc.address)
        if "failed" in _state:
            _say_once(_state["failed"])
            return None
        installed = mujoco.get_mjcb_control()
        if installed is None:
            mujoco.set_mjcb_control(_state["hook"])
        elif installed is not _state["hook"]:
            _say_once("another mjcb_control is installed")
            return None
        return _state["hook"]


class Period:
    """One batch's slot: :meth:`fly` flies one position period inside ``Batch.step``.

    Built by :func:`attach`; it keeps every array the callback reads alive while registered and
    frees its slot when collected (a later flight's stale tag then matches no key)."""

    def __init__(self, plant, att, mixer, drag, steps_per_period: int, ctrl_dt: float,
                 idle: tuple = ()):
        n = plant.qpos.shape[0]
        self._plant, self._n, self._nstep = plant, n, steps_per_period
        self._idle, self._ticks = idle, steps_per_period // plant.substeps
        self.thrust = np.zeros(n)  # the period's command thrust, N
        self.saturated = np.zeros(n, dtype=np.uint8)  # a tick of the period saturated
        self._held = np.zeros((n, 2, 3))  # the drag's held force and torque, world
        collective, torques, tmax = mixer.kernel_args
        tau_up, tau_down = plant.lag_constants
        arrays = {I_COLL: collective, I_TORQ: torques, I_TMAX: tmax, I_TAUUP: tau_up,
                  I_TAUDN: tau_down, I_THRUST: self.thrust, I_SAT: self.saturated,
                  I_FSUM: plant.force_sum, I_HELD: self._held}
        lee = type(att) is CompiledLeeAttitude
        use_integral = False
        if lee:  # Lee's own law: its target and gains (CompiledLeeAttitude.kernel_args)
            arrays.update(zip((I_TARGET, I_LEE_KR, I_LEE_KW, I_LEE_J), att.kernel_args,
                              strict=True))
        else:
            *pid, use_integral = att.kernel_args
            arrays.update(zip((I_TARGET, I_KRATE, I_MKANGLE, I_MAXRATE, I_KIDT, I_ILIMIT,
                               I_INTEGRAL), pid, strict=True))
        if drag is not None:
            arrays[I_MAP] = drag.drag_map
        for a in arrays.values():  # the callback reads them as C arrays of float64 rows
            if not (a.flags.c_contiguous and a.shape[0] == n):
                raise ValueError("a callback array is not contiguous per flight")
        self._arrays = arrays
        with _lock:
            if not _free:
                raise ValueError(f"more than {MAX_SLOTS} loops on the {NAME} path at once")
            self._slot = slot = _free.pop()
        ints, floats = _INTS[slot], _FLOATS[slot]
        ints[:] = 0
        for i, a in arrays.items():
            ints[i] = a.ctypes.data
        ints[I_N], ints[I_SUB], ints[I_TOTAL] = n, plant.substeps, steps_per_period
        ints[I_USEINT], ints[I_DRAG] = int(bool(use_integral)), drag is not None
        ints[I_HOLD] = 1 if drag is None else drag.hold
        ints[I_LEE] = lee
        ints[I_BODY] = plant.body_id
        floats[F_CTRLDT] = ctrl_dt
        floats[F_TICKS] = ctrl_dt if drag is None else drag.tick_s
        floats[F_DTTICK] = plant.substeps * plant.sim_dt  # as Plant.step's N s sum
        key = 0.0
        while key == 0.0:  # a key no idle or foreign userdata holds by chance
            key = float(_rng.uniform(1.0, 2.0)) * 1e300
        floats[F_KEY] = self._key = key
        user = plant.batch.bind("userdata")
        user[:, 0], user[:, 1], user[:, 2], user[:, 3] = key, slot, np.arange(n), -1.0
        self._user = user
        self._finalizer = weakref.finalize(self, _release, slot)

    def covers(self, tk: float) -> bool:
        """Whether the position period from ``tk`` (s) can fly inside MuJoCo's step: none of
        the force models the callback leaves out (the scenario's pulses) pushes in it."""
        return all(model.idle(tk, self._ticks) for model in self._idle)

    def fly(self, tk: float, thrust: np.ndarray, ids, sat_now: np.ndarray) -> None:
        """The position period from ``tk`` (s) with the command ``thrust`` (n,) N for the
        flights ``ids`` (None: all); or-s each flight's saturation into ``sat_now``."""
        user = self._user  # the period's setup and end compiled (quadmfc.flight.kernels)
        kernels.period_start(thrust, self.thrust, self.saturated, user,
                             _EVERY if ids is None else ids, ids is None, _FLOATS, self._slot,
                             F_TK, tk)
        self._plant.batch.step(ids, self._nstep)
        # MuJoCo resets a flight whose state turned non-finite, userdata included: the rest of
        # its period flew the last thrusts held (the monitor ends it diverged at this tick);
        # its tag is put back so that the batch's rows stay tagged
        if kernels.period_end(self.saturated, sat_now, user, self._key):
            lost = self._user[:, 0] != self._key
            self._user[lost, 0], self._user[lost, 1] = self._key, self._slot
            self._user[lost, 2], self._user[lost, 3] = np.flatnonzero(lost), -1.0


_EVERY = np.zeros(0, dtype=np.int64)  # period_start's ids when every flight flies


def _release(slot: int) -> None:
    with _lock:
        _FLOATS[slot, F_KEY] = 0.0
        _free.append(slot)


def attach(plant, att, mixer, fused, att_effects, steps_per_period: int,
           ctrl_dt: float) -> Period | None:
    """The callback's period for this loop's stages, or None when some per-attitude-tick stage
    is not a compiled built-in (the numba path then flies) or the hook cannot be installed."""
    from quadmfc.world.forces.aero import AirDrag
    from quadmfc.world.forces.pulses import Pulse, Pulses

    own = type(att) is CompiledLeeAttitude and isinstance(mixer, CompiledMixer)
    if (fused is None and not own) or att_effects or not plant.rotors.nominal_gain:
        return None
    if plant.batch.model.nuserdata != NUSERDATA:
        return None
    # the scenario's RotorS drag flies inside; its prescribed pulses leave the periods they
    # push in to the numba path (Period.covers); any other force model, every period
    drags = [f for f in plant.forces if type(f) is AirDrag]
    idle = [f for f in plant.forces if type(f) in (Pulses, Pulse)]
    if len(drags) > 1 or len(drags) + len(idle) != len(plant.forces):
        return None
    drag = drags[0].callback_view() if drags else None
    if drags and drag is None:
        return None
    if _hook() is None:
        return None
    try:
        return Period(plant, att, mixer, drag, steps_per_period, ctrl_dt, tuple(idle))
    except ValueError as err:  # every slot taken, or an array the callback cannot read
        _say_once(str(err))
        return None
