"""``fiberdrop measure``: the contact angle of a photographed barrel, as tables and a figure.

From two of (wetted length, thickness, volume) by Carroll's inverse problem
(``barrel.from_dimensions`` and its siblings), or from outline points by fitting the exact
meridian (``barrel.fit_profile``).
"""

import pandas as pd

import barrel

from . import report


def from_measurements(length=None, thickness=None, volume=None, fiber_radius=None):
    """The barrel with two of (length, thickness, volume) given, in the unit of fiber_radius.

    Returns
    -------
    barrel.Barrel
        Reduced units.

    Raises
    ------
    ValueError
        Not exactly two measurements, or any the inverse functions reject.
    """
    given = {k: v for k, v in (("length", length), ("thickness", thickness),
                               ("volume", volume)) if v is not None}
    if len(given) != 2:
        raise ValueError("give exactly two of --length, --thickness, --volume (got "
                         f"{', '.join('--' + k for k in given) or 'none'})")
    if volume is None:
        return barrel.from_dimensions(length, thickness, fiber_radius=fiber_radius)
    if length is None:
        return barrel.from_thickness_and_volume(thickness, volume, fiber_radius=fiber_radius)
    return barrel.from_length_and_volume(length, volume, fiber_radius=fiber_radius)


def measurement_frame(b, fiber_radius=None):
    """One-row table of the barrel, its sensitivity to 1 % errors, and values in the input unit.

    Parameters
    ----------
    b : barrel.Barrel
        A scalar barrel.
    fiber_radius : float, optional
        The fiber radius in the unit the measurements were given in.
    """
    frame = report.barrel_frame(b)
    s = barrel.sensitivity(b.volume, b.contact_angle)
    frame["theta change per 1 % length error [deg]"] = 0.01 * abs(s.dtheta_dlength)
    frame["theta change per 1 % thickness error [deg]"] = 0.01 * abs(s.dtheta_dthickness)
    frame["condition number of theta [-]"] = s.condition
    if fiber_radius is not None:
        frame["fiber radius [unit]"] = fiber_radius
        frame["wetted length [unit]"] = b.length * fiber_radius
        frame["thickness [unit]"] = b.thickness * fiber_radius
        frame["volume [unit^3]"] = b.volume * fiber_radius ** 3
    return frame


def read_outline(path):
    """Outline points from a CSV file: columns ``z`` and ``r``, or the first two columns.

    Returns
    -------
    z, r : (N,) float
    """
    try:
        frame = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise ValueError(f"profile: cannot read {path}: {exc}") from None
    if {"z", "r"} <= set(frame.columns):
        cols = frame[["z", "r"]]
    elif _is_number(frame.columns[0]) and frame.shape[1] >= 2:
        cols = pd.read_csv(path, header=None).iloc[:, :2]  # no header row
    elif frame.shape[1] >= 2:
        cols = frame.iloc[:, :2]
    else:
        raise ValueError(f"profile: {path} needs two columns, z and r")
    try:
        values = cols.to_numpy(dtype=float)
    except ValueError:
        raise ValueError(f"profile: {path} has entries that are not numbers") from None
    return values[:, 0], values[:, 1]


def _is_number(text):
    try:
        float(text)
    except (TypeError, ValueError):
        return False
    return True


def fit_frame(fit):
    """One-row table of a ProfileFit: values, standard errors, 95 % interval, diagnostics."""
    lo, hi = fit.interval("contact_angle")
    row = {
        "contact_angle [deg]": fit.contact_angle,
        "contact_angle se [deg]": fit.contact_angle_se,
        "contact_angle 95% interval [deg]": f"[{lo:.4f}, {hi:.4f}]",
        "apex radius n [R]": fit.apex_radius, "apex radius se [R]": fit.apex_radius_se,
        "volume V/R^3 [-]": fit.volume, "volume se [-]": fit.volume_se,
        "wetted length [R]": fit.barrel.length,
        "fiber radius R [unit]": fit.fiber_radius, "fiber radius se [unit]": fit.fiber_radius_se,
        "center z0 [unit]": fit.center,
        "volume [unit^3]": fit.volume * fit.fiber_radius ** 3,
        "points used / all": f"{int(fit.inliers.sum())} / {fit.inliers.size}",
        "residual scatter": fit.noise,
        "lack-of-fit p": fit.lack_of_fit,
        "is_barrel": fit.is_barrel,
        "converged": fit.converged,
        "wall_time [s]": round(fit.wall_time, 4),
    }
    return pd.DataFrame([row])


def fit_figure(fit, z, r):
    """Outline points, the fitted silhouette, and the residuals along the fiber."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    R, z0 = fit.fiber_radius, fit.center
    zm, rm = fit.barrel.profile(num=400)
    left, right = z0 - 0.5 * R * fit.barrel.length, z0 + 0.5 * R * fit.barrel.length
    fig, (ax, ax_r) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True,
                                   gridspec_kw={"height_ratios": [3, 1]})
    for sign in (1.0, -1.0):
        ax.plot(z0 + R * zm, sign * R * rm, color="C0", lw=1.5)
        for ends in ((min(z.min(), left), left), (right, max(z.max(), right))):
            ax.plot(ends, [sign * R] * 2, color="0.5", lw=1.0)  # the bare fiber
    keep = fit.inliers
    ax.plot(z[keep], r[keep], ".", ms=3, color="k", label="points used")
    ax.plot(z[~keep], r[~keep], "x", ms=4, color="C3", label="outliers")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_ylabel("r [unit]")
    verdict = "barrel" if fit.is_barrel else "NOT a barrel"
    ax.set_title(f"theta = {fit.contact_angle:.3f} +- {fit.contact_angle_se:.3f} deg, "
                 f"V/R^3 = {fit.volume:.5g}, n = {fit.apex_radius:.4g}  [{verdict}]",
                 fontsize=9)
    ax.legend(fontsize=8, loc="upper right")
    ax_r.plot(z[keep], fit.residuals[keep], ".", ms=3, color="k")
    ax_r.axhline(0.0, color="C0", lw=1.0)
    ax_r.set_xlabel("z [unit]")
    ax_r.set_ylabel("residual [unit]")
    fig.tight_layout()
    return fig
