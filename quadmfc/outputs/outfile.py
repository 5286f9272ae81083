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


NAME_MAX = 255  # bytes in a file name, where the file system does not say


def name_max(folder: Path) -> int:
    """The longest file name (bytes) ``folder``, or its nearest existing parent, may hold."""
    folder = Path(folder).absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):  # no pathconf (Windows), or no answer
        return NAME_MAX


def temporary_name(path: Path) -> Path:
    """A fresh hidden name beside ``path``, within the folder's name length however long
    ``path``'s own name is (its start is kept, cut at a whole character)."""
    path = Path(path)
    tail = f".{os.getpid()}.{secrets.token_hex(4)}.tmp"
    room = name_max(path.parent) - len(tail.encode()) - 1
    stem = path.name.encode()[:max(room, 1)].decode("utf-8", "ignore")
    return path.parent / f".{stem}{tail}"


@contextlib.contextmanager
def replacing(path: Path) -> Iterator[Path]:
    """``with replacing(path) as tmp:`` write ``tmp``; on success it becomes ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
