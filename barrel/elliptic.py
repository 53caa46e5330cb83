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
    p      = 2 (n - c)/(n^2 - 1)

I_V reduces to F, J1 and an elementary term, but that reduction cancels digits when k -> 0
(drops barely thicker than the fiber) or phi_1 -> 0 (thin drops at small angles). Exactly
there the integrand's singularities, at phi = pi/2 +- i arccosh(1/k), lie far from
[0, phi_1] on the scale of the interval, so I_V is integrated by Gauss-Legendre quadrature
instead, wherever the Bernstein-ellipse radius of the nearest singularity is at least
GAUSS_MIN_RHO.

References
----------
B. J. Carroll, "The accurate measurement of contact angle, phase contact areas, drop volume,
and Laplace excess pressure in drop-on-fiber systems", J. Colloid Interface Sci. 57, 488 (1976).
G. McHale, M. I. Newton, B. J. Carroll, "The shape and stability of small liquid drops on
fibers", Oil & Gas Science and Technology 56, 47 (2001).
"""

from dataclasses import dataclass

import numpy as np
from scipy.special import ellipeinc, ellipkinc, elliprd, elliprf

from ._validate import as_float_array, check_range, scalar_or_array

#: Gauss-Legendre quadrature of I_V is used where the nearest singularity of its integrand
#: has Bernstein-ellipse radius rho >= GAUSS_MIN_RHO for the interval [0, phi_1]; the error of
#: GAUSS_NODES nodes is then of order rho^(-2 GAUSS_NODES) <= 3^-40 ~ 1e-19, below rounding.
#: Where rho < 3, k^2 > 0.5 and phi_1 > 1.1 rad (over n - 1 in [1e-12, 1e7], theta in
#: [0, 179.99] deg), so the reduction to F and J1 loses at most a few bits.
GAUSS_MIN_RHO = 3.0
GAUSS_NODES = 20
_GL_X, _GL_W = np.polynomial.legendre.leggauss(GAUSS_NODES)

#: Relative volume tolerance of ``from_volume``'s root finder, and its iteration cap.
VOLUME_RTOL = 2e-15
VOLUME_MAXITER = 100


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
    projected_area : shadow of the liquid, fiber excluded, on a plane through the axis / r^2 [-]
        (what a flow across the fiber sees). For theta > 90 deg the meridian overhangs the dry
        fiber near the contact line; the shadow then follows the outer envelope, which ends at
        the vertical tangent r^2 = -a n (phi_m), not at the contact line.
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
    projected_area: object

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
        phi1 = np.arctan2(np.sqrt(g["s1sq"]), np.sqrt(g["x"]))
        phi = phi1 * np.linspace(-1.0, 1.0, num)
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
        The barrel whose volume equals ``volume`` to relative ``VOLUME_RTOL``.

    Notes
    -----
    V_R grows monotonically with the apex radius at every contact angle (checked over
    theta in [0, 179.99] deg and n - 1 in [1e-10, 1e7] in the tests), so the barrel is unique.
    The root is found in u = log(n - 1), where log V is close to linear (slope 2 for thin
    drops, 3 for fat ones), by a bracketed, Illinois-modified secant iteration.
    """
    vol = check_range("volume", as_float_array("volume", volume), low=0.0, low_open=True)
    theta_deg = check_range(
        "contact_angle", as_float_array("contact_angle", contact_angle),
        low=0.0, high=180.0, high_open=True, unit=" deg",
    )
    vol, theta_deg = np.broadcast_arrays(vol, theta_deg)
    eps = _solve_thickness(vol.ravel(), np.deg2rad(theta_deg.ravel())).reshape(vol.shape)
    return _barrel(eps, theta_deg)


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
    c = np.cos(theta)
    omc = 2.0 * np.sin(0.5 * theta) ** 2  # 1 - cos theta
    sin2 = np.sin(theta) ** 2
    nmc = eps + omc  # n - c
    npa = eps * (2.0 + eps) / nmc  # n + a = (n^2 - 1)/(n - c)
    nma = (eps * eps + 2.0 * n * omc) / nmc  # n - a = ((n-1)^2 + 2n(1-c))/(n - c)
    a = (c * eps - omc) / nmc  # (n c - 1)/(n - c)
    return {
        "n": n, "c": c, "sin2": sin2, "nmc": nmc, "npa": npa, "nma": nma, "a": a,
        "m": nma * npa / (n * n),  # k^2
        "s1sq": nmc / nma,  # sin^2 phi_1
        "x": sin2 / (nmc * nma),  # cos^2 phi_1
    }


def _integrals(g):
    """F, J1, K1 at phi_1 from Carlson's forms."""
    n, x = g["n"], g["x"]
    y = 1.0 / (n * n)
    s = np.sqrt(g["s1sq"])
    F = s * elliprf(x, y, 1.0)
    J1 = s * g["s1sq"] * elliprd(x, y, 1.0) / 3.0
    return F, J1, F - J1


def _volume_integral(g, F, J1):
    """I_V = int_0^phi1 (s1^2 - sin^2)(n - (n - a) sin^2)/Delta dphi."""
    n, m, nma, s1sq = g["n"], g["m"], g["nma"], g["s1sq"]
    out = np.empty(np.shape(m))
    phi1 = np.arctan2(np.sqrt(s1sq), np.sqrt(g["x"]))
    small = _bernstein_rho(phi1, m) >= GAUSS_MIN_RHO
    big = ~small
    if big.any():
        # J2 = int sin^4/Delta from d/dphi(sin cos Delta) = 1 - 2(1+k^2) sin^2 + 3 k^2 sin^4
        mb, Fb, Jb = m[big], F[big], J1[big]
        sb = np.sqrt(s1sq[big])
        tail = sb * np.sqrt(g["x"][big]) / n[big]  # sin cos Delta at phi_1, Delta = 1/n
        J2 = (tail - Fb + 2.0 * (1.0 + mb) * Jb) / (3.0 * mb)
        out[big] = n[big] * s1sq[big] * Fb - (2.0 * n[big] - g["c"][big]) * Jb + nma[big] * J2
    if small.any():
        ms, ns, nmas, s1s = m[small], n[small], nma[small], s1sq[small]
        out[small] = _gauss_legendre(
            phi1[small], lambda sin2: (s1s - sin2) * (ns - nmas * sin2) / np.sqrt(1.0 - ms * sin2))
    return out


def _gauss_legendre(upper, integrand):
    """int_0^upper integrand(sin^2 phi) dphi, GAUSS_NODES-point Gauss-Legendre, elementwise."""
    half = 0.5 * upper
    acc = np.zeros(np.shape(upper))
    for xi, wi in zip(_GL_X, _GL_W):
        acc += wi * integrand(np.sin(half * (1.0 + xi)) ** 2)
    return half * acc


def _bernstein_rho(phi1, m):
    """Bernstein-ellipse radius, for [0, phi1], of the singularity pi/2 + i arccosh(1/k)."""
    with np.errstate(divide="ignore"):
        # m may exceed 1 by rounding when a ~ 0; the singularity is then at pi/2
        star = 0.5 * np.pi + 1j * np.arccosh(np.maximum(1.0 / np.sqrt(m), 1.0))
    z = star / (0.5 * phi1) - 1.0
    root = np.sqrt(z * z - 1.0)
    return np.maximum(np.abs(z + root), np.abs(z - root))


def _shadow_integral(g):
    """I_S = int_0^phi_m (n Delta - 1)(n Delta + a/Delta) dphi, a quarter of the shadow area."""
    n, a, m, nma, npa, c = g["n"], g["a"], g["m"], g["nma"], g["npa"], g["c"]
    overhang = c < 0.0
    # envelope end: vertical tangent, sin^2 = n/(n - a), cos^2 = -a/(n - a), where theta > 90
    ssq = np.where(overhang, n / nma, g["s1sq"])
    xsq = np.where(overhang, -a / nma, g["x"])
    phim = np.arctan2(np.sqrt(ssq), np.sqrt(xsq))
    s1sq = g["s1sq"]
    out = np.empty(np.shape(m))
    small = _bernstein_rho(phim, m) >= GAUSS_MIN_RHO
    big = ~small
    if big.any():
        # n^2 int Delta^2 + a n phi - n E - a F, with int Delta^2 = phi - m (phi - sin cos)/2
        nb, ab, mb, pb = n[big], a[big], m[big], phim[big]
        sb, xb = np.sqrt(ssq[big]), xsq[big]
        yb = 1.0 - mb * ssq[big]
        Fb = sb * elliprf(xb, yb, 1.0)
        Eb = Fb - mb * sb * ssq[big] * elliprd(xb, yb, 1.0) / 3.0
        d2 = pb - 0.5 * mb * (pb - sb * np.sqrt(xb))
        out[big] = nb * nb * d2 + ab * nb * pb - nb * Eb - ab * Fb
    if small.any():
        # positive factors: (n Delta - 1)(n Delta + a/Delta)
        #   = (n - a)(n + a)^2 (s1^2 - sin^2)(n - (n - a) sin^2) / (n Delta (n Delta + 1))
        ns, ms, nmas, s1s = n[small], m[small], nma[small], s1sq[small]

        def integrand(sin2):
            nd = ns * np.sqrt(1.0 - ms * sin2)
            return (s1s - sin2) * (ns - nmas * sin2) / (nd * (nd + 1.0))

        out[small] = nmas * npa[small] ** 2 * _gauss_legendre(phim[small], integrand)
    return out


def _volume(eps, theta):
    """Reduced volume for thickness eps and angle theta [rad] (1-d arrays)."""
    g = _geometry(eps, theta)
    F, J1, _ = _integrals(g)
    return 2.0 * np.pi * g["nma"] * g["npa"] ** 2 / g["n"] * _volume_integral(g, F, J1)


def _barrel(eps, theta_deg):
    """Assemble a Barrel from validated, broadcast arrays eps = n - 1 and theta [deg]."""
    shape = eps.shape
    eps1, theta_deg1 = eps.ravel(), theta_deg.ravel()
    g = _geometry(eps1, np.deg2rad(theta_deg1))
    F, J1, K1 = _integrals(g)
    n, a, npa, nmc = g["n"], g["a"], g["npa"], g["nmc"]
    length = 2.0 * npa * (K1 + a * J1 / n)
    area_lv = 4.0 * np.pi * npa * (n * K1 + a * a * J1 / n)
    energy = 4.0 * np.pi * npa * (nmc * K1 - a * g["sin2"] * J1 / (n * nmc))
    volume = 2.0 * np.pi * g["nma"] * npa ** 2 / n * _volume_integral(g, F, J1)
    pressure = 2.0 * nmc / (eps1 * (2.0 + eps1))
    fields = {
        "n": n, "a": a, "contact_angle": theta_deg1, "pressure": pressure,
        "length": length, "volume": volume, "area_lv": area_lv,
        "area_sl": 2.0 * np.pi * length, "energy": energy, "thickness": eps1,
        "has_inflection": a * n > 1.0,
        "projected_area": 4.0 * _shadow_integral(g),
    }
    return Barrel(**{key: scalar_or_array(val.reshape(shape)) for key, val in fields.items()})


def _solve_thickness(vol, theta):
    """Thickness eps with V(eps, theta) = vol, 1-d arrays, by bracketed Illinois secant in log eps."""
    target = np.log(vol)

    def f(idx):
        return np.log(_volume(np.exp(u[idx]), theta[idx])) - target[idx]

    # Bracket: V ~ C eps^2 for thin drops and ~ eps^3 for fat ones, so start from the
    # fat-drop guess and step outwards by factors that keep the bracket tight.
    u0 = np.log(np.maximum(np.cbrt(vol / 4.0), 1e-3))
    lo = np.full_like(vol, np.nan)
    hi = np.full_like(vol, np.nan)
    flo = np.full_like(vol, np.nan)
    fhi = np.full_like(vol, np.nan)
    u = u0.copy()
    step = np.full_like(vol, 2.0)
    todo = np.arange(vol.size)
    for _ in range(VOLUME_MAXITER):
        if todo.size == 0:
            break
        fu = f(todo)
        neg = fu < 0
        lo[todo[neg]], flo[todo[neg]] = u[todo[neg]], fu[neg]
        hi[todo[~neg]], fhi[todo[~neg]] = u[todo[~neg]], fu[~neg]
        done = np.isfinite(lo[todo]) & np.isfinite(hi[todo])
        move = todo[~done]
        u[move] = np.where(np.isfinite(lo[move]), u[move] + step[move], u[move] - step[move])
        step[move] *= 2.0
        todo = move
    if todo.size:
        raise RuntimeError(f"from_volume could not bracket volume {vol[todo[0]]!r}")

    # Illinois: regula falsi that halves the stale end's function value.
    u = lo - flo * (hi - lo) / (fhi - flo)
    side = np.zeros(vol.size, dtype=np.int8)
    todo = np.arange(vol.size)
    for _ in range(VOLUME_MAXITER):
        fu = f(todo)
        ok = (np.abs(fu) <= VOLUME_RTOL) | (hi[todo] - lo[todo] <= 4e-16 * np.abs(u[todo]))
        t = todo[~ok]
        fu = fu[~ok]
        neg = fu < 0
        tn, tp = t[neg], t[~neg]
        lo[tn], flo[tn] = u[tn], fu[neg]
        fhi[tn] = np.where(side[tn] == -1, 0.5 * fhi[tn], fhi[tn])
        side[tn] = -1
        hi[tp], fhi[tp] = u[tp], fu[~neg]
        flo[tp] = np.where(side[tp] == 1, 0.5 * flo[tp], flo[tp])
        side[tp] = 1
        u[t] = lo[t] - flo[t] * (hi[t] - lo[t]) / (fhi[t] - flo[t])
        todo = t
        if todo.size == 0:
            break
    if todo.size:
        raise RuntimeError(
            f"from_volume did not converge for volume {vol[todo[0]]!r} "
            f"within {VOLUME_MAXITER} iterations"
        )
    return np.exp(u)
