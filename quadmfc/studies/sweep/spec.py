"""A sweep's definition: its axes (:class:`Axis`), the :class:`Definition` that decides its
rows, and their parsing from the command line (``--grid``, ``--random``) and a scenario's
``[sweep]`` table. See :mod:`quadmfc.studies.sweep` for the axes' syntax."""

import dataclasses
import functools
import json
from typing import Any

import numpy as np

from quadmfc import scenario
from quadmfc.schema import ConfigError, value_text

DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")
DEFAULT_SAMPLES = 10  # draws of the random axes when ``samples`` is not given
MAX_FLIGHTS = 1_000_000  # a plan beyond this is refused before it is built (each is a row)


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept key: ``kind`` is ``grid`` (``values``) or a distribution (``args``)."""

    key: str
    kind: str
    values: tuple = ()
    args: tuple = ()

    @functools.cached_property
    def _tables(self) -> bool:
        return any(map(_holds_table, self.values))

    def column(self, value: Any) -> Any:
        """A point's value as its row holds it: as given, or for an axis over tables
        (``motor_fault=[[{...}], []]``, which no Parquet number or list column holds) every
        value as its TOML text."""
        return value_text(value) if self._tables and value is not None else value


def _holds_table(v: Any) -> bool:
    return isinstance(v, dict) or (isinstance(v, list) and any(map(_holds_table, v)))


@dataclasses.dataclass(frozen=True)
class Definition:
    """Everything that decides a sweep's rows (its JSON stamps its partial results)."""

    scenario: str  # a bundled name or a path
    scenario_text: str  # the file's text, so a worker elsewhere flies the same
    sets: tuple[str, ...]
    controllers: tuple[str, ...]
    axes: tuple[Axis, ...]
    samples: int = 0
    lhs: bool = False
    seeds: int = 1
    combine: str = "product"
    rng_seed: int = 0
    metrics: tuple[str, ...] = ("rmse.3d",)
    # (path, sha256) of each controller file (kind "path/file.py:Class") the sweep flies: a
    # resumed sweep whose file changed is another sweep
    sources: tuple[tuple[str, str], ...] = ()

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), sort_keys=True)


def _number(text: str, source: str, key: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ConfigError(source, key, f"got {text!r}, expected a number") from None


def parse_grid(text: str, source: str = "--grid") -> Axis:
    """``KEY=START:STOP:COUNT`` or ``KEY=[v1, v2]``."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key or not raw:
        raise ConfigError(source, text, "expected KEY=START:STOP:COUNT or KEY=[v1, v2, ...]")
    if raw.startswith("["):
        _, value = scenario.parse_override(f"v={raw}")
        if not isinstance(value, list) or not value:
            raise ConfigError(source, key, f"got {raw!r}, expected a non-empty list of values")
        return Axis(key, "grid", tuple(value))
    parts = raw.split(":")
    if len(parts) != 3:
        raise ConfigError(source, key, f"got {raw!r}, expected START:STOP:COUNT")
    start, stop = (_number(p, source, key) for p in parts[:2])
    try:
        count = int(parts[2])
    except ValueError:
        raise ConfigError(source, key, f"got count {parts[2]!r}, expected a whole number") from None
    if count < 1 or (count == 1 and start != stop):
        raise ConfigError(source, key,
                          f"got {raw!r}: an empty range (COUNT must be >= 1, and 1 only "
                          "when START = STOP)")
    if count > MAX_FLIGHTS:  # refused before the values are made
        raise ConfigError(source, key,
                          f"got COUNT {count}, more than the {MAX_FLIGHTS} flights one "
                          "sweep may plan")
    # 12 significant digits: 0:0.3:4 gives 0.1, not linspace's 0.10000000000000002
    values = [float(f"{v:.12g}") for v in np.linspace(start, stop, count)]
    whole = all(p.strip().lstrip("+-").isdigit() for p in parts[:2])
    if whole and count > 1 and (stop - start) % (count - 1) == 0:
        values = [int(round(v)) for v in values]
    return Axis(key, "grid", tuple(values))


def parse_random(text: str, source: str = "--random") -> Axis:
    """``KEY=uniform:LO:HI``, ``normal:MEAN:STD``, ``loguniform:LO:HI``, ``choice:A,B,...``."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    kind, _, rest = raw.partition(":")
    if not sep or not key or kind not in DISTRIBUTIONS:
        raise ConfigError(source, key or text, f"got {raw!r}, expected one of " + ", ".join(
            f"{d}:..." for d in DISTRIBUTIONS))
    if kind == "choice":
        _, options = scenario.parse_override(f"v=[{rest}]")  # TOML values: 1, [1, 2], "a"
        if not isinstance(options, list):  # bare words: finite_difference,algebraic
            options = [o.strip() for o in rest.split(",") if o.strip()]
        if not options:
            raise ConfigError(source, key, "choice: expected at least one option, choice:A,B,...")
        return Axis(key, "choice", args=tuple(options))
    parts = rest.split(":")
    if len(parts) != 2:
        raise ConfigError(source, key, f"got {raw!r}, expected {kind}:A:B")
    a, b = (_number(p, source, key) for p in parts)
    if kind in ("uniform", "loguniform") and not a < b:
        raise ConfigError(source, key, f"got {raw!r}: an empty range (expected LO < HI)")
    if kind == "loguniform" and a <= 0:
        raise ConfigError(source, key, f"got {raw!r}: loguniform needs 0 < LO")
    if kind == "normal" and b <= 0:
        raise ConfigError(source, key, f"got {raw!r}: normal needs STD > 0")
    return Axis(key, kind, args=(a, b))


def from_table(table: dict, source: str) -> dict[str, Any]:
    """The ``[sweep]`` table of a scenario file as keyword arguments of :class:`Definition`."""
    known = {"grid", "random", "samples", "lhs", "seeds", "combine", "rng_seed", "metrics"}
    for k in table:
        if k not in known:
            raise ConfigError(source, f"sweep.{k}",
                              "unknown key; allowed: " + ", ".join(sorted(known)))
    for k in ("grid", "random"):
        if not isinstance(table.get(k, {}), dict):
            raise ConfigError(source, f"sweep.{k}", f"got {table[k]!r}, expected a table of KEY = "
                       + ("\"START:STOP:COUNT\" or [v1, v2, ...]" if k == "grid"
                          else "\"uniform:LO:HI\" (or normal, loguniform, choice)"))
    axes = [parse_grid(f"{k}={v if isinstance(v, str) else value_text(v)}", source)
            for k, v in table.get("grid", {}).items()]
    for k, v in table.get("random", {}).items():
        if not isinstance(v, str):
            raise ConfigError(source, f"sweep.random.{k}", f"got {v!r}, expected a string such as "
                       "\"uniform:LO:HI\"")
        axes.append(parse_random(f"{k}={v}", source))
    out: dict[str, Any] = {"axes": tuple(axes)}
    for k in ("samples", "seeds", "rng_seed"):
        if k in table:
            out[k] = whole(table[k], source, f"sweep.{k}", 0 if k == "rng_seed" else 1)
    for k, kind in (("lhs", bool), ("combine", str)):
        if k in table:
            if not isinstance(table[k], kind):
                raise ConfigError(source, f"sweep.{k}", f"got {table[k]!r}, expected "
                           + ("true or false" if kind is bool else "\"product\" or \"zip\""))
            out[k] = table[k]
    if "metrics" in table:
        m = table["metrics"]
        if not isinstance(m, list) or not m or not all(isinstance(x, str) for x in m):
            raise ConfigError(source, "sweep.metrics",
                              f"got {m!r}, expected a list of \"NAME.AXIS\"")
        out["metrics"] = tuple(m)
    return out


def whole(v: Any, source: str, key: str, least: int) -> int:
    """``v`` if it is an integer >= ``least`` (not a bool), else ConfigError."""
    if not isinstance(v, int) or isinstance(v, bool) or v < least:
        raise ConfigError(source, key, f"got {v!r}, expected an integer >= {least}")
    return v
