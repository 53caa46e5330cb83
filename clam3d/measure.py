"""Quantities read off a mesh after the solve: wetted length, thickness, centre of mass,
shadow area, and the apparent contact angle of each loop.

Extrema (the wetted length's two ends, the thickness) are read off the smooth surface the
mesh samples, not off its vertices: a vertex misses the true extremum by O(h^2) in a way that
jumps with where the vertices happen to fall, which would spoil the smooth h^2 convergence
that the error estimates of clam3d.accuracy rely on. A parabola through the extreme contact
vertex and its two neighbours along the loop (length), and a quadratic fitted to the extreme
vertex's neighbourhood (thickness), place the extremum between the vertices.
"""

import numpy as np

from . import _kernels
from .mesh import contact_loops, unique_edges
from .newton import closure_volume, gravity_closure

#: Axial slices per edge length for the projected (shadow) area.
SHADOW_SLICES_PER_EDGE = 8
#: The thickness's quadratic is fitted on the extreme vertex's rings up to this depth.
THICKNESS_RINGS = 2


def ordered_loops(mesh):
    """Contact loops as ordered vertex-index arrays, sorted by mean x (as the wetting tuple)."""
    loops = contact_loops(mesh.contact_edges)
    return tuple(sorted(loops, key=lambda loop: float(mesh.vertices[loop, 0].mean())))


def wetted_length(mesh):
    """Extent of the contact line along the fiber axis [r].

    Each end is the vertex of the parabola x(s) through the extreme contact vertex and its
    two neighbours along the loop (s: distance along the loop), never short of the vertex.
    """
    v = mesh.vertices
    hi, lo = -np.inf, np.inf
    for loop in contact_loops(mesh.contact_edges):
        x = v[loop, 0]
        hi = max(hi, _parabola_peak(v, loop, int(np.argmax(x)), 1.0))
        lo = min(lo, _parabola_peak(v, loop, int(np.argmin(x)), -1.0))
    return float(hi - lo)


def _parabola_peak(v, loop, k, sign):
    """Extreme of sign * x on the parabola through loop vertices k - 1, k, k + 1."""
    a, b, c = loop[k - 1], loop[k], loop[(k + 1) % len(loop)]
    s0 = -np.linalg.norm(v[b] - v[a])
    s2 = np.linalg.norm(v[c] - v[b])
    x0, x1, x2 = sign * v[a, 0], sign * v[b, 0], sign * v[c, 0]
    # Newton's divided differences of x(s) at s0 < 0 < s2
    d01 = (x1 - x0) / (0.0 - s0)
    d12 = (x2 - x1) / s2
    curv = (d12 - d01) / (s2 - s0)
    best = x1
    if curv < 0.0:
        slope = d01 + curv * (0.0 - s0)  # dx/ds at s = 0
        s = -slope / (2.0 * curv)
        if s0 <= s <= s2:
            best = max(x1, x1 + slope * s + curv * s * s)
    return sign * best


def thickness(mesh):
    """Largest distance of the liquid surface from the fiber surface [r].

    The distance rho - 1 of the extreme vertex's neighbourhood (THICKNESS_RINGS rings) is
    fitted by a quadratic in the tangent plane; its stationary point (least-norm, for the
    flat direction of a barrel's apex circle), when it lies within the neighbourhood, gives
    the maximum, never below the extreme vertex's own value.
    """
    v = mesh.vertices
    rho = np.hypot(v[:, 1], v[:, 2])
    i = int(np.argmax(rho))
    best = rho[i]
    ring = _rings(mesh.faces, i, THICKNESS_RINGS)
    if mesh.on_fiber[i] or len(ring) < 8:
        return float(best - 1.0)
    normal = np.zeros(3)
    normal[1:] = v[i, 1:] / rho[i]
    e1 = np.array([1.0, 0.0, 0.0]) - normal[0] * normal
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    d = v[ring] - v[i]
    u, w = d @ e1, d @ e2
    design = np.column_stack([np.ones_like(u), u, w, u * u, u * w, w * w])
    coef = np.linalg.lstsq(design, rho[ring], rcond=None)[0]
    hess = np.array([[2.0 * coef[3], coef[4]], [coef[4], 2.0 * coef[5]]])
    lam, vec = np.linalg.eigh(hess)
    g = vec.T @ coef[1:3]
    # along directions where the quadratic curves down, its peak; elsewhere (a barrel's flat
    # apex circle, or noise) no move
    down = lam < -1e-9 * max(1.0, np.abs(lam).max())
    step = vec @ np.where(down, -g / np.where(down, lam, 1.0), 0.0)
    if np.hypot(*step) <= np.max(np.hypot(u, w)):
        q = np.array([1.0, step[0], step[1], step[0] ** 2, step[0] * step[1], step[1] ** 2])
        best = max(best, float(q @ coef))
    return float(best - 1.0)


def _rings(faces, i, depth):
    """Vertex i and its neighbours up to ``depth`` edges away (index array)."""
    near = {i}
    for _ in range(depth):
        hit = np.isin(faces, list(near)).any(axis=1)
        near = set(np.unique(faces[hit]).tolist())
    return np.array(sorted(near), dtype=np.int64)




def apparent_contact_angles(vertices, faces, contact_edges):
    """Contact angle of each contact loop, measured from the mesh geometry [deg].

    For every contact edge the face that owns it gives the liquid-vapour normal n (out of the
    liquid); the fiber's outward normal at the edge midpoint is m = (0, y, z)/|(y, z)|; the
    angle inside the liquid between the two surfaces satisfies cos(theta) = n . m. Each loop's
    value is the edge-length-weighted mean. The face normal belongs to the face's centroid, a
    third of an edge length from the contact line, so the measurement is first-order in h: use
    it with its own convergence in h (it is an independent check on the wetting coefficient
    the solver imposes, not a second copy of it).

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    contact_edges : (k, 2) int64
        Directed boundary edges in face orientation.

    Returns
    -------
    tuple of float
        One angle per loop, loops ordered by mean x [deg].
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    edges = np.asarray(contact_edges, dtype=np.int64)
    owner = {}
    for i, (a, b, c) in enumerate(f.tolist()):
        owner[(a, b)] = owner[(b, c)] = owner[(c, a)] = i
    loops = contact_loops(edges)
    out = []
    for loop in sorted(loops, key=lambda lp: v[lp, 0].mean()):
        pairs = np.column_stack([loop, np.roll(loop, -1)])
        idx = np.array([owner[(int(a), int(b))] for a, b in pairs])
        p = v[f[idx]]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        n /= np.linalg.norm(n, axis=1)[:, None]
        mid = 0.5 * (v[pairs[:, 0]] + v[pairs[:, 1]])
        m = np.zeros_like(mid)
        m[:, 1:] = mid[:, 1:] / np.hypot(mid[:, 1], mid[:, 2])[:, None]
        w = np.linalg.norm(v[pairs[:, 1]] - v[pairs[:, 0]], axis=1)
        cos = np.clip(np.einsum("ij,ij->i", n, m), -1.0, 1.0)
        out.append(float(np.degrees(np.sum(w * np.arccos(cos)) / np.sum(w))))
    return tuple(out)


def centroid(mesh):
    """Centre of mass of the liquid (3,) [r], by the divergence theorem with axial fields.

    integral of x dV = flux of (x^2 / 2, 0, 0), of y dV = flux of (x y, 0, 0), of z dV = flux
    of (x z, 0, 0) through the liquid-vapour surface: fields along x carry no flux through the
    fiber wall, and the flat-triangle integrals are exact (clam3d._kernels.face_terms, whose
    gravity integral with g = -e_k is exactly this flux). Like the reported volume, both are
    closed along the fiber wall through the contact edges' chord-arc gaps
    (clam3d.newton.closure_volume, gravity_closure)."""
    vol = _kernels.face_terms(mesh.vertices, mesh.faces, 0.0, 0.0, 0.0)[1] + closure_volume(mesh)
    moments = [_kernels.face_terms(mesh.vertices, mesh.faces, *(-np.eye(3)[k]))[2]
               + gravity_closure(mesh, tuple(-np.eye(3)[k]), order=0)[0] for k in range(3)]
    return tuple(float(m / vol) for m in moments)


def projected_area(mesh, gravity=(0.0, 0.0, -1.0), edge_length=None):
    """Shadow of the liquid on the plane holding the fiber axis and gravity [r^2].

    The plane is spanned by e_x and w, the part of gravity across the fiber (w = -e_z when
    gravity is along the fiber or off). Each axial slice of the liquid projects onto an
    interval [w_min(x), w_max(x)] of that plane (the slice of a barrel or clamshell touches or
    surrounds the fiber); the fiber's own shadow |w| < 1 is excluded, and the length of
    what remains is integrated over x (trapezoid rule on slices SHADOW_SLICES_PER_EDGE per
    edge length). This is the area a flow across the fiber, along e_x x w, sees blocked
    by liquid beyond the bare fiber (the fog-capture cross-section).
    """
    g = np.asarray(gravity, dtype=np.float64)
    w = -g[1:] if np.hypot(g[1], g[2]) > 1e-12 else np.array([0.0, 1.0])
    w = w / np.hypot(*w)
    v = mesh.vertices
    x = v[:, 0]
    s = v[:, 1] * w[0] + v[:, 2] * w[1]
    h = edge_length if edge_length is not None else float(np.median(mesh.edge_lengths()))
    n = max(16, int(np.ceil(np.ptp(x) / h * SHADOW_SLICES_PER_EDGE)))
    xs = np.linspace(x.min(), x.max(), n + 1)[1:-1]
    lo = np.full(len(xs), np.inf)
    hi = np.full(len(xs), -np.inf)
    e = mesh.edges()
    ia, ib = e[:, 0], e[:, 1]
    k0 = np.searchsorted(xs, np.minimum(x[ia], x[ib]))
    k1 = np.searchsorted(xs, np.maximum(x[ia], x[ib]), side="right")
    count = np.maximum(k1 - k0, 0)
    # every (edge, slice) crossing at once: edge index repeated per slice it spans
    edge = np.repeat(np.arange(len(e)), count)
    k = np.arange(len(edge)) - np.repeat(np.cumsum(count) - count, count) + k0[edge]
    a, b = ia[edge], ib[edge]
    val = s[a] + (xs[k] - x[a]) / (x[b] - x[a]) * (s[b] - s[a])
    np.minimum.at(lo, k, val)
    np.maximum.at(hi, k, val)
    ok = np.isfinite(lo)
    width = np.where(ok, np.maximum(hi, 1.0) - 1.0 + (-1.0 - np.minimum(lo, -1.0)), 0.0)
    return float(np.trapezoid(np.concatenate([[0.0], width, [0.0]]),
                          np.concatenate([[x.min()], xs, [x.max()]])))


def upper_film(vertices, faces, up):
    """The liquid's thickness over the fiber on the side ``up`` [r], and where it sits.

    The liquid-vapour surface is cut by the half-plane {(x, s up): s > 0} holding the fiber
    axis (edges crossing the plane, linearly interpolated); the cut's largest height above
    the fiber, max(sqrt(y^2 + z^2)) - 1, is the film's thickness. A barrel sagging under
    gravity drains its film over the top of the fiber (``up`` against gravity) as it grows
    heavier, and turns into a clamshell hanging below where that film is gone.

    Parameters
    ----------
    vertices : (n, 3) float64 [r]
    faces : (m, 3) int
    up : (2,) float
        (y, z) direction of the half-plane (normalised here).

    Returns
    -------
    (float, (float, float))
        The thickness [r] and the cut's extent in x [r] (its ends lie on the contact lines);
        NaN when the surface does not cross the half-plane (a clamshell on the other side).
    """
    u = np.asarray(up, dtype=np.float64)
    u = u / np.hypot(*u)
    normal = np.array([0.0, -u[1], u[0]])
    e = unique_edges(np.asarray(faces))
    a, b = vertices[e[:, 0]], vertices[e[:, 1]]
    da, db = a @ normal, b @ normal
    cross = da * db < 0.0
    a, b, da, db = a[cross], b[cross], da[cross], db[cross]
    on_plane = vertices[vertices @ normal == 0.0]   # a vertex on the plane cuts no edge
    p = np.concatenate([a + (b - a) * (da / (da - db))[:, None], on_plane])
    p = p[p[:, 1] * u[0] + p[:, 2] * u[1] > 0.0]
    if not len(p):
        return float("nan"), (float("nan"), float("nan"))
    height = np.hypot(p[:, 1], p[:, 2]) - 1.0
    return float(height.max()), (float(p[:, 0].min()), float(p[:, 0].max()))
