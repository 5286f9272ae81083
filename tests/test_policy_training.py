"""examples/train_policy.py, short (when the rl extra is installed): it trains, shows its
progress, and exports a residual policy (on the PD) that the numpy-only kind ``policy`` loads
and flies."""

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_a_short_training_exports_a_policy_that_flies(tmp_path):
    import dataclasses
    from types import MappingProxyType

    import quadmfc
    from quadmfc.controllers import policy
    from quadmfc.schema import Variant

    out = tmp_path / "p.npz"
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "train_policy.py"),
                           "--steps", "64", "--critic-rollouts", "0", "--per-task", "1",
                           "--seed", "3", "--out", str(out)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "steps/s" in proc.stdout and f"exported {out}" in proc.stdout
    made = policy.provenance(str(out))
    assert made["seed"] == 3 and "--seed 3" in made["command"] and made["steps"] > 0
    assert {"quadmfc", "mujoco", "numpy", "torch", "stable_baselines3"} <= set(made["versions"])
    assert "residual" in made["algorithm"] and policy.load(str(out)).base == "pd"
    s = quadmfc.load("hover", ["duration_s=0.5"])
    table = {**s.controller, "mine": Variant("policy", policy.PolicyParams(file=str(out)))}
    log = quadmfc.fly(dataclasses.replace(s, controller=MappingProxyType(table)), "mine")
    assert log.pos.shape == (1, 50, 3)


@pytest.mark.slow
def test_a_short_random_search_exports_the_pd_alone_then_a_step(tmp_path):
    """--algorithm ars, one iteration: iteration 0 is the PD (zero weights, exported first),
    then one step on the perturbations; both files load, the correction linear, on the PD."""
    import numpy as np

    from quadmfc.controllers import policy

    out = tmp_path / "a.npz"
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "train_policy.py"),
                           "--algorithm", "ars", "--directions", "1", "--top", "1",
                           "--iterations", "1", "--seed", "4", "--out", str(out)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "the PD alone: training score" in proc.stdout and "iteration    1" in proc.stdout
    for path in (out, tmp_path / "a-last.npz"):
        policy.load.cache_clear()
        mlp = policy.load(str(path))
        assert mlp.base == "pd" and len(mlp.weights) == 1 and not mlp.weights[0][:, 3].any()
        assert "random search" in policy.provenance(str(path))["algorithm"]
    assert np.any(policy.load(str(tmp_path / "a-last.npz")).weights[0])  # it stepped
