"""The compiled sensing's setup: numpy's Euler-angle loops checked once a process, and what
:meth:`quadmfc.flight.loop.Loop._sense` hands :func:`quadmfc.flight.kernels.log_tick`.

Apart from :mod:`quadmfc.flight.kernels` because the check compares the kernel with
:func:`quadmfc.flight.attitude.euler_from_quat`, and attitude imports the kernels."""

import warnings
from collections.abc import Mapping

import numpy as np

from quadmfc.flight import kernels, ufuncs
from quadmfc.flight.attitude import euler_from_quat

_checked: list = []  # euler_loops' answer, once a process


def euler_loops() -> tuple[int, int, int, int] | None:
    """numpy's arctan2 and arcsin loops as :func:`quadmfc.flight.kernels.log_tick` takes them,
    checked once a process: the compiled Euler angles of probe quaternions (random ones, the
    gimbal edge |sin pitch| -> 1 and beyond, signed zeros, inf and NaN) are
    :func:`quadmfc.flight.attitude.euler_from_quat`'s bit for bit (any NaN as NaN). None when
    numpy's loops cannot be found or do not give that (the loop then takes the Euler angles
    from numpy: the same numbers, slower), said once."""
    if not _checked:
        loops = None
        if ufuncs.ATAN2 is not None and ufuncs.ASIN is not None:
            loops = (*ufuncs.ATAN2, *ufuncs.ASIN)
            probe = probe_quaternions(np.random.default_rng(16), 97)
            with np.errstate(all="ignore"):  # the probe's inf and NaN
                got, want = kernels.euler_from_quat(probe, loops), euler_from_quat(probe)
            if not same_bits(got, want):
                loops = None
        if loops is None:
            warnings.warn("quadmfc: numpy's arctan2/arcsin loops cannot be called from compiled "
                          "code here: the Euler angles are computed with numpy (the same "
                          "numbers, slower)", RuntimeWarning, stacklevel=2)
        _checked.append(loops)
    return _checked[0]


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """``a`` and ``b`` are the same floats bit for bit (signed zeros too), any NaN as NaN."""
    return a.shape == b.shape and (np.where(np.isnan(a), np.nan, a).tobytes()
                                   == np.where(np.isnan(b), np.nan, b).tobytes())


def probe_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n + 12, 4) quaternions w x y z: ``n`` random unit ones, then the edges of the Euler
    angles: pitch +-90 deg exactly and within an ulp (|2 (w y - z x)| at and just past 1, which
    the clip holds), signed zeros, an unnormalised one, inf and NaN."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    h = np.sqrt(0.5)
    edges = [[h, 0.0, h, 0.0], [h, 0.0, -h, 0.0], [0.5, 0.5, 0.5, -0.5],
             [0.5, -0.5, 0.5, 0.5], [h, 1e-17, np.nextafter(h, 1.0), 0.0],
             [np.nextafter(h, 1.0), 0.0, np.nextafter(h, 1.0), 0.0], [1.0, -0.0, 0.0, -0.0],
             [-0.0, 0.0, -0.0, 1.0], [0.0, -1.0, 0.0, 0.0], [2.0, 1.0, -3.0, 0.5],
             [np.inf, 0.0, 1.0, 0.0], [np.nan, 0.0, 0.0, 1.0]]
    return np.concatenate([q, np.array(edges)])


def log_copies(d: Mapping[str, np.ndarray]) -> tuple | None:
    """What :meth:`quadmfc.flight.loop.Loop._sense` hands
    :func:`quadmfc.flight.kernels.log_tick` on the numba engines: the kernel, the truth's and the
    measurement's log arrays (``d``: the log's signals), numpy's arctan2 and arcsin loops; None
    where those loops cannot be called (the loop's numpy statements then)."""
    loops = euler_loops()
    if loops is None:
        return None
    truth = tuple(d[name] for name in ("pos", "vel", "quat", "omega", "acc", "rotor_thrust",
                                       "specific_force", "euler"))
    measured = tuple(d[f"meas_{name}"] for name in ("pos", "vel", "quat", "euler", "omega",
                                                    "specific_force"))
    return kernels.log_tick, truth, measured, loops
