"""White Gaussian noise on the measured position (m), velocity (m/s) and accelerometer reading
(m/s^2), the scenario's ``[noise]``. Each flight draws its own from its seed, all ticks at once,
so its noise does not depend on its batch."""

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from quadmfc.contracts import Measurement


class WhiteNoise:
    """Pre-drawn noise, (n, K, 3) for each of position, velocity and specific force; ``stds``
    one (position, velocity, accelerometer) triple per flight."""

    def __init__(self, stds: Sequence[tuple[float, float, float]], seeds: Sequence[int],
                 n_ticks: int):
        out: tuple[list, list, list] = ([], [], [])
        for seed, triple in zip(seeds, stds, strict=True):
            rng = np.random.default_rng(seed)
            for arr, std in zip(out, triple, strict=True):
                arr.append(rng.normal(0.0, std, (n_ticks, 3)))
        self.pos, self.vel, self.force = (np.stack(a) for a in out)

    def apply(self, k: int, meas: Measurement) -> Measurement:
        return replace(meas, pos=meas.pos + self.pos[:, k], vel=meas.vel + self.vel[:, k],
                       specific_force=meas.specific_force + self.force[:, k])


def from_scenario(flights: Sequence, n_ticks: int) -> WhiteNoise | None:
    """The ``[noise]`` of ``flights`` (one scenario each), or None if none has any."""
    stds = [(f.noise.position_std_m, f.noise.velocity_std_mps, f.noise.accel_std_mps2)
            for f in flights]
    if not any(any(triple) for triple in stds):
        return None
    return WhiteNoise(stds, [f.seed for f in flights], n_ticks)
