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
TUNED_AIRFRAME = "hummingbird"  # the tuning set's vehicle: its tuned gains fly only there
LEARNED = controllers.INSTANCE["policy"]  # the shipped policy: flown as shipped, not tuned


@dataclasses.dataclass(frozen=True)
class Plan:
    """How much to fly: ``quick`` checks the machinery; the full plan is the report."""

    duration_s: float | None  # None: each scenario's own
    budget: int  # tuning flights per tuned value per CMA-ES seed
    seeds: int  # sweep seeds per point
    scenario_seeds: int  # seeds of each scenario per controller (one batch)
    points: int  # sweep points per axis
    sweep_duration_s: float
    popsize: int | None  # CMA-ES's; None: its default for the number of parameters

    @classmethod
    def of(cls, quick: bool) -> "Plan":
        if quick:
            return cls(duration_s=4.0, budget=1, seeds=1, scenario_seeds=2, points=3,
                       sweep_duration_s=4.0, popsize=3)
        return cls(duration_s=None, budget=100, seeds=10, scenario_seeds=10, points=7,
                   sweep_duration_s=20.0, popsize=None)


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
        """One self-contained page: a table of contents beside the text (hidden in print),
        figures inlined, nothing split across printed pages that can be kept whole."""
        body, toc, ids = [], [], set()
        for kind, c in self.blocks:
            if kind == "h":
                anchor = _anchor(c[1], ids)
                if c[0] <= 3:  # a scenario's heading in the contents: its name only
                    short = c[1].split(":")[0] if c[0] == 3 else c[1]
                    toc.append(f"<li class='l{c[0]}'><a href='#{anchor}'>{_inline(short)}</a>"
                               "</li>")
                body.append(f"<h{c[0]} id='{anchor}'>{_inline(c[1])}</h{c[0]}>")
            elif kind == "p":
                body.append(f"<p>{_inline(c)}</p>")
            elif kind == "code":
                body.append(f"<pre><code>{html.escape(c)}</code></pre>")
            elif kind == "table":
                head = "".join(f"<th>{_inline(x)}</th>" for x in c[0])
                rows = "".join("<tr>" + "".join(f"<td>{_inline(x)}</td>" for x in r)
                               + "</tr>" for r in c[1:])
                body.append(f"<div class='wide'><table><tr>{head}</tr>{rows}</table></div>")
            else:  # a figure, inlined so that the page is one self-contained file
                data = base64.b64encode((self.folder / c[0]).read_bytes()).decode()
                body.append(f"<figure><img src='data:image/png;base64,{data}' "
                            f"alt='{html.escape(c[1], quote=True)}'>"
                            f"<figcaption>{_inline(c[1])}</figcaption></figure>")
        return "\n".join([
            f"<!doctype html><html lang='en'><head><meta charset='utf-8'>"
            f"<meta name='viewport' content='width=device-width, initial-scale=1'>"
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>",
            "<nav id='toc' aria-label='contents'><p><b>Contents</b></p><ul>" + "".join(toc)
            + "</ul></nav><main>", f"<h1>{html.escape(title)}</h1>", *body,
            "</main></body></html>"])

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
    """Markdown's inline code and bold as HTML: the text escaped, each `span` as
    <code>span</code>, each **span** as <strong>span</strong>."""
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)


def _anchor(text: str, taken: set[str]) -> str:
    """A heading's id: its words in lower case joined by ``-``, made unique on the page."""
    base = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")[:60] or "section"
    anchor, i = base, 2
    while anchor in taken:
        anchor, i = f"{base}-{i}", i + 1
    taken.add(anchor)
    return anchor


# the page's one style sheet: a contents column beside the text on a screen; in print (and
# on a narrow screen) the text alone, no figure or table split across pages
STYLE = (
    "body{font-family:system-ui,sans-serif;margin:0;display:flex;gap:1.5em;line-height:1.45;"
    "color:#222}"
    "nav#toc{position:sticky;top:0;align-self:flex-start;height:100vh;overflow-y:auto;"
    "flex:0 0 15em;padding:1em;border-right:1px solid #ddd;font-size:88%;background:#fafafa}"
    "nav#toc ul{list-style:none;padding:0;margin:0}nav#toc li.l3{padding-left:1em}"
    "nav#toc a{text-decoration:none;color:#0a58a8}"
    "main{max-width:1100px;padding:1em;min-width:0}"
    "table{border-collapse:collapse;margin:.5em 0}.wide{overflow-x:auto}"
    "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}"
    "td:first-child,th:first-child{text-align:left}"
    "img{max-width:100%}figure{margin:1em 0}figcaption{color:#555;font-size:90%}"
    "code{font-family:ui-monospace,monospace;background:#f0f0f0;padding:0 .2em;"
    "border-radius:3px}pre{background:#f4f4f4;padding:.5em;overflow-x:auto}"
    "pre code{background:none;padding:0}"
    "@media (max-width:900px){nav#toc{display:none}}"
    "@media print{nav#toc{display:none}body{display:block}main{max-width:none}"
    "figure,table,pre{break-inside:avoid}h2,h3{break-after:avoid}"
    "img{max-height:24cm;object-fit:contain}}")


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.3g}"


# quick: a flight's first event is moved to this time if it comes later (from the floor the
# vehicle needs its take-off and settling first), and the flight ends AFTER_EVENT_S after its
# last event ends
QUICK_EVENT_S = {True: 4.0, False: 1.0}  # start.on_floor -> s
AFTER_EVENT_S = 2.0


def events(s: scenario.Scenario) -> list[tuple[float, float]]:
    """(start, end) in s of every event of ``s``: each table of the resolved scenario with a
    ``start_s`` (a disturbance, a motor fault, a gust...), ending ``duration_s`` later if it
    has one."""
    out = []

    def walk(v: Any) -> None:
        if isinstance(v, dict):
            if isinstance(v.get("start_s"), int | float):
                out.append((float(v["start_s"]),
                            float(v["start_s"]) + float(v.get("duration_s", 0.0))))
            for x in v.values():
                walk(x)
        elif isinstance(v, list):
            for x in v:
                walk(x)

    walk({k: v for k, v in to_table(s).items() if k != "duration_s"})
    return sorted(out)


def _shifted(obj: Any, dt: float) -> Any:
    """``obj`` (a scenario or one of its tables) with every ``start_s`` in it moved by ``dt``."""
    if isinstance(obj, tuple):
        return tuple(_shifted(x, dt) for x in obj)
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        return obj
    changes = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if f.name == "start_s" and isinstance(v, float):
            changes[f.name] = v + dt
        elif dataclasses.is_dataclass(v) or isinstance(v, tuple):
            new = _shifted(v, dt)
            if new is not v:
                changes[f.name] = new
    return dataclasses.replace(obj, **changes) if changes else obj


def _overrides(plan: Plan) -> list[str]:
    return [] if plan.duration_s is None else [f"duration_s={plan.duration_s}"]


def flown_scenario(name: str, plan: Plan) -> tuple[scenario.Scenario, str]:
    """The scenario ``name`` as the report flies it, and what was changed, in words. The full
    report flies the file. Quick flies ``plan.duration_s``; a scenario with events has them
    moved earlier together (its first to :data:`QUICK_EVENT_S`) and flies until
    :data:`AFTER_EVENT_S` after the last one ends, so that every event happens in the
    shortened flight."""
    s = scenario.load(name, _overrides(plan))
    if plan.duration_s is None:
        return s, ""
    own = scenario.load(name)
    found = events(own)
    if not found:
        return s, f"flown for {s.duration_s:g} s (of {own.duration_s:g})"
    dt = min(0.0, QUICK_EVENT_S[own.start.on_floor] - found[0][0])
    duration = max(plan.duration_s, float(np.ceil(found[-1][1] + dt + AFTER_EVENT_S)))
    s = dataclasses.replace(_shifted(own, dt), duration_s=min(duration, own.duration_s))
    at = ", ".join(f"{a + dt:g} s" for a, _ in found)
    moved = f", its events moved {-dt:g} s earlier (to {at})" if dt else ""
    return s, f"flown for {s.duration_s:g} s (of {own.duration_s:g}){moved}"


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


def _scenario_section(page: Page, name: str, plan: Plan, tuned: dict[str, Any]) -> dict:
    """One bundled scenario, every controller at stated and tuned gains, ``plan.scenario_seeds``
    seeds each (one batch per controller): the metrics table (means over the seeds that flew to
    the end), who wins each row, the tracking errors as small multiples. Returns, per
    controller, each seed's 3-D RMSE (None if it did not fly to the end) and status."""
    from quadmfc.outputs import reportfigures

    base, changed = flown_scenario(name, plan)
    source = name
    if changed:  # the quick scenario as flown, to fly it again
        source = _quick_file(name)
        with _writing(page.folder / source), replacing(page.folder / source) as tmp:
            tmp.write_text(f"# {name} as `quadmfc report --quick` flies it: {changed}\n"
                           + scenario.dump(base), encoding="utf-8")
    if base.vehicle != TUNED_AIRFRAME:  # gains tuned on one airframe say nothing of another
        tuned = {}
    s = _with_tuned(base, tuned)
    stated = list(dict.fromkeys([*s.controllers, *([LEARNED] if LEARNED in s.controller
                                                   else [])]))
    names = [*stated, *tuned]
    seeds = [s.seed + i for i in range(plan.scenario_seeds)]
    logs = [sim.fly(s, c, n=len(seeds), seeds=seeds) for c in names]
    ms = [[metrics.compute(log, i) for i in range(len(seeds))] for log in logs]
    page.heading(f"{name}: {s.description}", 3)
    shown = [e for e in events(s) if e[0] < s.duration_s]
    if changed:
        page.text(f"Quick: {changed}; as flown: `{source}` beside this page.")
    rows = [["measure", *names]]
    sentences = []
    for metric, axis, what in ROWS:
        if metric not in ms[0][0]:
            continue
        values = []
        for log, m in zip(logs, ms, strict=True):
            ok = [m[i][metric][axis] for i in range(len(seeds)) if log.status[i].completed]
            ok = [v for v in ok if v is not None]
            values.append(float(np.mean(ok)) if ok else None)
        if all(v is None for v in values):
            continue
        rows.append([what, *map(_fmt, values)])
        sentence = _winners(names, values, what + f" (mean over {len(seeds)} seeds)")
        if sentence:
            sentences.append(sentence)
    rows.append(["status", *(", ".join(f"{c} {k}" if len(seeds) > 1 else c for c, k in
                                       _codes(log)) for log in logs)])
    page.table(rows)
    page.text(" ".join(sentences))
    page.figure(Path(f"{name}.png"), f"{name}: the tracking error of each controller at its "
                f"stated gains (solid) and tuned (dashed), seed {s.seed}"
                + (f" ({changed})" if changed else "") + ". Reproduce"
                + (" (in this page's folder)" if changed else "") + f": quadmfc compare {source} "
                + " ".join(f"--ctrl {c}" for c in stated),
                lambda path: reportfigures.errors(logs, path, [a for a, _ in shown],
                                                  "quick" if changed else ""))
    return {c: {"rmse": [m[i]["rmse"]["3d"] if log.status[i].completed else None
                         for i in range(len(seeds))],
                "status": [st.code for st in log.status]}
            for c, log, m in zip(names, logs, ms, strict=True)}


def _quick_file(name: str) -> str:
    return f"{DATA}/quick-{name}.toml"


def _codes(log) -> list[tuple[str, int]]:
    """Each status code of ``log``'s flights with how many flights ended so, in order."""
    counts: dict[str, int] = {}
    for st in log.status:
        counts[st.code] = counts.get(st.code, 0) + 1
    return list(counts.items())


def _read_scenario(result: Any) -> None:
    """A scenario section's result read back: controller -> rmse and status lists."""
    for c, r in result.items():
        if not isinstance(c, str) or len(r["rmse"]) != len(r["status"]):
            raise ValueError(f"{c!r}: not a scenario section's result")
        for v in r["rmse"]:
            if v is not None and not isinstance(v, float):
                raise TypeError(f"{c!r}: an RMSE that is not a number: {v!r}")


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
            "flights": result.flights,
            "seed_best": [[h[0] for h in s.history] for s in result.seeds]}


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
    from quadmfc.outputs import reportfigures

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
    histories = {r.controller: {"start": r.start_cost,
                                "seeds": [[h[0] for h in s.history] for s in r.seeds]}
                 for r in out.values()}
    page.figure(Path("tuning.png"), f"every controller tuned on {' + '.join(TUNING_SET)}: "
                f"the best cost so far per generation, {tune.MIN_SEEDS} CMA-ES seeds each. "
                f"Reproduce: quadmfc tune {' '.join(TUNING_SET)} --ctrl NAME "
                f"--budget-per-param {plan.budget} --effort-weight {cost.effort_weight} "
                "--rng-seed 1" + (f" --popsize {plan.popsize}" if plan.popsize else "")
                + "".join(f" --set {o}" for o in _overrides(plan)),
                lambda path: reportfigures.tuning(histories, path, " + ".join(TUNING_SET)))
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
                sets: tuple[str, ...], key: str, lo: float, hi: float) -> dict[str, Any]:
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
    return {"title": title, "medians": medians(table, key, grid.values[-1])}


def _points(key: str, lo: float, hi: float, plan: Plan) -> list[float]:
    values = np.linspace(lo, hi, plan.points)
    if key.endswith("delay_s"):  # whole position periods
        values = np.round(values / 0.01) * 0.01
    return [float(f"{v:.6g}") for v in dict.fromkeys(values)]


def medians(table: Any, key: str, value: Any) -> dict[str, float | None]:
    """Per controller, the median 3-D RMSE of the flights that were ok at ``key`` = ``value``
    (None if none was)."""
    rows = [r for r in table.to_pylist() if r[key] == value]
    out = {}
    for c in dict.fromkeys(r["controller"] for r in rows):
        ok = [r["rmse_3d"] for r in rows if r["controller"] == c and r["status"] == OK]
        out[c] = float(np.median(ok)) if ok else None
    return out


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
    """The report's sections, in the order they are flown (the tuning first: the scenarios
    fly its gains); :data:`PAGE_ORDER` places them on the page."""
    out = [Section("tuning", lambda page, _: _tuning(page, plan, progress), ("tuning.png",),
                   "Tuning: every controller, the same cost and budget",
                   lambda result: _tuned({"tuning": result}))]
    for i, name in enumerate(scenario.bundled()):
        def make(page: Page, results: dict[str, Any], name: str = name) -> dict:
            progress(f"scenario {name}")
            return _scenario_section(page, name, plan, _tuned(results))

        out.append(Section(f"scenario-{name}", make, (f"{name}.png", _quick_file(name)),
                           None if i else
                           "The bundled scenarios, at stated and tuned gains", _read_scenario))
    for i, (title, name, sets, key, (lo, hi)) in enumerate(SWEEPS):
        out.append(Section(
            f"sweep-{key}", lambda page, _, a=(title, name, sets, key, lo, hi):
            _robustness(page, plan, progress, *a), (f"sweep-{key}.png", _sweep_data(key)),
            None if i else "Robustness", _read_sweep))
    out.append(Section("stability", lambda page, _: _stability(page, quick, progress),
                       () if quick else ("stability-map.png",), "The iPD's stability map"))
    return out


# where each section goes on the page, by the start of its key: the details after the verdict,
# the scenarios first, then robustness, then how the tuned gains were found
PAGE_ORDER = ("scenario-", "sweep-", "tuning", "stability")
OVERVIEW = "ranking.png"


def _place(key: str) -> int:
    """Where a section goes on the page (:data:`PAGE_ORDER`; any other after them, in the
    order flown: Python's sort is stable)."""
    return next((i for i, prefix in enumerate(PAGE_ORDER) if key.startswith(prefix)),
                len(PAGE_ORDER))


def _read_sweep(result: Any) -> None:
    if not isinstance(result["title"], str) or not all(
            v is None or isinstance(v, float) for v in result["medians"].values()):
        raise ValueError("not a sweep section's result")


def _verdict(page: Page, results: dict[str, Any], plan: Plan) -> None:
    """The verdict, the results table and the overview figure, from the sections' results."""
    from quadmfc.controllers import policy
    from quadmfc.outputs import reportfigures
    from quadmfc.studies import verdict

    flown = {k.removeprefix("scenario-"): v for k, v in results.items()
             if k.startswith("scenario-")}
    hardest_ = {r["title"]: r["medians"] for k, r in results.items() if k.startswith("sweep-")}
    page.heading("Verdict")
    page.text(verdict.CLAIM)
    if not flown:
        page.text("No bundled scenario was flown: there is nothing to say of the claim.")
        return
    airframes = verdict.per_airframe(flown, {n: scenario.load(n).vehicle for n in flown},
                                     (TUNED_AIRFRAME,))
    for frame, res in airframes.items():
        label = f"{frame}: " if len(airframes) > 1 else ""
        page.text(f"**{label}{verdict.conclusion(res)}**")
        page.text(label + verdict.comparison(res, "pd", "ipd", "At the paper's gains") + " "
                  + verdict.comparison(res, "pd_tuned", "ipd_tuned",
                                       "After tuning both on the same cost and budget"))
    page.text("Each ratio below is paired by seed (the same noise and world for both), its "
              "mean with a 95 % bootstrap interval over the seeds:")
    page.table(verdict.ratio_table(flown, [("pd", "ipd"), ("pd_tuned", "ipd_tuned")]))
    for sentence in (
            verdict.robustness(hardest_, "pd", "ipd"),
            verdict.learned(flown, LEARNED, policy.describe(policy.SHIPPED)),
            verdict.best_per_scenario(flown),
            verdict.carry_over(airframes),
            f"Airframes: {', '.join(airframes)} (the gains tuned on {TUNED_AIRFRAME}'s "
            f"{' and '.join(TUNING_SET)} fly only its scenarios); each scenario flown with "
            f"{plan.scenario_seeds} seeds per controller, one batch each."):
        if sentence:
            page.text(sentence)
    page.heading("Results")
    page.text(f"3-D RMSE, m: the mean over the seeds that flew to the end (their range in "
              f"brackets); {verdict.FLAG}: a flight flagged oscillating (its numbers kept); a "
              "status code: flights that ended early (how many of the seeds).")
    page.table(verdict.table(flown))
    page.figure(Path(OVERVIEW), "every controller on every bundled scenario, ranked by RMSE. "
                "Reproduce: quadmfc report" + (" --quick" if plan.duration_s else ""),
                lambda path: reportfigures.ranking(flown, path, "quick" if plan.duration_s
                                                   else ""))


PAGES = ("index.html", "report.md")
DATA = "data"


def _checkpoint(folder: Path, key: str) -> Path:
    return folder / DATA / f"section-{key}.json"


def _files(folder: Path, todo: Sequence[Section]) -> list[Path]:
    """Every file the report writes into ``folder``."""
    names = [*PAGES, OVERVIEW, f"{DATA}/versions.json"]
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
    """A digest of the bundled scenario files, of quadmfc's own source and of its data (the
    shipped policy: a retrained one flies differently): a section is taken from an earlier
    run only if it was flown from the same (a checkout's edits do not change the version)."""
    h = hashlib.sha256()
    package = Path(__file__).parents[1]  # quadmfc/, this file is in quadmfc/studies/
    files = [*scenario.bundled().values(), *sorted(package.rglob("*.py")),
             *sorted((package / "data").rglob("*.npz"))]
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
              + (" **Quick: a smoke test.** Shorter flights (each long enough for its events), "
                 "fewer seeds and a small tuning budget: the numbers check the machinery, not "
                 "the science; `quadmfc report` without `--quick` is the report." if quick
                 else ""))
    results: dict[str, Any] = {}
    blocks: dict[str, list] = {}
    resumed, done = [], []
    try:
        for s in todo:
            head = [("h", (2, s.heading))] if s.heading else []
            stamp = _stamp(s.key, plan, quick)
            kept = _resumed(folder, s, stamp)
            if kept is not None:
                progress(f"{s.key}: kept from an earlier run")
                blocks[s.key] = head + kept["blocks"]
                results[s.key] = kept["result"]
                resumed.append(s.key)
            else:
                part = Page(folder)
                results[s.key] = s.make(part, results)
                _keep(folder, s.key, stamp, part.blocks, results[s.key])
                blocks[s.key] = head + part.blocks
            done.append(s.key)
        with _writing(folder / OVERVIEW):
            _verdict(page, results, plan)
        for key in sorted(blocks, key=_place):
            page.blocks += blocks[key]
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
