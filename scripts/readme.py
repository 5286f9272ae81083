"""Generated blocks of README.md (or of any Markdown file, ``path``), between
``<!-- NAME:start -->`` and ``<!-- NAME:end -->``."""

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
