"""Figures of a sweep report: detachment volumes (the seed's Fig. 7), residuals, maps.

Each function returns a matplotlib Figure (Agg backend; nothing is shown); :func:`png` turns
one into PNG bytes and closes it.
"""

import io

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def png(fig, dpi=110):
    """PNG bytes of a figure; the figure is closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    _pyplot().close(fig)
    return buf.getvalue()


def _colours(bonds):
    cmap = _pyplot().get_cmap("viridis")
    return {b: cmap(i / max(len(bonds) - 1, 1) * 0.9) for i, b in enumerate(bonds)}


def detachment_figure(table, full=None, restricted=None):
    """V_R,critical against theta per Bo (left), and Bo V_R,critical (right).

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`fits.detachment.detachment_frame`; its "ok" points are drawn with error bars.
    full, restricted : fits.fit.PowerLaw, optional
        The fitted correlation (solid) and the force-balance fit b = -1 (dashed), drawn over
        their fitted range of theta.

    On the right the force balance predicts one curve f(theta) for every Bo: the points
    collapse onto it when the Bo exponent is -1. The dotted lines are 4 pi / Bo (left) and
    4 pi (right), the scale of Lorenceau, Clanet & Quere.
    """
    plt = _pyplot()
    ok = table[(table["status"] == "ok") & np.isfinite(table["volume"])]
    bonds = sorted(ok["bond"].unique())
    colour = _colours(bonds)
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.6))
    for bo in bonds:
        pts = ok[ok["bond"] == bo]
        err = pts["uncertainty"].fillna(0.0).to_numpy()
        for ax, scale in ((left, 1.0), (right, bo)):
            ax.errorbar(pts["contact_angle"], pts["volume"] * scale, yerr=err * scale, fmt="o",
                        ms=4, capsize=2, color=colour[bo], label=f"Bo = {bo:g}")
        left.axhline(4 * np.pi / bo, color=colour[bo], ls=":", lw=1)
        for fit, style in ((full, "-"), (restricted, "--")):
            if fit is None:
                continue
            lo, hi = fit.contact_angle_range
            theta = np.linspace(lo, hi, 100)
            v = fit.A * np.cos(np.deg2rad(theta)) ** fit.a * bo ** fit.b
            left.plot(theta, v, style, color=colour[bo], lw=1)
            right.plot(theta, v * bo, style, color=colour[bo], lw=1)
    right.axhline(4 * np.pi, color="0.3", ls=":", lw=1)
    left.set_yscale("log")
    left.set_ylabel("V_R,critical [-]")
    right.set_ylabel("Bo V_R,critical [-]")
    for ax in (left, right):
        ax.set_xlabel("contact angle theta [deg]")
        ax.grid(alpha=0.3)
    left.legend(fontsize=8, loc="lower left")
    handles = [plt.Line2D([], [], color="0.3", ls=s) for s in ("-", "--", ":")]
    right.legend(handles, ["fitted A (cos theta)^a Bo^b", "force balance, b = -1",
                           "4 pi / Bo (left), 4 pi (right)"], fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def residual_figure(fits):
    """Residuals of log V_R,critical against theta, one panel per fit, coloured by Bo.

    Parameters
    ----------
    fits : list of (label, fits.fit.PowerLaw)

    Weighted fits show the residual divided by its sigma (points beyond +-2 are outliers at
    the 95 % level); unweighted ones the residual of log V itself.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(fits), figsize=(5.5 * len(fits), 3.8), squeeze=False)
    for ax, (label, fit) in zip(axes[0], fits):
        bonds = sorted(np.unique(fit.data["bond"]))
        colour = _colours(bonds)
        r = fit.normalized_residuals
        for bo in bonds:
            sel = fit.data["bond"] == bo
            ax.plot(fit.data["contact_angle"][sel], r[sel], "o", ms=4, color=colour[bo],
                    label=f"Bo = {bo:g}")
        ax.axhline(0.0, color="0.3", lw=1)
        if fit.weighted:
            for y in (-2, 2):
                ax.axhline(y, color="0.5", ls=":", lw=1)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("contact angle theta [deg]")
        ax.set_ylabel("(log V - log V_fit) / sigma" if fit.weighted else "log V - log V_fit")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def map_figure(maps):
    """Morphology-map curves: V_R against theta per curve, one panel per Bo.

    Parameters
    ----------
    maps : pandas.DataFrame
        Columns bond, contact_angle, curve, volume, uncertainty, status.
    """
    plt = _pyplot()
    ok = maps[(maps["status"] == "ok") & np.isfinite(maps["volume"])]
    bonds = sorted(ok["bond"].unique())
    fig, axes = plt.subplots(1, max(len(bonds), 1), figsize=(5 * max(len(bonds), 1), 4),
                             squeeze=False)
    for ax, bo in zip(axes[0], bonds):
        here = ok[ok["bond"] == bo]
        for curve, pts in here.groupby("curve", sort=True):
            pts = pts.sort_values("contact_angle")
            ax.errorbar(pts["contact_angle"], pts["volume"],
                        yerr=pts["uncertainty"].fillna(0.0), fmt="o-", ms=3, capsize=2,
                        label=str(curve))
        ax.set_yscale("log")
        ax.set_title(f"Bo = {bo:g}", fontsize=9)
        ax.set_xlabel("contact angle theta [deg]")
        ax.set_ylabel("V_R [-]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


#: Regime colours of a morphology map (fits.maps.REGIMES).
REGIME_COLOURS = {"barrel only": "#9ecae1", "clamshell only": "#fdae6b",
                  "both (barrel preferred)": "#c7e9c0", "both (clamshell preferred)": "#a1d99b",
                  "none": "#eeeeee", "both (unknown preferred)": "#d9d9d9",
                  "barrel; clamshell undetermined": "#deebf7",
                  "clamshell; barrel undetermined": "#fee6ce", "undetermined": "#ffffff"}
CURVE_STYLES = {"barrel limit": ("C0", "o"), "clamshell limit": ("C1", "s"),
                "equal energy": ("k", "^")}


def morphology_map_figure(mmap, ax=None):
    """One Bond number's map: theta across, V_R up (log), regimes shaded and labelled, every
    located crossing with its error bar (re-entrant curves show as several points per angle).

    Parameters
    ----------
    mmap : fits.maps.MorphologyMap
    ax : matplotlib Axes, optional
    """
    plt = _pyplot()
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 5))
    angles = np.array(sorted(mmap.contact_angles))
    lo, hi = mmap.volumes
    v_edges = np.exp(np.linspace(np.log(lo), np.log(hi), 121))
    v = np.sqrt(v_edges[1:] * v_edges[:-1])  # the cells' centres, where the regime is read
    names = sorted(REGIME_COLOURS)
    if len(angles) > 1:
        edges = np.concatenate([[angles[0] - 0.5 * (angles[1] - angles[0])],
                                0.5 * (angles[1:] + angles[:-1]),
                                [angles[-1] + 0.5 * (angles[-1] - angles[-2])]])
    else:
        edges = np.array([angles[0] - 2.5, angles[0] + 2.5])
    grid = np.array([[names.index(mmap.regime(t, x)) for t in angles] for x in v])
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap([REGIME_COLOURS[n] for n in names])
    ax.pcolormesh(edges, v_edges, grid, cmap=cmap, vmin=-0.5, vmax=len(names) - 0.5,
                  shading="flat")
    for curve, (colour, marker) in CURVE_STYLES.items():
        pts = [c for c in mmap.crossings if c.curve == curve and np.isfinite(c.volume)]
        if pts:
            ax.errorbar([c.contact_angle for c in pts], [c.volume for c in pts],
                        yerr=[c.uncertainty for c in pts], fmt=marker, color=colour, ms=4,
                        capsize=2, lw=1, label=curve)
    present = sorted({mmap.regime(t, x) for t in angles for x in v})
    from matplotlib.patches import Patch

    handles, labels = ax.get_legend_handles_labels()
    handles += [Patch(color=REGIME_COLOURS[n]) for n in present]
    labels += present
    ax.legend(handles, labels, fontsize=7, loc="upper left")
    ax.set_yscale("log")
    ax.set_ylim(lo, hi)
    ax.set_xlabel("contact angle theta [deg]")
    ax.set_ylabel("reduced volume V_R [-]")
    ax.set_title(f"morphology map, Bo = {mmap.bond:g}", fontsize=9)
    return fig if fig is not None else ax.figure


def maps_overlay_figure(maps, curve):
    """One curve of several maps overlaid (the seed's Figs. 5 and 6): V_R against theta per
    Bond number, with error bars."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    colours = _colours(sorted(m.bond for m in maps))
    for m in sorted(maps, key=lambda m: m.bond):
        pts = sorted((c for c in m.crossings if c.curve == curve and np.isfinite(c.volume)),
                     key=lambda c: (c.contact_angle, c.volume))
        if pts:
            ax.errorbar([c.contact_angle for c in pts], [c.volume for c in pts],
                        yerr=[c.uncertainty for c in pts], fmt="o", ms=4, capsize=2,
                        color=colours[m.bond], label=f"Bo = {m.bond:g}")
    ax.set_yscale("log")
    ax.set_xlabel("contact angle theta [deg]")
    ax.set_ylabel("reduced volume V_R [-]")
    ax.set_title(curve, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
