"""Ground effect (``[ground_effect]``, off by default): Cheeseman and Bennett's image-rotor
model of a rotor near the floor, for take-off and landing.

A rotor of radius R whose disc is z above the floor gives, at the same power, the thrust

    T_IGE / T_OGE = 1 / (1 - (R / (4 z))^2)

(Cheeseman & Bennett 1955, "The effect of the ground on a helicopter rotor in forward
flight", ARC R&M 3021, hovering form). It grows without bound as z falls to R / 4, where the
potential-flow image model no longer holds, so below ``min_height_ratio`` R the gain is held at
its value there (1.333 at the default z = R / 2). Per rotor i, at its hub (the model's rotor
site, body frame r_i) at height z_i = (p + R_wb r_i)_z above the floor (z = 0), the extra
thrust (k(z_i) - 1) T_i along the body z axis, with T_i the rotor's lagged thrust
(``plant.act``); the model returns their sum at the centre of mass, world frame, with its
moment sum (R_wb r_i) x F_i (a tilted vehicle's low side lifts more). R is the model's rotor
radius (its ``prop0`` disc). The yaw reaction torques are left as they are.

Evaluated once per attitude tick, like the drag.
"""

from dataclasses import dataclass

import numpy as np

from quadmfc.schema import param
from quadmfc.world.forces import Wrench


@dataclass(frozen=True)
class GroundEffect:
    enabled: bool = param(False, "Cheeseman-Bennett ground effect on each rotor's thrust")
    min_height_ratio: float = param(
        0.5, "z / R below which the gain is held (the closed form diverges at z = R / 4)",
        lambda v: 0.25 < v <= 10.0, "a ratio in (0.25, 10]")


def gain(height_m: np.ndarray, radius_m: float, min_height_ratio: float = 0.5) -> np.ndarray:
    """T_IGE / T_OGE = 1 / (1 - (R / 4z)^2), z held at ``min_height_ratio`` R or above."""
    z = np.maximum(np.asarray(height_m, dtype=float), min_height_ratio * radius_m)
    return 1.0 / (1.0 - (radius_m / (4.0 * z)) ** 2)


class GroundLift:
    """The ground effect of n flights' rotors at ``positions_m`` (4, 3) body frame, radius
    ``radius_m``."""

    kind = "ground_effect"  # a given model of this kind replaces it (forces.combined)
    SIGNALS = ()

    def __init__(self, positions_m: np.ndarray, radius_m: float, min_height_ratio: float):
        self._r = np.asarray(positions_m, dtype=float)
        self._radius, self._ratio = radius_m, min_height_ratio

    def update(self, t: float, plant) -> Wrench:
        from quadmfc.flight.attitude import rotate

        qpos = plant.qpos
        quat, n = qpos[:, 3:7], len(qpos)
        # each hub from the centre, world (n, 4, 3); elementwise: a flight's numbers do not
        # depend on its batch
        hubs = np.stack([rotate(quat, np.tile(r, (n, 1))) for r in self._r], axis=1)
        heights = qpos[:, None, 2] + hubs[:, :, 2]
        extra = (gain(heights, self._radius, self._ratio) - 1.0) * plant.act  # (n, 4) N
        axis = rotate(quat, np.tile([0.0, 0.0, 1.0], (n, 1)))  # body z in the world
        forces = extra[:, :, None] * axis[:, None, :]
        return Wrench(forces.sum(axis=1), np.cross(hubs, forces).sum(axis=1))


def from_scenario(flights) -> GroundLift | None:
    """The ground effect of ``flights`` (one scenario each; ``[ground_effect]`` is shared by a
    batch: the first's), or None when it is off."""
    g = flights[0].ground_effect
    if not g.enabled:
        return None
    from quadmfc.flight.vehicle import default

    v = default(flights[0].vehicle)
    return GroundLift(v.geometry.positions_m, v.visual.rotor_radius_m, g.min_height_ratio)
