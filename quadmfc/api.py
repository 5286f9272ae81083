"""The Python API: what ``import quadmfc`` offers (re-exported there, imported lazily).

    import quadmfc
    s = quadmfc.load("square", ["duration_s=10"])          # a validated Scenario
    s = quadmfc.with_controller(s, "pd_soft", kind="pd", kp=[1.0, 1.0, 2.0])
    s = quadmfc.with_reference(s, my_path)  # optional: t (K,) s -> pos, vel, acc (K, 3)
    logs = [quadmfc.fly(s, name) for name in ("pd", "pd_soft", "ipd")]
    print(quadmfc.evaluate(logs[0])["rmse"]["3d"])         # m
    quadmfc.plot(logs, "square.png"); quadmfc.record(logs, "square.rrd")
    quadmfc.save_table(logs, "square.parquet")

(The names avoid the submodules' own: ``quadmfc.outputs.metrics`` is the module of the definitions,
``quadmfc.evaluate`` the function.)

``fly`` flies one flight or a batch (``n``; each flight's own values of per-flight keys with
``vary={"wind.steady_mps": [...], ...}``, ``seeds`` and ``payload_mass_kg`` its shorthands) and
returns a :class:`~quadmfc.flight.flightlog.FlightLog`; Ctrl-C raises
:class:`~quadmfc.flight.loop.FlightInterrupted` (a KeyboardInterrupt) whose ``log`` holds the
flights so far. :class:`~quadmfc.flight.loop.Loop` is the same closed loop one position period per
``step()`` (a given command or rotor thrusts instead of the controller's, for learned policies and
viewers). Bad input raises :class:`~quadmfc.schema.ConfigError` with a one-line message.

A controller kind that is not built in is checked before it flies (``fly``, ``compare`` and
``sim.fly_flights``): its ``[controller.NAME]`` table is validated then (not when the scenario
is loaded, which executes no controller's file), and the quick contract
(:func:`quadmfc.controllers.contract.ensure_contract`, cached) raises ConfigError if a flight in a
batch would not be the same flight alone, and warns
(:class:`quadmfc.controllers.contract.ContractWarning`) for its other checks. ``fly(...,
contract=False)`` or ``QUADMFC_NO_CONTRACT_CHECK=1`` skips it, for those who know their controller.
A controller that raises, returns a malformed command or NaN does not raise here: its flights end
with status ``controller_error`` and the reason.
"""

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from quadmfc import controllers
from quadmfc.flight.flightlog import FlightLog
from quadmfc.flight.sim import FlightInterrupted, Loop, fly
from quadmfc.scenario import (
    CallableReference,
    Scenario,
    check,
    load,
    validate,
    validate_params,
)
from quadmfc.schema import ENTRY_NAME, ConfigError, Variant

__all__ = ["ConfigError", "FlightInterrupted", "FlightLog", "Loop", "Scenario", "compare",
           "evaluate", "fly", "load", "plot", "record", "save_table", "with_controller",
           "with_reference"]


def with_controller(scenario: Scenario, name: str, kind: str | None = None,
                    **params: Any) -> Scenario:
    """``scenario`` with ``[controller.NAME]`` set: its ``kind`` (default NAME, or the existing
    entry's kind) and parameters (validated as in a file; lists for vectors)."""
    validate(scenario, "with_controller: scenario")
    if not isinstance(name, str) or not ENTRY_NAME.fullmatch(name):
        raise ConfigError("with_controller", "name", f"got {name!r}, expected a name of "
                          "letters, digits, _ and -, not starting with a digit or -")
    if kind is not None and not isinstance(kind, str):
        raise ConfigError("with_controller", "kind", f"got {kind!r}, expected a string")
    old = scenario.controller.get(name)
    kind = kind or (old.kind if old is not None else name)
    try:
        cls = controllers.resolve(kind)
    except controllers.UnknownKind as err:
        raise ConfigError("with_controller", f"controller.{name}.kind", str(err)) from None
    base = {} if old is None or old.kind != kind else {
        k: list(v) if isinstance(v, tuple) else v for k, v in vars(old.params).items()}
    entry = Variant(kind, validate_params(cls, {**base, **params}, "with_controller",
                                          f"controller.{name}"))
    out = replace(scenario, controller=MappingProxyType({**scenario.controller, name: entry}))
    check(out, "with_controller")
    return out


def with_reference(scenario: Scenario, fn: Any, yaw_deg: float = 0.0,
                   yaw: str = "fixed") -> Scenario:
    """``scenario`` tracking ``fn``: ``fn(t)``, ``t`` (K,) s from the flight's start, returns
    the position (m), velocity (m/s) and acceleration (m/s^2), world ENU, (K, 3) each, or those
    and jerk and snap; the same for every flight of a batch. Outputs record it as ``kind =
    "callable"``, ``function = "callable:<qualname>"`` (a file that says so cannot be flown
    again: the function is not in it). ``yaw``: ``"fixed"`` (``yaw_deg``) or ``"tangent"``."""
    from quadmfc.flight import reference

    validate(scenario, "with_reference: scenario")
    if not callable(fn):
        raise ConfigError("with_reference", "fn", f"got {type(fn).__name__}, expected a "
                          "function t -> (pos, vel, acc)")
    if yaw not in ("fixed", "tangent"):
        raise ConfigError("with_reference", "yaw", f"got {yaw!r}, expected 'fixed' or "
                          "'tangent'")
    if isinstance(yaw_deg, bool) or not isinstance(yaw_deg, int | float) \
            or not abs(yaw_deg) < float("inf"):
        raise ConfigError("with_reference", "yaw_deg", f"got {yaw_deg!r}, expected a finite "
                          "number")
    spec = CallableReference(fn, float(yaw_deg), yaw)
    dt = scenario.rates.position_dt
    reference.sample(spec, scenario.start.position_m, np.array([0.0, dt]))  # says now if it fails
    out = replace(scenario, reference=spec)
    check(out, "with_reference")
    return out


def compare(scenario: Scenario, names: Sequence[str] | None = None, **kwargs: Any
            ) -> list[FlightLog]:
    """Fly each named controller (default: the scenario's ``controllers``) in turn."""
    validate(scenario, "compare: scenario")
    if names is not None and (isinstance(names, str | bytes) or not isinstance(names, Sequence)
                              or not all(isinstance(n, str) for n in names)):
        raise ConfigError("compare", "names", f"got {names!r}, expected a list of controller "
                          "names, e.g. [\"pd\", \"ipd\"]")
    for name in names or ():
        if name not in scenario.controller:
            raise ConfigError("compare", "names", f"got {name!r}, expected names of the "
                              "scenario's [controller.NAME]: " + ", ".join(scenario.controller))
    return [fly(scenario, name, **kwargs) for name in (names or scenario.controllers)]


def evaluate(log: FlightLog, flight: int = 0) -> dict:
    """The metrics of one flight (see :mod:`quadmfc.outputs.metrics`)."""
    from quadmfc.outputs import metrics as m

    return m.compute(log, flight)


def save_table(logs: FlightLog | Sequence[FlightLog], path: str | Path) -> Path:
    """Every flight as one long table, ``.parquet`` or ``.csv`` (see
    :mod:`quadmfc.outputs.export`)."""
    from quadmfc.outputs import export as e

    return e.export([logs] if isinstance(logs, FlightLog) else list(logs), Path(path))


def plot(logs: FlightLog | Sequence[FlightLog], path: str | Path, note: str = "") -> Path:
    """The paper's figures for flight 0 of each log, ``.png`` or ``.svg``; ``note`` says what
    was flown differently from the scenario's file (see ``scenario.differences``)."""
    from quadmfc.outputs import plots

    return plots.figure([logs] if isinstance(logs, FlightLog) else list(logs), Path(path), note)


def record(logs: FlightLog | Sequence[FlightLog], path: str | Path, title: str = "") -> Path:
    """A Rerun recording (``.rrd``) of flight 0 of each log, overlaid."""
    from quadmfc.outputs import recording

    logs = [logs] if isinstance(logs, FlightLog) else list(logs)
    title = title or f"{logs[0].scenario.name}: " + " vs ".join(g.controller for g in logs)
    return recording.write(logs, Path(path), title=title)

