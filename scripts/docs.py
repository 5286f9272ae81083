"""The documentation site's generated blocks: the CLI reference from every command's ``--help``,
the bundled scenarios and the resolved ``hover`` scenario from ``quadmfc scenarios`` and
``quadmfc show hover``, the built-in controllers, and the logged signals from the declarations
in ``quadmfc.flight.signals``. Nothing is flown, so this takes about a second.

    python scripts/docs.py            # print them
    python scripts/docs.py --write    # put them into the pages of docs/
    python scripts/docs.py --check    # exit 1 if a page differs from what the code says today

The blocks sit between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->`` (``scripts/readme.py``).
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scripts import readme  # noqa: E402

DOCS = ROOT / "docs"
# Help is wrapped at a fixed width, so the page does not depend on the terminal it was made in.
WIDTH = 100


def cli(*args: str) -> str:
    """What ``quadmfc ARGS`` prints on stdout, run in-process at a fixed width."""
    import typer.main
    from click.testing import CliRunner

    from quadmfc.cli import app

    result = CliRunner().invoke(typer.main.get_command(app), list(args), prog_name="quadmfc",
                                terminal_width=WIDTH, max_content_width=WIDTH)
    if result.exit_code != 0:
        raise RuntimeError(f"quadmfc {' '.join(args)} exited {result.exit_code}: "
                           f"{result.output}")
    return result.stdout


def commands() -> list[str]:
    """The CLI's commands, in the order ``quadmfc --help`` lists them."""
    import click
    import typer.main

    from quadmfc.cli import app

    group = typer.main.get_command(app)
    return list(group.list_commands(click.Context(group)))


def _shell(args: str, output: str) -> str:
    return f"```text\n$ quadmfc {args}\n{output.rstrip()}\n```"


def cli_reference() -> str:
    parts = [_shell("--help", cli("--help"))]
    for name in commands():
        parts += [f"### `quadmfc {name}`", _shell(f"{name} --help", cli(name, "--help"))]
    return "\n\n".join(parts)


def controllers_table() -> str:
    from quadmfc import controllers

    rows = ["| kind | import path | what it is |", "|---|---|---|"]
    for kind, path in controllers.BUILTIN.items():
        rows.append(f"| `{kind}` | `{path}` | {controllers.summary(controllers.resolve(kind))} |")
    return "\n".join(rows)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def signals_table() -> str:
    from quadmfc import controllers, world
    from quadmfc.flight import signals

    rows = ["| signal | components | unit | columns | per | what it is |",
            "|---|---|---|---|---|---|"]
    declared = [(s, "derived" if s.derive else "shared" if s.shared else "flight")
                for s in (*signals.LOGGED, *world.builtin_signals(), *signals.DERIVED)]
    for kind in controllers.BUILTIN:
        declared += [(s, f"flight, `{kind}` only")
                     for s in getattr(controllers.resolve(kind), "DIAGNOSTICS", ())]
    for s, per in declared:
        comps = ", ".join(s.components) or "-"
        cols = (f"`{s.columns[0]}`" if len(s.columns) == 1
                else f"`{s.columns[0]}` ... `{s.columns[-1]}`")
        rows.append(f"| `{s.name}` | {comps} | {_cell(s.unit) or '-'} | {cols} | {per} | "
                    f"{_cell(s.doc)} |")
    return "\n".join(rows)


def scenarios_table() -> str:
    """``quadmfc scenarios`` (a name and a description a line) as a table."""
    rows = ["| scenario | what it flies |", "|---|---|"]
    for line in cli("scenarios").splitlines():
        name, _, description = line.partition(" ")
        rows.append(f"| `{name}` | {_cell(description.strip())} |")
    return "\n".join(rows)


def scenario_reference() -> str:
    return "```toml\n" + cli("show", "hover").rstrip() + "\n```"


# page -> block name -> what makes it
BLOCKS = {
    "cli.md": {"cli": cli_reference},
    "scenarios.md": {"scenarios": scenarios_table,
                     "scenario": scenario_reference},
    "controllers.md": {"controllers": controllers_table},
    "loop.md": {"signals": signals_table},
}


def _items() -> list[readme.Item]:
    return [(f"docs/{page}", DOCS / page, name, make())
            for page, blocks in BLOCKS.items() for name, make in blocks.items()]


def stale() -> list[str]:
    """``page: block`` for every generated block that differs from what the code says (or is
    missing)."""
    return readme.stale(_items())


def main() -> int:
    return readme.main(__doc__.splitlines()[0], _items, "scripts/docs.py")


if __name__ == "__main__":
    sys.exit(main())
