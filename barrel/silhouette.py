"""The silhouette of an exact barrel seen from the side, and points' distances to it.

Reduced units inside (lengths in fiber radii r), contact angles in degrees; ``Model`` takes
outline points in any unit with the fiber radius R in it. The silhouette is the barrel's meridian
between the contact lines, continued by the bare fiber r = R beyond them, and a point's residual
is its signed geometric distance to it (positive outside the liquid).

The meridian in Carroll's angle phi (``barrel.elliptic``), k^2 = m = 1 - a^2/n^2::

    r(phi) = n Delta,  z(phi) = n E(phi|m) + a F(phi|m),  Delta = sqrt(1 - m sin^2 phi),
    |phi| <= phi_1,   sin^2 phi_1 = (n - c)/(n - a),  cos^2 phi_1 = sin^2 theta / ((n - c)(n - a))

The meridian's speed |dX/dphi| is n + a (from the first integral), so nodes uniform in phi are
uniform in arc length. Each point's foot starts at the nearest node (FOOT_SPACING apart), takes
FOOT_STEPS Newton steps on the curve's second-order Taylor model about it and one on the exact
curve. The residual inside the arc is the distance to the tangent line at the foot, whose error
is of second order in the foot's; at a contact line it is the distance to that corner. The
Jacobian comes from the envelope theorem: minus the unit normal (the unit vector to the point,
at a corner), dotted with the foot's velocity at fixed phi / phi_1, which follows from the
integrals F, E at the foot (``_foot_velocities``).

References
----------
B. J. Carroll, J. Colloid Interface Sci. 57, 488 (1976): the barrel's meridian.
NIST DLMF, chapter 19: Carlson's symmetric integrals and the derivatives in m.
"""

import numpy as np
from scipy.special import elliprd, elliprf

#: Nodes for the feet on the meridian: FOOT_SPACING apart in arc length [r] (at least FOOT_NODES,
#: at most FOOT_NODES_MAX: the limit binds only beyond n ~ 650), and Newton steps on the Taylor
#: model about the nearest. Its error ~ spacing^3 / 48 ~ 3e-3 of the foot, squared by the exact
#: step, leaves residuals of exact points at rounding, 1e-14 r (tests/test_outline.py).
FOOT_NODES = 32
FOOT_NODES_MAX = 4096
FOOT_SPACING = 0.5
FOOT_STEPS = 2
#: Steps of the forward differences of the foot's position in theta [deg] and ln t, used where
#: 1 - m < VELOCITY_MIN_1MM (|a| < 1e-3 n; the analytic dF/dm would lose 6 digits or more).
STEP_DEG = 1e-6
STEP_LOG = 1e-7
VELOCITY_MIN_1MM = 1e-6
#: Steps of the central differences of the scalars (n, a, m, phi_1) in theta [deg] and ln t:
#: truncation ~ step^2, rounding ~ 1e-16 / step, both about 1e-10.
SCALAR_STEP_DEG = 1e-5
SCALAR_STEP_LOG = 1e-5
#: The thickness t = n - 1 [r] the fit may take (fit_profile's bounds; here against overflow).
THICKNESS_BOUNDS = (1e-4, 1e4)

_LOG_THICKNESS = tuple(np.log(THICKNESS_BOUNDS))


def meridian(theta_deg, eps):
    """n, a, m = k^2, phi_1 for thickness eps and contact angle [deg], cancellation-free."""
    th = np.radians(theta_deg)
    n = 1.0 + eps
    omc = 2.0 * np.sin(0.5 * th) ** 2  # 1 - cos theta
    nmc = eps + omc
    npa = eps * (2.0 + eps) / nmc
    nma = (eps * eps + 2.0 * n * omc) / nmc
    a = (np.cos(th) * eps - omc) / nmc
    phi1 = np.arctan2(np.sqrt(nmc / nma), np.sqrt(np.sin(th) ** 2 / (nmc * nma)))
    return n, a, nma * npa / (n * n), phi1


def point(phi, n, a, m):
    """Meridian point (z, r) at Carroll's angle phi, |phi| <= pi/2, reduced units."""
    return point_integrals(phi, n, a, m)[:2]


def point_integrals(phi, n, a, m):
    """(z, r, F, J1) at Carroll's angle phi: the point and the integrals it is made of.

    z = n E(phi|m) + a F(phi|m) = (n + a) F - n m J1, with F = sin(phi) R_F and
    J1 = int sin^2 / Delta = sin^3(phi) R_D / 3 (Carlson's forms at (cos^2 phi, Delta^2, 1),
    DLMF 19.25.5, 19.25.9: one R_F and one R_D).
    """
    s = np.sin(phi)
    x, y = np.cos(phi) ** 2, 1.0 - m * s * s
    F = s * elliprf(x, y, 1.0)
    J1 = s ** 3 * elliprd(x, y, 1.0) / 3.0
    return (n + a) * F - n * m * J1, n * np.sqrt(y), F, J1


def _derivatives(phi, n, a, m):
    """First and second phi-derivatives (dz, dr, d2z, d2r) of the meridian."""
    s, c = np.sin(phi), np.cos(phi)
    delta = np.sqrt(1.0 - m * s * s)
    d_delta = -m * s * c / delta
    dd_delta = -m * (c * c - s * s) / delta + m * s * c * d_delta / delta ** 2
    return (n * delta + a / delta, n * d_delta,
            (n - a / delta ** 2) * d_delta, n * dd_delta)


class Model:
    """Signed distances of outline points to the silhouette, and their Jacobian.

    Parameters
    ----------
    z, r : (N,) float
        Outline points [any unit], r < 0 on the far side of the axis.
    R_given : float or None
        Fiber radius in that unit, or None to make ln R a parameter.
    w : (N,) float
        Weights 1 / sigma of the residuals.

    The parameter vector is p = (theta [deg], ln t, z0 [input unit][, ln R]); theta folds back
    into [0, 180] (``fold``). ``geometry(p)`` caches its last evaluation, so ``residuals`` and
    ``jacobian`` at one p share the feet.
    """

    def __init__(self, z, r, R_given, w):
        self.z, self.rho, self.upper, self.R_given, self.w = z, np.abs(r), r >= 0, R_given, w
        self.free_r = int(R_given is None)
        self.size = 3 + self.free_r
        self._cache = None

    def subset(self, keep):
        r = np.where(self.upper, self.rho, -self.rho)
        return Model(self.z[keep], r[keep], self.R_given, self.w[keep])

    def unpack(self, p):
        """(theta [deg] folded into [0, 180], t, z0, R) of the parameter vector."""
        # clipped against overflow where an unbounded step strays; such a fit is flagged
        R = np.exp(np.clip(p[3], -700.0, 700.0)) if self.free_r else self.R_given
        return fold(p[0])[0], np.exp(np.clip(p[1], *_LOG_THICKNESS)), p[2], R

    def geometry(self, p):
        """Signed distances [input unit], feet, and what they lie on, for parameters p."""
        if self._cache is not None and np.array_equal(self._cache[0], p):
            return self._cache[1]
        theta, eps, z0, R = self.unpack(p)
        n, a, m, phi1 = meridian(theta, eps)
        zeta, rho = (self.z - z0) / R, self.rho / R
        phi, zf, rf, dz, dr, F, J1 = _feet(zeta, rho, n, a, m, phi1)
        speed = np.hypot(dz, dr)
        normal = np.stack([-dr / speed, dz / speed])
        gap = np.stack([zeta - zf, rho - rf])
        along = np.sum(gap * normal, axis=0)
        # inside the arc, the distance to the tangent line at the foot (second order in the
        # foot's error, where |gap| is first order for points close to the curve); at a
        # contact line (clipped foot), the distance to it
        corner = np.abs(phi) >= phi1
        d_arc = np.where(corner, np.where(along >= 0.0, 1.0, -1.0) * np.hypot(*gap), along)
        half = point(phi1, n, a, m)[0]
        fiber = (np.abs(zeta) >= half) & (np.abs(rho - 1.0) < np.abs(d_arc))
        dist = np.where(fiber, rho - 1.0, d_arc)
        safe = np.where(d_arc == 0.0, 1.0, d_arc)
        unit = np.where(corner & (np.abs(d_arc) > 0.0), gap / safe, normal)
        geo = {"dist": dist * R, "phi": phi, "s": phi / phi1, "fiber": fiber, "unit": unit,
               "foot": (zf, rf), "R": R, "theta": theta, "eps": eps,
               "tangent": (dz, dr), "integrals": (F, J1)}
        self._cache = (p.copy(), geo)
        return geo

    def residuals(self, p):
        return self.geometry(p)["dist"] * self.w

    def jacobian(self, p):
        g = self.geometry(p)
        R = g["R"]
        zf, rf = g["foot"]
        ux, uy = g["unit"]
        cols = [-R * (ux * vz + uy * vr) for vz, vr in _foot_velocities(g)]
        cols.append(-ux)  # d/d z0
        if self.free_r:
            cols.append(-R * (ux * zf + uy * rf))  # d/d ln R at fixed reduced foot
        J = np.stack(cols, axis=1)
        J[:, 0] *= fold(p[0])[1]
        fib = g["fiber"]
        J[fib] = 0.0
        if self.free_r:
            J[fib, 3] = -R
        return J * self.w[:, None]


def _foot_velocities(g):
    """d(z, r)/d(theta [deg]) and d(z, r)/d(ln t) of each foot at fixed phi / phi_1 (reduced).

    With z = n E + a F, r = n Delta and phi = (phi / phi_1) phi_1, by the chain rule through
    (n, a, m, phi_1), whose derivatives are central differences of scalars::

        dE/dm = -J1 / 2,   dF/dm = (F - J1 - sin cos / Delta) / (2 (1 - m)),
        dDelta/dm = -sin^2 / (2 Delta)

    (DLMF 19.4.2 in m; E - F = -m J1). dF/dm cancels as m -> 1 (a -> 0: n cos(theta) = 1),
    where the foot's velocity comes from forward differences of the exact point instead.
    """
    theta, eps = g["theta"], g["eps"]
    n, a, m, phi1 = meridian(theta, eps)
    s_fix = g["s"]
    if 1.0 - m < VELOCITY_MIN_1MM:
        out = []
        z0, r0 = g["foot"]
        for dth, deps, step in ((STEP_DEG, 0.0, STEP_DEG), (0.0, eps * STEP_LOG, STEP_LOG)):
            n2, a2, m2, p2 = meridian(theta + dth, eps + deps)
            z2, r2 = point(s_fix * p2, n2, a2, m2)
            out.append(((z2 - z0) / step, (r2 - r0) / step))
        return out
    phi = g["phi"]
    F, J1 = g["integrals"]
    dz_phi, dr_phi = g["tangent"]
    sn, cs = np.sin(phi), np.cos(phi)
    delta = np.sqrt(1.0 - m * sn * sn)
    z_n, z_a = F - m * J1, F  # E and F
    z_m = -0.5 * n * J1 + a * (F - J1 - sn * cs / delta) / (2.0 * (1.0 - m))
    r_n, r_m = delta, -0.5 * n * sn * sn / delta
    out = []
    for dth, deps in ((SCALAR_STEP_DEG, 0.0), (0.0, SCALAR_STEP_LOG * eps)):
        hi = np.array(meridian(theta + dth, eps + deps))
        lo = np.array(meridian(theta - dth, eps - deps))
        dn, da, dm, dphi1 = (hi - lo) / (2.0 * (dth + deps / eps))
        out.append((z_n * dn + z_a * da + z_m * dm + dz_phi * s_fix * dphi1,
                    r_n * dn + r_m * dm + dr_phi * s_fix * dphi1))
    return out


def fold(theta):
    """theta [deg] folded into [0, 180], and d(folded)/d(theta) = +-1.

    The silhouette depends on theta only through cos theta and sin^2 theta, so it is even
    about 0 and 180 deg: an unbounded optimizer may step past them and is folded back.
    """
    t = np.mod(theta, 360.0)
    return (t, 1.0) if t <= 180.0 else (360.0 - t, -1.0)


def _feet(zeta, rho, n, a, m, phi1):
    """Each point's nearest meridian point: Carroll angle (clipped to [-phi_1, phi_1]), the
    point (z, r) there, its phi-derivatives (dz, dr) and its integrals F, J1, all (N,)."""
    # the meridian's speed is |dX/dphi| = n + a: nodes uniform in phi are uniform in arc length
    count = int(np.clip(np.ceil(2.0 * (n + a) * phi1 / FOOT_SPACING) + 1, FOOT_NODES,
                        FOOT_NODES_MAX))
    nodes = np.linspace(-phi1, phi1, count)
    zn, rn = point(nodes, n, a, m)
    j = np.argmin((zeta[:, None] - zn) ** 2 + (rho[:, None] - rn) ** 2, axis=1)
    dz, dr, ddz, ddr = (v[j] for v in _derivatives(nodes, n, a, m))
    ez, er = zn[j] - zeta, rn[j] - rho
    spacing = nodes[1] - nodes[0]
    delta = np.zeros(zeta.size)
    for _ in range(FOOT_STEPS):
        tz, tr = dz + ddz * delta, dr + ddr * delta
        gz = ez + dz * delta + 0.5 * ddz * delta ** 2
        gr = er + dr * delta + 0.5 * ddr * delta ** 2
        slope = tz * tz + tr * tr + gz * ddz + gr * ddr
        delta = delta - (gz * tz + gr * tr) / np.where(slope > 0, slope, tz * tz + tr * tr)
        delta = np.clip(delta, -spacing, spacing)  # the nearest node's cell
    phi = np.clip(nodes[j] + delta, -phi1, phi1)
    # one Newton step on the exact curve: the foot's error goes from the Taylor model's
    # ~spacing^3 to its square
    z, r, _, _ = point_integrals(phi, n, a, m)
    dz, dr, ddz, ddr = _derivatives(phi, n, a, m)
    gz, gr = z - zeta, r - rho
    slope = dz * dz + dr * dr + gz * ddz + gr * ddr
    step = (gz * dz + gr * dr) / np.where(slope > 0, slope, dz * dz + dr * dr)
    phi = np.clip(phi - np.clip(step, -spacing, spacing), -phi1, phi1)
    z, r, F, J1 = point_integrals(phi, n, a, m)
    dz, dr, _, _ = _derivatives(phi, n, a, m)
    return phi, z, r, dz, dr, F, J1
