"""Shared helpers: scenarios built from the bundled ones with overrides, as a user would; the
hypothesis profiles (``HYPOTHESIS_PROFILE=slow pytest`` fuzzes twenty times longer)."""

import os

import pytest
from hypothesis import settings

from quadmfc import scenario

# Paper Table I, completed from RotorS's hummingbird (notes): what the model must hold. The
# package reads every constant from the model; the tests hold the paper's numbers.
MASS_KG = 0.716
INERTIA_KGM2 = (0.007, 0.007, 0.012)
ARM_M = 0.17
K_F = 8.54858e-6  # N s^2
K_M = 0.016  # m
W_MAX = 838.0  # rad/s
TAU_UP_S, TAU_DOWN_S = 0.0125, 0.025
SPIN = (-1, 1, -1, 1)  # RotorS direction: -1 cw, +1 ccw
G = 9.81

settings.register_profile("quadmfc", max_examples=1000, deadline=None)
settings.register_profile("slow", max_examples=20000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "quadmfc"))

HOVER_START = ["start.on_floor=false", "start.position_m=[0, 0, 1]", "disturbance=[]"]


def z_step(height_m: float = 0.2, duration_s: float = 15.0, extra=()) -> scenario.Scenario:
    """From hover at 1 m, a small step up in z (no saturation)."""
    return scenario.load(
        "hover",
        [*HOVER_START, f"reference.target_m=[0, 0, {1 + height_m}]", f"duration_s={duration_s}",
         *extra],
    )


@pytest.fixture(autouse=True)
def _contract_cache(tmp_path_factory, monkeypatch):
    """The quick contract's cache in a tmp folder, never the user's (subprocesses inherit it)."""
    monkeypatch.setenv("QUADMFC_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.fixture
def hover_scenario():
    return scenario.load("hover", [*HOVER_START, "reference.target_m=[0, 0, 1]", "duration_s=2"])
