"""Judging a fitted correlation: the force balance against the free Bo exponent, and the seed.

:func:`compare_models` tests the nested pair V = A (cos theta)^a Bo^b (free b) against the
force balance's b = -1 (:func:`fits.fit.fit_force_balance`) with an F-test on the (weighted)
residual sums of squares, and reports AIC and BIC beside it. :func:`compare_with_seed` sets a
fit beside the seed paper's exponents (0.442, -1.129) and its point V_R,critical = 3425 at
(Bo 0.0044, theta 30 deg). Each returns numbers and a plain-language verdict.
"""

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .fit import SEED_EXPONENTS, SEED_POINT, OutsideFitRange, PowerLaw


#: A weighted fit whose chi^2 has an upper-tail probability below this, under the stated
#: uncertainties, misses the data by more than those uncertainties (said in the verdict).
MISFIT_P = 1e-3


@dataclass(frozen=True)
class ModelComparison:
    """The free Bo exponent (``full``) against the force balance's b = -1 (``restricted``).

    Attributes
    ----------
    full, restricted : PowerLaw
        Fitted to the same data.
    f_statistic, p_value : float
        F = ((chi2_r - chi2_f) / 1) / (chi2_f / dof_f) and its upper tail under F(1, dof_f):
        the chance of so large an F if b really were -1.
    aic, bic : dict
        {"full": ..., "restricted": ...}; lower is better.
    alpha : float
        The F-test's significance level.
    preferred : str
        "full" when the F-test rejects b = -1 at ``alpha``, else "restricted".
    verdict : str
        Which the data support, in words.
    """

    full: PowerLaw
    restricted: PowerLaw
    f_statistic: float
    p_value: float
    aic: dict
    bic: dict
    alpha: float
    preferred: str
    verdict: str


def estimate(value, low, high):
    """"value [low, high]" with as many decimals as the interval's half-width needs (2 digits)."""
    half = 0.5 * abs(high - low)
    if not (math.isfinite(half) and half > 0):
        return f"{value:.6g} [{low:.6g}, {high:.6g}]"
    decimals = max(0, 1 - math.floor(math.log10(half)))
    return f"{value:.{decimals}f} [{low:.{decimals}f}, {high:.{decimals}f}]"


def _information(fit):
    """(AIC, BIC) of a least-squares fit in log V.

    With the uncertainties taken at face value the log-likelihood is -chi2/2 + const; else the
    scale is one more fitted parameter, and -2 log L = n log(chi2 / n) + const.
    """
    n, k = fit.n_points, 3 - len(fit.fixed)
    if fit.absolute_sigma:
        m2logl = fit.chi2
    else:
        k += 1
        m2logl = n * math.log(max(fit.chi2, np.finfo(float).tiny) / n)
    return m2logl + 2 * k, m2logl + k * math.log(n)


def _same_data(full, restricted):
    for name in ("contact_angle", "bond", "volume"):
        if not np.array_equal(full.data[name], restricted.data[name]):
            return False
    su, sr = full.data.get("uncertainty"), restricted.data.get("uncertainty")
    return (su is None) == (sr is None) and (su is None or np.array_equal(su, sr))


def compare_models(full, restricted, alpha=0.05, level=0.95):
    """Does the data need a free Bo exponent, or does the force balance's b = -1 do?

    Parameters
    ----------
    full : PowerLaw
        From :func:`fits.fit.fit_power_law`.
    restricted : PowerLaw
        From :func:`fits.fit.fit_force_balance` on the same data, weights and covariance choice.
    alpha : float
        Significance level of the F-test, in (0, 1).
    level : float
        Level of the interval of b quoted in the verdict.

    Returns
    -------
    ModelComparison

    Raises
    ------
    ValueError
        When the fits are not the nested pair on the same data, or alpha is out of range.
    """
    if full.fixed or restricted.fixed != ("b",):
        raise ValueError("full must fit b and restricted must hold it at -1 (fit_force_balance)")
    if not _same_data(full, restricted) or full.absolute_sigma != restricted.absolute_sigma:
        raise ValueError("full and restricted must be fitted to the same data and weights")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    extra = restricted.chi2 - full.chi2
    if full.chi2 > 0:
        f_stat = max(extra, 0.0) / (full.chi2 / full.dof)
    else:
        f_stat = math.inf if extra > 0 else 0.0
    p = float(stats.f.sf(f_stat, 1, full.dof)) if math.isfinite(f_stat) else 0.0
    aic_f, bic_f = _information(full)
    aic_r, bic_r = _information(restricted)
    preferred = "full" if p < alpha else "restricted"
    verdict = _verdict(full, f_stat, p, aic_r - aic_f, bic_r - bic_f, alpha, level)
    return ModelComparison(full, restricted, float(f_stat), p, {"full": aic_f, "restricted": aic_r},
                           {"full": bic_f, "restricted": bic_r}, alpha, preferred, verdict)


def _verdict(full, f_stat, p, d_aic, d_bic, alpha, level):
    lo, hi = full.interval(level)["b"]
    test = f"F = {f_stat:.3g}, p = {p:.2g}"
    b_text = f"b = {estimate(full.b, lo, hi)} ({level:.0%})"
    if p < alpha:
        text = (f"The data reject the force balance's Bo^-1 ({test} < {alpha:g}): the free "
                f"exponent {b_text} excludes -1.")
    else:
        text = (f"The data are consistent with the force balance Bo V_R,critical = f(theta) "
                f"({test} >= {alpha:g}): {b_text}; the model with one coefficient fewer "
                f"suffices.")
    votes = [("AIC", d_aic), ("BIC", d_bic)]
    words = [f"{name} prefers the {'free exponent' if d > 0 else 'force balance'} "
             f"(Delta = {d:+.3g})" for name, d in votes]
    text += " " + "; ".join(words) + " (Delta = restricted minus full)."
    if full.weighted and full.dof > 0 and stats.chi2.sf(full.chi2, full.dof) < MISFIT_P:
        text += (f" The scatter about the fitted law is {math.sqrt(full.reduced_chi2):.3g} "
                 f"times the points' stated uncertainties: the power law itself misses the "
                 f"data by more than their numerical error.")
    return text


@dataclass(frozen=True)
class SeedComparison:
    """A fit beside the seed paper's Eq. 8 and its point.

    Attributes
    ----------
    exponents : dict
        {"a": {...}, "b": {...}}, each with "seed", "fit", "low", "high", "fixed" and
        "inside" (whether the seed's value lies in the fit's interval; None when fixed).
    point : dict
        At the seed's (Bo, theta): "seed" (3425), "fit", "low", "high", "inside", "ratio"
        (fit / seed), "force_balance" (4 pi / Bo) and "extrapolated" (outside the fit's range).
    level : float
    verdict : str
    """

    exponents: dict
    point: dict
    level: float
    verdict: str


def compare_with_seed(fit, level=0.95):
    """Set ``fit`` beside the seed's exponents and its V_R,critical = 3425 at (0.0044, 30 deg).

    Returns
    -------
    SeedComparison
        With a verdict that says plainly whether each seed exponent lies inside the fit's
        ``level`` interval and how the seed's point compares with the fit's prediction there.
    """
    ci = fit.interval(level)
    exponents, sentences = {}, []
    names = {"a": "exponent of cos theta", "b": "Bo exponent"}
    for name, seed in SEED_EXPONENTS.items():
        lo, hi = ci[name]
        fixed = name in fit.fixed
        inside = None if fixed else bool(lo <= seed <= hi)
        exponents[name] = {"seed": seed, "fit": getattr(fit, name), "low": lo, "high": hi,
                           "fixed": fixed, "inside": inside}
        if fixed:
            sentences.append(f"the {names[name]} is held at {getattr(fit, name):g} in this "
                             f"model, so the seed's {seed:g} is not tested by it")
        else:
            sentences.append(f"the seed's {names[name]}, {seed:g}, lies "
                             f"{'inside' if inside else 'outside'} our {level:.0%} interval: "
                             f"{estimate(getattr(fit, name), lo, hi)}")
    bo, theta, seed_v = SEED_POINT["bond"], SEED_POINT["contact_angle"], SEED_POINT["volume"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", OutsideFitRange)
        value, low, high = (float(x) for x in fit.predict(theta, bo, level))
    extrapolated = any(issubclass(w.category, OutsideFitRange) for w in caught)
    point = {"seed": seed_v, "fit": value, "low": low, "high": high,
             "inside": bool(low <= seed_v <= high), "ratio": value / seed_v,
             "force_balance": 4.0 * math.pi / bo, "extrapolated": extrapolated}
    text = "; ".join(sentences) + "."
    text = text[0].upper() + text[1:]
    text += (f" At Bo = {bo:g}, theta = {theta:g} deg the fit gives V_R,critical = "
             f"{estimate(value, low, high)}{' (extrapolated)' if extrapolated else ''} "
             f"against the seed's {seed_v:g} (ratio {value / seed_v:.3g}; the seed's value lies "
             f"{'inside' if point['inside'] else 'outside'} that interval); the force-balance "
             f"scale 4 pi / Bo is {4.0 * math.pi / bo:.4g}.")
    return SeedComparison(exponents, point, level, text)

