"""Scenario files: defaults, overrides, and one clear error per kind of bad input."""

import pytest

from quadmfc import scenario
from quadmfc.schema import ConfigError

BUNDLED = ("hover", "setpoint", "payload", "square", "wind", "gust")


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenarios_load_and_round_trip(name, tmp_path):
    s = scenario.load(name)
    assert s.name == name and s.description
    path = tmp_path / f"{name}.toml"
    path.write_text(scenario.dump(s))
    again = scenario.load(str(path))
    assert again == s


def test_bundled_list():
    assert set(BUNDLED) <= set(scenario.bundled())


def test_paper_values():
    s = scenario.load("hover")
    assert s.controller["pd"].params.kp == (1.5, 1.5, 3.0)
    assert s.controller["ipd"].params.lam == (10.0, 10.0, 5.0)
    assert (s.rates.physics_hz, s.rates.attitude_hz, s.rates.position_hz) == (1000, 500, 100)
    assert s.rates.sim_dt == 0.001 and s.rates.substeps == 2
    assert scenario.load("payload").payload.mass_kg == 0.2


def test_overrides_are_toml_and_bare_words_are_strings():
    s = scenario.load("hover", ["duration_s=5", "controller.ipd.estimator=algebraic",
                                "reference.target_m=[1, 2, 3]"], seed=4)
    assert s.duration_s == 5.0 and s.seed == 4
    assert s.controller["ipd"].params.estimator == "algebraic"
    assert s.reference.target_m == (1.0, 2.0, 3.0)


def write(tmp_path, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("text, key, words", [
    ("duraton_s = 3", "duraton_s", "unknown key; allowed: name, description, duration_s"),
    ("duration_s = 'long'", "duration_s", "got 'long', expected a number"),
    ("duration_s = 0", "duration_s", "expected a positive duration"),
    ("[payload]\nmass_kg = -1.0", "payload.mass_kg", "expected a mass >= 0"),
    ("[rates]\nattitude_hz = 300", "rates.attitude_hz", "expected a divisor of physics_hz=1000"),
    ("[rates]\nposition_hz = 300", "rates.position_hz", "expected a divisor of attitude_hz=500"),
    ("[reference]\nkind = 'circle'", "reference.kind", "expected one of 'step', 'waypoints'"),
    ("[reference]\ntarget_m = [1, 2]", "reference.target_m", "expected a list of 3 numbers"),
    ("[controller.lqr]\nkp = 1", "controller.lqr.kind", "got 'lqr', expected a controller kind"),
    ("[controller.ipd]\nlam = [10, 10, 0]", "controller.ipd.lam", "expected 3 positive numbers"),
    ("[controller.ipd]\nestimator = 'algebraic'\nwindow_s = 0.05", "controller.ipd.window_s",
     "expected an even number"),
    ("controllers = ['pd', 'mpc']", "controllers",
     "got 'mpc', expected names of [controller.NAME]"),
    ("[[disturbance]]\nstart_s = 1\nduration_s = 0.0", "disturbance[0].duration_s",
     "expected a positive duration"),
])
def test_bad_values_name_file_key_and_expectation(tmp_path, text, key, words):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        scenario.load(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: {key}: ")
    assert words in msg
    assert "\n" not in msg


def test_toml_syntax_error_gives_file_and_line(tmp_path):
    path = write(tmp_path, "duration_s = 3\n[rates\n")
    with pytest.raises(ConfigError, match=r"bad.toml: TOML syntax error: .*line 2"):
        scenario.load(path)


def test_unknown_scenario_lists_the_bundled_ones():
    with pytest.raises(ConfigError, match="unknown scenario; bundled: gust, hover, payload"):
        scenario.load("hoover")


def test_missing_file():
    with pytest.raises(ConfigError, match="no such scenario file"):
        scenario.load("nowhere/at/all.toml")


def test_bad_override_names_set():
    with pytest.raises(ConfigError, match=r"\(with --set\): duration_s: got -1"):
        scenario.load("hover", ["duration_s=-1"])
    with pytest.raises(ConfigError, match="--set: nonsense: expected KEY=VALUE"):
        scenario.load("hover", ["nonsense"])
