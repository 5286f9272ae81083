"""``quadmfc report``: the project's results as a self-contained HTML page and a Markdown twin.

Everything in it is flown when the report is made, and every sentence about the data is made
from the numbers (never written by hand):

1. each bundled scenario with every built-in controller at its stated gains and with gains tuned
   by CMA-ES on the same cost and budget: a metrics table, the paper's figures, and which
   controller wins each row and by how much;
2. robustness sweeps (nominal-mass error, sensor delay, and the gust's strength where the world
   has gusts): the median and the 5-95 % band of each controller's RMSE against the swept key,
   the failure rates, and the best controller at the hardest point with a 95 % bootstrap
   interval;
3. the iPD's stability map (:mod:`quadmfc.stabilitymap`): predicted, and flown in the full
   report;
4. the tuning histories.

Each figure says what was flown; the versions, seeds and the command that reproduces each
number are on the page. ``quick`` flies shorter scenarios, fewer seeds and a small tuning
budget, to check the machinery in under a minute.
"""

import base64
import dataclasses
import html
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadmfc import controllers, metrics, scenario, sim, sweep, tune
from quadmfc.schema import Variant
from quadmfc.versions import versions

# (metric, axis, what it says): the rows of each scenario's table; lower |value| is better.
ROWS = (("rmse", "3d", "RMSE, m"), ("max_abs_error", "3d", "largest error after arrival, m"),
        ("steady_state_error", "3d", "steady-state error, m"),
        ("settling_time_s", "3d", "2 % settling time, s"),
        ("disturbance_peak_m", "3d", "peak deviation under the disturbance, m"),
        ("control_effort", "3d", "control effort, m^2/s^3"))
TUNING_SET = ("square", "payload")


@dataclasses.dataclass(frozen=True)
class Plan:
    """How much to fly: ``quick`` checks the machinery; the full plan is the report."""

    duration_s: float | None  # None: each scenario's own
    budget: int  # tuning flights per controller
    seeds: int  # sweep seeds per point
    points: int  # sweep points per axis
    sweep_duration_s: float
    popsize: int | None  # CMA-ES's; None: its default for the number of parameters

    @classmethod
    def of(cls, quick: bool) -> "Plan":
        if quick:
            return cls(duration_s=4.0, budget=16, seeds=1, points=3, sweep_duration_s=4.0,
                       popsize=4)
        return cls(duration_s=None, budget=600, seeds=10, points=7, sweep_duration_s=20.0,
                   popsize=None)


@dataclasses.dataclass
class Page:
    """The report as it is built: (kind, content) blocks, rendered to HTML and Markdown."""

    folder: Path
    blocks: list[tuple[str, Any]] = dataclasses.field(default_factory=list)

    def heading(self, text: str, level: int = 2) -> None:
        self.blocks.append(("h", (level, text)))

    def text(self, text: str) -> None:
        self.blocks.append(("p", text))

    def code(self, text: str) -> None:
        self.blocks.append(("code", text))

    def table(self, rows: list[list[str]]) -> None:
        self.blocks.append(("table", rows))

    def figure(self, path: Path, caption: str) -> None:
        self.blocks.append(("img", (path, caption)))

    def html(self, title: str) -> str:
        out = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
               "</title><style>body{font-family:sans-serif;max-width:1100px;margin:auto;"
               "padding:1em}table{border-collapse:collapse}td,th{border:1px solid #ccc;"
               "padding:3px 8px;text-align:right}td:first-child,th:first-child{text-align:"
               "left}img{max-width:100%}figcaption{color:#555;font-size:90%}pre{background:"
               "#f4f4f4;padding:.5em;overflow-x:auto}</style></head><body>",
               f"<h1>{html.escape(title)}</h1>"]
        for kind, c in self.blocks:
            if kind == "h":
                out.append(f"<h{c[0]}>{html.escape(c[1])}</h{c[0]}>")
            elif kind == "p":
                out.append(f"<p>{html.escape(c)}</p>")
            elif kind == "code":
                out.append(f"<pre>{html.escape(c)}</pre>")
            elif kind == "table":
                head = "".join(f"<th>{html.escape(x)}</th>" for x in c[0])
                body = "".join("<tr>" + "".join(f"<td>{html.escape(x)}</td>" for x in r)
                               + "</tr>" for r in c[1:])
                out.append(f"<table><tr>{head}</tr>{body}</table>")
            else:  # a figure, inlined so that the page is one self-contained file
                data = base64.b64encode((self.folder / c[0]).read_bytes()).decode()
                out.append(f"<figure><img src='data:image/png;base64,{data}' alt=''>"
                           f"<figcaption>{html.escape(c[1])}</figcaption></figure>")
        out.append("</body></html>")
        return "\n".join(out)

    def markdown(self, title: str) -> str:
        out = [f"# {title}", ""]
        for kind, c in self.blocks:
            if kind == "h":
                out += ["#" * c[0] + " " + c[1], ""]
            elif kind == "p":
                out += [c, ""]
            elif kind == "code":
                out += ["```", c, "```", ""]
            elif kind == "table":
                out.append("| " + " | ".join(c[0]) + " |")
                out.append("|" + "---|" * len(c[0]))
                out += ["| " + " | ".join(r) + " |" for r in c[1:]]
                out.append("")
            else:
                out += [f"![{c[1]}]({c[0]})", "", f"*{c[1]}*", ""]
        return "\n".join(out)


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.3g}"


def _overrides(plan: Plan) -> list[str]:
    return [] if plan.duration_s is None else [f"duration_s={plan.duration_s}"]


NUMERICAL_ZERO = 1e-9  # below this a metric is round-off, and equal values tie


def _winners(names: Sequence[str], values: Sequence[float | None], what: str) -> str:
    """A sentence on who wins a row and by how much (lower |value| wins)."""
    known = [(abs(v), n) for n, v in zip(names, values, strict=True) if v is not None]
    failed = [n for n, v in zip(names, values, strict=True) if v is None]
    if len(known) < 2:
        return ""
    known.sort()
    (best, who), (second, runner) = known[0], known[1]
    if known[-1][0] < NUMERICAL_ZERO:
        out = f"{what}: all at round-off (below {NUMERICAL_ZERO:g}), a tie."
    elif second < NUMERICAL_ZERO or best == second:
        tied = [n for v, n in known if v <= max(second, NUMERICAL_ZERO)]
        out = (f"{what}: {', '.join(tied)} tie for best ({_fmt(second)}); worst "
               f"{known[-1][1]} ({_fmt(known[-1][0])}).")
    else:
        ratio = f"{second / best:.3g} times lower than {runner}'s" if best > 0 else "zero"
        out = (f"{what}: {who} is best ({_fmt(best)}), {ratio}; worst {known[-1][1]} "
               f"({_fmt(known[-1][0])}).")
    if failed:
        out += (" No value (the flight ended early or the metric is undefined) for "
                + ", ".join(failed) + ".")
    return out


def _scenario_section(page: Page, name: str, plan: Plan, tuned: dict[str, Any]) -> None:
    from quadmfc import plots

    s = scenario.load(name, _overrides(plan))
    s = _with_tuned(s, tuned)
    names = [*s.controllers, *tuned]
    logs = [sim.fly(s, c) for c in names]
    ms = [metrics.compute(log) for log in logs]
    page.heading(f"{name}: {s.description}")
    rows = [["measure", *names]]
    sentences = []
    for metric, axis, what in ROWS:
        if metric not in ms[0]:
            continue
        values = [m[metric][axis] for m in ms]
        if all(v is None for v in values):
            continue
        rows.append([what, *(_fmt(v) for v in values)])
        sentence = _winners(names, values, what)
        if sentence:
            sentences.append(sentence)
    rows.append(["status", *(log.status[0].code for log in logs)])
    page.table(rows)
    page.text(" ".join(sentences))
    figure = Path(f"{name}.png")
    plots.figure(logs, page.folder / figure, ", ".join(_overrides(plan)))
    page.figure(figure, f"{name} flown with " + ", ".join(names)
                + (f" ({', '.join(_overrides(plan))})" if _overrides(plan) else "")
                + "; *_tuned: the gains tuned below. Reproduce: quadmfc compare " + name
                + "".join(f" --set {o}" for o in _overrides(plan)))


def _with_tuned(s: scenario.Scenario, tuned: dict[str, Any]) -> scenario.Scenario:
    from types import MappingProxyType

    table = dict(s.controller)
    for name, result in tuned.items():
        table[name] = Variant(result.kind, result.params)
    return dataclasses.replace(s, controller=MappingProxyType(table))


def _tuning(page: Page, plan: Plan, progress: Callable[[str], None]) -> dict[str, Any]:
    page.heading("Tuning: every controller, the same cost and budget")
    cost = tune.Cost(effort_weight=0.01)
    scenarios = [scenario.load(n, _overrides(plan)) for n in TUNING_SET]
    page.text(f"Each controller's numeric parameters were tuned by CMA-ES on the mean over "
              f"{', '.join(TUNING_SET)} of RMSE + {cost.effort_weight} x control effort per "
              f"second, {cost.penalty} m for a failed flight, with a budget of {plan.budget} "
              "flights each and CMA-ES seed 1.")
    out, rows = {}, [["controller", "cost at stated gains", "cost tuned", "flights"]]
    for name in scenarios[0].controllers:
        progress(f"tuning {name}")
        result = tune.tune(scenarios, name, plan.budget, cost=cost, popsize=plan.popsize,
                           seed=1)
        out[f"{name}_tuned"] = result
        rows.append([name, _fmt(result.start_cost), _fmt(result.cost), str(result.flights)])
        if result.history:
            fig = Path(f"tune-{name}.png")
            tune.figure(result, page.folder / fig, " + ".join(TUNING_SET))
            page.figure(fig, f"tuning {name} on {' + '.join(TUNING_SET)}: best and median "
                        f"cost per generation. Reproduce: quadmfc tune {' '.join(TUNING_SET)} "
                        f"--ctrl {name} --budget {plan.budget} --effort-weight "
                        f"{cost.effort_weight}")
    page.table(rows)
    best = min(out.values(), key=lambda r: r.cost)
    page.text(f"After tuning, {best.controller} has the lowest cost ({_fmt(best.cost)}); "
              + "; ".join(f"{r.controller} {_fmt(r.cost)} (from {_fmt(r.start_cost)})"
                          for r in out.values()) + ".")
    page.code("\n".join(r.fragment().rstrip() for r in out.values()))
    return out


# (title, scenario, overrides, grid axis): the robustness sweeps
SWEEPS = (
    ("nominal-mass error", "hover", ("start.on_floor=false", "start.position_m=[0, 0, 1]",
                                     "sensors.position.std_m=0.002",
                                     "sensors.velocity.std_mps=0.01"),
     "limits.nominal_mass_kg", (0.5, 0.9)),
    ("sensor delay", "square", ("sensors.position.std_m=0.002",
                                "sensors.velocity.std_mps=0.01"),
     "sensors.position.delay_s", (0.0, 0.04)),
)


def _robustness(page: Page, plan: Plan, progress: Callable[[str], None]) -> None:
    from quadmfc import sweepplot

    page.heading("Robustness")
    for title, name, sets, key, (lo, hi) in SWEEPS:
        progress(f"sweep: {title}")
        text = scenario.resolve_path(name).read_text(encoding="utf-8")
        sets = (*sets, f"duration_s={plan.sweep_duration_s}")
        grid = sweep.parse_grid(f"{key}=[{', '.join(repr(v) for v in _points(key, lo, hi, plan))}]")
        d = sweep.Definition(scenario=name, scenario_text=text, sets=sets,
                             controllers=tuple(controllers.BUILTIN), axes=(grid,),
                             seeds=plan.seeds, metrics=("rmse.3d",))
        out = page.folder / "data" / f"sweep-{key}.parquet"
        table = sweep.run(d, out)
        fig = Path(f"sweep-{key}.png")
        sweepplot.figure(table, d, page.folder / fig)
        page.heading(title, 3)
        page.figure(fig, f"{name} with {', '.join(sets)}, {key} over {grid.values}, "
                    f"{plan.seeds} seed(s) per point, every controller. Reproduce: quadmfc "
                    f"sweep {name} " + " ".join(f"--set '{x}'" for x in sets)
                    + f" --grid '{key}=[{', '.join(map(repr, grid.values))}]' --seeds "
                    f"{plan.seeds}")
        page.text(_hardest(table, key, grid.values[-1]))


def _points(key: str, lo: float, hi: float, plan: Plan) -> list[float]:
    values = np.linspace(lo, hi, plan.points)
    if key.endswith("delay_s"):  # whole position periods
        values = np.round(values / 0.01) * 0.01
    return [float(f"{v:.6g}") for v in dict.fromkeys(values)]


def _hardest(table: Any, key: str, value: Any) -> str:
    """The sentence on the hardest point of a sweep: failures and the best median RMSE."""
    rows = [r for r in table.to_pylist() if r[key] == value]
    parts = []
    for c in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == c]
        ok = np.array([r["rmse_3d"] for r in mine if r["status"] == "ok"], dtype=float)
        failed = len(mine) - ok.size
        if ok.size:
            st = sweep.stats(ok)
            parts.append((st["median"], c, f"{c} median {_fmt(st['median'])} m (mean 95 % CI "
                          f"[{_fmt(st['ci_low'])}, {_fmt(st['ci_high'])}]), {failed} of "
                          f"{len(mine)} failed"))
        else:
            parts.append((np.inf, c, f"{c}: all {len(mine)} flights failed"))
    parts.sort()
    return (f"At {key} = {value}, the hardest point: {parts[0][1]} has the lowest median RMSE. "
            + "; ".join(p[2] for p in parts) + ".")


def _stability(page: Page, quick: bool, progress: Callable[[str], None]) -> None:
    from quadmfc import stabilitymap

    page.heading("The iPD's stability map")
    rates = np.array([50, 100, 250])
    rows = [["axis", "rate, Hz", "notes: a/lambda < 2", "lag-free (Jury)",
             "with lag and 1 ms steps", "flown"]]
    flown = {}
    if not quick:
        progress("stability map")
        flown = {axis: stabilitymap.measure(axis, rates) for axis in stabilitymap.AXES}
        fig = Path("stability-map.png")
        stabilitymap.figure(flown, page.folder / fig)
        page.figure(fig, "the smallest stable lambda of the iPD (Table II gains) against the "
                    "position-loop rate: predicted by the discrete-time analysis "
                    "(quadmfc/stability.py) and flown, one batch of lambdas per rate, 5 s from "
                    "hover with a 5 cm step. Reproduce: python scripts/stability_map.py")
    ratios = []
    for axis in stabilitymap.AXES:
        p = stabilitymap.predictions(axis, rates)
        for i, rate in enumerate(rates):
            m = flown.get(axis, {}).get(int(rate), {}).get("measured")
            if m is not None:
                ratios.append(m / p["lag, 1 ms steps"][i])
            rows.append([axis, str(rate), _fmt(p["notes (a/2)"][i]),
                         _fmt(p["lag-free (Jury)"][i]), _fmt(p["lag, 1 ms steps"][i]),
                         _fmt(m)])
    page.table(rows)
    if ratios:
        page.text(f"The flown boundaries lie within {100 * max(abs(r - 1) for r in ratios):.2g} "
                  "% of the prediction with the motor lag and MuJoCo's 1 ms step, at every rate "
                  "and on both axes; the lag-free prediction (ideal inner loop on x/y) is off by "
                  f"up to a factor {1 + _lag_free_miss(flown, rates):.3g}.")
    else:
        page.text("Quick report: the predictions only; the full report flies the boundaries.")


def _lag_free_miss(flown: dict, rates: np.ndarray) -> float:
    from quadmfc import stabilitymap

    worst = 0.0
    for axis, measured in flown.items():
        p = stabilitymap.predictions(axis, rates)["lag-free (Jury)"]
        for i, rate in enumerate(rates):
            worst = max(worst, abs(measured[int(rate)]["measured"] / p[i] - 1))
    return worst


def build(folder: Path, quick: bool = False,
          progress: Callable[[str], None] = lambda what: None) -> tuple[Path, Path, float]:
    """Fly everything and write ``index.html`` and ``report.md`` into ``folder``; returns their
    paths and the seconds it took."""
    from quadmfc.outfile import replacing

    start = time.perf_counter()
    folder = Path(folder)
    (folder / "data").mkdir(parents=True, exist_ok=True)
    plan = Plan.of(quick)
    page = Page(folder)
    page.text("Made by `quadmfc report" + (" --quick" if quick else "") + "`: every number "
              "below was flown when this page was made, and every sentence about the data is "
              "computed from the numbers. Versions: " + ", ".join(
                  f"{k} {v}" for k, v in versions().items()) + ". Seeds: each scenario's own "
              f"(0 unless it says), sweeps {plan.seeds} per point from 0."
              + (" Quick: shorter flights, fewer seeds and a small tuning budget; the numbers "
                 "check the machinery, not the science." if quick else ""))
    tuned = _tuning(page, plan, progress)
    page.heading("The bundled scenarios, at stated and tuned gains")
    for name in scenario.bundled():
        progress(f"scenario {name}")
        _scenario_section(page, name, plan, tuned)
    _robustness(page, plan, progress)
    _stability(page, quick, progress)
    seconds = time.perf_counter() - start
    page.text(f"This report took {seconds:.0f} s to make.")
    title = "quadmfc report" + (" (quick)" if quick else "")
    out_html, out_md = folder / "index.html", folder / "report.md"
    with replacing(out_html) as tmp:
        tmp.write_text(page.html(title), encoding="utf-8")
    with replacing(out_md) as tmp:
        tmp.write_text(page.markdown(title), encoding="utf-8")
    (folder / "data" / "versions.json").write_text(json.dumps(versions()), encoding="utf-8")
    return out_html, out_md, seconds
