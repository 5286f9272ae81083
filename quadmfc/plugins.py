"""Kinds: how a plug-in class is found, one way for controllers, force models and sensor effects.

A kind is a built-in name, a name registered by an installed package in the group's entry-point
group (``quadmfc.controllers``, ``quadmfc.forces``, ``quadmfc.sensors``), an import path
``package.module:Class``, or a file ``path/to/file.py:Class``. A :class:`Group` holds what
differs between the three (what it is called, its entry points, its built-ins, the attributes
its class must have); :meth:`Group.resolve` is the one resolver. A file is relative to the
working directory, or to ``base`` when one is given (a scenario file's folder).

Nothing here imports a kind until it is resolved: listing entry points loads none of them.
"""

import dataclasses
import functools
import hashlib
import importlib
import importlib.util
import keyword
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from quadmfc.schema import ConfigError, Variants

# What a plug-in's own code may raise and still be contained: every exception and SystemExit
# (a plug-in that calls sys.exit); KeyboardInterrupt keeps its meaning.
CONTAINED = (Exception, SystemExit)


class UnknownKind(LookupError):
    """A kind that names no class of its group; ``str()`` says what was expected."""


@functools.lru_cache(maxsize=8)
def entry_points(group: str) -> dict[str, Any]:
    """The installed entry points of ``group`` by name (not loaded)."""
    from importlib.metadata import entry_points as found

    return {ep.name: ep for ep in found(group=group)}


_LOADED: dict[Path, str] = {}  # file -> sha256 of the bytes imported from it


def _load_file(path: Path) -> Any:
    """Import a Python file outside any package, once per path."""
    path = path.resolve()
    name = "quadmfc_user_" + hashlib.sha1(str(path).encode()).hexdigest()[:12]
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise UnknownKind(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        code = path.read_bytes()
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    # what was executed, for fingerprint(): the file may change while the module stays
    _LOADED[path] = hashlib.sha256(code).hexdigest()
    return module


def is_file_kind(where: str) -> bool:
    """True if the module part of a kind (before ``:``) names a file, not a module path."""
    return where.endswith(".py") or "/" in where or "\\" in where


def _file(where: str, base: Path | None) -> Path:
    path = Path(where)
    return path if base is None or path.is_absolute() else base / path


class Unvalidated:
    """The params of a table of a kind that is not built in (``[controller.NAME]``,
    ``[[forces]]``, ``[[sensors.effects]]``), as written: a frozen dataclass whose fields are
    the table's keys (lists as tuples). ``source`` and ``where`` say where it was read, for
    :func:`quadmfc.scenario.flown`'s errors."""

    source: str = ""
    where: str = ""

    def _items(self) -> tuple:
        return tuple((f.name, getattr(self, f.name)) for f in dataclasses.fields(self))

    # equal when the tables are, whatever the file they were read from
    def __eq__(self, other: object) -> bool:
        return isinstance(other, Unvalidated) and self._items() == other._items()

    def __hash__(self) -> int:
        return hash(repr(self._items()))


def _frozen_value(v: Any) -> Any:
    if isinstance(v, list):
        return tuple(_frozen_value(x) for x in v)
    if isinstance(v, dict):
        return MappingProxyType({k: _frozen_value(x) for k, x in v.items()})
    return v


def unvalidated(kind: str, table: Mapping[str, Any], source: str, where: str) -> Unvalidated:
    """The table of a ``kind`` that is not built in, kept as written (see :class:`Unvalidated`);
    ConfigError for a key that cannot be a parameter's name."""
    for key in table:
        if not key.isidentifier() or keyword.iskeyword(key) or key.startswith("__"):
            raise ConfigError(source, f"{where}.{key}" if key else where,
                              "expected a parameter name (letters, digits and _)")
    cls = dataclasses.make_dataclass(
        "Unvalidated", [(k, Any, dataclasses.field(default=_frozen_value(v)))
                        for k, v in table.items()], bases=(Unvalidated,), frozen=True, eq=False)
    cls.source, cls.where = source, where
    return cls()



@dataclass(frozen=True)
class Group:
    """One kind of plug-in: ``what`` it is called in errors ("controller"), ``noun`` what its
    class is ("position controller"), its entry-point group, ``builtin()`` (built-in kind ->
    import path), the attributes its class must have (``required``), where its protocol is
    documented (``doc``, a module name), and ``check(cls)``: None, or what else is wrong with
    a class (its declarations)."""

    what: str
    noun: str
    entry_point_group: str
    builtin: Callable[[], Mapping[str, str]]
    required: tuple[str, ...]
    doc: str
    check: Callable[[type], str | None] | None = None

    def available(self) -> dict[str, str]:
        """Kinds known by name (built-ins, then entry points) -> their import path."""
        out = dict(self.builtin())
        for name, ep in entry_points(self.entry_point_group).items():
            out.setdefault(name, ep.value)
        return out

    def expected(self, kind: str) -> str:
        return (f"got {kind!r}, expected a {self.what} kind: one of "
                + ", ".join(self.available()) + ", an import path package.module:Class, or a "
                "file path/to/file.py:Class")

    def _import(self, path: str, base: Path | None) -> type:
        where, sep, attr = path.rpartition(":")
        if not sep or not where or not attr:
            raise UnknownKind(self.expected(path))
        try:
            if is_file_kind(where):
                file = _file(where, base)
                if not file.is_file():
                    raise UnknownKind(f"got {path!r}: no such file {file}")
                module = _load_file(file)
            else:
                module = importlib.import_module(where)
        except UnknownKind:
            raise
        except CONTAINED as err:  # a user's module may fail in any way, sys.exit() too
            raise UnknownKind(f"got {path!r}: importing {where} failed: "
                              f"{type(err).__name__}: {err}") from None
        cls = getattr(module, attr, None)
        if cls is None:
            raise UnknownKind(f"got {path!r}: {where} has no {attr}")
        return cls

    def resolve(self, kind: str, base: Path | None = None) -> type:
        """The class of ``kind`` (a file relative to ``base`` if given);
        :class:`UnknownKind` if there is none, or if it lacks a required attribute."""
        builtin = self.builtin()
        if kind in builtin:
            cls = self._import(builtin[kind], None)
        elif ":" in kind:
            cls = self._import(kind, base)
        else:
            ep = entry_points(self.entry_point_group).get(kind)
            if ep is None:
                raise UnknownKind(self.expected(kind))
            try:
                cls = ep.load()
            except CONTAINED as err:  # an installed package may fail in any way
                raise UnknownKind(f"got {kind!r}: its entry point {ep.value} failed to load: "
                                  f"{type(err).__name__}: {err}") from None
        for attr in self.required:
            if not hasattr(cls, attr):
                raise UnknownKind(f"got {kind!r}: {getattr(cls, '__name__', cls)} is not a "
                                  f"{self.noun} (it has no {attr}; see {self.doc})")
        problem = None if self.check is None else self.check(cls)
        if problem is not None:
            raise UnknownKind(f"got {kind!r}: {getattr(cls, '__name__', cls)} {problem} (see "
                              f"{self.doc})")
        return cls

    def fingerprint(self, kind: str, base: Path | None = None) -> str | None:
        """What identifies the code of a kind that is not built in, for a cache of its contract
        check: the sha256 of its file (a file kind, or a module path's module file), or its
        distribution's name and version (an entry point); None if unknown. Call after
        :meth:`resolve` (the module is imported then)."""
        where, sep, _ = kind.rpartition(":")
        if not sep:
            ep = entry_points(self.entry_point_group).get(kind)
            dist = getattr(ep, "dist", None)
            return None if dist is None else f"{dist.name} {dist.version} {ep.value}"
        if is_file_kind(where):
            file = _file(where, base).resolve()
            if file in _LOADED:
                return _LOADED[file]
        else:
            origin = getattr(sys.modules.get(where), "__file__", None)
            if origin is None:
                return None
            file = Path(origin)
        try:
            return hashlib.sha256(file.read_bytes()).hexdigest()
        except OSError:
            return None

    def deferred(self, kind: str) -> bool:
        """True for a kind whose table is kept as written when a scenario is loaded (a file,
        an import path, an entry point): validating it would import, so execute, its code. A
        name no entry point has is a typo, said at once (finding it imports nothing)."""
        return kind not in self.builtin() and (":" in kind or kind in self.available())

    def variants(self, doc: str) -> Variants:
        """How an array of tables of this group (``[[forces]]``) is read: each entry's ``kind``
        a built-in (validated against its ``Params`` at once) or a kind kept as written
        (:class:`Unvalidated`, validated when it flies)."""
        def keep(kind: str, table: Mapping[str, Any], source: str, where: str) -> Any:
            return unvalidated(kind, table, source, where) if self.deferred(kind) else None

        return Variants(lambda kind: self.resolve(kind).Params, lambda: MappingProxyType({}),
                        doc, keep)
