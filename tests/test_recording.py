"""The rerun recording, read back with rerun's own reader (``rerun.chunk.RrdReader``, 0.41)."""

import dataclasses
import errno
import os
from collections import defaultdict
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.flight.flightlog import Event, Status
from quadmfc.outputs import recording, style

# rotor drag off: the force arrow is then the impulse's alone (tests/test_aero.py records wind)
OVERRIDES = ["duration_s=3", "disturbance=[{start_s=1.0, duration_s=0.01, force_n=[0,0,-100]}]",
             "aero.rotor_drag=false"]


@pytest.fixture(scope="module")
def logs():
    s = scenario.load("hover", OVERRIDES)
    return {c: sim.fly(s, c) for c in ("pd", "ipd")}


@pytest.fixture(scope="module")
def rrd(logs, tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "hover.rrd"
    assert recording.write(list(logs.values()), path, title="hover: pd vs ipd") == path
    return path


class Recording:
    """The chunks of an .rrd's recording store by entity path, and their rows."""

    def __init__(self, path: Path):
        self.reader = RrdReader(path)
        self.chunks = defaultdict(list)
        for chunk in self.reader.stream():
            self.chunks[chunk.entity_path.lstrip("/")].append(chunk)

    def rows(self, entity: str, component: str) -> tuple[np.ndarray, list]:
        """Time-stamped rows of a component, sorted by time: (sim_time in ns, values)."""
        times, values = [], []
        for chunk in self.chunks[entity]:
            batch = chunk.to_record_batch()
            if chunk.is_static or component not in batch.schema.names:
                continue
            assert chunk.timeline_names == [recording.TIMELINE]
            assert pa.types.is_duration(batch.schema.field(recording.TIMELINE).type)
            times += batch.column(recording.TIMELINE).cast(pa.int64()).to_pylist()
            values += batch.column(component).to_pylist()
        order = np.argsort(times, kind="stable")
        return np.asarray(times)[order], [values[i] for i in order]

    def scalars(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        t, v = self.rows(entity, "Scalars:scalars")
        return t, np.array([row[0] for row in v])

    def static(self, entity: str, component: str):
        for chunk in self.chunks[entity]:
            batch = chunk.to_record_batch()
            if chunk.is_static and component in batch.schema.names:
                return batch.column(component).to_pylist()[0]
        raise KeyError(f"{entity}:{component}")

    def prop(self, name: str, field: str) -> list:
        return self.static(f"__properties/{name}", field)


@pytest.fixture(scope="module")
def rec(rrd):
    return Recording(rrd)


def ns(t) -> np.ndarray:
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def test_one_file_nothing_else(rrd):
    assert [p.name for p in rrd.parent.iterdir()] == [rrd.name]


def test_stores(rec):
    (store,) = rec.reader.recordings()
    assert store.application_id == "quadmfc"
    assert len(rec.reader.blueprints()) == 1  # the default layout travels with the data


def test_only_the_sim_time_timeline(rec):
    timelines = {tuple(c.timeline_names) for cs in rec.chunks.values() for c in cs
                 if not c.is_static}
    assert timelines == {(recording.TIMELINE,)}


@pytest.mark.parametrize("ctrl", ["pd", "ipd"])
def test_positions_and_errors(rec, logs, ctrl):
    log = logs[ctrl]
    for i, ax in enumerate("xyz"):
        ok = np.isfinite(log.pos[0, :, i])
        t, v = rec.scalars(f"plots/pos/{ax}/{ctrl}")
        np.testing.assert_array_equal(t, ns(log.t[ok]))
        np.testing.assert_array_equal(v, log.pos[0, ok, i])
        t, v = rec.scalars(f"plots/error/{ax}/{ctrl}")
        np.testing.assert_array_equal(v, log.error[0, ok, i])
        t, v = rec.scalars(f"plots/pos/{ax}/reference")
        np.testing.assert_array_equal(t, ns(log.t))
        np.testing.assert_array_equal(v, log.ref_pos[:, i])


@pytest.mark.parametrize("ctrl", ["pd", "ipd"])
def test_commands_and_rotors(rec, logs, ctrl):
    log = logs[ctrl]
    _, roll = rec.scalars(f"plots/attitude_cmd/roll/{ctrl}")
    np.testing.assert_array_equal(roll, log.attitude_cmd[0, :, 0])  # rad, as everywhere
    _, thrust = rec.scalars(f"plots/thrust_cmd/{ctrl}")
    np.testing.assert_array_equal(thrust, log.thrust_cmd[0])
    for i, ax in enumerate("xyz"):
        _, a = rec.scalars(f"plots/accel_cmd/{ax}/{ctrl}")
        np.testing.assert_array_equal(a, log.accel_cmd[0, :, i])
    for j in range(4):  # one plot per rotor, a line per controller
        _, w = rec.scalars(f"plots/rotor_speed/{j}/{ctrl}")
        np.testing.assert_allclose(w, log.rotor_speed[0, :, j])


@pytest.mark.parametrize("ctrl", ["pd", "ipd"])
def test_quad_transform_xyzw(rec, logs, ctrl):
    log = logs[ctrl]
    t, trans = rec.rows(f"world/{ctrl}/quad", "Transform3D:translation")
    _, quat = rec.rows(f"world/{ctrl}/quad", "Transform3D:quaternion")
    np.testing.assert_array_equal(t, ns(log.t))
    np.testing.assert_array_equal(np.array([r[0] for r in trans]),
                                  log.pos[0].astype(np.float32))
    q = np.array([r[0] for r in quat])
    wxyz = log.quat[0].astype(np.float32)
    np.testing.assert_array_equal(q[:, 3], wxyz[:, 0])  # w last in rerun
    np.testing.assert_array_equal(q[:, :3], wxyz[:, 1:])
    assert {"hub", "arms", "rotors"} <= {
        e.rsplit("/", 1)[1] for e in rec.chunks if e.startswith(f"world/{ctrl}/quad/")
    }
    np.testing.assert_allclose(rec.static(f"world/{ctrl}/quad/hub", "Boxes3D:half_sizes"),
                               [[0.05, 0.05, 0.02]])


def test_e_est_only_for_ipd(rec, logs):
    log = logs["ipd"]
    for i, ax in enumerate("xyz"):
        ok = np.isfinite(log.e_est[0, :, i])
        t, v = rec.scalars(f"plots/e_est/{ax}/ipd")
        np.testing.assert_array_equal(t, ns(log.t[ok]))
        np.testing.assert_array_equal(v, log.e_est[0, ok, i])
        _, f = rec.scalars(f"plots/f_hat/{ax}/ipd")
        np.testing.assert_array_equal(f, log.f_hat[0, np.isfinite(log.f_hat[0, :, i]), i])
    assert not [e for e in rec.chunks if e.startswith(("plots/e_est/", "plots/f_hat/"))
                and e.endswith("/pd")]


@pytest.mark.parametrize("ctrl", ["pd", "ipd"])
def test_events(rec, logs, ctrl):
    log = logs[ctrl]
    t, texts = rec.rows(f"events/{ctrl}", "TextLog:text")
    expected = [(e.t_s, f"[{ctrl}] {e.kind}: {e.text}") for e in log.events if e.flight in (-1, 0)]
    if log.status[0].ok:
        expected.append((log.status[0].t_s, f"[{ctrl}] end: {log.status[0].message}"))
    expected.sort(key=lambda x: x[0])
    np.testing.assert_array_equal(t, ns([e[0] for e in expected]))
    assert [x[0] for x in texts] == [e[1] for e in expected]
    assert any("impulse" in x[0] for x in texts)


@pytest.mark.parametrize("ctrl", ["pd", "ipd"])
def test_disturbance_arrow(rec, logs, ctrl):
    log = logs[ctrl]
    t, vec = rec.rows(f"world/{ctrl}/force", "Arrows3D:vectors")
    k = np.flatnonzero(np.any(log.ext_force[0] != 0, axis=1))
    # the arrow while the force acts, then an empty one: gone as soon as it stops
    np.testing.assert_array_equal(t, ns(log.t[[*k, k[-1] + 1]]))
    np.testing.assert_allclose(np.array([r[0] for r in vec]),
                               np.vstack([log.ext_force[0, k], [[0, 0, 0]]])
                               * recording.ARROW_M_PER_N)


def test_static_scene(rec, logs):
    ref = rec.static("world/reference", "LineStrips3D:strips")[0]
    np.testing.assert_allclose(ref, logs["pd"].ref_pos, atol=1e-6)
    assert rec.static("world/floor", "Boxes3D:half_sizes")


def test_properties(rec, logs):
    assert rec.prop("scenario", "name") == ["hover"]
    assert rec.prop("scenario", "seed") == [logs["pd"].scenario.seed]
    assert rec.prop("scenario", "toml") == [scenario.dump(logs["pd"].scenario)]
    assert rec.prop("scenario", "title") == ["hover: pd vs ipd"]
    assert rec.prop("versions", "rerun") == [version("rerun-sdk")]
    assert rec.prop("flight_ipd", "message") == [logs["ipd"].status[0].message]
    assert rec.prop("flight_pd", "params.kp") == list(
        logs["pd"].scenario.controller["pd"].params.kp)
    assert rec.prop("flight_pd", "kind") == ["pd"]
    assert rec.static("__properties", "RecordingInfo:name") == ["hover: pd vs ipd"]


def test_nan_after_the_end_left_out(logs, tmp_path):
    log = logs["ipd"]
    k = 120  # the flight "ends" here
    cut = {}
    for sig in log.signals:
        if not sig.shared and sig.kind == "float":
            v = getattr(log, sig.name).copy()
            v[:, k:] = np.nan
            cut[sig.name] = v
    st = Status("diverged", float(log.t[k]), f"diverged at t = {log.t[k]:.2f} s: test")
    ended = dataclasses.replace(log.with_data(**cut), status=(st,),
                                events=log.events + (Event(st.t_s, 0, st.code, st.message),))
    path = recording.write([ended], tmp_path / "cut.rrd", title="cut")
    r = Recording(path)
    t, v = r.scalars("plots/pos/x/ipd")
    np.testing.assert_array_equal(t, ns(log.t[:k]))
    np.testing.assert_array_equal(v, log.pos[0, :k, 0])
    t, _ = r.rows("world/ipd/quad", "Transform3D:translation")
    assert len(t) == k
    _, texts = r.rows("events/ipd", "TextLog:text")
    _, levels = r.rows("events/ipd", "TextLog:level")
    assert [x[0] for x in texts][-1] == f"[ipd] diverged: {st.message}"
    assert levels[-1] == ["ERROR"]
    assert r.prop("flight_ipd", "status") == ["diverged"]


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
def test_failed_write_leaves_nothing(logs, tmp_path, monkeypatch, exc):
    def fail(*args, **kwargs):
        raise exc

    monkeypatch.setattr(recording, "_events", fail)
    with pytest.raises(type(exc)):
        recording.write([logs["pd"]], tmp_path / "x.rrd", title="x")
    assert list(tmp_path.iterdir()) == []
    # an existing recording is left as it was
    old = tmp_path / "old.rrd"
    old.write_bytes(b"previous")
    with pytest.raises(type(exc)):
        recording.write([logs["pd"]], old, title="x")
    assert [p.name for p in tmp_path.iterdir()] == ["old.rrd"]
    assert old.read_bytes() == b"previous"


def test_same_controller_twice_and_many_flights(tmp_path):
    s = scenario.load("hover", ["duration_s=0.5"])
    batch = sim.fly(s, "pd", n=2, seeds=[1, 2])
    path = recording.write([batch, batch], tmp_path / "two.rrd", title="two")
    r = Recording(path)
    assert "world/pd/quad" in r.chunks and "world/pd_2/quad" in r.chunks
    t, _ = r.scalars("plots/pos/z/pd_2")
    assert len(t) == batch.pos.shape[1]
    assert r.prop("flight_pd", "seed") == [1]


def test_a_full_disk_is_an_oserror_and_leaves_nothing(logs, tmp_path, monkeypatch):
    """The write itself fails midway (ENOSPC): an ordinary OSError, no temporary file left,
    an older recording untouched."""
    def full_disk(self, data):
        with open(self, "wb") as f:
            f.write(data[:1000])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    old = tmp_path / "old.rrd"
    old.write_bytes(b"previous")
    monkeypatch.setattr(Path, "write_bytes", full_disk)
    with pytest.raises(OSError, match="No space left on device"):
        recording.write([logs["pd"]], old, title="x")
    assert [p.name for p in tmp_path.iterdir()] == ["old.rrd"]
    assert old.read_bytes() == b"previous"


def test_measured_position_beside_the_truth(tmp_path, logs):
    """A noisy flight draws its measured position in the position plots; a clean one does not."""
    s = scenario.load("hover", ["duration_s=0.5", "sensors.position.std_m=0.01"])
    noisy = sim.fly(s, "pd")
    r = Recording(recording.write([noisy], tmp_path / "noisy.rrd", title="noisy"))
    for i, ax in enumerate("xyz"):
        t, v = r.scalars(f"plots/pos/{ax}/pd_measured")
        np.testing.assert_array_equal(t, ns(noisy.t))
        np.testing.assert_array_equal(v, noisy.meas_pos[0, :, i])
    clean = Recording(recording.write([sim.fly(scenario.load("hover", ["duration_s=0.5"]), "pd")],
                                      tmp_path / "clean.rrd", title="clean"))
    assert not [e for e in clean.chunks if e.endswith("_measured")]


@pytest.mark.parametrize("ctrl", ["pd", "ipd"])
def test_the_trail_is_the_path_flown_so_far(rec, logs, ctrl):
    """One strip per update, each the path from the start to its time (the 3D view shows the
    latest), at most TRAIL_UPDATES of them."""
    log = logs[ctrl]
    t, strips = rec.rows(f"world/{ctrl}/trail", "LineStrips3D:strips")
    assert 1 < len(t) <= recording.TRAIL_UPDATES
    last = np.array(strips[-1][0])
    np.testing.assert_allclose(last[0], log.pos[0, 0], atol=1e-6)
    np.testing.assert_allclose(last[-1], log.pos[0, -1], atol=1e-6)
    k = int(np.searchsorted(ns(log.t), t[len(t) // 2]))
    np.testing.assert_allclose(np.array(strips[len(t) // 2][0])[-1], log.pos[0, k], atol=1e-6)


def test_overrides_and_a_tuned_variant_are_said(tmp_path):
    """Flown with overrides: the plots' legend names, the 3D labels and the title carry the
    dagger and the note; pd_tuned is drawn in a darker shade of pd's colour."""
    s = scenario.load("hover", ["duration_s=0.3", 'controller.pd_tuned={kind="pd"}'])
    logs = [sim.fly(s, c) for c in ("pd", "pd_tuned")]
    note = "duration_s=0.3"
    r = Recording(recording.write(logs, tmp_path / "n.rrd", title="hover: pd vs pd_tuned",
                                  note=note))
    assert r.prop("scenario", "title") == [f"hover: pd vs pd_tuned (\u2020 flown with {note})"]
    assert r.prop("scenario", "overrides") == [note]
    assert r.static("plots/pos/x/pd", "SeriesLines:names") == ["pd \u2020"]
    assert r.static("world/pd_tuned/quad/hub", "Boxes3D:labels") == ["pd_tuned \u2020"]

    def rgb(entity):
        packed = r.static(entity, "SeriesLines:colors")[0]
        return tuple((packed >> s) & 255 for s in (24, 16, 8))

    pd, tuned = rgb("plots/pos/x/pd"), rgb("plots/pos/x/pd_tuned")
    assert pd == style.COLORS["pd"]
    assert tuned == tuple(round(c * (1 - style.VARIANT_DARKER)) for c in pd)
    plain = Recording(recording.write(logs, tmp_path / "p.rrd", title="t"))
    assert plain.static("plots/pos/x/pd", "SeriesLines:names") == ["pd"]
    assert plain.prop("scenario", "title") == ["t"]
