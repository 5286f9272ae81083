"""Train a residual policy on top of the PD on randomised hover and square tasks, by
stable-baselines3's PPO or by augmented random search (:func:`ars`, numpy and gymnasium, no
torch: the shipped ``ars``), and export it as a numpy ``.npz`` that the controller kind
``policy`` flies (numpy only).

    nice -n 10 python examples/train_policy.py --algorithm ars --minutes 16 --out ars.npz
    pip install torch==2.13.0 && pip install ".[rl]"   # for PPO: gymnasium, SB3, torch
    nice -n 10 python examples/train_policy.py --minutes 25 --out mine.npz
    quadmfc compare square --ctrl ipd --ctrl pd --set controller.mine.kind=policy \
        --set controller.mine.file=mine.npz --ctrl mine

What is learned is a correction, not a controller from scratch: the action flown is the PD's law
at its Table II gains (:func:`quadmfc.controllers.policy.pd_action`) plus ``--residual-scale``
times the correction's output, clipped to [-1, 1]; the correction starts at zero, so the
training starts from the PD exactly, and the file records the base and its gains. (PPO from
scratch did not learn in this budget, PPO warm-started by imitating the PD degraded its warm
start, and PPO of this residual did not better the PD in eight runs: docs/learning.md.)

The tasks (:data:`TASKS`): the bundled ``hover``, each flight in a steady wind of 0 or 1.5 m/s
from one of four directions (``quadmfc sweep --random``'s syntax, drawn at every reset; zero on
average), the bundled ``square`` undisturbed, and their windy cousins ``gust`` (a 5 m/s 1-cos
gust) and ``wind`` (the square in a 3 m/s wind with turbulence, its seed drawn at every reset). The
policy exported to ``--out`` is the one of the best training score, found as it trains: the
mean over the tasks of each task's latest mean training return, scored each time every task
has ended episodes since the last score (the training's own signal, never the flights it is
verified on); the last one at the end (the time budget ``--minutes``, Ctrl-C or SIGTERM) goes
to ``OUT-last.npz``, each with its provenance (this command, the seed, the steps, the
versions, which one it is), so a run cut short still leaves a policy. Progress: one
line per rollout (steps, steps per second, how the finished episodes ended and their mean
return), and the training score when there is one. Each task's rewards are divided by the PD's
mean squared error on its scenario (:func:`pd_mse`), so a score of -1 is the PD's level.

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
KP, KD = np.array([1.5, 1.5, 3.0]), np.array([4.0, 4.0, 2.4])  # the PD's (Table II)
# a steady wind of zero mean over its draws: a draw the policy cannot observe (a payload, a
# wind from one side) would teach it a bias that the undisturbed flights then pay for
WINDS = "wind.steady_mps=choice:[0,0,0],[1.5,0,0],[-1.5,0,0],[0,1.5,0],[0,-1.5,0]"
TASKS = (
    ("hover", [WINDS]),
    ("square", []),  # undisturbed: the tracking itself, its errors not drowned by the wind's
    ("gust", []),
    ("wind", []),
)


def pd_mse(name: str) -> float:
    """The PD's mean squared 3-D error (m^2) on the bundled scenario ``name``, seed 0."""
    import quadmfc

    return quadmfc.evaluate(quadmfc.fly(quadmfc.load(name), "pd"))["rmse"]["3d"] ** 2


def make_vec_env(per_task: int, seed: int, residual_scale: float):
    """A stable-baselines3 VecEnv of ``per_task`` environments of each task, whose actions are
    the corrections added to the PD's (``residual_scale`` times them), each task's rewards
    divided by the PD's mean squared error on its scenario (:func:`pd_mse`): the square's
    errors are a twentieth of the windy square's, and would weigh nothing in PPO's normalised
    advantages; so a return of -1 is the PD's on every task."""
    from stable_baselines3.common.vec_env import VecEnv

    from quadmfc.controllers.policy import pd_action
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
            self.tilt = [np.deg2rad(eps.base.limits.tilt_max_deg) for eps in self.groups]
            self.scale = [1.0 / pd_mse(name) for name, _ in TASKS]
            self.ended = Counter()  # how the episodes since the last report ended
            self.returns = np.zeros(self.num_envs)
            self.finished: list[float] = []
            self.by_task: dict[str, list[float]] = {}  # returns ended since the last score

        def reset(self):
            for eps in self.groups:
                eps.reset(range(per_task))
            # what the progress reports counts from here (not the imitation's episodes)
            self.returns[:] = 0.0
            self.finished.clear()
            self.by_task.clear()
            self.ended.clear()
            return self._obs()

        def _obs(self):
            return np.concatenate([eps.obs for eps in self.groups]).astype(np.float32)

        def step_async(self, actions):
            self.actions = np.asarray(actions, dtype=float)

        def step_wait(self):
            rewards, dones, infos = [], [], []
            for g, eps in enumerate(self.groups):
                a = np.clip(self.actions[g * per_task:(g + 1) * per_task], -1.0, 1.0)
                a = pd_action(eps.obs, KP, KD, self.tilt[g]) + residual_scale * a
                r, term, trunc, status = eps.step(a)
                r = r * self.scale[g]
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
            for g, (name, _) in enumerate(TASKS):
                rows = slice(g * per_task, (g + 1) * per_task)
                ended = self.returns[rows][dones[rows]]
                if ended.size:
                    self.by_task.setdefault(name, []).extend(ended)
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


def export(model, norm, out: Path, provenance: dict, residual_scale: float) -> None:
    """The PPO policy's mean action as a numpy MLP in ``out``, the correction added to the PD's
    law."""
    layers = [m for m in model.policy.mlp_extractor.policy_net if hasattr(m, "weight")]
    layers.append(model.policy.action_net)
    write(out, [(layer.weight.detach().cpu().numpy().astype(float).T,
                 layer.bias.detach().cpu().numpy().astype(float)) for layer in layers],
          norm.obs_rms.mean.astype(float), norm.obs_rms.var.astype(float),
          float(norm.clip_obs), float(norm.epsilon), provenance, residual_scale)


def write(out: Path, layers: list, mean: np.ndarray, var: np.ndarray, clip: float, eps: float,
          provenance: dict, residual_scale: float) -> None:
    """A residual policy file: ``layers`` [(W (in, out), b), ...] tanh between them, on the
    PD's law (atomically: a temporary, renamed)."""
    from quadmfc.controllers.policy import LAYOUT_VERSION

    arrays = {}
    for i, (w, b) in enumerate(layers):
        arrays[f"W{i}"], arrays[f"b{i}"] = w, b
    tmp = out.with_name(out.name + ".tmp.npz")
    np.savez(tmp, format="quadmfc-policy", layout_version=LAYOUT_VERSION, mode="attitude",
             lookahead=0, n_layers=len(layers),
             activations=np.array(["tanh"] * (len(layers) - 1) + ["identity"]),
             obs_mean=mean, obs_var=var, obs_clip=clip, obs_eps=eps,
             provenance=json.dumps(provenance, sort_keys=True), base="pd", base_kp=KP,
             base_kd=KD, residual_scale=float(residual_scale), **arrays)
    tmp.replace(out)


def ars(args, base: dict, start: float) -> None:
    """Augmented random search (Mania, Guy and Recht 2018, "V2-t") of a linear correction on the
    PD, no torch: each iteration flies every task with ``--directions`` random perturbations
    of the weights, each both ways (the two flights of a pair share their seed, so their
    difference is the perturbation's), and steps along the ``--top`` best pairs' differences
    over their returns' standard deviation. The observation normalisation is that of the PD's
    flights (iteration 0, the weights zero), then frozen. The correction flown is the one the
    controller kind flies with ``trim`` (its value at rest on the reference subtracted). The
    weights of the best training score (the mean return of an iteration's flights, both ways:
    the training's own signal) are exported to ``--out`` as found, the last to OUT-last.npz."""
    from quadmfc.controllers.policy import BASE_SIZE, pd_action
    from quadmfc.envs.tasks import Episodes, Task

    rng = np.random.default_rng(args.seed)
    rows = 2 * args.directions
    groups = [Episodes(Task.make(name, randomize=dr), rows) for name, dr in TASKS]
    tilt = [np.deg2rad(eps.base.limits.tilt_max_deg) for eps in groups]
    scale = [1.0 / pd_mse(name) for name, _ in TASKS]
    d, clip, tiny = groups[0].size, 10.0, 1e-8
    rest = np.zeros((1, d))
    rest[0, 6] = 1.0  # level at yaw 0 (every task's reference yaw), the last action 0
    weights = np.zeros((d, 4))
    norm: dict = {}
    steps = 0

    def act(x: np.ndarray, w: np.ndarray) -> np.ndarray:
        z = np.clip((x - norm["mean"]) / np.sqrt(norm["var"] + tiny), -clip, clip)
        return np.clip(np.einsum("nd,ndk->nk", z, w), -1.0, 1.0)

    def fly(w: np.ndarray, seeds: list[int]) -> tuple[np.ndarray, Counter]:
        """Each row's return (rows,), summed over the tasks, of the weights ``w`` (rows, d, 4),
        and how the flights ended; iteration 0 (no normalisation yet) measures it."""
        nonlocal steps
        total, ended, seen = np.zeros(rows), Counter(), []
        for g, eps in enumerate(groups):
            eps.seed(range(rows), seeds)
            eps.reset(range(rows))
            done = np.zeros(rows, dtype=bool)
            while not done.all():
                x = eps.obs
                if norm:
                    r = act(x, w) - act(np.repeat(rest, rows, axis=0), w)
                else:
                    seen.append(x.copy())
                    r = np.zeros((rows, 4))
                a = pd_action(x, KP, KD, tilt[g]) + args.residual_scale * r
                reward, term, trunc, status = eps.step(np.clip(a, -1.0, 1.0))
                total += np.where(done, 0.0, reward * scale[g])
                for i in np.flatnonzero((term | trunc) & ~done):
                    ended[status[i].code if status[i] is not None else "ended early"] += 1
                done |= term | trunc
                steps += rows
        if not norm:
            o = np.concatenate(seen)
            # a floor (std 0.1 in the entry's unit): an entry nearly constant in the PD's
            # flights (its yaw, say) would otherwise switch the correction on its noise
            norm.update(mean=o.mean(axis=0), var=np.maximum(o.var(axis=0), 1e-2))
            norm["mean"][BASE_SIZE:] = 0.0  # the last action: centred on the PD's, no scale
            norm["var"][BASE_SIZE:] = 1.0
        return total, ended

    def save(path: Path, w: np.ndarray, selected: str) -> None:
        write(path, [(w, np.zeros(4))], norm["mean"], norm["var"], clip, tiny,
              {**base, "steps": steps, "minutes": round((time.time() - start) / 60, 2),
               "selected": selected}, args.residual_scale)

    pd_return, _ = fly(np.zeros((rows, d, 4)), [args.seed] * rows)
    best = float(pd_return.mean())
    print(f"{time.time() - start:7.0f} s  the PD alone: training score {best:.4g} (the "
          "observation normalisation measured on its flights)", flush=True)
    save(args.out, weights, f"the PD alone (iteration 0, training score {best:.4g}): no "
         "iteration has bettered it yet")
    it = 0
    try:
        while (time.time() - start < 60 * args.minutes and steps < args.steps
               and it < args.iterations):
            it += 1
            delta = rng.normal(size=(args.directions, d, 4))
            delta[..., 3] = 0.0  # no correction of the yaw: the PD's (the reference's) is kept
            w = np.repeat(weights[None], rows, axis=0)
            w[0::2] += args.noise * delta
            w[1::2] -= args.noise * delta
            seeds = np.repeat(rng.integers(2**31, size=args.directions), 2).tolist()
            ret, ended = fly(w, seeds)
            plus, minus = ret[0::2], ret[1::2]
            score = float(ret.mean())
            top = np.argsort(-np.maximum(plus, minus))[:args.top]
            sigma = float(np.concatenate([plus[top], minus[top]]).std()) or 1.0
            ends = ", ".join(f"{k} {v}" for k, v in sorted(ended.items()))
            print(f"{time.time() - start:7.0f} s  iteration {it:4d}  {steps:9d} steps  "
                  f"ended: {ends}  training score {score:.4g}", flush=True)
            if score > best:  # the weights flown both ways around: those of this score
                best = score
                save(args.out, weights, f"the best training score, {score:.4g} (the mean "
                     f"return of the iteration's flights), at iteration {it}")
            weights = weights + args.step / (args.top * sigma) * np.einsum(
                "i,idk->dk", plus[top] - minus[top], delta[top])
    except KeyboardInterrupt:
        print("interrupted: exporting the policy so far", flush=True)
    last = args.out.with_name(args.out.stem + "-last.npz")
    save(last, weights, "the last")
    print(f"exported {args.out} (best score: {best:.4g}) and {last} (the last) after {steps} "
          "steps", flush=True)


def provenance(args, algorithm: str, more_versions: dict) -> dict:
    """What the file records of its training: this command, the seed, the tasks, the algorithm
    and the versions."""
    import quadmfc
    from quadmfc.versions import versions

    script = Path(sys.argv[0]).resolve()
    if script.is_relative_to(ROOT):  # as run from the checkout's root
        script = script.relative_to(ROOT)
    return {"command": " ".join(["python", str(script), *sys.argv[1:]]), "seed": args.seed,
            "tasks": [[name, dr] for name, dr in TASKS], "algorithm": algorithm,
            "versions": {**versions(), "quadmfc": quadmfc.__version__, **more_versions}}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=25.0, help="wall-clock budget (min)")
    p.add_argument("--steps", type=int, default=20_000_000, help="at most this many steps")
    p.add_argument("--per-task", type=int, default=8, help="environments per task")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("policy.npz"))
    p.add_argument("--critic-rollouts", type=int, default=10,
                   help="rollouts that train the value function alone, the policy held at the "
                   "PD (a random critic's first advantages would push it anywhere)")
    p.add_argument("--hidden", type=int, nargs="*", default=[],
                   help="the correction's hidden layers' widths (none: a linear correction of "
                   "the normalised observation)")
    p.add_argument("--residual-scale", type=float, default=0.25,
                   help="the correction's share of the action range (thrust: of m g; tilt: of "
                   "the limit)")
    p.add_argument("--algorithm", choices=("ppo", "ars"), default="ppo",
                   help="ppo: stable-baselines3's PPO; ars: augmented random search of a linear "
                   "correction (no torch: numpy and gymnasium)")
    p.add_argument("--directions", type=int, default=16, help="ars: perturbations an iteration")
    p.add_argument("--top", type=int, default=8, help="ars: the best perturbations stepped on")
    p.add_argument("--noise", type=float, default=0.005, help="ars: the perturbations' size")
    p.add_argument("--step", type=float, default=0.005, help="ars: the step size")
    p.add_argument("--iterations", type=int, default=10**9, help="ars: at most this many")
    args = p.parse_args()
    if not (args.minutes > 0 and args.steps > 0 and args.per_task > 0
            and args.critic_rollouts >= 0 and 0 < args.residual_scale <= 2
            and all(0 < h <= 4096 for h in args.hidden)
            and 0 < args.top <= args.directions and args.noise > 0 and args.step > 0
            and args.iterations > 0):
        sys.exit("train_policy: --minutes, --steps, --per-task, --noise, --step and "
                 "--iterations must be > 0, "
                 "--critic-rollouts >= 0, --residual-scale in (0, 2], --hidden in [1, 4096], "
                 "--top in [1, --directions]")
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    if args.algorithm == "ars":
        ars(args, provenance(args, "augmented random search (Mania, Guy and Recht 2018, V2-t;"
                             f" {args.directions} directions, the best {args.top}, noise "
                             f"{args.noise}, step {args.step}) of a residual policy: the PD's "
                             f"law (kp {KP.tolist()}, kd {KD.tolist()}) plus "
                             f"{args.residual_scale} times a learned linear correction of the "
                             "normalised observation, started at zero", {}), time.time())
        return

    import stable_baselines3
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    # a long horizon (gamma 0.995, lambda 0.98: about 2 s at 100 Hz): an action's effect on the
    # position error takes the attitude loop's and the airframe's time to show
    env = VecNormalize(make_vec_env(args.per_task, args.seed, args.residual_scale),
                       gamma=0.995, clip_obs=10.0)
    model = PPO("MlpPolicy", env, seed=args.seed, n_steps=512, batch_size=2048, n_epochs=5,
                learning_rate=3e-4, gamma=0.995, gae_lambda=0.98, clip_range=0.2,
                target_kl=0.02, ent_coef=0.0, max_grad_norm=0.5, verbose=0,
                policy_kwargs=dict(net_arch=dict(pi=args.hidden, vf=[64, 64]),
                                   activation_fn=torch.nn.Tanh, log_std_init=-3.0))
    # the exploration's noise small (std 0.05 of the correction's range): a larger one made the
    # training flights' errors 20-40 times the PD's, hiding what the mean correction does
    with torch.no_grad():  # the correction starts at zero: the training starts from the PD
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    actor = [*model.policy.mlp_extractor.policy_net.parameters(),
             *model.policy.action_net.parameters(), model.policy.log_std]

    def train_actor(on: bool) -> None:
        for q in actor:
            q.requires_grad_(on)

    train_actor(args.critic_rollouts == 0)
    start = time.time()
    base = provenance(args, "PPO (stable-baselines3) of a residual policy: the PD's law (kp "
                      f"{KP.tolist()}, kd {KD.tolist()}) plus {args.residual_scale} times the "
                      "learned correction (" + (f"an MLP, hidden layers {args.hidden}" if
                                                args.hidden else "linear in the normalised "
                                                "observation") + "), started at zero",
                      {"stable_baselines3": stable_baselines3.__version__,
                       "torch": torch.__version__})

    best = {"score": -np.inf}

    def save(path: Path, selected: str) -> None:
        export(model, env, path, {**base, "steps": int(model.num_timesteps),
                                  "minutes": round((time.time() - start) / 60, 2),
                                  "selected": selected}, args.residual_scale)

    class Progress(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rollouts = 0

        def _on_step(self) -> bool:
            return time.time() - start < 60 * args.minutes

        def _on_rollout_end(self) -> None:
            self.rollouts += 1
            if self.rollouts == args.critic_rollouts + 1:  # the critic has had its rollouts
                train_actor(True)
                env.training = False  # the observation normalisation frozen where it is
                print("        the policy trains from here", flush=True)
            vec = env.venv
            ends = ", ".join(f"{k} {v}" for k, v in sorted(vec.ended.items()))
            ret, vec.finished = vec.finished, []
            vec.ended.clear()
            print(f"{time.time() - start:7.0f} s  {self.num_timesteps:9d} steps  "
                  f"{self.num_timesteps / (time.time() - start):6.0f} steps/s  "
                  f"ended: {ends or '-'}" + (f"  mean return {np.mean(ret):.3g}" if ret else ""),
                  flush=True)
            # the policy kept: the best training score (the training's own signal, not the
            # flights it is verified on): the tasks' episodes differ in length and return, so a
            # score averages each task's latest mean return, once every task has some
            if len(vec.by_task) == len(TASKS):
                score = float(np.mean([np.mean(r) for r in vec.by_task.values()]))
                vec.by_task = {}
                print(f"        training score {score:.4g} (the mean of the tasks' mean "
                      "returns)", flush=True)
                if score > best["score"]:
                    best["score"] = score
                    save(args.out, f"the best training score, {score:.4g} (the mean over the "
                         f"tasks of their mean training return), after rollout {self.rollouts}")

    try:
        model.learn(args.steps, callback=Progress())
    except KeyboardInterrupt:
        print("interrupted: exporting the policy so far", flush=True)
    last = args.out.with_name(args.out.stem + "-last.npz")
    save(last, "the last")
    if best["score"] == -np.inf:  # no score yet: the last is all there is
        save(args.out, "the last (no training score yet)")
    print(f"exported {args.out} (best score: {best['score']:.4g}) and {last} (the last) after "
          f"{model.num_timesteps} steps", flush=True)


if __name__ == "__main__":
    main()
