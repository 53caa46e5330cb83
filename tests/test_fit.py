"""The power-law correlation fit recovers known coefficients and reports honest errors."""

import warnings

import numpy as np
import pytest

from fits.fit import OutsideFitRange, fit_power_law, lorenceau_volume


def synthetic(noise, seed=1):
    rng = np.random.default_rng(seed)
    theta, bo = np.meshgrid([10.0, 20.0, 30.0, 45.0, 60.0], [0.002, 0.0044, 0.01, 0.0218, 0.05])
    theta, bo = theta.ravel(), bo.ravel()
    v = 12.0 * np.cos(np.deg2rad(theta)) ** 0.442 * bo ** -1.129
    return theta, bo, v * np.exp(noise * rng.standard_normal(v.size))


def test_exact_data_give_the_coefficients():
    fit = fit_power_law(*synthetic(0.0))
    assert fit.A == pytest.approx(12.0, rel=1e-12)
    assert fit.a == pytest.approx(0.442, abs=1e-12) and fit.b == pytest.approx(-1.129, abs=1e-12)
    assert np.abs(fit.residuals).max() < 1e-12


def test_noisy_data_are_covered_by_the_intervals():
    # 2 % log-normal noise on 25 points; 95 % intervals should cover the truth for (almost) all
    # seeds: over 40 seeds, expect ~38 covers of each; require >= 34 (binomial 3-sigma)
    covered = {"A": 0, "a": 0, "b": 0}
    truth = {"A": 12.0, "a": 0.442, "b": -1.129}
    for seed in range(40):
        ci = fit_power_law(*synthetic(0.02, seed)).interval(0.95)
        for k in covered:
            covered[k] += ci[k][0] <= truth[k] <= ci[k][1]
    assert min(covered.values()) >= 34, covered


def test_outside_range_warns_and_inside_does_not():
    fit = fit_power_law(*synthetic(0.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit(30.0, 0.01)
    with pytest.warns(OutsideFitRange, match="outside its fitted range"):
        fit(80.0, 0.01)


def test_bad_fit_input():
    theta, bo, v = synthetic(0.0)
    with pytest.raises(ValueError, match="at least 4"):
        fit_power_law(theta[:3], bo[:3], v[:3])
    with pytest.raises(ValueError, match="vary in both"):
        fit_power_law(np.full(5, 30.0), bo[:5] * 0 + 0.01, v[:5])
    with pytest.raises(ValueError, match=r"\[0, 90\)"):
        fit_power_law(theta + 90.0, bo, v)
    with pytest.raises(ValueError, match="bond must be finite"):
        lorenceau_volume(0.0)


def test_lorenceau_scale():
    assert lorenceau_volume(0.0044) == pytest.approx(4 * np.pi / 0.0044)
