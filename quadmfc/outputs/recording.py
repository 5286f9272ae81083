"""Rerun recordings of flight logs: one ``.rrd`` for one flight or a comparison of controllers.

``write(logs, path, title=...)`` logs flight 0 of each log under its controller's name, all on
one timeline ``sim_time`` (a duration timeline, seconds from the start of the flight), with a
default blueprint and the recording properties (scenario, its resolved TOML, seed, gains,
package versions, how each flight ended). Everything time-varying is sent column-wise with
``send_columns`` straight from the flight log's arrays; the vehicle geometry, the floor and the
reference path are static. Samples that are NaN (after a flight ended early) are left out.

Frames: world ENU, z up (``/world`` is ``RIGHT_HAND_Z_UP``); body x forward, y left, z up, as
the MJCF. Quaternions: MuJoCo stores w x y z, rerun takes x y z w, so the body orientation is
logged as ``quat[..., [1, 2, 3, 0]]``.

Entities (``<c>`` is the controller name, e.g. ``pd``, ``ipd``; a repeated name gets ``_2``...):

- 3D: ``world/floor``, ``world/reference`` (the reference path and, as points, where it rests),
  ``world/<c>/quad`` (Transform3D: translation = pos, quaternion) with the static geometry
  ``world/<c>/quad/{hub,arms,rotors}`` read from the model; ``world/<c>/trail`` (the path flown up
  to the time cursor, redrawn ``TRAIL_UPDATES`` times over the flight: the 3D view shows the
  latest value of everything, so arrows appear only while their force or wind acts);
  ``world/<c>/force`` (Arrows3D pointing at the vehicle, 0.005 m per N, at the samples where the
  external force ``ext_force`` exceeds ``FORCE_SHOWN_N``, so only while it acts);
  ``world/<c>/wind`` (the same for the wind velocity ``wind``, 0.1 m per m/s, only while there
  is wind).
- Plots (Scalars), made from the signals' declarations (:mod:`quadmfc.flight.signals`): every signal
  with a ``view`` is logged under ``plots/<signal>/<component>/<c>`` (``plots/<signal>/<c>`` for
  a scalar one), in its unit, and its ``reference`` signal under
  ``plots/<signal>/<component>/reference``. Each view is a tab of the default layout, a plot per
  component; a controller's own diagnostics (the iPD's ``f_hat``) and the derived signals that
  need them (``e_est``) appear only for the controllers that have them. A signal drawn
  ``beside`` another (the measured position beside the true one) goes into that one's plots as
  ``plots/<other>/<component>/<c>_measured``, a thinner, lighter line, and only when the two
  differ (a flight without sensor effects draws no copy of its truth).
- ``events/<c>``: TextLog ``"[<c>] <kind>: <text>"`` of each event (level ERROR for diverged,
  crashed, flipped; WARN for saturation, interrupted; else INFO), and ``"[<c>] end: <message>"``
  at the end of a flight that flew the whole scenario.
- Properties: ``scenario`` (title, name, description, seed, duration_s, toml, controllers),
  ``versions`` and ``flight_<c>`` (status, message, seed, payload, kind, ``params.*``).

The reference is the first log's: a comparison flies one scenario.

Why above 400 lines: the recording's parts (its properties, the 3D scene, the time
series, the blueprint) all write into the one recording stream under one entity layout, and
reading it whole is reading one recording; they are marked as sections below.
"""

import platform
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

import quadmfc
from quadmfc import scenario as scenario_mod
from quadmfc.flight.flightlog import FlightLog
from quadmfc.flight.signals import Signal
from quadmfc.outputs import style
from quadmfc.outputs.outfile import replacing
from quadmfc.outputs.style import Color
from quadmfc.schema import to_table

APP_ID = "quadmfc"
TIMELINE = "sim_time"
AXES = ("x", "y", "z")
ARROW_M_PER_N = 0.005
FORCE_SHOWN_N = 0.01  # a smaller external force (the rotor drag at hover) draws no arrow
TRAIL_UPDATES = 200  # the trail is redrawn this many times over a flight
TRAIL_POINTS = 400  # of at most this many points each
ARROW_M_PER_MPS = 0.1

_REFERENCE_COLOR: Color = (170, 170, 170)
_LEVELS = {
    "diverged": rr.TextLogLevel.ERROR, "crashed": rr.TextLogLevel.ERROR,
    "flipped": rr.TextLogLevel.ERROR, "saturation": rr.TextLogLevel.WARN,
    "interrupted": rr.TextLogLevel.WARN,
}
# A plot whose data spans less than this (by unit) is shown over this span, not zoomed into
# round-off; small enough that the iPD's e_est x/y (about 0.007 m/s^2) still shows.
_MIN_SPAN = {"m": 0.02, "m/s": 0.02, "m/s^2": 0.005, "rad": 0.005, "N": 0.2, "rad/s": 5.0}


def write(logs: Sequence[FlightLog], path: Path, *, title: str, note: str = "") -> Path:
    """Write one recording of flight 0 of each log to ``path`` (.rrd) and return ``path``.

    ``note`` says what was flown differently from the scenario's file (``key=value, ...``):
    when given, every controller's name in the plots' legends and the 3D labels carries a
    dagger (``pd †``), the title ends with ``(† flown with <note>)``, and the ``scenario``
    property has it as ``overrides``. Colours: :func:`quadmfc.outputs.style.recording_colors` (a
    tuned variant in a darker shade of its controller's).

    The recording is encoded in memory, then written to a temporary file in the same folder
    and moved into place: the file appears whole or not at all, and a full disk is an ordinary
    OSError (rerun's own file sink can block forever in its flush when a write fails). On any
    failure (Ctrl-C included) the temporary file is removed.
    """
    if not logs:
        raise ValueError("no flight log to record")
    path = Path(path)
    flights = [log if log.n == 1 else log.flight(0) for log in logs]
    names = _names([f.controller for f in flights])
    colors = style.recording_colors([f.controller for f in flights])
    shown = {n: f"{n} {style.CHANGED}" if note else n for n in names}
    if note:
        title = f"{title} ({style.CHANGED} flown with {note})"
    series = _reference_series(flights[0])
    for log, name, color in zip(flights, names, colors, strict=True):
        series += _flight_series(log, name, color, shown[name])

    rec = rr.RecordingStream(APP_ID)
    if not rr.is_enabled(rec):
        raise RuntimeError("rerun logging is disabled (environment variable RERUN=off?)")
    memory = rec.memory_recording()
    _write(rec, flights, names, colors, series, title, note, shown)
    data = memory.drain_as_bytes()  # the whole .rrd, footer included
    with replacing(path) as tmp:
        tmp.write_bytes(data)
    return path


def _write(rec: rr.RecordingStream, flights: Sequence[FlightLog], names: Sequence[str],
           colors: Sequence[Color], series: "list[_Series]", title: str, note: str,
           shown: dict[str, str]) -> None:
    # the default layout, as rec.save(default_blueprint=...) would store it
    rec.send_blueprint(_blueprint(flights, series), make_active=False, make_default=True)
    rec.send_recording_name(title)
    _properties(rec, flights, names, title, note)
    _world(rec, flights)
    for log, name, color in zip(flights, names, colors, strict=True):
        _flight_3d(rec, log, name, color, shown[name])
        _events(rec, log, name)
    for s in series:
        _send_series(rec, s)


def _names(controllers: Sequence[str]) -> list[str]:
    """Entity names: the controller's, made unique."""
    out: list[str] = []
    for c in controllers:
        base = rr.escape_entity_path_part(c)
        name, k = base, 1
        while name in out:
            k += 1
            name = f"{base}_{k}"
        out.append(name)
    return out


def _shade(color: Color, f: float) -> Color:
    """``color`` blended towards white by ``f`` in [0, 1]."""
    r, g, b = (int(round(c + (255 - c) * f)) for c in color)
    return r, g, b


def _finite_rows(a: np.ndarray) -> np.ndarray:
    return a[np.isfinite(a).all(axis=1)]


def _time(t: np.ndarray) -> rr.TimeColumn:
    """``sim_time`` at ``t`` s, rounded to whole nanoseconds (rerun would truncate 2.05 s to
    2.049999999 s)."""
    ns = np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)
    return rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))


# --- properties ---------------------------------------------------------------------------------


def _plain(value: Any) -> Any:
    """A value ``AnyValues`` takes: scalars, strings, flat lists of numbers; else its text."""
    if isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, list | tuple) and value and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        return [float(v) for v in value]
    return str(value)


def _properties(rec: rr.RecordingStream, flights: Sequence[FlightLog], names: Sequence[str],
                title: str, note: str) -> None:
    s = flights[0].scenario
    rec.send_property("scenario", rr.AnyValues(
        title=title, name=s.name, description=s.description, seed=int(s.seed),
        duration_s=float(s.duration_s), toml=scenario_mod.dump(s),
        controllers=", ".join(names), overrides=note,
    ))
    rec.send_property("versions", rr.AnyValues(
        quadmfc=quadmfc.__version__, mujoco=mujoco.__version__, rerun=rr.__version__,
        numpy=np.__version__, python=platform.python_version(),
    ))
    for log, name in zip(flights, names, strict=True):
        st = log.status[0]
        props: dict[str, Any] = {
            "controller": log.controller, "status": st.code, "message": st.message,
            "end_t_s": float(st.t_s), "seed": int(log.seeds[0]),
            "payload_mass_kg": float(log.payload_mass_kg[0]),
        }
        if log.scenario != s:
            props["scenario"] = log.scenario.name
            props["scenario_toml"] = scenario_mod.dump(log.scenario)
        entry = log.scenario.controller.get(log.controller)
        if entry is not None:
            props["kind"] = entry.kind
            props.update({f"params.{k}": _plain(v) for k, v in to_table(entry.params).items()})
        rec.send_property(f"flight_{name}", rr.AnyValues(**props))


# --- the 3D scene -------------------------------------------------------------------------------


def _world(rec: rr.RecordingStream, flights: Sequence[FlightLog]) -> None:
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    first = flights[0]
    ref = _finite_rows(first.ref_pos)
    allp = np.concatenate([ref, *[_finite_rows(f.pos[0]) for f in flights]])
    lo, hi = allp[:, :2].min(axis=0) - 1.0, allp[:, :2].max(axis=0) + 1.0
    rec.log("world/floor", rr.Boxes3D(
        centers=[[*(lo + hi) / 2, -0.005]], half_sizes=[[*(hi - lo) / 2, 0.005]],
        colors=[(70, 78, 88)], fill_mode="solid",
    ), static=True)
    rec.log("world/reference", rr.LineStrips3D(
        [ref], colors=[_REFERENCE_COLOR], radii=[0.004],
    ), static=True)
    # Where the reference rests (set point, waypoints): it is a point, invisible as a path.
    rest = np.linalg.norm(first.ref_vel, axis=1) == 0
    targets = np.unique(np.round(_finite_rows(first.ref_pos[rest]), 6), axis=0)
    if len(targets):
        rec.log("world/reference/targets", rr.Points3D(
            targets, colors=[_REFERENCE_COLOR], radii=[0.025],
        ), static=True)


def arms(rotor_centers_m: np.ndarray) -> tuple[list[float], np.ndarray]:
    """One arm per rotor, from the hub's centre to the rotor's centre in the body's xy plane
    (the model's rotors: '+' for the hummingbird, 'x' for the Crazyflie): the lengths (m) and
    the rotations (x, y, z, w) turning a capsule's local +z onto each arm, 90 deg about
    z x d for the arm's direction d."""
    xy = np.asarray(rotor_centers_m, dtype=float)[:, :2]
    lengths = np.hypot(xy[:, 0], xy[:, 1])
    d = xy / lengths[:, None]
    half = np.sqrt(0.5)  # sin and cos of 45 deg
    quats = np.column_stack([-d[:, 1] * half, d[:, 0] * half, np.zeros(len(d)),
                             np.full(len(d), half)])
    return lengths.tolist(), quats


def _vehicle(rec: rr.RecordingStream, base: str, log: FlightLog, name: str,
             color: Color) -> None:
    """The body geometry, static, in the body frame, as the model has it, labelled ``name``."""
    v = log.vehicle.visual
    rec.log(f"{base}/hub", rr.Boxes3D(
        half_sizes=[v.hub_half_size_m], colors=[color], fill_mode="solid", labels=[name],
        show_labels=True,
    ), static=True)
    lengths, quats = arms(v.rotor_centers_m)
    rec.log(f"{base}/arms", rr.Capsules3D(
        lengths=lengths, radii=[v.arm_radius_m] * len(lengths),
        quaternions=[rr.Quaternion(xyzw=q) for q in quats], colors=[(90, 90, 90)],
    ), static=True)
    # The rotor discs in the controller's colour, the front one (rotor 0, +x) darker.
    light = _shade(color, 0.5)
    rec.log(f"{base}/rotors", rr.Cylinders3D(
        lengths=[0.006] * 4, radii=[v.rotor_radius_m] * 4, centers=v.rotor_centers_m,
        colors=[(*color, 230), (*light, 150), (*light, 150), (*light, 150)],
        fill_mode="solid",
    ), static=True)


def _flight_3d(rec: rr.RecordingStream, log: FlightLog, name: str, color: Color,
               shown: str) -> None:
    t = log.t
    pos, quat = log.pos[0], log.quat[0]
    ok = np.isfinite(pos).all(axis=1) & np.isfinite(quat).all(axis=1)

    base = f"world/{name}/quad"
    _vehicle(rec, base, log, shown, color)
    if ok.any():
        rec.send_columns(base, indexes=[_time(t[ok])], columns=rr.Transform3D.columns(
            translation=pos[ok], quaternion=quat[ok][:, [1, 2, 3, 0]],
        ))
    _trail(rec, f"world/{name}/trail", t[ok], pos[ok], color)
    _arrows(rec, f"world/{name}/force", t, pos, log.ext_force[0], ok, ARROW_M_PER_N, "N",
            (240, 40, 40), FORCE_SHOWN_N)
    if log.has("wind"):
        _arrows(rec, f"world/{name}/wind", t, pos, log.wind[0], ok, ARROW_M_PER_MPS, "m/s",
                (60, 170, 230))


def _trail(rec: rr.RecordingStream, entity: str, t: np.ndarray, pos: np.ndarray,
           color: Color) -> None:
    """The path flown so far, as one line strip updated TRAIL_UPDATES times over the flight
    (the 3D view shows the latest), each of at most TRAIL_POINTS points up to that time."""
    if len(t) < 2:
        return
    rec.log(entity, rr.LineStrips3D.from_fields(colors=[color], radii=[0.006]), static=True)
    ends = np.unique(np.linspace(1, len(t) - 1, min(TRAIL_UPDATES, len(t) - 1)).astype(int))
    strips = [pos[np.unique(np.linspace(0, k, min(TRAIL_POINTS, k + 1)).astype(int))]
              for k in ends]
    rec.send_columns(entity, indexes=[_time(t[ends])],
                     columns=rr.LineStrips3D.columns(strips=strips))


def _arrows(rec: rr.RecordingStream, entity: str, t: np.ndarray, pos: np.ndarray,
            values: np.ndarray, ok: np.ndarray, scale: float, unit: str, color: Color,
            least: float = 0.0) -> None:
    """Arrows pointing at the vehicle, ``scale`` m per ``unit``, at the samples where
    |``values``| (K, 3) is above ``least``, and an empty one after each such run, so the 3D
    view (which shows the latest value) shows them only while they act."""
    hit = ok & (np.linalg.norm(values, axis=1) > least)
    if not hit.any():
        return
    after = np.flatnonzero(np.diff(hit.astype(int)) == -1) + 1
    keep = np.sort(np.concatenate([np.flatnonzero(hit), after]))
    vec = values[keep] * scale
    labels = [f"{f:.3g} {unit}" if f > 0 else "" for f in np.linalg.norm(values[keep], axis=1)]
    rec.log(entity, rr.Arrows3D.from_fields(colors=[color], radii=[0.012]), static=True)
    rec.send_columns(entity, indexes=[_time(t[keep])], columns=rr.Arrows3D.columns(
        vectors=vec, origins=pos[keep] - vec, labels=labels))


# --- time series --------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Series:
    entity: str
    t: np.ndarray  # (K,) s
    values: np.ndarray  # (K,), NaN where missing
    label: str
    color: Color
    width: float = 2.0


def _plotted(log: FlightLog) -> list[Signal]:
    return [s for s in log.all_signals if s.view is not None and not s.shared]


def _entity(sig: Signal, component: int, who: str) -> str:
    if not sig.components:
        return f"plots/{sig.name}/{who}"
    return f"plots/{sig.name}/{sig.components[component]}/{who}"


def _columns(values: np.ndarray) -> list[np.ndarray]:
    """The series of a signal's samples (K,) or (K, c): one per component."""
    return [values] if values.ndim == 1 else [values[:, j] for j in range(values.shape[1])]


def _reference_series(log: FlightLog) -> list[_Series]:
    out = []
    for sig in _plotted(log):
        if sig.reference is not None:
            for j, v in enumerate(_columns(getattr(log, sig.reference))):
                out.append(_Series(_entity(sig, j, "reference"), log.t, v, "reference",
                                   _REFERENCE_COLOR, 1.5))
    return out


def _flight_series(log: FlightLog, name: str, color: Color, shown: str) -> list[_Series]:
    """The time series of flight 0 under entity name ``name``, labelled ``shown``."""
    out = []
    signals = {s.name: s for s in log.all_signals}
    for sig in _plotted(log):
        values = getattr(log, sig.name)[0]
        if sig.beside is None:
            out += [_Series(_entity(sig, j, name), log.t, v, shown, color)
                    for j, v in enumerate(_columns(values))]
        elif not np.array_equal(values, getattr(log, sig.beside)[0], equal_nan=True):
            truth, who = signals[sig.beside], f"{name}_measured"
            out += [_Series(_entity(truth, j, who), log.t, v, f"{shown} measured",
                            _shade(color, 0.45), 1.0)
                    for j, v in enumerate(_columns(values))]
    return out


def _send_series(rec: rr.RecordingStream, s: _Series) -> None:
    """One line of a time-series plot; NaN samples left out."""
    ok = np.isfinite(s.values)
    if not ok.any():
        return
    rec.log(s.entity, rr.SeriesLines(names=[s.label], colors=[s.color], widths=[s.width]),
            static=True)
    rec.send_columns(s.entity, indexes=[_time(s.t[ok])],
                     columns=rr.Scalars.columns(scalars=s.values[ok]))


# --- events -------------------------------------------------------------------------------------


def _event_lines(log: FlightLog, name: str) -> list[tuple[float, str, str]]:
    """(time, level, text) of each line logged under ``events/<name>`` for flight 0."""
    lines = [
        (e.t_s, str(_LEVELS.get(e.kind, rr.TextLogLevel.INFO)), f"[{name}] {e.kind}: {e.text}")
        for e in log.events if e.flight in (-1, 0)
    ]
    st = log.status[0]
    if st.ok:
        lines.append((st.t_s, str(rr.TextLogLevel.INFO), f"[{name}] end: {st.message}"))
    return lines


def _events(rec: rr.RecordingStream, log: FlightLog, name: str) -> None:
    lines = _event_lines(log, name)
    if not lines:
        return
    times, levels, texts = zip(*lines, strict=True)
    rec.send_columns(f"events/{name}", indexes=[_time(np.array(times))],
                     columns=rr.TextLog.columns(text=list(texts), level=list(levels)))


# --- the default layout -------------------------------------------------------------------------


def _plot(sig: Signal, component: int, series: Sequence[_Series],
          legend: bool = False) -> rrb.TimeSeriesView:
    """A plot of one component of a signal; data that barely moves is shown over a minimum
    span rather than magnified round-off."""
    origin = _entity(sig, component, "").rstrip("/")
    axis = None
    vals = [s.values for s in series if s.entity.startswith(origin + "/")]
    v = np.concatenate(vals) if vals else np.empty(0)
    v = v[np.isfinite(v)]
    span = _MIN_SPAN.get(sig.unit, 0.0)
    if v.size and np.ptp(v) < span:
        mid = (float(v.max()) + float(v.min())) / 2
        axis = rrb.ScalarAxis(range=(mid - span / 2, mid + span / 2))
    title = sig.name if not sig.components else f"{sig.name} {sig.components[component]}"
    if sig.reference is not None:
        title += " vs reference"
    return rrb.TimeSeriesView(
        origin=origin, name=f"{title} ({sig.unit})" if sig.unit else title, axis_y=axis,
        plot_legend=rrb.PlotLegend(corner="RightBottom", visible=legend),
    )


def _tabs(flights: Sequence[FlightLog], series: Sequence[_Series]) -> list[rrb.Grid]:
    """One tab per view, in the order the signals declare them: a plot per component."""
    views: dict[str, dict[str, Signal]] = {}
    for f in flights:
        for sig in _plotted(f):
            if sig.beside is None:  # drawn in the plots of the signal it is beside
                views.setdefault(sig.view, {}).setdefault(sig.name, sig)
    tabs = []
    for view, sigs in views.items():
        plots = [_plot(sig, j, series, legend=i == 0 and j == 0)
                 for i, sig in enumerate(sigs.values())
                 for j in range(max(1, len(sig.components)))]
        width = max(max(1, len(sig.components)) for sig in sigs.values())
        tabs.append(rrb.Grid(*plots, grid_columns=width, name=view))
    return tabs


def _eye(flights: Sequence[FlightLog]) -> rrb.EyeControls3D:
    """Look at the flown region from behind-left and above."""
    pts = _finite_rows(np.concatenate([flights[0].ref_pos, *[f.pos[0] for f in flights]]))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    size = max(float(np.max(hi - lo)), 1.2)
    return rrb.EyeControls3D(kind="Orbital", look_target=centre,
                             position=centre + size * np.array([-0.9, -1.5, 1.1]),
                             eye_up=(0.0, 0.0, 1.0))


def _blueprint(flights: Sequence[FlightLog], series: Sequence[_Series]) -> rrb.Blueprint:
    """Like the paper's figures: the 3D scene and the events on the left, the plots in tabs."""
    scene = rrb.Spatial3DView(
        origin="world", name="3D (world ENU, z up)", eye_controls=_eye(flights),
    )
    tabs = _tabs(flights, series)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, rrb.TextLogView(origin="events", name="Events"),
                         row_shares=[3, 1]),
            rrb.Tabs(*tabs, active_tab=0),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed", play_state="following"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )
