"""Write your own force model and sensor effect, and fly them from a scenario file.

    python examples/world_plugins.py

``side_force.toml`` (beside this file) names them by file, relative to itself:

    [[forces]]
    kind = "./world_plugins.py:SideForce"
    force_n = [0.0, 0.3, 0.0]

    [[sensors.effects]]
    kind = "./world_plugins.py:DriftingBias"
    rate_mps = [0.01, 0.0, 0.0]

Both follow the protocols of ``quadmfc.world.forces`` and ``quadmfc.world.sensors``: a
``Params`` dataclass, ``SIGNALS`` (what they log), ``__init__(params, setup)``, and
``update(t, plant)`` or (``RATE = "position"``) ``apply(k, meas)``. Arrays have a leading batch
dimension n; world ENU, SI units. ``quadmfc.testing.check_force_model`` and
``check_sensor_effect`` check them against the contract.
"""

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from quadmfc.flight.signals import XYZ, Signal
from quadmfc.schema import Vec3, non_negative, param
from quadmfc.world.forces import Wrench


@dataclass(frozen=True)
class SideForceParams:
    force_n: Vec3 = param((0.0, 0.3, 0.0), "the constant force, N, world ENU")
    start_s: float = param(0.0, "when it starts, s", non_negative, "a time >= 0")


class SideForce:
    """A constant force on the centre of mass, world frame, from ``start_s`` on."""

    Params = SideForceParams
    SIGNALS = ()

    def __init__(self, params, setup):
        self._start = params.start_s
        self._wrench = Wrench(np.tile(np.asarray(params.force_n, dtype=float), (setup.n, 1)))

    def update(self, t, plant):
        # held for the attitude tick that starts at t (s)
        return self._wrench if t >= self._start else None


@dataclass(frozen=True)
class DriftingBiasParams:
    rate_mps: Vec3 = param((0.01, 0.0, 0.0), "how fast the position bias grows, m/s, world")


class DriftingBias:
    """A position bias that grows linearly: b(t) = rate t, added to the measured position;
    logged as ``drift_bias`` (m, world)."""

    RATE = "position"
    Params = DriftingBiasParams
    SIGNALS = (Signal("drift_bias", "m", "the position bias the drifting sensor adds, world",
                      XYZ),)

    def __init__(self, params, setup):
        self._rate = np.tile(np.asarray(params.rate_mps, dtype=float), (setup.n, 1))
        self._bias = np.zeros_like(self._rate)

    def apply(self, k, meas):
        self._bias = self._rate * meas.t
        return replace(meas, pos=meas.pos + self._bias)  # a new array: never write meas's

    def sample(self, t):
        return {"drift_bias": self._bias}


if __name__ == "__main__":
    import quadmfc
    from quadmfc.testing import check_force_model, check_sensor_effect

    here = Path(__file__).resolve().parent
    check_force_model(f"{here / 'world_plugins.py'}:SideForce")
    check_sensor_effect(f"{here / 'world_plugins.py'}:DriftingBias")
    s = quadmfc.load(str(here / "side_force.toml"))
    log = quadmfc.fly(s, "pid")
    print(f"pid {log.status[0].code}: mean external force over the last second "
          f"{np.round(log.ext_force[0, -100:].mean(axis=0), 3)} N, measured - true position at "
          f"the end {np.round(log.meas_pos[0, -1] - log.pos[0, -1], 4)} m, logged drift_bias "
          f"{np.round(log.drift_bias[0, -1], 4)} m")
