"""The root finder behind ``barrel.from_volume``: n - 1 of the barrel with a given volume.

V_R increases with n at every contact angle, and log V_R is close to linear in
u = log(n - 1) (slope 1 to 3), with the slope known analytically. From a tabulated first
guess one step of Halley's method (curvature from the table) and, where still needed, cubic
Hermite interpolation of the inverse through the last two iterates reach rounding: about
two volume evaluations per point.

Nothing here knows Carroll's formulas: the caller passes ``evaluate(eps, theta, slope)``
returning the volumes, the slopes d log V / d log eps (if ``slope``) and a tuple of arrays it
wants back at the answer. The slope is skipped after a fine step: that iterate is almost
always the answer, and if not, the previous slope serves one more step.
"""

import functools

import numpy as np

#: Relative volume tolerance, iteration cap, and the largest step in log(n - 1). V_R's own
#: evaluation carries up to ~5e-15 of rounding for fat drops (n ~ 1e3), so an iterate is also
#: accepted within NOISE_RTOL when the step to it started from a residual below FINE (that
#: step's truncation error, about 1e-3 FINE^2 with the table's curvature, is then far below
#: rounding).
RTOL = 2e-15
NOISE_RTOL = 6e-15
FINE = 1e-6
MAXITER = 100
MAX_STEP = 10.0

#: The first guess: u = log(n - 1) tabulated on a uniform grid of (log V_R, theta), given as
#: (first, last, count) and ANGLES angles on [0, MAX_ANGLE] deg, inverted from exact barrels at
#: LOG_THICKNESS (first, last, count). 4 x 4-point Lagrange interpolation in it is good to
#: ~1e-7 in u (90% of points within 5e-6) for theta >= 30 deg and 1e-5 for 90% of those in
#: [5, 30) deg, over V_R in [1e-6, 1e9]; below 5 deg, where thin drops cross over from
#: n - 1 ~ V_R to ~ (V_R theta)^(1/2), a tenth of the points start 1e-2 off and take one or
#: two more iterations.
LOG_VOLUME = (np.log(1e-10), np.log(1e12), 150)
ANGLES = 61
MAX_ANGLE = 179.99
LOG_THICKNESS = (np.log(1e-12), np.log(1e4), 185)


def solve_thickness(vol, theta, evaluate):
    """n - 1 with V(n - 1, theta) = vol, elementwise.

    Parameters
    ----------
    vol, theta : (k,) ndarray
        Reduced volumes [-] > 0 and contact angles [rad].
    evaluate : callable
        (eps, theta, slope) -> (volume, slope, extras) for 1-d arrays: V_R,
        d log V_R / d log eps (None unless ``slope``), and a tuple of arrays wanted at the
        answer.

    Returns
    -------
    eps : (k,) ndarray
    extras : tuple of (k,) ndarray
        ``evaluate``'s extras at ``eps``.

    Raises
    ------
    RuntimeError
        If some point has not converged within MAXITER iterations.
    """
    u0, curv = first_guess(np.log(vol), theta, evaluate)
    # the working set shrinks as points converge; idx maps it back
    idx = np.arange(vol.size)
    e, th, target, curv = np.exp(u0), theta, vol, curv
    lo, hi = np.zeros(vol.size), np.full(vol.size, np.inf)  # bracket of the root in eps
    prev = np.full((3, vol.size), np.nan)  # eps, f, slope of the previous iterate
    eps_out, extras_out = np.empty(vol.size), None
    for _ in range(MAXITER):
        fresh = ~(np.abs(prev[1]) <= FINE)  # the slope is computed here (NaN: first iterate)
        volume, s, extras = _evaluate(evaluate, e, th, fresh, prev[2])
        # the log of the ratio, not a difference of logs: log V_R itself is only known to
        # ulp(log V_R), 3.6e-15 at V_R ~ 1e9
        f = np.log(volume / target)
        lo = np.where(f < 0.0, e, lo)
        hi = np.where(f > 0.0, e, hi)
        new = e * np.exp(_step(f, s, prev, e, curv, fresh))
        inside = (new > lo) & (new < hi)
        new = np.where(inside | (lo == 0.0) | np.isinf(hi), new, np.sqrt(lo * hi))
        # converged; or at V_R's rounding after a fine step; or no float left in the bracket
        done = ((np.abs(f) <= RTOL) | (~fresh & (np.abs(f) <= NOISE_RTOL))
                | (new == e) | (hi <= lo * (1.0 + 4.5e-16)))
        if extras_out is None:
            extras_out = tuple(np.empty(vol.size) for _ in extras)
        eps_out[idx[done]] = e[done]
        for out, x in zip(extras_out, extras):
            out[idx[done]] = x[done]
        keep = ~done
        if not keep.any():
            return eps_out, extras_out
        idx, th, target, curv, lo, hi = (x[keep] for x in (idx, th, target, curv, lo, hi))
        prev = np.stack([e[keep], f[keep], s[keep]])
        e = new[keep]
    raise RuntimeError(
        f"from_volume did not converge for volume {vol[idx[0]]!r} within {MAXITER} iterations"
    )


def _evaluate(evaluate, e, th, fresh, slope_before):
    """``evaluate`` with the slope where ``fresh``, the previous slope elsewhere."""
    if fresh.all() or not fresh.any():
        volume, s, extras = evaluate(e, th, bool(fresh.any()))
        return volume, (s if fresh.any() else slope_before), extras
    volume, s = np.empty(e.size), slope_before.copy()
    parts = [(np.flatnonzero(fresh), True), (np.flatnonzero(~fresh), False)]
    extras = None
    for where, slope in parts:
        v, sl, ex = evaluate(e[where], th[where], slope)
        volume[where] = v
        if slope:
            s[where] = sl
        extras = tuple(np.empty(e.size) for _ in ex) if extras is None else extras
        for out, x in zip(extras, ex):
            out[where] = x
    return volume, s, extras


def _step(f, s, prev, e, curv, fresh):
    """Step in log eps towards f = 0: Hermite inverse interpolation where sound, else Halley.

    Hermite interpolates u(f) through this and the previous iterate (values and slopes,
    so only where this slope is ``fresh``); it is trusted where it differs from the Halley
    step by less than that step's length.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        # the correction factor is clipped so the step keeps Newton's direction
        halley = -f / s / np.clip(1.0 - 0.5 * f * curv / s, 0.5, 2.0)
        # a slope that is not positive and finite would stall the iteration: step by e then
        halley = np.where(np.isfinite(halley) & (s > 0.0), halley, -np.sign(f))
        halley = np.clip(halley, -MAX_STEP, MAX_STEP)
        e_a, f_a, s_a = prev  # NaN at the first iterate: Halley then
        h = f - f_a
        t = -f_a / h
        hermite = ((1.0 + 2.0 * t) * (1.0 - t) ** 2 * np.log(e_a / e)
                   + t * (1.0 - t) ** 2 * h / s_a + t * t * (t - 1.0) * h / s)
    return np.where(fresh & (np.abs(hermite - halley) <= np.abs(halley)), hermite, halley)


def first_guess(logv, theta, evaluate):
    """u = log(n - 1) and the curvature (d^2 log V / du^2) / (d log V / du) at log V_R, theta.

    Parameters
    ----------
    logv, theta : (k,) ndarray
        log V_R and contact angles [rad].
    evaluate : callable
        As for :func:`solve_thickness`; builds the table on first use.

    Returns
    -------
    u, curvature : (k,) ndarray
        Outside the table's volumes u comes from the thin-drop limits V ~ pi (2 theta -
        sin 2 theta) eps^2 / (1 - cos theta)^2 and V ~ 2 pi^2 eps (theta = 0), or the sphere
        V ~ 4 pi n^3 / 3, with curvature 0.
    """
    table = guess_table(evaluate)
    (l0, l1, nl), nt = LOG_VOLUME, ANGLES
    hl = (l1 - l0) / (nl - 1)
    p = (logv - l0) / hl
    q = theta / (np.deg2rad(MAX_ANGLE) / (nt - 1))
    i = np.clip(np.floor(p).astype(np.intp) - 1, 0, nl - 4)
    j = np.clip(np.floor(q).astype(np.intp) - 1, 0, nt - 4)
    # interpolate in theta on the four rows around log V, adding back each row's log-theta
    # part, then along log V with derivatives
    wq = _lagrange4(q - j)
    flat, base = table.ravel(), i * nt + j
    e0 = _thin_limit(np.linspace(*LOG_VOLUME))
    rows = [sum(w * flat[base + da * nt + db] for db, w in enumerate(wq))
            + _log_theta_part(e0[i + da], theta) for da in range(4)]
    tp = p - i
    u = sum(w * r for w, r in zip(_lagrange4(tp), rows))
    u_l = sum(w * r for w, r in zip(_lagrange4_d1(tp), rows)) / hl
    u_ll = sum(w * r for w, r in zip(_lagrange4_d2(tp), rows)) / (hl * hl)
    curv = -u_ll / (u_l * u_l)  # of log V(u), from that of its inverse u(log V)
    low, high = logv < l0, logv > l1
    if low.any():
        v, th = np.exp(logv[low]), theta[low]
        with np.errstate(divide="ignore", invalid="ignore"):
            thin = np.sqrt(v * (1.0 - np.cos(th)) ** 2 / (np.pi * (2.0 * th - np.sin(2.0 * th))))
        u[low] = np.log(np.fmax(_thin_limit(logv[low]), thin))
    if high.any():
        u[high] = np.log(np.cbrt(3.0 * np.exp(logv[high]) / (4.0 * np.pi)) - 1.0)
    curv[low | high] = 0.0
    return u, curv


def _thin_limit(logv):
    """n - 1 of thin drops at theta = 0, V_R / (2 pi^2), at log V_R."""
    return np.exp(logv) / (2.0 * np.pi ** 2)


def _log_theta_part(e0, theta):
    """(1/2) log(theta + e0), e0 = _thin_limit: what the table's columns leave to be added back.

    Thin drops have u ~ (log V_R + log theta)/2 + const for theta >> n - 1 and
    n - 1 ~ e0 at theta = 0: along theta a log singularity that no polynomial follows. The
    table holds u less this part, interpolates in theta at fixed log V_R, and adds it back
    before interpolating along log V_R (where u itself is smooth).
    """
    return 0.5 * np.log(theta + e0)


def _lagrange4(t):
    """Weights of the cubic through nodes 0, 1, 2, 3, at t."""
    t1, t2, t3 = t - 1.0, t - 2.0, t - 3.0
    p01, p23 = t * t1, t2 * t3
    return -t1 * p23 / 6.0, t * p23 / 2.0, -p01 * t3 / 2.0, p01 * t2 / 6.0


def _lagrange4_d1(t):
    """d/dt of the weights of _lagrange4."""
    return ((-3.0 * t * t + 12.0 * t - 11.0) / 6.0, (3.0 * t * t - 10.0 * t + 6.0) / 2.0,
            (-3.0 * t * t + 8.0 * t - 3.0) / 2.0, (3.0 * t * t - 6.0 * t + 2.0) / 6.0)


def _lagrange4_d2(t):
    """d^2/dt^2 of the weights of _lagrange4."""
    return (2.0 - t, 3.0 * t - 5.0, 4.0 - 3.0 * t, t - 1.0)


@functools.lru_cache(maxsize=2)
def guess_table(evaluate):
    """u = log(n - 1), less _log_theta_part, on the (LOG_VOLUME x ANGLES) grid.

    Built once per ``evaluate`` from exact barrels on the LOG_THICKNESS grid, each angle's
    column inverted by cubic Hermite interpolation (V_R increases with n - 1; the slopes are
    ``evaluate``'s). About 11000 evaluations, some 35 ms.
    """
    u = np.linspace(*LOG_THICKNESS)
    theta = np.deg2rad(np.linspace(0.0, MAX_ANGLE, ANGLES))
    uu, tt = np.meshgrid(u, theta, indexing="ij")
    volume, slope, _ = evaluate(np.exp(uu.ravel()), tt.ravel(), True)
    logv, slope = np.log(volume).reshape(uu.shape), slope.reshape(uu.shape)
    target = np.linspace(*LOG_VOLUME)
    table = np.empty((target.size, theta.size))
    for j in range(theta.size):
        lv, sl = logv[:, j], slope[:, j]
        k = np.clip(np.searchsorted(lv, target) - 1, 0, u.size - 2)
        h = lv[k + 1] - lv[k]
        t = (target - lv[k]) / h
        table[:, j] = ((1.0 + 2.0 * t) * (1.0 - t) ** 2 * u[k] + t * (1.0 - t) ** 2 * h / sl[k]
                       + t * t * (3.0 - 2.0 * t) * u[k + 1] + t * t * (t - 1.0) * h / sl[k + 1]
                       - _log_theta_part(_thin_limit(target), theta[j]))
    return table
