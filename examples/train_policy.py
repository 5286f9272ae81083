"""Train a policy with stable-baselines3's PPO on randomised hover and square tasks, and export
it as a numpy ``.npz`` that the controller kind ``policy`` flies (numpy only).

    pip install ".[rl]"          # gymnasium, stable-baselines3, torch
    python examples/train_policy.py --minutes 25 --out ppo.npz
    quadmfc compare square --ctrl ipd --ctrl pd --set controller.mine.kind=policy \
        --set controller.mine.file=ppo.npz --ctrl mine

The tasks (:data:`TASKS`): the bundled ``hover`` and ``square`` scenarios, and their windy
cousins ``gust`` and ``wind``, each flight with a payload of 0 to 0.2 kg and, for hover and
square, a steady wind drawn from a few directions (``quadmfc sweep --random``'s syntax, drawn at
every reset). The policy is first warm-started by imitating the PD's actions (``--imitate``
steps of demonstrations; its value function fitted to their returns), then trained by PPO.
The policy with the best mean return of the training episodes ended in a rollout is exported to
``--out`` as it is found, and the last one at the end (the time budget ``--minutes``, Ctrl-C or
SIGTERM) to ``OUT-last.npz``, each with its provenance (this command, the seed, the steps, the
versions, which one it is), so a run cut short still leaves a policy. Progress: one line per
rollout (steps, steps per second, how the finished episodes ended and their mean return).

The environments are stepped through :class:`quadmfc.envs.tasks.Episodes` directly (one batch
per task), with stable-baselines3's own autoreset (the final observation kept in ``infos``).
"""

import argparse
import json
import signal
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TASKS = (
    ("hover", ["payload.mass_kg=uniform:0:0.2",
               "wind.steady_mps=choice:[0,0,0],[2,0,0],[0,-2,0],[-1.5,1.5,0]"]),
    ("square", ["payload.mass_kg=uniform:0:0.2",
                "wind.steady_mps=choice:[0,0,0],[2,0,0],[0,2,0],[-1.5,-1.5,0]"]),
    ("gust", ["payload.mass_kg=uniform:0:0.2"]),
    ("wind", ["payload.mass_kg=uniform:0:0.2"]),
)


def make_vec_env(per_task: int, seed: int):
    """A stable-baselines3 VecEnv of ``per_task`` environments of each task."""
    from stable_baselines3.common.vec_env import VecEnv

    from quadmfc.envs.tasks import Episodes, Task

    class TaskVecEnv(VecEnv):
        def __init__(self):
            from gymnasium import spaces

            self.groups = [Episodes(Task.make(name, randomize=dr), per_task) for name, dr in TASKS]
            size = self.groups[0].size
            super().__init__(len(self.groups) * per_task,
                             spaces.Box(-np.inf, np.inf, (size,), dtype=np.float64),
                             spaces.Box(-1.0, 1.0, (4,), dtype=np.float32))
            for g, eps in enumerate(self.groups):
                eps.seed(range(per_task), [seed + g * per_task + i for i in range(per_task)])
            self.actions = None
            self.ended = Counter()  # how the episodes since the last report ended
            self.returns = np.zeros(self.num_envs)
            self.finished: list[float] = []

        def reset(self):
            for eps in self.groups:
                eps.reset(range(per_task))
            # what the progress reports counts from here (not the imitation's episodes)
            self.returns[:] = 0.0
            self.finished.clear()
            self.ended.clear()
            return self._obs()

        def _obs(self):
            return np.concatenate([eps.obs for eps in self.groups]).astype(np.float32)

        def step_async(self, actions):
            self.actions = np.asarray(actions, dtype=float)

        def step_wait(self):
            rewards, dones, infos = [], [], []
            for g, eps in enumerate(self.groups):
                a = self.actions[g * per_task:(g + 1) * per_task]
                r, term, trunc, status = eps.step(a)
                ended = np.flatnonzero(term | trunc)
                info = [{} for _ in range(per_task)]
                for i in ended:
                    info[i] = {"terminal_observation": eps.obs[i].astype(np.float32),
                               "TimeLimit.truncated": bool(trunc[i] and not term[i])}
                    self.ended[status[i].code if status[i] is not None else "ended early"] += 1
                if ended.size:
                    eps.reset(ended)
                rewards.append(r)
                dones.append(term | trunc)
                infos += info
            rewards, dones = np.concatenate(rewards), np.concatenate(dones)
            self.returns += rewards
            self.finished += list(self.returns[dones])
            self.returns[dones] = 0.0
            return self._obs(), rewards.astype(np.float32), dones, infos

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            return [None] * len(self._indices(indices))

        def set_attr(self, attr_name, value, indices=None):
            pass

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * len(self._indices(indices))

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._indices(indices))

        def _indices(self, indices):
            if indices is None:
                return range(self.num_envs)
            return [indices] if isinstance(indices, int) else indices

    return TaskVecEnv()


def pd_actions(obs: np.ndarray) -> np.ndarray:
    """The PD law u = -(kp e + kd e') with the PD's Table II gains, in the action space
    (``quadmfc.controllers.common``'s small-angle map at yaw 0, 30 deg tilt limit): the
    demonstrations of the imitation warm start."""
    kp, kd, tilt = np.array([1.5, 1.5, 3.0]), np.array([4.0, 4.0, 2.4]), np.deg2rad(30.0)
    u = -(kp * obs[:, 0:3] + kd * obs[:, 3:6])
    a = np.stack([u[:, 2] / 9.81, -u[:, 1] / (9.81 * tilt), u[:, 0] / (9.81 * tilt),
                  np.zeros(len(obs))], axis=1)
    return np.clip(a, -1.0, 1.0)


def imitate(model, env, steps: int, seed: int, gamma: float) -> None:
    """Warm start: fly the PD's actions (with a little noise, for the states around them) for
    ``steps`` steps (whole episodes: give enough), then fit the policy's mean to them and the
    value to their discounted (normalised) returns, both by mean squared error: a critic that
    starts random would push the policy off what it imitated in PPO's first updates."""
    import torch

    rng = np.random.default_rng(seed)
    env.reset()
    obs_n, acts, rewards, dones = [], [], [], []
    for _ in range(max(1, steps // env.num_envs)):
        raw = env.get_original_obs()
        a = pd_actions(raw)
        obs_n.append(env.normalize_obs(raw).astype(np.float32))
        acts.append(a.astype(np.float32))
        _, r, done, _ = env.step(np.clip(a + rng.normal(0.0, 0.05, a.shape), -1, 1)
                                 .astype(np.float32))
        rewards.append(r)
        dones.append(done)
    returns = np.zeros_like(np.array(rewards))
    ahead = np.zeros(env.num_envs)
    for t in range(len(rewards) - 1, -1, -1):  # no bootstrap after the last step: 0
        ahead = rewards[t] + gamma * ahead * (1.0 - dones[t])
        returns[t] = ahead
    x, y = np.concatenate(obs_n), np.concatenate(acts)
    # the last action's entries at random: the PD's action is close to its last one, and a policy
    # that learnt to repeat it would not have learnt the law (the copycat problem)
    x[:, -4:] = rng.normal(0.0, 1.0, (len(x), 4))
    x, y = torch.as_tensor(x), torch.as_tensor(y)
    v = torch.as_tensor(returns.reshape(-1).astype(np.float32))
    policy = model.policy
    opt = torch.optim.Adam(policy.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(seed)
    for epoch in range(30):
        order = torch.randperm(len(x), generator=gen)
        for i in range(0, len(x), 256):
            batch = order[i:i + 256]
            mean = policy.get_distribution(x[batch]).distribution.mean
            loss = ((mean - y[batch]) ** 2).mean()
            value = ((policy.predict_values(x[batch]).flatten() - v[batch]) ** 2).mean()
            opt.zero_grad()
            (loss + value).backward()
            opt.step()
        if epoch % 10 == 9:
            print(f"imitation of the PD: epoch {epoch + 1}, mean squared error {loss.item():.2e}"
                  f" (value {value.item():.2e})", flush=True)


def export(model, norm, out: Path, provenance: dict) -> None:
    """The policy's mean action as a numpy MLP in ``out`` (atomically: a temporary, renamed)."""
    from quadmfc.controllers.policy import LAYOUT_VERSION

    layers = [m for m in model.policy.mlp_extractor.policy_net if hasattr(m, "weight")]
    layers.append(model.policy.action_net)
    arrays = {}
    for i, layer in enumerate(layers):
        arrays[f"W{i}"] = layer.weight.detach().cpu().numpy().astype(float).T
        arrays[f"b{i}"] = layer.bias.detach().cpu().numpy().astype(float)
    tmp = out.with_name(out.name + ".tmp.npz")
    np.savez(tmp, format="quadmfc-policy", layout_version=LAYOUT_VERSION, mode="attitude",
             lookahead=0, n_layers=len(layers),
             activations=np.array(["tanh"] * (len(layers) - 1) + ["identity"]),
             obs_mean=norm.obs_rms.mean.astype(float), obs_var=norm.obs_rms.var.astype(float),
             obs_clip=float(norm.clip_obs), obs_eps=float(norm.epsilon),
             provenance=json.dumps(provenance, sort_keys=True), **arrays)
    tmp.replace(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=25.0, help="wall-clock budget (min)")
    p.add_argument("--steps", type=int, default=20_000_000, help="at most this many steps")
    p.add_argument("--per-task", type=int, default=4, help="environments per task")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("ppo.npz"))
    p.add_argument("--imitate", type=int, default=100_000,
                   help="steps of the PD's demonstrations for the warm start (0: none)")
    args = p.parse_args()
    if not (args.minutes > 0 and args.steps > 0 and args.per_task > 0 and args.imitate >= 0):
        sys.exit("train_policy: --minutes, --steps and --per-task must be > 0, --imitate >= 0")

    import stable_baselines3
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    import quadmfc
    from quadmfc.versions import versions

    torch.set_num_threads(1)
    env = VecNormalize(make_vec_env(args.per_task, args.seed), gamma=0.99, clip_obs=10.0)
    model = PPO("MlpPolicy", env, seed=args.seed, n_steps=256, batch_size=1024, n_epochs=5,
                learning_rate=3e-5, gamma=0.99, gae_lambda=0.95, clip_range=0.2,
                ent_coef=0.0, max_grad_norm=0.5, verbose=0,
                policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]),
                                   activation_fn=torch.nn.Tanh, log_std_init=-2.5))
    start = time.time()
    script = Path(sys.argv[0]).resolve()
    if script.is_relative_to(ROOT):  # as run from the checkout's root
        script = script.relative_to(ROOT)
    base = {"command": " ".join(["python", str(script), *sys.argv[1:]]), "seed": args.seed,
            "tasks": [[name, dr] for name, dr in TASKS],
            "algorithm": "PPO (stable-baselines3)" + (
                f", warm-started by imitating the PD's actions over {args.imitate} steps"
                if args.imitate else ""),
            "versions": {**versions(), "quadmfc": quadmfc.__version__,
                         "stable_baselines3": stable_baselines3.__version__,
                         "torch": torch.__version__}}

    best = {"return": -np.inf}

    def save(path: Path, selected: str) -> None:
        export(model, env, path, {**base, "steps": int(model.num_timesteps),
                                  "minutes": round((time.time() - start) / 60, 2),
                                  "selected": selected})

    class Progress(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rollouts = 0

        def _on_step(self) -> bool:
            return time.time() - start < 60 * args.minutes

        def _on_rollout_end(self) -> None:
            self.rollouts += 1
            vec = env.venv
            ends = ", ".join(f"{k} {v}" for k, v in sorted(vec.ended.items()))
            ret, vec.finished = vec.finished, []
            vec.ended.clear()
            print(f"{time.time() - start:7.0f} s  {self.num_timesteps:9d} steps  "
                  f"{self.num_timesteps / (time.time() - start):6.0f} steps/s  "
                  f"ended: {ends or '-'}" + (f"  mean return {np.mean(ret):.3g}" if ret else ""),
                  flush=True)
            # the policy kept: the best mean return of the training episodes (the training's
            # own signal, not the flights it is verified on), exported as it is found
            if ret and np.mean(ret) > best["return"]:
                best["return"] = float(np.mean(ret))
                save(args.out, f"the best mean training return, {best['return']:.4g}, of "
                     f"{len(ret)} episodes ended in rollout {self.rollouts}")

    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        if args.imitate:
            imitate(model, env, args.imitate, args.seed, 0.99)
        model.learn(args.steps, callback=Progress())
    except KeyboardInterrupt:
        print("interrupted: exporting the policy so far", flush=True)
    last = args.out.with_name(args.out.stem + "-last.npz")
    save(last, "the last")
    if best["return"] == -np.inf:  # no episode ended: the last is all there is
        save(args.out, "the last (no training episode ended)")
    print(f"exported {args.out} (best: {best['return']:.4g}) and {last} (the last) after "
          f"{model.num_timesteps} steps", flush=True)


if __name__ == "__main__":
    main()
