"""The controller contract (quadmfc.testing) over every controller quadmfc knows by name, plus
the persistent-batch equivalence of the loop itself."""

import numpy as np
import pytest

from quadmfc import controllers, scenario
from quadmfc.flight import plant, sim
from quadmfc.testing import CHECKS

KINDS = sorted(controllers.available())


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("check", sorted(CHECKS))
def test_contract(kind, check):
    CHECKS[check](kind)


def test_persistent_and_plain_batches_fly_the_same_bits(monkeypatch):
    s = scenario.load("hover", ["duration_s=11"])
    persistent = sim.fly(s, "ipd", n=2, seeds=[1, 2])
    monkeypatch.setattr(plant, "PERSISTENT_UP_TO", 0)
    plain = sim.fly(s, "ipd", n=2, seeds=[1, 2])
    for field in ("pos", "quat", "rotor_thrust", "acc", "e_est"):
        np.testing.assert_array_equal(getattr(persistent, field), getattr(plain, field))
