"""The versions a result was made with: quadmfc, the packages it runs on, Python.

Read from the packages' metadata, so nothing is imported (``quadmfc --version`` stays fast).
The CLI's JSON, the sweep's Parquet metadata and the report all carry :func:`versions`.
"""

import contextlib
import sys

from quadmfc import __version__

FORMAT = 1
"""The version of the result files' layout (the JSON's ``format``, the Parquet and CSV metadata's
``quadmfc.format``): raised when a field changes meaning or goes; CHANGELOG.md says what."""

PACKAGES = ("mujoco", "numpy", "rerun-sdk", "matplotlib", "pyarrow", "typer", "cma", "numba")


def versions() -> dict[str, str]:
    """Package name -> version, quadmfc first and Python last; a missing package is left out."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"quadmfc": __version__}
    for name in PACKAGES:
        with contextlib.suppress(PackageNotFoundError):
            out[name] = version(name)
    out["python"] = sys.version.split()[0]
    return out
