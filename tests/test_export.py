import csv
import math

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.outputs import export


@pytest.fixture(scope="module")
def logs():
    """pd: two flights with different payloads and noise seeds; ipd: a flight that ends early
    (it leaves a 0.5 m ball around the origin on its way to (-1, 1, 2))."""
    s = scenario.load("setpoint", ["duration_s=2", "noise.position_std_m=0.001"])
    pd = sim.fly(s, "pd", n=2, seeds=[3, 4], payload_mass_kg=[0.0, 0.1])
    early = scenario.load("setpoint", ["duration_s=2", "limits.max_distance_m=0.5"])
    ipd = sim.fly(early, "ipd")
    assert pd.n == 2 and all(st.ok for st in pd.status)
    assert not ipd.status[0].ok and np.isnan(ipd.pos[0, -1]).all()
    return [pd, ipd]


def expected(logs) -> dict[str, np.ndarray]:
    """Every column built straight from the logs by hand, row = (log, flight, tick)."""
    cols: dict[str, list] = {}

    def put(name, values):
        cols.setdefault(name, []).append(np.asarray(values))

    def vec(prefix, labels, values, unit):
        for j, a in enumerate(labels):
            put(f"{prefix}_{a}{unit}", values[..., j])

    for log in logs:
        n, k = log.n, len(log.t)
        for i in range(n):
            put("controller", [log.controller] * k)
            put("kind", [log.kind] * k)
            put("flight", np.full(k, i))
            put("t_s", log.t)
            vec("ref_pos", "xyz", log.ref_pos, "_m")
            vec("ref_vel", "xyz", log.ref_vel, "_mps")
            vec("ref_acc", "xyz", log.ref_acc, "_mps2")
            vec("pos", "xyz", log.pos[i], "_m")
            vec("vel", "xyz", log.vel[i], "_mps")
            vec("quat", "wxyz", log.quat[i], "")
            vec("euler", ["roll", "pitch", "yaw"], log.euler[i], "_rad")
            vec("omega", "pqr", log.omega[i], "_radps")
            vec("acc", "xyz", log.acc[i], "_mps2")
            vec("meas_pos", "xyz", log.meas_pos[i], "_m")
            vec("meas_vel", "xyz", log.meas_vel[i], "_mps")
            vec("specific_force", "xyz", log.specific_force[i], "_mps2")
            vec("meas_quat", "wxyz", log.meas_quat[i], "")
            vec("meas_euler", ["roll", "pitch", "yaw"], log.meas_euler[i], "_rad")
            vec("meas_omega", "pqr", log.meas_omega[i], "_radps")
            vec("meas_specific_force", "xyz", log.meas_specific_force[i], "_mps2")
            put("thrust_cmd_n", log.thrust_cmd[i])
            vec("attitude_cmd", ["roll", "pitch", "yaw"], log.attitude_cmd[i], "_rad")
            vec("accel_cmd", "xyz", log.accel_cmd[i], "_mps2")
            vec("rotor_thrust", "0123", log.rotor_thrust[i], "_n")
            vec("ext_force", "xyz", log.ext_force[i], "_n")
            put("saturated", log.saturated[i])
            vec("wind", "xyz", log.wind[i], "_mps")
            none = np.full((k, 3), np.nan)
            vec("f_hat", "xyz", log.f_hat[i] if log.has("f_hat") else none, "_mps2")
            vec("f_input", "xyz", log.f_input[i] if log.has("f_input") else none, "_mps2")
            vec("error", "xyz", log.pos[i] - log.ref_pos, "_m")
            vec("rotor_speed", "0123", np.sqrt(log.rotor_thrust[i] / 8.54858e-6), "_radps")
            vec("e_est", "xyz", log.e_est[i] if log.has("e_est") else none, "_mps2")
            put("status", [log.status[i].code] * k)
            put("seed", np.full(k, log.seeds[i]))
            put("payload_mass_kg", np.full(k, log.payload_mass_kg[i]))
            put("scenario", [log.scenario.name] * k)
    return {name: np.concatenate(parts) for name, parts in cols.items()}


def rows(logs) -> int:
    return sum(log.n * len(log.t) for log in logs)


def test_columns_documented(logs):
    names = export.columns(logs)
    assert len(names) == len(set(names))
    assert names[:4] == ["controller", "kind", "flight", "t_s"]
    for c in export.described(logs):
        assert c.doc
        if c.name.endswith("_m"):
            assert c.unit == "m"
        if c.name.endswith("_rad"):
            assert c.unit == "rad"
        if c.name.endswith("_mps2"):
            assert c.unit == "m/s^2"


def test_expected_covers_every_column(logs):
    assert set(expected(logs)) == set(export.columns(logs))


def test_parquet_round_trip(tmp_path, logs):
    import pyarrow.parquet as pq

    path = export.export(logs, tmp_path / "flights.parquet")
    assert path == tmp_path / "flights.parquet"
    table = pq.read_table(path)
    assert table.column_names == export.columns(logs)
    assert table.num_rows == rows(logs) == 2 * 200 + 200
    want = expected(logs)
    for name in export.columns(logs):
        got = table.column(name).to_numpy(zero_copy_only=False)
        np.testing.assert_array_equal(got, want[name], err_msg=name)
    assert table.schema.field("pos_x_m").metadata[b"unit"] == b"m"
    assert table.schema.field("e_est_x_mps2").metadata[b"unit"] == b"m/s^2"
    # the early end is there: NaN rows, its status on every row of the flight
    ipd = table.filter(table.column("controller").to_numpy(zero_copy_only=False) == "ipd")
    assert set(ipd.column("status").to_pylist()) == {logs[1].status[0].code}
    assert math.isnan(ipd.column("pos_x_m")[-1].as_py())
    assert list(tmp_path.iterdir()) == [path]


def test_csv_round_trip(tmp_path, logs):
    path = export.export(logs, tmp_path / "sub" / "flights.csv")
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader)
        body = list(reader)
    assert header == export.columns(logs)
    assert len(body) == rows(logs)
    want = expected(logs)
    for j, name in enumerate(header):
        raw = [r[j] for r in body]
        if name in ("controller", "kind", "status", "scenario"):
            got = np.array(raw)
        elif name in ("flight", "seed"):
            got = np.array([int(v) for v in raw])
        elif name == "saturated":
            assert set(raw) <= {"true", "false"}
            got = np.array([v == "true" for v in raw])
        else:
            got = np.array([float(v) for v in raw])
        np.testing.assert_array_equal(got, want[name], err_msg=name)
    # and its metadata beside it (tests/test_outputs_provenance.py reads it)
    assert sorted(p.name for p in path.parent.iterdir()) == ["flights.csv", "flights.csv.json"]


def test_overwrites_in_place(tmp_path, logs):
    path = tmp_path / "f.csv"
    path.write_text("old")
    export.export(logs[1:], path)
    assert path.read_text().startswith('"controller"')
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.csv", "f.csv.json"]


def test_bad_extension(tmp_path, logs):
    with pytest.raises(ValueError, match=r"\.parquet or \.csv"):
        export.export(logs, tmp_path / "flights.xlsx")
    with pytest.raises(ValueError, match="extension"):
        export.export(logs, tmp_path / "flights")
    with pytest.raises(ValueError, match="no flight logs"):
        export.export([], tmp_path / "flights.csv")
    assert list(tmp_path.iterdir()) == []
