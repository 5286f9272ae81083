"""Position controllers: one small protocol, found by name, import path or entry point.

A position controller runs at the position-loop rate over a batch of ``n`` flights and turns a
:class:`Measurement` and a :class:`Reference` into a :class:`Command` for the attitude loop
(these contracts live in :mod:`quadmfc.contracts`, importable from here too).
Everything is an array with a leading batch dimension; world frame ENU, body z up, SI units,
angles in rad, quaternions w x y z (MuJoCo's order).

The protocol, in words (see :class:`PositionController`):

- the class has ``Params``, a frozen dataclass of its parameters declared with
  :func:`quadmfc.schema.param` (default, unit, check): a scenario's ``[controller.NAME]`` table
  is validated against it, exactly as for the built-ins;
- ``__init__(params, setup)`` gets those parameters and a :class:`Setup` (batch size, periods,
  the nominal mass and inertia it may believe in, limits); in a batch whose flights differ
  (a sweep), a numeric parameter arrives as an (n,) or (n, 3) array of per-flight values, so
  compute with parameters elementwise (``np.array(params.kp) * e`` works either way);
- ``reset(pos, vel, thrust)`` is called once before the first update, with the true start
  position and velocity (n, 3) and the collective thrust (n,) N already applied;
- ``update(meas, ref) -> Command`` is called every position period;
- optionally ``DIAGNOSTICS``, a tuple of :class:`quadmfc.flight.signals.Signal` the controller
  reports in ``Command.diagnostics`` every update (logged, exported, recorded);
- optionally ``attitude_loop(params, setup)``, returning its own :class:`AttitudeLoop` (a
  geometric controller owns its attitude level); else the loop uses the cascaded attitude PID.

A kind (``[controller.NAME] kind = "..."``, default NAME) is a built-in name (:data:`BUILTIN`),
a name registered by an installed package in the entry-point group ``quadmfc.controllers``, an
import path ``package.module:Class``, or a file ``path/to/file.py:Class`` (relative to the
working directory).
"""

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

# the data contracts, here for user code written against quadmfc.controllers
from quadmfc.contracts import (
    AttitudeLoop,
    Command,
    Measurement,
    PositionController,
    Reference,
    Setup,
)
from quadmfc.plugins import CONTAINED, Group, UnknownKind

__all__ = ["CONTAINED", "AttitudeLoop", "Command", "Measurement", "PositionController",
           "Reference", "Setup", "UnknownKind"]

ENTRY_POINT_GROUP = "quadmfc.controllers"


def _builtin() -> Mapping[str, str]:
    return MappingProxyType({
        "pd": "quadmfc.controllers.pd:PD",
        "ipd": "quadmfc.controllers.ipd:IPD",
        "pid": "quadmfc.controllers.pid:PID",
        "lee": "quadmfc.controllers.lee:Lee",
        "indi": "quadmfc.controllers.indi:INDI",
        "policy": "quadmfc.controllers.policy:Policy",
    })


BUILTIN: Mapping[str, str] = _builtin()
"""Built-in kind -> its import path."""

INSTANCE: Mapping[str, str] = MappingProxyType({"policy": "ars"})
"""The name of a built-in kind's default ``[controller.NAME]`` when it is not the kind's: the
kind ``policy`` with its default parameters flies the shipped policy, named ``ars``."""

COMPARED: tuple[str, ...] = ("pd", "ipd", "pid", "lee", "indi")
"""The controllers ``quadmfc compare`` and the report fly by default (a scenario's
``controllers``)."""

GROUP = Group("controller", "position controller", ENTRY_POINT_GROUP, lambda: BUILTIN,
              ("Params", "reset", "update"), "quadmfc.controllers")
"""How a controller kind is found (:mod:`quadmfc.plugins`)."""


def resolve(kind: str) -> type:
    """The controller class of ``kind``; :class:`UnknownKind` if there is none."""
    return GROUP.resolve(kind)


def fingerprint(kind: str) -> str | None:
    """What identifies the code of a kind that is not built in (see
    :meth:`quadmfc.plugins.Group.fingerprint`)."""
    return GROUP.fingerprint(kind)


def available() -> dict[str, str]:
    """Controller kinds known by name (built-ins, then entry points) -> their import path."""
    return GROUP.available()


def summary(cls: type) -> str:
    """The first line of a controller class's docstring."""
    doc = (cls.__doc__ or "").strip()
    return doc.splitlines()[0] if doc else ""


def error_summary(err: BaseException) -> str:
    """An exception as one line: ``ZeroDivisionError: division by zero`` (its first line)."""
    from quadmfc.schema import printable

    lines = str(err).strip().splitlines()
    return printable(f"{type(err).__name__}: {lines[0]}" if lines else type(err).__name__)


def _shape_text(value: Any) -> str:
    shape = getattr(value, "shape", None)
    if isinstance(value, np.ndarray):
        return str(shape) if value.dtype.kind in "fiu" else f"{shape} of dtype {value.dtype}"
    return type(value).__name__


class CommandCheck:
    """The run-time check of each command of a batch of ``n`` (cheap: it runs every position
    tick). ``shape(cmd)`` is None or what is wrong with the command as a whole (not a
    :class:`Command`, a wrong shape or dtype, a declared diagnostic missing or of a wrong
    shape); ``non_finite(cmd, meas)`` the rows (flights) whose thrust, attitude or acceleration
    holds NaN or inf although their measurement was finite, each with what, or None when every
    value is finite (a diagnostic may be NaN: say, an estimate not yet available)."""

    def __init__(self, n: int, diagnostics: tuple = ()):
        self.shapes = ((n,), (n, 3), (n, 3))
        self.diagnostics = tuple((sig.name, (n, *sig.shape)) for sig in diagnostics)

    def shape(self, cmd: Any) -> str | None:
        if not isinstance(cmd, Command):
            return f"update returned {type(cmd).__name__}, expected a Command"
        for name, value, shape in zip(_FIELDS, (cmd.thrust, cmd.attitude, cmd.acceleration),
                                      self.shapes, strict=True):
            if (not isinstance(value, np.ndarray) or value.shape != shape
                    or value.dtype.kind not in "fiu"):
                return f"Command.{name}: expected {shape}, got {_shape_text(value)}"
        if not self.diagnostics:
            return None
        diagnostics = cmd.diagnostics if isinstance(cmd.diagnostics, Mapping) else {}
        for name, shape in self.diagnostics:
            value = diagnostics.get(name)
            if value is None:
                return f"Command.diagnostics[{name!r}]: declared in DIAGNOSTICS but missing"
            if (not isinstance(value, np.ndarray) or value.shape != shape
                    or value.dtype.kind not in "fiub"):
                return (f"Command.diagnostics[{name!r}]: expected {shape}, got "
                        f"{_shape_text(value)}")
        return None

    def non_finite(self, cmd: Command, meas: Measurement) -> dict[int, str] | None:
        # one sum over each array, finite in the common case (a sum that overflows to inf is
        # looked at row by row below, and found finite)
        total = _add(cmd.thrust, None) + _add(cmd.attitude, None) + _add(cmd.acceleration, None)
        if math.isfinite(total):
            return None
        n = len(cmd.thrust)
        fine_in = np.ones(n, dtype=bool)
        for name in ("pos", "vel", "euler", "quat", "omega", "specific_force"):
            fine_in &= np.isfinite(getattr(meas, name)).reshape(n, -1).all(axis=1)
        arrays = [(f"Command.{name}", getattr(cmd, name)) for name in _FIELDS]
        out: dict[int, str] = {}
        for name, a in arrays:
            bad = ~np.isfinite(a.reshape(n, -1).astype(float)).all(axis=1) & fine_in
            for i in np.flatnonzero(bad):
                if int(i) not in out:
                    row = np.atleast_1d(a[i]).astype(float)
                    value = row[~np.isfinite(row)][0]
                    out[int(i)] = f"{name}: non-finite ({value}) from a finite measurement"
        return out or None


_FIELDS = ("thrust", "attitude", "acceleration")
_add = np.add.reduce  # a sum without ndarray.sum's overhead, per tick


def attitude_loop(ctrl: Any, params: Any, setup: Setup, compiled: bool = False) -> AttitudeLoop:
    """The controller's own attitude loop if it has one, else the cascaded attitude PID
    (``compiled``: the built-ins' compiled twins, the same torques)."""
    own = getattr(ctrl, "attitude_loop", None)
    if own is not None:
        loop = own(params, setup)
        if compiled and type(loop).__module__.startswith("quadmfc.") and hasattr(
                loop, "compiled"):  # a built-in's own loop (Lee's) has a compiled twin
            loop = loop.compiled()
        return loop
    from quadmfc.flight.attitude import AttitudeController, CompiledAttitudeController

    cls = CompiledAttitudeController if compiled else AttitudeController
    return cls(params, np.array(setup.inertia_kgm2), setup.n, setup.attitude_dt)
