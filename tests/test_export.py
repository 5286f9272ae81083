import csv
import math

import numpy as np
import pytest

from quadmfc import export, scenario, sim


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
    """Every column built straight from the logs, row = (log, flight, tick)."""
    cols: dict[str, list] = {}

    def put(name, values):
        cols.setdefault(name, []).append(np.asarray(values))

    for log in logs:
        n, k = log.n, len(log.t)
        for i in range(n):
            put("controller", [log.controller] * k)
            put("flight", np.full(k, i))
            put("t_s", log.t)
            for j, a in enumerate("xyz"):
                put(f"{a}_m", log.pos[i, :, j])
                put(f"v{a}_mps", log.vel[i, :, j])
                put(f"a{a}_mps2", log.acc_true[i, :, j])
                put(f"ref_{a}_m", log.ref_pos[:, j])
                put(f"ref_v{a}_mps", log.ref_vel[:, j])
                put(f"ref_a{a}_mps2", log.ref_acc[:, j])
                put(f"err_{a}_m", log.pos[i, :, j] - log.ref_pos[:, j])
                put(f"u_{a}", log.u[i, :, j])
                put(f"fhat_{a}", log.f_hat[i, :, j])
                put(f"e_est_{a}", log.e_est[i, :, j])
                put(f"dist_{a}_n", log.disturbance[:, j])
            for j, q in enumerate(["qw", "qx", "qy", "qz"]):
                put(q, log.quat[i, :, j])
            for j, w in enumerate("pqr"):
                put(f"{w}_radps", log.omega[i, :, j])
            for j, a in enumerate(["roll", "pitch", "yaw"]):
                put(f"{a}_rad", log.euler[i, :, j])
                put(f"{a}_d_rad", log.attitude_cmd[i, :, j])
            put("thrust_cmd_n", log.thrust_cmd[i])
            for r in range(4):
                put(f"rotor{r}_thrust_n", log.rotor_thrust[i, :, r])
                put(f"rotor{r}_speed_radps", log.rotor_speed[i, :, r])
            put("saturated", log.saturated[i])
            put("status", [log.status[i].code] * k)
            put("seed", np.full(k, log.seeds[i]))
            put("payload_mass_kg", np.full(k, log.payload_mass_kg[i]))
            put("scenario", [log.scenario.name] * k)
    return {name: np.concatenate(parts) for name, parts in cols.items()}


def rows(logs) -> int:
    return sum(log.n * len(log.t) for log in logs)


def test_columns_documented():
    names = export.columns()
    assert len(names) == len(set(names))
    assert names[:3] == ["controller", "flight", "t_s"]
    required = (
        ["x_m", "vx_mps", "qw", "roll_rad", "ref_x_m", "ref_vx_mps", "ref_ax_mps2", "err_x_m",
         "thrust_cmd_n", "roll_d_rad", "pitch_d_rad", "yaw_d_rad", "u_x", "u_y", "u_z",
         "rotor0_thrust_n", "rotor3_speed_radps", "fhat_z", "e_est_y", "dist_z_n",
         "saturated", "status"]
    )
    assert set(required) <= set(names)
    for c in export.COLUMNS:
        assert c.doc
        if c.name.endswith("_m"):
            assert c.unit == "m"
        if c.name.endswith("_rad"):
            assert c.unit == "rad"


def test_expected_covers_every_column(logs):
    assert set(expected(logs)) == set(export.columns())


def test_parquet_round_trip(tmp_path, logs):
    import pyarrow.parquet as pq

    path = export.export(logs, tmp_path / "flights.parquet")
    assert path == tmp_path / "flights.parquet"
    table = pq.read_table(path)
    assert table.column_names == export.columns()
    assert table.num_rows == rows(logs) == 2 * 200 + 200
    want = expected(logs)
    for name in export.columns():
        got = table.column(name).to_numpy(zero_copy_only=False)
        np.testing.assert_array_equal(got, want[name], err_msg=name)
    assert table.schema.field("x_m").metadata[b"unit"] == b"m"
    assert table.schema.field("e_est_x").metadata[b"unit"] == b"m/s^2"
    # the early end is there: NaN rows, its status on every row of the flight
    ipd = table.filter(table.column("controller").to_numpy(zero_copy_only=False) == "ipd")
    assert set(ipd.column("status").to_pylist()) == {logs[1].status[0].code}
    assert math.isnan(ipd.column("x_m")[-1].as_py())
    assert list(tmp_path.iterdir()) == [path]


def test_csv_round_trip(tmp_path, logs):
    path = export.export(logs, tmp_path / "sub" / "flights.csv")
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader)
        body = list(reader)
    assert header == export.columns()
    assert len(body) == rows(logs)
    want = expected(logs)
    for j, name in enumerate(header):
        raw = [r[j] for r in body]
        if name in ("controller", "status", "scenario"):
            got = np.array(raw)
        elif name in ("flight", "seed"):
            got = np.array([int(v) for v in raw])
        elif name == "saturated":
            assert set(raw) <= {"true", "false"}
            got = np.array([v == "true" for v in raw])
        else:
            got = np.array([float(v) for v in raw])
        np.testing.assert_array_equal(got, want[name], err_msg=name)
    assert [p.name for p in path.parent.iterdir()] == ["flights.csv"]


def test_overwrites_in_place(tmp_path, logs):
    path = tmp_path / "f.csv"
    path.write_text("old")
    export.export(logs[1:], path)
    assert path.read_text().startswith('"controller"')
    assert [p.name for p in tmp_path.iterdir()] == ["f.csv"]


def test_bad_extension(tmp_path, logs):
    with pytest.raises(ValueError, match=r"\.parquet or \.csv"):
        export.export(logs, tmp_path / "flights.xlsx")
    with pytest.raises(ValueError, match="extension"):
        export.export(logs, tmp_path / "flights")
    with pytest.raises(ValueError, match="no flight logs"):
        export.export([], tmp_path / "flights.csv")
    assert list(tmp_path.iterdir()) == []
