"""How fast a recording is written: the two 30 s flights of ``quadmfc compare square``.

    python benchmarks/recording.py             # best of 3
    python benchmarks/recording.py --repeat 10

The target is under 1 s for the pair (3000 samples each), so that writing the recording is
small beside flying. Everything is sent column-wise (``send_columns``), encoded in memory and
written once; this times exactly ``quadmfc.outputs.recording.write``.
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from quadmfc import scenario  # noqa: E402
from quadmfc.flight import sim
from quadmfc.outputs import recording

TARGET_S = 1.0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3, help="best of this many writes")
    args = p.parse_args()
    s = scenario.load("square", ["duration_s=30"])
    logs = [sim.fly(s, c) for c in ("pd", "ipd")]
    times = []
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "square-compare.rrd"
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            recording.write(logs, path, title="square: pd vs ipd")
            times.append(time.perf_counter() - t0)
        size = path.stat().st_size
    best = min(times)
    print(f"recording of 2 x {logs[0].t.size} samples, {size / 1e6:.1f} MB: {best * 1e3:.0f} ms "
          f"(target {TARGET_S * 1e3:.0f} ms: {'met' if best < TARGET_S else 'NOT met'})")


if __name__ == "__main__":
    main()
