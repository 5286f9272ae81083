"""Populations of flights: which scenario keys may differ between the flights of one batch, and
the flights of a ``vary``. This module is the one place that knows it: the loop refuses a batch
that breaks it, ``fly(..., vary=...)`` builds its flights from it, the sweep groups its points
into batches by :func:`structure`, and the tuner searches :func:`per_flight_param` parameters.

A batch is one ``mujoco.batch.Batch`` with one set of stages; flights in it may differ only in
the keys whose stages take per-flight (n, ...) arrays, :data:`PER_FLIGHT` (dotted keys as
``--set`` and sweep keys write them; ``[]`` stands for any index of an array of tables):

- ``seed`` (each flight's noise, sensors and turbulence), ``payload.mass_kg`` (a per-flight
  model field of the Batch), ``limits.nominal_mass_kg`` and ``limits.tilt_max_deg`` (the
  controller's :class:`Setup` holds them as (n,) arrays);
- the wind: ``wind.steady_mps``, each gust's start, duration and peak, the turbulence's
  intensities, scale lengths and airspeed floor, RotorS's wind force and directions;
- the drag coefficients of ``[aero]`` (not ``rotor_drag``, a switch, nor ``update_hz``, a rate);
- every ``[sensors.SIGNAL]`` effect (noise std, bias, random walk, delay, drop-out) and the
  ``[noise]`` stds;
- ``[actuators]`` (thrust gain, lag constants) and each ``[[motor_fault]]``'s rotor, start and
  effectiveness;
- every numeric parameter of a ``[controller.NAME]`` (``kp``, ``lam``...) not declared
  ``per_flight=False``: the controller gets them stacked, (n,) or (n, 3) arrays, and computes
  with them row by row.

A stage that some flights need and others do not (turbulence in one flight only, a sensor delay
in one) is built for all, with zeros for the others, which leaves their numbers as they would be
alone (a test checks it bit for bit). Every other key (rates, duration, the model, the reference,
the start, the pulses, the attitude loop, the monitor's limits, a controller's kind or its string
options, switches, the number of gusts or faults) changes the stages themselves: flights that
differ there fly in separate batches (:func:`structure` is the grouping key; a sweep does it).
"""

import dataclasses
import functools
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from quadmfc import controllers
from quadmfc.scenario import SEED_END, Scenario, flown, validate, validate_params
from quadmfc.schema import ConfigError, Variant, from_table, to_table

PER_FLIGHT = (
    "seed", "payload.mass_kg", "limits.nominal_mass_kg", "limits.tilt_max_deg",
    "wind.steady_mps", "wind.gust[].start_s", "wind.gust[].duration_s", "wind.gust[].peak_mps",
    "wind.turbulence.sigma_mps", "wind.turbulence.scale_m", "wind.turbulence.min_airspeed_mps",
    "wind.force.mean_n", "wind.force.direction", "wind.force.gust_n",
    "wind.force.gust_direction",
    "aero.rotor_drag_ns2pm", "aero.rolling_moment_ns2", "aero.body_drag_linear_nspm",
    "aero.body_drag_cd", "aero.body_area_m2", "aero.air_density_kgpm3",
    "sensors.*.*", "noise.*",
    "actuators.*", "motor_fault[].rotor", "motor_fault[].start_s", "motor_fault[].effectiveness",
    "controller.*.<numeric>",
)
"""The keys that may differ within one batch (``*``: any name; ``[]``: any index)."""

_INDEX = re.compile(r"\[\d+\]")
_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*)(?:\[(\d+)\])?")
_PATTERNS = tuple(p.split(".") for p in PER_FLIGHT if not p.startswith("controller."))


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


@functools.lru_cache(maxsize=4096)  # a scenario's keys are few; asked for every flight
def _listed(key: str) -> bool:
    """``key`` (not a controller's) matches a pattern of :data:`PER_FLIGHT`."""
    parts = _INDEX.sub("[]", key).split(".")
    return any(len(p) == len(parts) and all(a in ("*", b) for a, b in zip(p, parts, strict=True))
               for p in _PATTERNS)


def is_per_flight(s: Any, key: str) -> bool:
    """True if dotted ``key`` of scenario ``s`` may differ between flights of one batch."""
    parts = key.split(".")
    if parts[0] == "controller":
        if len(parts) != 3 or parts[1] not in s.controller or parts[2] == "kind":
            return False
        params = s.controller[parts[1]].params
        return (dataclasses.is_dataclass(params)
                and any(f.name == parts[2] for f in dataclasses.fields(params))
                and per_flight_param(params, parts[2]))
    return _listed(key)


def _leaf(s: Any, key: str) -> tuple[Any, str | None]:
    """The value of dotted ``key`` in ``s`` (a controller's parameter too), or (None, why it
    is not a key of ``s``)."""
    node: Any = s
    for part in key.split("."):
        m = _PART.fullmatch(part)
        if isinstance(node, Mapping):  # the controller table
            if m is None or m[2] is not None or part not in node:
                return None, "no such [controller.NAME] in the scenario: " + ", ".join(node)
            node = node[part].params
            continue
        names = [f.name for f in dataclasses.fields(node)] if dataclasses.is_dataclass(node) \
            else []
        if m is None or m[1] not in names:
            return None, "not a key of the scenario" + (
                "; allowed here: " + ", ".join(names) if names else "")
        node = getattr(node, m[1])
        if m[2] is not None:
            if not isinstance(node, tuple):
                return None, f"{m[1]} is not an array of tables"
            if int(m[2]) >= len(node):
                return None, f"the scenario has {len(node)} [[{m[1]}]] table(s)"
            node = node[int(m[2])]
    return node, None


def why_shared(s: Any, key: str) -> str | None:
    """None if dotted ``key`` may differ between the flights of one batch of ``s``; else why
    not, in words (the key is unknown, or what its stage shares)."""
    value, unknown = _leaf(s, key)
    if unknown is not None:
        return unknown
    if is_per_flight(s, key):
        return None
    if dataclasses.is_dataclass(value) or isinstance(value, tuple) and (
            not value or dataclasses.is_dataclass(value[0])):
        return "it is a table or an array of tables (their count is shared): vary its keys"
    if isinstance(value, bool):
        return "it switches a stage on or off for the whole batch"
    if isinstance(value, str):
        return "it is a kind or a choice, which builds the batch's stages"
    return ("its stage is shared by the batch's flights (a rate, the duration, model, "
            "reference, start, pulses, attitude loop, a monitor limit, or a controller "
            "parameter declared per_flight=False)")


def structure(s: Any) -> str:
    """The grouping key: the scenario with every per-flight key left out, as canonical JSON."""
    table = to_table(s)
    for key in ("name", "description"):
        table.pop(key, None)

    def prune(node: dict, prefix: str) -> None:
        for k in list(node):
            key, v = f"{prefix}{k}", node[k]
            if isinstance(v, dict):
                prune(v, key + ".")
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for i, x in enumerate(v):
                    prune(x, f"{key}[{i}].")
            elif _listed(key):
                del node[k]

    controller = table.pop("controller")
    prune(table, "")
    table["controller"] = {name: {k: v for k, v in entry.items()
                                  if not is_per_flight(s, f"controller.{name}.{k}")}
                           for name, entry in controller.items()}
    return json.dumps(table, sort_keys=True)


def one_batch(flights: Sequence[Any]) -> bool:
    """True if the scenarios ``flights`` may fly in one batch. Quick for flights made from the
    first by ``dataclasses.replace`` of the seed and payload mass only (they share every other
    part); else each flight's :func:`structure` against the first's, computed once."""
    a = flights[0]
    first: list[str] = []
    for b in flights[1:]:
        shared = all(getattr(a, f.name) is getattr(b, f.name) for f in dataclasses.fields(a)
                     if f.name not in ("seed", "payload"))
        if shared and a.payload.offset_m == b.payload.offset_m:
            continue
        first = first or [structure(a)]
        if structure(b) != first[0]:
            return False
    return True


# -- vary: the flights of one batch from a scenario and per-flight values ---------------------

def _with_value(s: Scenario, key: str, value: Any, source: str) -> Scenario:
    """``s`` with dotted per-flight ``key`` set to ``value``, converted and checked as a file's
    value would be (ConfigError naming ``source`` and the key)."""
    if isinstance(value, np.ndarray | np.generic):  # numbers from numpy, as Python's
        value = value.tolist()
    parts = key.split(".")
    if parts[0] == "controller":
        name, field = parts[1], parts[2]
        entry = s.controller[name]
        table = {**to_table(entry.params), field: value}
        params = validate_params(controllers.resolve(entry.kind), table, source,
                                 f"controller.{name}")
        return dataclasses.replace(s, controller=MappingProxyType(
            {**s.controller, name: Variant(entry.kind, params)}))

    if key == "seed":  # the scenario's one per-flight leaf of its own
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < SEED_END:
            raise ConfigError(source, "seed", f"got {value!r}, expected an integer in "
                              "[0, 2^63 - 1]")
        return dataclasses.replace(s, seed=int(value))

    def put(node: Any, rest: list[str], prefix: str) -> Any:
        m = _PART.fullmatch(rest[0])
        name, index = m[1], m[2]
        if len(rest) == 1:  # the leaf: converted and checked by its table's own field
            made = from_table(type(node), {name: value}, source, prefix.rstrip("."))
            return dataclasses.replace(node, **{name: getattr(made, name)})
        child = getattr(node, name)
        where = f"{prefix}{rest[0]}."
        if index is None:
            return dataclasses.replace(node, **{name: put(child, rest[1:], where)})
        i = int(index)
        new = (*child[:i], put(child[i], rest[1:], where), *child[i + 1:])
        return dataclasses.replace(node, **{name: new})

    return put(s, parts, "")


def _values(key: str, values: Any, n: int, where: str) -> list:
    if isinstance(values, str | bytes | Mapping) or not isinstance(values, Iterable):
        raise ConfigError(where, key, f"got {type(values).__name__}, expected one value per "
                          f"flight (a list of {n})")
    values = list(values)
    if len(values) != n:
        raise ConfigError(where, key, f"got {len(values)} values, expected one per flight: "
                          f"n = {n}")
    return values


def _checked(s: Scenario, vary: Any, n: int, where: str) -> dict[str, list]:
    """``vary`` checked against scenario ``s`` (its varied controllers validated) and ``n``:
    each key may differ within a batch (else one ConfigError naming it and why), each has
    ``n`` values (the values themselves are checked when the flights are made)."""
    if not isinstance(vary, Mapping):
        raise ConfigError("fly", "vary", f"got {type(vary).__name__}, expected a dict "
                          "{\"KEY\": [one value per flight]}, e.g. {\"wind.steady_mps\": "
                          "[[0, 0, 0], [2, 0, 0]]}")
    out = {}
    for key, values in vary.items():
        if not isinstance(key, str):
            raise ConfigError(where, repr(key), "expected a dotted key as a string, e.g. "
                              "\"wind.steady_mps\"")
        unknown = _leaf(s, key)[1]
        if unknown is not None:
            raise ConfigError(where, key, unknown)
        why = why_shared(s, key)
        if why is not None:
            raise ConfigError(where, key, f"cannot differ within one batch: {why} (a sweep "
                              "flies such values in separate batches: quadmfc sweep --grid "
                              f"{key}=...)")
        out[key] = _values(key, values, n, where)
    return out


def flights(s: Scenario, n: int, vary: Any, names: Mapping[str, str] | None = None,
            source: str = "fly") -> list[Scenario]:
    """The ``n`` flights of validated scenario ``s`` with ``vary`` ({dotted key: one value per
    flight}) applied: flight i has ``vary[key][i]`` for each key. A key that cannot differ
    within one batch, or without ``n`` values, is one ConfigError naming it and why; each
    flight is validated (one ConfigError naming the flight, the argument its values came from,
    ``names[key]``, default ``vary['KEY']``, and the key)."""
    for key in vary if isinstance(vary, Mapping) else ():
        parts = key.split(".") if isinstance(key, str) else ()
        if len(parts) == 3 and parts[0] == "controller" and parts[1] in s.controller:
            s = flown(s, parts[1])  # a user kind's parameters are known once validated
    vary = _checked(s, vary, n, f"{source}: vary")
    names = names or {}
    out = []
    for i in range(n):
        label = ", ".join(f"{names.get(k, f'vary[{k!r}]')}[{i}]" for k in vary)
        where = f"{source}: flight {i}" + (f" ({label})" if label else "")
        f = s
        for key, values in vary.items():
            f = _with_value(f, key, values[i], where)
        if f is not s:
            validate(f, where, s)
        out.append(f)
    return out
