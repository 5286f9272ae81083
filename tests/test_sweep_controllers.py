"""A sweep from Python naming a controller its scenario has no table for is one ConfigError
naming it, before anything flies (it was a KeyError deep in the memory figures; the CLI
checks the names itself)."""

import pytest

from quadmfc import scenario
from quadmfc.schema import ConfigError
from quadmfc.studies import sweep


@pytest.mark.parametrize("names", [("policy",), ("pd", "nope")])
def test_a_controller_the_scenario_lacks_is_one_error_naming_it(tmp_path, names):
    d = sweep.Definition("hover", scenario.resolve_path("hover").read_text(), (), names, ())
    bad = next(n for n in names if n not in scenario.load("hover").controller)
    with pytest.raises(ConfigError, match=f"controllers: got '{bad}', expected a "
                                          r"\[controller.NAME\] of scenario 'hover': pd, ipd"):
        sweep.run(d, tmp_path / "s.parquet")
    assert not list(tmp_path.iterdir())  # nothing flown, nothing written


def test_the_plan_of_known_controllers_is_unchanged():
    d = sweep.Definition("hover", "", (), ("pd", "ipd"), (), seeds=2)
    flights = sweep.plan(d, scenario.load("hover"))
    assert [(f.controller, f.seed) for f in flights] == [("pd", 0), ("pd", 1), ("ipd", 0),
                                                          ("ipd", 1)]
