"""Per-flight values of a batch, stacked and unstacked: what a batch's stages are built with.

A batch's parameters are one dataclass whose numeric fields that differ between flights are
(n,) or (n, 3) float arrays (:func:`stack_params`), the others the flights' common value, as
controllers, force models and sensor effects receive them; :func:`unstack` gives each flight's
own back. This module imports nothing of quadmfc, so that the world's models can use it while
the scenario imports them.
"""

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["per_flight", "stack_params", "unstack"]


def per_flight(flights: Sequence[Any], get: Callable[[Any], Any]) -> Any:
    """``get(flight)`` for every flight: the one value if all agree, else a (n, ...) array."""
    values = [get(f) for f in flights]
    if all(v == values[0] for v in values[1:]):
        return values[0]
    return np.array(values, dtype=float)


def stack_params(params: Sequence[Any]) -> Any:
    """One params dataclass for a batch: each field the common value, or the (n, ...) array of
    the per-flight numeric values."""
    first = params[0]
    return dataclasses.replace(first, **{
        f.name: per_flight(params, lambda p, name=f.name: getattr(p, name))
        for f in dataclasses.fields(first)
    })


def unstack(params: Any, n: int) -> list[Any]:
    """Each of the ``n`` flights' own params from a batch's stacked ``params``
    (:func:`stack_params`): an (n, ...) array field's row for its flight (a number, or a tuple
    for a vector), every other field as it is."""
    rows = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    stacked = {k: v for k, v in rows.items() if isinstance(v, np.ndarray) and v.shape[:1] == (n,)}
    if not stacked:
        return [params] * n

    def row(v: np.ndarray, i: int) -> Any:
        return float(v[i]) if v.ndim == 1 else tuple(float(x) for x in v[i])

    return [dataclasses.replace(params, **{k: row(v, i) for k, v in stacked.items()})
            for i in range(n)]
