"""The force model and sensor effect contract (quadmfc.testing.check_force_model,
check_sensor_effect) over every built-in, with params that make each one act, and against
kinds that break it, each breach found."""

import re
import textwrap

import pytest

from quadmfc.testing import check_force_model, check_sensor_effect
from quadmfc.world import forces, sensors

FORCE_PARAMS = {
    "drag": {"steady_mps": [2.0, -1.0, 0.0], "turbulence": {"sigma_mps": [0.5, 0.5, 0.2]},
             "gust": [{"start_s": 0.05, "duration_s": 0.1, "peak_mps": [1.0, 0.0, 0.0]}],
             "body_drag_linear_nspm": 0.1},
    "wind_force": {"mean_n": 0.5, "gust_n": 1.0, "gust_start_s": 0.0513,
                   "gust_duration_s": 0.0507},
    "pulse": {"start_s": 0.0501, "duration_s": 0.0333, "force_n": [1.0, -2.0, 0.5]},
}
EFFECT_PARAMS = {
    "position_channels": {"position": {"std_m": 0.01, "delay_s": 0.02, "dropout_prob": 0.3},
                          "velocity": {"random_walk_mps_per_sqrt_s": 0.1},
                          "accelerometer": {"bias_mps2": [0.1, 0.0, -0.1]}},
    "attitude_channels": {"attitude": {"std_rad": 0.01, "delay_s": 0.004},
                          "rates": {"dropout_prob": 0.2, "std_radps": 0.01}},
}


def test_every_builtin_is_checked():
    assert set(FORCE_PARAMS) == set(forces.BUILTIN)
    assert set(EFFECT_PARAMS) == set(sensors.BUILTIN)


@pytest.mark.parametrize("kind", sorted(FORCE_PARAMS))
def test_builtin_force_models_keep_the_contract(kind):
    check_force_model(kind, FORCE_PARAMS[kind])


@pytest.mark.parametrize("kind", sorted(EFFECT_PARAMS))
def test_builtin_sensor_effects_keep_the_contract(kind):
    check_sensor_effect(kind, EFFECT_PARAMS[kind])


HEAD = """
from dataclasses import dataclass, replace
import numpy as np
from quadmfc.flight.signals import Signal
from quadmfc.schema import param
from quadmfc.world.forces import Wrench


@dataclass(frozen=True)
class P:
    gain: float = param(1.0, "a gain")
"""

BROKEN_FORCES = {
    # a product over the batch: each row depends on the others
    "coupled": ("Coupled", """
class Coupled:
    Params, SIGNALS = P, ()
    def __init__(self, params, setup): self.n = setup.n
    def update(self, t, plant):
        return Wrench(np.tile(plant.qvel[:, 0:3].mean(axis=0), (self.n, 1)))
"""),
    "writes": ("Writes", """
class Writes:
    Params, SIGNALS = P, ()
    def __init__(self, params, setup): pass
    def update(self, t, plant):
        plant.qvel[:, 0] = 0.0
        return None
"""),
    "nan": ("Nan", """
class Nan:
    Params, SIGNALS = P, ()
    def __init__(self, params, setup): self.n = setup.n
    def update(self, t, plant):
        return Wrench(np.full((self.n, 3), np.nan))
"""),
    "shape": ("Shape", """
class Shape:
    Params = P
    SIGNALS = (Signal("push", "N", "its push", ("x", "y", "z")),)
    def __init__(self, params, setup): self.n = setup.n
    def update(self, t, plant): return None
    def sample(self, t): return {"push": np.zeros(3)}
"""),
}
WORDS = {"coupled": "batch: wrench of flight 0 differs", "writes": "read-only",
         "nan": "non-finite wrench", "shape": "expected float (3, 3)"}


@pytest.mark.parametrize("name", sorted(BROKEN_FORCES))
def test_a_broken_force_model_is_caught(tmp_path, name):
    cls, body = BROKEN_FORCES[name]
    path = tmp_path / f"{name}.py"
    path.write_text(textwrap.dedent(HEAD + body))
    with pytest.raises(AssertionError, match=re.escape(WORDS[name])):
        check_force_model(f"{path}:{cls}")


EFFECT = HEAD + """
class Writes:
    RATE, Params, SIGNALS = "position", P, ()
    def __init__(self, params, setup): pass
    def apply(self, k, meas):
        meas.pos[:, 0] += 1.0
        return meas


class Coupled:
    RATE, Params, SIGNALS = "position", P, ()
    def __init__(self, params, setup): pass
    def apply(self, k, meas):
        return replace(meas, pos=meas.pos + meas.pos.sum(axis=0))
"""


@pytest.mark.parametrize("cls, words", [("Writes", "read-only"),
                                        ("Coupled", "measured of flight 0 differs")])
def test_a_broken_sensor_effect_is_caught(tmp_path, cls, words):
    path = tmp_path / "effects.py"
    path.write_text(textwrap.dedent(EFFECT))
    with pytest.raises(AssertionError, match=words):
        check_sensor_effect(f"{path}:{cls}")
