"""Figures of a sweep: each summarised metric against each swept key, per controller.

A panel per (metric, swept numeric key): the median over the flights at each value of the key
(grid values; random draws in ten bins of equal count), a band from the 5th to the 95th
percentile, and a cross at the top of the panel for every value where flights failed (their
count beside it). A line is one controller at one value of each other grid key (a line style
each, named in the legend): grid points are never pooled, only their replicates (seeds, random
draws), as in the summary. The median and band are over the flights that flew the whole
scenario (ok or flagged). A sweep over seeds alone gets the empirical distribution (ECDF) of
each metric per controller instead. Colours are the controllers' own, as in recordings; a tuned
variant (``pd_tuned``) is dashed in its controller's colour (where the lines of other grid
values do not take the line styles). A sweep with ``--set`` overrides marks every legend entry
with a dagger, explained in the legend's title. Only matplotlib's Agg canvas is used.
"""

import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from quadmfc.outputs import style
from quadmfc.outputs.metrics import UNITS
from quadmfc.outputs.plots import line_styles, save

BINS = 10
STYLES = ("-", "--", ":", "-.")  # one per value of the other grid keys


def _numeric_keys(d, rows) -> list[str]:
    keys = []
    for ax in d.axes:
        values = [r[ax.key] for r in rows]
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            keys.append(ax.key)
    return keys


def _bins(x: np.ndarray) -> list[np.ndarray]:
    """Index sets of the flights at each value (few values) or in each of BINS equal-count
    bins."""
    values = np.unique(x)
    if len(values) <= BINS:
        return [np.flatnonzero(x == v) for v in values]
    order = np.argsort(x, kind="stable")
    return [b for b in np.array_split(order, BINS) if len(b)]


def build(table: Any, d) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = table.to_pylist()
    keys = _numeric_keys(d, rows)
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    styles = line_styles(controllers)
    ncols = max(1, len(keys))
    fig = Figure(figsize=(4.8 * ncols + 1, 3.4 * len(d.metrics) + 1.2), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(len(d.metrics), ncols)
    for i, m in enumerate(d.metrics):
        col = m.replace(".", "_")
        unit = UNITS[m.partition(".")[0]]
        label = f"{m} [{unit}]" if unit else m
        for j in range(ncols):
            ax = fig.add_subplot(grid[i, j], label=f"{m}|{keys[j] if keys else 'ecdf'}")
            for c, st in zip(controllers, styles, strict=True):
                mine = [r for r in rows if r["controller"] == c]
                if not keys:
                    _ecdf(ax, mine, col, c, st)
                    continue
                others = [ax_.key for ax_ in d.axes if ax_.kind == "grid" and ax_.key != keys[j]]
                lines: dict[str, list] = {}
                for r in mine:
                    lines.setdefault(", ".join(f"{k}={r[k]}" for k in others), []).append(r)
                for n_line, (where, line) in enumerate(lines.items()):
                    _against(ax, line, keys[j], col, f"{c} ({where})" if where else c,
                             {**st, "linestyle": STYLES[n_line % len(STYLES)]} if others
                             else st)
                if others:  # the lines differ per panel: each names its own
                    ax.legend(fontsize=7, frameon=False)
            if keys:
                ax.set_xlabel(keys[j])
                ax.set_ylabel(label)
            else:
                ax.set_xlabel(label)
                ax.set_ylabel("fraction of flights")
            ax.grid(True, alpha=0.3)
    if len([ax for ax in d.axes if ax.kind == "grid"]) < 2:
        handles, labels = fig.axes[0].get_legend_handles_labels()
        changed = None
        if d.sets:  # the entries say it too: a legend cropped from the figure keeps provenance
            labels = [f"{x} {style.CHANGED}" for x in labels]
            changed = textwrap.fill(f"{style.CHANGED} flown with " + ", ".join(d.sets),
                                    width=int(13 * (4.8 * ncols + 1)))
        fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 6),
                   frameon=False, title=changed, title_fontsize=8)
    n = len(rows)
    what = f"Sweep of {d.scenario!r}: {n} flights"
    if d.sets:
        what += " with " + ", ".join(d.sets)
    what = textwrap.fill(what, width=int(11 * (4.8 * ncols + 1)))  # characters per line
    fig.suptitle(what + ("\nmedian and 5-95 % band; x: failed flights" if keys else ""),
                 fontsize=10)
    return fig


def _completed(rows: list) -> np.ndarray:
    from quadmfc.flight.flightlog import Status

    return np.array([Status(r["status"], 0.0, "").completed for r in rows])


def _against(ax: Any, rows: list, key: str, col: str, name: str, st: dict) -> None:
    """One line of medians with its band: ``st`` its colour and line style."""
    color = st["color"]
    x = np.array([r[key] for r in rows], dtype=float)
    y = np.array([np.nan if r.get(col) is None else r[col] for r in rows], dtype=float)
    ok = _completed(rows)
    centers, med, lo, hi, failed = [], [], [], [], []
    for b in _bins(x):
        centers.append(float(np.median(x[b])))
        good = y[b][ok[b] & np.isfinite(y[b])]
        med.append(np.median(good) if good.size else np.nan)
        lo.append(np.quantile(good, 0.05) if good.size else np.nan)
        hi.append(np.quantile(good, 0.95) if good.size else np.nan)
        failed.append(int((~ok[b]).sum()))
    ax.plot(centers, med, marker="o", markersize=3, linewidth=1.4, label=name, **st)
    ax.fill_between(centers, lo, hi, color=color, alpha=0.2, linewidth=0)
    top = ax.get_xaxis_transform()
    for cx, nf in zip(centers, failed, strict=True):
        if nf:
            ax.plot([cx], [0.97], transform=top, marker="x", color=color, markersize=8,
                    markeredgewidth=2, linestyle="none")
            ax.annotate(str(nf), (cx, 0.97), xycoords=top, xytext=(4, -3),
                        textcoords="offset points", fontsize=7, color=color)


def _ecdf(ax: Any, rows: list, col: str, name: str, st: dict) -> None:
    ok = _completed(rows)
    y = np.sort([r[col] for r, good in zip(rows, ok, strict=True)
                 if good and r.get(col) is not None])
    failed = int((~ok).sum())
    if y.size:
        ax.step(y, np.arange(1, y.size + 1) / len(rows), where="post", **st,
                label=f"{name} ({failed} failed)" if failed else name)


def figure(table: Any, d, path: Path) -> Path:
    """Draw the sweep's figure and save it (PNG or SVG), atomically."""
    return save(build(table, d), path, dpi=110)
