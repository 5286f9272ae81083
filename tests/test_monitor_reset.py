"""A flight MuJoCo reset for an unusable state never reads as one that flew: the plant reports
bad positions and velocities as well as accelerations, and a start beyond the divergence
distance is refused before flying."""

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.flight import plant as plant_mod
from quadmfc.schema import ConfigError

HOVERING = ["start.on_floor=false", "start.position_m=[0, 0, 1]", "disturbance=[]"]


@pytest.mark.parametrize("field, index", [("qpos", 0), ("qvel", 0)])
def test_a_huge_position_or_velocity_is_a_bad_state_of_that_flight_only(field, index):
    s = scenario.load("hover", HOVERING)
    p = plant_mod.Plant(s, np.zeros(2), False, 1)
    assert not p.bad_state().any()
    getattr(p, field)[1, index] = 1e200  # MuJoCo resets flight 1 and counts the warning
    p.step(0.0, np.full((2, 4), 1.8), None)
    assert p.bad_state().tolist() == [False, True]


def test_a_start_beyond_the_divergence_distance_is_refused():
    with pytest.raises(ConfigError, match="limits.max_distance_m = 100"):
        scenario.load("hover", [*HOVERING[:1], "start.position_m=[1e200, 0, 1]"])
