"""The README's generated blocks: the paper's scenarios flown with every built-in controller
(each scenario's ``controllers``), and the resolved ``hover`` scenario as the scenario-file
reference.

    python scripts/results.py            # print them
    python scripts/results.py --write    # put them into README.md
    python scripts/results.py --check    # exit 1 if README.md differs from what flies today
"""

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quadmfc import metrics, scenario, sim  # noqa: E402
from quadmfc.flightlog import Status  # noqa: E402
from scripts import readme  # noqa: E402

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
]


FLAGGED_MARK = "†"
FLAGGED_NOTE = (f"{FLAGGED_MARK} flagged (`oscillating`): the flight flew the whole scenario, "
                "but in a sustained oscillation (`quadmfc run SCENARIO --ctrl CONTROLLER` says its "
                "frequency and amplitude); its numbers are kept, but they are not those of a "
                "settled flight.")


def fmt(v: float | None, status: Status) -> str:
    if v is None:
        return status.code if not status.ok else "-"
    return f"{v:.3g}" + (f" {FLAGGED_MARK}" if status.flagged else "")


def table() -> str:
    cache, names = {}, []
    for name in dict.fromkeys(r[0] for r in ROWS):
        s = scenario.load(name)
        names = list(dict.fromkeys([*names, *s.controllers]))
        cache[name] = {}
        for c in s.controllers:
            log = sim.fly(s, c)
            cache[name][c] = (metrics.compute(log), log.status[0])
    lines = ["| scenario | measure | " + " | ".join(f"`{c}`" for c in names) + " | paper Fig. |",
             "|---|---|" + "---|" * len(names) + "---|"]
    for name, metric, axis, text, fig in ROWS:
        cells = []
        for c in names:
            m, status = cache[name].get(c, ({metric: {axis: None}},
                                            Status("not flown", 0.0, "")))
            cells.append(fmt(m[metric][axis], status))
        lines.append(f"| `{name}` | {text} | " + " | ".join(cells) + f" | {fig} |")
    if any(st.flagged for flown in cache.values() for _, st in flown.values()):
        lines += ["", FLAGGED_NOTE]
    return "\n".join(lines)


def blocks() -> dict[str, str]:
    return {"results": table(),
            "scenario": "```toml\n" + scenario.dump(scenario.load("hover")) + "```"}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true")
    g.add_argument("--check", action="store_true")
    a = p.parse_args()
    stale = []
    for name, text in blocks().items():
        if a.write:
            readme.replace(name, text)
        elif a.check:
            if readme.block(name) != text.strip():
                stale.append(name)
        else:
            print(text)
    if stale:
        print(f"README.md's {', '.join(stale)} block is stale; "
              "run python scripts/results.py --write")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
