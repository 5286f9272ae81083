"""The fidelity items against their sources: MIL-HDBK-1797's low-altitude Dryden model,
Cheeseman-Bennett's ground effect, and the attitude rate limit's part in the iPD's limit
cycle (period 4 x tilt limit / rate limit)."""

import math
import re
import subprocess
import sys
import types
import warnings

import numpy as np
import pytest
from scenario_errors import assert_names_key

import quadmfc
from quadmfc.flight.vehicle import G, default
from quadmfc.studies.sweep.planning import random_streams
from quadmfc.world.forces import ground, wind

FT, KT = 0.3048, 1852 / 3600


def handbook(w20_kt: float, h_ft: float):
    """MIL-HDBK-1797 low altitude, written out in its own units (ft, ft/s)."""
    w20 = w20_kt * KT / FT  # ft/s
    sigma_w = 0.1 * w20
    sigma_u = sigma_w / (0.177 + 0.000823 * h_ft) ** 0.4
    length_u = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2
    return (np.array([sigma_u, sigma_u, sigma_w]) * FT,
            np.array([length_u, length_u, h_ft]) * FT)


@pytest.mark.parametrize("h_ft", [50.0, 500.0])
@pytest.mark.parametrize("severity, kt", [("light", 15), ("moderate", 30), ("severe", 45)])
def test_dryden_sigmas_and_scale_lengths_are_the_handbook_s(h_ft, severity, kt):
    tb = wind.Turbulence(severity=severity, altitude_m=h_ft * FT)
    sigma, scale = tb.resolved()
    want_sigma, want_scale = handbook(kt, h_ft)
    np.testing.assert_allclose(sigma, want_sigma, rtol=1e-12)
    np.testing.assert_allclose(scale, want_scale, rtol=1e-12)


def test_the_handbook_s_anchors():
    # light: sigma_w = 0.1 W20 = 0.77 m/s; at 1000 ft the forms are isotropic, L = h
    sigma, _ = wind.Turbulence(severity="light").resolved()
    assert abs(sigma[2] - 0.7717) < 1e-4
    sigma, scale = wind.Turbulence(w20_mps=10.0, altitude_m=1000 * FT).resolved()
    np.testing.assert_allclose(sigma, 1.0, rtol=1e-12)
    np.testing.assert_allclose(scale, 1000 * FT, rtol=1e-12)


def test_below_10_ft_the_model_is_evaluated_at_10_ft_and_says_so(tmp_path):
    f = tmp_path / "low.toml"
    f.write_text('[wind.turbulence]\nseverity = "light"\naltitude_m = 1.0\n')
    with pytest.warns(wind.TurbulenceFloorWarning, match="altitude_m: 1 m is below"):
        s = quadmfc.load(str(f))
    at_floor = wind.Turbulence(severity="light", altitude_m=10 * FT)
    assert s.wind.turbulence.resolved() == at_floor.resolved()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        at_floor.problem()  # at the floor: no warning


@pytest.mark.parametrize("table, key", [
    ('severity = "light"\nw20_mps = 5.0', "wind.turbulence.w20_mps"),
    ('severity = "light"\nsigma_mps = [0.1, 0.1, 0.1]', "wind.turbulence.sigma_mps"),
    ('w20_mps = 5.0\nscale_m = [1.0, 1.0, 1.0]\naltitude_m = 5.0', "wind.turbulence.scale_m"),
    ('severity = "heavy"', "wind.turbulence.severity"),
    ("altitude_m = 0", "wind.turbulence.altitude_m"),
    ("altitude_m = 1e4", "wind.turbulence.altitude_m"),
    ("w20_mps = -1", "wind.turbulence.w20_mps"),
    ("w20_mps = nan", "wind.turbulence.w20_mps"),
])
def test_contradictory_or_impossible_turbulence_is_one_line_naming_the_key(tmp_path, table, key):
    assert_names_key(tmp_path, f"[wind.turbulence]\n{table}\n", key)


def test_the_bundled_wind_states_its_sigmas_and_a_severity_is_a_random_stream():
    s = quadmfc.load("wind")
    tb = s.wind.turbulence
    assert tb.severity == "" and tb.resolved() == ((0.3, 0.3, 0.15), (7.84, 7.84, 1.0))
    light = quadmfc.load("wind", ["wind.turbulence.sigma_mps=[0, 0, 0]",
                                  "wind.turbulence.severity=\"light\"",
                                  "wind.turbulence.scale_m=[7.84, 7.84, 1.0]",
                                  "wind.turbulence.altitude_m=3.048"])
    assert light.wind.moves_air and random_streams(light) == ["wind.turbulence.severity"]
    field = wind.field_from_scenario([light])
    np.testing.assert_allclose(field.turbulence.sigma[0], handbook(15, 10.0)[0], rtol=1e-12)


# -- ground effect --------------------------------------------------------------------------------

@pytest.mark.parametrize("z", [0.15, 0.3])
def test_the_ground_effect_force_is_cheeseman_bennett_s(z):
    v = default()
    r = v.visual.rotor_radius_m
    lift = ground.GroundLift(v.geometry.positions_m, r, 0.5)
    thrust = np.array([[1.0, 2.0, 1.0, 2.0]])
    level = types.SimpleNamespace(qpos=np.array([[0.3, -0.2, z, 1.0, 0, 0, 0]]), act=thrust)
    w = lift.update(0.0, level)
    k = 1 / (1 - (r / (4 * z)) ** 2)
    np.testing.assert_allclose(w.force, [[0.0, 0.0, (k - 1) * thrust.sum()]], atol=1e-15)
    np.testing.assert_allclose(w.torque[0, 2], 0.0, atol=1e-15)
    # rolled by 0.2 rad, the +y rotor is higher and the -y rotor lower, nearer the floor: it
    # lifts more, and the moment about x, arm (k(z_1) - k(z_3)) x 1 N, levels the vehicle
    c, s = math.cos(0.1), math.sin(0.1)
    rolled = types.SimpleNamespace(qpos=np.array([[0, 0, z, c, s, 0, 0]]), act=np.ones((1, 4)))
    w = lift.update(0.0, rolled)
    arm = v.geometry.positions_m[1, 1]
    z1, z3 = z + arm * math.sin(0.2), z - arm * math.sin(0.2)
    gain = lambda h: 1 / (1 - (r / (4 * h)) ** 2)  # noqa: E731
    assert w.torque[0, 0] == pytest.approx(arm * (gain(z1) - gain(z3)), rel=1e-12)
    assert w.torque[0, 0] < 0


def test_the_ground_effect_is_off_by_default_and_capped_near_the_floor():
    assert not quadmfc.load("hover").ground_effect.enabled
    assert ground.from_scenario([quadmfc.load("hover")]) is None
    assert ground.gain(0.0, 0.1) == ground.gain(0.05, 0.1) == pytest.approx(4 / 3)


@pytest.mark.parametrize("z", [0.15, 0.3])
def test_hovering_in_ground_effect_needs_m_g_over_the_gain(z):
    """A hovering vehicle's rotors carry m g / k(z): INDI, which holds the height exactly."""
    s = quadmfc.load("hover", [f"start.position_m=[0, 0, {z}]", "start.on_floor=false",
                               f"reference.target_m=[0, 0, {z}]", "disturbance=[]",
                               "duration_s=3", "ground_effect.enabled=true"])
    log = quadmfc.fly(s, "indi")
    d = log.data
    height = d["pos"][0, -50:, 2].mean()
    k = ground.gain(height, default().visual.rotor_radius_m)
    thrust = d["rotor_thrust"][0, -50:].sum(axis=1).mean()
    assert abs(height - z) < 1e-3 and k > 1.005
    assert thrust * k == pytest.approx(default().mass_kg * G, rel=1e-4)


# -- the rate limit in the iPD's limit cycle ------------------------------------------------------

@pytest.mark.parametrize("tilt_deg, rate_dps", [(30, 180), (45, 180)])
def test_the_ipd_limit_cycle_period_is_4_tilt_over_rate(tilt_deg, rate_dps):
    s = quadmfc.load("setpoint", [f"limits.tilt_max_deg={tilt_deg}",
                                  f"attitude.max_rate_dps={rate_dps}", "duration_s=8"])
    status = quadmfc.fly(s, "ipd").status[0]
    assert status.code == "oscillating", status.message
    hz = float(re.search(r"roll command (\d+\.\d+) Hz", status.message).group(1))
    # the roll ramps at the rate limit between the two tilt limits: 4 tilt / rate a period
    assert hz == pytest.approx(rate_dps / (4 * tilt_deg), rel=0.05)


def test_the_command_line_refuses_sigmas_with_a_severity_in_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "quadmfc", "run", "wind", "--set",
                           'wind.turbulence.severity="light"'], capture_output=True, text=True,
                          cwd=tmp_path, timeout=60)
    assert proc.returncode == 2 and list(tmp_path.iterdir()) == []
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "wind.turbulence.sigma_mps" in lines[0]


def test_a_flight_in_ground_effect_in_a_batch_is_the_same_flight_alone():
    s = quadmfc.load("hover", ["duration_s=0.5", "ground_effect.enabled=true"])
    masses = [0.0, 0.1, 0.05]
    batch = quadmfc.fly(s, "pd", n=3, payload_mass_kg=masses)
    alone = quadmfc.fly(s, "pd", n=1, payload_mass_kg=[0.05])
    np.testing.assert_array_equal(batch.data["pos"][2], alone.data["pos"][0])
    assert not np.array_equal(batch.data["pos"][0], batch.data["pos"][1])
