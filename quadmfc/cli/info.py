"""``quadmfc show``, ``quadmfc scenarios`` and ``quadmfc controllers``: what there is to fly,
and a scenario fully resolved."""

from typing import Annotated

import typer

from quadmfc.cli.app import app
from quadmfc.cli.inputs import load_scenario
from quadmfc.cli.io import BadInput, echo, fail
from quadmfc.cli.options import SeedOpt, SetOpt


@app.command()
def scenarios() -> None:
    """List the bundled scenarios."""
    from quadmfc import scenario as scenario_mod
    from quadmfc.schema import printable

    files = scenario_mod.bundled()
    width = max(len(n) for n in files)
    for name in files:
        s = scenario_mod.load(name)
        echo(f"{name.ljust(width)}  {printable(s.description)}")


@app.command("controllers")
def controllers_cmd() -> None:
    """List the controller kinds known by name: built-in and installed (entry points, listed
    with their import path but not imported: that would execute them)."""
    from quadmfc import controllers as ctrl

    kinds = ctrl.available()
    width = max(len(k) for k in kinds)
    for kind, path in kinds.items():
        if kind in ctrl.BUILTIN:
            also = (f" (built-in instance: {ctrl.INSTANCE[kind]})" if kind in ctrl.INSTANCE
                    else "")
            echo(f"{kind.ljust(width)}  {ctrl.summary(ctrl.resolve(kind))}{also}")
        else:
            echo(f"{kind.ljust(width)}  not loaded: an installed plug-in  [{path}]")


@app.command()
def show(
    scenario: Annotated[str, typer.Argument(help="A bundled scenario's name or a TOML path.")],
    sets: SetOpt = None, seed: SeedOpt = None,
) -> None:
    """Print the fully resolved scenario, every default filled in, as TOML `run` accepts. A
    controller table, [[forces]] or [[sensors.effects]] entry of a kind that is not
    built in is printed as given, not validated (that would execute its code): a comment says
    so."""
    from quadmfc import scenario as scenario_mod
    from quadmfc.schema import printable

    try:
        s = load_scenario(scenario, sets, seed)
    except BadInput as err:
        fail(str(err))
    notes = [f"# [controller.{name}] (kind = {printable(repr(entry.kind))}) is as given, not "
             "validated: that would execute its code; it is when it flies"
             for name, entry in s.controller.items() if not scenario_mod.is_validated(entry)]
    notes += [f"# {key}[{i}] (kind = {printable(repr(entry.kind))}) is as given, not "
              "validated: that would execute its code; it is when it flies"
              for key, entries in (("forces", s.forces), ("sensors.effects", s.sensors.effects))
              for i, entry in enumerate(entries) if not scenario_mod.is_validated(entry)]
    echo("\n".join(notes) + "\n" if notes else "", nl=False)
    echo(scenario_mod.dump(s), nl=False)
