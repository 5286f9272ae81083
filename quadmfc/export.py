"""Flight logs as one long table: a row per flight per position tick, Parquet or CSV.

Every flight of every log is written; the rows of a flight are in time order, flights follow one
another, logs in the order given. Shared arrays (time, reference, disturbance) are repeated for
each flight. After a flight ended early its rows are NaN (``saturated`` false), exactly as in the
:class:`~quadmfc.flightlog.FlightLog`; its ``status`` says why.

:data:`COLUMNS` lists every column with its unit and meaning (``columns()`` the names alone);
a Parquet file also carries them as field metadata (``unit``, ``doc``). CSV: floats are written
with the shortest text that reads back to the same double, NaN as ``nan``, booleans as
``true``/``false``. pyarrow writes both formats and is imported only when :func:`export` runs.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadmfc.flightlog import FlightLog
from quadmfc.outfile import format_of, replacing

FORMATS = {".parquet": "parquet", ".csv": "csv"}


@dataclass(frozen=True)
class Column:
    name: str
    unit: str  # "" for none
    doc: str


# Array columns: (names, unit, doc, source, shared). ``source(log)`` is (n, K, c) per flight, or
# (K, c) shared by every flight of the log; a (n, K) / (K,) source is one column.
_Source = Callable[[FlightLog], np.ndarray]
_ARRAYS: tuple[tuple[tuple[str, ...], str, str, _Source, bool], ...] = (
    (("t_s",), "s", "time of the sample (position-loop tick)", lambda g: g.t, True),
    (("x_m", "y_m", "z_m"), "m", "true position, world ENU", lambda g: g.pos, False),
    (("vx_mps", "vy_mps", "vz_mps"), "m/s", "true velocity, world ENU", lambda g: g.vel, False),
    (("ax_mps2", "ay_mps2", "az_mps2"), "m/s^2", "true acceleration (the simulator's)",
     lambda g: g.acc_true, False),
    (("qw", "qx", "qy", "qz"), "", "attitude quaternion w x y z, body to world",
     lambda g: g.quat, False),
    (("roll_rad", "pitch_rad", "yaw_rad"), "rad", "attitude, Euler angles",
     lambda g: g.euler, False),
    (("p_radps", "q_radps", "r_radps"), "rad/s", "body angular velocity, body frame",
     lambda g: g.omega, False),
    (("ref_x_m", "ref_y_m", "ref_z_m"), "m", "reference position", lambda g: g.ref_pos, True),
    (("ref_vx_mps", "ref_vy_mps", "ref_vz_mps"), "m/s", "reference velocity",
     lambda g: g.ref_vel, True),
    (("ref_ax_mps2", "ref_ay_mps2", "ref_az_mps2"), "m/s^2", "reference acceleration",
     lambda g: g.ref_acc, True),
    (("err_x_m", "err_y_m", "err_z_m"), "m", "tracking error e = x - x_d",
     lambda g: g.error, False),
    (("thrust_cmd_n",), "N", "collective thrust asked by the position loop",
     lambda g: g.thrust_cmd, False),
    (("roll_d_rad", "pitch_d_rad", "yaw_d_rad"), "rad", "desired attitude (position loop)",
     lambda g: g.attitude_cmd, False),
    (("u_x", "u_y"), "m/s^2", "position-loop input as applied: horizontal acceleration command",
     lambda g: g.u[..., :2], False),
    (("u_z",), "", "position-loop z input as applied, the controller's own "
     "(PD: acceleration, m/s^2; iPD: thrust, N)", lambda g: g.u[..., 2], False),
    (tuple(f"rotor{i}_thrust_n" for i in range(4)), "N", "thrust of each rotor (lagged)",
     lambda g: g.rotor_thrust, False),
    (tuple(f"rotor{i}_speed_radps" for i in range(4)), "rad/s",
     "speed of each rotor, from thrust = k_f w^2", lambda g: g.rotor_speed, False),
    (("fhat_x", "fhat_y", "fhat_z"), "m/s^2", "estimate F_hat of the ultra-local model "
     "x'' = F + lambda u (NaN if the controller has none)", lambda g: g.f_hat, False),
    (("e_est_x", "e_est_y", "e_est_z"), "m/s^2", "estimation error e_est = F - F_hat, F from "
     "the true acceleration (paper Fig. 11; NaN if none)", lambda g: g.e_est, False),
    (("dist_x_n", "dist_y_n", "dist_z_n"), "N", "external force applied at t_s, world ENU",
     lambda g: g.disturbance, True),
)

COLUMNS: tuple[Column, ...] = (
    Column("controller", "", "position controller of the log (its registry name)"),
    Column("flight", "", "index of the flight within its log (0 .. n-1)"),
    *(
        Column(name, unit, doc)
        for names, unit, doc, _, _ in _ARRAYS
        for name in names
    ),
    Column("saturated", "", "a rotor hit a limit during the period after t_s"),
    Column("status", "", "how the flight ended: ok, diverged, flipped, crashed, interrupted"),
    Column("seed", "", "seed of the flight's measurement noise"),
    Column("payload_mass_kg", "kg", "extra payload of the flight"),
    Column("scenario", "", "name of the scenario flown"),
)


def columns() -> list[str]:
    """The column names, in table order (see :data:`COLUMNS` for units and meanings)."""
    return [c.name for c in COLUMNS]


def _pyarrow() -> Any:
    try:
        import pyarrow
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError("exporting flight logs needs pyarrow: pip install pyarrow") from err
    return pyarrow


def to_arrow(logs: Sequence[FlightLog]) -> Any:
    """The logs as one ``pyarrow.Table`` with :data:`COLUMNS`, unit metadata on each field."""
    if not logs:
        raise ValueError("no flight logs to export")
    pa = _pyarrow()
    meta = {c.name: {"unit": c.unit, "doc": c.doc} for c in COLUMNS}
    schema = pa.schema([
        pa.field(c.name, _type(pa, c.name), metadata=meta[c.name]) for c in COLUMNS
    ])
    tables = []
    for log in logs:
        n, k = log.n, len(log.t)
        data: dict[str, Any] = {
            "controller": pa.repeat(pa.scalar(log.controller, pa.string()), n * k),
            "flight": np.repeat(np.arange(n, dtype=np.int64), k),
        }
        for names, _, _, source, shared in _ARRAYS:
            values = np.asarray(source(log), dtype=np.float64)
            if shared:
                values = np.broadcast_to(values, (n, *values.shape))
            values = values.reshape(n * k, len(names))
            for j, name in enumerate(names):
                data[name] = np.ascontiguousarray(values[:, j])
        data["saturated"] = np.asarray(log.saturated, dtype=bool).reshape(n * k)
        data["status"] = pa.array(
            np.repeat(np.array([s.code for s in log.status], dtype=object), k), pa.string()
        )
        data["seed"] = np.repeat(np.asarray(log.seeds, dtype=np.int64), k)
        data["payload_mass_kg"] = np.repeat(np.asarray(log.payload_mass_kg, dtype=np.float64), k)
        data["scenario"] = pa.repeat(pa.scalar(log.scenario.name, pa.string()), n * k)
        tables.append(pa.table([data[c.name] for c in COLUMNS], schema=schema))
    return pa.concat_tables(tables)


def _type(pa: Any, name: str) -> Any:
    if name in ("controller", "status", "scenario"):
        return pa.string()
    if name in ("flight", "seed"):
        return pa.int64()
    if name == "saturated":
        return pa.bool_()
    return pa.float64()


def export(logs: Sequence[FlightLog], path: Path) -> Path:
    """Write every flight of ``logs`` as one long table to ``path``: Parquet (``.parquet``) or
    CSV (``.csv``), else ValueError. Written to a temporary file beside ``path`` and moved into
    place, so a reader never sees half a file. Returns ``path``."""
    path = Path(path)
    fmt = format_of(path, FORMATS, "export to")
    table = to_arrow(logs)
    with replacing(path) as tmp:
        if fmt == "parquet":
            import pyarrow.parquet as pq

            pq.write_table(table, str(tmp))
        else:
            import pyarrow.csv as pcsv

            pcsv.write_csv(table, str(tmp))
    return path
