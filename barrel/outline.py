"""Carroll's exact meridian fitted to a measured outline of a barrel: contact angle and volume.

A photograph of a drop on a fiber, seen from the side, gives outline points (z, r): z along the
fiber, r from its axis (negative on the far side of the axis, e.g. the lower edge of the image),
in any unit (pixels, metres). The model silhouette is the barrel's meridian between the contact
lines, continued by the bare fiber r = R beyond them. Its parameters are the contact angle theta,
the thickness t = n - 1 (fitted as ln t), the axial position z0 of the apex plane and, unless
given, the fiber radius R (fitted as ln R). A point's residual is its signed geometric distance to
the silhouette (positive outside the liquid), divided by its measurement error sigma when given.

The silhouette, the feet and the distances are ``barrel.silhouette``.

Fitting runs in three stages: a robust fit (scipy ``least_squares``, ``soft_l1`` loss), points
farther than OUTLIER_CUT robust standard deviations (1.4826 median |residual|) are set aside, then
plain least squares on the rest, repeated while that set changes (at most REFIT_ROUNDS times).
The covariance is s^2 (J^T J)^-1 / TRUNCATED_VARIANCE on the kept points, with
s^2 = sum(res^2)/(N - p) / TRUNCATED_VARIANCE (the cut also removes the normal tails), or s = 1
when ``sigma`` is given (then the scatter is tested against it); the second factor is the
efficiency of least squares with a hard cut at OUTLIER_CUT (the skipped mean's, 2.7 %).

Not a barrel: a clamshell, or a barrel that sags under gravity, leaves residuals that change
systematically along the outline and between its two sides. The kept residuals are grouped by
side (sign of r) and position (LOF_BINS bins of phi / phi_1 and the bare fiber on either end);
the lack-of-fit F test compares the bins' means with the scatter inside them, and a p-value
below FLAG_LEVEL, with a systematic misfit larger than ``shape_tol`` fiber radii, flags the fit.

References
----------
B. J. Carroll, J. Colloid Interface Sci. 57, 488 (1976): the barrel's meridian.
P. J. Huber, Robust Statistics (Wiley 1981), sec. 6.2: M-estimators of regression and their
covariance.
N. R. Draper, H. Smith, Applied Regression Analysis, 3rd ed. (Wiley 1998), sec. 2.1: the
lack-of-fit test from replicated (here: neighbouring) observations.
"""

import time
from dataclasses import dataclass, fields

import numpy as np
from scipy.optimize import least_squares
from scipy.special import chdtrc, erf, fdtrc, stdtrit

from ._validate import as_float_array, check_range
from .elliptic import Barrel, from_thickness
from .inverse import THETA_MAX
from .silhouette import THICKNESS_BOUNDS, Model, fold, meridian, point

#: Points farther than OUTLIER_CUT robust standard deviations from the robust fit are outliers.
OUTLIER_CUT = 3.0
#: Variance of a unit normal truncated to [-c, c], c = OUTLIER_CUT: 1 - 2 c phi(c)/(2 Phi(c) - 1).
#: The kept residuals' mean square underestimates the noise variance by this factor.
TRUNCATED_VARIANCE = 1.0 - 2.0 * OUTLIER_CUT * np.exp(-0.5 * OUTLIER_CUT**2) / np.sqrt(2 * np.pi) \
    / erf(OUTLIER_CUT / np.sqrt(2.0))
#: Tolerance of the robust stage, which only has to tell outliers from inliers (the final
#: least squares runs to scipy's default 1e-8).
ROBUST_TOL = 1e-5
#: Least squares on the inliers is repeated while the inlier set changes, at most this often.
REFIT_ROUNDS = 3
#: Bins of phi / phi_1 per side in the lack-of-fit test, and its significance level. Also the
#: level of the scatter test against a given sigma.
LOF_BINS = 8
FLAG_LEVEL = 1e-3
#: Default systematic misfit, in fiber radii, below which a significant lack of fit is not called
#: visible (image edges are rarely better than this).
SHAPE_TOL = 5e-3
#: Points on the bare fiber needed beyond each contact line to fit the fiber radius.
MIN_FIBER_POINTS = 3
#: More than this fraction of outliers: most of the outline is not the fitted barrel.
MAX_OUTLIER_FRACTION = 0.2
#: Bounds of the fit: theta [deg] (the thickness's, THICKNESS_BOUNDS, are the silhouette's).
THETA_BOUNDS = (1e-3, THETA_MAX)

#: Order of the rows and columns of ``ProfileFit.covariance``.
PARAMETERS = ("contact_angle", "apex_radius", "volume", "center", "fiber_radius")


@dataclass(frozen=True)
class ProfileFit:
    """A barrel fitted to a measured outline.

    Attributes
    ----------
    contact_angle, contact_angle_se : fitted Young angle and its standard error [deg]
    apex_radius, apex_radius_se : n, apex radius / fiber radius [-]
    volume, volume_se : reduced volume V / R^3 [-] (times fiber_radius^3 in the input unit^3)
    center, center_se : axial position of the apex plane [input unit]
    fiber_radius, fiber_radius_se : R [input unit]; the se is 0 when R was given
    covariance : (5, 5) float, over PARAMETERS in that order, in the units above
    dof : kept points minus fitted parameters [-]
    barrel : the fitted Barrel (reduced units)
    residuals : (N,) float, signed distance of each point to the fitted silhouette, positive
        outside the liquid [input unit]
    inliers : (N,) bool, points the final least squares used
    noise : noise level of the kept residuals, corrected for the outlier cut [input unit];
        when sigma is given, their root-mean-square ratio to it [-]
    lack_of_fit : p-value of the lack-of-fit F test [-] (NaN when too few bins)
    systematic : root mean square of the bin means of the residuals [fiber radii]
    side_offset : mean residual on the r >= 0 side minus the r < 0 side [input unit]
        (positive: the upper outline lies outside the fit; NaN with one side only)
    is_barrel : False when the outline is visibly not a barrel at Bo = 0 (see ``reason``)
    reason : why (or "consistent with a barrel")
    converged : the least squares stopped on a tolerance [bool]
    nfev : residual evaluations over all stages
    wall_time : [s]
    """

    contact_angle: float
    contact_angle_se: float
    apex_radius: float
    apex_radius_se: float
    volume: float
    volume_se: float
    center: float
    center_se: float
    fiber_radius: float
    fiber_radius_se: float
    covariance: np.ndarray
    dof: int
    barrel: Barrel
    residuals: np.ndarray
    inliers: np.ndarray
    noise: float
    lack_of_fit: float
    systematic: float
    side_offset: float
    is_barrel: bool
    reason: str
    converged: bool
    nfev: int
    wall_time: float

    def interval(self, name="contact_angle", level=0.95):
        """Two-sided confidence interval of one of PARAMETERS (Student t with ``dof``).

        Returns
        -------
        (low, high) : floats in the unit of the parameter
        """
        if name not in PARAMETERS:
            raise ValueError(f"name must be one of {PARAMETERS}, got {name!r}")
        if not 0.0 < level < 1.0:
            raise ValueError(f"level must be in (0, 1), got {level!r}")
        value = getattr(self, name)
        half = stdtrit(max(self.dof, 1), 0.5 + 0.5 * level) * getattr(self, name + "_se")
        return value - half, value + half


def fit_profile(z, r, fiber_radius=None, sigma=None, shape_tol=SHAPE_TOL):
    """Fit Carroll's exact barrel to outline points of a drop on a fiber.

    Parameters
    ----------
    z : (N,) array_like
        Position of each point along the fiber [any length unit]. Unordered; both ends.
    r : (N,) array_like
        Distance of each point from the fiber axis [same unit]; negative on the far side of
        the axis (both sides help the test for sag). Points on the bare fiber beyond the
        contact lines may be included.
    fiber_radius : float, optional
        R in the unit of z and r; fitted (a nuisance parameter) when omitted, which needs
        points on the bare fiber beyond both contact lines (MIN_FIBER_POINTS each): the
        drop's outline alone is a piece of a Delaunay curve (unduloid or nodoid) that any
        smaller fiber radius cuts at some contact angle, so it cannot tell R, or theta.
    sigma : float or (N,) array_like, optional
        Measurement error of each point, normal to the outline [same unit]. When given, the
        standard errors take it as exact and the scatter is tested against it; otherwise the
        scatter is estimated from the residuals.
    shape_tol : float
        Systematic misfit [fiber radii] below which a statistically significant lack of fit
        does not flag the fit.

    Returns
    -------
    ProfileFit

    Raises
    ------
    ValueError
        Non-finite values, z and r of different shapes, a non-positive fiber_radius or sigma,
        fewer points than fitted parameters plus one, or (fiber_radius omitted) too few
        points on the bare fiber.
    """
    t0 = time.perf_counter()
    z, rr, R_given, w = _check(z, r, fiber_radius, sigma)
    rho = np.abs(rr)
    p0 = _start(z, rho, R_given)
    model = Model(z, rr, R_given, w)
    lo = [THETA_BOUNDS[0], np.log(THICKNESS_BOUNDS[0]), -np.inf] + [-np.inf] * model.free_r
    hi = [THETA_BOUNDS[1], np.log(THICKNESS_BOUNDS[1]), np.inf] + [np.inf] * model.free_r
    bounds = (lo, hi)

    # 1: robust start; the loss turns linear beyond 1 sigma, or 1 % of the drop's size
    apex0 = model.unpack(p0)[3] * (1.0 + np.exp(p0[1]))
    scale0 = 1.0 if sigma is not None else 0.01 * apex0
    sol = least_squares(model.residuals, p0, jac=model.jacobian, bounds=bounds, loss="soft_l1",
                        f_scale=scale0, x_scale="jac", method="trf", ftol=ROBUST_TOL,
                        xtol=ROBUST_TOL, gtol=ROBUST_TOL)
    nfev, converged = sol.nfev, sol.status > 0
    res = model.residuals(sol.x)
    keep = np.abs(res) <= OUTLIER_CUT * 1.4826 * np.median(np.abs(res))
    # 2: least squares on the inliers, until the set of inliers settles
    for _ in range(REFIT_ROUNDS):
        if keep.sum() <= model.size:
            break
        sub = model.subset(keep)
        # unbounded Levenberg-Marquardt (MINPACK): theta folds back at 0 and 180 deg
        sol = least_squares(sub.residuals, sol.x, jac=sub.jacobian, x_scale="jac", method="lm")
        sol.x[0] = fold(sol.x[0])[0]
        nfev, converged = nfev + sol.nfev, sol.status > 0
        res = model.residuals(sol.x)
        s_in = np.sqrt(np.sum(res[keep] ** 2) / max(keep.sum() - model.size, 1)
                       / TRUNCATED_VARIANCE)
        new = np.abs(res) <= OUTLIER_CUT * s_in
        if np.array_equal(new, keep):
            break
        keep = new
    if model.free_r:
        _check_fiber_seen(model, sol.x, keep)
    return _result(model, sol.x, res, keep, sigma is not None, shape_tol, converged, nfev, t0)


def _check_fiber_seen(model, p, keep):
    """Raise unless enough kept points lie on the bare fiber beyond both contact lines.

    Without them the fiber radius is not determined: the meridian is a piece of a Delaunay
    curve, and every radius below the outline's lowest point cuts that same curve at some
    contact angle, so (R, theta) slide along a valley of equal cost.
    """
    g = model.geometry(p)
    on = g["fiber"] & keep
    ends = [int(np.sum(on & (g["s"] < 0))), int(np.sum(on & (g["s"] > 0)))]
    if min(ends) < MIN_FIBER_POINTS:
        raise ValueError(
            f"fiber_radius must be given for this outline: fitting it needs at least "
            f"{MIN_FIBER_POINTS} points on the bare fiber beyond each contact line, found "
            f"{ends[0]} and {ends[1]} (the drop's outline alone fixes a curve that every "
            "smaller fiber radius cuts at some contact angle)")


def polynomial_contact_angle(z, r, fiber_radius, degree=2, window=0.3, clip=None):
    """The polynomial method the seed cites (PFMF): the slope of a fitted r(z) at r = R.

    At each end of the drop, a least-squares polynomial r(z) of the outline points lying less
    than ``window`` times the drop's height above the fiber (|r| - R < window (max|r| - R),
    on that side of the apex); the contact line is its root p(z) = R, and the contact angle
    arctan |p'| there, averaged over both ends. For comparison with :func:`fit_profile`: it
    cannot describe an overhanging outline (theta > 90 deg).

    Parameters
    ----------
    z, r : (N,) array_like
        Outline points, as for :func:`fit_profile`.
    fiber_radius : float
        R in the unit of z and r.
    degree : int
        Degree of the polynomials.
    window : float
        Height of the fitted band above the fiber, as a fraction of the drop's height, (0, 1].
    clip : float, optional
        If given, refit without points farther than ``clip`` standard deviations of the
        residuals until none is removed (a simple outlier rejection).

    Returns
    -------
    float
        Contact angle [deg]; NaN where a polynomial does not reach r = R or too few points lie
        in a band.
    """
    z, rr, R, _ = _check(z, r, fiber_radius, None)
    rho = np.abs(rr)
    top = np.percentile(rho, 98)
    apex = np.median(z[rho >= np.percentile(rho, 90)])
    # the band above the fiber; points inside the fiber cannot be the drop's edge
    band = (rho >= R) & (rho - R < window * (top - R))
    angles = []
    for end in (z < apex, z > apex):
        sel = band & end
        if sel.sum() <= degree + 1:
            return np.nan
        zs, rs = z[sel], rho[sel]
        keep = np.ones(zs.size, dtype=bool)
        while True:
            poly = np.polynomial.Polynomial.fit(zs[keep], rs[keep], int(degree))
            if clip is None:
                break
            dev = rs - poly(zs)
            new = np.abs(dev) <= clip * np.std(dev[keep])
            if np.array_equal(new, keep) or new.sum() <= degree + 1:
                break
            keep = new
        roots = (poly - R).roots()
        roots = roots[np.abs(roots.imag) <= 1e-9 * (1.0 + np.abs(roots.real))].real
        if roots.size == 0:
            return np.nan
        outer = zs.min() if zs.mean() < apex else zs.max()
        zc = roots[np.argmin(np.abs(roots - outer))]
        angles.append(np.arctan(abs(poly.deriv()(zc))))
    return float(np.degrees(np.mean(angles)))


def _check(z, r, fiber_radius, sigma):
    """Validated 1-d float arrays z, r, the fiber radius (or None) and the weights 1/sigma."""
    z = as_float_array("z", z)
    r = as_float_array("r", r)
    if z.ndim != 1 or z.shape != r.shape:
        raise ValueError(f"z and r must be 1-d arrays of one length, got shapes {z.shape} "
                         f"and {r.shape}")
    R = None
    if fiber_radius is not None:
        R = float(check_range("fiber_radius", as_float_array("fiber_radius", fiber_radius),
                              low=0.0, low_open=True))
    need = 4 + (R is None)  # theta, ln t, z0 (, ln R), and one more for the scatter
    if z.size < need:
        raise ValueError(f"z and r must hold at least {need} points to fit "
                         f"{need - 1} parameters, got {z.size}")
    w = np.ones(z.size)
    if sigma is not None:
        s = check_range("sigma", as_float_array("sigma", sigma), low=0.0, low_open=True)
        w = w / np.broadcast_to(s, z.shape)
    return z, r, R, w


def _start(z, rho, R_given):
    """Starting parameters (theta [deg], ln t, z0 [, ln R]) from robust features of the points."""
    R = R_given if R_given is not None else np.percentile(rho, 5)
    n = max(np.percentile(rho, 98) / R, 1.0 + 1e-2)
    wet = rho > R * (1.0 + 0.2 * (n - 1.0))
    zs = z[wet] if wet.sum() >= 2 else z
    # outline points are symmetric about the apex plane, stray points need not be
    center = np.median(zs)
    length = 2.2 * np.percentile(np.abs(zs - center), 98) / R
    angles = np.linspace(1.0, 170.0, 35)
    nn, a, m, phi1 = meridian(angles, n - 1.0)
    lengths = 2.0 * point(phi1, nn, a, m)[0]
    theta = angles[np.argmin(np.abs(np.log(lengths / length)))]
    p = [theta, np.log(n - 1.0), center]
    return np.array(p + ([np.log(R)] if R_given is None else []))


def _result(model, p, res, keep, sigma_given, shape_tol, converged, nfev, t0):
    """Assemble the ProfileFit: covariance, derived quantities, diagnostics and the flag."""
    theta, eps, z0, R = model.unpack(p)
    dof = int(keep.sum()) - model.size
    J = model.jacobian(p)[keep]
    chi2 = float(np.sum(res[keep] ** 2))
    scale2 = 1.0 if sigma_given else chi2 / max(dof, 1) / TRUNCATED_VARIANCE
    try:
        # least squares on residuals cut at c noise deviations is an M-estimator with
        # psi(x) = x 1{|x| <= c}: its variance is E psi^2 P / E psi'^2 = 1 / TRUNCATED_VARIANCE
        # times that of plain least squares on the kept points (Huber 1981, sec. 6.2)
        cov_p = scale2 * np.linalg.inv(J.T @ J) / TRUNCATED_VARIANCE
    except np.linalg.LinAlgError:
        cov_p = np.full((model.size, model.size), np.nan)
    if dof < 1:
        cov_p = np.full_like(cov_p, np.nan)
    # derived (theta, n, V, z0, R) from (theta, ln t, z0[, ln R]) by the chain rule
    h = 1e-5
    # V is even in theta about 0 (see _fold); past THETA_MAX the closed form is not checked
    th = np.minimum(np.abs(theta + np.array([0, 0, 0, h, -h])), THETA_MAX)
    b = from_thickness(eps * np.exp([0.0, h, -h, 0.0, 0.0]), th)
    vol = b.volume
    barrel = Barrel(**{f.name: np.ravel(getattr(b, f.name))[0].item() for f in fields(Barrel)})
    G = np.zeros((5, model.size))
    G[0, 0] = 1.0
    G[1, 1] = eps
    G[2, 1] = (vol[1] - vol[2]) / (2 * h)
    G[2, 0] = (vol[3] - vol[4]) / (2 * h)
    G[3, 2] = 1.0
    if model.free_r:
        G[4, 3] = R
    cov = G @ cov_p @ G.T
    se = np.sqrt(np.diag(cov))
    resid = res / model.w
    diag = _diagnostics(model, p, resid, keep)
    flag = _flag(theta, eps, diag, chi2, dof, sigma_given, keep, converged, shape_tol, R)
    return ProfileFit(
        contact_angle=float(theta), contact_angle_se=se[0],
        apex_radius=float(barrel.n), apex_radius_se=se[1],
        volume=float(barrel.volume), volume_se=se[2],
        center=float(z0), center_se=se[3], fiber_radius=float(R), fiber_radius_se=se[4],
        covariance=cov, dof=dof, barrel=barrel, residuals=resid, inliers=keep,
        noise=float(np.sqrt(scale2) if not sigma_given else np.sqrt(chi2 / max(dof, 1))),
        lack_of_fit=diag["p"], systematic=diag["systematic"] / R,
        side_offset=diag["side_offset"], is_barrel=flag is None,
        reason=flag or "consistent with a barrel", converged=bool(converged), nfev=int(nfev),
        wall_time=time.perf_counter() - t0,
    )


def _diagnostics(model, p, resid, keep):
    """Lack-of-fit F test over (side, position) bins of the kept residuals, and side offsets."""
    g = model.geometry(p)
    w = model.w[keep]
    y = resid[keep] * w
    pos = np.clip(((g["s"] + 1.0) * 0.5 * LOF_BINS).astype(int), 0, LOF_BINS - 1)
    pos = np.where(g["fiber"], np.where(g["s"] < 0, LOF_BINS, LOF_BINS + 1), pos)[keep]
    upper = model.upper[keep]
    label = pos + (LOF_BINS + 2) * upper
    bins, inv, counts = np.unique(label, return_inverse=True, return_counts=True)
    means = np.bincount(inv, weights=y) / counts
    ss_pe = float(np.sum((y - means[inv]) ** 2))
    ss_lof = float(np.sum(counts * means ** 2))
    df_lof, df_pe = bins.size - model.size, y.size - bins.size
    p_value = np.nan
    if df_lof >= 1 and df_pe >= 1 and ss_pe > 0:
        p_value = float(fdtrc(df_lof, df_pe, (ss_lof / df_lof) / (ss_pe / df_pe)))
    # systematic misfit in the input unit, unweighted
    mean_d = np.bincount(inv, weights=resid[keep]) / counts
    systematic = float(np.sqrt(np.sum(counts * mean_d ** 2) / counts.sum()))
    side = np.nan
    if upper.any() and (~upper).any():
        side = float(resid[keep][upper].mean() - resid[keep][~upper].mean())
    return {"p": p_value, "systematic": systematic, "side_offset": side}


def _flag(theta, eps, diag, chi2, dof, sigma_given, keep, converged, shape_tol, R):
    """Why the outline is visibly not a barrel, or None."""
    why = []
    if not converged:
        why.append("the least squares did not converge")
    if theta <= THETA_BOUNDS[0] * 1.0001 or theta >= THETA_BOUNDS[1] * 0.9999:
        why.append(f"the contact angle ran to its bound ({theta:.3g} deg)")
    if not THICKNESS_BOUNDS[0] * 1.0001 < eps < THICKNESS_BOUNDS[1] * 0.9999:
        why.append(f"the thickness ran to its bound ({eps:.3g} fiber radii)")
    out = 1.0 - keep.mean()
    if out > MAX_OUTLIER_FRACTION:
        why.append(f"{100 * out:.0f} % of the points lie off the fitted barrel")
    if sigma_given and dof >= 1 and chdtrc(dof, chi2 / TRUNCATED_VARIANCE) < FLAG_LEVEL:
        why.append(f"the residuals scatter {np.sqrt(chi2 / dof):.3g} times sigma")
    if diag["p"] < FLAG_LEVEL and diag["systematic"] > shape_tol * R:
        side = ""
        if np.isfinite(diag["side_offset"]):
            side = (f"; the r >= 0 side lies {diag['side_offset'] / R:+.3g} R from the fit "
                    "relative to the r < 0 side")
        why.append(f"the residuals change systematically along the outline (lack-of-fit "
                   f"p = {diag['p']:.2g}, misfit {diag['systematic'] / R:.3g} R{side}): "
                   "a clamshell, or a drop sagging under gravity")
    return "; ".join(why) if why else None

