"""Frozen dataclasses from TOML tables, and back: the one place that checks a config's types.

A config class is a frozen dataclass whose fields are declared with :func:`param` (default, unit
or meaning, an optional check). :func:`from_table` builds it from a ``tomllib`` table and rejects
unknown keys, wrong types and impossible values with a :class:`ConfigError` that names the source
file, the dotted key and what was expected. :func:`to_toml` writes a config back as TOML that
:func:`from_table` accepts.

Supported field types: ``bool``, ``int``, ``float`` (an int is accepted), ``str``, ``Vec3``,
tuples of those, nested config classes, tuples of config classes (TOML arrays of tables),
``Mapping[str, Variant]`` (a table of tables whose entries each pick their class by a
``kind`` key, see ``param(variants=...)``) and ``tuple[Variant, ...]`` (an array of tables
that each name their ``kind``).
"""

import dataclasses
import re
import sys
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any

Vec3 = tuple[float, float, float]


class ConfigError(ValueError):
    """Bad input, with where it came from: ``str(err)`` is the one line to show the user."""

    def __init__(self, source: str, key: str, message: str):
        self.source, self.key, self.message = source, key, message
        where = f"{source}: {key}" if key else source
        super().__init__(printable(f"{where}: {message}"))


def printable(text: str) -> str:
    """``text`` on one line: each character that would break or colour it escaped (``\\n``)."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


@dataclasses.dataclass(frozen=True)
class Variant:
    """An entry of a ``variants`` table: the ``kind`` it names and its validated ``params``."""

    kind: str
    params: Any


@dataclasses.dataclass(frozen=True)
class Variants:
    """How a ``variants`` table is read: ``resolve(kind)`` gives the params class of a kind (or
    raises LookupError whose text says what was expected); ``defaults()`` the entries present
    when a file names none; ``kind_doc`` documents the ``kind`` key. In an array of such tables
    (a ``tuple[Variant, ...]`` field), ``keep(kind, table, source, key)`` may return the params
    of a kind kept as written (not resolved: not imported), or None to resolve it."""

    resolve: Callable[[str], type]
    defaults: Callable[[], Mapping[str, Variant]]
    kind_doc: str
    keep: Callable[[str, Mapping[str, Any], str, str], Any] | None = None


ENTRY_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*")


def param(
    default: Any,
    doc: str,
    check: Callable[[Any], bool] | None = None,
    expect: str = "",
    choices: tuple[str, ...] = (),
    variants: Variants | None = None,
    per_flight: bool = True,
) -> Any:
    """A config field: ``doc`` gives the unit or meaning; ``check(value)`` must hold, else the
    error says ``expect``; ``choices`` restricts a string; ``variants`` makes a mapping field a
    table of tables whose entries pick their class by their ``kind`` key (default: the entry's
    name). ``per_flight=False`` marks a numeric controller parameter that shapes its stage (a
    window length), so it cannot differ between the flights of one batch."""
    meta = {"doc": doc, "check": check, "expect": expect, "choices": choices,
            "variants": variants, "per_flight": per_flight}
    if isinstance(default, (dict, list, set)):
        raise TypeError("mutable defaults are not allowed; use a tuple or MappingProxyType")
    if dataclasses.is_dataclass(default) or isinstance(default, Mapping):
        return dataclasses.field(default_factory=lambda: default, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def positive(v: float) -> bool:
    return v > 0


def non_negative(v: float) -> bool:
    return v >= 0


def all_positive(v: tuple[float, ...]) -> bool:
    return all(x > 0 for x in v)


def all_non_negative(v: tuple[float, ...]) -> bool:
    return all(x >= 0 for x in v)


def _type_name(tp: Any) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if tp == Vec3:
        return "a list of 3 numbers"
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        inner = args[0]
        if dataclasses.is_dataclass(inner):
            return "an array of tables"
        return f"a list of ({_type_name(inner)})"
    if dataclasses.is_dataclass(tp) or origin in (Mapping, dict):
        return "a table"
    return str(tp)


def _convert(tp: Any, value: Any, source: str, key: str, meta: Mapping[str, Any]) -> Any:
    def bad(expected: str | None = None) -> ConfigError:
        return ConfigError(
            source, key, f"got {_show(value)}, expected {expected or _type_name(tp)}"
        )

    if tp is bool:
        if not isinstance(value, bool):
            raise bad()
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad()
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad()
        if not abs(value) <= sys.float_info.max:  # NaN, inf, or an integer beyond any float
            raise bad("a finite number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise bad()
        choices = meta.get("choices") or ()
        if choices and value not in choices:
            raise bad("one of " + ", ".join(repr(c) for c in choices))
        return value
    if tp == Vec3:
        if not isinstance(value, list) or len(value) != 3:
            raise bad()
        return tuple(_convert(float, v, source, key, {}) for v in value)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        if not isinstance(value, list):
            raise bad()
        inner = args[0]
        if inner is Variant:
            return tuple(_variant(meta["variants"], v, source, f"{key}[{i}]")
                         for i, v in enumerate(value))
        if dataclasses.is_dataclass(inner):
            return tuple(
                from_table(inner, v, source, f"{key}[{i}]") for i, v in enumerate(value)
            )
        return tuple(_convert(inner, v, source, f"{key}[{i}]", meta) for i, v in enumerate(value))
    if dataclasses.is_dataclass(tp):
        return from_table(tp, value, source, key)
    if origin in (Mapping, dict):
        return _variants(meta["variants"], value, source, key, bad)
    raise TypeError(f"unsupported config type {tp!r}")


def _variants(spec: Variants, value: Any, source: str, key: str, bad) -> Mapping[str, Variant]:
    if not isinstance(value, dict):
        raise bad()
    out = dict(spec.defaults())
    for name, table in value.items():
        where = f"{key}.{name}"
        if not ENTRY_NAME.fullmatch(name):
            raise ConfigError(source, where, "expected a name of letters, digits, _ and -, "
                              "not starting with a digit or -")
        if not isinstance(table, dict):
            raise ConfigError(source, where, f"got {_show(table)}, expected a table")
        kind = table.get("kind", name)
        if not isinstance(kind, str):
            raise ConfigError(source, f"{where}.kind", f"got {_show(kind)}, expected a string")
        try:
            cls = spec.resolve(kind)
        except LookupError as err:
            raise ConfigError(source, f"{where}.kind", str(err)) from None
        rest = {k: v for k, v in table.items() if k != "kind"}
        out[name] = Variant(kind, from_table(cls, rest, source, where))
    return types.MappingProxyType(out)


def _variant(spec: Variants, table: Any, source: str, where: str) -> Variant:
    """One entry of an array of tables that each name their ``kind`` (``[[forces]]``)."""
    if not isinstance(table, dict):
        raise ConfigError(source, where, f"got {_show(table)}, expected a table")
    kind = table.get("kind")
    if not isinstance(kind, str):
        raise ConfigError(source, f"{where}.kind", f"got {_show(kind)}, expected a string "
                          "naming the kind" if "kind" in table else "missing: every entry "
                          "names its kind")
    rest = {k: v for k, v in table.items() if k != "kind"}
    kept = None if spec.keep is None else spec.keep(kind, rest, source, where)
    if kept is not None:
        return Variant(kind, kept)
    try:
        cls = spec.resolve(kind)
    except LookupError as err:
        raise ConfigError(source, f"{where}.kind", str(err)) from None
    return Variant(kind, from_table(cls, rest, source, where))


def _show(value: Any) -> str:
    text = repr(value) if not isinstance(value, bool) else str(value).lower()
    return text if len(text) < 60 else text[:57] + "..."


def from_table(cls: type, table: Any, source: str, prefix: str = "") -> Any:
    """Build the frozen config ``cls`` from a TOML table; raise ConfigError on bad input."""
    if not isinstance(table, dict):
        raise ConfigError(source, prefix, f"got {_show(table)}, expected a table")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    for key in table:
        if key not in fields:
            shown = key or '""'  # an empty key, as TOML writes it
            where = f"{prefix}.{shown}" if prefix else shown
            raise ConfigError(
                source, where, "unknown key; allowed: " + ", ".join(fields)
            )
    values = {}
    for name, f in fields.items():
        # a table of variants is filled with its defaults even when absent
        if name not in table and (f.metadata.get("variants") is None
                                  or typing.get_origin(hints[name]) is tuple):
            continue
        key = f"{prefix}.{name}" if prefix else name
        value = _convert(hints[name], table.get(name, {}), source, key, f.metadata)
        check = f.metadata.get("check")
        if check is not None and not check(value):
            raise ConfigError(
                source, key, f"got {_show(table[name])}, expected {f.metadata['expect']}"
            )
        values[name] = value
    return cls(**values)


def to_table(obj: Any) -> dict[str, Any]:
    """The config as plain TOML-ready values (lists for tuples), every default filled in."""

    def plain(v: Any) -> Any:
        if isinstance(v, Variant):
            return {"kind": v.kind, **to_table(v.params)}
        if dataclasses.is_dataclass(v):
            return to_table(v)
        if isinstance(v, Mapping):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, tuple):
            return [plain(x) for x in v]
        return v

    return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}


def to_toml(obj: Any, docs: bool = True) -> str:
    """TOML text of a config: scalars first, then sub-tables, arrays of tables last; each key
    with its doc as a comment, unless ``docs`` is false."""
    lines: list[str] = []
    _write_table(to_table(obj), [], lines, _docs(obj) if docs else {})
    return "\n".join(lines).strip() + "\n"


def _docs(obj: Any, prefix: str = "") -> dict[str, str]:
    """Dotted key -> doc string of every field of the config ``obj``, nested ones included
    (array-of-tables entries as ``key[].field``)."""
    out: dict[str, str] = {}
    for f in dataclasses.fields(obj):
        key = f"{prefix}{f.name}"
        out[key] = f.metadata.get("doc", "")
        value = getattr(obj, f.name)
        variants = f.metadata.get("variants")
        if dataclasses.is_dataclass(value):
            out.update(_docs(value, key + "."))
        elif isinstance(value, tuple) and value and isinstance(value[0], Variant):
            out[f"{key}[].kind"] = variants.kind_doc
            for entry in value:  # the first entry of a kind documents a shared key
                docs = _docs(entry.params, key + "[].")
                out.update({k: d for k, d in docs.items() if k not in out})
        elif isinstance(value, tuple) and value and dataclasses.is_dataclass(value[0]):
            out.update(_docs(value[0], key + "[]."))
        elif isinstance(value, Mapping):
            for k, sub in value.items():
                if variants is not None:
                    out[f"{key}.{k}.kind"] = variants.kind_doc
                    sub = sub.params
                out.update(_docs(sub, f"{key}.{k}."))
    return out


def _write_table(
    table: dict[str, Any], path: list[str], lines: list[str], docs: dict[str, str],
    doc_path: list[str] | None = None,
) -> None:
    # headers name the path (a table in an array of tables belongs to its last entry); docs
    # are keyed by it with ``[]`` after each array (``forces[].kind``)
    doc_path = path if doc_path is None else doc_path

    def dotted(k: str, at: list[str] = path) -> str:
        return ".".join([*at, k])

    subtables = {k: v for k, v in table.items() if isinstance(v, dict)}
    arrays = {
        k: v for k, v in table.items()
        if isinstance(v, list) and v and all(isinstance(x, dict) for x in v)
    }
    for key, value in table.items():
        if key in subtables or key in arrays:
            continue
        doc = docs.get(dotted(key, doc_path), "")
        comment = f"  # {printable(doc)}" if doc else ""  # a plug-in's doc is any text
        lines.append(f"{key} = {_value(value)}{comment}")
    for key, value in subtables.items():
        if not value or not all(isinstance(v, dict) for v in value.values()):
            # a table of tables only needs no header of its own
            lines.append("")
            lines.append(f"[{dotted(key)}]")
        _write_table(value, [*path, key], lines, docs, [*doc_path, key])
    for key, items in arrays.items():
        for item in items:
            lines.append("")
            lines.append(f"[[{dotted(key)}]]")
            _write_table(item, [*path, key], lines, docs, [*doc_path, key + "[]"])


def value_text(v: Any) -> str:
    """A plain value as TOML text (``to_table``'s values)."""
    return _value(v)


# TOML basic-string escapes: quote, backslash, and every character that is not printable
# (controls, C1 controls, line and paragraph separators, bidi overrides, other format
# characters), so that a value prints on one line, as it is, and reads back the same.
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def _escape(c: str) -> str:
    if c in _ESCAPES:
        return _ESCAPES[c]
    if c.isprintable():
        return c
    return f"\\u{ord(c):04x}" if ord(c) < 0x10000 else f"\\U{ord(c):08x}"


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + "".join(map(_escape, v)) + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):  # an inline table
        return "{" + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")
