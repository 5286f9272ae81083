"""fly through ``Loop.step`` against the closed loop of an earlier commit, in one run.

    python benchmarks/loop.py                  # against the last commit without quadmfc.Loop
    python benchmarks/loop.py --against REV    # against quadmfc/sim.py of commit REV

Run inside a git checkout: the earlier ``quadmfc/sim.py`` is read with ``git show REV:...``
into a temporary module beside today's (the rest of the package is today's for both). Each
case is flown ``--rounds`` times by each loop, alternating which goes first; the figure is the
median wall time of each and their ratio (today / earlier), and the same of the process's CPU
time (steadier on a loaded machine, where the wall time also counts the waits). The two also
fly the same flights, bit for bit: the script says so, or which signal differs.
"""

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from quadmfc import scenario, sim  # noqa: E402

SIM = "quadmfc/sim.py"


def git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], check=True, capture_output=True,
                          text=True).stdout


def before_loop() -> str:
    """The newest commit whose sim.py has no ``class Loop``."""
    for rev in git("log", "--format=%H", "--", SIM).split():
        if "\nclass Loop" not in git("show", f"{rev}:{SIM}"):
            return rev
    raise SystemExit(f"benchmarks/loop.py: no commit of {SIM} without class Loop: give --against")


def load_sim(rev: str, folder: Path):
    """``quadmfc/sim.py`` of commit ``rev`` as a module of its own (quadmfc._sim_at_rev)."""
    path = folder / "sim_at_rev.py"
    path.write_text(git("show", f"{rev}:{SIM}"), encoding="utf-8")
    spec = importlib.util.spec_from_file_location("quadmfc._sim_at_rev", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def timed(module, s, n: int) -> tuple[float, float, object]:
    """(wall time, CPU time of the process, log) of ``n`` flights of ``s`` (iPD, seeds 0 to
    n - 1) by ``module.fly``."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = module.fly(s, "ipd", n=n, seeds=list(range(n)))
    return time.perf_counter() - t0, time.process_time() - c0, out


def differences(a, b) -> list[str]:
    return [name for name in a.data if not np.array_equal(a.data[name], b.data[name],
                                                          equal_nan=True)]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--against", default=None, help="the commit to compare with (default: the "
                   "last one whose sim.py has no class Loop)")
    p.add_argument("--rounds", type=int, default=5, help="alternating rounds (median)")
    p.add_argument("--duration", type=float, default=10.0, help="seconds of each flight")
    p.add_argument("--flights", type=int, default=100, help="batch size of the batch case")
    a = p.parse_args()
    rev = a.against or before_loop()
    with tempfile.TemporaryDirectory() as tmp:
        old = load_sim(git("rev-parse", rev).strip(), Path(tmp))
        cases = [
            ("square, iPD, 1 flight", scenario.load("square", [f"duration_s={a.duration:g}"]),
             1),
            (f"hover, iPD, {a.flights} flights",
             scenario.load("hover", [f"duration_s={a.duration / 5:g}"]), a.flights),
        ]
        print(f"fly through Loop.step (this checkout) vs the loop of {rev[:12]}: median of "
              f"{a.rounds} alternating rounds")
        for name, s, n in cases:
            times = {"loop": [], "old": []}
            cpu = {"loop": [], "old": []}
            logs = {}
            for module in (sim, old):  # a warm-up flight each: caches, first allocations
                timed(module, s, n)
            for i in range(a.rounds):
                order = ("loop", "old") if i % 2 == 0 else ("old", "loop")
                for who in order:
                    dt, dc, logs[who] = timed(sim if who == "loop" else old, s, n)
                    times[who].append(dt)
                    cpu[who].append(dc)
            new, before = statistics.median(times["loop"]), statistics.median(times["old"])
            new_cpu, before_cpu = statistics.median(cpu["loop"]), statistics.median(cpu["old"])
            diff = differences(logs["loop"], logs["old"])
            same = "the same flights bit for bit" if not diff else "DIFFER in " + ", ".join(diff)
            print(f"  {name}, {s.duration_s:g} s: Loop.step {new * 1e3:8.1f} ms, "
                  f"before {before * 1e3:8.1f} ms, ratio {new / before:.3f} (CPU time: "
                  f"{new_cpu * 1e3:.1f} ms, {before_cpu * 1e3:.1f} ms, ratio "
                  f"{new_cpu / before_cpu:.3f}); {same}")


if __name__ == "__main__":
    main()
