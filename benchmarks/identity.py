"""Every bundled scenario with every built-in controller, whole, on two paths (the default, numba
or numba-callback, against numpy, quadmfc.flight.engine): are the flights the same, bit for bit,
and how far apart are the metrics.

    python benchmarks/identity.py          # the default path (no engine asked); ~100 s of CPU
    python benchmarks/identity.py --engine numba-callback   # the callback asked for, or numba

tests/test_numba_path.py checks the same on 3 s flights in the suite; this is the whole length.
"""

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from quadmfc import scenario  # noqa: E402
from quadmfc.controllers import COMPARED  # noqa: E402
from quadmfc.flight import sim  # noqa: E402
from quadmfc.flight.engine import ENV  # noqa: E402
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
    parser.add_argument("--engine", default="default",
                        choices=("default", "numba", "numba-callback"),
                        help="the path compared with numpy (default: the default, no engine "
                        "asked: numba-callback where it can fly, else numba)")
    engine = parser.parse_args().engine
    if engine == "default" and os.environ.get(ENV):
        parser.error(f"{ENV} is set: unset it to compare the default path")
    names = sorted(p.stem for p in scenarios_dir().glob("*.toml"))
    same, flew = 0, {}
    for name in names:
        s = scenario.load(name)
        for controller in COMPARED:
            a, b = (sim.fly(s, controller, engine=e)
                    for e in (None if engine == "default" else engine, "numpy"))
            identical = all(np.array_equal(a.data[k], b.data[k], equal_nan=True)
                            for k in b.data)
            same += identical
            flew[a.engine] = flew.get(a.engine, 0) + 1
            print(f"{name:12s} {controller:5s} {a.engine:14s} {a.status[0].code:12s} "
                  f"{'bit for bit' if identical else 'DIFFERENT'}   worst metric difference "
                  f"{worst_metric(metrics.compute(a, 0), metrics.compute(b, 0)):.3g}")
    print(f"{same} of {len(names) * len(COMPARED)} flights the same bit for bit on both paths"
          f" ({engine} asked for, the engine each flew in its row: "
          + ", ".join(f"{n} {e}" for e, n in sorted(flew.items())) + ")")


if __name__ == "__main__":
    main()
