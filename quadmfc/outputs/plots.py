"""Figures like the paper's, controllers overlaid: flight 0 of each log, labelled by controller.

Panels (:func:`panels` gives the keys, in the order of ``Figure.axes``; each axes' label,
``ax.get_label()``, is its key):

* every scenario: ``x``, ``y``, ``z``: position against the reference vs time (paper Figs. 5-7,
  and Fig. 8 for the square);
* a scenario with an external force inside the flown time (hover's impulse): ``impulse``, a
  close-up of the axis the force pushes along, from 1 s before to 5 s after its start (Fig. 5);
* a ``waypoints`` reference (the square) also: ``xy``, the path seen from above against the
  reference path (Fig. 9); ``roll_d``, ``pitch_d``, desired roll and pitch (Fig. 10);
  ``e_est_x``, ``e_est_y``, ``e_est_z``, the estimation error e_est, only if a controller has
  an estimate of F (``f_hat`` not all NaN, the iPD; Fig. 11); ``err_x``, ``err_y``, ``err_z``
  and ``err_norm``, the tracking error per axis and its norm (Fig. 12).

So a step reference gives 3 axes (4 with an impulse), a waypoints reference 10, or 13 with the
e_est panels (one more with an impulse). A flight that ended early is marked in its legend label
(``pd (diverged at t = 3.20 s)``) and with a cross where its samples stop. Flown with overrides
(``note``), every legend entry but the reference's carries a dagger, and the legend's title says
what was flown differently. A tuned variant (``pd_tuned``) is dashed in its controller's colour.
Angles are in rad, as in the log, the export and the recording; each controller line holds the
log's own samples (NaN after an early end).

matplotlib is imported by the functions, never at module import, and only its Agg canvas is
used (no pyplot, no global backend change).
"""

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadmfc.flight.flightlog import FlightLog
from quadmfc.outputs import style
from quadmfc.outputs.outfile import format_of, replacing

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FORMATS = {".png": "png", ".svg": "svg"}
AXES = "xyz"
IMPULSE_BEFORE_S = 1.0
IMPULSE_AFTER_S = 5.0
REFERENCE_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.2}
STARTUP_S = 0.1  # e_est panels are scaled to the samples after this (see _limit_to_after_startup)
# Smallest y range of a panel, in its unit: round-off must not look like a response.
MIN_SPAN = {"x": 0.1, "y": 0.1, "z": 0.1, "impulse": 0.1,  # m
            "err_x": 0.01, "err_y": 0.01, "err_z": 0.01, "err_norm": 0.01,  # m
            "roll_d": 0.01, "pitch_d": 0.01,  # rad
            "e_est_x": 1e-3, "e_est_y": 1e-3, "e_est_z": 1e-3}  # m/s^2


def label(log: FlightLog) -> str:
    """The legend label of flight 0 of ``log``: its controller, and how it ended if not ok."""
    st = log.status[0]
    return log.controller if st.ok else f"{log.controller} ({st.code} at t = {st.t_s:.2f} s)"


def _check(logs: Sequence[FlightLog]) -> None:
    if not logs:
        raise ValueError("no flight logs to plot")
    first = logs[0].scenario
    for log in logs[1:]:
        if log.scenario.name != first.name or log.scenario.reference != first.reference:
            raise ValueError(
                f"cannot overlay flights of different scenarios: {first.name!r} and "
                f"{log.scenario.name!r} (or their references differ)"
            )


def _reference_log(logs: Sequence[FlightLog]) -> FlightLog:
    """The longest log: its reference covers every flight's time."""
    return max(logs, key=lambda g: len(g.t))


def _impulse(logs: Sequence[FlightLog]) -> tuple[float, int] | None:
    """(start time, axis) of the first external force that starts inside the flown time."""
    ref = _reference_log(logs)
    t_end = float(ref.t[-1]) if len(ref.t) else 0.0
    for d in sorted(ref.scenario.disturbance, key=lambda d: d.start_s):
        if d.start_s <= t_end and any(d.force_n):
            return float(d.start_s), int(np.argmax(np.abs(d.force_n)))
    return None


def _has_estimate(log: FlightLog) -> bool:
    return log.has("e_est")


def rows(logs: Sequence[FlightLog]) -> list[list[str]]:
    """The panel keys, row by row, as laid out in the figure."""
    _check(logs)
    impulse = _impulse(logs) is not None
    if logs[0].scenario.reference.kind != "waypoints":
        return [["x", "y"], ["z", "impulse"]] if impulse else [["x"], ["y"], ["z"]]
    out = [["x", "y", "z"], ["xy", "roll_d", "pitch_d"]]
    if any(_has_estimate(g) for g in logs):
        out.append(["e_est_x", "e_est_y", "e_est_z"])
    out.append(["err_x", "err_y", "err_z"])
    out.append(["err_norm", "impulse"] if impulse else ["err_norm"])
    return out


def panels(logs: Sequence[FlightLog]) -> list[str]:
    """The panel keys, in the order of the figure's axes (see the module's doc)."""
    return [key for row in rows(logs) for key in row]


def build(logs: Sequence[FlightLog], note: str = "") -> "Figure":
    """The figure for these logs (same scenario), not yet saved; ``note`` (what was flown
    differently from the scenario's file) joins the title."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    layout = rows(logs)
    ref = _reference_log(logs)
    s = ref.scenario
    wide = max(len(r) for r in layout)
    width = {1: 11.0, 2: 13.0}.get(wide, 15.0)
    fig = Figure(figsize=(width, 1.0 + 2.9 * len(layout)), layout="constrained")
    FigureCanvasAgg(fig)
    ncols = int(np.lcm.reduce([len(r) for r in layout]))
    grid = fig.add_gridspec(len(layout), ncols)
    colors = line_styles([g.controller for g in logs])
    impulse = _impulse(logs)
    for r, row in enumerate(layout):
        span = ncols // len(row)
        for c, key in enumerate(row):
            ax = fig.add_subplot(grid[r, c * span : (c + 1) * span], label=key)
            _draw(ax, key, logs, ref, colors, impulse)
            ax.grid(True, alpha=0.3)

    controllers = " vs ".join(g.controller for g in logs)
    title = f"Scenario {s.name!r}: {controllers}"
    if s.description:
        title += f"\n{s.description}"
    if note:
        title += f"\nflown with {note}"
    fig.suptitle(title, fontsize=12)
    handles, labels = fig.axes[0].get_legend_handles_labels()
    if note:  # the entries say it too: a legend cropped from the figure keeps its provenance
        labels = [f"{x} {style.CHANGED}" if x != "reference" else x for x in labels]
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 6),
               frameon=False, title=f"{style.CHANGED} flown with {note}" if note else None,
               title_fontsize=9)
    return fig


def line_styles(names: Sequence[str]) -> list[dict[str, Any]]:
    """matplotlib keyword arguments (colour, line style) of each controller's line: its
    family's colour (:mod:`quadmfc.outputs.style`), a tuned variant dashed."""
    return [{"color": tuple(c / 255 for c in rgb), "linestyle": ls}
            for rgb, ls in zip(style.colors(names), style.linestyles(names), strict=True)]


_YLABEL = {
    "x": "x [m]", "y": "y [m]", "z": "z [m]",
    "roll_d": r"desired roll $\phi_d$ [rad]", "pitch_d": r"desired pitch $\theta_d$ [rad]",
    "e_est_x": r"$e_{est,x}$ [m/s$^2$]", "e_est_y": r"$e_{est,y}$ [m/s$^2$]",
    "e_est_z": r"$e_{est,z}$ [m/s$^2$]",
    "err_x": r"$e_x = x - x_d$ [m]", "err_y": r"$e_y = y - y_d$ [m]",
    "err_z": r"$e_z = z - z_d$ [m]", "err_norm": r"$\|e\|$ [m]",
}
_TITLE = {
    "x": "x response", "y": "y response", "z": "z response",
    "roll_d": "desired roll", "pitch_d": "desired pitch",
    "e_est_x": "estimation error x", "e_est_y": "estimation error y",
    "e_est_z": "estimation error z",
    "err_x": "tracking error x", "err_y": "tracking error y", "err_z": "tracking error z",
    "err_norm": "tracking error norm",
}


# Time panel -> (signal, component) drawn in it (see quadmfc.flight.signals); err_norm is |error|.
PANEL_SIGNAL = {
    **{a: ("pos", a) for a in AXES},
    "roll_d": ("attitude_cmd", "roll"), "pitch_d": ("attitude_cmd", "pitch"),
    **{f"e_est_{a}": ("e_est", a) for a in AXES},
    **{f"err_{a}": ("error", a) for a in AXES},
}


def series(log: FlightLog, key: str) -> np.ndarray | None:
    """Flight 0's samples drawn in time panel ``key`` (K,), or None if ``log`` has none."""
    if key == "err_norm":
        return np.linalg.norm(log.error[0], axis=1)
    name, component = PANEL_SIGNAL[key]
    if not log.has(name):
        return None
    sig = next(s for s in log.all_signals if s.name == name)
    return getattr(log, name)[0, :, sig.component(component)]


def _reference(log: FlightLog, key: str) -> np.ndarray | None:
    if key in ("x", "y", "z"):
        return log.ref_pos[:, AXES.index(key)]
    return None


def _draw(ax: Any, key: str, logs: Sequence[FlightLog], ref: FlightLog, colors: list,
          impulse: tuple[float, int] | None) -> None:
    if key == "xy":
        _draw_path(ax, logs, ref, colors)
        return
    if key == "impulse":
        assert impulse is not None
        _draw_impulse(ax, logs, ref, colors, impulse)
        return
    r = _reference(ref, key)
    if r is not None:
        ax.plot(ref.t, r, label="reference", **REFERENCE_STYLE)
    elif key.startswith("err_") or key.startswith("e_est_"):
        ax.axhline(0.0, color="black", linewidth=0.6)
    for log, st in zip(logs, colors, strict=True):
        y = series(log, key)
        if y is None:
            continue
        ax.plot(log.t, y, linewidth=1.3, label=label(log), **st)
        _mark_end(ax, log, log.t, y, st["color"])
    if impulse is not None:
        ax.axvline(impulse[0], color="grey", linestyle=":", linewidth=1.0)
    title = _TITLE[key]
    if key.startswith("e_est_") and _limit_to_after_startup(ax, logs, key):
        title += f" (first {STARTUP_S:g} s off scale)"
    _min_span(ax, MIN_SPAN.get(key, 0.0))
    ax.set_xlabel("t [s]")
    ax.set_ylabel(_YLABEL[key])
    ax.set_title(title, fontsize=10)
    if len(ref.t) > 1:  # a one-sample flight keeps matplotlib's own limits
        ax.set_xlim(float(ref.t[0]), float(ref.t[-1]))


def _min_span(ax: Any, span: float) -> None:
    """Widen the y range to at least ``span`` around its centre: a flat line stays flat instead
    of showing round-off at 1e-18 m."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span)


def _limit_to_after_startup(ax: Any, logs: Sequence[FlightLog], key: str) -> bool:
    """Scale an e_est panel to the samples after the first ``STARTUP_S`` (the estimate has no
    history at the first ticks, whose e_est is of the order of g); True if that hid samples."""
    inside, before = [], []
    for log in logs:
        y = series(log, key)
        if y is None:
            continue
        late = log.t >= log.t[0] + STARTUP_S
        inside.append(y[late & np.isfinite(y)])
        before.append(y[~late & np.isfinite(y)])
    kept = np.concatenate(inside) if inside else np.empty(0)
    early = np.concatenate(before) if before else np.empty(0)
    if kept.size == 0:
        return False
    lo, hi = float(kept.min()), float(kept.max())
    if early.size == 0 or (early.min() >= lo and early.max() <= hi):
        return False
    pad = 0.08 * (hi - lo) if hi > lo else 1e-3
    ax.set_ylim(lo - pad, hi + pad)
    return True


def _mark_end(ax: Any, log: FlightLog, x: np.ndarray, y: np.ndarray, color: str) -> None:
    """A cross at the last finite sample of a flight that ended early."""
    if log.status[0].ok:
        return
    finite = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
    if finite.size:
        i = finite[-1]
        ax.plot([x[i]], [y[i]], marker="x", markersize=9, markeredgewidth=2, color=color,
                linestyle="none", label="_end")


def _draw_path(ax: Any, logs: Sequence[FlightLog], ref: FlightLog, colors: list) -> None:
    ax.plot(ref.ref_pos[:, 0], ref.ref_pos[:, 1], label="reference", **REFERENCE_STYLE)
    wp = np.array(ref.scenario.reference.waypoints_m, dtype=float).reshape(-1, 3)
    ax.plot(wp[:, 0], wp[:, 1], linestyle=":", linewidth=0.8, marker="o", markersize=5,
            color="grey", label="_waypoints")
    for log, st in zip(logs, colors, strict=True):
        x, y = log.pos[0, :, 0], log.pos[0, :, 1]
        ax.plot(x, y, linewidth=1.3, label=label(log), **st)
        _mark_end(ax, log, x, y, st["color"])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("path from above (xy)", fontsize=10)
    ax.set_aspect("equal", adjustable="datalim")


def impulse_window(logs: Sequence[FlightLog]) -> tuple[float, float] | None:
    """The time span (s) of the ``impulse`` panel, or None without one."""
    imp = _impulse(logs)
    if imp is None:
        return None
    ref = _reference_log(logs)
    return max(float(ref.t[0]), imp[0] - IMPULSE_BEFORE_S), min(float(ref.t[-1]),
                                                                 imp[0] + IMPULSE_AFTER_S)


def _draw_impulse(ax: Any, logs: Sequence[FlightLog], ref: FlightLog, colors: list,
                  impulse: tuple[float, int]) -> None:
    t0, axis = impulse
    lo, hi = impulse_window(logs) or (t0, t0)
    name = AXES[axis]

    def window(t: np.ndarray) -> np.ndarray:
        return (t >= lo) & (t <= hi)

    w = window(ref.t)
    ax.plot(ref.t[w], ref.ref_pos[w, axis], label="reference", **REFERENCE_STYLE)
    for log, st in zip(logs, colors, strict=True):
        w = window(log.t)
        x, y = log.t[w], log.pos[0, w, axis]
        ax.plot(x, y, linewidth=1.3, label=label(log), **st)
        _mark_end(ax, log, x, y, st["color"])
    force = ref.scenario.disturbance
    d = next(d for d in force if float(d.start_s) == t0)
    impulse_ns = float(np.linalg.norm(d.force_n)) * d.duration_s
    what = (f"impulse {impulse_ns:.4g} N s" if d.duration_s <= 0.05 else
            f"force {float(np.linalg.norm(d.force_n)):.4g} N for {d.duration_s:g} s")
    ax.axvline(t0, color="grey", linestyle=":", linewidth=1.0, label=what)
    ax.legend(handles=[ax.get_lines()[-1]], loc="lower right", fontsize=8)
    _min_span(ax, MIN_SPAN["impulse"])
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{name} [m]")
    ax.set_title(f"{name} around the {what.split()[0]} at t = {t0:g} s", fontsize=10)
    ax.set_xlim(lo, hi)


def figure(logs: Sequence[FlightLog], path: Path, note: str = "") -> Path:
    """Draw the scenario's figure for ``logs`` (overlaid) and save it to ``path``: PNG or SVG
    by its extension, else ValueError. Written to a temporary file beside ``path`` and moved
    into place. Returns ``path``."""
    return save(build(logs, note), path)


def save(fig: "Figure", path: Path, dpi: int = 120) -> Path:
    """Save ``fig`` to ``path``, PNG or SVG by its extension (else ValueError), through a
    temporary file moved into place. Returns ``path``."""
    path = Path(path)
    fmt = format_of(path, FORMATS, "save a figure to")
    with replacing(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=dpi)
    return path
