"""Scenario files: defaults, overrides, and one clear error per kind of bad input."""

import os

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
    ("[reference]\nkind = 'spiral'", "reference.kind", "expected one of 'step', 'waypoints'"),
    ("[reference]\ntarget_m = [1, 2]", "reference.target_m", "expected a list of 3 numbers"),
    ("[controller.lqr]\nkp = 1", "controller.lqr.kind", "got 'lqr', expected a controller kind"),
    ("[controller.ipd]\nlam = [10, 10, 0]", "controller.ipd.lam", "expected 3 positive numbers"),
    # the checks of a controller's parameters against the rates: tests/test_ctrl_lazy.py
    ("controllers = ['pd', 'mpc']", "controllers",
     "got 'mpc', expected names of [controller.NAME]"),
    ("[[disturbance]]\nstart_s = 1\nduration_s = 0.0", "disturbance[0].duration_s",
     "expected a positive duration"),
    ('name = "../../escaped"', "name", "expected a name of letters, digits"),
    ('name = "/tmp/abs"', "name", "expected a name of letters, digits"),
    ('name = "sub/dir"', "name", "expected a name of letters, digits"),
    ('name = ""', "name", "expected a name of letters, digits"),
    ('name = ".hidden"', "name", "expected a name of letters, digits"),
    ('name = "a\\u0000b"', "name", "expected a name of letters, digits"),
    ('name = "two\\nlines"', "name", "expected a name of letters, digits"),
    ("[rates]\nphysics_hz = 1" + "0" * 400, "rates.physics_hz", "an integer in 1..1000000"),
    ("[payload]\nmass_kg = 1" + "0" * 400, "payload.mass_kg", "expected a finite number"),
    ('"" = 1', '""', "unknown key"),
    ('description = "\\u001b[2J"\nduraton_s = 1', "duraton_s", "unknown key"),
    ("seed = 9223372036854775808", "seed", "expected an integer in [0, 2^63)"),
    ("seed = -1", "seed", "expected an integer in [0, 2^63)"),
    ("[start]\non_floor = false\nposition_m = [0, 0, 0.01]", "start.position_m",
     "expected z >= 0.05"),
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
    with pytest.raises(ConfigError, match="unknown scenario; bundled: circle, crazyflie-hover, "
                                          ".*figure8, gust, "
                                          "hover, motor-fault, payload"):
        scenario.load("hoover")


def test_missing_file():
    with pytest.raises(ConfigError, match="no such scenario file"):
        scenario.load("nowhere/at/all.toml")


def test_bad_override_names_set():
    with pytest.raises(ConfigError, match=r"\(with --set\): duration_s: got -1"):
        scenario.load("hover", ["duration_s=-1"])
    with pytest.raises(ConfigError, match="--set: nonsense: expected KEY=VALUE"):
        scenario.load("hover", ["nonsense"])


def test_differences_say_what_was_flown_beside_the_file():
    base = scenario.load("hover")
    s = scenario.load("hover", ["payload.mass_kg=0.3", "noise.position_std_m=0.002",
                                "disturbance=[]"], seed=4)
    assert scenario.differences(s, base) == [
        "seed=4", "payload.mass_kg=0.3", "disturbance=[]", "noise.position_std_m=0.002"]
    assert scenario.differences(base, base) == []


def test_a_utf8_bom_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbfduration_s = 3\n")
    assert scenario.load(str(path)).duration_s == 3.0


def test_a_folder_or_a_pipe_is_said_for_what_it_is(tmp_path):
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    with pytest.raises(ConfigError, match="folder.toml: is a folder"):
        scenario.load(str(folder))
    pipe = tmp_path / "pipe.toml"
    os.mkfifo(pipe)
    with pytest.raises(ConfigError, match="pipe.toml: is not a regular file"):
        scenario.load(str(pipe))


def test_a_bare_name_is_a_bundled_scenario_even_if_cwd_has_one_like_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "hover").mkdir()
    (tmp_path / "square").write_text("duration_s = 1\n")
    assert scenario.resolve_path("hover") == scenario.bundled()["hover"]
    assert scenario.resolve_path("square") == scenario.bundled()["square"]
    assert scenario.resolve_path("./square").resolve() == tmp_path / "square"
    with pytest.raises(ConfigError, match="is a folder"):
        scenario.resolve_path("./hover")


def test_safe_names_and_the_default_name_from_the_file(tmp_path):
    for name in ("hover_2", "my-square.v2", "Schwebe_über", "_x"):
        assert scenario.load("hover", [f"name={name}"]).name == name
    path = tmp_path / "my square (1).toml"
    path.write_text("duration_s = 1\n")
    assert scenario.load(str(path)).name == "my_square__1_"


def test_seed_override_is_checked_and_named():
    assert scenario.load("hover", seed=2**63 - 1).seed == 2**63 - 1
    with pytest.raises(ConfigError, match=r"\(with --seed\): seed: got 9223372036854775808"):
        scenario.load("hover", seed=2**63)


def test_resting_height_is_the_models():
    from quadmfc.flight.vehicle import BODY, build_model

    assert build_model().body(BODY).pos[2] == scenario.REST_HEIGHT_M
    s = scenario.load("hover", ["start.on_floor=false", "start.position_m=[0, 0, 0.05]"])
    assert s.start.position_m[2] == scenario.REST_HEIGHT_M
    # on the floor, the start's z is ignored
    assert scenario.load("hover", ["start.position_m=[0, 0, -3]"]).start.on_floor


@pytest.mark.parametrize("text", ["tab\tnew\nline", "bell\x07 del\x7f nul\x00", 'q"uo\\te',
                                  "\x1b[31mred"])
def test_control_characters_round_trip_through_show(tmp_path, text):
    s = scenario.load("hover", [f"description={text}"])
    assert s.description == text.strip()
    path = tmp_path / "again.toml"
    path.write_text(scenario.dump(s))
    assert scenario.load(str(path)) == s
    assert all(line.isprintable() for line in scenario.dump(s).splitlines())
