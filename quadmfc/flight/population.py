"""Populations of flights: which scenario keys may differ between the flights of one batch.

A batch is one ``mujoco.batch.Batch`` with one set of stages; flights in it may differ only in
the keys the stages take per flight (:data:`PER_FLIGHT`):

- ``seed`` (each flight's noise), ``payload.mass_kg`` (a per-flight model field of the Batch);
- ``limits.nominal_mass_kg`` and ``limits.tilt_max_deg`` (the controller's :class:`Setup` holds
  them as (n,) arrays);
- every numeric parameter of a ``[controller.NAME]`` (``kp``, ``lam``...) not declared
  ``per_flight=False``: the controller gets them stacked, (n,) or (n, 3) arrays, and computes
  with them row by row.

Every other key (rates, duration, reference, start, disturbances, noise levels, a controller's
kind or its string options...) changes the stages themselves, so flights that differ there fly
in separate batches (:func:`structure` is the grouping key).
"""

import dataclasses
import json
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from quadmfc.schema import to_table

PER_FLIGHT = ("seed", "payload.mass_kg", "limits.nominal_mass_kg", "limits.tilt_max_deg",
              "controller.*.<numeric>")


def _numeric(v: Any) -> bool:
    if isinstance(v, bool):
        return False
    if isinstance(v, int | float):
        return True
    return isinstance(v, list | tuple) and bool(v) and all(_numeric(x) for x in v)


def per_flight_param(params: Any, name: str) -> bool:
    """True if the controller parameter ``name`` of ``params`` (a ``Params`` dataclass) may
    differ between the flights of one batch: numeric, and not declared ``per_flight=False``."""
    field = next(f for f in dataclasses.fields(params) if f.name == name)
    return field.metadata.get("per_flight", True) and _numeric(getattr(params, name))


def is_per_flight(s: Any, key: str) -> bool:
    """True if dotted ``key`` of scenario ``s`` may differ between flights of one batch."""
    parts = key.split(".")
    if parts[0] == "controller" and len(parts) == 3 and parts[1] in s.controller:
        return parts[2] != "kind" and per_flight_param(s.controller[parts[1]].params, parts[2])
    return key in PER_FLIGHT


def structure(s: Any) -> str:
    """The grouping key: the scenario with every per-flight key left out, as canonical JSON."""
    table = to_table(s)
    for key in ("seed", "name", "description"):
        table.pop(key, None)
    table["payload"].pop("mass_kg")
    for key in ("nominal_mass_kg", "tilt_max_deg"):
        table["limits"].pop(key)
    for name, entry in table["controller"].items():
        table["controller"][name] = {k: v for k, v in entry.items()
                                     if not is_per_flight(s, f"controller.{name}.{k}")}
    return json.dumps(table, sort_keys=True)


def same_structure(a: Any, b: Any) -> bool:
    """True if scenarios ``a`` and ``b`` may fly in one batch. Quick when ``b`` was made from
    ``a`` by ``dataclasses.replace`` of per-flight keys only (they share every other part)."""
    shared = all(getattr(a, f.name) is getattr(b, f.name) for f in dataclasses.fields(a)
                 if f.name not in ("seed", "payload"))
    if shared and a.payload.offset_m == b.payload.offset_m:
        return True
    return structure(a) == structure(b)


def per_flight(flights: Sequence[Any], get: Callable[[Any], Any]) -> Any:
    """``get(flight)`` for every flight: the one value if all agree, else a (n, ...) array."""
    values = [get(f) for f in flights]
    if all(v == values[0] for v in values[1:]):
        return values[0]
    return np.array(values, dtype=float)


def stack_params(params: Sequence[Any]) -> Any:
    """One params dataclass for a batch: each field the common value, or the (n, ...) array of
    the per-flight numeric values."""
    first = params[0]
    return dataclasses.replace(first, **{
        f.name: per_flight(params, lambda p, name=f.name: getattr(p, name))
        for f in dataclasses.fields(first)
    })
