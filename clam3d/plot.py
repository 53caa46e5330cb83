"""Pictures of an equilibrium: axial view, side view and 3D view, fiber drawn to scale."""

import numpy as np

#: Colours of the liquid and the fiber.
LIQUID = "#4a90d9"
FIBER = "#8c8c8c"


def plot(equilibrium, title=None):
    """Figure with three views of a drop on its fiber (like the seed paper's Fig. 2).

    Parameters
    ----------
    equilibrium : object with ``vertices (n, 3)`` and ``faces (m, 3)``
        A result of :func:`clam3d.solve` (or a ``Mesh``). Lengths in fiber radii; the fiber is
        the unit cylinder around the x axis.
    title : str, optional
        Figure title; by default the morphology, volume and contact angle when known.

    Returns
    -------
    matplotlib.figure.Figure
        Panels: axial view (y-z plane, looking along the fiber), side view (x-z plane) and a
        3D view. matplotlib is imported here, not when clam3d is imported.
    """
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        # figures are written to files; no display is assumed
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    v = np.asarray(equilibrium.vertices, dtype=np.float64)
    f = np.asarray(equilibrium.faces, dtype=np.int64)
    tri = v[f]
    x0, x1 = v[:, 0].min(), v[:, 0].max()
    pad = 0.15 * max(x1 - x0, 2.0)
    reach = max(np.abs(v[:, 1:]).max(), 1.0) * 1.1

    fig = plt.figure(figsize=(12, 4.2))
    ax_axial = fig.add_subplot(1, 3, 1)
    ax_side = fig.add_subplot(1, 3, 2)
    ax_3d = fig.add_subplot(1, 3, 3, projection="3d")

    ax_axial.add_collection(PolyCollection(tri[:, :, [1, 2]], facecolor=LIQUID, alpha=0.25,
                                           edgecolor="none"))
    ax_axial.add_patch(plt.Circle((0.0, 0.0), 1.0, color=FIBER, zorder=3))
    ax_axial.set(xlim=(-reach, reach), ylim=(-reach, reach), xlabel="y / r", ylabel="z / r",
                 title="axial view")
    ax_axial.set_aspect("equal")

    ax_side.add_collection(PolyCollection(tri[:, :, [0, 2]], facecolor=LIQUID, alpha=0.25,
                                          edgecolor="none"))
    ax_side.add_patch(plt.Rectangle((x0 - pad, -1.0), x1 - x0 + 2 * pad, 2.0, color=FIBER,
                                    zorder=3, alpha=0.9))
    ax_side.set(xlim=(x0 - pad, x1 + pad), ylim=(-reach, reach), xlabel="x / r",
                ylabel="z / r", title="side view")
    ax_side.set_aspect("equal")

    ax_3d.add_collection3d(Poly3DCollection(tri, facecolor=LIQUID, edgecolor="k",
                                            linewidth=0.05, alpha=0.55))
    t = np.linspace(0.0, 2.0 * np.pi, 33)
    xs = np.linspace(x0 - pad, x1 + pad, 2)
    T, X = np.meshgrid(t, xs)
    ax_3d.plot_surface(X, np.cos(T), np.sin(T), color=FIBER, alpha=0.8, linewidth=0)
    half = max(x1 - x0 + 2 * pad, 2 * reach) / 2
    mid = 0.5 * (x0 + x1)
    ax_3d.set(xlim=(mid - half, mid + half), ylim=(-half, half), zlim=(-half, half),
              xlabel="x / r", ylabel="y / r", zlabel="z / r")
    ax_3d.set_box_aspect((1, 1, 1))

    if title is None:
        parts = [str(getattr(equilibrium, "morphology", "") or "")]
        for name, fmt in (("volume", "V_R = {:.4g}"), ("contact_angle", "theta = {:.3g} deg")):
            value = getattr(equilibrium, name, None)
            if value is None and hasattr(equilibrium, "scene"):
                value = getattr(equilibrium.scene, name, None)
            if value is not None:
                parts.append(fmt.format(value))
        title = ", ".join(p for p in parts if p)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
