"""The Gymnasium classes of ``quadmfc/Track-v0``: one environment and the native vector one,
both over :class:`quadmfc.envs.tasks.Episodes` (what they observe, do and earn is there)."""

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from quadmfc.envs.tasks import PENALTY, Episodes, Task
from quadmfc.schema import ConfigError


def _spaces(eps: Episodes) -> tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-np.inf, np.inf, (eps.size,), dtype=np.float64)
    act = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
    return obs, act


def _actions(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.array(action, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError("quadmfc/Track-v0", "action", f"got {type(action).__name__}, "
                          f"expected numbers of shape {shape}") from None
    if a.shape != shape or not np.isfinite(a).all():
        got = f"shape {a.shape}" if a.shape != shape else "values that are not finite"
        raise ConfigError("quadmfc/Track-v0", "action", f"got {got}, expected finite "
                          f"numbers of shape {shape} in [-1, 1]")
    return a


def _info(status) -> dict:
    return {} if status is None else {"status": status.code, "message": status.message}


class TrackEnv(gymnasium.Env):
    """One tracking task (see :mod:`quadmfc.envs.tasks`): an episode is the scenario flown from
    its start; truncated at its end, terminated where the monitor ends the flight. ``reset``'s
    info holds the episode's flight ``seed`` and randomised values (by key); ``step``'s at the
    end the flight's ``status`` (:mod:`quadmfc.flight.flightlog`'s names) and ``message``
    (known once the Loop is over: a flight of a vector environment ended before its batch
    has ``""``)."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: str = "hover", overrides: Any = (), mode: str = "attitude",
                 lookahead_s: Any = (), effort_weight: float = 0.0, penalty: float = PENALTY,
                 randomize: Any = ()):
        self.task = Task.make(scenario, overrides, mode, lookahead_s, effort_weight, penalty,
                              randomize)
        self._eps = Episodes(self.task, 1)
        self.observation_space, self.action_space = _spaces(self._eps)
        self._over = True

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or self._eps.rngs[0] is None:
            self._eps.rngs[0] = self.np_random
        self._eps.reset([0])
        self._over = False
        return self._eps.obs[0].copy(), dict(self._eps.draws[0])

    def step(self, action):
        if self._over:
            raise ConfigError("quadmfc/Track-v0", "step", "the episode is over (or not "
                              "started): call reset() first")
        a = _actions(action, (4,))
        reward, term, trunc, status = self._eps.step(a[None, :])
        self._over = bool(term[0] or trunc[0])
        return (self._eps.obs[0].copy(), float(reward[0]), bool(term[0]), bool(trunc[0]),
                _info(status[0]))


class TrackVectorEnv(VectorEnv):
    """``num_envs`` tracking tasks in one batch (see :mod:`quadmfc.envs.tasks`), Gymnasium
    1.x next-step autoreset: the step after an environment's episode ends resets it (its
    action ignored, reward 0). ``reset(seed=s)`` seeds environment i with ``s + i``: it is the
    single environment reset with seed ``s + i``, bit for bit, through every later episode."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, scenario: str = "hover", overrides: Any = (),
                 mode: str = "attitude", lookahead_s: Any = (), effort_weight: float = 0.0,
                 penalty: float = PENALTY, randomize: Any = ()):
        if (isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer)
                or not 1 <= num_envs <= 1_000_000):
            raise ConfigError("quadmfc/Track-v0", "num_envs", f"got {num_envs!r}, expected a "
                              "whole number in [1, 1000000]")
        self.task = Task.make(scenario, overrides, mode, lookahead_s, effort_weight, penalty,
                              randomize)
        self.num_envs = int(num_envs)
        self._eps = Episodes(self.task, self.num_envs)
        self.single_observation_space, self.single_action_space = _spaces(self._eps)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.num_envs, self._eps.size),
                                            dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (self.num_envs, 4), dtype=np.float32)
        self._ended = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, list | tuple) and len(seed) == n:
            seeds = list(seed)
        else:
            raise ConfigError("quadmfc/Track-v0", "seed", f"got {seed!r}, expected an int, "
                              f"None, or a list of {n}")
        if seed is not None or not self._started:
            self._eps.seed(range(n), seeds)
        self._eps.reset(range(n))
        self._ended[:] = False
        self._started = True
        return self._eps.obs.copy(), self._draws(range(n))

    def step(self, actions):
        if not self._started:
            raise ConfigError("quadmfc/Track-v0", "step", "not started: call reset() first")
        a = _actions(actions, (self.num_envs, 4))
        again = np.flatnonzero(self._ended)
        reward, term, trunc, status = self._eps.step(a)
        info: dict = {}
        if again.size:  # next-step autoreset: these rows start again, their action ignored
            self._eps.reset(again)
            reward[again], term[again], trunc[again] = 0.0, False, False
            info = self._draws(again)
        self._ended = term | trunc
        ended = np.flatnonzero(self._ended)
        if ended.size:
            names = np.full(self.num_envs, "", dtype=object)
            for i in ended:
                if status[i] is not None:
                    names[i] = status[i].code
            info.update(status=names, _status=self._ended.copy())
        return self._eps.obs.copy(), reward, term, trunc, info

    def _draws(self, rows) -> dict:
        """The info of rows that started an episode: each key's values (seed and draws)."""
        n, rows = self.num_envs, list(rows)
        mask = np.zeros(n, dtype=bool)
        mask[rows] = True
        out: dict = {}
        for key in self._eps.draws[rows[0]]:
            values = np.full(n, None, dtype=object)
            for i in rows:
                values[i] = self._eps.draws[i][key]
            out[key], out[f"_{key}"] = values, mask
        return out
