"""Where one flight's time goes, stage by stage: the loop's methods timed in place.

Each stage's methods are patched with a wall-clock accumulator while :class:`Stages` is installed
(a fraction of a microsecond a call, charged to the stage). Nested stages are made exclusive: the
plant's step without the physics and the force models inside it, the position tick
(``Loop._command``) without the controller and the monitor (only what ran inside them: the floor
settle's physics, before the first tick, is not the plant's step's); "glue" is the flight less
every stage.

``python benchmarks/stages.py`` prints the Python time of a position tick (a flight's wall time
outside ``Batch.step``, per tick) of one ``square`` and of 1000 ``hover`` flights, and the
square's breakdown.
"""

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

from mujoco import batch as mjbatch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from quadmfc import controllers, scenario  # noqa: E402
from quadmfc.flight import callback, monitor, plant, sim  # noqa: E402
from quadmfc.flight import loop as loop_mod  # noqa: E402
from quadmfc.flight.attitude import AttitudeController, CompiledAttitudeController  # noqa: E402
from quadmfc.flight.mixer import CompiledMixer, Mixer  # noqa: E402
from quadmfc.world.forces import aero  # noqa: E402

PHYSICS, DRAG, PLANT, ATTITUDE = ("physics (Batch.step)", "rotor drag and wind",
                                  "plant's writes", "attitude loop + mixer")
CONTROLLER, MONITOR, SENSE, TICK = ("position controller", "monitor",
                                    "sensing and log copies", "position tick, rest")
INSIDE = {PLANT: (PHYSICS, DRAG), TICK: (CONTROLLER, MONITOR)}


class Stages:
    """``with Stages(controller_cls) as s: fly()``; then ``s.exclusive()`` (seconds a stage)."""

    def __init__(self, controller_cls) -> None:
        self.seconds = dict.fromkeys((PHYSICS, DRAG, PLANT, ATTITUDE, CONTROLLER, MONITOR,
                                      SENSE, TICK), 0.0)
        self._patches = [(mjbatch.Batch, "step", PHYSICS), (aero.AirDrag, "update", DRAG),
                         (plant.Plant, "step", PLANT), (controller_cls, "update", CONTROLLER),
                         (monitor.Monitor, "check", MONITOR), (loop_mod.Loop, "_sense", SENSE),
                         (loop_mod.Loop, "_command", TICK)]
        twin = getattr(controller_cls, "compiled_twin", None)  # what the numba engines fly
        if twin is not None and twin() is not controller_cls:
            # update_into: what the loop calls on its own measurement (update calls it too:
            # a stage's time is counted once, outermost)
            self._patches += [(twin(), name, CONTROLLER) for name in ("update", "update_into")
                              if name in twin().__dict__]
        self._patches += [(c, "update", ATTITUDE)
                          for c in (AttitudeController, CompiledAttitudeController)]
        self._patches += [(c, "mix", ATTITUDE) for c in (Mixer, CompiledMixer)]
        # the callback path's one Batch.step a position period is called from here instead
        self._patches.append((callback.Period, "fly", PLANT))
        self._saved: list = []
        self._depth = dict.fromkeys(self.seconds, 0)
        self._nested = dict.fromkeys(INSIDE, 0.0)  # inner stages' time inside each outer one

    def _timed(self, label, fn):
        seconds, depth, nested = self.seconds, self._depth, self._nested
        outers = [outer for outer, inner in INSIDE.items() if label in inner]

        def timed(*args, **kwargs):
            if depth[label]:  # inside the same stage already: counted there
                return fn(*args, **kwargs)
            depth[label] += 1
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent = time.perf_counter() - t0
                seconds[label] += spent
                depth[label] -= 1
                for outer in outers:  # what an outer stage holds of it (not the floor settle's
                    if depth[outer]:  # physics, outside the plant's step)
                        nested[outer] += spent

        return timed

    def __enter__(self) -> "Stages":
        for owner, name, label in self._patches:
            fn = owner.__dict__[name]
            self._saved.append((owner, name, fn))
            setattr(owner, name, self._timed(label, fn))
        make = loop_mod.attitude_tick  # the compiled tick, built per loop

        def timed_make(*args):
            tick = make(*args)
            return None if tick is None else self._timed(ATTITUDE, tick)

        self._saved.append((loop_mod, "attitude_tick", make))
        loop_mod.attitude_tick = timed_make
        return self

    def __exit__(self, *exc) -> None:
        for owner, name, fn in reversed(self._saved):
            setattr(owner, name, fn)
        self._saved.clear()

    def exclusive(self) -> dict[str, float]:
        out = dict(self.seconds)
        for outer, spent in self._nested.items():
            out[outer] -= spent
        return out


def breakdown(s, controller: str, engine: str) -> tuple[float, dict[str, float]]:
    """(wall time of one flight, {stage: exclusive seconds, "glue": the rest}) of scenario
    ``s`` flown by its ``controller`` on ``engine``."""
    with Stages(controllers.resolve(s.controller[controller].kind)) as st:
        t0 = time.perf_counter()
        sim.fly(s, controller, engine=engine)
        total = time.perf_counter() - t0
    out = st.exclusive()
    out["glue"] = total - sum(out.values())
    return total, out


def python_per_tick(s, controller: str, engine: str, n: int = 1) -> tuple[float, float]:
    """(us a position tick outside ``Batch.step``, us inside it) of ``n`` flights of scenario
    ``s`` as one batch, the Loop's build excluded; CPU time of the process (the Batch's worker
    threads included inside), so that a shared machine's load counts less than in wall time."""
    inside = 0.0
    step = mjbatch.Batch.step

    def timed(batch, *args, **kwargs):
        nonlocal inside
        t0 = time.process_time()
        try:
            return step(batch, *args, **kwargs)
        finally:
            inside += time.process_time() - t0

    loop = loop_mod.Loop(s, controller, n=n, engine=engine)
    inside = 0.0
    mjbatch.Batch.step = timed
    try:
        t0 = time.process_time()
        log = loop_mod.run_to_end(loop)
        total = time.process_time() - t0
    finally:
        mjbatch.Batch.step = step
    assert log.engine == engine, f"asked {engine}, flew {log.engine}"  # no silent fallback
    ticks = len(log.data["t"])
    return (total - inside) / ticks * 1e6, inside / ticks * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="median of this many flights")
    parser.add_argument("--flights", type=int, default=1000, help="the hover batch's size")
    args = parser.parse_args()
    square = scenario.load("square", ["duration_s=10"])
    # without its pulse: the callback flies no prescribed pulse (as benchmarks/speed.py)
    hover = dataclasses.replace(scenario.load("hover", ["duration_s=2"]), disturbance=())
    for engine in ("numba", "numba-callback"):
        for s, n in ((square, 1), (hover, args.flights)):
            python_per_tick(s, "ipd", engine, n)  # warm: the JIT's cache loaded
            runs = [python_per_tick(s, "ipd", engine, n) for _ in range(args.repeat)]
            py = statistics.median(r[0] for r in runs)
            inside = statistics.median(r[1] for r in runs)
            print(f"{engine:14s} {s.name:6s} n = {n:4d}: Python {py:7.1f} us a position tick, "
                  f"Batch.step {inside:7.1f} us (CPU, medians of {args.repeat})")
        runs = [breakdown(square, "ipd", engine) for _ in range(args.repeat)]
        total = statistics.median(r[0] for r in runs)
        ticks = int(round(square.duration_s * square.rates.position_hz))
        print(f"  square's breakdown on {engine}, us a tick (wall, medians of {args.repeat}; "
              f"flight {total / ticks * 1e6:.1f}): "
              + ", ".join(f"{k} {statistics.median(r[1][k] for r in runs) / ticks * 1e6:.1f}"
                          for k in runs[0][1]))


if __name__ == "__main__":
    main()
