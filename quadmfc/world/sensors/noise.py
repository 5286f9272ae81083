"""White Gaussian noise on the measured position (m), velocity (m/s) and accelerometer reading
(m/s^2), the scenario's ``[noise]``. Each flight draws its own from its seed, all ticks at once,
so its noise does not depend on its batch."""

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from quadmfc.contracts import Measurement


class WhiteNoise:
    """Pre-drawn noise, (n, K, 3) for each of position, velocity and specific force."""

    def __init__(self, stds: tuple[float, float, float], seeds: Sequence[int], n_ticks: int):
        out: tuple[list, list, list] = ([], [], [])
        for seed in seeds:
            rng = np.random.default_rng(seed)
            for arr, std in zip(out, stds, strict=True):
                arr.append(rng.normal(0.0, std, (n_ticks, 3)))
        self.pos, self.vel, self.force = (np.stack(a) for a in out)

    def apply(self, k: int, meas: Measurement) -> Measurement:
        return replace(meas, pos=meas.pos + self.pos[:, k], vel=meas.vel + self.vel[:, k],
                       specific_force=meas.specific_force + self.force[:, k])


def from_scenario(s, seeds: Sequence[int], n_ticks: int) -> WhiteNoise | None:
    n = s.noise
    stds = (n.position_std_m, n.velocity_std_mps, n.accel_std_mps2)
    return WhiteNoise(stds, seeds, n_ticks) if any(stds) else None
