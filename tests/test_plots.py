import subprocess
import sys

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.flight import sim
from quadmfc.outputs import plots

IMPULSE = "disturbance=[{start_s = 1.0, duration_s = 0.01, force_n = [0.0, 0.0, -100.0]}]"


@pytest.fixture(scope="module")
def square():
    s = scenario.load("square", ["duration_s=3"])
    return [sim.fly(s, "pd"), sim.fly(s, "ipd")]


@pytest.fixture(scope="module")
def hover():
    s = scenario.load("hover", ["duration_s=3", IMPULSE])
    return [sim.fly(s, "pd"), sim.fly(s, "ipd")]


@pytest.fixture(scope="module")
def setpoint():
    s = scenario.load("setpoint", ["duration_s=2"])
    return [sim.fly(s, "pd"), sim.fly(s, "ipd")]


@pytest.fixture(scope="module")
def diverged():
    """pd leaves a 0.5 m ball around the origin on its way to (-1, 1, 2): it ends early."""
    s = scenario.load("setpoint", ["duration_s=3", "limits.max_distance_m=0.5"])
    log = sim.fly(s, "pd")
    assert not log.status[0].ok
    return [log]


def axes_by_key(fig):
    return {ax.get_label(): ax for ax in fig.axes}


def line(ax, label):
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(found) == 1, f"{label!r} in {[ln.get_label() for ln in ax.get_lines()]}"
    return found[0]


def test_panels_per_scenario_kind(square, hover, setpoint):
    assert plots.panels(setpoint) == ["x", "y", "z"]
    assert plots.panels(hover) == ["x", "y", "z", "impulse"]
    assert plots.panels(square) == [
        "x", "y", "z", "xy", "roll_d", "pitch_d", "e_est_x", "e_est_y", "e_est_z",
        "err_x", "err_y", "err_z", "err_norm",
    ]
    # without a controller that estimates F, no e_est panels
    assert plots.panels(square[:1]) == [
        "x", "y", "z", "xy", "roll_d", "pitch_d", "err_x", "err_y", "err_z", "err_norm",
    ]
    # hover's own impulse (t = 10 s) beyond the flown time: no close-up
    short = scenario.load("hover", ["duration_s=1"])
    assert plots.panels([sim.fly(short, "pd")]) == ["x", "y", "z"]


@pytest.mark.parametrize("name", ["square", "hover", "setpoint"])
def test_axes_match_panels_with_units(name, request):
    logs = request.getfixturevalue(name)
    fig = plots.build(logs)
    assert [ax.get_label() for ax in fig.axes] == plots.panels(logs)
    for ax in fig.axes:
        assert "[" in ax.get_xlabel() and "]" in ax.get_xlabel(), ax.get_label()
        assert "[" in ax.get_ylabel() and "]" in ax.get_ylabel(), ax.get_label()
    assert logs[0].scenario.name in fig.get_suptitle()


def test_time_panels_hold_the_logs_samples(square):
    fig = plots.build(square)
    axes = axes_by_key(fig)
    pd, ipd = square
    for log in square:
        for i, key in enumerate("xyz"):
            ln = line(axes[key], log.controller)
            np.testing.assert_array_equal(ln.get_xdata(), log.t)
            np.testing.assert_array_equal(ln.get_ydata(), log.pos[0, :, i])
            np.testing.assert_array_equal(ln.get_ydata(), log.flight(0).pos[0, :, i])
            ref = line(axes[key], "reference")
            np.testing.assert_array_equal(ref.get_ydata(), log.ref_pos[:, i])
            err = line(axes[f"err_{key}"], log.controller)
            np.testing.assert_array_equal(err.get_ydata(), log.error[0, :, i])
        for i, key in enumerate(["roll_d", "pitch_d"]):
            ln = line(axes[key], log.controller)
            np.testing.assert_array_equal(ln.get_ydata(), log.attitude_cmd[0, :, i])
        norm = line(axes["err_norm"], log.controller)
        np.testing.assert_array_equal(norm.get_ydata(), np.linalg.norm(log.error[0], axis=1))
        path = line(axes["xy"], log.controller)
        np.testing.assert_array_equal(path.get_xdata(), log.pos[0, :, 0])
        np.testing.assert_array_equal(path.get_ydata(), log.pos[0, :, 1])
    ref_path = line(axes["xy"], "reference")
    np.testing.assert_array_equal(ref_path.get_xdata(), pd.ref_pos[:, 0])
    np.testing.assert_array_equal(ref_path.get_ydata(), pd.ref_pos[:, 1])
    # e_est only for the controller that has an estimate
    for i, key in enumerate(["e_est_x", "e_est_y", "e_est_z"]):
        assert not pd.has("f_hat") and not pd.has("e_est")
        labels = [ln.get_label() for ln in axes[key].get_lines()]
        assert "pd" not in labels
        np.testing.assert_array_equal(line(axes[key], "ipd").get_ydata(), ipd.e_est[0, :, i])


def test_impulse_close_up(hover):
    fig = plots.build(hover)
    ax = axes_by_key(fig)["impulse"]
    lo, hi = plots.impulse_window(hover)
    assert (lo, hi) == (0.0, pytest.approx(hover[0].t[-1]))
    assert ax.get_xlim() == pytest.approx((lo, hi))
    for log in hover:
        w = (log.t >= lo) & (log.t <= hi)
        ln = line(ax, log.controller)
        np.testing.assert_array_equal(ln.get_xdata(), log.t[w])
        np.testing.assert_array_equal(ln.get_ydata(), log.pos[0, w, 2])
    # the impulse pushes the flights down, visibly
    assert np.nanmin(hover[0].pos[0, hover[0].t > 1.0, 2]) < 0.95


def test_early_end_in_the_legend(diverged):
    log = diverged[0]
    label = plots.label(log)
    assert label.startswith("pd (diverged at t = ")
    fig = plots.build(diverged)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert label in legend
    ln = line(axes_by_key(fig)["x"], label)
    np.testing.assert_array_equal(ln.get_ydata(), log.pos[0, :, 0])  # NaN after the end
    assert np.isnan(ln.get_ydata()[-1])


def test_png_and_svg_written(tmp_path, setpoint, square):
    png = plots.figure(setpoint, tmp_path / "setpoint.png")
    assert png == tmp_path / "setpoint.png"
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 20_000
    svg = plots.figure(square, tmp_path / "out" / "square.SVG")
    text = svg.read_text(encoding="utf-8")
    assert "<svg" in text[:2000] and text.rstrip().endswith("</svg>")
    assert len(text) > 20_000
    # overwrite in place; no temporary file left behind
    plots.figure(setpoint, png)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["out", "setpoint.png", "square.SVG"]


def test_bad_extension(tmp_path, setpoint):
    with pytest.raises(ValueError, match=r"\.png or \.svg"):
        plots.figure(setpoint, tmp_path / "figure.jpg")
    with pytest.raises(ValueError, match="extension"):
        plots.figure(setpoint, tmp_path / "figure")
    assert list(tmp_path.iterdir()) == []


def test_bad_logs(setpoint, square):
    with pytest.raises(ValueError, match="no flight logs"):
        plots.build([])
    with pytest.raises(ValueError, match="different scenarios"):
        plots.build([setpoint[0], square[0]])


def test_import_is_light():
    code = (
        "import sys, quadmfc.outputs.plots, quadmfc.outputs.export; "
        "bad = [m for m in ('matplotlib', 'pyarrow') if m in sys.modules]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_title_says_what_was_flown_and_a_force_is_not_an_impulse():
    s = scenario.load("hover", ["duration_s=3", "disturbance=[{start_s = 1.0, duration_s = 1.0, "
                                "force_n = [0.0, 0.0, -2.5]}]"])
    base = scenario.load("hover")
    fig = plots.build([sim.fly(s, "pd")], ", ".join(scenario.differences(s, base)))
    title = fig.get_suptitle()
    assert "flown with duration_s=3.0" in title and "force_n = [0.0, 0.0, -2.5]" in title
    ax = axes_by_key(fig)["impulse"]
    assert ax.get_title() == "z around the force at t = 1 s"
    assert [ln.get_label() for ln in ax.get_legend().get_lines()] == ["force 2.5 N for 1 s"]
