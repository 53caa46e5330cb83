"""Fitted correlations for detachment volumes: V_R,critical = A (cos theta)^a Bo^b.

A correlation is a function with named coefficients, the data it came from, its range of
validity, and a warning outside it (STYLE.md). The seed paper (Mukhopadhyay et al., Eq. 8)
reports a = 0.442 and b = -1.129, and one point, V_R,critical = 3425 at Bo = 0.0044 and
theta = 30 deg (which fixes its unstated A at about 7.98). A force balance of the weight
against surface tension on two contact circles (Lorenceau, Clanet & Quere 2004) gives
V_R,max of order 4 pi / Bo, so it suggests Bo V_R,critical = f(theta): the same law with b
held at -1 (:func:`fit_force_balance`). The two are nested, and :func:`compare_models` says
which the data support (F-test, AIC, BIC).

Fits are linear least squares on log V. A point's uncertainty sigma_V [-] enters as the
uncertainty of log V, sigma_V / V (first order), and weights the point by its inverse
square. By default the covariance is scaled by the scatter about the fit (chi^2 / dof, as
scipy's curve_fit does by default, with Student-t intervals): the uncertainties set the
points' relative weights and the data set the overall size. With ``absolute_sigma=True``
the uncertainties are taken at face value (normal intervals) and chi^2 / dof then says
whether the law fits within them.
"""

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats

#: The seed paper's exponents (Mukhopadhyay et al., Eq. 8); its prefactor A is not given.
SEED_EXPONENTS = {"a": 0.442, "b": -1.129}

#: The seed paper's detachment point: V_R,critical at Bo and theta [deg].
SEED_POINT = {"bond": 0.0044, "contact_angle": 30.0, "volume": 3425.0}

#: The prefactor the seed's point implies for its exponents [-] (about 7.98).
SEED_PREFACTOR = SEED_POINT["volume"] / (
    math.cos(math.radians(SEED_POINT["contact_angle"])) ** SEED_EXPONENTS["a"]
    * SEED_POINT["bond"] ** SEED_EXPONENTS["b"])

#: The Bo exponent of the force balance, Bo V_R,critical = f(theta).
FORCE_BALANCE_EXPONENT = -1.0


class OutsideFitRange(UserWarning):
    """A correlation was evaluated outside the range of the data it was fitted on."""


@dataclass(frozen=True)
class PowerLaw:
    """V = A (cos theta)^a Bo^b, fitted by (weighted) least squares on log V.

    Attributes
    ----------
    A, a, b : float
        Coefficients [-].
    stderr : dict
        Standard errors of "A", "a", "b" (A's from the delta method on log A; 0 when fixed).
    covariance : (3, 3) ndarray
        Covariance of (log A, a, b); the row and column of a fixed coefficient are zero.
    residuals : (k,) ndarray
        log V - log V_fit of each data point [-].
    contact_angle_range, bond_range : (float, float)
        The data's range of theta [deg] and Bo [-]; evaluation outside warns.
    n_points : int
    data : dict of (k,) arrays
        "contact_angle", "bond", "volume" and "uncertainty" (None when unweighted).
    fixed : tuple of str
        Coefficients held fixed, not fitted (("b",) for the force balance).
    chi2 : float
        Sum of squared residuals of log V, each divided by its sigma when weighted [-].
    dof : int
        Degrees of freedom, n_points minus the fitted coefficients.
    absolute_sigma : bool
        Whether the covariance is the uncertainties' alone (else scaled by chi2 / dof).
    """

    A: float
    a: float
    b: float
    stderr: dict
    covariance: np.ndarray
    residuals: np.ndarray
    contact_angle_range: tuple
    bond_range: tuple
    n_points: int
    data: dict
    fixed: tuple = ()
    chi2: float = math.nan
    dof: int = 0
    absolute_sigma: bool = False

    @property
    def weighted(self):
        """Whether the points' uncertainties weighted the fit."""
        return self.data.get("uncertainty") is not None

    @property
    def normalized_residuals(self):
        """Residuals of log V divided by their sigma (the residuals when unweighted) [-]."""
        sigma = self.data.get("uncertainty")
        if sigma is None:
            return self.residuals
        return self.residuals / (sigma / self.data["volume"])

    @property
    def reduced_chi2(self):
        """chi2 / dof: near 1 when the law fits to within the uncertainties (when weighted)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    def __call__(self, contact_angle, bond):
        """V_R,critical at contact angle [deg] and Bond number [-]; warns outside the fit range."""
        theta = np.asarray(contact_angle, dtype=np.float64)
        bo = np.asarray(bond, dtype=np.float64)
        lo_t, hi_t = self.contact_angle_range
        lo_b, hi_b = self.bond_range
        if np.any((theta < lo_t) | (theta > hi_t) | (bo < lo_b) | (bo > hi_b)):
            warnings.warn(f"correlation used outside its fitted range: theta in "
                          f"[{lo_t:g}, {hi_t:g}] deg, Bo in [{lo_b:g}, {hi_b:g}]",
                          OutsideFitRange, stacklevel=2)
        return self.A * np.cos(np.deg2rad(theta)) ** self.a * bo ** self.b

    def _quantile(self, level):
        if not 0.0 < level < 1.0:
            raise ValueError(f"level must be in (0, 1), got {level}")
        if self.absolute_sigma:
            return stats.norm.ppf(0.5 + level / 2.0)
        return stats.t.ppf(0.5 + level / 2.0, max(self.dof, 1))

    def interval(self, level=0.95):
        """Confidence intervals {name: (low, high)} of A, a, b at ``level`` (fixed: a point)."""
        q = self._quantile(level)
        log_a = np.log(self.A)
        se_log_a = np.sqrt(self.covariance[0, 0])
        return {
            "A": (float(np.exp(log_a - q * se_log_a)), float(np.exp(log_a + q * se_log_a))),
            "a": (float(self.a - q * self.stderr["a"]), float(self.a + q * self.stderr["a"])),
            "b": (float(self.b - q * self.stderr["b"]), float(self.b + q * self.stderr["b"])),
        }

    def predict(self, contact_angle, bond, level=0.95):
        """The fitted V_R,critical and the confidence interval of that mean.

        Parameters
        ----------
        contact_angle : array_like
            [deg], broadcast against ``bond``.
        bond : array_like
            [-].
        level : float

        Returns
        -------
        value, low, high : ndarrays
            From the covariance of (log A, a, b) by the delta method on log V. Outside the
            fitted range it warns (OutsideFitRange).
        """
        value = self(contact_angle, bond)
        theta, bo = np.broadcast_arrays(np.asarray(contact_angle, float), np.asarray(bond, float))
        x = np.stack([np.ones_like(bo), np.log(np.cos(np.deg2rad(theta))), np.log(bo)], axis=-1)
        se = np.sqrt(np.einsum("...i,ij,...j->...", x, self.covariance, x))
        q = self._quantile(level)
        return value, value * np.exp(-q * se), value * np.exp(q * se)


def _as_data(contact_angle, bond, volume, uncertainty):
    theta = np.asarray(contact_angle, dtype=np.float64).ravel()
    bo = np.asarray(bond, dtype=np.float64).ravel()
    v = np.asarray(volume, dtype=np.float64).ravel()
    if not theta.size == bo.size == v.size:
        raise ValueError("contact_angle, bond and volume must have the same length")
    arrays = [("contact_angle", theta), ("bond", bo), ("volume", v)]
    sigma = None
    if uncertainty is not None:
        sigma = np.asarray(uncertainty, dtype=np.float64).ravel()
        if sigma.size != v.size:
            raise ValueError("uncertainty must have the same length as volume")
        arrays.append(("uncertainty", sigma))
    for name, arr in arrays:
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite")
    if np.any((theta < 0) | (theta >= 90)):
        raise ValueError("contact_angle must be in [0, 90) deg for a power of cos(theta)")
    if np.any(bo <= 0) or np.any(v <= 0):
        raise ValueError("bond and volume must be > 0")
    if sigma is not None and np.any(sigma <= 0):
        raise ValueError("uncertainty must be > 0 (sigma of each volume, same units)")
    return theta, bo, v, sigma


def _fit(contact_angle, bond, volume, uncertainty, absolute_sigma, fixed_b):
    theta, bo, v, sigma = _as_data(contact_angle, bond, volume, uncertainty)
    n_free = 3 if fixed_b is None else 2
    if theta.size < n_free + 1:
        raise ValueError(f"a {n_free}-coefficient fit needs at least {n_free + 1} points, "
                         f"got {theta.size}")
    X = np.column_stack([np.ones_like(v), np.log(np.cos(np.deg2rad(theta))), np.log(bo)])
    y = np.log(v)
    if fixed_b is not None:
        y = y - fixed_b * X[:, 2]
        X = X[:, :2]
    if np.linalg.matrix_rank(X) < n_free:
        raise ValueError("the data must vary in both contact_angle and bond" if fixed_b is None
                         else "the data must vary in contact_angle")
    s = np.ones_like(v) if sigma is None else sigma / v  # sigma of log V
    coef, *_ = np.linalg.lstsq(X / s[:, None], y / s, rcond=None)
    resid = y - X @ coef
    dof = theta.size - n_free
    chi2 = float(np.sum((resid / s) ** 2))
    cov_free = np.linalg.inv((X / s[:, None]).T @ (X / s[:, None]))
    if sigma is None or not absolute_sigma:
        cov_free = cov_free * chi2 / dof
    cov = np.zeros((3, 3))
    cov[:n_free, :n_free] = cov_free
    if fixed_b is not None:
        coef = np.append(coef, fixed_b)
    se = np.sqrt(np.diag(cov))
    A = float(np.exp(coef[0]))
    return PowerLaw(
        A=A, a=float(coef[1]), b=float(coef[2]),
        stderr={"A": A * float(se[0]), "a": float(se[1]), "b": float(se[2])},
        covariance=cov, residuals=resid,
        contact_angle_range=(float(theta.min()), float(theta.max())),
        bond_range=(float(bo.min()), float(bo.max())), n_points=int(theta.size),
        data={"contact_angle": theta, "bond": bo, "volume": v, "uncertainty": sigma},
        fixed=() if fixed_b is None else ("b",), chi2=chi2, dof=dof,
        absolute_sigma=bool(absolute_sigma and sigma is not None))


def fit_power_law(contact_angle, bond, volume, uncertainty=None, *, absolute_sigma=False):
    """Fit V = A (cos theta)^a Bo^b to data by least squares in logarithms.

    Parameters
    ----------
    contact_angle : (k,) array_like
        Contact angles [deg], in [0, 90) (cos theta > 0).
    bond : (k,) array_like
        Bond numbers [-], > 0.
    volume : (k,) array_like
        Detachment volumes V_R,critical [-], > 0.
    uncertainty : (k,) array_like, optional
        Standard uncertainty of each volume [-], > 0. Weights each point by
        (V / sigma_V)^2, the inverse variance of log V to first order. Default: equal weights.
    absolute_sigma : bool
        Take the uncertainties at face value for the covariance (see the module docstring).

    Returns
    -------
    PowerLaw

    Raises
    ------
    ValueError
        For fewer than four points, values out of range, or data that do not vary in both
        theta and Bo (the exponents would not be determined).
    """
    return _fit(contact_angle, bond, volume, uncertainty, absolute_sigma, None)


def fit_force_balance(contact_angle, bond, volume, uncertainty=None, *, absolute_sigma=False):
    """Fit the force balance's form Bo V_R,critical = A (cos theta)^a (b held at -1).

    The weight of the drop against surface tension on its contact lines makes Bo V_R a
    function of the wetting alone (Lorenceau, Clanet & Quere 2004). Parameters, return and
    errors as :func:`fit_power_law` (at least three points, varying in theta).
    """
    return _fit(contact_angle, bond, volume, uncertainty, absolute_sigma,
                FORCE_BALANCE_EXPONENT)


def lorenceau_volume(bond):
    """Force-balance scale of the largest drop two contact circles hold: 4 pi / Bo [-].

    Weight rho g V against surface tension 2 x 2 pi r gamma (two contact lines, fully wetting):
    V_R,max ~ 4 pi / Bo (Lorenceau, Clanet & Quere, J. Colloid Interface Sci. 279, 192, 2004).
    An order of magnitude, not a fit.
    """
    bo = np.asarray(bond, dtype=np.float64)
    if np.any(~np.isfinite(bo)) or np.any(bo <= 0):
        raise ValueError("bond must be finite and > 0")
    return 4.0 * np.pi / bo
