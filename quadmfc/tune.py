"""Tuning: a controller's numeric parameters by CMA-ES on a stated cost, the same budget for all.

The search (``cma``'s ask/tell) runs on the logarithm of each parameter component relative to
its starting value, within ``[start / SPAN, start * SPAN]``: every gain stays positive, and a
factor of two costs the same step at any scale. Components that start at 0 (an integral gain
set to none) are left there. Each generation's population is flown as one
``mujoco.batch.Batch`` per scenario, the candidates' parameters per flight
(:mod:`quadmfc.population`).

The cost of a candidate is the mean over the scenarios (and their seeds) of

    rmse_3d + effort_weight * control_effort_3d / duration_s

(m, and m^2/s^4 scaled by ``effort_weight`` in s^4/m: the effort per second of flight), and
``penalty`` for a flight that did not fly the whole scenario (diverged, crashed, flipped).
The budget is a number of flights; every controller tuned with the same budget and scenarios
has had the same effort. Deterministic for a seed.
"""

import dataclasses
import math
from collections.abc import Callable, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from quadmfc import metrics, sim
from quadmfc.population import _per_flight_param
from quadmfc.scenario import Scenario
from quadmfc.schema import ConfigError, Variant, to_toml

SPAN = 10.0  # each component searched within [start / SPAN, start * SPAN]
PENALTY = 10.0  # cost of a flight that ended early, m


@dataclasses.dataclass(frozen=True)
class Cost:
    """The cost's terms: ``effort_weight`` (s^4/m) on the effort per second, ``penalty`` (m)
    for a failed flight."""

    effort_weight: float = 0.0
    penalty: float = PENALTY


@dataclasses.dataclass(frozen=True)
class Result:
    """What a tuning found: the best parameters, their cost, and per generation the best and
    median cost of the population."""

    controller: str
    kind: str
    params: Any
    cost: float
    start_cost: float
    history: tuple[tuple[float, float], ...]
    flights: int

    def fragment(self, name: str | None = None) -> str:
        """A scenario TOML fragment: ``[controller.<name>_tuned]`` with kind and parameters."""
        name = name or f"{self.controller}_tuned"
        body = to_toml(self.params, docs=False).splitlines()
        head = [f"# tuned by quadmfc tune: cost {self.cost:.6g} (start {self.start_cost:.6g}) "
                f"after {self.flights} flights", f"[controller.{name}]", f'kind = "{self.kind}"']
        return "\n".join(head + body) + "\n"


AXES = ("x", "y", "z")


def _space(params: Any, names: Sequence[str]) -> list[tuple[str, int | None, float]]:
    """(field, component or None, start value) of every searched component: ``names`` are
    fields (``kp``) or components of a vector (``kp.z``); none: every numeric one."""
    wanted = {}
    for n in names:
        field, _, axis = n.partition(".")
        wanted.setdefault(field, set()).add(AXES.index(axis) if axis in AXES else None)
    out = []
    for f in dataclasses.fields(params):
        if (names and f.name not in wanted) or not _per_flight_param(params, f.name):
            continue
        v = getattr(params, f.name)
        comps = wanted.get(f.name, {None})
        if isinstance(v, tuple):
            out += [(f.name, j, float(x)) for j, x in enumerate(v)
                    if x != 0 and (None in comps or j in comps)]
        elif v != 0:
            out.append((f.name, None, float(v)))
    return out


def _with(params: Any, space, x: np.ndarray) -> Any:
    """``params`` with the searched components at start * exp(x)."""
    values = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    values = {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}
    for (name, j, start), xi in zip(space, x, strict=True):
        v = start * math.exp(float(xi))
        if j is None:
            values[name] = v
        else:
            values[name][j] = v
    return dataclasses.replace(params, **{k: tuple(v) if isinstance(v, list) else v
                                          for k, v in values.items()})


def evaluate(scenarios: Sequence[Scenario], controller: str, candidates: Sequence[Any],
             cost: Cost, seeds: int = 1) -> np.ndarray:
    """The cost of each candidate parameter set (one Batch per scenario and seed set)."""
    total = np.zeros(len(candidates))
    count = 0
    for s in scenarios:
        kind = s.controller[controller].kind
        flights = [dataclasses.replace(
            s, seed=s.seed + j,
            controller=MappingProxyType({**s.controller, controller: Variant(kind, p)}))
            for p in candidates for j in range(seeds)]
        log = sim.fly_flights(flights, controller)
        for i in range(len(flights)):
            m = metrics.compute(log, i)
            if not log.status[i].ok:
                c = cost.penalty
            else:
                c = m["rmse"]["3d"] + cost.effort_weight * m["control_effort"]["3d"] / (
                    s.duration_s)
            total[i // seeds] += c
        count += seeds
    return total / count


def tune(scenarios: Sequence[Scenario], controller: str, budget: int, params: Sequence[str] = (),
         cost: Cost = Cost(), popsize: int | None = None, seed: int = 1, seeds: int = 1,
         progress: Callable[[int], None] | None = None) -> Result:
    """Tune ``controller`` (a ``[controller.NAME]`` of every scenario, the same kind) within
    ``budget`` flights; ``params`` names the fields to tune (default all numeric ones)."""
    import cma

    first = scenarios[0].controller.get(controller)
    if first is None:
        raise ConfigError("--ctrl", controller, "unknown controller; the scenario has "
                          + ", ".join(scenarios[0].controller))
    start = first.params
    fields = {f.name for f in dataclasses.fields(start)}
    unknown = [p for p in params if p.partition(".")[0] not in fields
               or p.partition(".")[2] not in ("", *AXES)]
    if unknown:
        raise ConfigError("--param", unknown[0], "not a parameter of " + first.kind + "; it has "
                          + ", ".join(f.name for f in dataclasses.fields(start)))
    space = _space(start, params)
    if not space:
        raise ConfigError("--param", ",".join(params), "no numeric parameter to tune")
    per_candidate = len(scenarios) * seeds
    lam = popsize or 4 + int(3 * math.log(len(space)))
    generations = budget // (lam * per_candidate)
    if generations < 1:
        raise ConfigError("--budget", str(budget), f"expected at least {lam * per_candidate} "
                          f"flights (one generation of {lam} candidates x {per_candidate} "
                          "flights)")
    bound = math.log(SPAN)
    es = cma.CMAEvolutionStrategy(np.zeros(len(space)), 0.3 * bound, {
        "bounds": [-bound, bound], "popsize": lam, "seed": seed, "verbose": -9,
        "maxiter": generations})
    start_cost = float(evaluate(scenarios, controller, [start], cost, seeds)[0])
    best_x, best_cost, history, flights = np.zeros(len(space)), start_cost, [], per_candidate
    for _ in range(generations):
        xs = es.ask()
        costs = evaluate(scenarios, controller, [_with(start, space, x) for x in xs], cost,
                         seeds)
        es.tell(xs, costs.tolist())
        flights += len(xs) * per_candidate
        i = int(np.argmin(costs))
        if costs[i] < best_cost:
            best_cost, best_x = float(costs[i]), np.array(xs[i])
        history.append((float(costs.min()), float(np.median(costs))))
        if progress is not None:
            progress(len(xs) * per_candidate)
    return Result(controller, first.kind, _with(start, space, best_x), best_cost, start_cost,
                  tuple(history), flights)


def figure(result: Result, path, what: str) -> Any:
    """The cost per generation (best and median of the population), saved to ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from quadmfc.plots import save

    fig = Figure(figsize=(7, 4), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    gens = np.arange(1, len(result.history) + 1)
    best = np.minimum.accumulate([h[0] for h in result.history])
    ax.plot(gens, [h[1] for h in result.history], label="median of the generation")
    ax.plot(gens, [h[0] for h in result.history], label="best of the generation")
    ax.plot(gens, best, "k--", linewidth=1, label="best so far")
    ax.axhline(result.start_cost, color="grey", linestyle=":", label="start")
    ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_ylabel("cost")
    ax.set_title(f"tuning {result.controller} ({result.kind}) on {what}: {result.flights} "
                 "flights", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path)
