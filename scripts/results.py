"""The results table of README.md and of the site's results page (docs/results.md): the
paper's scenarios flown with every built-in controller (each scenario's ``controllers``) and
the shipped learned policy (:data:`LEARNED`), with the sentence on what it buys against the
iPD, computed from the table's flights. The site's other generated blocks, which fly nothing,
are scripts/docs.py's.

    python scripts/results.py            # print them
    python scripts/results.py --write    # put them into README.md and docs/results.md
    python scripts/results.py --check    # exit 1 if either differs from what flies today

The tests check one scenario at a time (:func:`check_scenario`), so that they run in parallel.
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quadmfc import controllers, scenario  # noqa: E402
from quadmfc.controllers import policy  # noqa: E402
from quadmfc.flight import sim  # noqa: E402
from quadmfc.flight.flightlog import Status  # noqa: E402
from quadmfc.outputs import metrics  # noqa: E402
from quadmfc.studies import verdict  # noqa: E402
from scripts import readme  # noqa: E402

LEARNED = controllers.INSTANCE["policy"]  # the shipped policy, flown beside the defaults

# (scenario, metric, axis, what the row says, paper figure)
ROWS = [
    ("hover", "disturbance_peak_m", "3d", "peak deviation after the 1 N s impulse, m", "5"),
    ("hover", "recovery_time_s", "3d", "back within 2 cm after the impulse, s", "5"),
    ("setpoint", "settling_time_s", "3d", "2 % settling to (-1, 1, 2), s", "6"),
    ("setpoint", "overshoot_pct", "z", "z overshoot, %", "6"),
    ("setpoint", "rmse", "3d", "RMSE, m", "6"),
    ("payload", "steady_state_error", "z", "z steady-state error with +0.2 kg, m", "7"),
    ("payload", "rmse", "3d", "RMSE, m", "7"),
    ("square", "rmse", "3d", "RMSE along the 2 m square, m", "9, 12"),
    ("square", "max_abs_error", "3d", "largest error along the square, m", "9, 12"),
    ("square", "control_effort", "3d", "control effort, m^2/s^3", "10"),
    ("wind", "rmse", "3d", "RMSE along the square in a 3 m/s wind with turbulence, m", "-"),
    ("gust", "max_abs_error", "3d", "peak deviation in the 5 m/s 1-cos gust, m", "-"),
    ("sensors", "rmse", "3d", "RMSE along the square, odometry noise and 20 ms delay, m", "-"),
    ("motor-fault", "steady_state_error", "3d",
     "steady-state error after rotor 0 loses 30 %, m", "-"),
    ("circle", "rmse", "3d", "RMSE along the 1 m circle at 2 m/s (0.41 g), m", "-"),
    ("figure8", "rmse", "3d", "RMSE along the figure eight (up to 1.11 g, tilt limit 50 deg), m",
     "-"),
    ("figure8", "max_abs_error", "3d", "largest error along the figure eight, m", "-"),
    # the second airframe: each row the hummingbird's row above, scaled (scenarios/crazyflie-*)
    ("crazyflie-hover", "disturbance_peak_m", "3d",
     "Crazyflie: peak deviation after the 0.0377 N s impulse, m", "-"),
    ("crazyflie-hover", "recovery_time_s", "3d", "Crazyflie: back within 2 cm after it, s", "-"),
    ("crazyflie-payload", "steady_state_error", "z",
     "Crazyflie: z steady-state error with +7.5 g, m", "-"),
    ("crazyflie-payload", "rmse", "3d", "Crazyflie: RMSE, m", "-"),
    ("crazyflie-square", "rmse", "3d", "Crazyflie: RMSE along the 2 m square, m", "-"),
    ("crazyflie-square", "max_abs_error", "3d", "Crazyflie: largest error along the square, m",
     "-"),
    ("crazyflie-motor-fault", "steady_state_error", "3d",
     "Crazyflie: steady-state error after rotor 0 loses 30 %, m", "-"),
]
SECOND = "crazyflie-"  # the second airframe's scenarios: the hummingbird's name after it


FLAGGED_MARK = "†"
FLAGGED_NOTE = (f"{FLAGGED_MARK} flagged (`oscillating`): the flight flew the whole scenario, "
                "but in a sustained oscillation (`quadmfc run SCENARIO --ctrl CONTROLLER` says its "
                "frequency and amplitude); its numbers are kept, but they are not those of a "
                "settled flight.")


def fmt(v: float | None, status: Status) -> str:
    if v is None:
        return status.code if not status.ok else "-"
    return f"{v:.3g}" + (f" {FLAGGED_MARK}" if status.flagged else "")


def columns() -> list[str]:
    """The table's controllers, in the order the scenarios name them."""
    names: list[str] = []
    for name in dict.fromkeys(r[0] for r in ROWS):
        names = list(dict.fromkeys([*names, *scenario.load(name).controllers]))
    return [*names, LEARNED]


def fly(name: str) -> dict[str, tuple[dict, Status]]:
    """Scenario ``name`` flown by each of its controllers and :data:`LEARNED`: their metrics
    and status."""
    s = scenario.load(name)
    out = {}
    for c in dict.fromkeys([*s.controllers, LEARNED]):
        log = sim.fly(s, c)
        out[c] = (metrics.compute(log), log.status[0])
    return out


def lines(name: str, flown: dict[str, tuple[dict, Status]], names: list[str]) -> list[str]:
    """The table's rows of scenario ``name``."""
    out = []
    for row_name, metric, axis, text, fig in ROWS:
        if row_name != name:
            continue
        cells = []
        for c in names:
            m, status = flown.get(c, ({metric: {axis: None}}, Status("not flown", 0.0, "")))
            cells.append(fmt(m[metric][axis], status))
        out.append(f"| `{name}` | {text} | " + " | ".join(cells) + f" | {fig} |")
    return out


def _ipd_ahead(flown: dict[str, tuple[dict, Status]], metric: str, axis: str) -> bool | None:
    """The iPD's |value| below the PD's; None when either flight was flagged or ended early
    (a number from an oscillating or unfinished flight is not a win)."""
    (m_pd, st_pd), (m_ipd, st_ipd) = flown["pd"], flown["ipd"]
    a, b = m_pd[metric][axis], m_ipd[metric][axis]
    if a is None or b is None or not (st_pd.ok and st_ipd.ok):
        return None
    return abs(b) < abs(a)


def carry_over(cache: dict[str, dict[str, tuple[dict, Status]]]) -> str:
    """Whether the iPD's advantage over the PD carries over to the second airframe, measure by
    measure: of the hummingbird's rows where the iPD does better, those where it does better
    on the Crazyflie's same row too, those where it does not, those that cannot say."""
    kept, lost, unsure = [], [], []
    for name, metric, axis, _, _ in ROWS:
        base = name.removeprefix(SECOND)
        row = next((r for r in ROWS if r[:3] == (base, metric, axis)), None)
        if base == name or base not in cache or row is None:
            continue
        if not _ipd_ahead(cache[base], metric, axis):
            continue  # no advantage on the hummingbird (or no clean number) to carry over
        label = f"`{base}` {row[3].rsplit(',', 1)[0]}"
        ahead = _ipd_ahead(cache[name], metric, axis)
        (kept if ahead else unsure if ahead is None else lost).append(label)
    n = len(kept) + len(lost) + len(unsure)
    text = (f"Does the iPD's advantage carry over to the Crazyflie? Of the {n} measures "
            f"above where the iPD beats the PD on the hummingbird, it beats it on the "
            f"Crazyflie too on {len(kept)}" + (f" ({', '.join(kept)})" if kept else ""))
    if lost:
        text += f", not on {len(lost)} ({', '.join(lost)})"
    if unsure:
        text += (f"; {len(unsure)} cannot say, a Crazyflie flight being flagged or ended "
                 f"({', '.join(unsure)})")
    return text + "."


def learned(cache: dict[str, dict[str, tuple[dict, Status]]]) -> str:
    """The sentence on :data:`LEARNED` against the iPD and the PD, from the table's RMSE rows
    (:func:`quadmfc.studies.verdict.learned`)."""
    rmse = {name: {c: {"rmse": [m["rmse"]["3d"] if st.completed else None],
                       "status": [st.code]} for c, (m, st) in cache[name].items()}
            for name, metric, _, _, _ in ROWS if metric == "rmse"}
    return verdict.learned(rmse, LEARNED, policy.describe(policy.SHIPPED))


def table() -> str:
    names = columns()
    cache = {name: fly(name) for name in dict.fromkeys(r[0] for r in ROWS)}
    out = ["| scenario | measure | " + " | ".join(f"`{c}`" for c in names) + " | paper Fig. |",
           "|---|---|" + "---|" * len(names) + "---|"]
    for name, flown in cache.items():
        out += lines(name, flown, names)
    if any(st.flagged for flown in cache.values() for _, st in flown.values()):
        out += ["", FLAGGED_NOTE]
    out += ["", carry_over(cache), "", learned(cache)]
    return "\n".join(out)


def check_scenario(name: str) -> list[str]:
    """What is stale in the README's results of scenario ``name`` alone (flying only it): its
    rows, and the flagged note if one of its flights is flagged; empty if current."""
    flown = fly(name)
    block = readme.block("results").splitlines()
    now = [line for line in block if line.startswith(f"| `{name}` |")]
    stale = [f"row: {line}" for line in lines(name, flown, columns()) if line not in now]
    stale += [f"gone: {line}" for line in now if line not in lines(name, flown, columns())]
    if any(st.flagged for _, st in flown.values()) and FLAGGED_NOTE not in block:
        stale.append("the flagged note")
    return stale


def blocks() -> dict[str, str]:
    return {"results": table()}


# block -> the files that carry it
FILES = {"results": (readme.README, ROOT / "docs" / "results.md")}


def _items() -> list[readme.Item]:
    return [(str(path.relative_to(ROOT)), path, name, text)
            for name, text in blocks().items() for path in FILES[name]]


def main() -> int:
    return readme.main(__doc__.splitlines()[0], _items, "scripts/results.py")


if __name__ == "__main__":
    sys.exit(main())
