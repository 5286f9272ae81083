"""The trajectory library against its mathematics: each derivative against the numerical
derivative of the one above, continuity at the joins, the closed forms (circle, the single
minimum-snap segment), minimum snap's optimality, the CSV file's errors, a Python callable."""

import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from scenario_errors import assert_names_key

import quadmfc
from quadmfc.flight import reference
from quadmfc.flight import trajectories as tr
from quadmfc.scenario import ReferenceSpec
from quadmfc.schema import ConfigError

START = np.array([0.0, 0.0, 0.05])
SQUARE = ((0.0, 0.0, 1.0), (2.0, 0.0, 1.0), (2.0, 2.0, 1.0), (0.0, 2.0, 1.0), (0.0, 0.0, 1.0))
SPECS = {
    "circle": ReferenceSpec(kind="circle", speed_mps=2.0, segment_s=2.0, hold_s=0.5),
    "circle-xz": ReferenceSpec(kind="circle", period_s=4.0, plane="xz", centre_m=(0, 0, 2),
                               phase_deg=30.0, segment_s=2.0, hold_s=0.0, ramp_s=1.0),
    "lemniscate": ReferenceSpec(kind="lemniscate", period_s=3.4, size_m=1.5, segment_s=2.0,
                                hold_s=0.5),
    "minsnap": ReferenceSpec(kind="minsnap", waypoints_m=SQUARE, times_s=(2, 4, 5, 7, 9)),
    "minsnap-speed": ReferenceSpec(kind="minsnap", waypoints_m=SQUARE, mean_speed_mps=1.0),
}
JOINS = {  # the times where pieces meet (minsnap's snap jumps at its two ends, as it says)
    "circle": (2.0, 2.5, 4.5),
    "circle-xz": (2.0, 3.0),
    "lemniscate": (2.0, 2.5, 4.5),
    "minsnap": (2.0, 4.0, 5.0, 7.0),
    "minsnap-speed": (0.95, 2.95, 4.95, 6.95),
}


def derivs(spec, t):
    tj = reference.sample(spec, START, t)
    return np.array([tj.pos, tj.vel, tj.acc, tj.jerk, tj.snap])


@pytest.mark.parametrize("name", SPECS)
def test_each_derivative_is_the_numerical_derivative_of_the_one_above(name):
    h = 1e-5
    t = np.arange(0.0137, 12.0, 0.0137)  # not on the joins (nor within h of one)
    centre, plus, minus = derivs(SPECS[name], t), derivs(SPECS[name], t + h), \
        derivs(SPECS[name], t - h)
    numeric = (plus - minus) / (2 * h)
    for m in range(4):
        scale = np.abs(centre[m + 1]).max()
        assert scale > 0
        # the central difference's error is h^2 / 6 times the next derivative: tiny
        np.testing.assert_allclose(numeric[m], centre[m + 1], atol=1e-5 * scale + 1e-9,
                                   err_msg=f"{name}: derivative {m + 1}")


@pytest.mark.parametrize("name", SPECS)
def test_position_to_snap_are_continuous_at_the_joins(name):
    for tj in JOINS[name]:
        before, after = derivs(SPECS[name], np.array([tj - 1e-9])), \
            derivs(SPECS[name], np.array([tj + 1e-9]))
        whole = derivs(SPECS[name], np.linspace(0, 12, 600))
        for m in range(5):
            scale = np.abs(whole[m]).max() + 1e-12
            # a jump would be of the order of the derivative itself; 1e-9 s moves it by 1e-7
            assert np.abs(after[m] - before[m]).max() < 1e-6 * scale, (name, tj, m)


def test_the_shapes_start_at_rest_from_the_start():
    for name, spec in SPECS.items():
        d = derivs(spec, np.array([0.0]))
        np.testing.assert_allclose(d[0, 0], START, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(d[1:4, 0], 0.0, atol=1e-12, err_msg=name)


def test_the_circle_once_ramped_in_is_the_circle():
    spec = SPECS["circle"]  # 1 m, 2 m/s: omega 2 rad/s
    t = np.linspace(5.0, 12.0, 300)  # after the move (2 s), the hold (0.5 s), the ramp (2 s)
    pos, vel, acc, jerk, snap = derivs(spec, t)
    r = pos - np.array(spec.centre_m)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(r[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(vel, axis=1), 2.0, rtol=1e-12)
    np.testing.assert_allclose(acc, -4.0 * r, atol=1e-10)  # v^2 / R, towards the centre
    np.testing.assert_allclose(jerk, -4.0 * vel, atol=1e-10)
    np.testing.assert_allclose(snap, 16.0 * r, atol=1e-9)
    # the ramp's phase: theta = omega (t - t0 - ramp / 2) after it
    theta = 2.0 * (t - 2.5 - 1.0)
    np.testing.assert_allclose(r[:, 0], np.cos(theta), atol=1e-12)


def test_the_lemniscate_is_gerono_s_figure_eight_with_its_period():
    spec = SPECS["lemniscate"]
    t = np.linspace(6.0, 9.0, 200)
    pos = derivs(spec, t)[0] - np.array(spec.centre_m)
    later = derivs(spec, t + spec.period_s)[0] - np.array(spec.centre_m)
    np.testing.assert_allclose(later, pos, atol=1e-9)
    a = spec.size_m  # y = x cos(theta) = +-x sqrt(1 - (x/a)^2)
    np.testing.assert_allclose(pos[:, 1] ** 2, pos[:, 0] ** 2 * (1 - (pos[:, 0] / a) ** 2),
                               atol=1e-9)


def test_a_single_minimum_snap_segment_is_the_rest_to_rest_septic():
    a, b = np.array([0.0, 0.0, 0.0]), np.array([1.0, -2.0, 0.5])
    poly = tr.minimum_snap(np.array([a, b]), np.array([0.0, 3.0]))
    t = np.linspace(0, 3, 50)
    tau = t / 3
    s = 35 * tau**4 - 84 * tau**5 + 70 * tau**6 - 20 * tau**7
    np.testing.assert_allclose(poly(t)[0], a + s[:, None] * (b - a), atol=1e-10)


def _derivative_at(poly, i, tau, m):
    c = np.polynomial.polynomial.polyder(poly.coef[i], m)
    return np.polynomial.polynomial.polyval(tau, c) / np.diff(poly.times)[i] ** m


@pytest.mark.parametrize("times", [(0, 2, 4, 5, 7, 9), (0, 1, 3, 6, 7, 8)])
def test_minimum_snap_leaves_the_waypoints_free_and_is_optimal(times):
    points = np.vstack([START, SQUARE])
    free = tr.minimum_snap(points, np.array(times, dtype=float))
    stop = tr.minimum_snap(points, np.array(times, dtype=float), stop=True)
    assert free.snap_integral() <= stop.snap_integral()
    assert free.snap_integral() < 0.9 * stop.snap_integral()  # the stops cost snap
    # free: it does not stop at the interior waypoints, and passes through them
    v = free(np.array(times[1:-1], dtype=float))
    assert np.linalg.norm(v[1], axis=1).min() > 0.05
    np.testing.assert_allclose(v[0], points[1:-1], atol=1e-9)
    # optimality (Euler-Lagrange) makes the 5th and 6th derivatives continuous at the joins,
    # which are not imposed; the stop-at-waypoint solution's are not
    for i in range(len(times) - 2):
        for m in (5, 6):
            scale = max(abs(_derivative_at(free, j, x, m)).max() for j in range(5) for x in (0, 1))
            jump = _derivative_at(free, i, 1.0, m) - _derivative_at(free, i + 1, 0.0, m)
            assert np.abs(jump).max() < 1e-6 * scale, (i, m)
            stop_jump = _derivative_at(stop, i, 1.0, m) - _derivative_at(stop, i + 1, 0.0, m)
            assert np.abs(stop_jump).max() > 1e-3 * scale


def test_tangent_yaw_follows_the_direction_of_travel():
    spec = replace(SPECS["circle"], yaw="tangent")
    t = np.linspace(0.0, 10.0, 1001)
    tj = reference.sample(spec, START, t)
    moving = np.hypot(tj.vel[:, 0], tj.vel[:, 1]) > 1e-3
    expected = np.arctan2(tj.vel[moving, 1], tj.vel[moving, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (tj.yaw[moving] - expected))), 0.0,
                               atol=1e-12)
    assert np.all(np.abs(tj.yaw) <= math.pi)
    fixed = reference.sample(replace(spec, yaw="fixed", yaw_deg=30.0), START, t)
    np.testing.assert_array_equal(fixed.yaw, math.radians(30.0))


# -- CSV ------------------------------------------------------------------------------------------

def _scenario(tmp_path, rows: str, extra: str = ""):
    (tmp_path / "path.csv").write_text(rows)
    f = tmp_path / "fromcsv.toml"
    f.write_text(f'duration_s = 2.0\n[reference]\nkind = "csv"\nfile = "path.csv"\n{extra}')
    return f


def test_a_csv_file_is_fitted_with_its_derivatives(tmp_path):
    t = np.arange(0.0, 10.0, 0.01)
    w = 2 * math.pi * 0.2  # 0.2 Hz, far below the fit's 2 Hz
    rows = "t,x,y,z\n" + "".join(f"{a:.2f},{math.sin(w * a)!r},0,1\n" for a in t)
    s = quadmfc.load(str(_scenario(tmp_path, rows)))
    assert s.reference.file == str(tmp_path / "path.csv")  # relative to the scenario file
    inner = np.linspace(2.0, 8.0, 200)
    got = derivs(s.reference, inner)
    for m in range(4):
        exact = w**m * np.sin(w * inner + m * math.pi / 2)
        np.testing.assert_allclose(got[m, :, 0], exact, atol=2e-3 * w**m, err_msg=str(m))


def test_the_csv_fit_is_a_low_pass_of_its_stated_frequency(tmp_path):
    t = np.arange(0.0, 8.0, 0.02)
    for f, gain in ((0.5, 1.0), (8.0, 0.0)):  # far below and far above smoothing_hz = 2
        x = np.sin(2 * math.pi * f * t)
        fit = tr.smoothing_fit(t, np.stack([x, 0 * x, 0 * x], 1), 2.0)(t[100:300])[0, :, 0]
        amplitude = np.sqrt(2 * np.mean(fit**2))
        assert abs(amplitude - gain) < 0.02, (f, amplitude)


GOOD = "".join(f"{i * 0.5},{i * 0.1},0,1\n" for i in range(8))


@pytest.mark.parametrize("rows, where, says", [
    (GOOD.replace("1.5,0.30000000000000004", "0.2,0.3"), "row 4", "not after the previous"),
    (GOOD.replace("1.0,0.2,0,1", "1.0,nan,0,1"), "row 3", "finite"),
    ("".join(f"{i},0,0,1\n" for i in range(3)), "", "got 3 rows, expected at least 6"),
    (GOOD.replace("1.0,0.2,0,1", "1.0,0.2,0"), "row 3", "columns"),
    (GOOD.replace("1.0,0.2,0,1", "1.0,zero,0,1"), "row 3", "expected numbers"),
])
def test_csv_errors_name_the_file_and_row(tmp_path, rows, where, says):
    f = _scenario(tmp_path, rows)
    with pytest.raises(ConfigError) as err:
        quadmfc.load(str(f))
    text = str(err.value)
    assert "\n" not in text and str(tmp_path / "path.csv") in text and says in text
    assert f"path.csv: {where}:" in text if where else "path.csv: got" in text
    proc = subprocess.run([sys.executable, "-m", "quadmfc", "run", str(f), "--no-record"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=60) \
        if where == "row 4" else None
    if proc is not None:  # the command line: exit 2, one line, nothing written
        assert proc.returncode == 2
        assert len(proc.stderr.strip().splitlines()) == 1 and "row 4" in proc.stderr
        assert sorted(p.name for p in tmp_path.iterdir()) == ["fromcsv.toml", "path.csv"]


def test_a_csv_file_too_long_for_its_smoothing_says_the_highest_it_allows(tmp_path):
    rows = "".join(f"{i * 0.25},0,0,1\n" for i in range(2400))  # 599.75 s: 2399 at 1 Hz
    f = _scenario(tmp_path, rows, "smoothing_hz = 1.0\n")
    with pytest.raises(ConfigError, match=r"reference.smoothing_hz: got 1, expected at most "
                                          r"0.834 Hz") as err:
        quadmfc.load(str(f))
    assert "\n" not in str(err.value)
    assert quadmfc.load(str(f), ["reference.smoothing_hz=0.8"]).reference.smoothing_hz == 0.8


@pytest.mark.parametrize("table, key", [
    ('kind = "circle"', "reference.period_s"),  # neither period nor speed
    ('kind = "circle"\nperiod_s = 2.0\nspeed_mps = 1.0', "reference.period_s"),  # both
    ('kind = "lemniscate"', "reference.period_s"),
    ('kind = "minsnap"\nwaypoints_m = [[0, 0, 1]]', "reference.times_s"),
    ('kind = "minsnap"\nwaypoints_m = [[0, 0, 1], [1, 0, 1]]\ntimes_s = [2.0, 1.0]',
     "reference.times_s"),
    ('kind = "minsnap"\nwaypoints_m = [[0, 0, 1]]\ntimes_s = [2.0, 3.0]', "reference.times_s"),
    ('kind = "csv"', "reference.file"),
    ('kind = "minsnap"\nmean_speed_mps = 1.0\nwaypoints_m = ['
     + ", ".join(["[0, 0, 1]"] * 101) + "]", "reference.waypoints_m"),
    ('kind = "callable"\nfunction = "callable:f"', "reference.kind"),
    ('kind = "circle"\nspeed_mps = 1.0\nramp_s = 0', "reference.ramp_s"),
    ('kind = "circle"\nspeed_mps = nan', "reference.speed_mps"),
    ('kind = "circle"\nspeed_mps = 1.0\nplane = "xx"', "reference.plane"),
])
def test_bad_reference_tables_are_one_line_errors_naming_the_key(tmp_path, table, key):
    assert_names_key(tmp_path, f"[reference]\n{table}\n", key)


# -- a Python function ----------------------------------------------------------------------------

def lissajous(t):
    pos = np.stack([np.sin(t), np.sin(2 * t) / 2, 1 + 0 * t], 1)
    vel = np.stack([np.cos(t), np.cos(2 * t), 0 * t], 1)
    acc = np.stack([-np.sin(t), -2 * np.sin(2 * t), 0 * t], 1)
    return pos, vel, acc


def test_a_callable_reference_flies_and_is_recorded_by_its_qualname():
    s = quadmfc.with_reference(quadmfc.load("hover", ["duration_s=0.3"]), lissajous)
    log = quadmfc.fly(s, "pd", n=2)
    p, v, a = lissajous(log.t)
    np.testing.assert_array_equal(log.ref_pos, p)
    np.testing.assert_array_equal(log.ref_acc, a)
    text = quadmfc.scenario.dump(log.scenario)
    assert 'function = "callable:lissajous"' in text and 'kind = "callable"' in text
    # the file says what flew, and cannot be flown again without the function
    with pytest.raises(ConfigError, match="from Python"):
        quadmfc.scenario.parse(text.encode(), __import__("pathlib").Path("out.toml"))


@pytest.mark.parametrize("fn, says", [
    (42, "expected a function"),
    (lambda t: (t, t, t), "expected finite numbers of shape"),
    (lambda t: lissajous(t)[:2], "returned 2 arrays"),
    (lambda t: 1 / 0, "raised ZeroDivisionError"),
    (lambda t: tuple(x * np.nan for x in lissajous(t)), "finite"),
])
def test_a_bad_callable_is_a_one_line_error(fn, says):
    with pytest.raises(ConfigError, match=says) as err:
        quadmfc.with_reference(quadmfc.load("hover"), fn)
    assert "\n" not in str(err.value)
