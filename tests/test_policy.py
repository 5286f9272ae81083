"""The controller kind ``policy``: its MLP is the matrix product it stands for, row by row alike
whatever the batch; a linear policy that encodes the PD law obeys the whole controller contract
and flies as that law predicts; a bad file is one line naming it (exit 2 from the CLI)."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from quadmfc import controllers
from quadmfc.controllers import policy
from quadmfc.flight.vehicle import G
from quadmfc.schema import ConfigError
from quadmfc.testing import check_contract

D = policy.BASE_SIZE + 4
TILT = np.deg2rad(30.0)
KP, KD = np.array([1.5, 1.5, 3.0]), np.array([4.0, 4.0, 2.4])


def write(path: Path, layers, acts, **changes) -> Path:
    """A policy file of ``layers`` [(W (in, out), b (out,)), ...]."""
    arrays = {f"W{i}": w for i, (w, _) in enumerate(layers)}
    arrays |= {f"b{i}": b for i, (_, b) in enumerate(layers)}
    data = dict(format="quadmfc-policy", layout_version=policy.LAYOUT_VERSION, mode="attitude",
                lookahead=0, n_layers=len(layers), activations=np.array(acts),
                obs_mean=np.zeros(D), obs_var=np.ones(D), obs_clip=1e6, obs_eps=0.0,
                provenance=json.dumps({"command": "test"}), **arrays)
    data.update(changes)
    np.savez(path, **{k: v for k, v in data.items() if v is not None})
    return path


def pd_policy(path: Path) -> Path:
    """The PD law u = -(kp e + kd e') as a linear policy (yaw 0): a0 = u_z / g, pitch
    a2 tilt = u_x / g, roll a1 tilt = -u_y / g (quadmfc.controllers.common's small-angle map)."""
    w = np.zeros((D, 4))
    for axis, (col, sign) in enumerate(((2, 1.0 / TILT), (1, -1.0 / TILT), (0, 1.0))):
        w[axis, col] = -KP[axis] * sign / G
        w[3 + axis, col] = -KD[axis] * sign / G
    return write(path, [(w, np.zeros(4))], ["identity"])


@pytest.fixture
def pd_file(tmp_path):
    return str(pd_policy(tmp_path / "pd.npz"))


@pytest.mark.parametrize("n", [1, 3, 1024])
def test_the_mlp_is_its_matrix_product_and_a_row_is_the_same_alone(tmp_path, n):
    rng = np.random.default_rng(n)
    layers = [(rng.normal(size=(D, 16)), rng.normal(size=16)),
              (rng.normal(size=(16, 4)) / 4, rng.normal(size=4) / 4)]
    mlp = policy.load(str(write(tmp_path / "r.npz", layers, ["tanh", "identity"])))
    obs = rng.normal(size=(n, D))
    got = mlp.act(obs)
    want = np.clip(np.tanh(obs @ layers[0][0] + layers[0][1]) @ layers[1][0] + layers[1][1],
                   -1, 1)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    for i in {0, n // 2, n - 1}:
        np.testing.assert_array_equal(mlp.act(obs[i:i + 1])[0], got[i])


def test_the_action_maps_to_the_documented_command():
    a = np.array([[0.5, 0.3, -0.4, 0.1], [-1.0, 1.0, 1.0, 0.0]])
    cmd = policy.attitude_command(a, 0.716, TILT, 0.2)
    np.testing.assert_allclose(cmd.thrust, [0.716 * G * 1.5, 0.0])
    np.testing.assert_allclose(cmd.attitude[0], [0.3 * TILT, -0.4 * TILT, 0.2 + 0.1 * np.pi])
    np.testing.assert_allclose(cmd.attitude[1, :2], [TILT / np.sqrt(2)] * 2)  # the disc
    # level with the hover thrust: no acceleration; tilted: g tan(tilt) sideways at T cos = m g
    level = policy.attitude_command(np.zeros((1, 4)), 0.716, TILT, 0.0)
    np.testing.assert_allclose(level.acceleration, 0.0, atol=1e-12)


def test_a_linear_pd_policy_obeys_the_whole_contract(pd_file, monkeypatch):
    import quadmfc.resources

    # the default file ("ars") is the PD policy here
    monkeypatch.setattr(quadmfc.resources, "policy_path", lambda name: Path(pd_file))
    check_contract("policy")


def test_a_linear_pd_policy_holds_its_set_point_where_theory_says(pd_file):
    """The PD law with the nominal mass: a payload m_p sags z by m_p g / (m_nom kp_z) (the
    thrust is m_nom (g + u_z) here, without the tilt factor: level at rest)."""
    import dataclasses
    from types import MappingProxyType

    import quadmfc
    from quadmfc.schema import Variant

    s = quadmfc.load("hover", ["start.on_floor=false", "start.position_m=[0,0,1]",
                               "disturbance=[]", "duration_s=10"])
    table = {**s.controller, "lin": Variant("policy", policy.PolicyParams(file=pd_file,
                                                                          trim=False))}
    s = dataclasses.replace(s, controller=MappingProxyType(table))
    log = quadmfc.fly(s, "lin", n=2, payload_mass_kg=[0.0, 0.1])
    assert all(st.ok for st in log.status)
    m_nom = s.limits.nominal_mass_kg
    sag = log.pos[:, -1, 2] - 1.0
    want = -((log.vehicle.mass_kg + np.array([0.0, 0.1])) / m_nom - 1) * G / KP[2]
    np.testing.assert_allclose(sag, want, atol=2e-4)


BAD_FILES = [
    (dict(format="other"), "format"),
    (dict(layout_version=2), "layout_version"),
    (dict(obs_mean=None), "obs_mean"),
    (dict(obs_mean=np.zeros(D + 1)), "W0"),
    (dict(W0=np.full((D, 4), np.nan)), "finite"),
    (dict(activations=np.array(["softmax"])), "activations"),
    (dict(mode="rotors"), "mode"),
    (dict(obs_var=np.array([{}] * D, dtype=object)), "cannot read"),  # a pickle: refused
    (dict(W0=np.float64(1.0)), "W0"),  # a number where a matrix should be
    (dict(n_layers="two"), "not of its type"),
    (dict(base="lee"), "base"),
    (dict(base="pd", base_kp=np.array([1.0, np.nan, 1.0])), "base_kp"),
    (dict(base="pd", base_kd=np.array([1.0, 1.0])), "base_kd"),
    (dict(base="pd", residual_scale=0.0), "residual_scale"),
    (dict(base="pd", residual_scale=np.inf), "residual_scale"),
    (dict(base="pd", residual_scale="big"), "not of its type"),
]


@pytest.mark.parametrize(("change", "named"), BAD_FILES)
def test_a_bad_policy_file_is_one_line_naming_it(tmp_path, change, named):
    path = write(tmp_path / "bad.npz", [(np.zeros((D, 4)), np.zeros(4))], ["identity"],
                 **change)
    with pytest.raises(ConfigError) as err:
        policy.load(str(path))
    assert named in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("where", ["missing.npz", ".", "/dev/null"])
def test_an_unreadable_policy_file_is_one_line_naming_it(where):
    with pytest.raises(ConfigError, match="cannot read"):
        policy.load(where)


@pytest.mark.parametrize("file", ["missing.npz", "."])
def test_the_cli_refuses_a_bad_policy_file_with_exit_2(file):
    from typer.testing import CliRunner

    from quadmfc.cli import app

    result = CliRunner().invoke(app, [
        "compare", "hover", "--ctrl", "mine", "--set", "controller.mine.kind=policy",
        "--set", f"controller.mine.file={file}", "--set", "duration_s=0.1", "--no-record"])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "controller.mine.file" in lines[0]


def test_the_pd_base_action_is_the_pd_controllers_command():
    """pd_action mapped by attitude_command is what the PD controller commands (eq. 11's
    thrust at the measured tilt, the tilt at the measured yaw), on random states."""
    from quadmfc.contracts import Measurement, Reference, Setup
    from quadmfc.controllers.pd import PD, PDParams
    from quadmfc.flight.attitude import quat_from_euler

    rng = np.random.default_rng(7)
    n, mass = 64, 0.716
    euler = rng.uniform(-0.3, 0.3, (n, 3)) * [1, 1, 10]
    quat = quat_from_euler(euler)
    pos, vel = rng.normal(0, 0.3, (n, 3)), rng.normal(0, 0.3, (n, 3))
    ref = Reference(np.zeros(3), np.array([0.2, -0.1, 0.0]), np.zeros(3), 0.0)
    meas = Measurement(t=0.0, pos=pos, vel=vel, euler=euler, quat=quat,
                       omega=np.zeros((n, 3)), specific_force=np.zeros((n, 3)))
    setup = Setup(n=n, dt=0.01, attitude_dt=0.002, nominal_mass_kg=mass,
                  inertia_kgm2=(0.007, 0.007, 0.012), tilt_max_rad=TILT, thrust_max_n=1e3)
    want = PD(PDParams(), setup).update(meas, ref)
    obs = policy.observation(pos, vel, quat, np.zeros((n, 3)), ref, [], np.zeros((n, 4)))
    got = policy.attitude_command(policy.pd_action(obs, KP, KD, TILT), mass, TILT, 0.0)
    inside = want.thrust < 2 * mass * G  # the action's thrust range is [0, 2 m g]
    assert inside.sum() > n // 2
    np.testing.assert_allclose(got.thrust[inside], want.thrust[inside], rtol=1e-12)
    np.testing.assert_allclose(got.attitude, want.attitude, atol=1e-12)


def test_a_residual_policy_with_no_correction_flies_as_the_pd(tmp_path):
    """Zero weights on the PD's law at its gains: the PD's flight, to round-off."""
    import quadmfc

    path = write(tmp_path / "zero.npz", [(np.zeros((D, 4)), np.zeros(4))], ["identity"],
                 base="pd", base_kp=KP, base_kd=KD, residual_scale=0.25)
    s = quadmfc.with_controller(quadmfc.load("square", ["duration_s=8"]), "zero",
                                kind="policy", file=str(path))
    pd, zero = quadmfc.fly(s, "pd"), quadmfc.fly(s, "zero")
    np.testing.assert_allclose(zero.pos, pd.pos, rtol=0, atol=1e-9)
    assert policy.describe(str(path)) == "the PD plus a learned correction"


def test_the_shipped_policy_tracks_the_square_better_than_the_pd():
    """It is a correction on the PD (every surface says so), flies the square to its end and
    tracks it closer than the PD at its stated gains."""
    import quadmfc

    assert policy.load("ars").base == "pd"
    assert policy.describe("ars").startswith("the PD plus a correction learned by ")
    assert "residual policy" in policy.provenance("ars")["algorithm"]
    s = quadmfc.load("square")
    pd, ars = quadmfc.fly(s, "pd"), quadmfc.fly(s, "ars")
    assert ars.status[0].ok, ars.status[0].message
    assert quadmfc.evaluate(ars)["rmse"]["3d"] < quadmfc.evaluate(pd)["rmse"]["3d"]


def test_policy_is_a_built_in_kind_whose_instance_is_ars():
    assert "policy" in controllers.BUILTIN and controllers.INSTANCE["policy"] == "ars"


def test_the_shipped_policy_says_how_it_was_trained():
    made = policy.provenance("ars")
    assert made["command"].startswith("python examples/train_policy.py")
    assert {"seed", "steps", "minutes", "selected", "tasks", "algorithm"} <= set(made)
    # random search is numpy only: no torch, no stable-baselines3 in its versions
    assert {"quadmfc", "mujoco", "numpy"} <= set(made["versions"])
    assert f"--seed {made['seed']}" in made["command"] or made["seed"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hover", "square", "gust", "wind"])
def test_the_shipped_policy_flies_the_scenarios_it_was_trained_on_to_their_end(name):
    import quadmfc

    log = quadmfc.fly(quadmfc.load(name), "ars", n=2, seeds=[0, 1])
    assert all(st.ok for st in log.status), [st.message for st in log.status]


def test_a_policy_file_rewritten_in_place_is_read_again(tmp_path):
    """load caches a file per version: the same name with new weights flies the new ones."""
    path = tmp_path / "p.npz"
    for value in (0.0, 0.5):
        write(path, [(np.full((D, 4), value), np.zeros(4))], ["identity"])
        os.utime(path, ns=(1, int(1e9 * (1 + value))))  # a new version even within one tick
        assert policy.load(str(path)).weights[0][0, 0] == value
