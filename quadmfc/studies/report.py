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
3. the iPD's stability map (:mod:`quadmfc.studies.stabilitymap`): predicted, and flown in the full
   report;
4. the tuning histories.

Each figure says what was flown; the versions, seeds and the command that reproduces each
number are on the page. ``quick`` flies shorter scenarios, fewer seeds and a small tuning
budget, to check the machinery in under a minute.

What is kept: the report is made section by section (:func:`sections`). Each finished section
is written at once, atomically, to ``data/section-<key>.json`` (its blocks of the page, what
later sections need, and a stamp: the plan, quick or not, the versions, a digest of the bundled
scenarios and of quadmfc's source); its figures are written before it. The identical command
rerun after a Ctrl-C, a SIGTERM, a ``kill -9`` or a full disk takes the finished sections from
there and flies the rest (a sweep also resumes its finished chunks); a section whose stamp
differs, or whose file cannot be read back, is flown again. The page is consistent with its
figures: the old ``index.html`` and ``report.md`` are removed before anything is flown, and the
new ones are written last, so a page on disk is always the one the figures beside it were
drawn for. Everything that can be checked before flying is (:func:`check`): a bad folder is a
:class:`BadFolder`, a failed write a :class:`WriteError`.

Why above 400 lines: the page, its sections and their resume are one document; each
section is a function of its own but all share the :class:`Page`, the :class:`Plan` and the
checkpoints in ``data/`` (split, each piece would import the others' private helpers).
"""

import base64
import contextlib
import dataclasses
import functools
import hashlib
import html
import json
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadmfc import controllers, scenario
from quadmfc.flight import sim
from quadmfc.flight.flightlog import FLAGGED, OK
from quadmfc.outputs import metrics
from quadmfc.outputs.outfile import replacing
from quadmfc.schema import ConfigError, Variant, from_table, to_table
from quadmfc.studies import sweep, tune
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
    budget: int  # tuning flights per tuned value per CMA-ES seed
    seeds: int  # sweep seeds per point
    points: int  # sweep points per axis
    sweep_duration_s: float
    popsize: int | None  # CMA-ES's; None: its default for the number of parameters

    @classmethod
    def of(cls, quick: bool) -> "Plan":
        if quick:
            return cls(duration_s=4.0, budget=1, seeds=1, points=3, sweep_duration_s=4.0,
                       popsize=3)
        return cls(duration_s=None, budget=100, seeds=10, points=7, sweep_duration_s=20.0,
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

    def figure(self, path: Path, caption: str, draw: Callable[[Path], Any]) -> None:
        """Draw a figure into ``self.folder / path`` with ``draw`` (a failed write is a
        WriteError naming it), and place it here."""
        with _writing(self.folder / path):
            draw(self.folder / path)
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
                out.append(f"<h{c[0]}>{_inline(c[1])}</h{c[0]}>")
            elif kind == "p":
                out.append(f"<p>{_inline(c)}</p>")
            elif kind == "code":
                out.append(f"<pre>{html.escape(c)}</pre>")
            elif kind == "table":
                head = "".join(f"<th>{_inline(x)}</th>" for x in c[0])
                body = "".join("<tr>" + "".join(f"<td>{_inline(x)}</td>" for x in r)
                               + "</tr>" for r in c[1:])
                out.append(f"<table><tr>{head}</tr>{body}</table>")
            else:  # a figure, inlined so that the page is one self-contained file
                data = base64.b64encode((self.folder / c[0]).read_bytes()).decode()
                out.append(f"<figure><img src='data:image/png;base64,{data}' alt=''>"
                           f"<figcaption>{_inline(c[1])}</figcaption></figure>")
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


def _inline(text: str) -> str:
    """Markdown's inline code as HTML: the text escaped, each `span` as <code>span</code>."""
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))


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


class BadFolder(ValueError):
    """The report cannot be written where it was asked (found before flying): one line."""


class WriteError(Exception):
    """An output of the report could not be written (after some flying): ``path`` and the OS
    error's ``reason``; ``kept`` names the sections finished before it, which are kept."""

    def __init__(self, path: Path, reason: str):
        super().__init__(f"{path}: cannot write: {reason}")
        self.path, self.reason = Path(path), reason
        self.kept: tuple[str, ...] = ()


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM while the report was made; ``kept`` names the finished sections."""

    def __init__(self, kept: Sequence[str]):
        super().__init__()
        self.kept = tuple(kept)


@contextlib.contextmanager
def _writing(path: Path) -> Iterator[None]:
    """Any OSError inside is a :class:`WriteError` naming ``path``."""
    try:
        yield
    except OSError as err:
        raise WriteError(path, err.strerror or str(err)) from None


@dataclasses.dataclass(frozen=True)
class Section:
    """A part of the report flown and kept as one: ``make(page, results)`` appends its blocks
    to the page (writing its figures first) and returns what later sections need, as JSON
    (``results`` maps each earlier section's key to its own). ``heading`` goes before it on the
    page; ``outputs`` are the files it writes, relative to the report's folder. ``read``
    checks a kept result read back (raising ValueError, KeyError, TypeError or ConfigError if
    it is not one ``make`` could have returned), so that a damaged file is flown again rather
    than failing a later section."""

    key: str
    make: Callable[["Page", dict[str, Any]], Any]
    outputs: tuple[str, ...] = ()
    heading: str | None = None
    read: Callable[[Any], None] = lambda result: None


def _scenario_section(page: Page, name: str, plan: Plan, tuned: dict[str, Any]) -> None:
    from quadmfc.outputs import plots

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
        # a flight that ended early keeps only its max_abs_error, over a shorter flight: shown
        # with when it ended, never ranked
        ended = [None if log.status[0].completed else log.status[0].t_s for log in logs]
        rows.append([what, *(_fmt(v) if t is None or v is None else f"{_fmt(v)} until t = "
                             f"{t:.4g} s" for v, t in zip(values, ended, strict=True))])
        sentence = _winners(names, [v if t is None else None
                                    for v, t in zip(values, ended, strict=True)], what)
        if sentence:
            sentences.append(sentence)
    rows.append(["status", *(log.status[0].code for log in logs)])
    page.table(rows)
    page.text(" ".join(sentences))
    page.figure(Path(f"{name}.png"), f"{name} flown with " + ", ".join(names)
                + (f" ({', '.join(_overrides(plan))})" if _overrides(plan) else "")
                + "; *_tuned: the gains tuned below. Reproduce: quadmfc compare " + name
                + "".join(f" --set {o}" for o in _overrides(plan)),
                lambda path: plots.figure(logs, path, ", ".join(_overrides(plan))))


def _with_tuned(s: scenario.Scenario, tuned: dict[str, Any]) -> scenario.Scenario:
    from types import MappingProxyType

    table = dict(s.controller)
    for name, result in tuned.items():
        table[name] = Variant(result.kind, result.params)
    return dataclasses.replace(s, controller=MappingProxyType(table))


def _tuned_json(result: tune.Result) -> dict[str, Any]:
    return {"controller": result.controller, "kind": result.kind,
            "params": to_table(result.params), "cost": result.cost,
            "start_cost": result.start_cost, "history": [list(h) for h in result.history],
            "flights": result.flights}


def _tuned(results: dict[str, Any]) -> dict[str, tune.Result]:
    """The tuning section's results (name_tuned -> JSON) as tune.Results again; floats read
    back from JSON are the same doubles, so a resumed report flies the same gains."""
    out = {}
    for name, r in results.get("tuning", {}).items():
        if r["kind"] not in controllers.BUILTIN:  # the report tunes these: import nothing else
            raise ValueError(f"{name}: not a built-in controller kind: {r['kind']!r}")
        params = from_table(controllers.resolve(r["kind"]).Params, r["params"],
                            "the report's tuning data")
        out[name] = tune.Result(r["controller"], r["kind"], params, r["cost"], r["start_cost"],
                                tuple(tuple(h) for h in r["history"]), r["flights"])
    return out


def _tuning(page: Page, plan: Plan, progress: Callable[[str], None]) -> dict[str, Any]:
    cost = tune.Cost(effort_weight=0.01)
    scenarios = [scenario.load(n, _overrides(plan)) for n in TUNING_SET]
    page.text(f"Each controller's numeric parameters were tuned by CMA-ES on the mean over "
              f"{', '.join(TUNING_SET)} of RMSE + {cost.effort_weight} x control effort per "
              f"second, {cost.penalty} m for a failed flight, with a budget of {plan.budget} "
              f"flights per tuned value per CMA-ES seed, {tune.MIN_SEEDS} seeds from 1 (the "
              "best seed's gains kept).")
    out, rows = {}, [["controller", "cost at stated gains", "cost tuned", "flights"]]
    for name in scenarios[0].controllers:
        progress(f"tuning {name}")
        result = tune.tune(scenarios, name, plan.budget, cost=cost, popsize=plan.popsize,
                           seed=1)
        out[f"{name}_tuned"] = result
        rows.append([name, _fmt(result.start_cost), _fmt(result.cost), str(result.flights)])
        if result.history:
            page.figure(Path(f"tune-{name}.png"), f"tuning {name} on {' + '.join(TUNING_SET)}: "
                        f"best and median cost per generation. Reproduce: quadmfc tune "
                        f"{' '.join(TUNING_SET)} --ctrl {name} --budget-per-param {plan.budget} "
                        f"--effort-weight {cost.effort_weight}",
                        lambda path, r=result: tune.figure(r, path, " + ".join(TUNING_SET)))
    page.table(rows)
    best = min(out.values(), key=lambda r: r.cost)
    page.text(f"After tuning, {best.controller} has the lowest cost ({_fmt(best.cost)}); "
              + "; ".join(f"{r.controller} {_fmt(r.cost)} (from {_fmt(r.start_cost)})"
                          for r in out.values()) + ".")
    page.code("\n".join(r.fragment().rstrip() for r in out.values()))
    return {name: _tuned_json(r) for name, r in out.items()}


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


def _sweep_data(key: str) -> str:
    return f"data/sweep-{key}.parquet"


def _fresh_parts(out: Path) -> None:
    """Remove a sweep's partial results under ``out`` that are not this sweep's (an earlier
    report with another plan, or chunks cut to another memory budget): the report's own data,
    flown again rather than an error after the flying before it."""
    parts = out.with_name(out.name + sweep.PARTS_SUFFIX)
    if parts.is_dir():
        shutil.rmtree(parts)
    else:
        parts.unlink(missing_ok=True)


def _robustness(page: Page, plan: Plan, progress: Callable[[str], None], title: str, name: str,
                sets: tuple[str, ...], key: str, lo: float, hi: float) -> None:
    from quadmfc.outputs import sweepplot

    progress(f"sweep: {title}")
    text = scenario.resolve_path(name).read_text(encoding="utf-8")
    sets = (*sets, f"duration_s={plan.sweep_duration_s}")
    grid = sweep.parse_grid(f"{key}=[{', '.join(repr(v) for v in _points(key, lo, hi, plan))}]")
    d = sweep.Definition(scenario=name, scenario_text=text, sets=sets,
                         controllers=controllers.COMPARED, axes=(grid,),
                         seeds=plan.seeds, metrics=("rmse.3d",))
    out = page.folder / _sweep_data(key)
    with _writing(out):
        try:
            table = sweep.run(d, out)
        except ConfigError:  # partial results of another plan: the report's own, flown again
            _fresh_parts(out)
            table = sweep.run(d, out)
    page.heading(title, 3)
    page.figure(Path(f"sweep-{key}.png"), f"{name} with {', '.join(sets)}, {key} over "
                f"{grid.values}, {plan.seeds} seed(s) per point, every controller. Reproduce: "
                f"quadmfc sweep {name} " + " ".join(f"--set '{x}'" for x in sets)
                + f" --grid '{key}=[{', '.join(map(repr, grid.values))}]' --seeds "
                f"{plan.seeds}", lambda path: sweepplot.figure(table, d, path))
    page.text(hardest(table, key, grid.values[-1]))


def _points(key: str, lo: float, hi: float, plan: Plan) -> list[float]:
    values = np.linspace(lo, hi, plan.points)
    if key.endswith("delay_s"):  # whole position periods
        values = np.round(values / 0.01) * 0.01
    return [float(f"{v:.6g}") for v in dict.fromkeys(values)]


def hardest(table: Any, key: str, value: Any) -> str:
    """The sentence on the hardest point of a sweep: failures and the best median RMSE over the
    flights that were ok (an oscillating flight is flagged, named, and not pooled with them; one
    flight has no interval)."""
    rows = [r for r in table.to_pylist() if r[key] == value]
    parts = []
    for c in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == c]
        ok = np.array([r["rmse_3d"] for r in mine if r["status"] == OK], dtype=float)
        flagged = sum(r["status"] in FLAGGED for r in mine)
        failed = len(mine) - ok.size - flagged
        said = f"{failed} of {len(mine)} failed" + (
            f", {flagged} flagged oscillating (not in the median)" if flagged else "")
        if ok.size:
            st = sweep.stats(ok)
            spread = (f"mean 95 % CI [{_fmt(st['ci_low'])}, {_fmt(st['ci_high'])}]"
                      if ok.size > 1 else "one flight: no interval")
            parts.append((st["median"], c, f"{c} median {_fmt(st['median'])} m ({spread}), "
                          + said))
        else:
            parts.append((np.inf, c, f"{c}: no flight ok of {len(mine)} ({said})"))
    parts.sort()
    return (f"At {key} = {value}, the hardest point: {parts[0][1]} has the lowest median RMSE. "
            + "; ".join(p[2] for p in parts) + ".")


def _stability(page: Page, quick: bool, progress: Callable[[str], None]) -> None:
    from quadmfc.studies import stabilitymap

    rates = np.array([50, 100, 250])
    rows = [["axis", "rate, Hz", "notes: a/lambda < 2", "lag-free (Jury)",
             "with lag and 1 ms steps", "flown"]]
    flown = {}
    if not quick:
        progress("stability map")
        flown = {axis: stabilitymap.measure(axis, rates) for axis in stabilitymap.AXES}
        page.figure(Path("stability-map.png"), "the smallest stable lambda of the iPD (Table "
                    "II gains) against the position-loop rate: predicted by the discrete-time "
                    "analysis (quadmfc/studies/stability.py) and flown, one batch of lambdas per "
                    "rate, 5 s from hover with a 5 cm step. Reproduce: "
                    "python scripts/stability_map.py",
                    lambda path: stabilitymap.figure(flown, path))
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
    from quadmfc.studies import stabilitymap

    worst = 0.0
    for axis, measured in flown.items():
        p = stabilitymap.predictions(axis, rates)["lag-free (Jury)"]
        for i, rate in enumerate(rates):
            worst = max(worst, abs(measured[int(rate)]["measured"] / p[i] - 1))
    return worst


def sections(plan: Plan, quick: bool, progress: Callable[[str], None]) -> list[Section]:
    """The report's sections, in page order."""
    tuning = scenario.load(TUNING_SET[0], _overrides(plan)).controllers
    out = [Section("tuning", lambda page, _: _tuning(page, plan, progress),
                   tuple(f"tune-{c}.png" for c in tuning),
                   "Tuning: every controller, the same cost and budget",
                   lambda result: _tuned({"tuning": result}))]
    for i, name in enumerate(scenario.bundled()):
        def make(page: Page, results: dict[str, Any], name: str = name) -> None:
            progress(f"scenario {name}")
            _scenario_section(page, name, plan, _tuned(results))

        out.append(Section(f"scenario-{name}", make, (f"{name}.png",), None if i else
                           "The bundled scenarios, at stated and tuned gains"))
    for i, (title, name, sets, key, (lo, hi)) in enumerate(SWEEPS):
        out.append(Section(
            f"sweep-{key}", lambda page, _, a=(title, name, sets, key, lo, hi):
            _robustness(page, plan, progress, *a), (f"sweep-{key}.png", _sweep_data(key)),
            None if i else "Robustness"))
    out.append(Section("stability", lambda page, _: _stability(page, quick, progress),
                       () if quick else ("stability-map.png",), "The iPD's stability map"))
    return out


PAGES = ("index.html", "report.md")
DATA = "data"


def _checkpoint(folder: Path, key: str) -> Path:
    return folder / DATA / f"section-{key}.json"


def _files(folder: Path, todo: Sequence[Section]) -> list[Path]:
    """Every file the report writes into ``folder``."""
    names = [*PAGES, f"{DATA}/versions.json"]
    for s in todo:
        names += [*s.outputs, f"{DATA}/section-{s.key}.json"]
    return [folder / n for n in names]


def _probe(asked: Path) -> None:
    """Create and remove a file in folder ``asked``, or the nearest existing one above it (the
    report creates the rest); BadFolder naming ``asked`` if that fails."""
    folder = asked.resolve()
    while not folder.exists():
        folder = folder.parent
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".quadmfc-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        where = "" if folder == asked.resolve() else f" (in {folder})"
        raise BadFolder(f"{asked}: cannot write there{where}: {err.strerror or err}") from None


def check(folder: Path, todo: Sequence[Section]) -> None:
    """What can be checked before flying: ``folder`` and its ``data`` are folders (or absent)
    that take a file, and no file the report writes is a folder; else BadFolder, one line."""
    folder = Path(folder)
    for f in (folder, folder / DATA):
        if f.exists() and not f.is_dir():
            raise BadFolder(f"{f}: is not a folder (the report writes "
                            + ("its flown data there)" if f != folder else "into a folder)"))
    for f in _files(folder, todo):
        if f.is_dir():
            raise BadFolder(f"{f}: is a folder, where the report writes a file")
    _probe(folder)
    if (folder / DATA).exists():
        _probe(folder / DATA)


@functools.cache
def _inputs_digest() -> str:
    """A digest of the bundled scenario files and of quadmfc's own source: a section is taken
    from an earlier run only if it was flown from the same (a checkout's edits do not change
    the version)."""
    h = hashlib.sha256()
    package = Path(__file__).parents[1]  # quadmfc/, this file is in quadmfc/studies/
    files = [*scenario.bundled().values(), *sorted(package.rglob("*.py"))]
    for path in files:
        h.update(str(path.name).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _stamp(key: str, plan: Plan, quick: bool) -> dict[str, Any]:
    return {"format": 1, "section": key, "quick": quick, "plan": dataclasses.asdict(plan),
            "versions": versions(), "inputs": _inputs_digest()}


def _block(kind: Any, content: Any) -> tuple[str, Any]:
    """A block of the page read back, as :class:`Page` makes them; else ValueError (a figure is
    a PNG's plain name in the report's folder: a damaged file must not inline another)."""
    def text(x: Any) -> bool:
        return isinstance(x, str)

    def pair(x: Any) -> bool:
        return isinstance(x, list) and len(x) == 2

    ok = {"h": lambda c: pair(c) and isinstance(c[0], int) and text(c[1]),
          "p": text, "code": text,
          "table": lambda c: isinstance(c, list) and all(
              isinstance(r, list) and all(map(text, r)) for r in c),
          "img": lambda c: pair(c) and text(c[0]) and text(c[1]) and Path(c[0]).name == c[0]
          and c[0].endswith(".png")}
    if kind not in ok or not ok[kind](content):
        raise ValueError(f"not a block of the page: {kind!r}")
    return kind, content


def _resumed(folder: Path, s: Section, stamp: dict[str, Any]) -> dict[str, Any] | None:
    """The kept section ``s`` if it was made with ``stamp``, reads back whole and its figures
    are all there; else None (a file that cannot be read back is flown again, never trusted)."""
    path = _checkpoint(folder, s.key)
    try:
        kept = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(kept, dict) or kept.get("stamp") != stamp:
            return None
        blocks = [_block(*b) for b in kept["blocks"]]
        if not all((folder / c[0]).is_file() for k, c in blocks if k == "img"):
            return None
        s.read(kept["result"])
    except (OSError, ValueError, KeyError, TypeError, ConfigError):
        return None
    return {"blocks": blocks, "result": kept["result"]}


def _keep(folder: Path, key: str, stamp: dict[str, Any], blocks: list, result: Any) -> None:
    path = _checkpoint(folder, key)
    data = json.dumps({"stamp": stamp, "blocks": [(k, [str(c[0]), c[1]] if k == "img" else c)
                                                  for k, c in blocks], "result": result},
                      allow_nan=False)
    with _writing(path), replacing(path) as tmp:
        tmp.write_text(data, encoding="utf-8")


@dataclasses.dataclass(frozen=True)
class Made:
    """What :func:`build` wrote: the page, its Markdown twin, the seconds it took, and the
    keys of the sections taken from an earlier run."""

    html: Path
    markdown: Path
    seconds: float
    resumed: tuple[str, ...]


def build(folder: Path, quick: bool = False,
          progress: Callable[[str], None] = lambda what: None) -> Made:
    """Fly everything (or resume it) and write ``index.html`` and ``report.md`` into
    ``folder``. BadFolder before any flying; WriteError or Interrupted (Ctrl-C, SIGTERM) after
    some, the finished sections kept (see the module's doc)."""
    start = time.perf_counter()
    folder = Path(folder)
    plan = Plan.of(quick)
    todo = sections(plan, quick, progress)
    check(folder, todo)
    for name in PAGES:  # no page beside figures it was not drawn with
        (folder / name).unlink(missing_ok=True)
    (folder / DATA).mkdir(parents=True, exist_ok=True)
    page = Page(folder)
    page.text("Made by `quadmfc report" + (" --quick" if quick else "") + "`: every number "
              "below was flown when this page was made, and every sentence about the data is "
              "computed from the numbers. Versions: " + ", ".join(
                  f"{k} {v}" for k, v in versions().items()) + ". Seeds: each scenario's own "
              f"(0 unless it says), sweeps {plan.seeds} per point from 0."
              + (" Quick: shorter flights, fewer seeds and a small tuning budget; the numbers "
                 "check the machinery, not the science." if quick else ""))
    results: dict[str, Any] = {}
    resumed, done = [], []
    try:
        for s in todo:
            if s.heading:
                page.heading(s.heading)
            stamp = _stamp(s.key, plan, quick)
            kept = _resumed(folder, s, stamp)
            if kept is not None:
                progress(f"{s.key}: kept from an earlier run")
                page.blocks += kept["blocks"]
                results[s.key] = kept["result"]
                resumed.append(s.key)
            else:
                part = Page(folder)
                results[s.key] = s.make(part, results)
                _keep(folder, s.key, stamp, part.blocks, results[s.key])
                page.blocks += part.blocks
            done.append(s.key)
        seconds = time.perf_counter() - start
        page.text(f"This report took {seconds:.0f} s to make"
                  + (f" ({len(resumed)} of {len(todo)} sections kept from an earlier run of "
                     "the same command)." if resumed else "."))
        title = "quadmfc report" + (" (quick)" if quick else "")
        out_html, out_md = folder / PAGES[0], folder / PAGES[1]
        for path, text in ((folder / DATA / "versions.json", json.dumps(versions())),
                           (out_md, page.markdown(title)), (out_html, page.html(title))):
            with _writing(path), replacing(path) as tmp:
                tmp.write_text(text, encoding="utf-8")
    except WriteError as err:
        err.kept = tuple(done)
        raise
    except KeyboardInterrupt:
        raise Interrupted(done) from None
    return Made(out_html, out_md, seconds, tuple(resumed))
