"""The API's door and the plausibility bounds: bad arguments are one ConfigError naming them,
before anything flies; absurd masses and forces are refused with the bound, relative to the
vehicle's own mass and weight."""

import dataclasses
import subprocess
import sys
import warnings

import pytest

import quadmfc
from quadmfc import scenario
from quadmfc.flight import sim, vehicle
from quadmfc.schema import ConfigError

V = vehicle.default()
M, WEIGHT = V.mass_kg, V.mass_kg * vehicle.G
LIFT = 4 * V.thrust_max_n / vehicle.G - M


@pytest.fixture(scope="module")
def hover():
    return scenario.load("hover", ["duration_s=0.2", "disturbance=[]"])


def raises(key, call, *words):
    with pytest.raises(ConfigError) as err:
        call()
    assert err.value.key == key, str(err.value)
    for w in words:
        assert w in str(err.value)
    assert "\n" not in str(err.value)
    return err.value


@pytest.mark.parametrize("seed", [-1, 2**64, 2**63, 1.7, True, "3", None])
def test_a_seed_is_an_integer_in_range(hover, seed):
    raises("seeds[0]", lambda: sim.fly(hover, "pd", seeds=[seed]), "[0, 2^63 - 1]")


def test_seeds_base_plus_offsets_are_checked_too(hover):
    top = dataclasses.replace(hover, seed=2**63 - 1)
    assert sim.fly(top, "pd").seeds == (2**63 - 1,)
    raises("seed", lambda: sim.fly_flights([top, dataclasses.replace(top, seed=top.seed + 1)],
                                           "pd"), "flights[1]")


@pytest.mark.parametrize("n", [0, -1, 1.5, True, "2"])
def test_n_is_a_whole_number_of_flights(hover, n):
    raises("n", lambda: sim.fly(hover, "pd", n=n))


@pytest.mark.parametrize(("kw", "key"), [
    ({"n": 2, "seeds": [1]}, "seeds"), ({"n": 1, "payload_mass_kg": [0.0, 0.1]}, "payload_mass_kg"),
    ({"seeds": 3}, "seeds"), ({"payload_mass_kg": "0.1"}, "payload_mass_kg"),
    ({"payload_mass_kg": [-0.1]}, "payload_mass_kg[0]"),
    ({"payload_mass_kg": [float("nan")]}, "payload_mass_kg[0]"),
    ({"payload_mass_kg": [float("inf")]}, "payload_mass_kg[0]"),
    ({"n": 2, "payload_mass_kg": [0.0, -1.0]}, "payload_mass_kg[1]"),
])
def test_per_flight_values_are_checked(hover, kw, key):
    raises(key, lambda: sim.fly(hover, "pd", **kw))


def test_a_per_flight_payload_beyond_the_bound_names_its_flight(hover):
    raises("payload.mass_kg", lambda: sim.fly(hover, "pd", n=2, payload_mass_kg=[0, 1e9]),
           "flight 1", "payload_mass_kg[1]", f"{10 * M:.4g} kg")


@pytest.mark.parametrize(("change", "key"), [
    ({"duration_s": -3.0}, "duration_s"), ({"duration_s": float("nan")}, "duration_s"),
    ({"seed": -1}, "seed"), ({"name": "a b"}, "name"),
])
def test_a_replaced_scenario_is_validated_as_a_file_would_be(hover, change, key):
    bad = dataclasses.replace(hover, **change)
    for call in (lambda: sim.fly(bad, "pd"), lambda: sim.fly_flights([bad], "pd"),
                 lambda: quadmfc.compare(bad, ["pd"]),
                 lambda: quadmfc.with_controller(bad, "pd", kp=[1, 1, 1])):
        raises(key, call)


def test_a_replaced_flight_in_a_batch_is_validated(hover):
    bad = dataclasses.replace(hover, payload=dataclasses.replace(hover.payload, mass_kg=-1.0))
    raises("payload.mass_kg", lambda: sim.fly_flights([hover, bad], "pd"), "flights[1]")


@pytest.mark.parametrize(("call", "key"), [
    (lambda s: sim.fly("hover", "pd"), ""), (lambda s: sim.fly_flights([], "pd"), "flights"),
    (lambda s: sim.fly_flights(s, "pd"), "flights"), (lambda s: sim.fly(s, "nope"), "controller"),
    (lambda s: sim.fly(s, 3), "controller"), (lambda s: quadmfc.compare(s, "pd"), "names"),
    (lambda s: quadmfc.compare(s, ["nope"]), "names"),
    (lambda s: quadmfc.with_controller(s, "a b"), "name"),
])
def test_wrong_arguments_are_named(hover, call, key):
    raises(key, lambda: call(hover))


@pytest.mark.parametrize(("overrides", "key"), [
    ({"a": 1}, "overrides"), ("duration_s=3", "overrides"), ([3], "overrides[0]"),
    (5, "overrides"),
])
def test_load_names_bad_overrides(overrides, key):
    raises(key, lambda: quadmfc.load("hover", overrides))


@pytest.mark.parametrize(("sets", "key", "bound"), [
    (["payload.mass_kg=1e9"], "payload.mass_kg", f"{10 * M:.4g} kg"),
    (["payload.mass_kg=100"], "payload.mass_kg", f"{10 * M:.4g} kg"),
    (["payload.mass_kg=1e308"], "payload.mass_kg", f"{10 * M:.4g} kg"),
    (["limits.nominal_mass_kg=0.05"], "limits.nominal_mass_kg", f"{0.1 * M:.4g}, {10 * M:.4g}"),
    (["limits.nominal_mass_kg=8"], "limits.nominal_mass_kg", f"{0.1 * M:.4g}, {10 * M:.4g}"),
    (["disturbance=[{force_n=[0, 0, 1e30]}]"], "disturbance[0].force_n", f"{100 * WEIGHT:.4g} N"),
    (["disturbance=[{}, {force_n=[600, 0, -600]}]"], "disturbance[1].force_n",
     f"{100 * WEIGHT:.4g} N"),
])
def test_absurd_masses_and_forces_are_refused_with_the_bound(sets, key, bound):
    raises(key, lambda: scenario.load("hover", sets), bound)


def test_the_bounds_are_relative_to_the_vehicle_and_inclusive():
    edge = [f"payload.mass_kg={10 * M}", f"limits.nominal_mass_kg={10 * M}",
            f"disturbance=[{{force_n=[0, 0, {-100 * WEIGHT}]}}]"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scenario.LiftWarning)
        s = scenario.load("hover", edge)
    assert s.payload.mass_kg == 10 * M


def test_a_payload_the_rotors_cannot_lift_flies_with_one_warning():
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("default")
        for mass in (LIFT * 1.01, LIFT * 2, LIFT * 2):
            scenario.load("hover", [f"payload.mass_kg={mass}"])
        scenario.load("hover", [f"payload.mass_kg={LIFT * 0.99}"])
    lift = [w for w in said if issubclass(w.category, scenario.LiftWarning)]
    assert len(lift) == 1 and f"{LIFT:.4g} kg" in str(lift[0].message)


def test_the_cli_refuses_a_huge_payload_and_warns_once_of_one_too_heavy(tmp_path):
    huge = subprocess.run([sys.executable, "-m", "quadmfc", "run", "hover", "--set",
                           "payload.mass_kg=1e308"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=60)
    assert huge.returncode == 2 and len(huge.stderr.strip().splitlines()) == 1
    assert "payload.mass_kg: got 1e+308, expected at most 10x" in huge.stderr
    heavy = subprocess.run([sys.executable, "-m", "quadmfc", "compare", "hover", "--ctrl", "pd",
                            "--ctrl", "ipd", "--set", "duration_s=0.3", "--set",
                            f"payload.mass_kg={LIFT * 1.5}", "--no-record", "--json", "r.json"],
                           capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert heavy.returncode == 0, heavy.stderr
    lines = heavy.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("quadmfc: warning: payload.mass_kg: ")
    assert (tmp_path / "r.json").exists()
