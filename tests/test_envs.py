"""quadmfc/Track-v0: the spaces pass Gymnasium's checker, a seed is an episode bit for bit, the
vector environment's row i is the single one seeded s + i, the reward's return is the tracking
MSE, the monitor's end is a termination and bad arguments are one ConfigError naming them."""

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import quadmfc  # noqa: E402
import quadmfc.envs  # noqa: E402, F401
from quadmfc.controllers.policy import attitude_command, observation  # noqa: E402
from quadmfc.envs.tasks import obs_size  # noqa: E402
from quadmfc.schema import ConfigError  # noqa: E402

AIR = ["start.on_floor=false", "start.position_m=[0,0,1]"]
DR = ["payload.mass_kg=uniform:0:0.3"]


def make(**kw):
    return gymnasium.make(quadmfc.envs.ID, **kw).unwrapped


def vec(n, **kw):
    return gymnasium.make_vec(quadmfc.envs.ID, num_envs=n,
                              vectorization_mode="vector_entry_point", **kw)


@pytest.mark.parametrize("mode", ["attitude", "rotors"])
def test_the_environment_passes_gymnasiums_checker(mode):
    env = make(scenario="square", overrides=["duration_s=0.3"], mode=mode, lookahead_s=[0.5])
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", ".*A Box observation space")  # unbounded errors
        check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (obs_size(1),) == (26,)
    assert env.action_space.shape == (4,)


def episode(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out, rewards = [obs], []
    for a in actions:
        obs, r, term, trunc, last = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), info, last


def test_a_seed_is_the_same_episode_bit_for_bit_and_another_seed_another():
    env = make(scenario="sensors", overrides=["duration_s=0.3"], randomize=DR)
    acts = np.full((30, 4), [0.1, 0.0, 0.0, 0.0])
    a, ra, info_a, _ = episode(env, 7, acts)
    b, rb, info_b, _ = episode(make(scenario="sensors", overrides=["duration_s=0.3"],
                                    randomize=DR), 7, acts)
    np.testing.assert_array_equal(a, b, strict=True)
    np.testing.assert_array_equal(ra, rb, strict=True)
    assert info_a == info_b and set(info_a) == {"seed", "payload.mass_kg"}
    c, _, info_c, _ = episode(env, 8, acts)
    assert info_c["seed"] != info_a["seed"] and not np.array_equal(a, c)
    # the next episode (no seed) draws again from the same generator
    _, info_next = env.reset()
    assert info_next["payload.mass_kg"] != info_c["payload.mass_kg"]


def test_the_observation_is_what_the_controller_measures():
    env = make(scenario="sensors", overrides=["duration_s=0.2"])
    obs, info = env.reset(seed=3)
    s = quadmfc.load("sensors", ["duration_s=0.2"], seed=info["seed"])
    loop = quadmfc.Loop(s, "pd")
    m = loop.measurement
    want = observation(m.pos, m.vel, m.quat, m.omega, loop.reference, [], np.zeros((1, 4)))
    np.testing.assert_array_equal(obs, want[0])
    a = np.array([0.05, 0.1, -0.1, 0.0])
    obs, *_ = env.step(a)
    loop.step(command=attitude_command(a[None], s.limits.nominal_mass_kg,
                                       np.deg2rad(s.limits.tilt_max_deg), s.reference.yaw_deg))
    m = loop.measurement
    want = observation(m.pos, m.vel, m.quat, m.omega, loop.reference, [], a[None])
    np.testing.assert_array_equal(obs, want[0])
    # the sensors' noise is in it: not the truth
    assert not np.array_equal(m.pos, loop.log().pos[:, 1])


@pytest.mark.parametrize("n", [1, 3])
def test_the_vector_environments_row_i_is_the_single_one_seeded_s_plus_i(n):
    kw = dict(scenario="sensors", overrides=["duration_s=0.2"], randomize=DR)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.2, 0.2, (45, n, 4))
    v = vec(n, **kw)
    obs, _ = v.reset(seed=11)
    got, rewards, ends = [obs], [], []
    for a in acts:
        obs, r, term, trunc, _ = v.step(a)
        got.append(obs)
        rewards.append(r)
        ends.append(term | trunc)
    got, rewards = np.array(got), np.array(rewards)
    assert np.array(ends)[19].all()  # 20 steps: 0.2 s; step 21 starts the next episode
    for i in range(n):
        env = make(**kw)
        want, want_r = [env.reset(seed=11 + i)[0]], []
        ended = False
        for a in acts[:, i]:
            if ended:  # next-step autoreset: that step's action is ignored, its reward 0
                want.append(env.reset()[0])
                want_r.append(0.0)
                ended = False
                continue
            o, r, term, trunc, _ = env.step(a)
            want.append(o)
            want_r.append(r)
            ended = term or trunc
        np.testing.assert_array_equal(got[:, i], np.array(want), strict=True)
        np.testing.assert_array_equal(rewards[:, i], np.array(want_r), strict=True)


@pytest.mark.slow
def test_the_identity_holds_at_1024_environments():
    kw = dict(scenario="hover", overrides=["duration_s=0.05", *AIR], randomize=DR)
    v = vec(1024, **kw)
    obs, _ = v.reset(seed=100)
    a = np.tile([0.1, 0.02, -0.02, 0.0], (1024, 1))
    for _ in range(4):
        obs, *_ = v.step(a)
    for i in (0, 517, 1023):
        env = make(**kw)
        env.reset(seed=100 + i)
        for _ in range(4):
            o, *_ = env.step(a[i])
        np.testing.assert_array_equal(obs[i], o)


def test_the_return_is_minus_the_mse_and_the_effort():
    """Theory: sum_k -(|e_k|^2 + w |a_c,k|^2) dt / T = -(MSE + w effort / T), the MSE over the
    ticks and effort = int |a_c|^2 dt, as quadmfc.evaluate computes them."""
    w = 0.01
    over = ["duration_s=0.5", *AIR, "reference.target_m=[0.3,0,1.2]"]
    env = make(scenario="hover", overrides=over, effort_weight=w)
    _, info = env.reset(seed=0)
    s = quadmfc.load("hover", over, seed=info["seed"])
    loop = quadmfc.Loop(s, "pd")
    total = 0.0
    a = np.array([0.08, 0.0, 0.05, 0.0])
    while True:
        _, r, term, trunc, _ = env.step(a)
        loop.step(command=attitude_command(a[None], s.limits.nominal_mass_kg,
                                           np.deg2rad(s.limits.tilt_max_deg), 0.0))
        total += r
        if term or trunc:
            break
    assert trunc and not term
    m = quadmfc.evaluate(loop.log(), 0)
    want = -(m["rmse"]["3d"] ** 2 + w * m["control_effort"]["3d"] / 0.5)
    assert total == pytest.approx(want, rel=1e-9)
    assert m["rmse"]["3d"] > 0.05  # the error counted is not nothing


def test_a_crash_terminates_with_the_penalty_and_its_status():
    env = make(scenario="hover", overrides=["duration_s=3", *AIR], penalty=7.0)
    env.reset(seed=0)
    steps = 0
    while True:
        _, r, term, trunc, info = env.step(np.array([-1.0, 0.0, 0.0, 0.0]))  # rotors off
        steps += 1
        if term or trunc:
            break
    assert term and not trunc and steps < 100  # from 1 m: about 0.45 s of free fall
    assert info["status"] == "crashed" and r < -7.0
    with pytest.raises(ConfigError, match="call reset"):
        env.step(np.zeros(4))


def test_the_vector_environment_resets_a_row_the_step_after_it_ended():
    v = vec(2, scenario="hover", overrides=["duration_s=2", *AIR])
    v.reset(seed=0)
    a = np.array([[-1.0, 0, 0, 0], [0.0, 0, 0, 0]])  # row 0 falls, row 1 hovers
    for _ in range(200):
        obs, r, term, trunc, info = v.step(a)
        if term[0]:
            break
    assert term[0] and not term[1] and not trunc.any()
    obs, r, term, trunc, info = v.step(a)
    assert r[0] == 0.0 and not term[0] and info["_seed"][0] and not info["_seed"][1]
    np.testing.assert_array_equal(obs[0, 0:3], [0.0, 0.0, 0.0])  # at the reference again


BAD = [
    (dict(scenario=5), "scenario"),
    (dict(scenario="no-such-scenario"), "no-such-scenario"),
    (dict(mode="torques"), "mode"),
    (dict(lookahead_s=[-1.0]), "lookahead_s"),
    (dict(lookahead_s="1"), "lookahead_s"),
    (dict(effort_weight=float("nan")), "effort_weight"),
    (dict(penalty=-1), "penalty"),
    (dict(overrides="duration_s=1"), "overrides"),
    (dict(randomize=["payload.mass_kg=uniform:1:0"]), "payload.mass_kg"),
    (dict(randomize=["no.such.key=uniform:0:1"]), "no.such.key"),
    (dict(randomize=["payload.mass_kg=uniform:-2:-1"]), "payload"),
]


@pytest.mark.parametrize(("kw", "named"), BAD)
def test_a_bad_argument_is_one_line_naming_it(kw, named):
    with pytest.raises(ConfigError) as err:
        make(**{"scenario": "hover", **kw})
    assert named in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(("action", "named"), [
    (np.array([np.nan, 0, 0, 0]), "not finite"), (np.zeros(3), "shape (3,)"),
    ("up", "action"), (None, "action")])
def test_a_bad_action_is_one_line_naming_it(action, named):
    env = make(scenario="hover", overrides=["duration_s=0.2"])
    env.reset(seed=0)
    with pytest.raises(ConfigError, match="action") as err:
        env.step(action)
    assert named in str(err.value)


@pytest.mark.parametrize("n", [0, -3, 2.5, True, "4"])
def test_a_bad_number_of_environments_is_refused(n):
    with pytest.raises(ConfigError, match="num_envs"):
        quadmfc.envs.TrackVectorEnv(num_envs=n)
