"""Quantities read off a mesh after the solve: the apparent contact angle of each loop."""

import numpy as np

from .mesh import contact_loops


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
