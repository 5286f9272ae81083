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
"""

from collections.abc import Callable

import numpy as np

from quadmfc import controllers, scenario, sim
from quadmfc.schema import Variant
from quadmfc.vehicle import G, default

HOVER_START = ["start.on_floor=false", "start.position_m=[0, 0, 1]", "disturbance=[]",
               "reference.target_m=[0, 0, 1]"]


def _setup(n: int) -> controllers.Setup:
    v = default()
    return controllers.Setup(n=n, dt=0.01, attitude_dt=0.002, nominal_mass_kg=v.mass_kg,
                             inertia_kgm2=v.inertia_kgm2, tilt_max_rad=0.5,
                             thrust_max_n=4 * v.thrust_max_n)


def _at_rest(t: float, pos: np.ndarray) -> controllers.Measurement:
    n = len(pos)
    return controllers.Measurement(t, pos, np.zeros((n, 3)), np.zeros((n, 3)),
                                   np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), np.zeros((n, 3)),
                                   np.tile([0.0, 0.0, G], (n, 1)))


def _make(kind: str, n: int):
    cls = controllers.resolve(kind)
    return cls, cls(cls.Params(), _setup(n))


def _ref(pos) -> controllers.Reference:
    return controllers.Reference(np.asarray(pos, dtype=float), np.zeros(3), np.zeros(3), 0.0)


def check_hover(kind: str) -> None:
    m = default().mass_kg
    for n in (1, 5):
        cls, ctrl = _make(kind, n)
        pos = np.tile([0.0, 0.0, 1.0], (n, 1))
        ctrl.reset(pos, np.zeros((n, 3)), np.full(n, m * G))
        for k in range(3):
            cmd = ctrl.update(_at_rest(k * 0.01, pos), _ref([0.0, 0.0, 1.0]))
            assert cmd.thrust.shape == (n,), "thrust must be (n,)"
            assert cmd.attitude.shape == (n, 3), "attitude must be (n, 3)"
            assert cmd.acceleration.shape == (n, 3), "acceleration must be (n, 3)"
            np.testing.assert_allclose(cmd.thrust, m * G, rtol=1e-9,
                                       err_msg="at rest on the reference: hover thrust")
            np.testing.assert_allclose(cmd.attitude, 0.0, atol=1e-12,
                                       err_msg="at rest on the reference: level")
            np.testing.assert_allclose(cmd.acceleration, 0.0, atol=1e-9,
                                       err_msg="at rest on the reference: no acceleration")
            for sig in getattr(cls, "DIAGNOSTICS", ()):
                assert cmd.diagnostics[sig.name].shape == (n, *sig.shape), sig.name


def check_limits(kind: str) -> None:
    _, ctrl = _make(kind, 2)
    pos = np.array([[50.0, -50.0, -50.0], [-50.0, 50.0, 50.0]])
    ctrl.reset(pos, np.zeros((2, 3)), np.full(2, default().mass_kg * G))
    cmd = ctrl.update(_at_rest(0.0, pos), _ref([0.0, 0.0, 0.0]))
    setup = _setup(2)
    assert np.all(np.hypot(cmd.attitude[:, 0], cmd.attitude[:, 1]) <= setup.tilt_max_rad + 1e-12)
    assert np.all((cmd.thrust >= 0) & (cmd.thrust <= setup.thrust_max_n))


def check_direction(kind: str) -> None:
    _, ctrl = _make(kind, 1)
    m = default().mass_kg
    pos = np.array([[0.0, 0.0, 1.0]])
    ctrl.reset(pos, np.zeros((1, 3)), np.array([m * G]))
    cmd = ctrl.update(_at_rest(0.0, pos), _ref([1.0, 1.0, 2.0]))
    assert cmd.attitude[0, 1] > 0, "a reference ahead in +x needs pitch > 0"
    assert cmd.attitude[0, 0] < 0, "a reference ahead in +y needs roll < 0"
    assert cmd.thrust[0] > m * G, "a reference above needs more than the hover thrust"


def _scenario_with(kind: str, base: str, overrides: list[str]) -> scenario.Scenario:
    s = scenario.load(base, overrides)
    table = dict(s.controller)
    table["under_test"] = Variant(kind, controllers.resolve(kind).Params())
    from dataclasses import replace
    from types import MappingProxyType

    return replace(s, controller=MappingProxyType(table))


def check_batch(kind: str) -> None:
    s = _scenario_with(kind, "square", ["duration_s=3", "noise.position_std_m=0.002"])
    seeds, masses = [3, 4, 5], [0.0, 0.1, 0.2]
    together = sim.fly(s, "under_test", n=3, seeds=seeds, payload_mass_kg=masses)
    for i in (0, 2):
        alone = sim.fly(s, "under_test", n=1, seeds=[seeds[i]], payload_mass_kg=[masses[i]])
        for sig in together.signals:
            if not sig.shared:
                np.testing.assert_array_equal(getattr(together, sig.name)[i],
                                              getattr(alone, sig.name)[0],
                                              err_msg=f"{sig.name} of flight {i}")


def _scaled(params, factor: float):
    """``params`` with every per-flight numeric field scaled by ``factor``."""
    from dataclasses import fields, replace

    from quadmfc.population import _per_flight_param

    changes = {}
    for f in fields(params):
        if _per_flight_param(params, f.name):
            v = getattr(params, f.name)
            changes[f.name] = (tuple(x * factor for x in v) if isinstance(v, tuple)
                               else type(v)(v * factor))
    return replace(params, **changes)


def check_population(kind: str) -> None:
    from dataclasses import replace
    from types import MappingProxyType

    s = _scenario_with(kind, "hover", [*HOVER_START, "duration_s=2",
                                       "reference.target_m=[0.2, -0.1, 1.1]"])
    base = s.controller["under_test"]
    flights = []
    for i, factor in enumerate((1.0, 0.8, 1.2)):
        entry = Variant(base.kind, _scaled(base.params, factor))
        flights.append(replace(s, seed=i, limits=replace(
            s.limits, nominal_mass_kg=s.limits.nominal_mass_kg * (1 + 0.05 * i)),
            controller=MappingProxyType({**s.controller, "under_test": entry})))
    together = sim.fly_flights(flights, "under_test")
    for i in (1, 2):
        alone = sim.fly_flights([flights[i]], "under_test")
        for sig in together.signals:
            if not sig.shared:
                np.testing.assert_array_equal(getattr(together, sig.name)[i],
                                              getattr(alone, sig.name)[0],
                                              err_msg=f"{sig.name} of flight {i}")


def check_hold(kind: str) -> None:
    log = sim.fly(_scenario_with(kind, "hover", [*HOVER_START, "duration_s=2"]), "under_test")
    assert log.status[0].ok, log.status[0].message
    np.testing.assert_allclose(log.pos[0, -1], [0, 0, 1], atol=1e-3)


CHECKS: dict[str, Callable[[str], None]] = {
    "hover": check_hover, "limits": check_limits, "direction": check_direction,
    "batch": check_batch, "population": check_population, "hold": check_hold,
}


def check_contract(kind: str) -> None:
    """Run every check on the controller ``kind`` (a name, ``package.module:Class`` or
    ``path/file.py:Class``); AssertionError names the first breach."""
    for name, check in CHECKS.items():
        try:
            check(kind)
        except AssertionError as err:
            raise AssertionError(f"{kind}: contract check {name!r} failed: {err}") from None
