"""quadmfc tune: CMA-ES lands on a known optimum; the fragment it writes loads and flies."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.studies import tune

Z_STEP = ["start.on_floor=false", "start.position_m=[0, 0, 1]", "disturbance=[]",
          "reference.target_m=[0, 0, 1.2]", "duration_s=6"]
COST = tune.Cost(effort_weight=0.1)  # RMSE against effort: an optimum inside the bounds


@pytest.fixture(scope="module")
def z_step():
    return scenario.load("hover", Z_STEP)


@pytest.mark.slow
def test_tune_lands_on_the_optimum_a_fine_grid_finds(z_step):
    """The PD's z gains on a 0.2 m step: a 14 x 14 grid (one Batch, measured here) against
    CMA-ES with 120 flights per seed. CMA-ES searches continuously, so it must do at least as
    well as the grid (1 %) and land within one grid step of the grid's best."""
    p0 = z_step.controller["pd"].params
    kps, kds = np.geomspace(2.0, 30.0, 14), np.geomspace(1.0, 15.0, 14)
    grid = [dataclasses.replace(p0, kp=(1.5, 1.5, kp), kd=(4.0, 4.0, kd))
            for kp in kps for kd in kds]
    costs = tune.evaluate([z_step], "pd", grid, COST).reshape(len(kps), len(kds))
    i, j = np.unravel_index(np.argmin(costs), costs.shape)
    assert 0 < i < len(kps) - 1 and 0 < j < len(kds) - 1  # inside, not at the bounds
    result = tune.tune([z_step], "pd", 60, ["kp.z", "kd.z"], COST, seed=2)
    assert result.cost <= costs.min() * 1.01
    step = np.log(kps[1] / kps[0])
    assert abs(np.log(result.params.kp[2] / kps[i])) <= step
    assert abs(np.log(result.params.kd[2] / kds[j])) <= np.log(kds[1] / kds[0])
    assert result.params.kp[:2] == (1.5, 1.5)  # the other axes were not searched
    assert len(result.history) == 120 // 6 and result.flights == 1 + 3 * 120


def test_the_same_seed_gives_the_same_result(z_step):
    a = tune.tune([z_step], "pd", 12, ["kp.z"], COST, seed=5)
    b = tune.tune([z_step], "pd", 12, ["kp.z"], COST, seed=5)
    assert a == b and a.cost <= a.start_cost


def test_the_fragment_loads_and_flies(tmp_path):
    args = [f"--set={s}" for s in Z_STEP]
    proc = subprocess.run([sys.executable, "-m", "quadmfc", "tune", "hover", *args, "--ctrl",
                           "ipd", "--param", "kp", "--budget-per-param", "3", "--out", "t.toml",
                           "-q"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    fragment = (tmp_path / "t.toml").read_text()
    assert "[controller.ipd_tuned]" in fragment and 'kind = "ipd"' in fragment
    (tmp_path / "mine.toml").write_text("duration_s = 3.0\n" + fragment)
    s = scenario.load(str(tmp_path / "mine.toml"))
    assert s.controller["ipd_tuned"].params.kp != s.controller["ipd"].params.kp
    ran = subprocess.run([sys.executable, "-m", "quadmfc", "run", "mine.toml", "--ctrl",
                          "ipd_tuned", "--no-record", "-q"], capture_output=True, text=True,
                         cwd=tmp_path, timeout=300)
    assert ran.returncode == 0, ran.stderr


@pytest.mark.parametrize("args, words", [
    (["--param", "kq"], ["--param", "kq", "not a parameter of pd"]),
    (["--param", "kp.w"], ["--param", "kp.w"]),
    (["--budget-per-param", "1"], ["--budget-per-param", "expected at least 2"]),
    (["--ctrl", "lqr"], ["--ctrl", "lqr", "unknown controller"]),
    (["--budget", "600"], ["--budget 600", "--budget-per-param"]),
])
def test_bad_tune_input_is_one_line(tmp_path, args, words):
    base = ["--ctrl", "pd"] if "--ctrl" not in args else []
    proc = subprocess.run([sys.executable, "-m", "quadmfc", "tune", "hover", *base, *args],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    for w in words:
        assert w in line
