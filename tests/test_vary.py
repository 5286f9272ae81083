"""One way to vary a flight: ``fly(..., vary={KEY: [one value per flight]})`` flies one batch
(one ``mujoco.batch.Batch``) whose every flight equals the same flight alone, bit for bit, for
wind, gusts, turbulence, drag, sensors, rotors and faults, payload and gains; the wind's offset
per flight against the closed form; hostile ``vary`` refused in one ConfigError naming the
key; a drag model from Python replaces the scenario's (no double drag); the sweep groups a
wind grid into one batch by the same rule."""

import numpy as np
import pytest
from conftest import HOVER_START, K_F, MASS_KG, G

import quadmfc
from quadmfc import scenario
from quadmfc.flight import plant as plant_mod
from quadmfc.flight import population, sim
from quadmfc.outputs import metrics
from quadmfc.schema import ConfigError
from quadmfc.studies import sweep
from quadmfc.world.forces import aero

C_D = 8.06428e-5  # RotorS rotor_drag_coefficient, N s^2/m
W_HOVER = float(np.sqrt(MASS_KG * G / 4 / K_F))  # 453.2 rad/s
FAULT = "motor_fault=[{rotor = 0, start_s = 0.2, effectiveness = 1.0}]"
GUST = "wind.gust=[{start_s = 0.1, duration_s = 0.3, peak_mps = [1, 0, 0]}]"

# each key's value for flights 0, 1, 2 (flight 0 the scenario's own: a stage some flights need
# and others do not must leave the others as they are alone)
VARIED = {
    "wind.steady_mps": [[0.0, 0.0, 0.0], [1.5, 0.0, 0.0], [0.0, -2.0, 0.5]],
    "wind.gust[0].start_s": [0.1, 0.15, 0.2],
    "wind.gust[0].duration_s": [0.3, 0.2, 0.4],
    "wind.gust[0].peak_mps": [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [-1.0, 0.0, 1.0]],
    "wind.turbulence.sigma_mps": [[0.0, 0.0, 0.0], [0.5, 0.3, 0.2], [1.0, 1.0, 0.5]],
    "aero.rotor_drag_ns2pm": [C_D, 2 * C_D, 0.0],
    "aero.body_drag_linear_nspm": [0.0, 0.05, 0.1],
    "sensors.position.std_m": [0.0, 0.01, 0.02],
    "sensors.velocity.delay_s": [0.0, 0.02, 0.05],
    "sensors.attitude.std_rad": [0.0, 0.002, 0.0],
    "sensors.rates.bias_radps": [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.0, -0.02]],
    "noise.accel_std_mps2": [0.0, 0.1, 0.0],
    "motor_fault[0].effectiveness": [1.0, 0.8, 0.6],
    "motor_fault[0].start_s": [0.2, 0.3, 0.25],
    "actuators.tau_up_scale": [1.0, 1.5, 0.7],
    "payload.mass_kg": [0.0, 0.1, 0.05],
    "limits.nominal_mass_kg": [MASS_KG, 0.8, 0.7],
    "controller.pd.kp": [[1.5, 1.5, 3.0], [2.0, 2.0, 4.0], [1.0, 1.2, 3.0]],
    "seed": [0, 7, 11],
}


def base(duration_s: float = 0.6, extra: tuple[str, ...] = ()) -> scenario.Scenario:
    return scenario.load("hover", [*HOVER_START, f"duration_s={duration_s}", FAULT, GUST,
                                   *extra])


def alone(s: scenario.Scenario, values: dict, i: int) -> quadmfc.FlightLog:
    """Flight i flown alone, its scenario made as a file's (``--set``), not by ``vary``."""
    sets = [f"{k}={_toml(v[i])}" for k, v in values.items()]
    return sim.fly(scenario.parse(scenario.dump(s).encode(), scenario.resolve_path("hover"),
                                  sets), "pd")


def _toml(v) -> str:
    return f"[{', '.join(repr(float(x)) for x in v)}]" if isinstance(v, list) else repr(v)


def assert_same_flights(batch: quadmfc.FlightLog, logs: list[quadmfc.FlightLog]) -> None:
    for i, one in enumerate(logs):
        assert batch.status[i] == one.status[0]
        for sig in batch.signals:
            a, b = batch.data[sig.name], one.data[sig.name]
            np.testing.assert_array_equal(a if sig.shared else a[i],
                                          b if sig.shared else b[0], err_msg=f"{sig.name}[{i}]")


@pytest.fixture(scope="module")
def everything():
    """One batch of 3 varying every kind of per-flight key at once, and how many Batches it
    made."""
    made = []
    real = plant_mod.mjbatch.Batch

    def counting(*args, **kwargs):
        made.append(args[1])
        return real(*args, **kwargs)

    mp = pytest.MonkeyPatch()
    mp.setattr(plant_mod.mjbatch, "Batch", counting)
    try:
        log = sim.fly(base(), "pd", n=3, vary=VARIED)
    finally:
        mp.undo()
    return log, made


def test_a_vary_is_one_batch_of_n(everything):
    _, made = everything
    assert made == [3]


def test_every_key_varied_in_one_batch_equals_each_flight_alone(everything):
    log, _ = everything
    assert [f.wind.gust[0].start_s for f in log.flights] == VARIED["wind.gust[0].start_s"]
    assert log.flights[1].controller["pd"].params.kp == (2.0, 2.0, 4.0)
    assert_same_flights(log, [alone(base(), VARIED, i) for i in range(3)])
    # the rotor fault is one event per flight, at its own start
    starts = sorted((e.flight, e.t_s) for e in log.events if e.kind == "motor_fault")
    assert starts == [(0, 0.2), (1, 0.3), (2, 0.25)]


WINDS = {"wind.steady_mps": [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, -3.0, 0.0]]}
STILL = ("motor_fault=[]", "wind.gust=[]")


def test_steady_wind_vary_in_one_batch_equals_each_flight_alone():
    s = base(0.5, STILL)
    log = sim.fly(s, "pd", n=3, vary=WINDS)
    assert_same_flights(log, [alone(s, WINDS, i) for i in range(3)])


def test_steady_wind_vary_sits_downwind_by_the_closed_form_per_flight():
    """Each PD offset is the drag over the stiffness: x_ss = 4 c_d w_hover w / (m k_p) per
    axis (kp 6, kd 5: poles -2 and -3, settled within 4 s; tests/test_aero.py has it for one
    flight at kp 1.5)."""
    stiff = ("controller.pd.kp=[6.0, 6.0, 6.0]", "controller.pd.kd=[5.0, 5.0, 5.0]")
    log = sim.fly(base(4.0, (*STILL, *stiff)), "pd", n=3, vary=WINDS)
    for i, w in enumerate(WINDS["wind.steady_mps"]):
        closed = 4 * C_D * W_HOVER * np.array(w[:2]) / (MASS_KG * 6.0)
        ss = metrics.compute(log, i)["steady_state_error"]
        along = int(np.argmax(np.abs(closed)))  # downwind: the closed form within 1 %
        assert ss["xy"[along]] == pytest.approx(closed[along], rel=0.01)
        # across it only what the rolling moment's tilt turns aside, under 1 % of it
        assert abs(ss["xy"[1 - along]]) < 0.01 * abs(closed[along])


def test_seeds_and_payload_shorthands_are_vary_entries():
    s = base(0.3)
    short = sim.fly(s, "pd", n=2, seeds=[3, 4], payload_mass_kg=[0.0, 0.1])
    long = sim.fly(s, "pd", n=2, vary={"seed": [3, 4], "payload.mass_kg": [0.0, 0.1]})
    assert_same_flights(short, [long.flight(0), long.flight(1)])
    # numpy values are numbers like any other
    arrays = sim.fly(s, "pd", n=2, seeds=np.array([3, 4]),
                     vary={"payload.mass_kg": np.array([0.0, 0.1])})
    assert_same_flights(arrays, [long.flight(0), long.flight(1)])
    with pytest.raises(ConfigError, match="seeds.*both"):
        sim.fly(s, "pd", n=2, seeds=[3, 4], vary={"seed": [1, 2]})


@pytest.mark.parametrize(("vary", "key", "why"), [
    ({"wind.stedy_mps": [[0, 0, 0]]}, "wind.stedy_mps", "not a key"),
    ({"rates.physics_hz": [1000]}, "rates.physics_hz", "cannot differ within one batch"),
    ({"duration_s": [1.0]}, "duration_s", "quadmfc sweep"),
    ({"aero.rotor_drag": [False]}, "aero.rotor_drag", "switches a stage"),
    ({"controller.ipd.estimator": ["accelerometer"]}, "controller.ipd.estimator", "a kind"),
    ({"motor_fault[3].effectiveness": [0.5]}, "motor_fault[3].effectiveness", "1 [[motor_fault]]"),
    ({"wind.gust": [[]]}, "wind.gust", "array of tables"),
    ({"wind.steady_mps": [[0, 0, 0], [1, 0, 0]]}, "wind.steady_mps", "one per flight: n = 1"),
    ({"wind.steady_mps": "[1, 0, 0]"}, "wind.steady_mps", "one value per flight"),
    ({"aero.rotor_drag_ns2pm": [float("nan")]}, "aero.rotor_drag_ns2pm", "finite"),
    ({"payload.mass_kg": ["heavy"]}, "payload.mass_kg", "expected a number"),
    ({"motor_fault[0].effectiveness": [1.5]}, "motor_fault[0].effectiveness", "[0, 1]"),
    ({"sensors.velocity.delay_s": [0.015]}, "sensors.velocity.delay_s", "multiple of"),
    ({"seed": [-1]}, "seed", "[0, 2^63"),
    ({"controller.pd.kp": [[float("nan"), 1.0, 1.0]]}, "controller.pd.kp", "finite"),
    ({"controller.pd.kp": [[1.0, 1.0]]}, "controller.pd.kp", "3 numbers"),
    ({"wind.turbulence.sigma_mps": [[-1.0, 0.0, 0.0]]}, "wind.turbulence.sigma_mps", ">= 0"),
    ({"payload.mass_kg": [1e9]}, "payload.mass_kg", "at most 10x"),
    ({"wind.steady_mps": [[float("inf"), 0, 0]]}, "wind.steady_mps", "finite"),
    ({3: [1]}, "3", "dotted key"),
])
def test_hostile_vary_is_one_config_error_naming_the_key(vary, key, why):
    with pytest.raises(ConfigError) as err:
        sim.fly(base(0.1), "pd", vary=vary)
    text = str(err.value)
    assert "\n" not in text and key in text and why in text, text


def test_vary_not_a_dict_is_refused():
    with pytest.raises(ConfigError, match="vary.*expected a dict"):
        sim.fly(base(0.1), "pd", vary=[("seed", [1])])


def test_fly_flights_refuses_flights_that_cannot_share_a_batch():
    s = base(0.1)
    other = scenario.load("hover", [*HOVER_START, "duration_s=0.2", FAULT, GUST])
    with pytest.raises(ConfigError, match="fly_flights: flights.*per-flight keys"):
        sim.fly_flights([s, other], "pd")


def test_a_drag_model_from_python_replaces_the_scenario_s():
    """The scenario's own drag given from Python is the same flight (not twice the drag); added
    instead (replace_forces=False), the first period's drag at hover is twice the closed form
    4 c_d w_hover w."""
    s = base(0.3, ("wind.steady_mps=[2.0, 0.0, 0.0]", "motor_fault=[]", "wind.gust=[]"))
    own = sim.fly(s, "pd")
    given = sim.fly(s, "pd", force_models=[aero.from_scenario([s])])
    assert_same_flights(given, [own])
    closed = 4 * C_D * W_HOVER * 2.0
    assert own.data["ext_force"][0, 0, 0] == pytest.approx(closed, rel=2e-3)
    doubled = sim.fly(s, "pd", force_models=[aero.from_scenario([s])], replace_forces=False)
    assert doubled.data["ext_force"][0, 0, 0] == pytest.approx(2 * closed, rel=2e-3)


def test_the_rule_is_one_the_sweep_groups_a_wind_grid_in_one_batch():
    d = sweep.Definition(scenario="hover", scenario_text=scenario.resolve_path(
        "hover").read_text(), sets=(), controllers=("pd",),
        axes=(sweep.parse_grid("wind.steady_mps=[[0, 0, 0], [1, 0, 0], [2, 0, 0]]"),
              sweep.parse_grid("aero.rotor_drag=[true, false]")))
    chunks = sweep.chunks(d, 1 << 40)
    # a switch is structure; the wind is not: two batches of three winds
    assert [(c.group, len(c.flights)) for c in chunks] == [(0, 3), (1, 3)]
    s = base(0.1)
    assert population.why_shared(s, "wind.steady_mps") is None
    assert population.why_shared(s, "rates.position_hz") is not None
