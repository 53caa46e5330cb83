"""The liquid-vapour surface mesh: data, builders and upkeep (refine, collapse, flip, smooth).

Geometry: the fiber is the unit cylinder y^2 + z^2 = 1 around the x axis. The mesh covers only
the liquid-vapour surface; faces are oriented with their normal out of the liquid. Boundary
(contact-line) vertices lie exactly on the cylinder and move with two degrees of freedom
(x, phi = atan2(z, y)).
"""

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline


@dataclass(frozen=True)
class Mesh:
    """A triangulated liquid-vapour surface.

    Attributes
    ----------
    vertices : (n, 3) float64
        Vertex positions [fiber radii].
    faces : (m, 3) int64
        Vertex indices, oriented so that (P1 - P0) x (P2 - P0) points out of the liquid.
    contact_edges : (k, 2) int64
        Boundary edges (i -> j) in the orientation the faces induce; they form the contact loops.
    on_fiber : (n,) bool
        True for contact-line vertices (kept exactly on the cylinder).
    """

    vertices: np.ndarray
    faces: np.ndarray
    contact_edges: np.ndarray
    on_fiber: np.ndarray

    @classmethod
    def from_faces(cls, vertices, faces):
        """Build a mesh, deriving the contact edges (boundary edges) from the faces."""
        vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        faces = np.ascontiguousarray(faces, dtype=np.int64)
        edges = boundary_edges(faces)
        on_fiber = np.zeros(len(vertices), dtype=bool)
        on_fiber[edges.ravel()] = True
        return cls(vertices, faces, edges, on_fiber)

    def with_vertices(self, vertices):
        """Same connectivity, new positions (n, 3)."""
        return Mesh(np.ascontiguousarray(vertices, dtype=np.float64), self.faces,
                    self.contact_edges, self.on_fiber)

    @property
    def phi(self):
        """Angle atan2(z, y) of every vertex (n,) [rad]."""
        return np.arctan2(self.vertices[:, 2], self.vertices[:, 1])

    def edges(self):
        """Unique undirected edges (e, 2) int64, smaller index first."""
        return unique_edges(self.faces)

    def edge_lengths(self):
        """Length of every unique edge (e,) [fiber radii]."""
        e = self.edges()
        return np.linalg.norm(self.vertices[e[:, 1]] - self.vertices[e[:, 0]], axis=1)

    def contact_loops(self):
        """Contact loops as a list of ordered vertex-index arrays (face orientation)."""
        return contact_loops(self.contact_edges)


def unique_edges(faces):
    """Unique undirected edges (e, 2) of faces (m, 3), smaller index first."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.sort(e, axis=1)
    return np.unique(e, axis=0)


def boundary_edges(faces):
    """Directed edges (k, 2) that belong to one face only, in that face's orientation."""
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return np.ascontiguousarray(directed[counts[inverse.ravel()] == 1], dtype=np.int64)


def contact_loops(edges):
    """Chain directed boundary edges (k, 2) into closed loops (list of index arrays)."""
    nxt = {int(i): int(j) for i, j in edges}
    loops = []
    seen = set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop = [start]
        seen.add(start)
        v = nxt[start]
        while v != start:
            loop.append(v)
            seen.add(v)
            v = nxt[v]
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def _ring_zip(ring_a, ang_a, ring_b, ang_b):
    """Triangles joining two closed rings with increasing angles (zipper by angle)."""
    na, nb = len(ring_a), len(ring_b)
    tris = []
    i = j = 0
    while i < na or j < nb:
        next_a = ang_a[i + 1] if i < na else np.inf
        next_b = ang_b[j + 1] if j < nb else np.inf
        if next_a <= next_b:
            tris.append((ring_a[i % na], ring_a[(i + 1) % na], ring_b[j % nb]))
            i += 1
        else:
            tris.append((ring_a[i % na], ring_b[(j + 1) % nb], ring_b[j % nb]))
            j += 1
    return tris


def revolve(x, r, edge_length):
    """Mesh the surface of revolution of a meridian (x, r) at a target edge length.

    Parameters
    ----------
    x, r : (k,) float64
        The meridian, ordered from one contact line to the other: axial position and distance from
        the axis [fiber radii]; r = 1 at both ends (on the fiber).
    edge_length : float
        Target edge length h [fiber radii]. Rings are spaced h sqrt(3)/2 along the meridian and
        carry round(2 pi r / h) vertices, so triangles are close to equilateral.

    Returns
    -------
    Mesh
        Oriented with normals out of the liquid (away from the fiber at the apex); the two end rings
        are the contact loops and lie exactly on the cylinder.
    """
    x = np.asarray(x, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    seg = np.hypot(np.diff(x), np.diff(r))
    keep = np.concatenate([[True], seg > 0])
    x, r = x[keep], r[keep]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(r)))])
    spline_x = CubicSpline(s, x)
    spline_r = CubicSpline(s, r)
    rings = max(2, int(np.ceil(s[-1] / (edge_length * np.sqrt(3.0) / 2.0))))
    sk = np.linspace(0.0, s[-1], rings + 1)
    xk = spline_x(sk)
    rk = spline_r(sk)
    rk[0] = rk[-1] = 1.0
    xk[0], xk[-1] = x[0], x[-1]
    verts = []
    ring_ids = []
    ring_angles = []
    for k in range(rings + 1):
        count = max(6, int(round(2.0 * np.pi * rk[k] / edge_length)))
        offset = 0.5 * (k % 2)
        ang = 2.0 * np.pi * (np.arange(count + 1) + offset) / count
        start = len(verts)
        for t in ang[:-1]:
            verts.append((xk[k], rk[k] * np.cos(t), rk[k] * np.sin(t)))
        ring_ids.append(np.arange(start, start + count))
        ring_angles.append(ang)
    tris = []
    for k in range(rings):
        tris += _ring_zip(ring_ids[k], ring_angles[k], ring_ids[k + 1], ring_angles[k + 1])
    vertices = np.array(verts)
    faces = np.array(tris, dtype=np.int64)
    # Orientation: the zipper order is consistent; flip all faces if the first points inward.
    p = vertices[faces]
    c = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    centre = p.mean(axis=1)
    radial = np.zeros_like(centre)
    radial[:, 1:] = centre[:, 1:]
    if np.sum(np.einsum("ij,ij->i", c, radial) * rk.max()) < 0:
        faces = faces[:, ::-1].copy()
    return Mesh.from_faces(vertices, faces)
