"""The iPD's stability map (issue 9): the sampled closed loop of quadmfc.studies.stability against
the notes' bounds, against Jury's closed form, and against flights."""

import numpy as np
import pytest

from quadmfc.studies import stability as st

A_Z = 1.0 / st.MASS_KG
RATES = (50, 100, 250)  # divisors of the 500 Hz attitude loop
H = 1.0 / np.array(RATES)


@pytest.mark.parametrize("gains,a", [(st.GAINS_Z, A_Z), (st.GAINS_XY, 1.0)])
def test_lag_free_loop_has_the_closed_form_bounds(gains, a):
    kp, kd, _ = gains
    axis = st.Axis(a) if a != 1.0 else st.xy_axis(None, None, physics_dt=None)
    lo, hi = st.lambda_bounds(axis, kp, kd, H)
    exact_lo, exact_hi = st.lag_free_bounds(H, kp, kd, a)
    np.testing.assert_allclose(lo, exact_lo, rtol=1e-9)
    np.testing.assert_allclose(hi, exact_hi, rtol=1e-9)
    # on either side of the bounds, rho crosses 1
    for bound in (exact_lo, exact_hi):
        rho = st.spectral_radius(axis, kp, kd, bound[:, None] * [0.999, 1.001], H[:, None])
        assert ((rho[:, 0] < 1) != (rho[:, 1] < 1)).all()


def test_closed_form_tends_to_the_notes_bounds():
    """h k_p / (k_d + h k_p / 2) < r < 4 / (2 + h k_d) is h k_p / k_d < r < 2 to first order."""
    kp, kd, _ = st.GAINS_Z
    h = np.array([1e-3, 1e-4, 1e-5])
    lo, hi = st.lag_free_bounds(h, kp, kd, A_Z)
    notes_lo, notes_hi = st.notes_bounds(h, kp, kd, A_Z)
    np.testing.assert_allclose(lo / notes_lo - 1, h * kd / 2, rtol=1e-9)
    np.testing.assert_allclose(1 - notes_hi / hi, h * kp / (2 * kd + h * kp), rtol=1e-9)
    # the notes' example: at h = 0.01 s the lag-free z loop needs lambda_z > 0.714
    assert st.lag_free_bounds(0.01, kp, kd, A_Z)[0] == pytest.approx(0.7144, abs=1e-4)


def test_discretisations_agree():
    """The exact zero-order hold (matrix exponential) and MuJoCo's 1 ms steps composed agree
    without the lag (MuJoCo applies ctrl at once) up to the Euler error; the lag's closed form
    matches the exponential."""
    h, tau = 0.01, st.TAU_MEAN_S
    phi, gamma = st.z_axis(tau, physics_dt=None).sampled(np.array(h))
    alpha = np.exp(-h / tau)
    np.testing.assert_allclose(phi[2, 2], alpha, rtol=1e-13)
    np.testing.assert_allclose(phi[1, 2], A_Z * tau * (1 - alpha), rtol=1e-12)
    np.testing.assert_allclose(gamma[1, 0], A_Z * (h - tau * (1 - alpha)), rtol=1e-12)
    np.testing.assert_allclose(
        gamma[0, 0], A_Z * (h**2 / 2 - tau * (h - tau * (1 - alpha))), rtol=1e-12)
    kp, kd, _ = st.GAINS_Z
    lo_cont = st.lambda_bounds(st.z_axis(None, physics_dt=None), kp, kd, H)[0]
    lo_steps = st.lambda_bounds(st.z_axis(None), kp, kd, H)[0]
    np.testing.assert_allclose(lo_steps, lo_cont, rtol=1e-4)


def test_the_lagged_prediction_lies_inside_the_lag_free_one_except_at_low_rates():
    """The motor lag narrows the stable range on top (lambda_max) at every rate, and at the
    bottom (lambda_min) from 100 Hz on; at 50 Hz it widens the bottom: the lag filters the
    alternating command that destabilises the lag-free loop."""
    for gains, a, axis in ((st.GAINS_Z, A_Z, st.z_axis()), (st.GAINS_XY, 1.0, st.xy_axis())):
        kp, kd, _ = gains
        lo, hi = st.lambda_bounds(axis, kp, kd, H)
        free_lo, free_hi = st.lag_free_bounds(H, kp, kd, a)
        assert (hi < free_hi).all()
        assert (lo[1:] > free_lo[1:]).all()
    kp, kd, _ = st.GAINS_Z
    lo, _ = st.lambda_bounds(st.z_axis(), kp, kd, H)
    assert lo[0] < st.lag_free_bounds(H[0], kp, kd, A_Z)[0]
    # the measured range a / lambda of about 1.75-1.94 at 100 Hz: inside r < 2
    assert 1.75 < A_Z / lo[1] < 1.94


def test_equivalent_lag_is_about_the_mean():
    tau = st.equivalent_tau(H)
    np.testing.assert_allclose(tau, st.TAU_MEAN_S, rtol=0.02)
    assert st.equivalent_tau(1e-6) == pytest.approx(st.TAU_MEAN_S, rel=1e-6)


RESOLUTION = 0.005  # the flown lambdas' spacing, relative
TOLERANCE = 0.03  # measured against predicted lambda_min, relative


@pytest.mark.parametrize("rate", RATES)
def test_flown_boundary_on_z_matches_the_prediction(rate):
    """One batch of 41 lambdas within +-10 % of the prediction (spacing 0.5 %), 5 s each from
    hover with a 5 cm step: the smallest lambda_z above which every flight is stable lies
    within 3 % of the predicted lambda_min (mean lag, MuJoCo's step). The continuous model
    (no physics step) would miss at 250 Hz by about 20 %."""
    kp, kd, _ = st.GAINS_Z
    predicted = st.lambda_bounds(st.z_axis(), kp, kd, 1.0 / rate)[0][0]
    lams = predicted * (1 + RESOLUTION * np.arange(-20, 21))
    stable, _ = st.fly_lambdas("z", rate, lams)
    assert not stable[0] and stable[-1]
    measured = st.measured_lambda_min(stable, lams)
    assert measured == pytest.approx(predicted, rel=TOLERANCE)
