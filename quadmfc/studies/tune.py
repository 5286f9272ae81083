"""Tuning: a controller's numeric parameters on a stated cost, from several seeds, the same budget
per parameter for all.

The search runs on the logarithm of each parameter component relative to its starting value,
within ``[start / span, start * span]`` (``span`` default :data:`SPAN`): every gain stays
positive, and a factor of two costs the same step at any scale. Components that start at 0 (an
integral gain set to none) are left there. ``tie`` (say ``"xy"``) tunes the x and y components
of every vector parameter as one value (started at the geometric mean of their starts).

Method: CMA-ES (``cma``'s ask/tell, its normal draws from a numpy Generator of the seed, so a
seed is one search whatever else runs) for two or more searched values; for one value, where
CMA-ES does not work, a grid refine: each generation flies ``popsize`` points evenly spaced over
the current interval (offset by a random fraction of a spacing drawn from the seed), and the
next interval is the best point so far plus and minus one spacing, within the bounds.

Every controller is tuned from ``cma_seeds`` seeds (at least :data:`MIN_SEEDS`: a spread needs a
minimum, a median and a maximum), ``seed``, ``seed + 1``, ...; the seeds fly side by side, each
generation of all of them one ``mujoco.batch.Batch`` per scenario
(:mod:`quadmfc.flight.population`). The result is the best seed's parameters, with the minimum,
median and maximum over seeds of each seed's final (best) cost: the spread says how much a single
tuning can be trusted.

The budget is ``budget_per_param`` flights per searched value per seed: a seed flies
``generations = budget_per_param * values // (popsize * scenarios * seeds)`` generations of
``popsize`` candidates, each candidate once on every scenario and noise seed; the starting
parameters are flown once more (their cost is the start cost). Controllers tuned with the same
budget per parameter have had the same effort per searched value.

The cost of a candidate is the weighted mean over the scenarios (weights default equal, always
stated) of its mean over the noise seeds of each flight's cost:

- a flight that flew to the end (``Status.completed``):
  ``rmse_3d + effort_weight * control_effort_3d / duration_s`` (m, and m^2/s^4 scaled by
  ``effort_weight`` in s^4/m: the effort per second of flight);
- plus ``flag_penalty`` (m, default :data:`FLAG_PENALTY`) if it was flagged
  (``Status.flagged``: it flew to the end in a sustained oscillation);
- ``penalty`` (m, default :data:`PENALTY`) for a flight that did not fly the whole scenario
  (no_takeoff, controller_error, diverged, flipped, crashed).

A result within :data:`BOUND_MARGIN` (a factor, 5 %) of ``start / span`` or ``start * span`` is
on a bound: said in :attr:`Result.on_bound`, the fragment's comment and the warnings (widen it
with a larger ``span``). Deterministic for the seeds; with a :class:`State`, each finished
generation is kept (atomically) and a rerun of the same tuning resumes from it, with the same
result as a tuning never interrupted.

Why above 400 lines: the search space, the optimiser (CMA-ES or the grid refine), the state
kept for a resume and the result are one algorithm whose pieces are tested through
:func:`tune` together (a resumed tuning must equal one never interrupted).
"""

import dataclasses
import json
import math
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from quadmfc import scenario as scenario_mod
from quadmfc.flight import sim
from quadmfc.flight.flightlog import FLAGGED, OK
from quadmfc.flight.population import per_flight_param
from quadmfc.outputs import metrics
from quadmfc.scenario import SEED_END, Scenario
from quadmfc.schema import ConfigError, Variant, to_table, to_toml

SPAN = 10.0  # each component searched within [start / SPAN, start * SPAN] by default
MAX_SPAN = 1e6  # wider, a search of gains a million times the start is no longer a tuning
PENALTY = 10.0  # cost of a flight that ended early, m
FLAG_PENALTY = 1.0  # added to the cost of a flagged (oscillating) flight, m
MIN_SEEDS = 3  # tuning seeds at the least: a minimum, a median and a maximum
MIN_POPSIZE = 3  # the 1-D refine shrinks its interval by 2 / popsize per generation
SEED_LIMIT = 2**32  # tuning seeds are in [0, 2^32), as numpy's legacy seeds
BOUND_MARGIN = 1.05  # a result within this factor of a bound is on it
AXES = ("x", "y", "z")


def _finite(option: str, value: float, low: float, strict: bool = False) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value)
            and (value > low if strict else value >= low)):
        raise ConfigError(option, str(value), f"expected a finite number {'>' if strict else '>='}"
                          f" {low:g}")


@dataclasses.dataclass(frozen=True)
class Cost:
    """The cost's terms: ``effort_weight`` (s^4/m) on the effort per second, ``penalty`` (m)
    for a failed flight, ``flag_penalty`` (m) added for a flagged one."""

    effort_weight: float = 0.0
    penalty: float = PENALTY
    flag_penalty: float = FLAG_PENALTY

    def __post_init__(self) -> None:
        _finite("--effort-weight", self.effort_weight, 0.0)
        _finite("--penalty", self.penalty, 0.0, strict=True)
        _finite("--flag-penalty", self.flag_penalty, 0.0)


@dataclasses.dataclass(frozen=True)
class Dim:
    """One searched value: ``field``'s components ``comps`` (None: a scalar), all set to
    ``start * exp(x)``."""

    field: str
    comps: tuple[int | None, ...]
    start: float

    @property
    def name(self) -> str:
        return self.field if self.comps == (None,) else (
            f"{self.field}." + "".join(AXES[j] for j in self.comps))


@dataclasses.dataclass(frozen=True)
class Candidates:
    """What a population cost: per candidate and scenario the mean cost over the noise seeds,
    and the counts of failed and flagged flights."""

    cost: np.ndarray  # (candidates, scenarios)
    failed: np.ndarray
    flagged: np.ndarray

    def to_json(self) -> dict[str, list]:
        return {"cost": self.cost.tolist(), "failed": self.failed.tolist(),
                "flagged": self.flagged.tolist()}

    @classmethod
    def from_json(cls, d: dict[str, list]) -> "Candidates":
        return cls(np.array(d["cost"], dtype=float), np.array(d["failed"], dtype=int),
                   np.array(d["flagged"], dtype=int))


@dataclasses.dataclass(frozen=True)
class SeedResult:
    """One seed's search: its best parameters, their weighted and per-scenario cost, the
    failed and flagged flights of that best (per scenario), and per generation the best and
    median weighted cost of the population."""

    seed: int
    params: Any
    cost: float
    costs: tuple[float, ...]
    failed: tuple[int, ...]
    flagged: tuple[int, ...]
    history: tuple[tuple[float, float], ...]


@dataclasses.dataclass(frozen=True)
class Result:
    """What a tuning found: the best seed's parameters (``params``, ``cost``, per-scenario
    ``costs``), every seed's result, the start's cost, and what the reader must be told."""

    controller: str
    kind: str
    params: Any
    cost: float
    start_cost: float
    history: tuple[tuple[float, float], ...]  # the best seed's
    flights: int
    scenarios: tuple[str, ...] = ()
    weights: tuple[float, ...] = ()
    costs: tuple[float, ...] = ()
    start_costs: tuple[float, ...] = ()
    seeds: tuple[SeedResult, ...] = ()
    dims: tuple[str, ...] = ()
    method: str = "cma-es"
    span: float = SPAN
    budget_per_param: int = 0
    on_bound: tuple[str, ...] = ()  # "kp.x at start*10" of each searched value on a bound
    statuses: tuple[tuple[str, int], ...] = ()  # every flight flown, by status code
    warnings: tuple[str, ...] = ()

    @property
    def spread(self) -> tuple[float, float, float]:
        """The minimum, median and maximum over seeds of each seed's final cost."""
        c = [s.cost for s in self.seeds] or [self.cost]
        return float(min(c)), float(np.median(c)), float(max(c))

    def fragment(self, name: str | None = None) -> str:
        """A scenario TOML fragment: ``[controller.<name>_tuned]`` with kind and parameters,
        and comments saying how it was found and what to beware of."""
        name = name or f"{self.controller}_tuned"
        body = to_toml(self.params, docs=False).splitlines()
        lo, med, hi = self.spread
        head = [f"# tuned by quadmfc tune ({self.method}, {len(self.seeds)} seeds, this the "
                f"best): cost {self.cost:.6g} (start {self.start_cost:.6g}); over seeds min "
                f"{lo:.6g} median {med:.6g} max {hi:.6g}; {self.flights} flights"]
        if self.scenarios:
            head.append("# per scenario (weight): " + ", ".join(
                f"{s} {c:.6g} ({w:g})" for s, c, w in
                zip(self.scenarios, self.costs, self.weights, strict=True)))
        head += [f"# WARNING: {w}" for w in self.warnings]
        head += [f"[controller.{name}]", f'kind = "{self.kind}"']
        return "\n".join(head + body) + "\n"


def _space(params: Any, names: Sequence[str], tie: str = "") -> list[Dim]:
    """The searched values: ``names`` are fields (``kp``) or components of a vector
    (``kp.z``); none: every numeric one. Components in ``tie`` are one value per field."""
    wanted: dict[str, set] = {}
    for n in names:
        field, _, axis = n.partition(".")
        wanted.setdefault(field, set()).add(AXES.index(axis) if axis in AXES else None)
    tied = {AXES.index(a) for a in tie}
    out = []
    for f in dataclasses.fields(params):
        if (names and f.name not in wanted) or not per_flight_param(params, f.name):
            continue
        v = getattr(params, f.name)
        comps = wanted.get(f.name, {None})
        if isinstance(v, tuple):
            searched = [j for j, x in enumerate(v) if x != 0 and (None in comps or j in comps)]
            group = [j for j in searched if j in tied]
            if len(group) > 1:
                start = math.exp(sum(math.log(abs(v[j])) for j in group) / len(group))
                out.append(Dim(f.name, tuple(group), math.copysign(start, v[group[0]])))
            out += [Dim(f.name, (j,), float(v[j])) for j in searched
                    if len(group) < 2 or j not in group]
        elif v != 0:
            out.append(Dim(f.name, (None,), float(v)))
    return sorted(out, key=lambda d: ([f.name for f in dataclasses.fields(params)].index(
        d.field), d.comps[0] or 0))


def _with(params: Any, space: Sequence[Dim], x: np.ndarray) -> Any:
    """``params`` with the searched components at start * exp(x)."""
    values = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    values = {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}
    for d, xi in zip(space, x, strict=True):
        v = d.start * math.exp(float(xi))
        for j in d.comps:
            if j is None:
                values[d.field] = v
            else:
                values[d.field][j] = v
    return dataclasses.replace(params, **{k: tuple(v) if isinstance(v, list) else v
                                          for k, v in values.items()})


def fly(scenarios: Sequence[Scenario], controller: str, candidates: Sequence[Any], cost: Cost,
        seeds: int = 1, statuses: Counter | None = None) -> Candidates:
    """Each candidate parameter set flown on every scenario and noise seed (one Batch per
    scenario); ``statuses`` (if given) counts every flight's status code."""
    n = len(candidates)
    out = Candidates(np.zeros((n, len(scenarios))), np.zeros((n, len(scenarios)), dtype=int),
                     np.zeros((n, len(scenarios)), dtype=int))
    for k, s in enumerate(scenarios):
        kind = s.controller[controller].kind
        flights = [dataclasses.replace(
            s, seed=s.seed + j,
            controller=MappingProxyType({**s.controller, controller: Variant(kind, p)}))
            for p in candidates for j in range(seeds)]
        log = sim.fly_flights(flights, controller)
        for i in range(len(flights)):
            st = log.status[i]
            if statuses is not None:
                statuses[st.code] += 1
            c = cost.penalty
            if st.completed:
                m = metrics.compute(log, i)
                c = m["rmse"]["3d"] + cost.effort_weight * m["control_effort"]["3d"] / (
                    s.duration_s)
                c = c + cost.flag_penalty if st.flagged else c
                if not math.isfinite(c):  # a flight that flew but measured nothing usable
                    c = cost.penalty
            out.failed[i // seeds, k] += not st.completed
            out.flagged[i // seeds, k] += st.flagged
            out.cost[i // seeds, k] += c / seeds
    return out


def _weights(scenarios: Sequence[Scenario], weights: Sequence[float] | None) -> np.ndarray:
    if weights is None:
        return np.ones(len(scenarios))
    if len(weights) != len(scenarios):
        raise ConfigError("--weight", str(list(weights)), f"expected {len(scenarios)} weights, "
                          "one per scenario")
    for s, w in zip(scenarios, weights, strict=True):
        _finite(f"--weight {s.name}", w, 0.0)
    if not any(weights):
        raise ConfigError("--weight", "", "every weight is 0; expected at least one above 0")
    return np.array(weights, dtype=float)


def evaluate(scenarios: Sequence[Scenario], controller: str, candidates: Sequence[Any],
             cost: Cost, seeds: int = 1, weights: Sequence[float] | None = None) -> np.ndarray:
    """The cost of each candidate parameter set: the weighted mean over scenarios."""
    w = _weights(scenarios, weights)
    return fly(scenarios, controller, candidates, cost, seeds).cost @ w / w.sum()


class _GridRefine:
    """The 1-D search (CMA-ES needs two dimensions): see the module's docstring."""

    def __init__(self, bound: float, popsize: int, seed: int):
        self.lo, self.hi, self.bound, self.lam = -bound, bound, bound, popsize
        self.rng = np.random.default_rng(seed)
        self.best = (math.inf, 0.0)

    def ask(self) -> list[np.ndarray]:
        h = (self.hi - self.lo) / self.lam
        u = self.rng.random()
        return [np.array([self.lo + (i + u) * h]) for i in range(self.lam)]

    def tell(self, xs: Sequence[np.ndarray], costs: Sequence[float]) -> None:
        h = (self.hi - self.lo) / self.lam
        i = int(np.argmin(costs))
        if costs[i] < self.best[0]:
            self.best = (float(costs[i]), float(xs[i][0]))
        c = self.best[1]
        self.lo, self.hi = max(-self.bound, c - h), min(self.bound, c + h)


def _optimizer(n: int, bound: float, popsize: int, seed: int, generations: int):
    if n == 1:
        return _GridRefine(bound, popsize, seed)
    import cma

    rng = np.random.default_rng(seed)
    return cma.CMAEvolutionStrategy(np.zeros(n), 0.3 * bound, {
        "bounds": [-bound, bound], "popsize": popsize, "seed": math.nan, "verbose": -9,
        "randn": lambda *shape: rng.standard_normal(shape), "maxiter": generations})


class State:
    """A tuning's finished generations in a JSON file, written atomically after each; ``stamp``
    is everything that decides the result, so only the same tuning resumes from it."""

    def __init__(self, path: Path, stamp: dict[str, Any]):
        self.path, self.stamp = Path(path), stamp
        self.data: dict[str, Any] = {"stamp": stamp, "start": None, "generations": []}
        self.error: OSError | None = None  # the first failed write: nothing kept after it

    def load(self) -> int:
        """Read the file, if any; the number of finished generations in it. ConfigError if it
        holds another tuning's."""
        if not self.path.exists():
            return 0
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            other = data["stamp"] != json.loads(json.dumps(self.stamp))
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ConfigError(str(self.path), "", f"cannot read it as a tuning's state ({err});"
                              " remove it or choose another --out") from None
        if other:
            raise ConfigError(str(self.path), "", "holds another tuning's finished generations;"
                              " remove it or choose another --out")
        self.data = data
        return len(data["generations"])

    def save(self) -> None:
        """Write the file; a failed write (a full disk) is kept in ``error`` and the tuning
        goes on without a state (the file left holds what was kept before)."""
        from quadmfc.outputs.outfile import replacing

        if self.error is not None:
            return
        try:
            with replacing(self.path) as tmp:
                tmp.write_text(json.dumps(self.data), encoding="utf-8")
        except OSError as err:
            self.error = err

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during a tuning: ``done`` of ``generations`` finished (kept in the state, if
    any), ``best`` the best weighted cost so far (None before any generation)."""

    def __init__(self, done: int, generations: int, best: float | None):
        super().__init__(f"{done} of {generations} generations")
        self.done, self.generations, self.best = done, generations, best


def check(scenarios: Sequence[Scenario], controller: str, params: Sequence[str] = (),
          tie: str = "", span: float = SPAN, cma_seeds: int = MIN_SEEDS, seed: int = 1,
          seeds: int = 1) -> tuple[Any, list[Dim]]:
    """The start parameters and the searched values; ConfigError naming the input."""
    if not scenarios:
        raise ConfigError("scenarios", "", "expected at least one scenario")
    if isinstance(cma_seeds, bool) or not isinstance(cma_seeds, int) or cma_seeds < MIN_SEEDS:
        raise ConfigError("--cma-seeds", str(cma_seeds), f"expected an integer >= {MIN_SEEDS} "
                          "(a spread over seeds needs a minimum, a median and a maximum)")
    if (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0
            or seed + cma_seeds > SEED_LIMIT):
        raise ConfigError("--rng-seed", str(seed), f"expected an integer in [0, "
                          f"{SEED_LIMIT - cma_seeds}]: the {cma_seeds} seeds from it must be "
                          "below 2^32")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ConfigError("--seeds", str(seeds), "expected an integer >= 1 (noise seeds per "
                          "scenario)")
    for s in scenarios:
        if s.seed + seeds > SEED_END:
            raise ConfigError("--seeds", str(seeds), f"scenario {s.name}'s seed {s.seed} + "
                              f"{seeds} noise seeds passes 2^63")
    names = [s.name for s in scenarios]
    for name in names:
        if names.count(name) > 1:
            raise ConfigError(name, "", "the scenario is given twice (by its name)")
    first = scenarios[0].controller.get(controller)
    for s in scenarios:
        entry = s.controller.get(controller)
        if entry is None:
            raise ConfigError("--ctrl", controller, f"unknown controller in scenario {s.name}; "
                              "it has " + ", ".join(s.controller))
        if entry.kind != first.kind:
            raise ConfigError("--ctrl", controller, f"is {first.kind} in {scenarios[0].name} "
                              f"but {entry.kind} in {s.name}; tune one kind at a time")
        if entry.params != first.params:
            raise ConfigError("--ctrl", controller, f"has other parameters in {s.name} than in "
                              f"{scenarios[0].name}; tuning starts from one set")
    start = first.params
    fields = {f.name for f in dataclasses.fields(start)}
    unknown = [p for p in params if p.partition(".")[0] not in fields
               or p.partition(".")[2] not in ("", *AXES)]
    if unknown:
        raise ConfigError("--param", unknown[0], "not a parameter of " + first.kind + "; it has "
                          + ", ".join(f.name for f in dataclasses.fields(start)))
    if tie and (len(set(tie)) != len(tie) or len(tie) < 2 or set(tie) - set(AXES)):
        raise ConfigError("--tie", tie, "expected two or three distinct axes of x, y, z "
                          "(say xy)")
    _finite("--span", span, 1.0, strict=True)
    if span > MAX_SPAN:
        raise ConfigError("--span", str(span), f"expected at most {MAX_SPAN:g} (the search spans "
                          "start / SPAN to start * SPAN)")
    space = _space(start, params, tie)
    if not space:
        raise ConfigError("--param", ",".join(params), "no numeric parameter to tune")
    return start, space


def plan(n_dims: int, n_scenarios: int, budget_per_param: int, popsize: int | None,
         seeds: int) -> tuple[int, int]:
    """(population size, generations per seed); ConfigError if the budget buys none."""
    lam = popsize if popsize is not None else 4 + int(3 * math.log(n_dims))
    if isinstance(lam, bool) or not isinstance(lam, int) or lam < MIN_POPSIZE:
        raise ConfigError("--popsize", str(popsize), f"expected an integer >= {MIN_POPSIZE}")
    per_generation = lam * n_scenarios * seeds
    if (isinstance(budget_per_param, bool) or not isinstance(budget_per_param, int)
            or budget_per_param < 1 or budget_per_param * n_dims < per_generation):
        raise ConfigError("--budget-per-param", str(budget_per_param),
                          f"expected at least {math.ceil(per_generation / n_dims)} flights per "
                          f"parameter ({n_dims} tuned): one generation of {lam} candidates x "
                          f"{n_scenarios * seeds} flights")
    return lam, budget_per_param * n_dims // per_generation


def stamp(scenarios: Sequence[Scenario], controller: str, budget_per_param: int,
          params: Sequence[str], cost: Cost, popsize: int | None, seed: int, seeds: int,
          cma_seeds: int, span: float, tie: str, weights: Sequence[float] | None) -> dict:
    """Everything that decides a tuning's result, as JSON (the state file's key)."""
    from quadmfc.versions import versions

    return {"scenarios": [to_table(s) for s in scenarios], "controller": controller,
            "budget_per_param": budget_per_param, "params": list(params),
            "cost": dataclasses.asdict(cost), "popsize": popsize, "rng_seed": seed,
            "seeds": seeds, "cma_seeds": cma_seeds, "span": span, "tie": tie,
            "weights": None if weights is None else list(weights), "versions": versions()}


def tune(scenarios: Sequence[Scenario], controller: str, budget_per_param: int = 100,
         params: Sequence[str] = (), cost: Cost = Cost(), popsize: int | None = None,
         seed: int = 1, seeds: int = 1, cma_seeds: int = MIN_SEEDS, span: float = SPAN,
         tie: str = "", weights: Sequence[float] | None = None,
         progress: Callable[[int], None] | None = None, state: State | None = None) -> Result:
    """Tune ``controller`` (a ``[controller.NAME]`` of every scenario, the same kind and
    parameters) from ``cma_seeds`` seeds ``seed, seed + 1, ...``, each with ``budget_per_param``
    flights per searched value; ``params`` names the fields or components to tune (default all
    numeric ones). ``progress`` is called with the flights of each generation; ``state`` keeps
    and resumes finished generations. Ctrl-C raises :class:`Interrupted`."""
    # a user kind's table is validated as it flies (scenario.flown), before it is a start point
    scenarios = [scenario_mod.flown(s, controller) if controller in s.controller else s
                 for s in scenarios]
    start, space = check(scenarios, controller, params, tie, span, cma_seeds, seed, seeds)
    w = _weights(scenarios, weights)
    lam, generations = plan(len(space), len(scenarios), budget_per_param, popsize, seeds)
    bound = math.log(span)
    statuses: Counter = Counter()
    per_candidate = len(scenarios) * seeds

    def weighted(c: Candidates) -> np.ndarray:
        return c.cost @ w / w.sum()

    done = state.load() if state is not None else 0
    if state is not None and state.data["start"] is not None:
        start_c = Candidates.from_json(state.data["start"])
        statuses.update(state.data["start_statuses"])
    else:
        start_c = fly(scenarios, controller, [start], cost, seeds, statuses)
        if state is not None:
            state.data.update(start=start_c.to_json(), start_statuses=dict(statuses))
            state.save()
    if progress is not None:
        progress(per_candidate)
    opts = [_optimizer(len(space), bound, lam, seed + k, generations) for k in range(cma_seeds)]
    # per seed: the best weighted cost so far, its x, and (its generation's costs, its row);
    # the start until a candidate does better, so a tuning never returns worse than it began
    best = [(float(weighted(start_c)[0]), np.zeros(len(space)), (start_c, 0)) for _ in opts]
    history: list[list[tuple[float, float]]] = [[] for _ in opts]
    for g in range(generations):
        xs = [o.ask() for o in opts]
        kept = state.data["generations"][g] if state is not None and g < done else None
        if kept is not None and not all(
                np.array_equal(np.array(k["x"], dtype=float), np.array(x, dtype=float))
                for k, x in zip(kept, xs, strict=True)):
            # the searches asked otherwise than when the state was written: fly from here on
            del state.data["generations"][g:]
            kept, done = None, g
        if kept is not None:
            flown = [Candidates.from_json(k) for k in kept]
            for k in kept:
                statuses.update(k["statuses"])
        else:
            counts: Counter = Counter()
            try:
                every = fly(scenarios, controller,
                            [_with(start, space, x) for xk in xs for x in xk], cost, seeds,
                            counts)
            except KeyboardInterrupt:
                raise Interrupted(g, generations, min(b[0] for b in best) if g else None
                                  ) from None
            statuses.update(counts)
            flown = [Candidates(every.cost[k * lam:(k + 1) * lam],
                                every.failed[k * lam:(k + 1) * lam],
                                every.flagged[k * lam:(k + 1) * lam]) for k in range(len(opts))]
            if state is not None:
                # the statuses of the whole generation are kept with the first seed's entry
                state.data["generations"].append([
                    {"x": np.array(x).tolist(), **c.to_json(),
                     "statuses": dict(counts) if k == 0 else {}}
                    for k, (x, c) in enumerate(zip(xs, flown, strict=True))])
                state.save()
        for k, (o, x, c) in enumerate(zip(opts, xs, flown, strict=True)):
            costs = weighted(c)
            o.tell(x, costs.tolist())
            i = int(np.argmin(costs))
            if costs[i] < best[k][0]:
                best[k] = (float(costs[i]), np.array(x[i]), (c, i))
            history[k].append((float(costs.min()), float(np.median(costs))))
        if progress is not None:
            progress(len(opts) * lam * per_candidate)
    return _result(scenarios, controller, start, space, start_c, w, best, history, span,
                   budget_per_param, seed, statuses,
                   per_candidate * (1 + len(opts) * generations * lam))


def _result(scenarios, controller, start, space, start_c, w, best, history, span,
            budget_per_param, seed, statuses, flights) -> Result:
    seeds = []
    for k, ((c, x, (rows, i)), hist) in enumerate(zip(best, history, strict=True)):
        seeds.append(SeedResult(seed + k, _with(start, space, x), c,
                                tuple(float(v) for v in rows.cost[i]),
                                tuple(int(v) for v in rows.failed[i]),
                                tuple(int(v) for v in rows.flagged[i]), tuple(hist)))
    top = min(range(len(seeds)), key=lambda k: seeds[k].cost)
    b = seeds[top]
    edge = math.log(span) - math.log(BOUND_MARGIN)
    on_bound = tuple(f"{d.name} at start{'*' if xi > 0 else '/'}{span:g}"
                     for d, xi in zip(space, best[top][1], strict=True) if abs(xi) >= edge)
    names = tuple(s.name for s in scenarios)
    warnings = []
    if on_bound:
        warnings.append("on a bound of the search: " + ", ".join(on_bound)
                        + "; widen it with --span")
    for name, failed, flagged in zip(names, b.failed, b.flagged, strict=True):
        if failed:
            warnings.append(f"the tuned parameters failed {failed} of their flights on {name}")
        if flagged:
            warnings.append(f"the tuned parameters oscillated (flagged) in {flagged} of their "
                            f"flights on {name}")
    if not any(n for code, n in statuses.items() if code == OK or code in FLAGGED):
        warnings.append("every flight of the tuning failed: these parameters are not a tuning")
    return Result(controller, scenarios[0].controller[controller].kind, b.params, b.cost,
                  float(start_c.cost[0] @ w / w.sum()), b.history, flights, names,
                  tuple(float(v) for v in w), b.costs, tuple(float(v) for v in start_c.cost[0]),
                  tuple(seeds), tuple(d.name for d in space),
                  "cma-es" if len(space) > 1 else "grid-refine", span, budget_per_param,
                  on_bound, tuple(sorted(statuses.items())), tuple(warnings))


def figure(result: Result, path, what: str) -> Any:
    """The cost per generation (the best seed's best and median of the population, every
    seed's best so far), saved to ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from quadmfc.outputs.plots import save

    fig = Figure(figsize=(7, 4), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    gens = np.arange(1, len(result.history) + 1)
    ax.plot(gens, [h[1] for h in result.history], label="median of the generation (best seed)")
    ax.plot(gens, [h[0] for h in result.history], label="best of the generation (best seed)")
    for s in result.seeds:
        ax.plot(gens, np.minimum.accumulate([h[0] for h in s.history]), "k--", linewidth=0.8,
                alpha=0.6, label="best so far, each seed" if s is result.seeds[0] else None)
    ax.axhline(result.start_cost, color="grey", linestyle=":", label="start")
    ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_ylabel("cost")
    lo, med, hi = result.spread
    ax.set_title(f"tuning {result.controller} ({result.kind}) on {what}: {result.flights} "
                 f"flights, {len(result.seeds)} seeds: {lo:.4g} / {med:.4g} / {hi:.4g}",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path)
