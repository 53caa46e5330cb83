"""Carroll's exact barrel: an axisymmetric drop on a fiber at zero Bond number.

Reduced units throughout: lengths in fiber radii r, areas in r^2, volumes in r^3,
energies in gamma r^2, pressures in gamma / r. Contact angles in degrees.

The meridian of a barrel with apex radius n and contact angle theta (c = cos theta)
obeys the first integral of the Young-Laplace equation (Carroll 1976)::

    dz/dr = (r^2 + a n) / sqrt((n^2 - r^2)(r^2 - a^2)),   a = (n c - 1) / (n - c)

With k^2 = 1 - a^2/n^2 and r = n sqrt(1 - k^2 sin^2 phi) the contact line r = 1 sits at
phi_1 with sin^2 phi_1 = (n - c)/(n - a) and cos^2 phi_1 = sin^2 theta / ((n - c)(n - a)).
Every quantity is a combination of three positive integrals over [0, phi_1]::

    F  = int 1/Delta            = s R_F(x, y, 1)
    J1 = int sin^2/Delta        = s^3 R_D(x, y, 1) / 3
    K1 = int cos^2/Delta        = F - J1

(Delta = sqrt(1 - k^2 sin^2), s = sin phi_1, x = cos^2 phi_1, y = Delta(phi_1)^2 = 1/n^2,
Carlson's symmetric forms R_F, R_D, DLMF 19.25; F - J1 loses at most log10(log(4 n)) digits,
about one at n = 1e6, as the weight of 1/Delta gathers at phi = pi/2). Grouped as below, the small factors of the
hard corners (n -> 1, theta -> 0, n -> infinity) appear as explicit prefactors, so no
formula subtracts two nearly equal numbers::

    n + a  = (n^2 - 1)/(n - c)
    L      = 2 (n + a) (K1 + a J1 / n)                       wetted length
    A_LV   = 4 pi (n + a) (n K1 + a^2 J1 / n)                 liquid-vapour area
    E      = 4 pi (n + a) ((n - c) K1 - a sin^2(theta) J1 / (n (n - c)))
    V      = 2 pi (n - a) (n + a)^2 / n * I_V,  I_V = int (s^2 - sin^2)(n - (n - a) sin^2)/Delta
    S      = 4 int_0^phi_m (n Delta - 1)(n Delta + a/Delta) dphi       projected area (shadow)
           = 4 (n^2 (phi_m - k^2 (phi_m - sin cos)/2) + a n phi_m - n E(phi_m) - a F(phi_m))
    p      = 2 (n - c)/(n^2 - 1)

The shadow's envelope ends at the contact line (phi_m = phi_1) for theta <= 90 deg; beyond,
at the vertical tangent r^2 = -a n, where Delta^2 = k' = -a/n: the half-period point, with
F(phi_m) = K(k)/2 and E(phi_m) = (E(k) + 1 - k')/2, so only complete integrals are new.

I_V reduces to F, J1 and an elementary term, but that reduction cancels digits when k -> 0
(drops barely thicker than the fiber) or phi_1 -> 0 (thin drops at small angles). Exactly
there the integrand's singularities, at phi = pi/2 +- i arccosh(1/k), lie far from
[0, phi_1] on the scale of the interval, so I_V is integrated by Gauss-Legendre quadrature
instead, wherever the Bernstein-ellipse radius of the nearest singularity is at least
GAUSS_MIN_RHO (the shadow likewise).

``from_volume`` inverts V_R(n) with the slope d log V / d log(n - 1) in closed form:
differentiating under the integral sign (the integrand of I_V vanishes at phi_1),

    dI_V/d eps = int [(s^2)' (n - (n - a) t) + (s^2 - t)(1 - (n - a)' t)] / Delta
                 + (k^2)'/2 int (s^2 - t)(n - (n - a) t) t / Delta^3,        t = sin^2,

which reduces to F, J1, J2 = int sin^4/Delta and
int 1/Delta^3 = (E - k^2 n sin phi_1 cos phi_1)/k'^2 (E = F - k^2 J1); the k'^2 = a^2/n^2
of that last term cancels against the a^2 in (k^2)' = -2 (a/n)(a/n)', so nothing is divided
by 1 - k^2 (``_volume_integral_derivative``). Where I_V is by quadrature, so is its
derivative.

References
----------
B. J. Carroll, "The accurate measurement of contact angle, phase contact areas, drop volume,
and Laplace excess pressure in drop-on-fiber systems", J. Colloid Interface Sci. 57, 488 (1976).
G. McHale, M. I. Newton, B. J. Carroll, "The shape and stability of small liquid drops on
fibers", Oil & Gas Science and Technology 56, 47 (2001).
"""

import functools
from dataclasses import dataclass

import numpy as np
from scipy.special import ellipe, ellipeinc, ellipkinc, ellipkm1, elliprd, elliprf

from ._validate import as_float_array, check_range, scalar_or_array
from ._volume_root import solve_thickness

#: Gauss-Legendre quadrature of I_V is used where the nearest singularity of its integrand
#: has Bernstein-ellipse radius rho >= GAUSS_MIN_RHO for the interval [0, phi_1]; the error of
#: GAUSS_NODES nodes is then of order rho^(-2 GAUSS_NODES) <= 3^-40 ~ 1e-19, below rounding.
#: Where rho < 3, k^2 > 0.5 and phi_1 > 1.1 rad (over n - 1 in [1e-12, 1e7], theta in
#: [0, 179.99] deg), so the reduction to F and J1 loses at most a few bits.
#: Where the interval is short or the singularity far, fewer nodes reach that bound: the error
#: of N nodes is about max|f| r^(-2N) on any Bernstein ellipse E_r with r <= rho, and the
#: integrands' powers of sin^2 (up to the second) grow like exp(phi (r - 1/r)) on E_r for
#: [0, phi]. A point gets the fewest N of GAUSS_TIERS with
#: min_r [phi (r - 1/r) - 2 N log r] <= GAUSS_LOG_ERR = log(3^-40), else GAUSS_NODES.
GAUSS_MIN_RHO = 3.0
GAUSS_NODES = 20
GAUSS_TIERS = (20, 14, 10, 7, 5)
GAUSS_LOG_ERR = -2.0 * GAUSS_NODES * np.log(GAUSS_MIN_RHO)
_GAUSS_RULES = {n: np.polynomial.legendre.leggauss(n) for n in GAUSS_TIERS}


@dataclass(frozen=True)
class Barrel:
    """An exact barrel-shaped drop on a fiber at zero Bond number (reduced units).

    Every field is a float for scalar input and an array of the broadcast input shape
    otherwise.

    Attributes
    ----------
    n : apex radius / fiber radius [-]
    a : Carroll's parameter (n cos theta - 1)/(n - cos theta) [-]
    contact_angle : Young contact angle [deg]
    pressure : Laplace pressure Delta p r / gamma [-]
    length : wetted length along the fiber / r [-]
    volume : liquid volume / r^3 (the reduced volume V_R) [-]
    area_lv : liquid-vapour area / r^2 [-]
    area_sl : wetted solid area / r^2 [-]
    energy : area_lv - cos(theta) area_sl, in units of gamma r^2 [-]
    thickness : reduced maximal thickness n - 1 [-]
    has_inflection : whether the meridian has an inflection point (a n > 1) [bool]
    projected_area : shadow on a plane through the axis / r^2 [-]; a property computed on
        first access (see :attr:`projected_area`), not a dataclass field.
    """

    n: object
    a: object
    contact_angle: object
    pressure: object
    length: object
    volume: object
    area_lv: object
    area_sl: object
    energy: object
    thickness: object
    has_inflection: object

    @functools.cached_property
    def projected_area(self):
        """Shadow of the liquid, fiber excluded, on a plane through the axis / r^2 [-].

        What a flow across the fiber sees. For theta > 90 deg the meridian overhangs the dry
        fiber near the contact line; the shadow then follows the outer envelope, which ends
        at the vertical tangent r^2 = -a n (phi_m), not at the contact line. Computed on
        first access and kept: it costs 0.3-0.4 of the barrel itself, and it reuses
        the barrel's F and J1 when the barrel came from this module. Float or array, like
        the fields.
        """
        eps, theta_deg = np.broadcast_arrays(np.asarray(self.thickness, dtype=np.float64),
                                             np.asarray(self.contact_angle, dtype=np.float64))
        g = _geometry(eps.ravel(), np.deg2rad(theta_deg.ravel()))
        # (F, J1) at phi_1 as _assemble left them; absent on a Barrel built by hand or by
        # dataclasses.replace, whose fields may differ
        core = self.__dict__.get("_core")
        F, J1 = core if core is not None else _integrals(g)
        return scalar_or_array((4.0 * _shadow_integral(g, F, J1)).reshape(eps.shape))

    def profile(self, num=200):
        """Meridian of the drop from one contact line to the other.

        Parameters
        ----------
        num : int
            Number of points (>= 2).

        Returns
        -------
        z, r : ndarray, shape (*shape, num)
            Axial position measured from the apex plane, and distance from the fiber axis,
            both in fiber radii. r = 1 at both ends; z runs from -length/2 to length/2. The
            points are uniform in Carroll's angle phi, so overhanging profiles
            (contact angle > 90 deg) are traced correctly.
        """
        num = int(num)
        if num < 2:
            raise ValueError(f"num must be an integer >= 2, got {num}")
        eps = np.asarray(self.thickness, dtype=np.float64)[..., None]
        theta = np.deg2rad(np.asarray(self.contact_angle, dtype=np.float64))[..., None]
        g = _geometry(eps, theta)
        phi = g["phi1"] * np.linspace(-1.0, 1.0, num)
        n, a, m = g["n"], g["a"], g["m"]
        r = n * np.sqrt(1.0 - m * np.sin(phi) ** 2)
        z = n * ellipeinc(phi, m) + a * ellipkinc(phi, m)
        return z, r


def from_apex(n, contact_angle):
    """Exact barrel with a given apex radius (Carroll 1976).

    Parameters
    ----------
    n : array_like
        Apex radius / fiber radius [-], n > 1.
    contact_angle : array_like
        Young contact angle [deg], 0 <= theta < 180. Broadcasts against ``n``.

    Returns
    -------
    Barrel
        See the module docstring for the formulas.

    Notes
    -----
    The thickness n - 1 is computed as ``n - 1`` (exact in floating point for n <= 2); for
    drops thinner than the spacing of floats near 1, use :func:`from_thickness`.
    """
    n = check_range("n", as_float_array("n", n), low=1.0, low_open=True)
    return from_thickness(n - 1.0, contact_angle)


def from_thickness(thickness, contact_angle):
    """Exact barrel with a given reduced maximal thickness n - 1 (reduced units).

    Parameters
    ----------
    thickness : array_like
        (apex radius - fiber radius) / fiber radius [-], > 0. Passing n - 1 directly keeps
        full relative precision for drops barely thicker than the fiber.
    contact_angle : array_like
        Young contact angle [deg], 0 <= theta < 180.

    Returns
    -------
    Barrel
    """
    eps, theta_deg = _check_inputs("thickness", thickness, contact_angle)
    return _barrel(eps, theta_deg)


def from_volume(volume, contact_angle):
    """Exact barrel of a given reduced volume V_R = V / r^3.

    Parameters
    ----------
    volume : array_like
        Reduced volume V / r^3 [-], > 0.
    contact_angle : array_like
        Young contact angle [deg], 0 <= theta < 180. Broadcasts against ``volume``.

    Returns
    -------
    Barrel
        The barrel whose volume equals ``volume`` to relative 2e-15, or, where the rounding
        of V_R's own evaluation is larger (fat drops), to 6e-15 (``barrel._volume_root``).

    Raises
    ------
    RuntimeError
        If the root finder has not converged (it has not been seen to happen).

    Notes
    -----
    V_R grows monotonically with the apex radius at every contact angle (checked over
    theta in [0, 179.99] deg and n - 1 in [1e-10, 1e7] in the tests), so the barrel is unique.
    The root is found in u = log(n - 1), where log V is close to linear (slope 1 to 3), from
    a tabulated first guess (built on the first call, ~30 ms) by a Halley step and cubic
    Hermite steps with the analytic slope d log V / du: about two volume evaluations per
    point (``barrel._volume_root``).
    """
    vol = check_range("volume", as_float_array("volume", volume), low=0.0, low_open=True)
    theta_deg = check_range(
        "contact_angle", as_float_array("contact_angle", contact_angle),
        low=0.0, high=180.0, high_open=True, unit=" deg",
    )
    vol, theta_deg = np.broadcast_arrays(vol, theta_deg)
    theta_deg1 = theta_deg.ravel()
    theta = np.deg2rad(theta_deg1)
    eps, (F, J1, iv) = solve_thickness(vol.ravel(), theta, _volume_and_slope)
    g = _geometry(eps, theta)
    missing = np.isnan(F)  # the root finder needed no F, J1 where I_V came by quadrature
    if missing.any():
        F_q, J1_q = _integrals(g, missing)
        F, J1 = np.where(missing, F_q, F), np.where(missing, J1_q, J1)
    return _assemble(vol.shape, eps, theta_deg1, g, F, J1, iv)


def inflection_limit(contact_angle):
    """Barrel on the verge of losing its inflection point: n = tan(pi/4 + theta/2).

    Carroll and McHale et al. tied the roll-up of a barrel into a clamshell to the loss of
    the inflection point: barrels with n below this value have none. It is an estimate of
    the true stability limit (which needs the 3D solver).

    Parameters
    ----------
    contact_angle : array_like
        Young contact angle [deg], 0 < theta < 90 (at theta = 0 the limit is the bare fiber,
        n = 1; at theta >= 90 no barrel has an inflection point).

    Returns
    -------
    Barrel
    """
    theta_deg = check_range(
        "contact_angle", as_float_array("contact_angle", contact_angle),
        low=0.0, high=90.0, low_open=True, high_open=True, unit=" deg",
    )
    # tan(pi/4 + t/2) - 1 = 2 sin(t/2) / (cos(t/2) - sin(t/2)), no cancellation near t = 0
    half = 0.5 * np.deg2rad(theta_deg)
    eps = 2.0 * np.sin(half) / (np.cos(half) - np.sin(half))
    return _barrel(eps, theta_deg)


def _check_inputs(name, size, contact_angle):
    """Validate (positive size, contact angle in [0, 180) deg); return broadcast arrays [-], [deg]."""
    size = check_range(name, as_float_array(name, size), low=0.0, low_open=True)
    theta_deg = check_range(
        "contact_angle", as_float_array("contact_angle", contact_angle),
        low=0.0, high=180.0, high_open=True, unit=" deg",
    )
    return np.broadcast_arrays(size, theta_deg)


def _geometry(eps, theta):
    """Carroll's parameters for thickness eps = n - 1 and angle theta [rad], cancellation-free."""
    n = 1.0 + eps
    sh, ch = np.sin(0.5 * theta), np.cos(0.5 * theta)
    omc = 2.0 * sh * sh  # 1 - cos theta
    nmc = eps + omc  # n - c
    npa = eps * (2.0 + eps) / nmc  # n + a = (n^2 - 1)/(n - c)
    nma = (eps * eps + 2.0 * n * omc) / nmc  # n - a = ((n-1)^2 + 2n(1-c))/(n - c)
    c = (ch - sh) * (ch + sh)
    a = (c * eps - omc) / nmc  # (n c - 1)/(n - c)
    s1sq = nmc / nma  # sin^2 phi_1
    sin2 = 4.0 * (sh * ch) ** 2
    x = sin2 / (nmc * nma)  # cos^2 phi_1
    s1, c1 = np.sqrt(s1sq), np.sqrt(x)
    return {
        "eps": eps, "n": n, "c": c, "omc": omc, "sin2": sin2,
        "nmc": nmc, "npa": npa, "nma": nma, "a": a,
        "m": nma * npa / (n * n),  # k^2
        "kp": np.abs(a) / n,  # k' = sqrt(1 - k^2)
        "s1sq": s1sq, "x": x, "s1": s1, "c1": c1, "phi1": np.arctan2(s1, c1),
    }


def _integrals(g, where=None):
    """F and J1 at phi_1 from Carlson's forms; given a mask ``where``, only there (else NaN)."""
    if where is not None:
        F, J1 = np.full(g["n"].shape, np.nan), np.full(g["n"].shape, np.nan)
        idx = np.flatnonzero(where)
        F[idx], J1[idx] = _integrals({k: g[k][idx] for k in ("n", "x", "s1", "s1sq")})
        return F, J1
    y = 1.0 / (g["n"] * g["n"])
    F = g["s1"] * elliprf(g["x"], y, 1.0)
    J1 = g["s1"] * g["s1sq"] * elliprd(g["x"], y, 1.0) / 3.0
    return F, J1


def _bernstein_rho(phi, g):
    """Bernstein-ellipse radius, for [0, phi], of the integrands' singularity pi/2 + i arccosh(1/k).

    With w that point mapped to [-1, 1], rho + 1/rho = |w - 1| + |w + 1|: no complex
    arithmetic needed.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        # arccosh(1/k) = log((1 + k')/k); m may exceed 1 by rounding when a ~ 0, the
        # singularity is then on the real axis at pi/2
        beta = np.maximum(np.log1p(g["kp"]) - 0.5 * np.log(g["m"]), 0.0)
        re = np.pi / phi - 1.0
        im2 = (2.0 * beta / phi) ** 2
        total = np.sqrt((re - 1.0) ** 2 + im2) + np.sqrt((re + 1.0) ** 2 + im2)
        return 0.5 * (total + np.sqrt(total * total - 4.0))


def _gauss_legendre(upper, rho, integrand, *params):
    """Elementwise int_0^upper integrand(sin^2 phi, *params) dphi by Gauss-Legendre.

    ``rho`` is each point's Bernstein radius (all >= GAUSS_MIN_RHO); the node count per
    point follows GAUSS_TIERS. ``integrand`` returns a tuple of values at the nodes; their
    integrals come back as a tuple.
    """
    count = _gauss_node_count(upper, rho)
    out = None
    for nodes in GAUSS_TIERS:
        idx = np.flatnonzero(count == nodes)
        if idx.size == 0:
            continue
        half = 0.5 * upper[idx]
        args = [p[idx] for p in params]
        acc = None
        for xi, wi in zip(*_GAUSS_RULES[nodes]):
            val = integrand(np.sin(half * (1.0 + xi)) ** 2, *args)
            acc = [wi * v for v in val] if acc is None else [u + wi * v for u, v in zip(acc, val)]
        out = tuple(np.empty(upper.shape) for _ in acc) if out is None else out
        for o, u in zip(out, acc):
            o[idx] = half * u
    return out


def _gauss_node_count(upper, rho):
    """Nodes of GAUSS_TIERS per point of [0, upper] with Bernstein radius rho (>= GAUSS_MIN_RHO)."""
    count = np.full(upper.shape, GAUSS_NODES)
    for nodes in sorted(GAUSS_TIERS, reverse=True)[1:]:
        # the best ellipse for the estimate: d/dr [phi (r - 1/r) - 2 N log r] = 0, or rho
        r = np.minimum(rho, (nodes + np.sqrt(nodes * nodes - upper * upper)) / upper)
        count[upper * (r - 1.0 / r) - 2.0 * nodes * np.log(r) <= GAUSS_LOG_ERR] = nodes
    return count


def _derivatives(g):
    """d/d eps at fixed theta of a, n - a, n + a, sin^2 phi_1 and m = k^2."""
    n, a, nmc, nma = g["n"], g["a"], g["nmc"], g["nma"]
    # a' = (c - a)/(n - c) with c - a = sin^2 theta/(n - c), and (s^2)' = 2 (c - a)/(n - a)^2
    # from s^2 = (n - c)/(n - a): both free of the cancellations of their textbook forms
    da = g["sin2"] / (nmc * nmc)
    return {
        "a": da, "nma": 1.0 - da, "npa": 1.0 + da,
        "s1sq": 2.0 * g["sin2"] / (nmc * nma * nma),
        "m": -2.0 * a * (n * da - a) / n ** 3,  # m = 1 - a^2/n^2
    }


def _volume_integral(g, F, J1, slope=False, rho=None):
    """I_V = int_0^phi1 (s1^2 - sin^2)(n - (n - a) sin^2)/Delta dphi, and d log V / d log eps.

    Returns I_V, and with ``slope`` also the slope d log V / d log(n - 1) at fixed theta.
    F and J1 are used only where the Bernstein radius ``rho`` of [0, phi_1] (computed if not
    given) is below GAUSS_MIN_RHO; elsewhere they may be NaN.
    """
    n, m, nma, s1sq, c = g["n"], g["m"], g["nma"], g["s1sq"], g["c"]
    d = _derivatives(g) if slope else None
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # J2 = int sin^4/Delta from d/dphi(sin cos Delta) = 1 - 2(1+k^2) sin^2 + 3 k^2 sin^4;
        # (where m -> 0 this cancels, and the Gauss branch below replaces it)
        J2 = (g["s1"] * g["c1"] / n - F + 2.0 * (1.0 + m) * J1) / (3.0 * m)
        iv = n * s1sq * F - (2.0 * n - c) * J1 + nma * J2
        if slope:
            div = _volume_integral_derivative(g, d, F, J1, J2)
    rho = _bernstein_rho(g["phi1"], g) if rho is None else rho
    gauss = np.flatnonzero(rho >= GAUSS_MIN_RHO)
    if gauss.size:
        params = [q[gauss] for q in (s1sq, n, nma, m)]
        if slope:
            params += [d[k][gauss] for k in ("s1sq", "nma", "m")]
        res = _gauss_legendre(g["phi1"][gauss], rho[gauss], _volume_integrands, *params)
        iv[gauss] = res[0]
        if slope:
            div[gauss] = res[1]
    if not slope:
        return iv
    eps = g["eps"]  # not n - 1, which has lost digits for thin drops
    dlog_prefactor = d["nma"] / nma + 2.0 * d["npa"] / g["npa"] - 1.0 / n
    return iv, eps * (dlog_prefactor + div / iv)


def _volume_integrands(t, s1sq, n, nma, m, *deriv):
    """I_V's integrand at t = sin^2 phi and, given d/d eps of (s1^2, n - a, m), its derivative."""
    delta2 = 1.0 - m * t
    rdelta = 1.0 / np.sqrt(delta2)
    p = (s1sq - t) * (n - nma * t)
    if not deriv:
        return (p * rdelta,)
    ds, dnma, dm = deriv
    dp = ds * (n - nma * t) + (s1sq - t) * (1.0 - dnma * t) + 0.5 * dm * p * t / delta2
    return p * rdelta, dp * rdelta


def _volume_integral_derivative(g, d, F, J1, J2):
    """d I_V / d eps at fixed theta, reduced to F, J1, J2 (the closed-form branch).

    Differentiating under the integral (the integrand vanishes at phi_1) gives a part in
    t^j/Delta and (m'/2) int P(t) t / Delta^3, P = (s1^2 - t)(n - (n - a) t). Dividing
    P(t) t by 1 - m t leaves a quadratic over Delta plus R/Delta^3, and R m' is a multiple
    of a^2 = n^2 (1 - m), so int 1/Delta^3 = (E - m sin cos/Delta)/(1 - m) enters without
    its 1/(1 - m): the formula stays finite where k -> 1.
    """
    n, a, m, nma, npa, s1sq = g["n"], g["a"], g["m"], g["nma"], g["npa"], g["s1sq"]
    E = F - m * J1
    q2 = -nma / m
    q1 = (n * a / npa + g["nmc"]) / m
    q0 = n * a / (m * nma * npa ** 2)
    return (d["s1sq"] * (n * F - nma * J1) + (s1sq * F - J1) - d["nma"] * (s1sq * J1 - J2)
            + 0.5 * d["m"] * (q0 * F + q1 * J1 + q2 * J2)
            + (n * d["a"] - a) * (E - m * n * g["s1"] * g["c1"]) / (m * nma * npa ** 2))


def _shadow_integral(g, F, J1):
    """I_S = int_0^phi_m (n Delta - 1)(n Delta + a/Delta) dphi, a quarter of the shadow area.

    Where theta <= 90 deg the envelope ends at the contact line, phi_m = phi_1, and F, E
    there are the barrel's own. Where theta > 90 deg it ends at the vertical tangent
    r^2 = -a n, i.e. Delta^2 = k' = -a/n: the half-period point, where F = K/2 and
    E = (E(k) + 1 - k')/2 need only the complete integrals.
    """
    n, a, m, nma, npa = g["n"], g["a"], g["m"], g["nma"], g["npa"]
    phim, sm, cm = g["phi1"].copy(), g["s1"].copy(), g["c1"].copy()
    Fm, Em = F.copy(), F - m * J1
    over = np.flatnonzero(g["c"] < 0.0)
    if over.size:
        kp = g["kp"][over]
        Fm[over] = 0.5 * ellipkm1(kp * kp)
        Em[over] = 0.5 * (ellipe(1.0 - kp * kp) + 1.0 - kp)
        sm[over], cm[over] = np.sqrt(1.0 / (1.0 + kp)), np.sqrt(kp / (1.0 + kp))
        phim[over] = np.arctan2(sm[over], cm[over])
    # n^2 int Delta^2 + a n phi - n E - a F, with int Delta^2 = phi - m (phi - sin cos)/2
    d2 = phim - 0.5 * m * (phim - sm * cm)
    out = n * n * d2 + a * n * phim - n * Em - a * Fm
    rho = _bernstein_rho(phim, g)
    gauss = np.flatnonzero(rho >= GAUSS_MIN_RHO)
    if gauss.size:
        # positive factors: (n Delta - 1)(n Delta + a/Delta)
        #   = (n - a)(n + a)^2 (s1^2 - sin^2)(n - (n - a) sin^2) / (n Delta (n Delta + 1))
        (quad,) = _gauss_legendre(phim[gauss], rho[gauss], _shadow_integrand,
                                  *[q[gauss] for q in (g["s1sq"], n, nma, m)])
        out[gauss] = nma[gauss] * npa[gauss] ** 2 * quad
    return out


def _shadow_integrand(t, s1sq, n, nma, m):
    """I_S's integrand over (n - a)(n + a)^2 at t = sin^2 phi, as a 1-tuple."""
    nd = n * np.sqrt(1.0 - m * t)
    return ((s1sq - t) * (n - nma * t) / (nd * (nd + 1.0)),)


def _barrel(eps, theta_deg):
    """Assemble a Barrel from validated, broadcast arrays eps = n - 1 and theta [deg]."""
    eps1, theta_deg1 = eps.ravel(), theta_deg.ravel()
    g = _geometry(eps1, np.deg2rad(theta_deg1))
    F, J1 = _integrals(g)
    return _assemble(eps.shape, eps1, theta_deg1, g, F, J1, _volume_integral(g, F, J1))


def _assemble(shape, eps, theta_deg, g, F, J1, iv):
    """Barrel of ``shape`` from 1-d eps, theta [deg], their geometry, F, J1 and I_V."""
    n, a, npa, nmc = g["n"], g["a"], g["npa"], g["nmc"]
    K1 = F - J1
    length = 2.0 * npa * (K1 + a * J1 / n)
    fields = {
        "n": n, "a": a, "contact_angle": theta_deg,
        "pressure": 2.0 * nmc / (eps * (2.0 + eps)),
        "length": length,
        "volume": _volume(g, iv),
        "area_lv": 4.0 * np.pi * npa * (n * K1 + a * a * J1 / n),
        "area_sl": 2.0 * np.pi * length,
        "energy": 4.0 * np.pi * npa * (nmc * K1 - a * g["sin2"] * J1 / (n * nmc)),
        "thickness": eps,
        "has_inflection": a * n > 1.0,
    }
    barrel = Barrel(**{key: scalar_or_array(val.reshape(shape)) for key, val in fields.items()})
    object.__setattr__(barrel, "_core", (F, J1))  # for projected_area, if it is asked for
    return barrel


def _volume(g, iv):
    """V_R from the geometry and I_V."""
    return 2.0 * np.pi * g["nma"] * g["npa"] ** 2 / g["n"] * iv


def _volume_and_slope(eps, theta, slope):
    """V_R, d log V_R / d log eps (if ``slope``, else None) and (F, J1, I_V), for 1-d eps and
    theta [rad]: what the root finder needs. F and J1 are NaN where I_V is by quadrature."""
    g = _geometry(eps, theta)
    rho = _bernstein_rho(g["phi1"], g)
    F, J1 = _integrals(g, rho < GAUSS_MIN_RHO)
    res = _volume_integral(g, F, J1, slope=slope, rho=rho)
    iv, s = res if slope else (res, None)
    return _volume(g, iv), s, (F, J1, iv)
