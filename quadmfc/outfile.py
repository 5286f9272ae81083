"""Output files: the format a file's suffix asks for, and writing a file so that it is either
complete or absent (a temporary file beside it, renamed into place once written; Ctrl-C or an
error midway leaves the old file, if any, untouched)."""

import contextlib
import os
import secrets
from collections.abc import Iterator, Mapping
from pathlib import Path


def format_of(path: Path, formats: Mapping[str, str], what: str) -> str:
    """``formats[suffix]`` for ``path``'s suffix (any case), else a ValueError naming them."""
    fmt = formats.get(Path(path).suffix.lower())
    if fmt is None:
        raise ValueError(f"cannot {what} {str(path)!r}: unknown extension "
                         f"{Path(path).suffix!r}; use " + " or ".join(formats))
    return fmt


@contextlib.contextmanager
def replacing(path: Path) -> Iterator[Path]:
    """``with replacing(path) as tmp:`` write ``tmp``; on success it becomes ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
