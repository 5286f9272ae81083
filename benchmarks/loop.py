"""This checkout's ``fly`` against the whole package of an earlier commit, in one run.

    python benchmarks/loop.py                  # against the last commit without quadmfc.Loop
    python benchmarks/loop.py --against REV    # against commit REV

Run inside a git checkout: commit REV's ``quadmfc/``, ``models/`` and ``scenarios/`` are extracted
(``git archive``) into a temporary folder, and two worker processes fly, one on each package, each
told in turn what to fly. Each case is flown ``--rounds`` times by each, alternating which goes
first; the figure is the median wall time of each and their ratio (today / earlier), and the same of
each worker's CPU time (steadier on a loaded machine, where the wall time also counts the waits).
The two also fly the same flights, bit for bit: the script says so, or which signal differs.
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# what each worker runs: the package on its path first; one JSON line in, one out
WORKER = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
from quadmfc import scenario
try:
    from quadmfc.flight.sim import fly
except ImportError:  # before the package moves of issue 15
    from quadmfc.sim import fly
for line in sys.stdin:
    job = json.loads(line)
    s = scenario.load(job["scenario"], job["overrides"])
    t0, c0 = time.perf_counter(), time.process_time()
    log = fly(s, "ipd", n=job["n"], seeds=list(range(job["n"])))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if job.get("save"):
        np.savez(job["save"], **{k: np.asarray(v) for k, v in log.data.items()})
    print(json.dumps([wall, cpu]), flush=True)
"""


def git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], check=True, capture_output=True,
                          text=True).stdout


def before_loop() -> str:
    """The newest commit whose package has no ``class Loop``."""
    for rev in git("log", "--format=%H", "--", "quadmfc/sim.py").split():
        if "\nclass Loop" not in git("show", f"{rev}:quadmfc/sim.py"):
            return rev
    raise SystemExit("benchmarks/loop.py: no commit without class Loop: give --against")


class Worker:
    def __init__(self, root: Path):
        self.proc = subprocess.Popen([sys.executable, "-c", WORKER, str(root)], text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    def fly(self, job: dict) -> tuple[float, float]:
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit("benchmarks/loop.py: a worker died (see its error above)")
        return tuple(json.loads(line))

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def differences(a: Path, b: Path) -> list[str]:
    x, y = np.load(a), np.load(b)
    return sorted(set(x.files) ^ set(y.files)) + [
        k for k in x.files if k in y.files and not np.array_equal(x[k], y[k], equal_nan=True)]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--against", default=None, help="the commit to compare with (default: the "
                   "last one without class Loop)")
    p.add_argument("--rounds", type=int, default=5, help="alternating rounds (median)")
    p.add_argument("--duration", type=float, default=10.0, help="seconds of each flight")
    p.add_argument("--flights", type=int, default=100, help="batch size of the batch case")
    a = p.parse_args()
    rev = git("rev-parse", a.against or before_loop()).strip()
    cases = [("square, iPD, 1 flight", "square", a.duration, 1),
             (f"hover, iPD, {a.flights} flights", "hover", a.duration / 5, a.flights)]
    with tempfile.TemporaryDirectory() as tmp:
        old_root = Path(tmp) / "old"
        old_root.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "quadmfc", "models",
                                  "scenarios"],
                                 check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old_root)], input=archive, check=True)
        workers = {"now": Worker(ROOT), "old": Worker(old_root)}
        print(f"fly of this checkout vs commit {rev[:12]}: median of {a.rounds} alternating "
              "rounds")
        try:
            for name, scen, duration, n in cases:
                job = {"scenario": scen, "overrides": [f"duration_s={duration:g}"], "n": n}
                for w in workers.values():  # a warm-up flight each: caches, first allocations
                    w.fly(job)
                wall = {"now": [], "old": []}
                cpu = {"now": [], "old": []}
                for i in range(a.rounds):
                    for who in ("now", "old") if i % 2 == 0 else ("old", "now"):
                        save = str(Path(tmp) / f"{who}.npz") if i == 0 else None
                        dt, dc = workers[who].fly({**job, "save": save})
                        wall[who].append(dt)
                        cpu[who].append(dc)
                diff = differences(Path(tmp) / "now.npz", Path(tmp) / "old.npz")
                same = "the same flights bit for bit" if not diff else "DIFFER in " + ", ".join(
                    diff)
                new, before = statistics.median(wall["now"]), statistics.median(wall["old"])
                new_cpu, old_cpu = statistics.median(cpu["now"]), statistics.median(cpu["old"])
                print(f"  {name}, {duration:g} s: now {new * 1e3:8.1f} ms, before "
                      f"{before * 1e3:8.1f} ms, ratio {new / before:.3f} (CPU time: "
                      f"{new_cpu * 1e3:.1f} ms, {old_cpu * 1e3:.1f} ms, ratio "
                      f"{new_cpu / old_cpu:.3f}); {same}")
        finally:
            for w in workers.values():
                w.close()


if __name__ == "__main__":
    main()
