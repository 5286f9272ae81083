"""A numba ``cfunc`` cached on disk, salted by the sources of the kernels it compiles in.

numba's on-disk cache (``cache=True``) keys a function's machine code on its own source file (its
modification stamp) and bytecode, not on the modules whose jitted functions it calls and compiles
into itself: after an edit of only those (a development tree), a cached cfunc would keep flying
the old kernels. :func:`cached_cfunc` keeps a digest (sha256) of those modules' sources in a file
beside numba's index of the cfunc, and when the digest there is not this tree's (or there is
none: a cache older than the salt) it empties that index, so numba compiles the cfunc again and
saves it; the digest is written after. A cache numba cannot write is left to numba (it then
compiles in each process, as without ``cache=True``).
"""

import contextlib
import hashlib
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numba
from numba.core.caching import FunctionCache


def digest(modules: Sequence[ModuleType]) -> str:
    """The sha256 (hex) of the source files of ``modules``, in order."""
    h = hashlib.sha256()
    for module in modules:
        h.update(Path(module.__file__).read_bytes())
    return h.hexdigest()


def salt_path(pyfunc: Callable) -> Path:
    """Where the digest of the kernels ``pyfunc``'s cached cfunc was compiled with is kept:
    beside its numba index."""
    return (Path(FunctionCache(pyfunc).cache_path)
            / f"{pyfunc.__module__}.{pyfunc.__qualname__}.kernels-sha256")


def cached_cfunc(pyfunc: Callable, sig: Any, kernels: Sequence[ModuleType], **options: Any):
    """``numba.cfunc(sig, cache=True, **options)(pyfunc)``, compiled anew (not loaded) when the
    sources of ``kernels``, the modules whose functions ``pyfunc`` calls, are not those its
    cache entry was compiled with."""
    salt, path = digest(kernels), salt_path(pyfunc)
    try:
        stale = path.read_text() != salt
    except OSError:  # no digest yet: a fresh cache, or one saved before the salt
        stale = True
    if stale:
        # an empty index: numba compiles and saves anew (OSError: no cache folder yet, nothing
        # to flush, or one not writable)
        with contextlib.suppress(OSError):
            FunctionCache(pyfunc).flush()
    compiled = numba.cfunc(sig, cache=True, **options)(pyfunc)
    if stale:  # OSError: numba could not save it either, and compiles it in every process
        with contextlib.suppress(OSError):
            path.write_text(salt)
    return compiled
