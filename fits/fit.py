"""Fitted correlations for detachment volumes: V_R,critical = A (cos theta)^a Bo^b.

A correlation is a function with named coefficients, the data it came from, its range of
validity, and a warning outside it (STYLE.md). The seed paper reports a = 0.442 and
b = -1.129; a force balance of the weight against surface tension on two contact circles
(Lorenceau, Clanet & Quere 2004) gives V_R,max of order 4 pi / Bo.
"""

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats

#: The seed paper's exponents (Mukhopadhyay et al., Eq. 8); its prefactor A is not given.
SEED_EXPONENTS = {"a": 0.442, "b": -1.129}


class OutsideFitRange(UserWarning):
    """A correlation was evaluated outside the range of the data it was fitted on."""


@dataclass(frozen=True)
class PowerLaw:
    """V = A (cos theta)^a Bo^b, fitted by least squares on log V.

    Attributes
    ----------
    A, a, b : float
        Coefficients [-].
    stderr : dict
        Standard errors of "A", "a", "b" (A's from the delta method on log A).
    covariance : (3, 3) ndarray
        Covariance of (log A, a, b).
    residuals : (k,) ndarray
        log V - log V_fit of each data point [-].
    contact_angle_range, bond_range : (float, float)
        The data's range of theta [deg] and Bo [-]; evaluation outside warns.
    n_points : int
    data : dict of (k,) arrays
        "contact_angle", "bond", "volume": what it was fitted on.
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

    def interval(self, level=0.95):
        """Confidence intervals {name: (low, high)} of A, a, b at ``level``."""
        t = stats.t.ppf(0.5 + level / 2.0, max(self.n_points - 3, 1))
        log_a = np.log(self.A)
        se_log_a = np.sqrt(self.covariance[0, 0])
        return {
            "A": (float(np.exp(log_a - t * se_log_a)), float(np.exp(log_a + t * se_log_a))),
            "a": (self.a - t * self.stderr["a"], self.a + t * self.stderr["a"]),
            "b": (self.b - t * self.stderr["b"], self.b + t * self.stderr["b"]),
        }


def fit_power_law(contact_angle, bond, volume):
    """Fit V = A (cos theta)^a Bo^b to data by linear least squares in logarithms.

    Parameters
    ----------
    contact_angle : (k,) array_like
        Contact angles [deg], in [0, 90) (cos theta > 0).
    bond : (k,) array_like
        Bond numbers [-], > 0.
    volume : (k,) array_like
        Detachment volumes V_R,critical [-], > 0.

    Returns
    -------
    PowerLaw

    Raises
    ------
    ValueError
        For fewer than four points, values out of range, or data that do not vary in both
        theta and Bo (the exponents would not be determined).
    """
    theta = np.asarray(contact_angle, dtype=np.float64).ravel()
    bo = np.asarray(bond, dtype=np.float64).ravel()
    v = np.asarray(volume, dtype=np.float64).ravel()
    if not theta.size == bo.size == v.size:
        raise ValueError("contact_angle, bond and volume must have the same length")
    if theta.size < 4:
        raise ValueError(f"a three-coefficient fit needs at least 4 points, got {theta.size}")
    for name, arr in (("contact_angle", theta), ("bond", bo), ("volume", v)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite")
    if np.any((theta < 0) | (theta >= 90)):
        raise ValueError("contact_angle must be in [0, 90) deg for a power of cos(theta)")
    if np.any(bo <= 0) or np.any(v <= 0):
        raise ValueError("bond and volume must be > 0")
    X = np.column_stack([np.ones_like(v), np.log(np.cos(np.deg2rad(theta))), np.log(bo)])
    y = np.log(v)
    if np.linalg.matrix_rank(X) < 3:
        raise ValueError("the data must vary in both contact_angle and bond")
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    resid = y - X @ coef
    dof = max(theta.size - 3, 1)
    sigma2 = float(resid @ resid) / dof
    cov = sigma2 * np.linalg.inv(X.T @ X)
    se = np.sqrt(np.diag(cov))
    A = float(np.exp(coef[0]))
    return PowerLaw(
        A=A, a=float(coef[1]), b=float(coef[2]),
        stderr={"A": A * float(se[0]), "a": float(se[1]), "b": float(se[2])},
        covariance=cov, residuals=resid,
        contact_angle_range=(float(theta.min()), float(theta.max())),
        bond_range=(float(bo.min()), float(bo.max())), n_points=int(theta.size),
        data={"contact_angle": theta, "bond": bo, "volume": v})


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
