"""Every bundled scenario with every built-in controller, whole, on both paths (numba and numpy,
quadmfc.flight.engine): are the flights the same, bit for bit, and how far apart are the metrics.

    python benchmarks/identity.py          # about a minute and a half of CPU
    python benchmarks/identity.py --engine numba-callback   # the callback path against numpy

tests/test_numba_path.py checks the same on 3 s flights in the suite; this is the whole length.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from quadmfc import scenario  # noqa: E402
from quadmfc.controllers import COMPARED  # noqa: E402
from quadmfc.flight import sim  # noqa: E402
from quadmfc.outputs import metrics  # noqa: E402
from quadmfc.resources import scenarios_dir  # noqa: E402


def worst_metric(a: dict, b: dict) -> float:
    """The largest |a - b| over the metrics both give as numbers (NaN against NaN: 0)."""
    out = 0.0
    for key, axes in b.items():
        for axis, want in axes.items():
            got = a[key][axis]
            if isinstance(want, float) and isinstance(got, float) and not (
                    np.isnan(want) and np.isnan(got)):
                out = max(out, abs(got - want))
    return out


def main() -> None:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engine", default="numba", choices=("numba", "numba-callback"),
                        help="the path compared with numpy (default numba)")
    engine = parser.parse_args().engine
    names = sorted(p.stem for p in scenarios_dir().glob("*.toml"))
    same = 0
    for name in names:
        s = scenario.load(name)
        for controller in COMPARED:
            a, b = (sim.fly(s, controller, engine=e) for e in (engine, "numpy"))
            identical = all(np.array_equal(a.data[k], b.data[k], equal_nan=True)
                            for k in b.data)
            same += identical
            print(f"{name:12s} {controller:5s} {a.engine:14s} {a.status[0].code:12s} "
                  f"{'bit for bit' if identical else 'DIFFERENT'}   worst metric difference "
                  f"{worst_metric(metrics.compute(a, 0), metrics.compute(b, 0)):.3g}")
    print(f"{same} of {len(names) * len(COMPARED)} flights the same bit for bit on both paths"
          f" ({engine} asked for, the engine each flew in its row)")


if __name__ == "__main__":
    main()
