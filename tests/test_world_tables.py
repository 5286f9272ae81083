"""[[forces]] and [[sensors.effects]]: kinds named in a scenario, validated like a controller's
table, flown bit for bit like the tables they generalise; the [noise] table as the channels'
white noise on its old stream; hostile entries refused in one line naming the key."""

import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from quadmfc import scenario
from quadmfc.cli import app
from quadmfc.flight import sim
from quadmfc.schema import ConfigError

ROOT = Path(__file__).resolve().parents[1]
HOVER = ["start.on_floor=false", "start.position_m=[0, 0, 1]", "disturbance=[]",
         "duration_s=0.6"]


def fly(sets, n=1, seeds=None):
    return sim.fly(scenario.load("hover", [*HOVER, *sets]), "pd", n=n, seeds=seeds)


def same_data(a, b):
    assert set(a.data) == set(b.data)
    for name in a.data:
        np.testing.assert_array_equal(a.data[name], b.data[name], err_msg=name)


@pytest.mark.parametrize("old, new", [
    (["disturbance=[{start_s=0.2, duration_s=0.0333, force_n=[1, -2, 3]}]"],
     ["forces=[{kind=\"pulse\", start_s=0.2, duration_s=0.0333, force_n=[1, -2, 3]}]"]),
    (["wind.force.mean_n=0.5", "wind.force.gust_n=1.0", "wind.force.gust_start_s=0.2013",
      "wind.force.gust_duration_s=0.1"],
     ["forces=[{kind=\"wind_force\", mean_n=0.5, gust_n=1.0, gust_start_s=0.2013, "
      "gust_duration_s=0.1}]"]),
    (["wind.steady_mps=[2, 1, 0]", "wind.turbulence.sigma_mps=[0.5, 0.5, 0.2]"],
     ["aero.rotor_drag=false", "forces=[{kind=\"drag\", steady_mps=[2, 1, 0], "
      "turbulence={sigma_mps=[0.5, 0.5, 0.2]}}]"]),
    (["sensors.position.std_m=0.01", "sensors.rates.delay_s=0.004"],
     ["sensors.effects=[{kind=\"position_channels\", position={std_m=0.01}}, "
      "{kind=\"attitude_channels\", rates={delay_s=0.004}}]"]),
], ids=["pulse", "wind_force", "drag", "channels"])
def test_an_entry_flies_like_the_table_it_generalises(old, new):
    """The same model from a [[forces]] entry as from the scenario's own table: the same
    flight (the channels' entries draw on streams of their own, so only their deterministic
    part is compared: here the delay, and the noise's size)."""
    a, b = fly(old, n=2, seeds=[3, 8]), fly(new, n=2, seeds=[3, 8])
    if "channels" not in new[0]:
        same_data(a, b)
        return
    ea, eb = a.meas_pos - a.pos, b.meas_pos - b.pos
    assert not np.array_equal(ea, eb)  # another stream ...
    assert 0.008 < ea.std() < 0.012 and 0.008 < eb.std() < 0.012  # ... of the same noise
    np.testing.assert_array_equal(a.meas_omega[:, 0], b.meas_omega[:, 0])


def test_noise_is_the_channels_white_noise_on_its_old_stream():
    """[noise]'s draws are numpy's default_rng(seed): K ticks of position, then velocity,
    then accelerometer noise, per flight, whatever its batch."""
    stds = (0.01, 0.02, 0.3)
    log = fly([f"noise.position_std_m={stds[0]}", f"noise.velocity_std_mps={stds[1]}",
               f"noise.accel_std_mps2={stds[2]}"], n=2, seeds=[5, 9])
    k = log.t.size
    for row, seed in enumerate((5, 9)):
        rng = np.random.default_rng(seed)
        want = [rng.normal(0.0, std, (k, 3)) for std in stds]
        got = [log.meas_pos[row] - log.pos[row], log.meas_vel[row] - log.vel[row],
               log.meas_specific_force[row] - log.specific_force[row]]
        for w, g in zip(want, got, strict=True):
            np.testing.assert_allclose(g, w, rtol=0, atol=1e-15)


def test_the_noise_table_and_a_channel_std_cannot_both_set_one_signal():
    with pytest.raises(ConfigError, match="noise.position_std_m is set"):
        scenario.load("hover", ["noise.position_std_m=0.01", "sensors.position.std_m=0.01"])


def test_the_wind_signal_is_the_drag_s_and_in_every_log():
    still = fly(["aero.rotor_drag=false"])
    assert "wind" in still.data and not still.wind.any()
    windy = fly(["aero.rotor_drag=false",
                 "forces=[{kind=\"drag\", steady_mps=[1.5, 0, 0]}]"])
    np.testing.assert_array_equal(windy.wind[0], np.tile([1.5, 0.0, 0.0], (windy.t.size, 1)))


def test_the_example_flies_from_its_file_relative_to_the_scenario(monkeypatch, tmp_path):
    """examples/side_force.toml names ./world_plugins.py; flown from another folder, its
    constant 0.3 N is the whole external force (rotor drag off) and its drifting bias is
    rate t, logged as drift_bias."""
    monkeypatch.chdir(tmp_path)
    s = scenario.load(str(ROOT / "examples" / "side_force.toml"), ["duration_s=1"])
    log = sim.fly(s, "pid")
    assert log.status[0].ok, log.status[0].message
    # the period's mean of a constant: 0.3 to rounding
    np.testing.assert_allclose(log.ext_force[0], np.tile([0.0, 0.3, 0.0], (log.t.size, 1)),
                               rtol=0, atol=1e-15)
    bias = np.outer(log.t, [0.01, 0.0, 0.0])
    np.testing.assert_array_equal(log.drift_bias[0], bias)
    np.testing.assert_allclose(log.meas_pos[0] - log.pos[0], bias, rtol=0, atol=1e-15)
    shown = tmp_path / "shown.toml"  # printed, it flies the same file from anywhere
    shown.write_text(scenario.dump(s))
    assert scenario.load(str(shown)) == s


PLUGIN = '''
from dataclasses import dataclass
import numpy as np
from quadmfc.schema import param, positive
from quadmfc.world.forces import Wrench


@dataclass(frozen=True)
class P:
    gain: float = param(1.0, "a gain, N", positive, "a positive number")


class Push:
    Params, SIGNALS = P, ()
    def __init__(self, params, setup): self.w = Wrench(np.full((setup.n, 3), params.gain))
    def update(self, t, plant): return self.w


class NoUpdate:
    Params = P
'''


@pytest.fixture
def invoke(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "push.py").write_text(PLUGIN)
    (tmp_path / "evil.py").write_text("open('EXECUTED', 'w').write('yes')\n")
    return lambda *args: CliRunner().invoke(app, list(args))


def scenario_file(tmp_path, entry: str, key: str = "forces") -> str:
    (tmp_path / "x.toml").write_text(textwrap.dedent(f"""
        duration_s = 0.3
        [[{key}]]
        {entry}
    """))
    return "x.toml"


@pytest.mark.parametrize("entry, words", [
    ('kind = "gale"', "forces[0].kind: got 'gale', expected a force model kind: one of drag"),
    # a file kind is made absolute from the scenario's folder: the error names that file
    ('kind = "./missing.py:Push"', "/missing.py:Push': no such file"),
    ('kind = "./push.py:Nope"', "/push.py has no Nope"),
    ('kind = "./push.py:NoUpdate"', "NoUpdate is not a force model (it has no update"),
    ('kind = "./push.py:Push"\ngain = -1.0', "forces[0].gain: got -1.0, expected a positive"),
    ('kind = "./push.py:Push"\ngain = nan', "forces[0].gain: got nan, expected a finite number"),
    ('kind = "./push.py:Push"\ngain = "big"', "forces[0].gain: got 'big', expected a number"),
    ('kind = "./push.py:Push"\nspeed = 3', "forces[0].speed: unknown key; allowed: gain"),
    ('kind = "pulse"\nduration_s = -1.0', "forces[0].duration_s: got -1.0, expected a positive"),
    ('kind = "drag"\nupdate_hz = 7', "forces[0].update_hz: got 7, expected 0 or a multiple"),
    ("gain = 1.0", "forces[0].kind: missing: every entry names its kind"),
    ("kind = 3", "forces[0].kind: got 3, expected a string naming the kind"),
], ids=["unknown", "no-file", "no-class", "no-update", "negative", "nan", "type", "key",
        "builtin-negative", "builtin-rate", "no-kind", "kind-type"])
def test_a_bad_force_entry_is_one_line_and_nothing_flies(tmp_path, invoke, entry, words):
    res = invoke("run", scenario_file(tmp_path, entry), "--ctrl", "pd", "--json", "r.json",
                 "--no-record", "-q")
    assert res.exit_code == 2, (res.stderr, res.exception)
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("quadmfc: error: ") and words in line, line
    assert not (tmp_path / "r.json").exists()


@pytest.mark.parametrize("entry, words", [
    ('kind = "blur"', "sensors.effects[0].kind: got 'blur', expected a sensor effect kind"),
    ('kind = "./push.py:Push"', "Push is not a sensor effect (it has no RATE"),
    ('kind = "position_channels"\nposition = {dropout_prob = 1.5}',
     "sensors.effects[0].position.dropout_prob: got 1.5, expected a probability"),
], ids=["unknown", "a-force", "builtin-bad"])
def test_a_bad_sensor_entry_is_one_line(tmp_path, invoke, entry, words):
    res = invoke("run", scenario_file(tmp_path, entry, "sensors.effects"), "--ctrl", "pd",
                 "--no-record", "-q")
    assert res.exit_code == 2, (res.stderr, res.exception)
    (line,) = res.stderr.strip().splitlines()
    assert words in line, line


def test_forces_not_an_array_of_tables_is_one_line(tmp_path, invoke):
    (tmp_path / "x.toml").write_text('forces = "drag"\n')
    res = invoke("show", "x.toml")
    assert res.exit_code == 2
    (line,) = res.stderr.strip().splitlines()
    assert "x.toml: forces: got 'drag', expected an array of tables" in line


def test_a_user_kind_is_not_imported_until_it_flies_and_show_round_trips(tmp_path, invoke):
    scenario_file(tmp_path, 'kind = "./evil.py:X"\nstrength = [1, 2]')
    res = invoke("show", "x.toml")
    assert res.exit_code == 0, (res.stderr, res.exception)
    assert not (tmp_path / "EXECUTED").exists()
    assert "# forces[0] (kind = " in res.stdout and "is as given, not validated" in res.stdout
    assert "strength = [1, 2]" in res.stdout
    (tmp_path / "shown.toml").write_text(res.stdout)
    assert scenario.load("shown.toml") == scenario.load("x.toml")
    flown = invoke("run", "x.toml", "--ctrl", "pd", "--no-record", "-q")
    assert flown.exit_code == 2 and (tmp_path / "EXECUTED").exists()
    assert "forces[0].kind" in flown.stderr and "has no X" in flown.stderr


def test_a_user_force_flies_and_its_params_are_validated_when_it_does(tmp_path, invoke):
    s = scenario.load(scenario_file(tmp_path, 'kind = "./push.py:Push"\ngain = 0.25'),
                      ["aero.rotor_drag=false"])
    assert not scenario.is_validated(s.forces[0])
    log = sim.fly(s, "pd")
    np.testing.assert_array_equal(log.ext_force[0], np.full((log.t.size, 3), 0.25))
    # a batch of flights of the same file: one validation, the same push for each
    batch = sim.fly_flights([replace(s, seed=i) for i in range(3)], "pd")
    np.testing.assert_array_equal(batch.ext_force, np.full((3, log.t.size, 3), 0.25))


@pytest.mark.parametrize("entry", ['forces=[{kind="drag", turbulence={sigma_mps=[1, 1, 1]}}]',
                                   'sensors.effects=[{kind="./any.py:Thing"}]'])
def test_an_entry_counts_as_a_random_stream_of_a_sweep(entry):
    """Its code is not read, so it may draw from the seed: a sweep never says that its seeds
    fly identical flights (the drag's turbulence does draw from them)."""
    from quadmfc.studies import sweep

    s = scenario.load("hover", [*HOVER, entry])
    assert sweep.random_streams(s) == [entry.split("=")[0] + "[0]"]
    if "drag" in entry:
        log = sim.fly(s, "pd", n=2, seeds=[0, 1])
        assert not np.array_equal(log.pos[0], log.pos[1])


class _EntryPoint:
    def __init__(self, value, cls):
        self.value, self._cls, self.dist = value, cls, None

    def load(self):
        return self._cls


def test_an_entry_point_kind_flies(tmp_path, monkeypatch):
    """A name registered in the group quadmfc.forces is a kind, loaded only when it flies."""
    from quadmfc import plugins

    namespace: dict = {}
    exec(PLUGIN, namespace)  # the installed package's module, here
    found = {"quadmfc.forces": {"push": _EntryPoint("pushpkg:Push", namespace["Push"])}}
    monkeypatch.setattr(plugins, "entry_points", lambda group: found.get(group, {}))
    s = scenario.load("hover", [*HOVER, "aero.rotor_drag=false",
                                'forces=[{kind="push", gain=0.5}]'])
    assert not scenario.is_validated(s.forces[0])
    log = sim.fly(s, "pd")
    np.testing.assert_array_equal(log.ext_force[0], np.full((log.t.size, 3), 0.5))


BUILD_FAILS = PLUGIN + '''

class Fails(Push):
    def __init__(self, params, setup):
        raise RuntimeError("no wind tunnel")


class Logs(Push):
    from quadmfc.flight.signals import Signal
    SIGNALS = (Signal("pos", "m", "a name the log has already"),)
    def sample(self, t): return {}
'''


@pytest.mark.parametrize("cls, words", [
    ("Fails", "forces[0]: Fails(params, setup) failed: RuntimeError: no wind tunnel"),
    ("Logs", "signal 'pos': declared twice"),
])
def test_a_kind_that_cannot_be_built_or_logged_is_one_line(tmp_path, invoke, monkeypatch, cls,
                                                           words):
    monkeypatch.setenv("QUADMFC_NO_CONTRACT_CHECK", "1")  # the flight's own build, unchecked
    (tmp_path / "push.py").write_text(BUILD_FAILS)
    res = invoke("run", scenario_file(tmp_path, f'kind = "./push.py:{cls}"'), "--ctrl", "pd",
                 "--no-record", "-q")
    assert res.exit_code == 2, (res.stderr, res.exception)
    (line,) = res.stderr.strip().splitlines()
    assert words in line, line


def test_a_library_model_s_signals_are_logged():
    """quadmfc.fly(..., force_models=[obj]): what its class declares is logged from sample."""
    from quadmfc.flight.signals import XYZ, Signal
    from quadmfc.world.forces import Wrench

    class Gusty:
        SIGNALS = (Signal("gusty", "N", "its push", XYZ),)

        def update(self, t, plant):
            return Wrench(np.full((len(plant.qpos), 3), t))

        def sample(self, t):
            return {"gusty": np.full((1, 3), t)}

    log = sim.fly(scenario.load("hover", HOVER), "pd", force_models=[Gusty()])
    np.testing.assert_array_equal(log.gusty[0], np.tile(log.t[:, None], (1, 3)))


WRONG = PLUGIN + '''

class Raises(Push):
    def update(self, t, plant):
        raise ZeroDivisionError("no air")


class Shared(Push):
    def update(self, t, plant):  # each row pushed by the batch's mean velocity: coupled rows
        return Wrench(np.tile(plant.qvel[:, 0:3].mean(axis=0), (len(plant.qvel), 1)))
'''


@pytest.mark.parametrize("cls, words", [
    ("Raises", "forces[0]: fails the force model contract: force model "),
    ("Shared", "batch: wrench of flight 0 differs from the same flight alone"),
])
def test_a_user_kind_that_breaks_the_contract_is_refused_before_it_flies(tmp_path, invoke, cls,
                                                                        words):
    (tmp_path / "push.py").write_text(WRONG)
    res = invoke("run", scenario_file(tmp_path, f'kind = "./push.py:{cls}"'), "--ctrl", "pd",
                 "--json", "r.json", "--no-record", "-q")
    assert res.exit_code == 2, (res.stderr, res.exception)
    (line,) = res.stderr.strip().splitlines()
    assert words in line and "QUADMFC_NO_CONTRACT_CHECK=1" in line, line
    assert not (tmp_path / "r.json").exists()


def test_entries_with_tables_of_their_own_print_and_load_back(tmp_path):
    """An entry's sub-tables and arrays ([forces.turbulence], [[forces.gust]]) are written
    under its [[forces]] header, as TOML reads them back."""
    s = scenario.load("hover", [
        'sensors.effects=[{kind="position_channels", position={std_m=0.1}}]',
        'forces=[{kind="drag", turbulence={sigma_mps=[1, 1, 1]}, gust=[{start_s=1}]}, '
        '{kind="pulse", force_n=[1, 0, 0]}]'])
    text = scenario.dump(s)
    assert "[[forces]]\nkind = \"drag\"" in text and "\n[forces.turbulence]\n" in text
    assert "\n[[forces.gust]]\n" in text and "\n[sensors.effects.position]\n" in text
    (tmp_path / "d.toml").write_text(text)
    assert scenario.load(str(tmp_path / "d.toml")) == s
