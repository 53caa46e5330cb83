"""Pictures of an equilibrium: axial view, side view and 3D view, fiber drawn to scale."""

import numpy as np

#: Colours of the liquid and the fiber.
LIQUID = "#4a90d9"
FIBER = "#8c8c8c"
#: Edge length [r] of the drawing-only surface revolved from an axisymmetric result.
DRAWING_EDGE = 0.15


def surface(equilibrium):
    """Vertices (n, 3) and faces (m, 3) to draw: the mesh, or a revolved profile.

    Closed-form and shooting results carry no mesh; their meridian is revolved here, for
    drawing only. Returns (None, None) for a scene with no static state.
    """
    if equilibrium.vertices is not None:
        return np.asarray(equilibrium.vertices), np.asarray(equilibrium.faces)
    scene = equilibrium.scene
    if equilibrium.method == "closed_form":
        import barrel

        z, r = barrel.from_volume(scene.volume, scene.contact_angle).profile(400)
    elif equilibrium.method == "vertical_shooting":
        import barrel

        vb = barrel.vertical_barrel(scene.volume, scene.advancing_angle, scene.receding_angle,
                                    scene.bond)
        z, r = vb.profile(400)
    else:
        return None, None
    from .mesh import revolve

    h = min(DRAWING_EDGE, 0.2 * float(np.ptp(z)))
    m = revolve(z, r, h)
    return m.vertices, m.faces


def draw_axial(ax, vertices, faces):
    """Axial view (y-z plane, looking along the fiber) on a matplotlib Axes."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    reach = _reach(vertices)
    if vertices is not None:
        ax.add_collection(PolyCollection(vertices[faces][:, :, [1, 2]], facecolor=LIQUID,
                                         alpha=0.25, edgecolor="none"))
    ax.add_patch(plt.Circle((0.0, 0.0), 1.0, color=FIBER, zorder=3))
    ax.set(xlim=(-reach, reach), ylim=(-reach, reach), xlabel="y / r", ylabel="z / r")
    ax.set_aspect("equal")


def draw_side(ax, vertices, faces, upright=False):
    """Side view (x-z plane) on a matplotlib Axes, the fiber as a band of width 2.

    ``upright`` draws the fiber axis x vertically (a vertical fiber, gravity along -x).
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    reach = _reach(vertices)
    cols = [2, 0] if upright else [0, 2]
    if vertices is None:
        x0, x1 = -2.0, 2.0
    else:
        x0, x1 = vertices[:, 0].min(), vertices[:, 0].max()
        ax.add_collection(PolyCollection(vertices[faces][:, :, cols], facecolor=LIQUID,
                                         alpha=0.25, edgecolor="none"))
    pad = 0.15 * max(x1 - x0, 2.0)
    along = (x0 - pad, x1 + pad)
    if upright:
        ax.add_patch(plt.Rectangle((-1.0, x0 - pad), 2.0, x1 - x0 + 2 * pad, color=FIBER,
                                   zorder=3, alpha=0.9))
        ax.set(xlim=(-reach, reach), ylim=along, xlabel="z / r", ylabel="x / r (up)")
    else:
        ax.add_patch(plt.Rectangle((x0 - pad, -1.0), x1 - x0 + 2 * pad, 2.0, color=FIBER,
                                   zorder=3, alpha=0.9))
        ax.set(xlim=along, ylim=(-reach, reach), xlabel="x / r", ylabel="z / r")
    ax.set_aspect("equal")


def is_upright(equilibrium):
    """Whether the scene's gravity runs along the fiber (draw the fiber vertically)."""
    scene = getattr(equilibrium, "scene", None)
    return (scene is not None and scene.bond > 0.0
            and abs(scene.gravity[0]) > 0.5 and scene.gravity[0] < 0.0)


def _reach(vertices):
    if vertices is None:
        return 2.0
    return max(np.abs(vertices[:, 1:]).max(), 1.0) * 1.1


def plot(equilibrium, title=None):
    """Figure with three views of a drop on its fiber (like the seed paper's Fig. 2).

    Parameters
    ----------
    equilibrium : Equilibrium (or any object with ``vertices (n, 3)`` and ``faces (m, 3)``)
        Lengths in fiber radii; the fiber is the unit cylinder around the x axis.
        Closed-form and shooting results are drawn from their revolved meridian.
    title : str, optional
        Figure title; by default the morphology, volume and contact angle.

    Returns
    -------
    matplotlib.figure.Figure
        Panels: axial view (y-z plane), side view (x-z plane) and a 3D view. matplotlib is
        imported here, not when clam3d is imported; figures are meant to be saved
        (``fig.savefig(path)``), no display is needed.
    """
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if hasattr(equilibrium, "method"):
        v, f = surface(equilibrium)
    else:
        v, f = np.asarray(equilibrium.vertices), np.asarray(equilibrium.faces)
    fig = plt.figure(figsize=(12, 4.2))
    ax_axial = fig.add_subplot(1, 3, 1)
    ax_side = fig.add_subplot(1, 3, 2)
    ax_3d = fig.add_subplot(1, 3, 3, projection="3d")
    draw_axial(ax_axial, v, f)
    ax_axial.set_title("axial view")
    draw_side(ax_side, v, f, upright=is_upright(equilibrium))
    ax_side.set_title("side view")

    if v is not None:
        ax_3d.add_collection3d(Poly3DCollection(v[f], facecolor=LIQUID, edgecolor="k",
                                                linewidth=0.05, alpha=0.55))
        x0, x1 = v[:, 0].min(), v[:, 0].max()
    else:
        x0, x1 = -2.0, 2.0
    reach = _reach(v)
    pad = 0.15 * max(x1 - x0, 2.0)
    t = np.linspace(0.0, 2.0 * np.pi, 33)
    T, X = np.meshgrid(t, np.linspace(x0 - pad, x1 + pad, 2))
    ax_3d.plot_surface(X, np.cos(T), np.sin(T), color=FIBER, alpha=0.8, linewidth=0)
    half = max(x1 - x0 + 2 * pad, 2 * reach) / 2
    mid = 0.5 * (x0 + x1)
    ax_3d.set(xlim=(mid - half, mid + half), ylim=(-half, half), zlim=(-half, half),
              xlabel="x / r", ylabel="y / r", zlabel="z / r")
    ax_3d.set_box_aspect((1, 1, 1))

    if title is None:
        title = describe(equilibrium)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def describe(equilibrium):
    """Short label: morphology, V_R, theta, Bo."""
    parts = [str(getattr(equilibrium, "morphology", "") or "")]
    scene = getattr(equilibrium, "scene", None)
    if scene is not None:
        parts += [f"V_R = {scene.volume:.4g}", f"theta = {scene.contact_angle:.3g} deg"]
        if scene.bond > 0:
            parts.append(f"Bo = {scene.bond:.3g}")
    return ", ".join(p for p in parts if p)
