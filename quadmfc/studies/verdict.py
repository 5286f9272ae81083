"""The report's verdict: the paper's claim, and what the flights say of it, every sentence
computed from the numbers with its uncertainty; and the one results table.

The inputs are what the report's sections return (JSON): per scenario, per controller, each
seed's 3-D RMSE (m; None for a flight that did not fly to the end) and status code; the
robustness sweeps' per-controller median RMSE at their hardest point.

Comparisons are paired by seed (the same seed is the same noise and the same world for both
controllers): the ratio PD RMSE / iPD RMSE of each seed, its mean with a 95 % bootstrap
interval over seeds (:func:`quadmfc.studies.sweep.stats`). A scenario without randomness flies
the same for every seed: then the ratio is exact and the sentence says so rather than
printing an interval of zero width as if it were measured. A flight flagged oscillating
(``oscillating``) keeps its numbers but is marked; one that ended early is never ranked.
"""

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from quadmfc.studies.sweep import stats

CLAIM = ("The paper's claim: the intelligent PD (iPD) improves on the classical PD in "
         "tracking and in robustness, rejecting the impulse (its Fig. 5) and the extra payload "
         "(its Fig. 7) better, at the gains of its Table II.")
FLAG = "\u2691"  # marks a cell with a flight flagged oscillating

Results = Mapping[str, Mapping[str, Mapping[str, Sequence[Any]]]]


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.3g}"


def ratios(results: Results, a: str, b: str) -> dict[str, dict[str, Any]]:
    """Per scenario where both ``a`` and ``b`` flew: the ratio RMSE(a) / RMSE(b) per seed where
    both flew to the end ``ok`` (``values``; a flight flagged oscillating keeps its numbers in
    the tables but wins nothing here), its :func:`stats`, and ``exact`` when every seed gave
    the same ratio (a scenario without randomness); ``missing`` counts the seeds left out."""
    out = {}
    for name, per in results.items():
        if a not in per or b not in per:
            continue
        pairs = [(x, y) for x, y, sa, sb in zip(per[a]["rmse"], per[b]["rmse"], per[a]["status"],
                                                 per[b]["status"], strict=True)
                 if x is not None and y is not None and y > 0 and sa == sb == "ok"]
        v = np.array([x / y for x, y in pairs])
        out[name] = {"values": v, "stats": stats(v), "exact": v.size > 1 and np.ptp(v) == 0,
                     "missing": len(per[a]["rmse"]) - v.size}
    return out


def _ratio_text(r: dict[str, Any]) -> str:
    st = r["stats"]
    if st["n"] == 0:
        return "no seed where both flew to the end without a flag"
    if r["exact"]:
        text = f"{_fmt(st['mean'])} (the same for all {st['n']} seeds: nothing random)"
    elif st["ci_low"] is None:
        text = f"{_fmt(st['mean'])} (one seed: no interval)"
    else:
        text = f"{_fmt(st['mean'])} [95 % CI {_fmt(st['ci_low'])}, {_fmt(st['ci_high'])}]"
    if r["missing"]:
        text += f", {r['missing']} seed(s) left out (a flight flagged oscillating or ended early)"
    return text


def _better(r: dict[str, Any]) -> bool | None:
    """True when ``b`` is better than ``a`` beyond the interval (ratio a/b above 1), False
    when worse, None when the interval holds 1 or there is no number."""
    st = r["stats"]
    if st["n"] == 0:
        return None
    lo, hi = (st["mean"], st["mean"]) if st["ci_low"] is None else (st["ci_low"], st["ci_high"])
    return True if lo > 1 else False if hi < 1 else None


def comparison(results: Results, a: str, b: str, when: str) -> str:
    """A sentence: on how many scenarios ``b`` has the lower RMSE than ``a`` beyond the
    interval of the paired ratio (:func:`ratio_table` gives the ratios)."""
    rs = ratios(results, a, b)
    if not rs:
        return f"{when}: {a} and {b} were not both flown."
    verdicts = {name: _better(r) for name, r in rs.items()}
    wins = [n for n, v in verdicts.items() if v]
    losses = [n for n, v in verdicts.items() if v is False]
    unsure = [n for n, v in verdicts.items() if v is None]
    text = (f"{when}, {b} has a lower RMSE than {a} on {len(wins)} of {len(rs)} scenarios"
            + (f" ({', '.join(wins)})" if wins else "")
            + (f", a higher one on {len(losses)} ({', '.join(losses)})" if losses else "")
            + (f", and cannot be told apart on {len(unsure)} ({', '.join(unsure)})"
               if unsure else "") + ".")
    return text


def ratio_table(results: Results, pairs: Sequence[tuple[str, str]]) -> list[list[str]]:
    """Scenarios x pairs (a, b): the paired ratio RMSE(a) / RMSE(b) of each scenario, its
    interval, or why there is none."""
    rows = [["scenario", *(f"RMSE({a}) / RMSE({b})" for a, b in pairs)]]
    per = [ratios(results, a, b) for a, b in pairs]
    for name in results:
        rows.append([name, *(_ratio_text(r[name]) if name in r else "not flown" for r in per)])
    return rows


def best_per_scenario(results: Results) -> str:
    """A sentence: who has the lowest mean RMSE on each scenario (over the seeds that flew to
    the end; a flagged controller named as such)."""
    parts = []
    for name, per in results.items():
        means = {c: float(np.mean([v for v in r["rmse"] if v is not None]))
                 for c, r in per.items() if any(v is not None for v in r["rmse"])}
        if not means:
            parts.append(f"{name}: none flew to the end")
            continue
        best = min(means, key=means.get)
        flagged = " (flagged oscillating)" if "oscillating" in per[best]["status"] else ""
        parts.append(f"{name} {best}{flagged} ({_fmt(means[best])} m)")
    return "Lowest mean RMSE, every controller counted: " + "; ".join(parts) + "."


def robustness(hardest: Mapping[str, Mapping[str, float | None]], a: str, b: str) -> str | None:
    """A sentence on the sweeps' hardest points: ``b``'s median RMSE against ``a``'s."""
    parts = []
    for title, medians in hardest.items():
        x, y = medians.get(a), medians.get(b)
        if x is None or y is None:
            parts.append(f"{title}: {a} {_fmt(x)} m, {b} {_fmt(y)} m (a controller with no "
                         "flight ok)")
        else:
            parts.append(f"{title}: median RMSE {b} {_fmt(y)} m against {a} {_fmt(x)} m "
                         f"({_fmt(x / y) if y > 0 else '-'} times)")
    if not parts:
        return None
    return "Under the world's disturbances, at the hardest point of each robustness sweep: " + \
        "; ".join(parts) + "."


def conclusion(stated: Results, a: str = "pd", b: str = "ipd") -> str:
    """The one-line answer, from the paired comparisons at the stated gains and after tuning."""
    def tally(a_: str, b_: str) -> tuple[int, int, int]:
        v = [_better(r) for r in ratios(stated, a_, b_).values()]
        return sum(x is True for x in v), sum(x is False for x in v), len(v)

    w, lose, n = tally(a, b)
    wt, lt, nt = tally(f"{a}_tuned", f"{b}_tuned")
    if n == 0:
        return "Verdict: the iPD and the PD were not both flown; nothing can be said."
    at = (f"holds at the paper's gains on {w} of {n} scenarios"
          + (f" and is reversed on {lose}" if lose else ""))
    if nt:
        after = (f"after tuning both on the same cost and budget the iPD stays ahead on {wt} "
                 f"of {nt}" + (f" and falls behind on {lt}" if lt else ""))
    else:
        after = "the tuned variants were not flown"
    # "does not hold" needs a scenario where the iPD is worse beyond the interval: where none
    # can be told apart (every flight flagged, say) the flights cannot decide
    whole = ("holds" if w == n and (nt == 0 or wt == nt)
             else "holds in part" if w else "does not hold" if lose or lt
             else "cannot be decided from these flights")
    return f"Verdict: the claim {whole}. It {at}; {after}."


def per_airframe(results: Results, airframe: Mapping[str, str],
                 order: Sequence[str] = ()) -> dict[str, Results]:
    """The results split by airframe (``airframe``: scenario -> its ``vehicle``), airframes in
    ``order`` (the paper's first), any other after them as first met: the claim is judged on
    each airframe alone, never pooled across them."""
    out: dict[str, dict] = {frame: {} for frame in order}
    for name, per in results.items():
        out.setdefault(airframe[name], {})[name] = per
    return {frame: res for frame, res in out.items() if res}


def carry_over(by_airframe: Mapping[str, Results], a: str = "pd", b: str = "ipd") -> str:
    """A sentence: on how many scenarios of each airframe ``b`` beats ``a`` at the stated gains
    (beyond the paired interval), and whether the first airframe's advantage carries over to
    the others; empty with fewer than two airframes."""
    if len(by_airframe) < 2:
        return ""
    tally = {}
    for frame, res in by_airframe.items():
        v = [_better(r) for r in ratios(res, a, b).values()]
        tally[frame] = (sum(x is True for x in v), sum(x is False for x in v), len(v))
    parts = [f"{frame} {w} of {n}" + (f" (behind on {lose})" if lose else "")
             for frame, (w, lose, n) in tally.items()]
    first, *others = tally
    share = {f: w / n if n else 0.0 for f, (w, _, n) in tally.items()}
    if share[first] == 0:
        how = f"there is no advantage on {first} to carry over"
    elif all(share[f] >= share[first] for f in others):
        how = "the advantage carries over"
    elif all(share[f] == 0 for f in others):
        how = "the advantage does not carry over"
    else:
        how = "the advantage carries over in part"
    return (f"Airframes: at the stated gains {b} has the lower RMSE than {a} on "
            + ", ".join(parts) + f" scenarios: {how}.")


def table(results: Results) -> list[list[str]]:
    """Controllers x scenarios: the mean 3-D RMSE (m) over the seeds that flew to the end,
    its range over seeds, a flag for a flight flagged oscillating, the status of those that
    ended early."""
    scenarios = list(results)
    controllers = list(dict.fromkeys(c for per in results.values() for c in per))
    rows = [["controller", *scenarios]]
    for c in controllers:
        row = [c]
        for name in scenarios:
            r = results[name].get(c)
            if r is None:
                row.append("")
                continue
            v = [x for x in r["rmse"] if x is not None]
            cell = _fmt(float(np.mean(v))) if v else ""
            if len(v) > 1 and np.ptp(v) > 0:
                cell += f" ({_fmt(min(v))}-{_fmt(max(v))})"
            ended = [s for s in r["status"] if s not in ("ok", "oscillating")]
            if "oscillating" in r["status"]:
                cell += f" {FLAG}"
            if ended:
                cell += (" " if cell else "") + f"{ended[0]} {len(ended)}/{len(r['status'])}"
            row.append(cell)
        rows.append(row)
    return rows


def learned(results: Results, policy: str, what: str, on: str = "square", base: str = "pd",
            algebraic: str = "ipd") -> str:
    """A sentence: what the learned ``policy`` (``what`` it is, e.g. a correction on ``base``)
    buys against the algebraic model-free control ``algebraic``: on how many scenarios it has
    the lower RMSE than each (beyond the paired interval, flights ``ok`` only; those against
    ``algebraic`` named), where it did not fly to the end, and its RMSE over theirs on
    scenario ``on``; empty if it was not flown."""
    if not any(policy in per for per in results.values()):
        return ""

    def wins(a: str) -> tuple[list[str], int]:
        rs = ratios(results, a, policy)
        return [n for n, r in rs.items() if _better(r)], len(rs)

    (won, n), (won_base, n_base) = wins(algebraic), wins(base)
    ended = [n for n, per in results.items() if policy in per
             and any(s not in ("ok", "oscillating") for s in per[policy]["status"])]
    text = (f"Learned against algebraic model-free control: `{policy}` ({what}) has a lower "
            f"RMSE than the {algebraic} on {len(won)} of {n} scenarios"
            + (f" ({', '.join(won)})" if won else "")
            + f" and than the {base} on {len(won_base)} of {n_base}")
    if ended:
        text += f"; it did not fly {', '.join(ended)} to the end"
    times = [(c, ratios(results, policy, c).get(on)) for c in (algebraic, base)]
    shown = [f"{_fmt(r['stats']['mean'])} times the {c}'s" for c, r in times
             if r is not None and r["stats"]["n"]]
    if shown:
        text += f"; on {on} its RMSE is {' and '.join(shown)}"
    return text + "."
