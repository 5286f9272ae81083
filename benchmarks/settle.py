"""The grouped floor settle (quadmfc.flight.plant.settle: one flight of each group of alike
flights stepped, its state copied) against stepping every flight, as before: every bundled
scenario flown whole as one batch of four flights, two payload masses and two seeds, both ways;
are the flights the same bit for bit, and what building a batch of 1000 hovers costs each way.

    python benchmarks/settle.py           # about a minute of CPU
"""

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from quadmfc import scenario  # noqa: E402
from quadmfc.flight import plant, sim  # noqa: E402
from quadmfc.flight.loop import Loop  # noqa: E402
from quadmfc.resources import scenarios_dir  # noqa: E402

GROUPED = plant.settle


def every_flight(b, steps: int) -> None:
    """The settle as it was: every flight stepped."""
    for done in range(0, steps, plant.SETTLE_CHUNK):
        b.step(nstep=min(plant.SETTLE_CHUNK, steps - done))


def fly(s, how, **kw):
    plant.settle = how
    try:
        return sim.fly(s, "ipd", **kw)
    finally:
        plant.settle = GROUPED


def main() -> None:
    names = sorted(p.stem for p in scenarios_dir().glob("*.toml"))
    same = 0
    for name in names:
        s = scenario.load(name)
        m = s.payload.mass_kg
        kw = dict(n=4, payload_mass_kg=[m, m + 0.01, m, m + 0.01], seeds=[1, 1, 2, 2])
        a, b = fly(s, GROUPED, **kw), fly(s, every_flight, **kw)
        identical = all(np.array_equal(a.data[k], b.data[k], equal_nan=True) for k in b.data)
        same += identical
        print(f"{name:16s} floor start {str(s.start.on_floor):5s} "
              f"{'bit for bit' if identical else 'DIFFERENT'}")
    print(f"{same} of {len(names)} bundled scenarios' batches the same bit for bit")
    s = scenario.load("hover", ["duration_s=2"])
    for label, how in (("grouped", GROUPED), ("every flight", every_flight)):
        plant.settle = how
        t0 = time.process_time()
        Loop(s, "ipd", 1000)
        print(f"building a loop of 1000 hovers, settle {label:12s} "
              f"{time.process_time() - t0:6.2f} s CPU")
    plant.settle = GROUPED


if __name__ == "__main__":
    main()
