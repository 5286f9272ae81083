"""The report's figures, made to compare at a glance: small multiples with shared axes and
ranked dots with intervals, never ten overlaid lines.

A controller and its tuned variant (``pd``, ``pd_tuned``) share a hue (:mod:`quadmfc.outputs.style`)
and differ in line style (solid, dashed) or marker (filled, open).

- :func:`ranking`: one panel per scenario, the controllers ranked by their mean 3-D RMSE over
  the seeds flown (m, log scale), each with the range over seeds as a bar; a flight flagged
  oscillating is marked, one that ended early is named at the panel's edge, not placed;
- :func:`errors`: one scenario, one panel per controller family (shared axes), the norm of the
  tracking error |p - p_ref| (m, log scale) against time for the first seed, stated gains
  solid and tuned dashed, the scenario's events as vertical lines;
- :func:`tuning`: every controller's cost history on one figure: per generation the median
  over CMA-ES seeds of each seed's best cost so far, the band from its minimum to its maximum,
  generation 0 the cost at the stated gains.

matplotlib's Agg canvas only (no pyplot), imported by the functions.
"""

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadmfc.outputs import style
from quadmfc.outputs.plots import save

FLOOR_M = 1e-4  # errors are drawn on a log scale: below this is round-off, shown at the floor


def _rgb(c: style.Color) -> tuple[float, float, float]:
    return tuple(x / 255 for x in c)


def _grid(n: int, cols: int) -> tuple[int, int]:
    cols = max(1, min(cols, n))
    return -(-n // cols), cols


def ranking(results: Mapping[str, Mapping[str, Any]], path: Path, note: str) -> Path:
    """``results``: scenario -> controller -> ``{"rmse": [per seed, None if not completed],
    "status": [per seed]}``; saved to ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = list(results)
    rows, cols = _grid(len(names), 3)
    fig = Figure(figsize=(4.2 * cols, 0.28 * max(len(r) for r in results.values()) * rows + 1.2),
                 layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True)
    for ax, name in zip(axes.flat, names, strict=False):
        per = results[name]
        ctrl = list(per)
        colors = dict(zip(ctrl, style.colors(ctrl), strict=True))
        done = {c: [v for v in per[c]["rmse"] if v is not None] for c in ctrl}
        ranked = sorted((c for c in ctrl if done[c]), key=lambda c: np.mean(done[c]))
        failed = [c for c in ctrl if not done[c]]
        for y, c in enumerate(ranked):
            v = np.maximum(done[c], FLOOR_M)
            mean = float(np.mean(v))
            color, open_ = _rgb(colors[c]), style.is_variant(c)
            ax.plot([v.min(), v.max()], [y, y], color=color, linewidth=2.5, alpha=0.5)
            flagged = any(s == "oscillating" for s in per[c]["status"])
            ax.plot(mean, y, "X" if flagged else "o", markersize=7, color=color,
                    markerfacecolor="white" if open_ else color)
        ax.set_yticks(range(len(ranked)),
                      [c + (" (oscillating)" if any(s == "oscillating" for s in per[c]["status"])
                            else "") for c in ranked], fontsize=8)
        ax.invert_yaxis()
        ax.set_xscale("log")
        ax.set_title(name, fontsize=10)
        ax.grid(True, axis="x", alpha=0.3)
        if failed:
            ax.text(1.0, 0.0, "ended early: " + ", ".join(
                f"{c} ({per[c]['status'][0]})" for c in failed), transform=ax.transAxes,
                ha="right", va="bottom", fontsize=7, color="firebrick", wrap=True)
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("3-D RMSE, m (dot: mean over seeds; bar: their range)")
    fig.suptitle(f"every controller on every scenario, ranked: filled stated gains, open tuned"
                 f"{'; ' + note if note else ''}", fontsize=10)
    return save(fig, path)


def errors(logs: Sequence[Any], path: Path, events: Sequence[float], note: str) -> Path:
    """The tracking error norm of flight 0 of each log, one panel per controller family, saved
    to ``path``; ``events``: times (s) drawn as vertical lines."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = [log.controller for log in logs]
    families = list(dict.fromkeys(style.family(n) for n in names))
    colors = dict(zip(names, style.colors(names), strict=True))
    rows, cols = _grid(len(families), 5)
    fig = Figure(figsize=(3.0 * cols, 2.3 * rows + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    for ax, fam in zip(axes.flat, families, strict=False):
        for log in logs:
            if style.family(log.controller) != fam:
                continue
            err = np.linalg.norm(log.pos[0] - log.ref_pos, axis=1)
            st = log.status[0]
            ax.plot(log.t, np.maximum(err, FLOOR_M), color=_rgb(colors[log.controller]),
                    linestyle="--" if style.is_variant(log.controller) else "-",
                    linewidth=1.1, label=log.controller + ("" if st.ok else f" ({st.code})"))
        for t in events:
            ax.axvline(t, color="grey", linewidth=0.8, linestyle=":")
        ax.set_yscale("log")
        ax.set_title(fam, fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    for ax in list(axes.flat)[len(families):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t, s")
    for ax in axes[:, 0]:
        ax.set_ylabel("|p - p_ref|, m")
    fig.suptitle(f"{logs[0].scenario.name}: tracking error, seed {logs[0].scenario.seed}; "
                 "solid stated gains, dashed tuned; dotted lines: events"
                 f"{'; ' + note if note else ''}", fontsize=10)
    return save(fig, path)


def tuning(histories: Mapping[str, Mapping[str, Any]], path: Path, what: str) -> Path:
    """``histories``: controller -> ``{"start": cost at the stated gains, "seeds": [[best cost
    per generation] per CMA-ES seed]}``; saved to ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = list(histories)
    colors = dict(zip(names, style.colors(names), strict=True))
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for name in names:
        h = histories[name]
        seeds = [np.minimum.accumulate([h["start"], *s]) for s in h["seeds"] if s]
        if not seeds:
            continue
        length = max(map(len, seeds))
        # a seed that stopped early keeps its last best: pad with it
        best = np.array([np.pad(s, (0, length - len(s)), mode="edge") for s in seeds])
        gens = np.arange(length)
        color = _rgb(colors[name])
        ax.fill_between(gens, best.min(axis=0), best.max(axis=0), color=color, alpha=0.2,
                        linewidth=0)
        ax.plot(gens, np.median(best, axis=0), color=color, linewidth=1.6,
                label=f"{name} ({len(seeds)} seeds)")
        ax.plot(0, h["start"], "o", color=color)
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_yscale("log")
    ax.set_xlabel("generation (0: the stated gains)")
    ax.set_ylabel("cost, best so far")
    ax.set_title(f"tuning on {what}: median over CMA-ES seeds, band from their best to their "
                 "worst", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path)
