"""Which path flies the per-attitude-tick work: ``numba`` (compiled, :mod:`quadmfc.flight.kernels`),
``numba-callback`` (the same kernels inside MuJoCo's step, :mod:`quadmfc.flight.callback`) or
``numpy`` (the reference twins), chosen per loop.

Order of choice: the loop's ``engine`` option (``fly(..., engine="numpy")``), else the environment
variable ``QUADMFC_ENGINE`` (``numba``, ``numba-callback`` or ``numpy``), else the default
(:func:`is_default`): ``numba-callback`` for a loop whose per-attitude-tick stages it covers, else
``numba``, when numba can be imported. A compiled path asked for (or the default) on a platform
without numba flies ``numpy`` and says so once on stderr (a warning); the path that flew is each
flight log's ``engine`` and is written with the results (the JSON's ``engine``, the Parquet
metadata's ``quadmfc.engine``); a loop whose flights flew two paths says both, joined by ``+``
in sorted order (``numba+numba-callback``: :func:`joined`).

The compiled path flies the same flights (``tests/test_numba_path.py``: the bundled scenarios'
metrics on both paths). It covers the built-in attitude loop, the mixer, the motor lag's up/down
choice and RotorS's rotor drag; a controller's own attitude loop (Lee's, users'), user force models
and sensor effects run in Python on both paths.

``numba-callback``: the whole attitude period inside MuJoCo's step, for a loop whose
per-attitude-tick work is all compiled built-ins; any other loop flies ``numba`` and its log says
``engine = "numba"``. Asked for by name, a loop on it refuses ``Loop.step(thrusts=...)`` (it
flies whole position periods); chosen by default, such a loop flies its thrust ticks on the
``numba`` path (the callback stays idle in them), so a default never refuses a step.
"""

import os
import warnings
from collections.abc import Callable, Iterable
from typing import Any

from quadmfc.schema import ConfigError

ENV = "QUADMFC_ENGINE"
ENGINES = ("numba", "numpy")
# the attitude period inside MuJoCo's step (quadmfc.flight.callback): the default where a loop's
# stages allow it; a loop it cannot fly flies "numba" and its log says so
CALLBACK = "numba-callback"
CHOICES = (*ENGINES, CALLBACK)
DEFAULT = CALLBACK
CALLBACK_USERDATA = 4  # each flight's userdata on that path: key, slot, row, step counter
_said: set[str] = set()  # the fallback is said once per process


def available() -> bool:
    """numba imports (and with it the kernels)."""
    try:
        from quadmfc.flight import kernels  # noqa: F401
    except ImportError:
        return False
    return True


def is_default(engine: str | None) -> bool:
    """No engine asked for: the ``engine`` option None and ``QUADMFC_ENGINE`` unset or empty."""
    return engine is None and not os.environ.get(ENV)


def choose(engine: str | None = None) -> str:
    """The engine a loop tries (``numba``, ``numpy`` or ``numba-callback``) for its ``engine``
    option (None: the environment's, else :data:`DEFAULT`); a bad value raises ConfigError
    naming it."""
    where = "engine"
    if engine is None:
        engine, where = os.environ.get(ENV) or DEFAULT, ENV
    if not isinstance(engine, str) or engine not in CHOICES:
        raise ConfigError("fly", where, f"got {engine!r}, expected one of: "
                          + ", ".join(CHOICES))
    if engine != "numpy" and not available():
        if "numba" not in _said:
            _said.add("numba")
            warnings.warn("quadmfc: numba is not importable, flying the numpy path "
                          f"(set {ENV}=numpy to choose it)", RuntimeWarning, stacklevel=3)
        return "numpy"
    return engine


def joined(paths: Iterable[str]) -> str:
    """The ``engine`` label of flights that flew ``paths`` (each a label itself, maybe joined):
    every path once, sorted, joined by ``+``."""
    return "+".join(sorted({p for label in paths for p in label.split("+")}))


def attitude_tick(att: Any, mixer: Any) -> Callable[..., bool] | None:
    """The compiled attitude tick of a loop whose attitude loop and mixer are the compiled
    built-ins (None otherwise: a controller's own loop runs in Python):
    ``tick(quat (n, 4), rates (n, 3), thrust (n,), saturated (n,) bool, thrusts (n, 4))``
    writes the rotor thrusts the plant's step is given, and returns whether any saturated."""
    from quadmfc.flight.attitude import CompiledAttitudeController
    from quadmfc.flight.mixer import CompiledMixer

    if not (type(att) is CompiledAttitudeController and type(mixer) is CompiledMixer):
        return None
    from quadmfc.flight import kernels

    kernel = kernels.attitude_tick
    args = (*att.kernel_args, *mixer.kernel_args)

    def tick(quat, rates, thrust, saturated, thrusts) -> bool:
        return kernel(quat, rates, thrust, saturated, thrusts, *args)

    return tick
