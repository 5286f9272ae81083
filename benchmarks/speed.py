"""How fast quadmfc flies, against bare MuJoCo measured in the same run.

    python benchmarks/speed.py            # the figures of the site's Speed page (about a minute)
    python benchmarks/speed.py --quick    # shorter flights, same measurements
    python benchmarks/speed.py --docs     # and put the figures into docs/speed.md

Both flights have the rotor drag on (the default); each is also flown without it, to say what the
drag costs.

1. ``square`` with the iPD, one flight, no recording: real-time factor, and the ratio of the
   flight's wall time to bare ``mj_step`` over the same model and number of physics steps, both
   as a Python loop (one ``mj_step`` call a step) and as one ``mj_step(m, d, nstep)`` call (C).
2. ``hover`` flown by 1000 flights at once through ``mujoco.batch.Batch`` with the same
   controller code: drone-seconds per wall second, and the ratio to bare ``Batch.step`` of the
   same model and batch size, both in one call and in calls of ``substeps`` steps (the closed
   loop's own call pattern, so the difference is the controllers' Python).
3. A sweep (``quadmfc.studies.sweep``, the local backend) of ``--sweep-flights`` ``hover`` flights
   of 20 s per controller (payloads and seeds, so every batch is a population), for the five
   built-in controllers: flights per minute, drone-seconds per second, its peak memory, and the
   ratio of the time inside ``Batch.step`` to the sweep's whole time, against a bare ``Batch.step``
   of the same model, batch size and steps measured in the same run.
4. Scaling: closed-loop drone-seconds per second against the batch size (1 to 10000) and the
   number of threads, on 2 s ``hover`` flights.
The bare references start in the air (the hover keyframe); each figure also has a bare
reference that starts as our flights do (``bare from the floor``: the same settle of
``plant.SETTLE_S`` on the floor, rotors off, alike flights settled once and their state copied as
``plant.settle`` does, then a take-off at 1.05x the hover thrust), whose
contacts cost about twice a free step while the vehicle sits, and the hover batch says what
building the loop (that settle included) costs. Then floor contacts switched off in the air
(issue 16's cheap physics option): its saving, and whether the states stay bit for bit.
Both also say how much of the closed loop's own wall time was spent inside ``Batch.step``
(physics of exactly the states flown, take-off contacts included): the rest is quadmfc's
Python.

Issue 16's figures: the first two are flown on three paths (``numba``, the compiled attitude tick,
``numpy``, quadmfc.flight.engine, and ``numba-callback``, the attitude period inside ``mj_step``,
quadmfc.flight.callback; the hover without its pulse on every path, since the callback flies no
prescribed pulse), each against bare MuJoCo in the same rounds, as the median
CPU time of ``--repeat`` interleaved rounds (the machine may be shared: the load average is
printed at the start and the end); the square's time is broken down per stage
(benchmarks/stages.py); the JIT compile's one-off cost is measured in fresh interpreters with an
empty numba cache; the last lines compare each ratio with the issue's target.
"""

import argparse
import contextlib
import copy
import dataclasses
import io
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import stages  # noqa: E402
from mujoco import batch as mjbatch  # noqa: E402

from quadmfc import scenario  # noqa: E402
from quadmfc.flight import sim  # noqa: E402
from quadmfc.flight.engine import CALLBACK, ENGINES  # noqa: E402
from quadmfc.flight.loop import Loop  # noqa: E402
from quadmfc.flight.plant import SETTLE_S, settle  # noqa: E402
from quadmfc.flight.vehicle import G, Vehicle, build_model  # noqa: E402
from scripts import readme  # noqa: E402

NO_DRAG = "aero.rotor_drag=false"
# the paths measured: the two of quadmfc.flight.engine, and the attitude period inside mj_step
PATHS = (*ENGINES, CALLBACK)
TARGETS: list[tuple[str, float, float]] = []  # (what, value, at most; negative: at least)


class Timed:
    """Accumulates the time (``clock``: CPU time of this process, all threads, by default) of
    the calls of ``owner.name`` while installed: ``Timed(mjbatch.Batch, "step")``."""

    def __init__(self, owner, name: str, clock=time.process_time) -> None:
        self.seconds, self._owner, self._name, self._clock = 0.0, owner, name, clock
        self._fn = getattr(owner, name)

    def __enter__(self) -> "Timed":
        fn, timer, clock = self._fn, self, self._clock

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                timer.seconds += clock() - t0

        setattr(self._owner, self._name, timed)
        return self

    def __exit__(self, *exc) -> None:
        setattr(self._owner, self._name, self._fn)


def inside_step(fn) -> tuple[float, float]:
    """(wall time of ``fn``, of which inside Batch.step), one run."""
    with Timed(mjbatch.Batch, "step", time.perf_counter) as timer:
        t0 = time.perf_counter()
        fn()
        return time.perf_counter() - t0, timer.seconds


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def single(quick: bool, repeat: int) -> None:
    s = scenario.load("square", ["duration_s=10"] if quick else [])
    steps = int(round(s.duration_s * s.rates.physics_hz))
    model = build_model(s.rates.sim_dt)
    key = model.key("hover").id

    def bare_python() -> None:
        d = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, d, key)
        for _ in range(steps):
            mujoco.mj_step(model, d)

    def bare_c() -> None:
        d = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, d, key)
        mujoco.mj_step(model, d, nstep=steps)

    def bare_floor() -> None:
        d = mujoco.MjData(model)
        mujoco.mj_resetData(model, d)
        mujoco.mj_step(model, d, nstep=settle_steps(model))
        d.ctrl[:] = TAKE_OFF * hover_thrust(model)
        mujoco.mj_step(model, d, nstep=steps)

    dry = scenario.load("square", [*(["duration_s=10"] if quick else []), NO_DRAG])
    py, c, floor = medians([bare_python, bare_c, bare_floor], repeat)
    print(f"square, iPD, 1 flight, {s.duration_s:g} s = {steps} physics steps, no recording; "
          f"CPU times, medians of {repeat} rounds")
    print(f"  bare mj_step, Python {py * 1e3:8.1f} ms   ({py / steps * 1e6:.2f} us/step)")
    print(f"  bare mj_step, C      {c * 1e3:8.1f} ms   ({c / steps * 1e6:.2f} us/step)")
    print(f"  bare from the floor  {floor * 1e3:8.1f} ms   (C, our start: {SETTLE_S:g} s on the "
          f"floor rotors off, then {TAKE_OFF:g}x the hover thrust; ratio to bare C "
          f"{floor / c:.2f})")
    for engine in PATHS:
        flew = sim.fly(s, "ipd", engine=engine).engine
        assert flew == engine, f"square asked {engine}, flew {flew}"  # no silent fallback
        fly, bare = medians([lambda e=engine: sim.fly(s, "ipd", engine=e), bare_c], repeat)
        no_drag, bare_dry = medians([lambda e=engine: sim.fly(dry, "ipd", engine=e), bare_c],
                                    repeat)
        print(f"  {engine:14s} flight loop  {fly * 1e3:8.1f} ms   {s.duration_s / fly:6.1f}x "
              f"real time (CPU)   ratio to bare C {fly / bare:5.2f}")
        print(f"  {engine:14s} without drag {no_drag * 1e3:8.1f} ms   ratio "
              f"{no_drag / bare_dry:5.2f}   drag costs "
              f"{fly / bare - no_drag / bare_dry:+.2f} x bare")
        TARGETS.append((f"square, iPD, {engine}: flight / bare mj_step", fly / bare, 3.0))
        TARGETS.append((f"square, iPD, {engine}: flight / bare from the floor",
                        fly / bare * c / floor, 3.0))
        if engine != "numpy":
            TARGETS.append((f"square, iPD, {engine}: drag's share of the flight",
                            fly / bare / (no_drag / bare_dry) - 1, 0.05))
    for engine in PATHS:
        runs = [stages.breakdown(s, "ipd", engine) for _ in range(repeat)]
        share = {k: statistics.median(parts[k] / total for total, parts in runs)
                 for k in runs[0][1]}
        print(f"  where a {engine} flight's time goes (wall clock, median shares of {repeat}): "
              + ", ".join(f"{k} {v:.0%}" for k, v in share.items())
              + (" (physics holds the attitude ticks, inside mj_step)" if engine == CALLBACK
                 else ""))
        if engine != "numpy":
            TARGETS.append((f"square, iPD, {engine}: monitor + log copies, share of the flight",
                            share[stages.MONITOR] + share[stages.SENSE], 0.10))


TAKE_OFF = 1.05  # the bare take-off's rotor thrust, times the hover thrust


def hover_thrust(model) -> float:
    """The rotor thrust (N) that holds the bare vehicle's weight."""
    return Vehicle.from_model(model).mass_kg * G / 4.0


def settle_steps(model) -> int:
    """Physics steps of the settle our floor starts make (quadmfc.flight.plant: on the floor,
    rotors off: what a reset MjData is at)."""
    return int(round(SETTLE_S / model.opt.timestep))


def cpu(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def medians(fns, repeat: int) -> list[float]:
    """The median CPU time of each of ``fns`` (this process's, all its threads), run in turn
    ``repeat`` rounds: on a shared machine the others' load then stretches the wall clock but
    hardly what a flight costs, and a load that comes and goes falls on all of them."""
    times = [[] for _ in fns]
    for _ in range(repeat):
        for fn, out in zip(fns, times, strict=True):
            t0 = time.process_time()
            fn()
            out.append(time.process_time() - t0)
    return [statistics.median(t) for t in times]


def compile_cost() -> None:
    """The first flight in a fresh process with an empty numba cache (the compile), with the
    cache filled, and on the numpy path: each a fresh interpreter flying hover 0.1 s."""
    import subprocess
    import tempfile

    code = ("import time; t0 = time.perf_counter(); from quadmfc import scenario; "
            "from quadmfc.flight import sim; sim.fly(scenario.load('square', "
            "['duration_s=0.1']), 'ipd'); print(time.perf_counter() - t0)")
    cache = tempfile.mkdtemp()

    def first(engine: str) -> float:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "QUADMFC_ENGINE": engine}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)
        return float(out.stdout.split()[-1])

    cold, warm, numpy_path = first("numba"), first("numba"), first("numpy")
    print(f"first flight in a fresh process: numba cold cache {cold:.2f} s, cached "
          f"{warm:.2f} s, numpy {numpy_path:.2f} s: the JIT compile costs "
          f"{cold - warm:.2f} s once, loading its cache {warm - numpy_path:+.2f} s a process")
    # its cfunc compiles into the same cache in the first process, then loads from it
    hooked, hooked_warm = first(CALLBACK), first(CALLBACK)
    print(f"  {CALLBACK}: first process {hooked:.2f} s (its callback's compile "
          f"{hooked - warm:+.2f} s once), cached {hooked_warm:.2f} s ({hooked_warm - warm:+.2f} s "
          "over numba's cached start)")


def batch(quick: bool, repeat: int, n: int) -> None:
    # without its pulse at 10 s on every path: the callback flies no prescribed pulse
    s = dataclasses.replace(scenario.load("hover", ["duration_s=2"] if quick else []),
                            disturbance=())
    steps = int(round(s.duration_s * s.rates.physics_hz))
    model = build_model(s.rates.sim_dt)
    threads = os.cpu_count() or 1

    def bare(nstep: int) -> None:
        # in flight from the hover keyframe: no floor contacts, so cheaper physics than the
        # closed loop's take-off, and the ratio errs against quadmfc
        b = mjbatch.Batch(model, n, nthread=threads)
        b.reset(keyframe=model.key("hover").id)
        for _ in range(steps // nstep):
            b.step(nstep=nstep)

    def bare_floor(nstep: int) -> None:
        # like ours: the floor start settled (alike flights once, their state copied, as
        # quadmfc.flight.plant.settle does), then a take-off
        b = mjbatch.Batch(model, n, nthread=threads)
        b.reset()
        settle(b, settle_steps(model))
        b.bind("ctrl")[:] = TAKE_OFF * hover_thrust(model)
        for _ in range(steps // nstep):
            b.step(nstep=nstep)

    dry = dataclasses.replace(scenario.load("hover", [*(["duration_s=2"] if quick else []),
                                                      NO_DRAG]), disturbance=())
    drone_s = n * s.duration_s
    print(f"hover, iPD, {n} flights in one Batch on {threads} threads, {s.duration_s:g} s each;"
          f" CPU times, medians of {repeat} rounds")
    one, sub, floor, floor_sub = medians([lambda: bare(steps), lambda: bare(s.rates.substeps),
                                          lambda: bare_floor(steps),
                                          lambda: bare_floor(s.rates.substeps)], repeat)
    print(f"  bare Batch, 1 call   {one:8.2f} s   {drone_s / one:9.0f} drone-s/s")
    print(f"  bare Batch, {s.rates.substeps} steps/call {sub:6.2f} s   "
          f"{drone_s / sub:9.0f} drone-s/s")
    print(f"  bare from the floor  {floor:8.2f} s   (1 call after the settle of one, our start; "
          f"ratio to bare 1 call {floor / one:.2f})")
    # the numba path steps every attitude tick: no closed loop of it can cost less than this
    print(f"  bare from the floor, {s.rates.substeps} steps/call {floor_sub:5.2f} s   (the numba "
          f"path's calls; ratio to bare 1 call {floor_sub / one:.2f})")
    build = statistics.median(cpu(lambda: Loop(s, "ipd", n=n, nthread=threads))
                              for _ in range(repeat))
    print(f"  building the loop    {build:8.2f} s   (its {SETTLE_S:g} s settle on the floor "
          "included; part of every closed-loop figure below)")
    for engine in PATHS:
        flew = sim.fly(s, "ipd", n=2, engine=engine).engine
        assert flew == engine, f"hover asked {engine}, flew {flew}"
        fly, bare_one = medians([lambda e=engine: sim.fly(s, "ipd", n=n, engine=e),
                                 lambda: bare(steps)], repeat)
        no_drag, bare_dry = medians([lambda e=engine: sim.fly(dry, "ipd", n=n, engine=e),
                                     lambda: bare(steps)], repeat)
        print(f"  {engine:14s} closed loop  {fly:8.2f} s   {drone_s / fly:9.0f} drone-s/s"
              f"   ratio to bare 1 call {fly / bare_one:5.2f}")
        print(f"  {engine:14s} without drag {no_drag:8.2f} s   ratio {no_drag / bare_dry:5.2f}"
              f"   drag costs {fly / bare_one - no_drag / bare_dry:+.2f} x bare")
        TARGETS.append((f"hover x {n}, iPD, {engine}: batch / bare Batch.step",
                        fly / bare_one, 1.15))
        TARGETS.append((f"hover x {n}, iPD, {engine}: batch / bare from the floor",
                        fly / bare_one * one / floor, 1.15))
        if engine != "numpy":
            TARGETS.append((f"hover x {n}, {engine}: drag's share",
                            fly / bare_one / (no_drag / bare_dry) - 1, 0.05))
    total, stepping = inside_step(lambda: sim.fly(s, "ipd", n=n))
    print(f"  of the closed loop's {total:.2f} s, {stepping:.2f} s inside Batch.step:"
          f" loop / stepping = {total / stepping:.2f}")


def contacts(repeat: int, n: int) -> None:
    """Issue 16's cheap physics option: floor contacts off for a flight in the air, far from
    the floor (what ``Plant.air_contacts`` does per flight, through the Batch's per-flight
    ``opt.disableflags``); measured here as its ceiling, every flight in the air from the hover
    keyframe with a model built without contacts, the states compared bit for bit."""
    model = build_model(scenario.load("hover").rates.sim_dt)
    off = copy.deepcopy(model)
    off.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    key, steps, threads = model.key("hover").id, 2000, os.cpu_count() or 1
    states = {}

    def one(m) -> None:
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, key)
        mujoco.mj_step(m, d, nstep=steps)
        states[id(m), 1] = np.concatenate([d.qpos, d.qvel])

    def many(m) -> None:
        b = mjbatch.Batch(m, n, nthread=threads)
        b.reset(keyframe=key)
        b.step(nstep=steps)
        states[id(m), n] = np.concatenate([b.bind("qpos"), b.bind("qvel")], axis=1)

    on1, off1, on_n, off_n = medians([lambda: one(model), lambda: one(off),
                                      lambda: many(model), lambda: many(off)], repeat)
    same = all(np.array_equal(states[id(model), k], states[id(off), k]) for k in (1, n))
    print(f"floor contacts off in the air ({steps} steps from the hover keyframe; states "
          f"{'bit for bit the same' if same else 'DIFFERENT'}): one mj_step "
          f"{on1 / steps * 1e6:.2f} -> {off1 / steps * 1e6:.2f} us/step, a Batch of {n} "
          f"{on_n:.2f} -> {off_n:.2f} s")


def sweep_figures(flights: int) -> None:
    """The sweep's CPU time per batch, split into Batch.step, the rest of the flight loop (the
    Python per tick, building the loop), the metrics, and the rows and writing; against bare
    ``Batch.step`` over the same batches (each chunk's size, threads and persistence as
    quadmfc.flight.plant chooses them) and the same steps in the loop's own call pattern
    (``substeps`` physics steps a call), from the hover keyframe and from the floor as our
    flights start. CPU times, one run: on a shared machine the wall clock of a threaded
    Batch.step mostly measures the others' load."""
    import resource
    import tempfile

    from quadmfc.controllers import COMPARED
    from quadmfc.flight.plant import PERSISTENT_UP_TO, THREADED_FROM, threads_available
    from quadmfc.outputs import metrics
    from quadmfc.resources import scenarios_dir
    from quadmfc.studies import sweep

    text = (scenarios_dir() / "hover.toml").read_text()
    seeds = 10
    d = sweep.Definition(
        scenario="hover", scenario_text=text, sets=("noise.velocity_std_mps=0.01",),
        controllers=COMPARED, seeds=seeds,
        axes=(sweep.parse_grid(f"payload.mass_kg=0:0.2:{max(1, flights // seeds)}"),))
    out = Path(tempfile.mkdtemp()) / "bench.parquet"
    all_chunks = sweep.plan_chunks(d, sweep.DEFAULT_MEMORY_BYTES)
    lock = sweep.prepare(d, out, all_chunks)
    n = sum(len(c.flights) for c in all_chunks)
    s = scenario.load("hover")
    print(f"sweep of hover, {n} flights of {s.duration_s:g} s ({len(COMPARED)} controllers, "
          f"batches of up to {max(len(c.flights) for c in all_chunks)}, {len(all_chunks)} "
          "batches); CPU times (this process's, all threads), one run")
    total = stepping = 0.0
    for c in all_chunks:
        with (Timed(mjbatch.Batch, "step") as step, Timed(sim, "fly_flights") as flying,
              Timed(metrics, "compute") as metric):
            spent = cpu(lambda c=c: sweep.run_local(d, out, all_chunks, [c], None))
        total, stepping = total + spent, stepping + step.seconds
        print(f"  {c.controller:6s} {len(c.flights):5d} flights {spent:7.2f} s: Batch.step "
              f"{step.seconds:6.2f}, the flight loop's Python {flying.seconds - step.seconds:5.2f}"
              f", metrics {metric.seconds:5.2f}, rows and writing "
              f"{spent - flying.seconds - metric.seconds:5.2f}")
    sweep.finish(d, out, all_chunks)
    lock.release()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    steps = int(round(s.duration_s * s.rates.physics_hz))
    model = build_model(s.rates.sim_dt)

    def bare(size: int, floor: bool) -> None:
        threads = 1 if size < THREADED_FROM else min(size, threads_available())
        b = mjbatch.Batch(model, size, nthread=threads, persistent=size <= PERSISTENT_UP_TO)
        if floor:  # as our flights start: settled on the floor (alike flights once), take-off
            b.reset()
            settle(b, settle_steps(model))
            b.bind("ctrl")[:] = TAKE_OFF * hover_thrust(model)
        else:
            b.reset(keyframe=model.key("hover").id)
        for _ in range(steps // s.rates.substeps):
            b.step(nstep=s.rates.substeps)

    sizes = [len(c.flights) for c in all_chunks]
    bare_cpu = {floor: sum(cpu(lambda k=k, f=floor: bare(k, f)) for k in sizes)
                for floor in (False, True)}
    print(f"  sweep                {total:8.1f} s   {n / total * 60:9.0f} flights/min"
          f"   {n * s.duration_s / total:6.0f} drone-s/s   peak RSS {rss:.2f} GB")
    for floor, what in ((False, "from hover"), (True, "from the floor, our start")):
        print(f"  bare Batch.step      {bare_cpu[floor]:8.1f} s   (the same batches and steps, "
              f"{s.rates.substeps} steps/call, {what})   throughput ratio "
              f"{bare_cpu[floor] / total:5.2f}")
    TARGETS.append(("sweep: throughput / bare Batch.step's (at least)",
                    bare_cpu[False] / total, -0.9))
    TARGETS.append(("sweep: throughput / bare from the floor's (at least)",
                    bare_cpu[True] / total, -0.9))
    print(f"  of the sweep's {total:.1f} s, {stepping:.1f} s inside Batch.step: "
          f"physics / sweep = {stepping / total:.2f}; without any Python the ratio would be "
          f"{bare_cpu[True] / stepping:.2f} (bare from the floor / our Batch.step)")


def scaling() -> None:
    s = scenario.load("hover", ["duration_s=2"])
    print("scaling, hover 2 s, iPD: drone-seconds per second (closed loop)")
    print("  flights   " + "   ".join(f"{t} thread{'s' if t > 1 else ' '}"
                                      for t in (1, os.cpu_count() or 1)))
    for n in (1, 10, 100, 1000, 10000):
        cells = []
        for threads in (1, os.cpu_count() or 1):
            t = best(lambda n=n, threads=threads: sim.fly(s, "ipd", n=n, nthread=threads), 1)
            cells.append(f"{n * s.duration_s / t:9.0f}")
        print(f"  {n:7d}  " + "  ".join(cells))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="shorter flights")
    p.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    p.add_argument("--flights", type=int, default=1000, help="batch size")
    p.add_argument("--sweep-flights", type=int, default=None,
                   help="flights per controller in the sweep figure (0: none; default 10000, "
                        "100 with --quick)")
    p.add_argument("--scaling", action="store_true", help="the batch-size scaling table")
    p.add_argument("--docs", action="store_true", help="write the figures into docs/speed.md")
    p.add_argument("--no-compile", action="store_true",
                   help="skip the JIT compile cost (three fresh interpreters)")
    a = p.parse_args()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        print(f"quadmfc benchmark, mujoco {mujoco.__version__}, {os.cpu_count()} CPUs, load "
              "average " + " ".join(f"{x:.1f}" for x in os.getloadavg()) + " at the start")
        if not a.no_compile:
            compile_cost()
        single(a.quick, a.repeat)
        batch(a.quick, a.repeat if a.quick else 1, a.flights)
        contacts(a.repeat, a.flights)
        flights = a.sweep_flights if a.sweep_flights is not None else (
            100 if a.quick else 10000)
        if flights:
            sweep_figures(flights)
        if a.scaling:
            scaling()
        print("targets (issue 16), each a ratio in this run; load average " + " ".join(
            f"{x:.1f}" for x in os.getloadavg()) + " at the end")
        for what, value, limit in TARGETS:
            ok = value >= -limit if limit < 0 else value <= limit
            print(f"  {what:62s} {value:6.2f}  {'at least' if limit < 0 else 'at most'} "
                  f"{abs(limit):g}: {'met' if ok else 'NOT met'}")
    print(out.getvalue(), end="")
    if a.docs:
        command = " ".join(["python benchmarks/speed.py", *sys.argv[1:]])
        readme.replace("speed", f"```\n$ {command}\n" + out.getvalue() + "```",
                       readme.README.parent / "docs" / "speed.md")


if __name__ == "__main__":
    main()
