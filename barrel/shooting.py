"""Exact barrels by shooting the axisymmetric Young-Laplace equation in arclength.

Reduced units throughout: lengths in fiber radii r, areas in r^2, volumes in r^3, energies
in gamma r^2, pressures in gamma / r. Contact angles in degrees.

The meridian is traced from the apex (radius n, tangent parallel to the fiber axis z) towards
the contact line, parametrised by its arclength s, with phi the angle of the tangent from +z
turning towards the axis (phi = 0 at the apex, phi = theta at the contact line)::

    dr/ds   = -sin(phi)
    dz/ds   =  cos(phi)
    dphi/ds =  p - cos(phi) / r                      (Young-Laplace, p = Delta p r / gamma)

    dV/ds   = pi (r^2 - 1) cos(phi)                  (half the volume between fiber and surface)
    dA/ds   = 2 pi r                                 (half the liquid-vapour area)
    dE/ds   = 2 pi (r - cos(theta) cos(phi))         (half of A_LV - cos(theta) A_SL)

The radius is carried as u = r - 1, so drops barely thicker than the fiber keep their digits,
and the energy has its own positive integrand, so A_LV - cos(theta) A_SL is never formed by
subtracting two nearly equal numbers. Because s, not z, is the independent variable,
overhanging meridians (theta > 90 deg, where r(z) is not a graph) need no special treatment.

The Laplace pressure p is the shooting unknown: a bracketed secant iteration adjusts it until
the meridian meets the fiber, r = 1, at the requested contact angle. The residual it drives
to zero is cos(phi) - cos(theta) at the contact line, which is close to linear in p, so the
iteration converges in a few integrations. Carroll's closed form 2 (n - c)/(n^2 - 1) is used
only as the starting guess.

References
----------
B. J. Carroll, "The accurate measurement of contact angle, phase contact areas, drop volume,
and Laplace excess pressure in drop-on-fiber systems", J. Colloid Interface Sci. 57, 488 (1976).
"""

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ._validate import as_float_array, check_range, scalar_or_array, solve_pointwise

#: Runge-Kutta scheme of ``solve_ivp``: eighth order, so tight tolerances stay cheap.
ODE_METHOD = "DOP853"

#: The pressure iteration stops once |cos(phi_end) - cos(theta)| <= PRESSURE_RTOL_FACTOR * rtol,
#: a tenth of the ODE tolerance, so the root-finding error never dominates the ODE error.
PRESSURE_RTOL_FACTOR = 0.1

#: A solve is ``converged`` when the cosine mismatch at the contact line is within
#: CONVERGED_RTOL_FACTOR * rtol (the ODE cannot resolve the contact angle more finely).
CONVERGED_RTOL_FACTOR = 1.0

#: The ODE solver runs at ODE_TOL_FACTOR times the requested ``rtol`` (and never below
#: scipy's floor of 100 machine epsilons). DOP853's local error control lets the global
#: error of these short trajectories (a handful of steps from apex to fiber) reach up to
#: ~90x its own tolerance at near-tangent contacts (theta = 170 deg, n = 100) and ~20x for
#: thin drops; a tenth keeps every output within a few ``rtol`` at ~1.3x the cost.
ODE_TOL_FACTOR = 0.1

#: Relative size of the first secant step in the pressure; the residual is smooth in p far
#: below this scale even at rtol = 1e-4.
SECANT_FIRST_STEP = 1e-4

#: Quantities are read at the crossing phi = theta instead of r = 1 where
#: sin(theta) < TANGENT_RATIO * |p - cos(theta)|: the crossing r = 1 is then at least ten
#: times worse conditioned, and its error starts to grow like the square root of the residual.
TANGENT_RATIO = 0.1

#: Cap on the number of integrations per solve.
MAX_ITERATIONS = 40

#: The integration is stopped at arclength SPAN_FACTOR * (n + 1): the meridian of a barrel
#: is shorter than a half circle of radius n plus a neck, so this is never reached by a
#: trajectory that meets the fiber, and bounds the cost of one that misses it.
SPAN_FACTOR = 8.0


@dataclass(frozen=True)
class ShotBarrel:
    """A barrel on a fiber at zero Bond number, obtained by Young-Laplace shooting.

    Every numeric field is a float (bool, int) for scalar input and an array of the broadcast
    input shape otherwise.

    Attributes
    ----------
    n : apex radius / fiber radius [-]
    contact_angle : requested Young contact angle [deg]
    pressure : Laplace pressure Delta p r / gamma found by shooting [-]
    length : wetted length along the fiber / r (twice the apex-to-contact half-length) [-]
    volume : liquid volume / r^3, V_R [-]
    area_lv : liquid-vapour area / r^2 [-]
    area_sl : wetted solid area 2 pi length / r^2 [-]
    energy : area_lv - cos(theta) area_sl, in units of gamma r^2 [-]
    thickness : reduced maximal thickness n - 1 [-]
    residual : contact-angle mismatch |phi - theta| at the end point of the meridian [rad]
    radius_residual : |r - 1| at the end point of the meridian [-]. The end point is the
        crossing r = 1 (radius_residual = 0), except for near-tangent contacts, where it is
        the better-conditioned crossing phi = theta (residual = 0); see ``shoot``
    converged : whether the shooting met the contact-line condition to the ODE's resolution:
        |cos(phi) - cos(theta)| <= rtol at r = 1, or a pressure bracket narrower than
        rtol / 10 relative; for near-tangent contacts, the point phi = theta within
        rtol min(1, n - 1) of the fiber [bool]
    iterations : number of ODE integrations (shots) [-]
    nfev : total right-hand-side evaluations over all shots [-]
    wall_time : wall-clock time of the solve [s]
    rtol : requested relative accuracy [-]; the ODE solver ran at ODE_TOL_FACTOR * rtol
    method : "shooting"
    """

    n: object
    contact_angle: object
    pressure: object
    length: object
    volume: object
    area_lv: object
    area_sl: object
    energy: object
    thickness: object
    residual: object
    radius_residual: object
    converged: object
    iterations: object
    nfev: object
    wall_time: object
    rtol: float
    method: str = "shooting"


def shoot(n, contact_angle, rtol=1e-10, pressure_guess=None):
    """Barrel with a given apex radius, by shooting the Young-Laplace ODE in arclength.

    Integrates the axisymmetric Young-Laplace equation (module docstring) from the apex,
    r = n with a horizontal tangent, to the first crossing of the fiber, r = 1, with
    ``scipy.integrate.solve_ivp`` (DOP853), and adjusts the Laplace pressure p by a bracketed
    secant iteration until the meridian meets the fiber at the contact angle theta.
    Volume, liquid-vapour area, energy and half-length are integrated as extra components.

    Parameters
    ----------
    n : array_like
        Apex radius / fiber radius [-], n > 1.
    contact_angle : array_like
        Young contact angle [deg], 0 <= theta < 180. Broadcasts against ``n``.
    rtol : float
        Requested relative accuracy of the outputs [-], in [1e-13, 1e-2]. The ODE solver runs
        at ``ODE_TOL_FACTOR * rtol`` (not below 100 machine epsilons), with the absolute
        tolerance of each component that relative tolerance times its natural scale (n - 1
        for the radius and the half-length, (n - 1)^2 (n + 1) for the volume, n (n - 1) for
        the areas). Measured against the closed form, outputs agree to within a few rtol
        (``benchmarks/bench_shooting.py``).
    pressure_guess : array_like, optional
        Starting pressure [-], > 0. Default: Carroll's 2 (n - cos theta)/(n^2 - 1).

    Returns
    -------
    ShotBarrel
        Lengths, volume, areas and energy of the whole drop, with the pressure found, the
        residual reached and the cost.

    Notes
    -----
    A shot whose pressure is too low turns at a neck r_min > 1 (unduloid) before reaching the
    fiber, and is scored by the continuous extension 1 - cos(theta) + (r_min - 1) of the
    residual; one whose pressure is too high loops (nodoid, tangent past 180 deg) and is
    scored -1 - cos(theta) - (r_min - 1). So the iteration brackets the root from any
    positive starting pressure.

    Near theta = 0 and 180 deg the meridian meets the fiber almost tangentially and the
    crossing r = 1 is ill-conditioned (a residual delta moves it by ~ sqrt(delta)). Wherever
    sin(theta) < TANGENT_RATIO |p - cos(theta)|, the quantities are therefore read on the
    converged shot at the crossing phi = theta instead, whose slope is p - cos(theta), and
    the pressure is refined until that point lies on the fiber (the gap r - 1 there, linear in
    p, solved by secant); ``radius_residual`` then reports how far from r = 1 it is.

    References
    ----------
    B. J. Carroll, J. Colloid Interface Sci. 57, 488 (1976).
    """
    start = time.perf_counter()
    n = check_range("n", as_float_array("n", n), low=1.0, low_open=True)
    theta_deg = check_range(
        "contact_angle", as_float_array("contact_angle", contact_angle),
        low=0.0, high=180.0, high_open=True, unit=" deg",
    )
    rtol = float(check_range("rtol", as_float_array("rtol", rtol), low=1e-13, high=1e-2))
    ode_rtol = max(ODE_TOL_FACTOR * rtol, 100.0 * np.finfo(float).eps)
    if pressure_guess is None:
        n, theta_deg = np.broadcast_arrays(n, theta_deg)
        guess = np.full(n.shape, np.nan)
    else:
        guess = check_range(
            "pressure_guess", as_float_array("pressure_guess", pressure_guess),
            low=0.0, low_open=True,
        )
        n, theta_deg, guess = np.broadcast_arrays(n, theta_deg, guess)

    keys = ("pressure", "length", "volume", "area_lv", "energy", "residual",
            "radius_residual", "converged", "iterations", "nfev", "wall_time")
    out = solve_pointwise(n.shape, keys, lambda idx: _shoot_one(
        float(n[idx]), math.radians(float(theta_deg[idx])), rtol, ode_rtol, float(guess[idx])),
        start)

    fields = {k: scalar_or_array(v) for k, v in out.items()}
    return ShotBarrel(
        n=scalar_or_array(n.copy()), contact_angle=scalar_or_array(theta_deg.copy()),
        area_sl=scalar_or_array(2.0 * np.pi * out["length"]), thickness=scalar_or_array(n - 1.0),
        rtol=rtol, **fields,
    )


def _rhs_factory(p, c):
    """Right-hand side for state (u = r - 1, z, phi, V/pi, A/(2 pi), E/(2 pi)) at pressure p."""
    omc = 1.0 - c

    def rhs(s, y):
        u, phi = y[0], y[2]
        r = 1.0 + u
        sp, cp = math.sin(phi), math.cos(phi)
        sh = math.sin(0.5 * phi)
        # r - c cos(phi) = u + (1 - c) + 2 c sin^2(phi/2): three terms, no cancellation
        return [-sp, cp, p - cp / r, u * (2.0 + u) * cp, r, u + omc + 2.0 * c * sh * sh]

    return rhs


def _end(s, y):
    """Zero at the first of: fiber reached (u = 0), neck (phi back to 0), loop (phi = pi).

    One event function for all three, so a step that crosses r = 1 and turns back within
    itself (a near-tangent contact) cannot hide the crossing: before its first turning point
    the meridian's u, phi and pi - phi are all positive, and the minimum falls through zero
    exactly once.
    """
    return min(y[0], y[2], math.pi - y[2])


_end.terminal = True
_end.direction = -1.0


def _integrate(n, c, p, rtol):
    """One shot at pressure p: (score, end state or None, nfev).

    score is cos(phi) - c at the fiber, or its continuous extension for a shot that turns
    at a neck (unduloid, phi back to 0) or loops (nodoid, phi up to pi) before reaching it.
    """
    eps = n - 1.0
    scale = np.array([eps, eps, 1.0, eps * eps * (n + 1.0), n * eps, n * eps])
    sol = solve_ivp(
        _rhs_factory(p, c), (0.0, SPAN_FACTOR * (n + 1.0)), [eps, 0.0, 0.0, 0.0, 0.0, 0.0],
        method=ODE_METHOD, rtol=rtol, atol=rtol * scale, events=_end,
    )
    if not len(sol.t_events[0]):
        return 1.0 - c + float(np.min(sol.y[0])), None, sol.nfev
    end = sol.y_events[0][0]
    u, phi = end[0], end[2]
    which = min((abs(u), 0), (abs(phi), 1), (abs(math.pi - phi), 2))[1]
    if which == 0:
        return math.cos(phi) - c, end, sol.nfev
    if which == 1:
        return 1.0 - c + u, None, sol.nfev
    return -1.0 - c - u, None, sol.nfev


def _angle_readout(n, c, theta, p, ode_rtol):
    """End state where phi = theta on the shot at pressure p (for near-tangent contacts).

    Where the meridian meets the fiber almost tangentially (theta -> 0 or 180 deg), the
    crossing r = 1 is ill-conditioned: a residual delta in cos(theta) moves it by
    ~ sqrt(delta) along the meridian. The crossing phi = theta is then the well-conditioned
    one, its slope being dphi/ds = p - cos(theta) at the contact line, against dr/ds = -sin(theta)
    for the other. At theta = 0 this is the neck, which a shot at the converged pressure may
    reach just outside the fiber. The end state is None if the crossing is not found.
    """
    eps = n - 1.0
    scale = np.array([eps, eps, 1.0, eps * eps * (n + 1.0), n * eps, n * eps])

    def at_angle(s, y):
        return y[2] - theta

    at_angle.terminal = True
    at_angle.direction = math.copysign(1.0, p - c)
    sol = solve_ivp(
        _rhs_factory(p, c), (0.0, SPAN_FACTOR * (n + 1.0)), [eps, 0.0, 0.0, 0.0, 0.0, 0.0],
        method=ODE_METHOD, rtol=ode_rtol, atol=ode_rtol * scale,
        events=(at_angle, _loop_or_void),
    )
    if len(sol.t_events[0]):
        return sol.y_events[0][0], sol.nfev
    return None, sol.nfev


def _refine_at_angle(n, c, theta, p, ode_rtol, hit, stop):
    """Pressure at which the crossing phi = theta lies on the fiber (near-tangent contacts).

    Near tangency the score cos(phi) - cos(theta) at r = 1 is the curvature |p - cos(theta)|
    times the gap between fiber and neck, and for thin drops (n - 1 << 1) the curvature is
    small and the outputs move by ~ gap / (n - 1): a score at the iteration's tolerance can
    leave a relative error of hundreds of rtol (theta = 0, n = 1.13: 13 rtol in the volume).
    Here the unknown is instead the signed gap r - 1 at phi = theta, linear in p, solved by
    secant to ``stop * min(1, n - 1)``. Returns (p, end state, score, shots, nfev), the score
    being |gap| / min(1, n - 1), on the scale of ``stop``; the end state is ``hit`` (and the
    score infinite) if the crossing is never found.
    """
    scale = min(1.0, n - 1.0)
    state, nfev = _angle_readout(n, c, theta, p, ode_rtol)
    if state is None:
        return p, hit, math.inf, 1, nfev
    best = (abs(state[0]), p, state)
    p_prev = u_prev = None
    shots = 1
    while best[0] > stop * scale and shots < MAX_ITERATIONS // 4:
        u = state[0]
        if p_prev is None or u == u_prev:
            p_new = p * (1.0 + SECANT_FIRST_STEP)
        else:
            p_new = p - u * (p - p_prev) / (u - u_prev)
        p_prev, u_prev, p = p, u, p_new
        state, fev = _angle_readout(n, c, theta, p, ode_rtol)
        nfev += fev
        shots += 1
        if state is None:
            break
        if abs(state[0]) < best[0]:
            best = (abs(state[0]), p, state)
    return best[1], best[2], best[0] / scale, shots, nfev


def _loop_or_void(s, y):
    """Zero when the tangent turns past 180 deg or the meridian reaches the axis."""
    return min(math.pi - y[2], 1.0 + y[0])


_loop_or_void.terminal = True
_loop_or_void.direction = -1.0


def _shoot_one(n, theta, rtol, ode_rtol, guess):
    """Shoot one barrel; theta in rad. Returns a dict of ShotBarrel fields."""
    c = math.cos(theta)
    p = guess if math.isfinite(guess) else 2.0 * (n - c) / ((n - 1.0) * (n + 1.0))
    stop = PRESSURE_RTOL_FACTOR * rtol
    nfev = iterations = 0
    lo = hi = None  # pressures with score g > 0 and g < 0 (g decreases with p)
    best = best_hit = None  # (|g|, p, end state) of the best shot, and of the best hit
    p_prev = g_prev = None
    while True:
        g, state, fev = _integrate(n, c, p, ode_rtol)
        nfev += fev
        iterations += 1
        if best is None or abs(g) < best[0]:
            best = (abs(g), p, state)
        if state is not None and (best_hit is None or abs(g) < best_hit[0]):
            best_hit = best
        if g > 0:
            lo = p
        else:
            hi = p
        bracketed = lo is not None and hi is not None
        # Below a relative bracket width of ``stop`` the score is ODE noise, not signal.
        resolved = bracketed and abs(hi - lo) <= stop * p
        if abs(g) <= stop or resolved or iterations >= MAX_ITERATIONS:
            break
        if p_prev is None:
            p_new = p * (1.0 + math.copysign(SECANT_FIRST_STEP, g))
        else:
            denom = g - g_prev
            p_new = p - g * (p - p_prev) / denom if denom != 0.0 else math.nan
        if bracketed:
            if not min(lo, hi) < p_new < max(lo, hi):
                p_new = 0.5 * (lo + hi)
        elif not (math.isfinite(p_new) and p_new > 0.0):
            p_new = 2.0 * p if g > 0 else 0.5 * p
        p_prev, g_prev, p = p, g, p_new

    score, p, state = best
    if math.sin(theta) < TANGENT_RATIO * abs(p - c):
        # the gap, not the cosine mismatch, is what the outputs' accuracy hangs on here
        p, state, score, shots, fev = _refine_at_angle(n, c, theta, p, ode_rtol, state, stop)
        iterations += shots
        nfev += fev
        resolved = False
    elif state is None and best_hit is not None:
        score, p, state = best_hit
    if state is None:
        nan = math.nan
        return dict(pressure=p, length=nan, volume=nan, area_lv=nan, energy=nan,
                    residual=math.inf, radius_residual=math.inf, converged=False,
                    iterations=iterations, nfev=nfev)
    return dict(
        pressure=p,
        length=2.0 * state[1],
        volume=2.0 * math.pi * state[3],
        area_lv=4.0 * math.pi * state[4],
        energy=4.0 * math.pi * state[5],
        residual=abs(state[2] - theta),
        radius_residual=abs(state[0]),
        converged=score <= CONVERGED_RTOL_FACTOR * rtol or resolved,
        iterations=iterations,
        nfev=nfev,
    )
