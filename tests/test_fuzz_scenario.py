"""Fuzzing the scenario loader and ``--set``: any document and overrides either load or raise the
one-line ConfigError, never anything else.

The documents are built from the schema itself (the dataclasses of ``quadmfc/scenario.py``,
walked with ``dataclasses.fields`` and their type hints), so a new key or controller is fuzzed
without editing this file; each value is now and then replaced by junk (a wrong type, NaN, inf,
a huge integer, an odd string or table), unknown keys are added, and the text is sometimes
mutated. The documents go through ``scenario.parse``, which is ``scenario.load`` once the file
is read. Profiles are in ``tests/conftest.py``: ``HYPOTHESIS_PROFILE=slow`` runs more examples.
"""

import contextlib
import dataclasses
import math
import string
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hypothesis import given
from hypothesis import strategies as st

from quadmfc import scenario
from quadmfc.schema import ConfigError, Variant, Vec3, _value
from quadmfc.world import forces, sensors

# text a TOML file can hold (UTF-8: no lone surrogates), odd characters included
TEXT = st.text(st.characters(exclude_categories=("Cs",)), max_size=12)
ODD_INTS = st.sampled_from([0, -1, 2**63 - 1, 2**63, -(2**63) - 1, 10**400])
ODD_FLOATS = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -0.0, 5e-324])
JUNK = st.recursive(
    st.one_of(st.booleans(), st.integers(), st.floats(), ODD_INTS, ODD_FLOATS, TEXT),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(TEXT, inner, max_size=3),
    max_leaves=6,
)


def mostly(usual: st.SearchStrategy, rare: st.SearchStrategy) -> st.SearchStrategy:
    """``usual`` 24 times in 25, else ``rare``: most documents stay loadable."""
    return st.one_of([usual] * 24 + [rare])


def value_of(tp: Any, meta: Mapping[str, Any]) -> st.SearchStrategy:
    """Values of a config field's type as tomllib gives them (lists for tuples, dicts for
    tables), out of range now and then."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is bool:
        good = st.booleans()
    elif tp is int:
        good = mostly(st.sampled_from([1, 2, 5, 10, 100, 500, 1000]),
                      st.integers(-5, 5000) | ODD_INTS)
    elif tp is float:
        good = mostly(st.floats(0.01, 100) | st.integers(1, 100),
                      st.floats(-1e3, 1e3) | st.integers(-5, 0) | ODD_INTS | ODD_FLOATS)
    elif tp is str:
        good = mostly(st.sampled_from(meta.get("choices") or ("x",)), TEXT)
    elif tp == Vec3:
        good = mostly(st.lists(value_of(float, {}), min_size=3, max_size=3),
                      st.lists(value_of(float, {}), max_size=4))
    elif origin is tuple and args[0] is Variant:
        # an array of tables that each name their kind ([[forces]]): a built-in's params
        good = st.lists(st.one_of([
            table_of(meta["variants"].resolve(k)).map(lambda t, k=k: {"kind": k, **t})
            for k in kinds_of(meta["variants"])]), max_size=2)
    elif origin is tuple:
        good = st.lists(value_of(args[0], meta), max_size=3)
    elif dataclasses.is_dataclass(tp):
        good = table_of(tp)
    elif origin in (Mapping, dict):
        # a table of controller tables: each named entry a kind's params, its kind a key
        kinds = {name: type(v.params) for name, v in meta["variants"].defaults().items()}
        kind_key = st.fixed_dictionaries({}, optional={"kind": mostly(
            st.sampled_from(sorted(kinds)), TEXT | JUNK)})
        good = st.fixed_dictionaries({}, optional={
            k: st.tuples(table_of(c), kind_key).map(lambda t: {**t[0], **t[1]})
            for k, c in kinds.items()})
    else:
        raise TypeError(f"the fuzzer does not know config type {tp!r}")
    return mostly(good, JUNK)


def kinds_of(variants: Any) -> list[str]:
    """The built-in kinds an array of kind tables takes (a force model's, a sensor effect's)."""
    out = []
    for kind in (*forces.BUILTIN, *sensors.BUILTIN):
        with contextlib.suppress(LookupError):
            variants.resolve(kind)
            out.append(kind)
    return out


def table_of(cls: type) -> st.SearchStrategy:
    """Tables of a config class: any subset of its keys, now and then an unknown one."""
    hints = typing.get_type_hints(cls)
    known = st.fixed_dictionaries(
        {}, optional={f.name: value_of(hints[f.name], f.metadata) for f in dataclasses.fields(cls)})
    unknown = mostly(st.just({}), st.dictionaries(TEXT, JUNK, min_size=1, max_size=2))
    return st.tuples(known, unknown).map(lambda t: {**t[1], **t[0]})


def toml(v: Any) -> str:
    """Inline TOML of a tomllib-like value (keys quoted, so any string is a key)."""
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_value(k)} = {toml(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(toml(x) for x in v) + "]"
    return _value(v)


def fields_of(cls: type, prefix: str = "") -> dict[str, tuple[Any, Mapping[str, Any]]]:
    """Dotted key -> (type, metadata) of every field of the schema, as ``--set`` names them."""
    hints, out = typing.get_type_hints(cls), {}
    for f in dataclasses.fields(cls):
        out[prefix + f.name] = (hints[f.name], f.metadata)
        if dataclasses.is_dataclass(hints[f.name]):
            out.update(fields_of(hints[f.name], f"{prefix}{f.name}."))
        variants = f.metadata.get("variants")
        for name, entry in (variants.defaults() if variants else {}).items():
            out[f"{prefix}{f.name}.{name}.kind"] = (str, {})
            out.update(fields_of(type(entry.params), f"{prefix}{f.name}.{name}."))
    return out


FIELDS = fields_of(scenario.Scenario)
# and a few that are not: unknown, empty, a child of a value, a table's unknown child
KEYS = st.sampled_from(sorted(FIELDS) + ["", "nope", "name.x", "rates.nope", "controller.nope.kp"])
# built once: a strategy built inside a draw is validated anew each time, which is slow
VALUES = {key: value_of(*FIELDS[key]) for key in FIELDS}
RAW = mostly(st.just(False), st.just(True))
MUTATION = st.sampled_from(["as is"] * 8 + ["insert", "cut"])
INSERTED = st.sampled_from(list(string.punctuation) + ["\n", "\x00", "\ufeff"])


@st.composite
def override(draw) -> str:
    """``KEY=VALUE``: a schema key (or a random one) and a value of its type as TOML text, or
    raw text (a bare word, a syntax error, no ``=`` at all)."""
    if draw(RAW):
        return draw(TEXT)
    key = draw(KEYS)
    value = toml(draw(VALUES.get(key, JUNK)))
    return f"{key} = {value}" if draw(st.booleans()) else f"{key}={value}"


@st.composite
def document(draw) -> str:
    """A scenario file's text: a few of the schema's keys (whole tables or single values, now and
    then an unknown key) given values, and sometimes mutated: a character inserted, or cut short."""
    table: dict[str, Any] = {}
    for key in sorted(draw(st.lists(KEYS, max_size=5))):
        value = draw(VALUES.get(key, JUNK))
        with contextlib.suppress(ConfigError):  # a key below one that is not a table
            scenario.apply_overrides(table, [(key, value)])
    text = "\n".join(f"{_value(k)} = {toml(v)}" for k, v in table.items()) + "\n"
    how = draw(MUTATION)
    if how != "as is":
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(INSERTED) + text[at:] if how == "insert" else text[:at]
    return text


PATH = Path("fuzz.toml")  # never opened: `parse` is `load` after reading the file


@given(text=document(), overrides=st.lists(override(), max_size=3),
       seed=mostly(st.none() | st.integers(0, 5), st.integers(-5, 0) | ODD_INTS))
def test_a_document_loads_or_is_one_config_error(text, overrides, seed):
    try:
        s = scenario.parse(text.encode(), PATH, overrides, seed=seed)
    except ConfigError as err:
        assert str(err).isprintable(), str(err)  # one line, whatever the input held
        return
    # what loads, `show` prints back as TOML that loads the same
    assert scenario.parse(scenario.dump(s).encode(), PATH) == s
