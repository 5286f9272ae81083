"""Minimum snap under hostile segment times: right against theory where it can be solved, one
error naming the key where it cannot (it was a LinAlgError traceback, and 10 ms segments missed
their waypoints by 0.5 m)."""

import subprocess
import sys

import numpy as np
import pytest

from quadmfc.flight import trajectories as tr

POINTS = np.array([[0, 0, 0.05], [0, 0, 1], [2, 0, 1], [2, 2, 1]], dtype=float)


@pytest.mark.parametrize("scale", [1.0, 0.1, 0.01, 1e-3])
def test_a_path_in_scaled_time_meets_its_waypoints_and_its_snap_scales_as_t_to_the_minus_7(
        scale):
    # x(t) -> x(t / k) scales the snap by k^-4, its square's integral over k T by k^-7
    times = np.arange(4.0)
    base = tr.minimum_snap(POINTS, times)
    path = tr.minimum_snap(POINTS, scale * times)
    assert np.abs(path(scale * times)[0] - POINTS).max() < 1e-9
    assert path.snap_integral() == pytest.approx(base.snap_integral() * scale ** -7, rel=1e-6)


def test_a_short_segment_beside_long_ones_meets_its_waypoints():
    # a waypoint 1 cm from the start at 1 m/s: 10 ms, then 1 s segments (missed by 0.47 m)
    times = np.array([0.0, 0.01, 1.01, 2.01])
    path = tr.minimum_snap(POINTS, times)
    assert np.abs(path(times)[0] - POINTS).max() < 1e-6


@pytest.mark.parametrize("key, value", [
    ("mean_speed_mps", "1e308"),            # segments of 1e-308 s: overflow
    ("times_s", "[1e-300, 2e-300]"),        # the same from the times
    ("times_s", "[1e-8, 2.0]"),             # unequal by 1e8: the path missed a waypoint
])
def test_unsolvable_segment_times_are_one_error_naming_the_key(tmp_path, key, value):
    args = ["run", "hover", "--ctrl", "pd", "--no-record", "--json", "out.json",
            "--set", 'reference.kind="minsnap"',
            "--set", "reference.waypoints_m=[[0, 0, 1], [1, 0, 1]]",
            "--set", f"reference.{key}={value}"]
    proc = subprocess.run([sys.executable, "-m", "quadmfc", *args], capture_output=True,
                          text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert key in lines[0] and "minimum-snap" in lines[0]
    assert not (tmp_path / "out.json").exists()  # nothing flown or written
