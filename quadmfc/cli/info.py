"""``quadmfc show``, ``quadmfc scenarios``, ``quadmfc controllers`` and ``quadmfc vehicles``:
what there is to fly, and a scenario fully resolved."""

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
def vehicles() -> None:
    """List the airframes (the scenario key ``vehicle``) with their key figures, read from
    their models: layout, mass, arm, inertia, largest thrust per rotor, the share of it that
    hovering needs, and the motor lag's time constants up and down."""
    from quadmfc.flight import vehicle as vehicle_mod
    from quadmfc.resources import MODELS

    width = max(len(n) for n in MODELS)
    for name in MODELS:
        v = vehicle_mod.default(name)
        inertia = ", ".join(f"{j:.3g}" for j in v.inertia_kgm2)
        echo(f"{name.ljust(width)}  '{v.layout}', {v.mass_kg * 1000:.4g} g, arm "
             f"{v.arm_m * 1000:.4g} mm, inertia ({inertia}) kg m^2, thrust max "
             f"{v.thrust_max_n:.4g} N per rotor, hover at {v.hover_fraction:.0%} of it, "
             f"motor lag {v.tau_up_s * 1000:.3g} / {v.tau_down_s * 1000:.3g} ms up / down")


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
