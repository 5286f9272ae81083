"""Where one flight's time goes, stage by stage: the loop's methods timed in place.

Each stage's methods are patched with a wall-clock accumulator while :class:`Stages` is installed
(a fraction of a microsecond a call, charged to the stage). Nested stages are made exclusive: the
plant's step without the physics and the force models inside it, the position tick
(``Loop._command``) without the controller and the monitor; "glue" is the flight less every stage.
"""

import time

from mujoco import batch as mjbatch

from quadmfc import controllers
from quadmfc.flight import callback, monitor, plant, sim
from quadmfc.flight import loop as loop_mod
from quadmfc.flight.attitude import AttitudeController, CompiledAttitudeController
from quadmfc.flight.mixer import CompiledMixer, Mixer
from quadmfc.world.forces import aero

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
            self._patches.append((twin(), "update", CONTROLLER))
        self._patches += [(c, "update", ATTITUDE)
                          for c in (AttitudeController, CompiledAttitudeController)]
        self._patches += [(c, "mix", ATTITUDE) for c in (Mixer, CompiledMixer)]
        # the callback path's one Batch.step a position period is called from here instead
        self._patches.append((callback.Period, "fly", PLANT))
        self._saved: list = []

    def _timed(self, label, fn):
        seconds = self.seconds

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                seconds[label] += time.perf_counter() - t0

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
        for outer, inner in INSIDE.items():
            out[outer] -= sum(self.seconds[i] for i in inner)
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
