"""Generated blocks of README.md, between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->``."""

from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _split(name: str) -> tuple[str, str, str]:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    body = README.read_text(encoding="utf-8")
    head, found, rest = body.partition(start)
    if not found or end not in rest:
        raise ValueError(f"README.md has no {start} ... {end} block")
    old, _, tail = rest.partition(end)
    return head + start, old, end + tail


def block(name: str) -> str:
    """The block's current text, stripped."""
    return _split(name)[1].strip()


def replace(name: str, text: str) -> None:
    head, _, tail = _split(name)
    README.write_text(f"{head}\n{text.strip()}\n{tail}", encoding="utf-8")
