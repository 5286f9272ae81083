"""A sweep's summary: per controller and grid point (its replicates are its seeds and random
draws, never other grid points), each metric's mean with a bootstrap 95 % interval, median,
p95 and worst; the worst flights of each controller."""

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from quadmfc.schema import value_text
from quadmfc.studies.sweep.spec import DEFAULT_SAMPLES, Axis, Definition


def replicates(d: Definition) -> str:
    """What a summary entry's flights are replicates of its grid point over."""
    rand = [ax.key for ax in d.axes if ax.kind != "grid"]
    what = [f"{d.seeds} seed" + "s" * (d.seeds > 1)] if d.seeds > 1 or not rand else []
    if rand:
        what.append(f"{d.samples or DEFAULT_SAMPLES} random draws of " + ", ".join(rand))
    return " x ".join(what)


def _law(ax: Axis) -> str:
    return f"random {ax.kind}:" + (",".join(map(value_text, ax.args)) if ax.kind == "choice"
                                   else ":".join(f"{a:g}" for a in ax.args))


def summary(table, metric_names: Sequence[str], resamples: int = 1000, rng_seed: int = 0,
            identical_seeds: bool = False) -> list[dict[str, Any]]:
    """One entry per controller and grid point, in plan order: ``point`` (every swept key: a
    grid key its value, a random key its law), ``replicates`` (what the entry's flights
    replicate: seeds, random draws), ``count``, ``failure_rate`` (flights that did not fly the
    whole scenario), ``flagged_rate`` (flew it in a sustained oscillation: their metrics count)
    and per metric (``name.axis``) :func:`stats` over the flights that flew the whole scenario.
    ``identical_seeds``: the scenario has no random stream, so its seeds fly the same flight
    (said in ``replicates``). The definition is read from the table's metadata."""
    from quadmfc.flight.flightlog import Status

    d = json.loads(table.schema.metadata[b"quadmfc.sweep"])
    axes = [Axis(a["key"], a["kind"], tuple(a["values"]), tuple(a["args"])) for a in d["axes"]]
    defn = Definition(**{**d, "axes": tuple(axes), "sets": tuple(d["sets"]),
                         "controllers": tuple(d["controllers"]), "metrics": tuple(d["metrics"])})
    what = replicates(defn)
    if identical_seeds and defn.seeds > 1:
        what += " (the scenario has no random stream: its seeds fly identical flights)"
    grid = [ax.key for ax in axes if ax.kind == "grid"]
    laws = {ax.key: _law(ax) for ax in axes if ax.kind != "grid"}
    rows = table.to_pylist()
    entries: dict[tuple[str, int], list[dict]] = {}
    for r in rows:
        entries.setdefault((r["controller"], r["point"]), []).append(r)
    out = []
    for (c, _), mine in entries.items():
        status = [Status(r["status"], 0.0, "") for r in mine]
        done = [r for r, st in zip(mine, status, strict=True) if st.completed]
        flagged = sum(st.flagged for st in status)
        entry: dict[str, Any] = {
            "controller": c, "point": {**{k: mine[0][k] for k in grid}, **laws},
            "replicates": what, "count": len(mine),
            "failure_rate": 1 - len(done) / len(mine), "flagged_rate": flagged / len(mine)}
        for m in metric_names:
            col = m.replace(".", "_")
            v = np.array([r[col] for r in done if r.get(col) is not None], dtype=float)
            entry[m] = stats(v, resamples, rng_seed)
        out.append(entry)
    return out


def stats(v: np.ndarray, resamples: int = 1000, rng_seed: int = 0) -> dict[str, Any]:
    """``n`` values, their mean with its 95 % bootstrap interval (``resamples`` resamples; None
    from fewer than 2 values, ``ci_note`` says so), median, p95 and worst (the value of largest
    magnitude) of ``v``; all None for no values."""
    keys = ("mean", "ci_low", "ci_high", "median", "p95", "worst")
    if v.size == 0:
        return {"n": 0, **{k: None for k in keys}, "ci_note": "no values"}
    out: dict[str, Any] = {"n": int(v.size), "mean": float(v.mean()), "ci_low": None,
                           "ci_high": None, "median": float(np.median(v)),
                           "p95": float(np.quantile(v, 0.95)),
                           "worst": float(v[np.argmax(np.abs(v))]), "ci_note": None}
    if v.size < 2:
        out["ci_note"] = "one replicate: no interval"
        return out
    rng = np.random.default_rng(rng_seed)
    means = v[rng.integers(0, v.size, (resamples, v.size))].mean(axis=1)
    lo, hi = np.quantile(means, [0.025, 0.975])
    out["ci_low"], out["ci_high"] = float(lo), float(hi)
    return out


def worst(table, metric: str, k: int) -> dict[str, list[int]]:
    """Per controller, the ``k`` worst flights' indices: those that did not fly the whole
    scenario first, then the flagged, then the largest magnitude of ``metric`` (``name.axis``)."""
    from quadmfc.flight.flightlog import Status

    col = metric.replace(".", "_")
    out: dict[str, list[int]] = {}
    rows = table.to_pylist()
    for c in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == c]
        mine.sort(key=lambda r: (Status(r["status"], 0.0, "").completed, r["status"] == "ok",
                                 -(abs(r[col]) if r.get(col) is not None else math.inf)))
        out[c] = [r["flight"] for r in mine[:k]]
    return out
