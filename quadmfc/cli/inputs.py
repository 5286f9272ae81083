"""What the commands read: the scenario, the controllers asked for, the files that are inputs
(so that no output may replace one), the ``--metric`` names. Each failure is
:class:`quadmfc.cli.io.BadInput`, one line."""

import contextlib
from pathlib import Path

from quadmfc.cli.io import BadInput


def load_scenario(name: str, sets: list[str] | None, seed: int | None,
                  fragments: list[Path] | None = None):
    """The scenario ``name`` (bundled or a path) with the ``--with`` fragments, then ``--set``
    overrides, and ``--seed``; :class:`BadInput` on bad input."""
    from quadmfc import scenario
    from quadmfc.schema import ConfigError

    try:
        return scenario.load(name, sets or [], seed=seed, fragments=fragments or ())
    except ConfigError as err:
        raise BadInput(str(err)) from None


def command_inputs(names: list[str], fragments: list[Path] | None,
                   scenarios: list) -> dict[Path, str]:
    """Every file the command reads, by resolved path: the scenario files, the ``--with``
    fragments, and the files of controller kinds given as ``path/file.py:Class``."""
    from quadmfc import scenario as scenario_mod
    from quadmfc.schema import ConfigError

    out = {}
    for name in names:
        with contextlib.suppress(ConfigError):
            out[scenario_mod.resolve_path(name).resolve()] = f"the scenario {name}"
    for f in fragments or ():
        out[Path(f).resolve()] = f"the fragment --with {f}"
    for s in scenarios:
        for entry in s.controller.values():
            where = entry.kind.rpartition(":")[0]
            if where.endswith(".py") or "/" in where or "\\" in where:
                out[Path(where).resolve()] = f"the file of controller kind {entry.kind}"
    return out


def check_controllers(scenario, names: list[str]) -> None:
    """Each name is a ``[controller.NAME]`` of the scenario, and none is given twice."""
    seen = set()
    for name in names:
        if name not in scenario.controller:
            raise BadInput(f"--ctrl: unknown controller {name!r}; the scenario has "
                           + ", ".join(sorted(scenario.controller))
                           + " (add others as [controller.NAME] with kind = \"...\")")
        if name in seen:
            raise BadInput(f"--ctrl: {name!r} is given twice; to compare two tunings of one "
                           "kind, name them: [controller.NAME] with kind = \"...\"")
        seen.add(name)


def checked_flown(scenario, names: list[str], source: str):
    """The scenario with the tables of the controllers to fly validated (and only theirs: the
    others' files are not executed), then the quick contract of each that is not built in,
    before any flies: a bad table, or a batch or population failure, is bad input; the other
    contract failures warn."""
    from quadmfc import controllers
    from quadmfc import scenario as scenario_mod
    from quadmfc.schema import ConfigError

    try:
        for name in names:
            scenario = scenario_mod.flown(scenario, name, source)
    except ConfigError as err:
        raise BadInput(str(err)) from None
    kinds = [scenario.controller[name].kind for name in names]
    if all(kind in controllers.BUILTIN for kind in kinds):
        return scenario
    from quadmfc.testing import ensure_contract

    for name, kind in zip(names, kinds, strict=True):
        if kind not in controllers.BUILTIN:
            try:
                ensure_contract(kind)
            except ConfigError as err:
                raise BadInput(f"[controller.{name}] {err}") from None
    return scenario


def metric_names(option: list[str] | None) -> list[str] | None:
    """``--metric NAME.AXIS`` values, checked against the metrics' names and axes."""
    from quadmfc.outputs.metrics import AXES, UNITS

    if not option:
        return None
    for text in option:
        name, _, axis = text.rpartition(".")
        if name not in UNITS or axis not in AXES:
            raise BadInput(f"--metric {text}: expected NAME.AXIS, NAME one of "
                           + ", ".join(UNITS) + "; AXIS one of " + ", ".join(AXES))
    return list(option)
