"""The controller contract, as checks anyone can run on their own controller.

    from quadmfc.testing import check_contract
    check_contract("./my_ctrl.py:MyController")      # raises AssertionError on a breach

Each check is also a function of its own (:data:`CHECKS`); quadmfc's own tests run them over
every controller it knows (``tests/test_controller_contract.py``). What they ask, for a
controller with its default parameters:

- ``hover``: at rest on the reference with the hover thrust applied, it asks the hover thrust
  (m g to 1e-9) and zero tilt, with commands and diagnostics of the declared shapes, for a batch
  of 1 and of 5;
- ``limits``: on huge errors the desired tilt stays within the tilt limit and the thrust within
  [0, thrust_max];
- ``direction``: a reference ahead in +x, +y, +z gives pitch > 0 (pushes +x), roll < 0 (pushes
  +y; world ENU, body z up) and more than the hover thrust;
- ``batch``: a flight in a batch of three (other seeds and payloads) is bit-identical to the same
  flight flown alone (use row sums, not matrix products, over the batch);
- ``population``: flights with other numeric parameters and nominal masses, flown in one batch
  (a sweep gives the controller (n,) / (n, 3) arrays), are bit-identical to each flown alone;
- ``hold``: started hovering on its reference, it is still there 2 s later (1 mm).

A controller that raises in any hook fails the check it raised in (an AssertionError naming it).

Before a command or the API flies a kind that is not built in, the *quick* contract runs
(:func:`quadmfc.controllers.contract.ensure_contract`, re-exported here with
:func:`quick_contract`): ``hover``, ``limits`` and ``direction`` as above, ``batch`` and
``population`` on synthetic measurements without MuJoCo; see that module.

Force models and sensor effects have their contract too (:mod:`quadmfc.world.contract`):
``check_force_model(kind, params)`` and ``check_sensor_effect(kind, params)`` (batch
bit-identity, declared signal shapes, finite outputs, the plant's state and the measurement
left untouched).
"""

from collections.abc import Callable
from dataclasses import replace
from types import MappingProxyType

import numpy as np

from quadmfc import controllers, scenario
from quadmfc.controllers.contract import (
    ContractWarning,
    Finding,
    check_direction,
    check_hover,
    check_limits,
    ensure_contract,
    quick_contract,
    scaled,
)
from quadmfc.flight import sim
from quadmfc.schema import Variant
from quadmfc.world.contract import check_force_model, check_sensor_effect

__all__ = ["CHECKS", "ContractWarning", "Finding", "check_batch", "check_contract",
           "check_direction", "check_force_model", "check_hold", "check_hover", "check_limits",
           "check_population", "check_sensor_effect", "ensure_contract", "quick_contract"]

HOVER_START = ["start.on_floor=false", "start.position_m=[0, 0, 1]", "disturbance=[]",
               "reference.target_m=[0, 0, 1]"]


def _scenario_with(kind: str, base: str, overrides: list[str]) -> scenario.Scenario:
    s = scenario.load(base, overrides)
    table = dict(s.controller)
    table["under_test"] = Variant(kind, controllers.resolve(kind).Params())

    return replace(s, controller=MappingProxyType(table))


def check_batch(kind: str) -> None:
    s = _scenario_with(kind, "square", ["duration_s=3", "noise.position_std_m=0.002"])
    seeds, masses = [3, 4, 5], [0.0, 0.1, 0.2]
    together = sim.fly(s, "under_test", n=3, seeds=seeds, payload_mass_kg=masses,
                       contract=False)
    for i in (0, 2):
        alone = sim.fly(s, "under_test", n=1, seeds=[seeds[i]], payload_mass_kg=[masses[i]],
                        contract=False)
        for sig in together.signals:
            if not sig.shared:
                np.testing.assert_array_equal(getattr(together, sig.name)[i],
                                              getattr(alone, sig.name)[0],
                                              err_msg=f"{sig.name} of flight {i}")


def check_population(kind: str) -> None:

    s = _scenario_with(kind, "hover", [*HOVER_START, "duration_s=2",
                                       "reference.target_m=[0.2, -0.1, 1.1]"])
    base = s.controller["under_test"]
    flights = []
    for i, factor in enumerate((1.0, 0.8, 1.2)):
        entry = Variant(base.kind, scaled(base.params, factor))
        flights.append(replace(s, seed=i, limits=replace(
            s.limits, nominal_mass_kg=s.limits.nominal_mass_kg * (1 + 0.05 * i)),
            controller=MappingProxyType({**s.controller, "under_test": entry})))
    together = sim.fly_flights(flights, "under_test", contract=False)
    for i in (1, 2):
        alone = sim.fly_flights([flights[i]], "under_test", contract=False)
        for sig in together.signals:
            if not sig.shared:
                np.testing.assert_array_equal(getattr(together, sig.name)[i],
                                              getattr(alone, sig.name)[0],
                                              err_msg=f"{sig.name} of flight {i}")


def check_hold(kind: str) -> None:
    log = sim.fly(_scenario_with(kind, "hover", [*HOVER_START, "duration_s=2"]), "under_test",
                  contract=False)
    assert log.status[0].ok, log.status[0].message
    np.testing.assert_allclose(log.pos[0, -1], [0, 0, 1], atol=1e-3)


CHECKS: dict[str, Callable[[str], None]] = {
    "hover": check_hover, "limits": check_limits, "direction": check_direction,
    "batch": check_batch, "population": check_population, "hold": check_hold,
}


def check_contract(kind: str) -> None:
    """Run every check on the controller ``kind`` (a name, ``package.module:Class`` or
    ``path/file.py:Class``); AssertionError names the first breach (an exception the controller
    raised is one)."""
    for name, check in CHECKS.items():
        try:
            check(kind)
        except AssertionError as err:
            raise AssertionError(f"{kind}: contract check {name!r} failed: {err}") from None
        except controllers.CONTAINED as err:
            raise AssertionError(f"{kind}: contract check {name!r} failed: the controller "
                                 f"raised {controllers.error_summary(err)}") from None

