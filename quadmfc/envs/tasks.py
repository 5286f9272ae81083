"""The episodes behind the environments: ``n`` tracking tasks flown by :class:`quadmfc.Loop`,
their observations, actions and rewards (numpy only; :mod:`quadmfc.envs` wraps them for
Gymnasium).

Observation layout :data:`LAYOUT_VERSION` (float64, one row per environment), from what the
controller measures (the Loop's ``measurement``, after the scenario's sensor effects) and the
reference (world ENU, SI units):

==========  =====  ============================================  ============
entries     size   what                                          unit, frame
==========  =====  ============================================  ============
0:3         3      position error, measured minus reference      m, world
3:6         3      velocity error, measured minus reference      m/s, world
6:10        4      attitude quaternion, w x y z                  -, body to world
10:13       3      body rates                                    rad/s, body
13:16       3      reference velocity                            m/s, world
16:19       3      reference acceleration                        m/s^2, world
19:19+3L    3 L    look-ahead: reference at t + tau_l minus      m, world
                   measured position, for each ``lookahead_s``
last 4      4      the last action (zeros after a reset)         [-1, 1]
==========  =====  ============================================  ============

Actions, four numbers in [-1, 1] (clipped):

- ``mode="attitude"`` (one step = one position period, ``1/position_hz``): collective thrust
  ``W (1 + a0)`` N with ``W`` the nominal weight ``limits.nominal_mass_kg * g``; roll and pitch
  ``a1, a2`` times ``limits.tilt_max_deg``, ``(a1, a2)`` limited to the unit disc (the tilt's
  norm within the limit); yaw the reference's plus ``a3 * pi`` rad. The
  scenario's attitude loop and mixer turn them into rotor thrusts.
- ``mode="rotors"`` (one step = one attitude period, ``1/attitude_hz``): rotor ``i``'s thrust
  ``(a_i + 1) / 2`` times the rotor's maximum thrust. The observation is the measurement of the
  position tick, held for its ``attitude_per_position`` periods (the Loop measures at the
  position rate).

Reward per step: ``-(|e|^2 + w |a_c|^2) dt / T`` for the error ``e`` (the observation's
position error at the tick the step flies) and the commanded acceleration ``a_c`` (m/s^2, world:
the thrust over the nominal mass along the commanded body z axis, minus g), ``dt`` the step,
``T`` the scenario's duration; minus ``penalty`` when the monitor ends the flight (crash, flip,
divergence: termination). A whole episode's return is ``-(MSE + w effort / T) - penalty``.

Episodes: flights that start together fly in one Loop (a cohort, one ``mujoco.batch.Batch``);
a flight reset while the others fly starts a new cohort (as ``Loop.reset(flights=mask)`` flies
the flights it resets in a batch of their own; a cohort can also take draws of keys a Loop's
reset does not), so a flight is always the same flight as alone, bit for bit. Domain
randomisation draws ``KEY=DIST:A:B`` (``quadmfc sweep --random``'s syntax) per flight at every
reset from the environment's own generator: the keys a batch holds per flight (payload mass,
nominal mass, tilt limit) in one cohort; the others (wind, gusts, faults, delays) change the
stages, so the flights of equal draws fly together (:func:`flight` is where a per-flight
``vary`` would go).
"""

import contextlib
import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from quadmfc import scenario
from quadmfc.controllers.policy import (
    BASE_SIZE,
    acceleration,
    attitude_command,
    observation,
)
from quadmfc.flight.loop import Loop
from quadmfc.flight.reference import sample
from quadmfc.flight.vehicle import default
from quadmfc.schema import ConfigError, value_text
from quadmfc.studies.sweep.spec import Axis, parse_random

MODES = ("attitude", "rotors")
SEED_END = 2**63 - 1
PENALTY = 10.0  # as quadmfc tune's: the cost of a flight that ended early
# the keys set per flight within one batch, by dataclasses.replace of the scenario's part
REPLACED = {"seed": (), "payload.mass_kg": ("payload",), "limits.nominal_mass_kg": ("limits",),
            "limits.tilt_max_deg": ("limits",)}


def obs_size(lookahead: int) -> int:
    """The length of an observation with ``lookahead`` look-ahead points."""
    return BASE_SIZE + 3 * lookahead + 4


@dataclasses.dataclass(frozen=True)
class Task:
    """What the episodes fly: a scenario (a bundled name or a path) with ``overrides``, the
    action ``mode``, look-ahead times (s), the reward's ``effort_weight`` (s^4/m, tune's
    ``--effort-weight``) and ``penalty``, and the randomised axes."""

    scenario: str
    overrides: tuple[str, ...] = ()
    mode: str = "attitude"
    lookahead_s: tuple[float, ...] = ()
    effort_weight: float = 0.0
    penalty: float = PENALTY
    randomize: tuple[Axis, ...] = ()

    @classmethod
    def make(cls, scenario_name: Any = "hover", overrides: Any = (), mode: Any = "attitude",
             lookahead_s: Any = (), effort_weight: Any = 0.0, penalty: Any = PENALTY,
             randomize: Any = ()) -> "Task":
        """A checked task: a bad argument is one :class:`ConfigError` naming it."""
        where = "quadmfc/Track-v0"
        if not isinstance(scenario_name, str) or not scenario_name:
            raise ConfigError(where, "scenario", f"got {scenario_name!r}, expected a bundled "
                              "scenario's name or a .toml path")
        overrides = _strings(where, "overrides", overrides)
        if mode not in MODES:
            raise ConfigError(where, "mode", f"got {mode!r}, expected one of {', '.join(MODES)}")
        looks = _numbers(where, "lookahead_s", lookahead_s)
        if any(not 0 < x <= 60 for x in looks):
            raise ConfigError(where, "lookahead_s", f"got {list(looks)}, expected times in "
                              "(0, 60] s")
        for name, v in (("effort_weight", effort_weight), ("penalty", penalty)):
            if (isinstance(v, bool) or not isinstance(v, int | float)
                    or not 0 <= v < float("inf")):
                raise ConfigError(where, name, f"got {v!r}, expected a finite number >= 0")
        axes = tuple(parse_random(t, "randomize") for t in _strings(where, "randomize",
                                                                    randomize))
        task = cls(scenario_name, overrides, mode, looks, float(effort_weight), float(penalty),
                   axes)
        base = scenario.load(scenario_name, overrides)
        for axis in axes:  # each key exists and takes its distribution's values
            try:
                f = flight(task, base, {axis.key: _draw(axis, np.random.default_rng(0))})
                scenario.validate(f, "randomize", base)
            except ConfigError as err:
                raise ConfigError(where, f"randomize {axis.key}", str(err)) from None
        return task


def _strings(where: str, name: str, v: Any) -> tuple[str, ...]:
    if isinstance(v, str) or not isinstance(v, Sequence) or not all(
            isinstance(x, str) for x in v):
        raise ConfigError(where, name, f"got {v!r}, expected a list of strings")
    return tuple(v)


def _numbers(where: str, name: str, v: Any) -> tuple[float, ...]:
    if isinstance(v, str) or not isinstance(v, Sequence) or not all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in v):
        raise ConfigError(where, name, f"got {v!r}, expected a list of numbers")
    return tuple(float(x) for x in v)


def _draw(axis: Axis, rng: np.random.Generator) -> Any:
    if axis.kind == "choice":
        return axis.args[int(rng.integers(len(axis.args)))]
    a, b = axis.args
    if axis.kind == "uniform":
        return float(rng.uniform(a, b))
    if axis.kind == "normal":
        return float(rng.normal(a, b))
    return float(np.exp(rng.uniform(np.log(a), np.log(b))))


def flight(task: Task, base: scenario.Scenario, draws: dict[str, Any]) -> scenario.Scenario:
    """The scenario of one flight: ``base`` with the drawn values (per-flight keys replaced,
    the others parsed as overrides; the Loop validates it). The seam where ``Loop(vary=...)``
    would go."""
    out, sets = base, []
    for key, value in draws.items():
        if key in REPLACED:
            part, field = key.rsplit(".", 1) if "." in key else ("", key)
            if part:
                inner = dataclasses.replace(getattr(out, part), **{field: value})
                out = dataclasses.replace(out, **{part: inner})
            else:
                out = dataclasses.replace(out, **{field: value})
        else:
            sets.append(f"{key}={value_text(value)}")
    if sets:
        structural = scenario.load(task.scenario, [*task.overrides, *sets])
        out = dataclasses.replace(structural, seed=out.seed, payload=out.payload,
                                  limits=out.limits)
    return out


class Episodes:
    """``n`` environments' episodes of ``task``: reset rows, step all, read observations."""

    def __init__(self, task: Task, n: int):
        self.task, self.n = task, n
        self.base = scenario.load(task.scenario, task.overrides)
        self.controller = "pd" if "pd" in self.base.controller else next(iter(self.base.controller))
        r = self.base.rates
        self.dt = r.pos_dt if task.mode == "attitude" else r.ctrl_dt
        self.per_position = r.attitude_per_position
        self.duration = float(self.base.duration_s)
        self.rotor_max = float(default().thrust_max_n)
        self.size = obs_size(len(task.lookahead_s))
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.obs = np.zeros((n, self.size))
        self.last = np.zeros((n, 4))
        self.cohort: list[_Cohort | None] = [None] * n
        self.draws: list[dict[str, Any]] = [{}] * n  # each row's episode: its seed and draws
        self.cohorts: list[_Cohort] = []

    def seed(self, rows: Sequence[int], seeds: Sequence[int | None]) -> None:
        """Each row's generator from its seed (None: fresh entropy), as Gymnasium seeds."""
        from gymnasium.utils import seeding

        for i, s in zip(rows, seeds, strict=True):
            self.rngs[i], _ = seeding.np_random(s)

    def reset(self, rows: Sequence[int]) -> list[scenario.Scenario]:
        """Rows ``rows`` start new episodes (new draws from their generators); their flights."""
        flights, groups = [], {}
        for i in rows:
            rng = self.rngs[i]
            draws = {"seed": int(rng.integers(SEED_END))}
            for axis in self.task.randomize:
                draws[axis.key] = _draw(axis, rng)
            f = flight(self.task, self.base, draws)
            self.draws[i] = draws
            flights.append(f)
            structural = tuple((k, repr(v)) for k, v in draws.items() if k not in REPLACED)
            groups.setdefault(structural, []).append((i, f))
        for members in groups.values():
            c = _Cohort(self, [i for i, _ in members], [f for _, f in members])
            self.cohorts.append(c)
            for i in c.rows:
                self.cohort[i] = c
            self.last[c.rows] = 0.0
            c.observe(np.arange(len(c.rows)), self.obs, self.last)
        self.cohorts = [c for c in self.cohorts if any(self.cohort[i] is c for i in c.rows)]
        return flights

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
        """Every live row flies one step of ``actions`` (n, 4), clipped to [-1, 1]: the
        rewards, terminated and truncated (n,) and each row's end status (None while flying)."""
        reward = np.zeros(self.n)
        terminated = np.zeros(self.n, dtype=bool)
        truncated = np.zeros(self.n, dtype=bool)
        status: list = [None] * self.n
        a = np.clip(actions, -1.0, 1.0)
        for c in self.cohorts:
            c.step(a, reward, terminated, truncated, status)
        self.last[:] = a
        return reward, terminated, truncated, status


class _Cohort:
    """Rows of the environments that started together, flown by one Loop."""

    def __init__(self, eps: Episodes, rows: list[int], flights: list[scenario.Scenario]):
        self.eps, self.rows, self.idx = eps, np.array(rows), rows
        self.loop = Loop.from_flights(flights, eps.controller, contract=False)
        self.tilt = np.deg2rad([f.limits.tilt_max_deg for f in flights])
        self.mass = np.array([f.limits.nominal_mass_kg for f in flights])
        s, r = flights[0], flights[0].rates
        self.hz = r.position_hz
        self.n_ticks = n_ticks = int(round(s.duration_s * r.position_hz))
        t = np.arange(n_ticks) * r.pos_dt
        start = np.array(self.loop.reference.pos)  # the reference at t = 0 starts there
        self.ahead = [sample(s.reference, start, t + tau).pos for tau in eps.task.lookahead_s]
        self.flying = np.ones(len(rows), dtype=bool)
        self.j = 0  # attitude periods into the position period (rotors mode)

    def observe(self, j: np.ndarray, obs: np.ndarray, last: np.ndarray) -> None:
        """Rows ``j`` (of this cohort) of ``obs`` from the Loop's measurement, ``last`` (n, 4)
        the actions just taken."""
        m, ref = self.loop.measurement, self.loop.reference
        rows = self.rows[j]
        k = min(int(round(self.loop.t[0] * self.hz)), self.n_ticks - 1)
        obs[rows] = observation(m.pos[j], m.vel[j], m.quat[j], m.omega[j], ref,
                                [ahead[k] for ahead in self.ahead], last[rows])

    def step(self, a, reward, terminated, truncated, status) -> None:
        eps, rows, loop = self.eps, self.rows, self.loop
        mine = np.array([eps.cohort[i] is self for i in self.idx]) & self.flying
        if not mine.any():
            return
        act = a[rows]
        err = eps.obs[rows, 0:3]
        if eps.task.mode == "attitude":
            cmd = attitude_command(act, self.mass, self.tilt, loop.reference.yaw)
            acc = cmd.acceleration
            loop.step(command=cmd)
        else:
            thrusts = (act + 1.0) * (0.5 * eps.rotor_max)
            acc = acceleration(thrusts.sum(axis=1), loop.measurement.euler, self.mass)
            loop.step(thrusts=thrusts)
            self.j = (self.j + 1) % eps.per_position
        cost = (err**2).sum(axis=1) + eps.task.effort_weight * (acc**2).sum(axis=1)
        reward[rows[mine]] = -(cost[mine] * (eps.dt / eps.duration))
        done = loop.done
        ended = mine & done
        if ended.any():
            if done.all():  # the Loop is over (its duration flown, or every flight ended)
                final = loop.log().status
                for j in np.flatnonzero(ended):
                    status[rows[j]] = final[j]
                    (truncated if final[j].completed else terminated)[rows[j]] = True
            else:  # the monitor ended these flights before the end
                terminated[rows[ended]] = True
            reward[rows[ended & ~(truncated[rows])]] -= eps.task.penalty
        self.flying &= ~done
        # nothing left to measure (the duration flown): the last tick's observation stays
        with contextlib.suppress(RuntimeError):
            self.observe(np.flatnonzero(mine), eps.obs, a)

