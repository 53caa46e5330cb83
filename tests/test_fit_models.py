"""Weighted fits, the force-balance alternative, the model comparison and the seed comparison,
on synthetic data with known coefficients and known noise."""

import math

import numpy as np
import pytest
from scipy import stats

from fits.compare import compare_models, compare_with_seed, estimate
from fits.fit import (SEED_EXPONENTS, SEED_POINT, SEED_PREFACTOR, fit_force_balance,
                      fit_power_law)

# the grid: theta 10..80 deg x the five Bond numbers
THETA, BOND = (g.ravel() for g in np.meshgrid(np.arange(10.0, 81.0, 10.0),
                                               [0.0002, 0.001, 0.0044, 0.01, 0.0218]))
DRAWS = 300


def law(A, a, b):
    return A * np.cos(np.deg2rad(THETA)) ** a * BOND ** b


def noisy(v0, rel_sigma, rng):
    """Log-normal noise: log V has standard deviation rel_sigma (exactly the fits' model)."""
    v = v0 * np.exp(rel_sigma * rng.standard_normal(v0.size))
    return v, rel_sigma * v  # sigma_V / V = rel_sigma, as a solver would state it


def binomial_band(p, n=DRAWS, k=3.0):
    """Counts within k standard deviations of n p (so a miscalibrated rate fails either way)."""
    sd = math.sqrt(n * p * (1 - p))
    return n * p - k * sd, n * p + k * sd


def heteroscedastic(rng):
    # uncertainties spread over a decade, as detachment points of different difficulty are
    return rng.uniform(0.003, 0.03, THETA.size)


def test_weighted_exact_data_give_the_coefficients():
    v0 = law(7.98, 0.442, -1.129)
    sigma = np.random.default_rng(3).uniform(1e-3, 1e-1, v0.size) * v0
    fit = fit_power_law(THETA, BOND, v0, sigma)
    assert fit.weighted and fit.dof == THETA.size - 3
    assert fit.A == pytest.approx(7.98, rel=1e-11)
    assert fit.a == pytest.approx(0.442, abs=1e-11) and fit.b == pytest.approx(-1.129, abs=1e-11)
    assert np.abs(fit.residuals).max() < 1e-11


@pytest.mark.parametrize("absolute_sigma", [False, True])
def test_weighted_intervals_cover_the_truth_at_their_level(absolute_sigma):
    rng = np.random.default_rng(11)
    truth = {"A": 7.98, "a": 0.442, "b": -1.129}
    rel = heteroscedastic(rng)
    covered = {k: 0 for k in truth}
    for _ in range(DRAWS):
        v, sigma = noisy(law(**truth), rel, rng)
        ci = fit_power_law(THETA, BOND, v, sigma, absolute_sigma=absolute_sigma).interval(0.95)
        for k in truth:
            covered[k] += ci[k][0] <= truth[k] <= ci[k][1]
    lo, hi = binomial_band(0.95)
    assert all(lo <= c <= hi for c in covered.values()), covered


def test_stated_errors_are_the_spread_and_weights_reduce_it():
    rng = np.random.default_rng(5)
    rel = heteroscedastic(rng)
    b_w, b_u, se_w = [], [], []
    for _ in range(DRAWS):
        v, sigma = noisy(law(7.98, 0.442, -1.129), rel, rng)
        weighted = fit_power_law(THETA, BOND, v, sigma, absolute_sigma=True)
        b_w.append(weighted.b)
        se_w.append(weighted.stderr["b"])
        b_u.append(fit_power_law(THETA, BOND, v).b)
    # the sample sd of 300 draws is itself uncertain by 1/sqrt(2 x 299) = 4 %: allow 3.5 sigma
    assert np.std(b_w, ddof=1) / np.mean(se_w) == pytest.approx(1.0, abs=0.14)
    # inverse-variance weights give the smallest variance (Gauss-Markov); with sigmas over a
    # decade the unweighted fit is clearly worse
    assert np.std(b_w, ddof=1) < 0.9 * np.std(b_u, ddof=1)


def test_force_balance_fit_holds_b_at_minus_one():
    v0 = law(12.0, 0.3, -1.0)
    fit = fit_force_balance(THETA, BOND, v0, 0.01 * v0)
    assert fit.fixed == ("b",) and fit.b == -1.0 and fit.stderr["b"] == 0.0
    assert fit.A == pytest.approx(12.0, rel=1e-11) and fit.a == pytest.approx(0.3, abs=1e-11)
    assert fit.interval()["b"] == (-1.0, -1.0)
    assert fit.dof == THETA.size - 2


def f_test_rejections(truth, rel, rng, alpha=0.05):
    rejected, aic_full, bic_full = 0, 0, 0
    for _ in range(DRAWS):
        v, sigma = noisy(law(**truth), rel, rng)
        c = compare_models(fit_power_law(THETA, BOND, v, sigma),
                           fit_force_balance(THETA, BOND, v, sigma), alpha=alpha)
        rejected += c.preferred == "full"
        aic_full += c.aic["restricted"] > c.aic["full"]
        bic_full += c.bic["restricted"] > c.bic["full"]
    return rejected, aic_full, bic_full


def test_f_test_rejects_b_minus_one_at_its_level_when_it_is_true():
    rng = np.random.default_rng(21)
    rejected, aic_full, bic_full = f_test_rejections({"A": 12.0, "a": 0.3, "b": -1.0},
                                                     heteroscedastic(rng), rng)
    lo, hi = binomial_band(0.05)
    assert lo <= rejected <= hi, rejected
    # AIC/BIC pick the free exponent when n log(chi2_r / chi2_f) exceeds 2 (AIC) or log n
    # (BIC), i.e. when F > dof (exp(c / n) - 1): their error rates follow from F(1, dof)
    n = THETA.size
    dof = n - 3
    for count, c in ((aic_full, 2.0), (bic_full, math.log(n))):
        p = stats.f.sf(dof * math.expm1(c / n), 1, dof)
        lo, hi = binomial_band(p)
        assert lo <= count <= hi, (count, p)


def test_f_test_rejects_b_minus_one_when_the_seed_exponent_is_true():
    rng = np.random.default_rng(22)
    rel = 5 * heteroscedastic(rng)  # up to 15 % noise: the seed's points differ less than that
    rejected, aic_full, bic_full = f_test_rejections({"A": 7.98, "a": 0.442, "b": -1.129},
                                                     rel, rng)
    assert rejected == aic_full == bic_full == DRAWS


def test_verdicts_name_the_supported_model():
    rng = np.random.default_rng(1)
    rel = heteroscedastic(rng)
    v, s = noisy(law(7.98, 0.442, -1.129), rel, rng)
    c = compare_models(fit_power_law(THETA, BOND, v, s), fit_force_balance(THETA, BOND, v, s))
    assert c.verdict.startswith("The data reject the force balance")
    v, s = noisy(law(12.0, 0.3, -1.0), rel, rng)
    c = compare_models(fit_power_law(THETA, BOND, v, s), fit_force_balance(THETA, BOND, v, s))
    if c.p_value >= 0.05:  # true for this draw; the rate is tested above
        assert c.verdict.startswith("The data are consistent with the force balance")


def test_misfit_beyond_the_stated_uncertainties_is_said():
    rng = np.random.default_rng(2)
    v, _ = noisy(law(7.98, 0.442, -1.129), 0.05, rng)
    sigma = 0.001 * v  # stated 0.1 %, scattered 5 %
    c = compare_models(fit_power_law(THETA, BOND, v, sigma),
                       fit_force_balance(THETA, BOND, v, sigma))
    assert "misses the data by more than their numerical error" in c.verdict
    good = compare_models(fit_power_law(THETA, BOND, v, 0.05 * v),
                          fit_force_balance(THETA, BOND, v, 0.05 * v))
    assert "misses the data" not in good.verdict


def test_seed_comparison_says_inside_or_outside():
    rng = np.random.default_rng(4)
    rel = heteroscedastic(rng)
    covered_point = 0
    for _ in range(DRAWS):
        v, s = noisy(law(SEED_PREFACTOR, **SEED_EXPONENTS), rel, rng)
        covered_point += compare_with_seed(fit_power_law(THETA, BOND, v, s)).point["inside"]
    lo, hi = binomial_band(0.95)
    assert lo <= covered_point <= hi  # the prediction interval at the seed point is calibrated

    v, s = noisy(law(12.0, 0.3, -1.0), 0.001, rng)
    far = compare_with_seed(fit_power_law(THETA, BOND, v, s))
    assert far.exponents["a"]["inside"] is False and far.exponents["b"]["inside"] is False
    assert "0.442, lies outside" in far.verdict and "-1.129, lies outside" in far.verdict
    assert far.point["force_balance"] == pytest.approx(4 * math.pi / SEED_POINT["bond"])
    held = compare_with_seed(fit_force_balance(THETA, BOND, v, s))
    assert held.exponents["b"]["inside"] is None and "held at -1" in held.verdict

    exact = compare_with_seed(fit_power_law(THETA, BOND, law(SEED_PREFACTOR, **SEED_EXPONENTS),
                                            np.full(THETA.size, 1.0)))
    assert exact.point["fit"] == pytest.approx(SEED_POINT["volume"], rel=1e-10)
    assert "0.442, lies inside" in exact.verdict and not exact.point["extrapolated"]


def test_estimate_shows_the_digits_the_interval_needs():
    # two significant digits of the half-width
    assert estimate(-1.12942, -1.1314, -1.1274) == "-1.1294 [-1.1314, -1.1274]"
    assert estimate(-1.12942, -1.13040, -1.12844) == "-1.12942 [-1.13040, -1.12844]"
    assert estimate(3425.3, 3418.0, 3433.0) == "3425.3 [3418.0, 3433.0]"
    assert estimate(3425.3, 3325.0, 3525.0) == "3425 [3325, 3525]"


def test_bad_model_input():
    v0 = law(12.0, 0.3, -1.0)
    full = fit_power_law(THETA, BOND, v0 * 1.01, 0.01 * v0)
    with pytest.raises(ValueError, match="uncertainty must be > 0"):
        fit_power_law(THETA, BOND, v0, -v0)
    with pytest.raises(ValueError, match="uncertainty must be finite"):
        fit_power_law(THETA, BOND, v0, np.full(v0.size, np.nan))
    with pytest.raises(ValueError, match="same length"):
        fit_power_law(THETA, BOND, v0, v0[:3])
    with pytest.raises(ValueError, match="vary in contact_angle"):
        fit_force_balance(np.full(5, 30.0), BOND[:5], v0[:5])
    with pytest.raises(ValueError, match="same data"):
        compare_models(full, fit_force_balance(THETA, BOND, v0, 0.01 * v0))
    with pytest.raises(ValueError, match="restricted must hold it"):
        compare_models(full, full)
    with pytest.raises(ValueError, match="alpha must be in"):
        compare_models(full, fit_force_balance(THETA, BOND, v0 * 1.01, 0.01 * v0), alpha=2)
    with pytest.raises(ValueError, match="level must be in"):
        full.interval(1.5)
