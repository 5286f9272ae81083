"""Generated blocks of README.md (or of any Markdown file, ``path``), between
``<!-- NAME:start -->`` and ``<!-- NAME:end -->``."""

import argparse
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _split(name: str, path: Path = README) -> tuple[str, str, str]:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    body = path.read_text(encoding="utf-8")
    head, found, rest = body.partition(start)
    if not found or end not in rest:
        raise ValueError(f"{path.name} has no {start} ... {end} block")
    old, _, tail = rest.partition(end)
    return head + start, old, end + tail


def block(name: str, path: Path = README) -> str:
    """The block's current text, stripped."""
    return _split(name, path)[1].strip()


def replace(name: str, text: str, path: Path = README) -> None:
    head, _, tail = _split(name, path)
    path.write_text(f"{head}\n{text.strip()}\n{tail}", encoding="utf-8")


# a generated block: (what to call it in a message, the file, the block's name, its text)
Item = tuple[str, Path, str, str]


def current(path: Path, name: str) -> str | None:
    """The block's text in ``path``, None if the file or its markers are missing."""
    try:
        return block(name, path)
    except (OSError, ValueError):
        return None


def stale(items: Iterable[Item]) -> list[str]:
    """``label: name`` for every block that differs from its text (or is missing)."""
    return [f"{label}: {name}" for label, path, name, text in items
            if current(path, name) != text.strip()]


def main(description: str, items: Callable[[], Iterable[Item]], script: str) -> int:
    """A script's ``--write`` (each block replaced; a file without its markers is one line on
    stderr, exit 2), ``--check`` (each stale block said, exit 1) or, with neither, the texts
    printed."""
    p = argparse.ArgumentParser(description=description)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true")
    g.add_argument("--check", action="store_true")
    a = p.parse_args()
    if a.check:
        old = stale(items())
        for item in old:
            print(f"{item} is stale; run python {script} --write")
        return 1 if old else 0
    shown: set[str] = set()  # a text kept in two files is printed once
    for label, path, name, text in items():
        if not a.write:
            if text not in shown:
                print(text)
            shown.add(text)
        elif current(path, name) is None:
            print(f"{label} has no <!-- {name}:start --> ... <!-- {name}:end --> block",
                  file=sys.stderr)
            return 2
        else:
            replace(name, text, path)
    return 0
