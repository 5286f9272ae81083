"""The world's per-tick stages on the ``numba`` path, before and after their compiled twins
(quadmfc.world.kernels), measured in the same run.

    nice -n 10 python benchmarks/world.py            # about two minutes on 2 shared cores
    nice -n 10 python benchmarks/world.py --stages   # the per-stage table alone (seconds)

1. Each stage alone, per call (microseconds, best of 5 timeit repeats, no profiler: cProfile's
   per-call overhead inflates small Python functions several times): the wind field's sample
   (steady + Dryden; steady + a 1-cos gust), an additive sensor channel (white noise, delayed),
   the rotor gains' update (``Gains.update``), a prescribed pulse's and RotorS's wind force's
   ``update``, the force models' ``merge``; numpy and, where there is one, compiled; n = 1 and
   n = 100 flights.
2. Whole flights of the bundled ``wind``, ``gust``, ``sensors`` (and ``sensors`` with a noisy,
   biased, delayed gyro: an attitude-rate channel), ``motor-fault``, 10 s with the iPD, on
   ``numba`` with the world's twins (``after``), on ``numba`` with them switched off
   (``before``: the world's stages numpy, as before this change) and on ``numpy``: the median
   CPU time of interleaved rounds, and after / before. The load average is printed: the
   machine may be shared, so compare ratios within one run.
"""

import argparse
import os
import statistics
import sys
import time
import timeit
from contextlib import contextmanager
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from quadmfc import scenario  # noqa: E402
from quadmfc.flight import sim  # noqa: E402
from quadmfc.world import actuators  # noqa: E402
from quadmfc.world.forces import Wrench, merge, pulses  # noqa: E402
from quadmfc.world.forces.wind import Dryden, RotorsWindForce, WindField  # noqa: E402
from quadmfc.world.sensors.channels import Channel  # noqa: E402

GYRO = ["sensors.rates.std_radps=0.01", "sensors.rates.bias_radps=[0.01, 0.0, -0.02]",
        "sensors.rates.delay_s=0.004"]
FLIGHTS = {"wind": [], "gust": [], "sensors": [], "sensors+gyro": GYRO, "motor-fault": []}


def per_call(fn, number: int = 2000) -> float:
    """Microseconds per call of ``fn``, best of 5 repeats."""
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def ticking(f):
    """``f(t)`` at a new time at each call (10 ms apart)."""
    t = [0.0]

    def call():
        t[0] += 0.01
        return f(t[0])

    return call


def stages(n: int) -> None:
    seeds = list(range(n))

    def wind(compiled: bool):
        d = Dryden(np.full((n, 3), 0.3), np.full((n, 3), 7.84), np.full(n, 3.0), 0.01, seeds)
        field = WindField(np.tile([3.0, 0.0, 0.0], (n, 1)), [], d, np.tile([1.0, 0.0, 0.0],
                                                                             (n, 1)))
        if compiled:
            field.compile()
        return ticking(field.velocity)

    def channel(compiled: bool):
        ch = Channel(n, seeds, 1, 0.01, std=0.01, delay=2)
        if compiled:
            ch.compile()
        value, i = np.ones((n, 3)), [0]

        def call():
            i[0] += 1
            return ch(i[0], value)

        return call

    gust = WindField(np.zeros((n, 3)), [(0.0, 1e9, np.ones((n, 3)))])
    faults = actuators.PerFlight(np.ones((n, 4)), np.full((n, 4), 0.0125), np.full((n, 4), 0.025),
                                 (actuators.Fault(np.zeros(n, int), np.full(n, 1e9),
                                                  np.full(n, 0.7)),))
    gains = actuators.Gains(faults, np.ones((n, 4)))
    pulse = pulses.Pulses(np.tile([1.0, 0.0, 0.0], (1000, 1)), 2, 0.001, n)
    force = RotorsWindForce(np.ones((n, 3)), np.ones((n, 3)), 0, 10**9, 2, 0.001)
    held = Wrench(np.ones((n, 3)))
    rows = [
        ("wind field sample (steady + Dryden)", wind(False), wind(True)),
        ("sensor channel (white noise, delayed)", channel(False), channel(True)),
        ("wind field sample (steady + 1-cos gust)", ticking(gust.velocity), None),
        ("rotor gains update (a fault later)", ticking(gains.update), None),
        ("pulse update (inside its pulse)", ticking(lambda t: pulse.update(t % 0.9, None)), None),
        ("RotorS wind force update", ticking(lambda t: force.update(t, None)), None),
        ("merge of two models' wrenches", lambda: merge([held, held], 2), None),
    ]
    print(f"n = {n}: microseconds per call, numpy / compiled")
    for what, numpy_fn, compiled_fn in rows:
        a = per_call(numpy_fn)
        c = None if compiled_fn is None else per_call(compiled_fn)
        b = "" if c is None else f"{c:7.1f}  ({a / c:.1f}x)"
        print(f"  {what:40s} {a:7.1f}   {b}".rstrip())


@contextmanager
def world_numpy():
    """The world's compiled twins switched off: their ``compile()`` does nothing."""
    saved = WindField.compile, Channel.compile
    WindField.compile = Channel.compile = lambda self: None
    try:
        yield
    finally:
        WindField.compile, Channel.compile = saved


def flights(duration: float, rounds: int, sizes) -> None:
    def cpu(fn) -> float:
        t0 = time.process_time()
        fn()
        return time.process_time() - t0

    print(f"whole flights, {duration:g} s, iPD; CPU s, medians of {rounds} interleaved rounds")
    for name, extra in FLIGHTS.items():
        s = scenario.load(name.split("+")[0], [f"duration_s={duration}", *extra])
        for n in sizes:
            seeds = list(range(n))

            def after(s=s, n=n, seeds=seeds):
                sim.fly(s, "ipd", n=n, seeds=seeds, engine="numba")

            def before(s=s, n=n, seeds=seeds):
                with world_numpy():
                    sim.fly(s, "ipd", n=n, seeds=seeds, engine="numba")

            def numpy_path(s=s, n=n, seeds=seeds):
                sim.fly(s, "ipd", n=n, seeds=seeds, engine="numpy")

            runs = (before, after, numpy_path)
            times: list[list[float]] = [[] for _ in runs]
            for fn in runs:  # warm: the JIT cache loaded, the first-call costs paid
                fn()
            for _ in range(rounds):
                for out, fn in zip(times, runs, strict=True):
                    out.append(cpu(fn))
            b, a, p = (statistics.median(t) for t in times)
            print(f"  {name:13s} n = {n:3d}   numba before {b:7.3f}   after {a:7.3f}   "
                  f"after / before {a / b:.3f}   numpy {p:7.3f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stages", action="store_true", help="the per-stage table alone")
    p.add_argument("--duration", type=float, default=10.0, help="flight length, s")
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 100], help="batch sizes")
    args = p.parse_args()
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} at the start")
    for n in args.sizes:
        stages(n)
    if not args.stages:
        flights(args.duration, args.rounds, args.sizes)
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} at the end")


if __name__ == "__main__":
    main()
