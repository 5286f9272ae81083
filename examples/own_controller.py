"""Write your own position controller and fly it against the paper's iPD on the square.

    python examples/own_controller.py

The controller is a plain class following the protocol of ``quadmfc.controllers``: a ``Params``
dataclass, ``reset`` and ``update``; arrays have a leading batch dimension n, world ENU, SI.
"""

from dataclasses import dataclass

import numpy as np

import quadmfc
from quadmfc.controllers import common
from quadmfc.schema import Vec3, param


@dataclass(frozen=True)
class FeedforwardPDParams:
    kp: Vec3 = param((2.0, 2.0, 4.0), "proportional gains x, y, z, 1/s^2")
    kd: Vec3 = param((3.0, 3.0, 3.0), "derivative gains x, y, z, 1/s")


class FeedforwardPD:
    """A PD with the reference's acceleration fed forward."""

    Params = FeedforwardPDParams

    def __init__(self, params, setup):
        self.kp, self.kd, self.setup = np.array(params.kp), np.array(params.kd), setup

    def reset(self, pos, vel, thrust):
        pass

    def update(self, meas, ref):
        e, e_dot = common.errors(meas, ref)
        u = ref.acc - self.kp * e - self.kd * e_dot  # m/s^2, world
        roll, pitch, u_xy = common.tilt_from_acceleration(u[:, :2], meas.euler[:, 2],
                                                          self.setup.tilt_max_rad)
        tilt = common.tilt_factor(meas)
        thrust = common.thrust_for(u[:, 2], tilt, self.setup)
        return common.command(thrust, roll, pitch, ref.yaw, u_xy, tilt, self.setup)


if __name__ == "__main__":
    s = quadmfc.load("square", ["duration_s=12"])
    s = quadmfc.with_controller(s, "ffpd", kind=f"{__file__}:FeedforwardPD")
    for name in ("ipd", "ffpd"):
        log = quadmfc.fly(s, name)
        print(f"{name:5s} {log.status[0].code:4s} RMSE "
              f"{quadmfc.evaluate(log)['rmse']['3d']:.4f} m")
