"""Independent high-precision reference for the exact barrel: mpmath quadrature.

Integrates the first integral of the Young-Laplace equation (DESIGN.md section 2) directly
in r, at ``DPS`` digits, with no use of elliptic integrals::

    dz/dr = (r^2 + a n) / sqrt((n^2 - r^2)(r^2 - a^2)),   a = (n c - 1)/(n - c)

    L/2  = int_1^n dz/dr dr,  V = 2 pi int_1^n (r^2 - 1) dz/dr dr,
    A_LV = 4 pi (n + a) int_1^n r^2 / sqrt((n^2 - r^2)(r^2 - a^2)) dr

(the last from 1 + (dz/dr)^2 = r^2 (n + a)^2 / ((n^2 - r^2)(r^2 - a^2)), an algebraic identity).
The substitution r = n - (n - 1) sin^2(tau) removes the inverse square root at the apex and,
at theta = 0 where the contact line sits on r = a = 1, the one at the contact line too; it keeps
full relative precision for n barely above 1.
"""

import mpmath as mp

DPS = 40


def barrel_reference(eps, theta_deg):
    """Length, volume, area_lv, area_sl, energy for thickness eps = n - 1 and angle [deg].

    ``eps`` and ``theta_deg`` are taken as exact binary floats (converted without rounding).
    """
    # Never below the caller's precision (mpmath's diff raises it for its differences).
    with mp.workdps(max(DPS, mp.mp.dps)):
        eps = mp.mpf(eps)
        th = mp.radians(mp.mpf(theta_deg))
        n = 1 + eps
        c = mp.cos(th)
        a = (n * c - 1) / (n - c)
        one_minus_a = (1 + n) * (1 - c) / (n - c)

        def jac(tau):
            # r = n - eps sin^2, n - r = eps sin^2, r - a = (1 - a) + eps cos^2
            sn, cs = mp.sin(tau), mp.cos(tau)
            r = n - eps * sn * sn
            root = mp.sqrt((n + r) * (r + a) * (one_minus_a + eps * cs * cs))
            # |dr| / sqrt((n^2 - r^2)(r^2 - a^2)) = 2 sqrt(eps) cos(tau) dtau / root
            return r, 2 * mp.sqrt(eps) * cs / root

        def quad(f):
            return mp.quad(lambda t: f(*jac(t)), [0, mp.pi / 4, mp.pi / 2])

        half = quad(lambda r, w: (r * r + a * n) * w)
        vol = 2 * mp.pi * quad(lambda r, w: (r * r - 1) * (r * r + a * n) * w)
        alv = 4 * mp.pi * (n + a) * quad(lambda r, w: r * r * w)
        # Shadow on a plane through the axis: the outer envelope, from r = n down to the
        # contact line, or to the vertical tangent r^2 = -a n where the meridian overhangs.
        if c < 0:
            r_lo = mp.sqrt(-a * n)
            top = n - r_lo

            def env(tau):
                sn, cs = mp.sin(tau), mp.cos(tau)
                r = n - top * sn * sn
                root = mp.sqrt((n + r) * (r + a) * (r_lo - a + top * cs * cs))
                return r, 2 * mp.sqrt(top) * cs / root

            shadow = 4 * mp.quad(lambda t: (lambda r, w: (r - 1) * (r * r + a * n) * w)(*env(t)),
                                 [0, mp.pi / 4, mp.pi / 2])
        else:
            shadow = 4 * quad(lambda r, w: (r - 1) * (r * r + a * n) * w)
        length = 2 * half
        asl = 2 * mp.pi * length
        return {
            "length": length, "volume": vol, "area_lv": alv, "area_sl": asl,
            "energy": alv - c * asl, "projected_area": shadow,
        }
