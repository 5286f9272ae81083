"""tune's search and cost: weights, per-scenario costs, the flag penalty, ties, bounds, seeds."""

import dataclasses

import numpy as np
import pytest

from quadmfc import scenario
from quadmfc.flight.flightlog import OSCILLATING, Status
from quadmfc.schema import ConfigError
from quadmfc.studies import tune

HOVER = ["start.on_floor=false", "start.position_m=[0, 0, 1]", "disturbance=[]",
         "duration_s=2"]
COST = tune.Cost(effort_weight=0.1)


def step(height_m: float) -> scenario.Scenario:
    return scenario.load("hover", [*HOVER, f"reference.target_m=[0, 0, {1 + height_m}]",
                                   f"name=step{height_m}"])


@pytest.fixture(scope="module")
def two():
    return [step(0.2), step(0.4)]


def test_the_cost_is_the_stated_weighted_mean_of_the_per_scenario_costs(two):
    r = tune.tune(two, "pd", 4, ["kp.z", "kd.z"], COST, popsize=4, weights=[1.0, 3.0])
    assert r.weights == (1.0, 3.0) and r.scenarios == ("step0.2", "step0.4")
    assert r.cost == pytest.approx((r.costs[0] + 3 * r.costs[1]) / 4, rel=1e-12)
    assert r.start_cost == pytest.approx((r.start_costs[0] + 3 * r.start_costs[1]) / 4,
                                         rel=1e-12)
    # the best seed's parameters, flown again alone, cost what the tuning says
    again = tune.fly(two, "pd", [r.params], COST).cost[0]
    assert tuple(again) == r.costs
    assert len(r.seeds) == tune.MIN_SEEDS and r.cost == min(s.cost for s in r.seeds)
    lo, med, hi = r.spread
    assert lo == r.cost <= med <= hi and med == sorted(s.cost for s in r.seeds)[1]
    assert r.cost <= r.start_cost  # each seed starts from the start's cost


def test_a_flagged_flight_costs_its_cost_plus_the_flag_penalty(monkeypatch, two):
    p = two[0].controller["pd"].params
    plain = tune.fly(two, "pd", [p], COST).cost
    real = tune.sim.fly_flights

    def oscillating(flights, controller):
        log = real(flights, controller)
        return dataclasses.replace(log, status=tuple(
            Status(OSCILLATING, s.t_s, "oscillating") for s in log.status))

    monkeypatch.setattr(tune.sim, "fly_flights", oscillating)
    flagged = tune.fly(two, "pd", [p], tune.Cost(0.1, flag_penalty=0.25))
    np.testing.assert_allclose(flagged.cost, plain + 0.25, rtol=0, atol=1e-12)
    assert flagged.flagged.tolist() == [[1, 1]] and flagged.failed.tolist() == [[0, 0]]


def test_tied_axes_are_one_value(two):
    start = two[0].controller["pd"].params
    space = tune._space(start, (), "xy")
    assert [d.name for d in space] == ["kp.xy", "kp.z", "kd.xy", "kd.z"]
    x = np.array([0.5, 0.0, -0.25, 0.0])
    p = tune._with(start, space, x)
    assert p.kp[0] == p.kp[1] == pytest.approx(start.kp[0] * np.exp(0.5))
    assert p.kd[0] == p.kd[1] == pytest.approx(start.kd[0] * np.exp(-0.25))
    assert p.kp[2] == start.kp[2]


def test_a_result_on_the_bound_is_flagged(two):
    """kp.z = 3 with a span of 1.2: the z step wants a much stiffer loop (the grid in
    test_tune finds kp.z near 10), so the 1-D refine ends at start * 1.2."""
    r = tune.tune(two[:1], "pd", 8, ["kp.z"], COST, span=1.2)
    assert r.method == "grid-refine"
    assert r.on_bound == ("kp.z at start*1.2",)
    assert r.params.kp[2] >= 3.0 * 1.2 / tune.BOUND_MARGIN
    assert "on a bound of the search: kp.z at start*1.2" in r.fragment()


@pytest.mark.parametrize("kwargs, option", [
    ({"cma_seeds": 1}, "--cma-seeds"), ({"seed": -1}, "--rng-seed"),
    ({"seed": 2**32 - 2}, "--rng-seed"), ({"seeds": 0}, "--seeds"), ({"popsize": 2}, "--popsize"),
    ({"span": float("inf")}, "--span"), ({"weights": [1.0]}, "--weight"),
    ({"weights": [1.0, float("nan")]}, "--weight step0.4"), ({"tie": "xx"}, "--tie"),
])
def test_bad_api_input_is_a_config_error_naming_it(two, kwargs, option):
    with pytest.raises(ConfigError) as err:
        tune.tune(two, "pd", 100, **kwargs)
    assert str(err.value).startswith(option)


def test_tune_from_python_validates_a_user_kinds_table_first(tmp_path, monkeypatch):
    """A file kind's table is kept as written until it flies; tune() validates it first, so
    that its start point is the kind's Params, not the raw keys."""
    from quadmfc import scenario as scenario_mod
    from quadmfc.studies import tune as tune_mod

    (tmp_path / "mine.py").write_text(
        "from quadmfc.controllers.pd import PD\n\nclass Mine(PD):\n    pass\n")
    monkeypatch.chdir(tmp_path)
    s = scenario_mod.load("hover", ["controller.mine.kind='./mine.py:Mine'",
                                    "controller.mine.kp=[1.5, 1.5, 2.0]"])
    assert not scenario_mod.is_validated(s.controller["mine"])
    start, space = tune_mod.check(
        [scenario_mod.flown(s, "mine")], "mine", ["kp.z", "kd.z"])
    assert start.kp == (1.5, 1.5, 2.0) and [d.name for d in space] == ["kp.z", "kd.z"]
    with pytest.raises(ConfigError, match="controller.mine.kp"):
        tune_mod.tune([scenario_mod.load("hover", ["controller.mine.kind='./mine.py:Mine'",
                                                   "controller.mine.kp=-1"])], "mine", 1)
