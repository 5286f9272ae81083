"""Shared helpers: scenarios built from the bundled ones with overrides, as a user would; the
hypothesis profiles (``HYPOTHESIS_PROFILE=slow pytest`` fuzzes twenty times longer)."""

import os

import pytest
from hypothesis import settings

from quadmfc import scenario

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


@pytest.fixture
def hover_scenario():
    return scenario.load("hover", [*HOVER_START, "reference.target_m=[0, 0, 1]", "duration_s=2"])
