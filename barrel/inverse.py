"""Carroll's inverse problem: the barrel, hence the contact angle, from measured dimensions.

Reduced units: lengths in fiber radii r, volumes in r^3, contact angles in degrees. Every
function also takes ``fiber_radius``; the measured dimensions are then in its unit (metres,
pixels, ...) and are divided by it once, at the edge.

A photograph of a barrel gives its wetted length L and its maximal thickness t = n - 1 (the
apex's height above the fiber surface, over r); a syringe may give its volume V instead of one
of them. Two of (L, t, V) fix the barrel. At fixed thickness, L and V fall strictly as the
contact angle grows, and at fixed volume so does L (checked on grids over theta in
[0, 179.99] deg, t in [1e-6, 1e4] and V_R in [1e-4, 1e6] in ``tests/test_inverse.py``), so each
pair has at most one barrel, found by a bracketed root search in theta alone:

    L(t, theta) = L_measured,   V(t, theta) = V_measured,   L(V, theta) = L_measured

on theta in [0, THETA_MAX]. It exists exactly when the measured quantity lies in
(q(THETA_MAX), q(0)]: a length longer than the theta = 0 barrel of that thickness, or shorter than
the theta = THETA_MAX one, belongs to no barrel. ``errors="raise"`` (the default) reports such an
entry with a ``ValueError`` naming both dimensions and the range the first one must lie in;
``errors="nan"`` returns NaN in every float field of that entry instead (and ``has_inflection``
False), so ``numpy.isnan(b.contact_angle)`` is the flag.

How much a measurement error costs is :func:`sensitivity`: at small contact angles and large
drops the length hardly depends on theta (a fat barrel is nearly a sphere whichever the angle),
and a 1 % error in L or t moves theta by tens of degrees.

References
----------
B. J. Carroll, J. Colloid Interface Sci. 57, 488 (1976): the barrel, and the contact angle from
its length and thickness.
"""

from dataclasses import dataclass, fields

import numpy as np

from ._validate import as_float_array, check_range, scalar_or_array
from .elliptic import Barrel, from_thickness, from_volume

#: Largest contact angle searched [deg]: the forward closed form is checked up to here (README).
THETA_MAX = 179.99
#: The root search stops when log(measured quantity) is matched to this, or the bracket in theta
#: is a few ulps wide; the iteration cap is never reached in the tests (about 10 are used).
INVERSE_RTOL = 2e-15
INVERSE_MAXITER = 100
#: Steps of the finite differences in :func:`sensitivity`: in log thickness [-] and in theta [deg].
#: Second-order differences: truncation ~ step^2, rounding ~ 1e-15 / step, both below 1e-7.
SENSITIVITY_STEP_LOG = 1e-4
SENSITIVITY_STEP_DEG = 1e-4

_ERRORS = ("raise", "nan")


def from_dimensions(length, thickness, fiber_radius=None, errors="raise"):
    """The barrel with a measured wetted length and maximal thickness (Carroll's method).

    Parameters
    ----------
    length : array_like
        Wetted length along the fiber, contact line to contact line: [r], or in the unit of
        ``fiber_radius`` when it is given. > 0.
    thickness : array_like
        Maximal thickness n - 1: the apex's height above the fiber surface (half the drop's
        largest diameter minus the fiber radius), [r] or the unit of ``fiber_radius``. > 0.
        Broadcasts against ``length``.
    fiber_radius : float, optional
        Fiber radius in the unit of ``length`` and ``thickness`` (e.g. [m]); reduced input
        when omitted.
    errors : {"raise", "nan"}
        What an entry without a barrel gives: a ``ValueError`` (default), or NaN fields.

    Returns
    -------
    Barrel
        In reduced units (multiply lengths by ``fiber_radius``, volumes by its cube). Its
        ``contact_angle`` is the measured angle, in [0, THETA_MAX] deg.

    Raises
    ------
    ValueError
        Negative, zero or non-finite dimensions, or (``errors="raise"``) a length outside
        (L(t, THETA_MAX), L(t, 0)] for its thickness t.

    Notes
    -----
    At fixed thickness the length falls strictly with the contact angle, from its theta = 0
    value (for thin drops 2 pi: the drop spreads along the fiber) towards the sphere-like drop
    at 180 deg, so the answer is unique where it exists.
    """
    L = _positive("length", length, fiber_radius)
    t = _positive("thickness", thickness, fiber_radius)
    L, t = np.broadcast_arrays(L, t)

    def log_length(idx, theta):
        return np.log(from_thickness(t.ravel()[idx], theta).length)

    theta = _solve_angle(log_length, np.log(L.ravel()), errors, lambda i, lo, hi: (
        _range_message("length", L.ravel()[i], "thickness", t.ravel()[i], lo, hi, L.shape, i)))
    return _assemble(from_thickness, t.ravel(), theta, L.shape)


def from_thickness_and_volume(thickness, volume, fiber_radius=None, errors="raise"):
    """The barrel with a measured maximal thickness and a known volume.

    Parameters
    ----------
    thickness : array_like
        Maximal thickness n - 1 [r], or in the unit of ``fiber_radius``. > 0.
    volume : array_like
        Liquid volume [r^3], or in the cube of the unit of ``fiber_radius``. > 0.
    fiber_radius : float, optional
        Fiber radius in the unit of the inputs; reduced input when omitted.
    errors : {"raise", "nan"}
        See :func:`from_dimensions`.

    Returns
    -------
    Barrel
        Reduced units.

    Notes
    -----
    Near theta = 0 the volume falls only like theta^2, so a volume error delta gives a
    contact-angle error of order sqrt(delta): about 1e-8 relative from rounding alone.
    """
    t = _positive("thickness", thickness, fiber_radius)
    V = _positive("volume", volume, fiber_radius, power=3)
    t, V = np.broadcast_arrays(t, V)

    def log_volume(idx, theta):
        return np.log(from_thickness(t.ravel()[idx], theta).volume)

    theta = _solve_angle(log_volume, np.log(V.ravel()), errors, lambda i, lo, hi: (
        _range_message("volume", V.ravel()[i], "thickness", t.ravel()[i], lo, hi, V.shape, i)))
    return _assemble(from_thickness, t.ravel(), theta, t.shape)


def from_length_and_volume(length, volume, fiber_radius=None, errors="raise"):
    """The barrel with a measured wetted length and a known volume.

    Parameters
    ----------
    length : array_like
        Wetted length [r], or in the unit of ``fiber_radius``. > 0.
    volume : array_like
        Liquid volume [r^3], or in the cube of the unit of ``fiber_radius``. > 0.
    fiber_radius : float, optional
        Fiber radius in the unit of the inputs; reduced input when omitted.
    errors : {"raise", "nan"}
        See :func:`from_dimensions`.

    Returns
    -------
    Barrel
        Reduced units.

    Notes
    -----
    Each step of the search in theta solves ``from_volume`` at the trial angle, so this costs
    about ten times :func:`from_dimensions`.
    """
    L = _positive("length", length, fiber_radius)
    V = _positive("volume", volume, fiber_radius, power=3)
    L, V = np.broadcast_arrays(L, V)

    def log_length(idx, theta):
        return np.log(from_volume(V.ravel()[idx], theta).length)

    theta = _solve_angle(log_length, np.log(L.ravel()), errors, lambda i, lo, hi: (
        _range_message("length", L.ravel()[i], "volume", V.ravel()[i], lo, hi, L.shape, i)))
    return _assemble(from_volume, V.ravel(), theta, L.shape)


@dataclass(frozen=True)
class Sensitivity:
    """How errors in a barrel's measured length and thickness propagate to theta and V.

    Each derivative is at fixed other measurement; a measurement error of 1 % moves theta by
    about 0.01 times the derivative. Fields are floats for scalar input, arrays otherwise.

    Attributes
    ----------
    dtheta_dlength : d theta / d ln L at fixed thickness [deg]
    dtheta_dthickness : d theta / d ln t at fixed length [deg]
    dvolume_dlength : d ln V / d ln L at fixed thickness [-]
    dvolume_dthickness : d ln V / d ln t at fixed length [-]
    condition : relative condition number of theta(L, t),
        |d ln theta / d ln L| + |d ln theta / d ln t| [-]: the inverse loses about
        log10(condition) digits over those of the measurements (inf at theta = 0)
    """

    dtheta_dlength: object
    dtheta_dthickness: object
    dvolume_dlength: object
    dvolume_dthickness: object
    condition: object


def sensitivity(volume, contact_angle):
    """Sensitivity of Carroll's inverse problem at the barrel of a given volume and angle.

    Parameters
    ----------
    volume : array_like
        Reduced volume V / r^3 [-], > 0.
    contact_angle : array_like
        Contact angle [deg], in [0, THETA_MAX]. Broadcasts against ``volume``.

    Returns
    -------
    Sensitivity

    Notes
    -----
    With f = ln L(ln t, theta) and g = ln V(ln t, theta) the implicit-function theorem gives
    d theta / d ln L = 1 / f_theta, d theta / d ln t = -f_t / f_theta,
    d ln V / d ln L = g_theta / f_theta and d ln V / d ln t = g_t - g_theta f_t / f_theta.
    The partial derivatives are second-order finite differences of the closed form (one-sided
    at theta = 0, where L depends on |theta|, and near THETA_MAX).
    """
    vol = check_range("volume", as_float_array("volume", volume), low=0.0, low_open=True)
    theta = check_range("contact_angle", as_float_array("contact_angle", contact_angle),
                        low=0.0, high=THETA_MAX, unit=" deg")
    vol, theta = np.broadcast_arrays(vol, theta)
    shape = vol.shape
    theta = theta.ravel()
    t = np.asarray(from_volume(vol.ravel(), theta).thickness, dtype=np.float64).ravel()

    def logs(tt, th):
        b = from_thickness(tt, th)
        return np.log(b.length), np.log(b.volume)

    h = SENSITIVITY_STEP_LOG
    (f_p, g_p), (f_m, g_m) = logs(t * np.exp(h), theta), logs(t * np.exp(-h), theta)
    f_t, g_t = (f_p - f_m) / (2 * h), (g_p - g_m) / (2 * h)

    d = SENSITIVITY_STEP_DEG
    # central where both neighbours exist, else one-sided second order pointing inwards
    side = np.where(theta < d, 1.0, np.where(theta > THETA_MAX - d, -1.0, 0.0))
    one = side != 0.0
    sgn = np.where(one, side, 1.0)
    (f0, g0) = logs(t, theta)
    (f1, g1) = logs(t, theta + sgn * d)
    (f2, g2) = logs(t, theta + np.where(one, 2 * sgn * d, -d))
    f_th = np.where(one, sgn * (-3 * f0 + 4 * f1 - f2) / (2 * d), (f1 - f2) / (2 * d))
    g_th = np.where(one, sgn * (-3 * g0 + 4 * g1 - g2) / (2 * d), (g1 - g2) / (2 * d))

    dth_dL = 1.0 / f_th
    dth_dt = -f_t / f_th
    with np.errstate(divide="ignore"):
        cond = (np.abs(dth_dL) + np.abs(dth_dt)) / theta
    fields = {
        "dtheta_dlength": dth_dL, "dtheta_dthickness": dth_dt,
        "dvolume_dlength": g_th / f_th, "dvolume_dthickness": g_t - g_th * f_t / f_th,
        "condition": cond,
    }
    return Sensitivity(**{k: scalar_or_array(v.reshape(shape)) for k, v in fields.items()})


def _positive(name, value, fiber_radius, power=1):
    """Validate a positive finite dimension; divide by fiber_radius**power when given."""
    arr = check_range(name, as_float_array(name, value), low=0.0, low_open=True)
    if fiber_radius is None:
        return arr
    r = check_range("fiber_radius", as_float_array("fiber_radius", fiber_radius),
                    low=0.0, low_open=True)
    if r.ndim:
        raise ValueError(f"fiber_radius must be one number, got shape {r.shape}")
    return arr / float(r) ** power


def _solve_angle(quantity, target, errors, message):
    """Contact angle [deg] with quantity(idx, theta) = target, quantity falling in theta.

    Parameters
    ----------
    quantity : callable
        (indices (k,) int, theta (k,) [deg]) -> log of the measured quantity (k,).
    target : (m,) float
        Log of the measured quantity.
    errors : {"raise", "nan"}
    message : callable
        (index, q(THETA_MAX), q(0)) -> text of the error for an entry outside the range.

    Returns
    -------
    (m,) float
        theta [deg], NaN where no barrel exists (``errors="nan"``).
    """
    if errors not in _ERRORS:
        raise ValueError(f"errors must be one of {_ERRORS}, got {errors!r}")
    idx = np.arange(target.size)
    f_lo = quantity(idx, np.zeros(target.size)) - target  # theta = 0: the largest value
    f_hi = quantity(idx, np.full(target.size, THETA_MAX)) - target
    at_zero = np.abs(f_lo) <= INVERSE_RTOL
    inside = (f_lo > 0) & (f_hi < 0)
    missing = ~(inside | at_zero)
    if missing.any() and errors == "raise":
        i = int(np.flatnonzero(missing)[0])
        raise ValueError(message(i, np.exp(f_hi[i] + target[i]), np.exp(f_lo[i] + target[i])))
    theta = np.full(target.size, np.nan)
    theta[at_zero] = 0.0
    todo = np.flatnonzero(inside)
    theta[todo] = _illinois(lambda i, u: quantity(i, u) - target[i], todo,
                            np.zeros(todo.size), np.full(todo.size, THETA_MAX),
                            f_lo[todo], f_hi[todo])
    return theta


def _illinois(f, idx, lo, hi, f_lo, f_hi):
    """Root of f(idx, u) in [lo, hi] with f(lo) > 0 > f(hi), Illinois-modified regula falsi.

    Stops per entry when |f| <= INVERSE_RTOL or the bracket is 4 ulps wide; all arrays (k,).
    """
    root = np.empty(idx.size)
    side = np.zeros(idx.size, dtype=np.int8)
    live = np.arange(idx.size)
    for _ in range(INVERSE_MAXITER):
        if live.size == 0:
            return root
        u = lo[live] - f_lo[live] * (hi[live] - lo[live]) / (f_hi[live] - f_lo[live])
        fu = f(idx[live], u)
        ok = (np.abs(fu) <= INVERSE_RTOL) | (hi[live] - lo[live] <= 4e-16 * np.abs(u))
        root[live[ok]] = u[ok]
        keep = ~ok
        live, u, fu = live[keep], u[keep], fu[keep]
        pos = fu > 0
        lp, ln = live[pos], live[~pos]
        lo[lp], f_lo[lp] = u[pos], fu[pos]
        f_hi[lp] = np.where(side[lp] == 1, 0.5 * f_hi[lp], f_hi[lp])
        side[lp] = 1
        hi[ln], f_hi[ln] = u[~pos], fu[~pos]
        f_lo[ln] = np.where(side[ln] == -1, 0.5 * f_lo[ln], f_lo[ln])
        side[ln] = -1
    raise RuntimeError(f"contact-angle search did not converge within {INVERSE_MAXITER} "
                       f"iterations (entry {int(idx[live[0]])})")


def _range_message(name, value, other, other_value, q_max_angle, q_zero, shape, flat):
    """The error for a measured quantity outside (q(THETA_MAX), q(0)] at its partner's value
    (entry ``flat`` of the broadcast ``shape``)."""
    unit = {"length": "r", "thickness": "r", "volume": "r^3"}
    size = "large" if value > q_zero else "small"
    where = ""
    if shape:
        pos = tuple(int(k) for k in np.unravel_index(flat, shape))
        where = f" at index {pos[0] if len(pos) == 1 else pos}"
    return (f"{name} {value:.6g} [{unit[name]}]{where} is too {size} for {other} {other_value:.6g} "
            f"[{unit[other]}]: no barrel has both; at that {other}, {name} must be in "
            f"({q_max_angle:.6g}, {q_zero:.6g}] (contact angle {THETA_MAX:g} to 0 deg)")


def _assemble(forward, size, theta, shape):
    """Barrel from forward(size, theta) on the entries that have one, NaN elsewhere."""
    ok = np.isfinite(theta)
    if ok.all():
        b = forward(size, theta)
        return Barrel(**{f.name: scalar_or_array(np.reshape(getattr(b, f.name), shape))
                          for f in fields(Barrel)})
    values = {f.name: np.full(size.size, np.nan) for f in fields(Barrel)}
    values["has_inflection"] = np.zeros(size.size, dtype=bool)
    if ok.any():
        b = forward(size[ok], theta[ok])
        for k in values:
            values[k][ok] = np.ravel(getattr(b, k))
    return Barrel(**{k: scalar_or_array(v.reshape(shape)) for k, v in values.items()})
