"""Rerun recordings of flight logs: one ``.rrd`` for one flight or a comparison of controllers.

``write(logs, path, title=...)`` logs flight 0 of each log under its controller's name, all on
one timeline ``sim_time`` (a duration timeline, seconds from the start of the flight), with a
default blueprint and the recording properties (scenario, its resolved TOML, seed, gains,
package versions, how each flight ended). Everything time-varying is sent column-wise with
``send_columns`` straight from the flight log's arrays; geometry, the floor and the reference
path are static. Samples that are NaN (after a flight ended early) are left out.

Frames: world ENU, z up (``/world`` is ``RIGHT_HAND_Z_UP``); body x forward, y left, z up, the
MJCF's geometry. Quaternions: MuJoCo stores w x y z, rerun takes x y z w, so the body
orientation is logged as ``quat[..., [1, 2, 3, 0]]``.

Entities (``<c>`` is the controller name, e.g. ``pd``, ``ipd``; a repeated name gets ``_2``...):

- ``world/floor``, ``world/reference`` (static path), ``world/<c>/quad`` (Transform3D:
  translation = pos, quaternion) with static children ``hub``, ``arms``, ``rotors``;
  ``world/<c>/trail`` (one segment per sample; the 3D view shows everything up to the time
  cursor, so the trail grows), ``world/<c>/disturbance`` (Arrows3D, 0.01 m/N, pointing at the
  vehicle at the ticks where a force acts).
- ``plots/position/{x,y,z}/{<c>,reference}`` m, ``plots/error/{x,y,z}/<c>`` m,
  ``plots/attitude_cmd/{roll,pitch}/<c>`` deg, ``plots/thrust/<c>`` N,
  ``plots/rotor_speed/<c>/rotor{0..3}`` rad/s, and for controllers with an estimate
  ``plots/f_hat/{x,y,z}/<c>``, ``plots/e_est/{x,y,z}/<c>`` m/s^2.
- ``events/<c>``: TextLog ``"<kind>: <text>"`` of each event (level ERROR for diverged, crashed,
  flipped; WARN for saturation, interrupted; else INFO), plus ``end: <status>`` if it flew.
"""

import os
import platform
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

import quadmfc
from quadmfc import scenario as scenario_mod
from quadmfc.flightlog import FlightLog
from quadmfc.schema import to_table
from quadmfc.vehicle import ARM_M

APP_ID = "quadmfc"
TIMELINE = "sim_time"
AXES = ("x", "y", "z")
ARROW_M_PER_N = 0.01

_COLORS = {"pd": (235, 120, 40), "ipd": (40, 140, 235)}
_PALETTE = ((60, 180, 90), (200, 70, 200), (220, 200, 40), (40, 200, 200), (230, 60, 60))
_REFERENCE_COLOR = (170, 170, 170)
_LEVELS = {
    "diverged": rr.TextLogLevel.ERROR, "crashed": rr.TextLogLevel.ERROR,
    "flipped": rr.TextLogLevel.ERROR, "saturation": rr.TextLogLevel.WARN,
    "interrupted": rr.TextLogLevel.WARN,
}

# The MJCF's visual geometry (models/*.xml), body frame.
HUB_HALF_SIZE_M = (0.05, 0.05, 0.02)
ARM_RADIUS_M = 0.008
ROTOR_RADIUS_M = 0.1
ROTOR_HEIGHT_M = 0.03
ROTOR_POSITIONS_M = ((ARM_M, 0.0, 0.0), (0.0, ARM_M, 0.0), (-ARM_M, 0.0, 0.0), (0.0, -ARM_M, 0.0))


def write(logs: Sequence[FlightLog], path: Path, *, title: str) -> Path:
    """Write one recording of flight 0 of each log to ``path`` (.rrd) and return ``path``.

    The file appears whole or not at all: it is written to a temporary file in the same folder
    and moved into place; on any failure (Ctrl-C included) the temporary file is removed.
    """
    if not logs:
        raise ValueError("no flight log to record")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    flights = [log if log.n == 1 else log.flight(0) for log in logs]
    names = _names([f.controller for f in flights])

    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:12]}.tmp")
    rec = None
    try:
        rec = rr.RecordingStream(APP_ID, send_properties=True)
        if not rr.is_enabled(rec):
            raise RuntimeError("rerun logging is disabled (environment variable RERUN=off?)")
        rec.save(tmp, default_blueprint=_blueprint(flights, names))
        rec.send_recording_name(title)
        _properties(rec, flights, names, title)
        _world(rec, flights)
        for log, name, color in zip(flights, names, _colors(names), strict=True):
            _flight(rec, log, name, color)
        rec.flush()
        rec.disconnect()
        rec = None
        os.replace(tmp, path)
    except BaseException:
        if rec is not None:
            rec.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    return path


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


def _colors(names: Sequence[str]) -> list[tuple[int, int, int]]:
    others = iter(_PALETTE * (len(names) // len(_PALETTE) + 1))
    return [_COLORS.get(n) or next(others) for n in names]


def _shade(color: tuple[int, int, int], f: float) -> tuple[int, int, int]:
    """``color`` blended towards white by ``f`` in [0, 1]."""
    r, g, b = (int(round(c + (255 - c) * f)) for c in color)
    return r, g, b


def _has_estimate(log: FlightLog) -> bool:
    return bool(np.isfinite(log.f_hat).any())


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
                title: str) -> None:
    s = flights[0].scenario
    rec.send_property("scenario", rr.AnyValues(
        title=title, name=s.name, description=s.description, seed=int(s.seed),
        duration_s=float(s.duration_s), toml=scenario_mod.dump(s),
        controllers=", ".join(names),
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
        if log.scenario is not s:
            props["scenario"] = log.scenario.name
            props["scenario_toml"] = scenario_mod.dump(log.scenario)
        gains = log.scenario.controller.get(log.controller)
        if gains is not None:
            props.update({f"gains.{k}": _plain(v) for k, v in to_table(gains).items()})
        rec.send_property(f"flight_{name}", rr.AnyValues(**props))


# --- the 3D scene -------------------------------------------------------------------------------


def _world(rec: rr.RecordingStream, flights: Sequence[FlightLog]) -> None:
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    ref = flights[0].ref_pos
    pts = [ref[np.isfinite(ref).all(axis=1)]]
    for log in flights:
        p = log.pos[0]
        pts.append(p[np.isfinite(p).all(axis=1)])
    allp = np.concatenate(pts)
    lo, hi = allp[:, :2].min(axis=0) - 1.0, allp[:, :2].max(axis=0) + 1.0
    rec.log("world/floor", rr.Boxes3D(
        centers=[[*(lo + hi) / 2, -0.005]], half_sizes=[[*(hi - lo) / 2, 0.005]],
        colors=[(70, 78, 88)], fill_mode="solid",
    ), static=True)
    rec.log("world/reference", rr.LineStrips3D(
        [pts[0]], colors=[_REFERENCE_COLOR], radii=[0.008], labels=["reference"],
    ), static=True)


def _vehicle(rec: rr.RecordingStream, base: str, color: tuple[int, int, int]) -> None:
    """The body geometry, static, in the body frame."""
    rec.log(f"{base}/hub", rr.Boxes3D(
        half_sizes=[HUB_HALF_SIZE_M], colors=[color], fill_mode="solid",
    ), static=True)
    # Capsules run from their origin along their local +z: turn z onto x (about y) and y.
    rec.log(f"{base}/arms", rr.Capsules3D(
        lengths=[2 * ARM_M, 2 * ARM_M], radii=[ARM_RADIUS_M, ARM_RADIUS_M],
        translations=[(-ARM_M, 0.0, 0.0), (0.0, -ARM_M, 0.0)],
        rotation_axis_angles=[rr.RotationAxisAngle(axis=(0, 1, 0), degrees=90),
                              rr.RotationAxisAngle(axis=(1, 0, 0), degrees=-90)],
        colors=[(80, 80, 80)],
    ), static=True)
    # Rotor 0 and 2 (cw) red, 1 and 3 (ccw) blue, as the MJCF.
    rec.log(f"{base}/rotors", rr.Cylinders3D(
        lengths=[0.006] * 4, radii=[ROTOR_RADIUS_M] * 4,
        centers=[(x, y, z + ROTOR_HEIGHT_M) for x, y, z in ROTOR_POSITIONS_M],
        colors=[(230, 77, 51, 150), (51, 153, 230, 150)] * 2, fill_mode="solid",
    ), static=True)


def _flight(rec: rr.RecordingStream, log: FlightLog, name: str,
            color: tuple[int, int, int]) -> None:
    t = log.t
    pos, quat = log.pos[0], log.quat[0]
    ok = np.isfinite(pos).all(axis=1) & np.isfinite(quat).all(axis=1)

    base = f"world/{name}/quad"
    _vehicle(rec, base, color)
    if ok.any():
        rec.send_columns(base, indexes=[_time(t[ok])], columns=rr.Transform3D.columns(
            translation=pos[ok], quaternion=quat[ok][:, [1, 2, 3, 0]],
        ))
    # The trail: sample k carries the segment from k-1 to k.
    seg = ok[1:] & ok[:-1]
    if seg.any():
        rec.log(f"world/{name}/trail", rr.LineStrips3D.from_fields(
            colors=[color], radii=[0.006]), static=True)
        strips = np.stack([pos[:-1][seg], pos[1:][seg]], axis=1)
        rec.send_columns(f"world/{name}/trail", indexes=[_time(t[1:][seg])],
                         columns=rr.LineStrips3D.columns(strips=strips))
    force = log.disturbance
    hit = ok & np.any(force != 0, axis=1)
    if hit.any():
        vec = force[hit] * ARROW_M_PER_N
        rec.send_columns(f"world/{name}/disturbance", indexes=[_time(t[hit])],
                         columns=rr.Arrows3D.columns(
                             vectors=vec, origins=pos[hit] - vec,
                             labels=[f"{n:.0f} N" for n in np.linalg.norm(force[hit], axis=1)],
                         ))
        rec.log(f"world/{name}/disturbance", rr.Arrows3D.from_fields(
            colors=[(240, 40, 40)], radii=[0.015]), static=True)

    # Time series.
    err = log.error[0]
    for i, ax in enumerate(AXES):
        _series(rec, f"plots/position/{ax}/{name}", t, pos[:, i], name, color)
        _series(rec, f"plots/error/{ax}/{name}", t, err[:, i], name, color)
        _series(rec, f"plots/position/{ax}/reference", t, log.ref_pos[:, i], "reference",
                _REFERENCE_COLOR, width=1.5)
    att = np.rad2deg(log.attitude_cmd[0])
    _series(rec, f"plots/attitude_cmd/roll/{name}", t, att[:, 0], name, color)
    _series(rec, f"plots/attitude_cmd/pitch/{name}", t, att[:, 1], name, color)
    _series(rec, f"plots/thrust/{name}", t, log.thrust_cmd[0], name, color)
    w = log.rotor_speed[0]
    for j in range(w.shape[1]):
        _series(rec, f"plots/rotor_speed/{name}/rotor{j}", t, w[:, j], f"{name} rotor {j}",
                _shade(color, 0.22 * j))
    if _has_estimate(log):
        for i, ax in enumerate(AXES):
            _series(rec, f"plots/f_hat/{ax}/{name}", t, log.f_hat[0][:, i], name, color)
            _series(rec, f"plots/e_est/{ax}/{name}", t, log.e_est[0][:, i], name, color)

    _events(rec, log, name)


def _time(t: np.ndarray) -> rr.TimeColumn:
    return rr.TimeColumn(TIMELINE, duration=t)


def _series(rec: rr.RecordingStream, entity: str, t: np.ndarray, v: np.ndarray, label: str,
            color: tuple[int, int, int], width: float = 2.0) -> None:
    """One line of a time-series plot; NaN samples left out."""
    ok = np.isfinite(v)
    if not ok.any():
        return
    rec.log(entity, rr.SeriesLines(names=[label], colors=[color], widths=[width]), static=True)
    rec.send_columns(entity, indexes=[_time(t[ok])], columns=rr.Scalars.columns(scalars=v[ok]))


def event_lines(log: FlightLog) -> list[tuple[float, str, str]]:
    """(time, level, text) of each line ``write`` logs under ``events/<c>`` for flight 0."""
    lines = [(e.t_s, str(_LEVELS.get(e.kind, rr.TextLogLevel.INFO)), f"{e.kind}: {e.text}")
             for e in log.events if e.flight in (-1, 0)]
    st = log.status[0]
    if st.ok:
        lines.append((st.t_s, str(rr.TextLogLevel.INFO), f"end: {st.message}"))
    return lines


def _events(rec: rr.RecordingStream, log: FlightLog, name: str) -> None:
    lines = event_lines(log)
    if not lines:
        return
    times, levels, texts = zip(*lines, strict=True)
    rec.send_columns(f"events/{name}", indexes=[_time(np.array(times))],
                     columns=rr.TextLog.columns(text=list(texts), level=list(levels)))


# --- the default layout -------------------------------------------------------------------------


def _plot(origin: str, title: str, unit: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(origin=origin, name=f"{title} ({unit})",
                              plot_legend=rrb.PlotLegend(corner="RightBottom"))


def _blueprint(flights: Sequence[FlightLog], names: Sequence[str]) -> rrb.Blueprint:
    """Like the paper's figures: the 3D scene and the events on the left, the plots in tabs."""
    scene = rrb.Spatial3DView(
        origin="world", name="3D (world ENU)",
        time_ranges=rrb.VisibleTimeRange(
            TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
            end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0),
        ),
    )
    tracking = rrb.Grid(
        *[v for ax in AXES for v in (
            _plot(f"plots/position/{ax}", f"{ax} vs reference", "m"),
            _plot(f"plots/error/{ax}", f"error {ax}", "m"),
        )],
        grid_columns=2, name="Position & error",
    )
    commands = rrb.Grid(
        _plot("plots/attitude_cmd/roll", "desired roll", "deg"),
        _plot("plots/attitude_cmd/pitch", "desired pitch", "deg"),
        _plot("plots/thrust", "thrust command", "N"),
        _plot("plots/rotor_speed", "rotor speeds", "rad/s"),
        grid_columns=2, name="Commands",
    )
    tabs = [tracking, commands]
    if any(_has_estimate(f) for f in flights):
        tabs.append(rrb.Grid(
            *[_plot(f"plots/e_est/{ax}", f"e_est {ax}", "m/s²") for ax in AXES],
            *[_plot(f"plots/f_hat/{ax}", f"F_hat {ax}", "m/s²") for ax in AXES],
            grid_columns=3, name="Estimator (iPD)",
        ))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, rrb.TextLogView(origin="events", name="Events"),
                         row_shares=[3, 1]),
            rrb.Tabs(*tabs, active_tab=0),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=TIMELINE),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )
