"""The liquid-vapour surface mesh: data, builders and upkeep (refine, collapse, flip, smooth).

Geometry: the fiber is the unit cylinder y^2 + z^2 = 1 around the x axis. The mesh covers only
the liquid-vapour surface; faces are oriented with their normal out of the liquid. Boundary
(contact-line) vertices lie exactly on the cylinder and move with two degrees of freedom
(x, phi = atan2(z, y)).
"""

import math
from dataclasses import dataclass, replace
from functools import cached_property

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

    @cached_property
    def phi(self):
        """Angle atan2(z, y) of every vertex (n,) [rad], read-only.

        Computed once per mesh (the vertices of a Mesh are not changed in place: new
        positions make a new Mesh, ``with_vertices``); a Newton round asks for it dozens of
        times."""
        phi = np.arctan2(self.vertices[:, 2], self.vertices[:, 1])
        phi.flags.writeable = False
        return phi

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


@dataclass(frozen=True)
class Sizing:
    """Target edge length over the surface: h(X) = h * min(max(rho, 1), cap)^grade [r].

    rho is the distance of X from the fiber axis. grade = 0 is a uniform mesh; grade > 0
    keeps the edges fine near the fiber and the contact line, where the surface curves on
    the fiber's scale, and lets them grow on the far free surface of a large drop, whose
    curvature falls like 1 / rho. With discretisation error density ~ h^2 kappa^2 per unit
    area and kappa ~ 1 / rho, grade = 1/2 minimises the error for a given number of
    triangles (clam3d.accuracy). Every nested-iteration level halves h and keeps the grade,
    so the levels stay a family of one mesh and their h^2 error expansion holds.

    Attributes
    ----------
    h : float
        Edge length at the fiber (rho <= 1) [r], > 0.
    grade : float
        Exponent of the growth with rho [-], >= 0.
    cap : float
        rho beyond which the edge length stops growing [r], >= 1.
    """

    h: float
    grade: float = 0.0
    cap: float = np.inf

    def __post_init__(self):
        if not (np.isfinite(self.h) and self.h > 0.0):
            raise ValueError(f"edge_length must be a positive number of fiber radii, got {self.h}")
        if not (np.isfinite(self.grade) and self.grade >= 0.0):
            raise ValueError(f"grade must be >= 0, got {self.grade}")
        if not self.cap >= 1.0:
            raise ValueError(f"cap must be >= 1 fiber radius, got {self.cap}")

    def at_radius(self, rho):
        """Target edge length at distance rho from the axis [r], array-valued like rho."""
        if self.grade == 0.0:
            return self.h * np.ones_like(np.asarray(rho, dtype=np.float64))
        return self.h * np.clip(rho, 1.0, self.cap) ** self.grade

    def __call__(self, points):
        """Target edge length at points (k, 3) [r], (k,)."""
        points = np.asarray(points, dtype=np.float64)
        return self.at_radius(np.hypot(points[..., 1], points[..., 2]))

    def scaled(self, factor):
        """The same grading with every edge length times ``factor`` (nested iteration: 1/2)."""
        return replace(self, h=self.h * factor)

    @property
    def largest(self):
        """Largest target edge length [r] (at rho = cap; infinite for an uncapped grade)."""
        return self.h * self.cap ** self.grade


def as_sizing(edge_length):
    """A Sizing from a Sizing or a uniform edge length [r]."""
    if isinstance(edge_length, Sizing):
        return edge_length
    return Sizing(float(edge_length))


def _edge_keys(pairs):
    """One int64 key per undirected edge of the rows (k, 2), lo * n + hi (n: one more than the
    largest index), and n: sorting the keys sorts the edges lexicographically, as
    np.unique(..., axis=0) would, at a fraction of its cost (no structured-row sort)."""
    pairs = np.asarray(pairs, dtype=np.int64)
    n = int(pairs.max()) + 1 if pairs.size else 1
    lo, hi = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
    return lo * n + hi, n


def _unique_edge_rows(pairs, **kwargs):
    """np.unique(np.sort(pairs, axis=1), axis=0, **kwargs) on int64 keys (_edge_keys): the same
    rows in the same order, the same inverse and counts."""
    key, n = _edge_keys(pairs)
    out = np.unique(key, **kwargs)
    keys, rest = (out[0], out[1:]) if kwargs else (out, ())
    rows = np.column_stack([keys // n, keys % n]) if len(keys) else np.zeros((0, 2), np.int64)
    return (rows, *rest) if kwargs else rows


def unique_edges(faces):
    """Unique undirected edges (e, 2) of faces (m, 3), smaller index first, sorted."""
    return _unique_edge_rows(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]],
                                             faces[:, [2, 0]]]))


def boundary_edges(faces):
    """Directed edges (k, 2) that belong to one face only, in that face's orientation."""
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, inverse, counts = _unique_edge_rows(directed, return_inverse=True, return_counts=True)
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


def contact_crossings(mesh):
    """Number of pairs of contact edges that cross in the unrolled (x, phi) plane.

    Edges are straight in (x, phi); phi is periodic, so each edge is also tested against the
    others shifted by +-2 pi. Zero for a simple contact line; a clamshell whose contact line has
    closed round the fiber (its two sides met above it), or any folded contact line, has
    crossings. Edges sharing a vertex do not count.
    """
    e = mesh.contact_edges
    if len(e) < 4:
        return 0
    x = mesh.vertices[:, 0]
    phi = mesh.phi
    a = np.column_stack([x[e[:, 0]], phi[e[:, 0]]])
    d = np.column_stack([x[e[:, 1]] - x[e[:, 0]], _wrap(phi[e[:, 1]] - phi[e[:, 0]])])
    share = ((e[:, None, 0] == e[None, :, 0]) | (e[:, None, 0] == e[None, :, 1])
             | (e[:, None, 1] == e[None, :, 0]) | (e[:, None, 1] == e[None, :, 1]))
    den = d[:, None, 0] * d[None, :, 1] - d[:, None, 1] * d[None, :, 0]
    parallel = den == 0.0
    den = np.where(parallel, 1.0, den)
    count = 0
    for shift in (-2.0 * np.pi, 0.0, 2.0 * np.pi):
        rx = a[None, :, 0] - a[:, None, 0]
        ry = a[None, :, 1] + shift - a[:, None, 1]
        t = (rx * d[None, :, 1] - ry * d[None, :, 0]) / den
        u = (rx * d[:, None, 1] - ry * d[:, None, 0]) / den
        hit = (t > 0.0) & (t < 1.0) & (u > 0.0) & (u < 1.0) & ~parallel & ~share
        count += int(np.count_nonzero(hit))
    return count // 2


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
    edge_length : float or Sizing
        Target edge length h [fiber radii], uniform or graded with the distance from the axis
        (Sizing). Rings are spaced h sqrt(3)/2 along the meridian (h taken on the ring) and
        carry round(2 pi r / h) vertices, so triangles are close to equilateral.

    Returns
    -------
    Mesh
        Oriented with normals out of the liquid (away from the fiber at the apex); the two end rings
        are the contact loops and lie exactly on the cylinder.
    """
    sizing = as_sizing(edge_length)
    x = np.asarray(x, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    seg = np.hypot(np.diff(x), np.diff(r))
    keep = np.concatenate([[True], seg > 0])
    x, r = x[keep], r[keep]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(r)))])
    spline_x = CubicSpline(s, x)
    spline_r = CubicSpline(s, r)
    # rings uniform in u = integral of ds / h(r(s)): spacing h sqrt(3)/2 where h is local
    local = sizing.at_radius(r)
    u = np.concatenate([[0.0], np.cumsum(np.diff(s) * 0.5 * (1.0 / local[1:] + 1.0 / local[:-1]))])
    rings = max(2, int(np.ceil(u[-1] / (np.sqrt(3.0) / 2.0))))
    sk = np.interp(np.linspace(0.0, u[-1], rings + 1), u, s)
    xk = spline_x(sk)
    rk = spline_r(sk)
    rk[0] = rk[-1] = 1.0
    xk[0], xk[-1] = x[0], x[-1]
    hk = sizing.at_radius(rk)
    verts = []
    ring_ids = []
    ring_angles = []
    for k in range(rings + 1):
        count = max(6, int(round(2.0 * np.pi * rk[k] / hk[k])))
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


# Mesh upkeep. Edge-length band relative to the target h: split above, collapse below.
SPLIT_ABOVE = 1.6
COLLAPSE_BELOW = 0.5
#: Passes of split_long_edges per upkeep round (each splits disjoint faces only): enough to
#: bring an edge stretched 4x back into the band in one round. One pass was not: on a pendant
#: branch grown from V_R 173 to 608 (theta 30 deg, Bo 0.0218) the bottom of the drop kept
#: edges 4.4x their target, and the fold moved with every subdivision (612.7, 598.1, 582.1).
SPLIT_PASSES = 4
# A face on a contact edge whose free vertex lies this close to the fiber (height above it,
# in edge lengths of the contact edge) is a sliver left behind by a moving contact line...
SLIVER_HEIGHT = 0.1
#: ... or lower than SLIVER_SLOPE of a regular face's height where that is less: a regular
#: face on the contact line rises at the liquid's wedge angle (its free vertex 0.87 edge
#: lengths from the edge, at height 0.87 s with s the median slope of the contact faces,
#: ~sin(theta)), so the height rule alone took every regular face for a sliver below theta
#: ~ 6.6 deg (and above ~ 173 deg).
#: Measured on the theta 5 deg, Bo 0.1 pendant clamshell (V_R 95.1, h = 0.18, median slope
#: 0.123): one upkeep absorbed 25 of its 160 contact faces (the KKT residual went from 7e-9
#: to 1.8, the contact line bitten a ring deep). The rule changes nothing where
#: 0.87 SLIVER_SLOPE s >= SLIVER_HEIGHT, theta between ~ 13 and 167 deg.
SLIVER_SLOPE = 0.5
REGULAR_DEPTH = 0.5 * math.sqrt(3.0)
# Tangential smoothing: relaxation factor and sweeps per upkeep call.
SMOOTH_FACTOR = 0.5
SMOOTH_SWEEPS = 3


def _face_normals(vertices, faces):
    p = vertices[faces]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def _vertex_normals(vertices, faces):
    c = _face_normals(vertices, faces)
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, faces[:, k], c)
    return n / np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]


def _wrap(d):
    return (d + np.pi) % (2.0 * np.pi) - np.pi


def _on_cylinder(x, phi):
    return np.column_stack([x, np.cos(phi), np.sin(phi)])


def smooth(mesh, factor=SMOOTH_FACTOR, sweeps=SMOOTH_SWEEPS):
    """Tangential umbrella smoothing.

    Free vertices move toward the mean of their neighbours within their tangent plane; contact
    vertices slide along the contact line toward the midpoint of their two contact neighbours and
    stay exactly on the cylinder. The surface moves only at second order in the displacement.
    """
    v = mesh.vertices.copy()
    edges = mesh.edges()
    n = len(v)
    deg = np.bincount(edges.ravel(), minlength=n).astype(float)
    e = mesh.contact_edges
    # contact vertices slide along their loop: each is the tail of exactly one contact edge
    # (a vertex flagged on the fiber that no contact edge reaches is left where it is)
    c = e[:, 0]
    nxt = np.full(n, -1, dtype=np.int64)
    prv = np.full(n, -1, dtype=np.int64)
    nxt[e[:, 0]] = e[:, 1]
    prv[e[:, 1]] = e[:, 0]
    c = c[prv[c] >= 0]
    free = ~mesh.on_fiber
    for _ in range(sweeps):
        acc = np.zeros_like(v)
        np.add.at(acc, edges[:, 0], v[edges[:, 1]])
        np.add.at(acc, edges[:, 1], v[edges[:, 0]])
        d = acc / deg[:, None] - v
        nrm = _vertex_normals(v, mesh.faces)
        d -= np.einsum("ij,ij->i", d, nrm)[:, None] * nrm
        v[free] += factor * d[free]
        x = v[:, 0]
        phi = np.arctan2(v[:, 2], v[:, 1])
        tx = x[nxt[c]] - x[prv[c]]
        tphi = _wrap(phi[nxt[c]] - phi[prv[c]])
        norm = np.hypot(tx, tphi)
        tx, tphi = tx / norm, tphi / norm
        mx = 0.5 * (x[nxt[c]] + x[prv[c]]) - x[c]
        mphi = _wrap(phi[prv[c]] + 0.5 * _wrap(phi[nxt[c]] - phi[prv[c]]) - phi[c])
        along = factor * (mx * tx + mphi * tphi)
        v[c] = _on_cylinder(x[c] + along * tx, phi[c] + along * tphi)
    return mesh.with_vertices(v)


class EdgeFaces:
    """Directed edge (i, j) -> (face index, third vertex), looked up by sorted int64 keys.

    The same map a face-by-face loop over ``faces`` builds in a dictionary (edges (a, b),
    (b, c), (c, a) of each face; a directed edge twice, as when a face is turned over: the
    later face wins), without building one: the upkeep asks only for the few edges it
    changes, and a dictionary of every edge had cost a fifth of the upkeep.
    """

    def __init__(self, faces):
        faces = np.asarray(faces, dtype=np.int64)
        m = len(faces)
        # row 3 f + s is face f's edge s, so a stable sort keeps a repeated key in face order
        tail = faces.ravel()
        head = faces[:, [1, 2, 0]].ravel()
        third = faces[:, [2, 0, 1]].ravel()
        self._n = int(faces.max()) + 1 if m else 1
        key = tail * self._n + head
        order = np.argsort(key, kind="stable")
        key = key[order]
        last = np.ones(len(key), dtype=bool)
        last[:-1] = key[1:] != key[:-1]      # the latest face of each repeated key
        self._key = key[last]
        self._face = (order[last] // 3).astype(np.int64)
        self._third = third[order[last]]

    def lookup(self, i, j):
        """For directed edges i -> j (arrays): (found, face, third); face and third are -1
        where the edge is not a face's."""
        i, j = np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64)
        valid = (i >= 0) & (i < self._n) & (j >= 0) & (j < self._n)
        want = np.where(valid, i * self._n + j, -1)
        if not len(self._key):
            none = np.full(want.shape, -1)
            return np.zeros(want.shape, dtype=bool), none, none.copy()
        pos = np.minimum(np.searchsorted(self._key, want), len(self._key) - 1)
        found = valid & (self._key[pos] == want)
        return found, np.where(found, self._face[pos], -1), np.where(found, self._third[pos], -1)

    def __contains__(self, edge):
        return bool(self.lookup([edge[0]], [edge[1]])[0][0])

    def __getitem__(self, edge):
        found, face, third = self.lookup([edge[0]], [edge[1]])
        if not found[0]:
            raise KeyError(edge)
        return int(face[0]), int(third[0])

    def to_dict(self):
        """The whole map as a dictionary {(i, j): (face, third)}."""
        tail, head = (self._key // self._n).tolist(), (self._key % self._n).tolist()
        return dict(zip(zip(tail, head), zip(self._face.tolist(), self._third.tolist())))


def _interior_pairs(faces):
    """Interior edges as rows (a, b, f1, c1, f2, c2): faces f1 = (a, b, c1), f2 = (b, a, c2)."""
    m = len(faces)
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    third = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    owner = np.tile(np.arange(m), 3)
    key = directed[:, 0] * (faces.max() + 1) + directed[:, 1]
    rkey = directed[:, 1] * (faces.max() + 1) + directed[:, 0]
    order = np.argsort(key)
    pos = np.searchsorted(key[order], rkey)
    pos = np.minimum(pos, len(key) - 1)
    match = order[pos]
    has = (key[match] == rkey) & (directed[:, 0] < directed[:, 1])
    k = np.flatnonzero(has)
    j = match[k]
    return np.column_stack([directed[k, 0], directed[k, 1], owner[k], third[k], owner[j],
                            third[j]])


def _opposite_angles(v, a, b, c):
    """Angle at c of the triangles (a, b, c), vectorised."""
    u, w = v[a] - v[c], v[b] - v[c]
    return np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))


def flip_edges(mesh, max_passes=5):
    """Delaunay edge flips: flip an interior edge when its two opposite angles sum above pi.

    Never creates an edge between two contact vertices (it would cut across the fiber) or a
    duplicate edge, and never turns a face over.
    """
    faces = mesh.faces.copy()
    v = mesh.vertices
    on = mesh.on_fiber
    n = len(v)
    for _ in range(max_passes):
        pairs = _interior_pairs(faces)
        a, b, f1, c1, f2, c2 = pairs.T
        total = _opposite_angles(v, a, b, c1) + _opposite_angles(v, a, b, c2)
        cand = np.flatnonzero((total > np.pi + 1e-9) & ~(on[c1] & on[c2]))
        if len(cand) == 0:
            break
        cand = cand[np.argsort(-total[cand])]
        # the flipped faces (a, c2, c1), (c2, b, c1) keep the orientation of the pair (the
        # vertices do not move within a pass, so this is decided for every candidate at once)
        a, b, c1, c2 = (q[cand] for q in (a, b, c1, c2))
        old_n = (np.cross(v[b] - v[a], v[c1] - v[a]) + np.cross(v[a] - v[b], v[c2] - v[b]))
        keeps = ((np.einsum("ij,ij->i", np.cross(v[c2] - v[a], v[c1] - v[a]), old_n) > 0)
                 & (np.einsum("ij,ij->i", np.cross(v[b] - v[c2], v[c1] - v[c2]), old_n) > 0))
        e = unique_edges(faces)
        edge_set = set((e[:, 0] * n + e[:, 1]).tolist())
        touched = set()
        flips = 0
        for (a, b, f1, c1, f2, c2), ok in zip(pairs[cand].tolist(), keeps.tolist()):
            if f1 in touched or f2 in touched:
                continue
            new_key = min(c1, c2) * n + max(c1, c2)
            if new_key in edge_set or not ok:
                continue
            faces[f1] = (a, c2, c1)
            faces[f2] = (c2, b, c1)
            touched.update((f1, f2))
            edge_set.discard(min(a, b) * n + max(a, b))
            edge_set.add(new_key)
            flips += 1
        if flips == 0:
            break
    return Mesh(v, faces, mesh.contact_edges, on)


def split_long_edges(mesh, edge_length, above=SPLIT_ABOVE):
    """Split every edge longer than above * edge_length at its midpoint (one pass, disjoint faces).

    ``edge_length`` is a float or a Sizing (target at the edge's midpoint). A contact edge's
    midpoint is taken in (x, phi) so that the new vertex lies on the fiber.
    """
    v = mesh.vertices
    e = mesh.edges()
    length = np.linalg.norm(v[e[:, 1]] - v[e[:, 0]], axis=1)
    excess = length / as_sizing(edge_length)(0.5 * (v[e[:, 0]] + v[e[:, 1]]))
    order = np.argsort(-excess)
    order = order[:np.count_nonzero(excess > above)]     # the long edges, longest first
    if len(order) == 0:
        return mesh
    tails, heads = e[order, 0], e[order, 1]
    emap = EdgeFaces(mesh.faces)
    columns = emap.lookup(tails, heads) + emap.lookup(heads, tails)
    new_v = []    # vertices added, numbered from len(v)
    new_faces = []
    touched = set()
    for a, b, h1, f1, t1, h2, f2, t2 in zip(tails.tolist(), heads.tolist(),
                                            *(c.tolist() for c in columns)):
        sides = [s for s, h in (((a, b, f1, t1), h1), ((b, a, f2, t2), h2)) if h]
        if any(s[2] in touched for s in sides):
            continue
        w = len(v) + len(new_v)
        if len(sides) == 1:
            pa, pb = v[a], v[b]
            phi_a = np.arctan2(pa[2], pa[1])
            phi_m = phi_a + 0.5 * _wrap(np.arctan2(pb[2], pb[1]) - phi_a)
            new_v.append(_on_cylinder([0.5 * (pa[0] + pb[0])], [phi_m])[0])
        else:
            new_v.append(0.5 * (v[a] + v[b]))
        for i, j, f, third in sides:
            touched.add(f)
            new_faces.append([i, w, third])
            new_faces.append([w, j, third])
    keep = np.ones(len(mesh.faces), dtype=bool)
    keep[list(touched)] = False
    faces = np.concatenate([mesh.faces[keep], np.array(new_faces, dtype=np.int64)])
    return Mesh.from_faces(np.concatenate([v, np.array(new_v)]), faces)


def _adjacency(rows, values, n):
    """CSR of values grouped by rows (both (k,)): values of row q are out[ptr[q]:ptr[q + 1]],
    in their order of appearance."""
    order = np.argsort(rows, kind="stable")
    ptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))])
    return ptr, values[order]


def collapse_short_edges(mesh, edge_length, below=COLLAPSE_BELOW):
    """Collapse edges shorter than below * edge_length (one pass, disjoint neighbourhoods).

    ``edge_length`` is a float or a Sizing (target at the edge's midpoint). An edge is collapsed only if the link condition holds (the two ends share exactly the
    neighbours of the faces on the edge), it is not an interior edge joining two contact
    vertices, and no face turns over. A contact vertex keeps the merged vertex on the fiber.
    Neighbourhoods are those of the mesh passed in: a collapse locks the neighbours of both
    ends, so no later collapse of the pass sees a face it changed.
    """
    v = mesh.vertices.copy()
    faces = mesh.faces.copy()
    on = mesh.on_fiber
    e = mesh.edges()
    length = np.linalg.norm(v[e[:, 1]] - v[e[:, 0]], axis=1)
    length = length / as_sizing(edge_length)(0.5 * (v[e[:, 0]] + v[e[:, 1]]))
    short = np.flatnonzero(length < below)
    if len(short) == 0:
        return mesh
    short = short[np.argsort(length[short])]
    tails, heads = e[short, 0], e[short, 1]
    emap = EdgeFaces(faces)
    columns = emap.lookup(tails, heads) + emap.lookup(heads, tails)
    n = len(v)
    n_ptr, n_of = _adjacency(np.concatenate([e[:, 0], e[:, 1]]),
                             np.concatenate([e[:, 1], e[:, 0]]), n)
    f_ptr, f_of = _adjacency(faces.ravel(), np.repeat(np.arange(len(faces)), 3), n)

    def neighbours(q):
        return set(n_of[n_ptr[q]:n_ptr[q + 1]].tolist())

    def faces_of(q):
        return set(f_of[f_ptr[q]:f_ptr[q + 1]].tolist())

    alive = np.ones(len(faces), dtype=bool)
    locked = set()
    for a, b, h1, f1, t1, h2, f2, t2 in zip(tails.tolist(), heads.tolist(),
                                            *(c.tolist() for c in columns)):
        if a in locked or b in locked:
            continue
        boundary = h1 != h2
        if on[a] and on[b] and not boundary:
            continue
        opposite = {t for t, h in ((t1, h1), (t2, h2)) if h}
        around_a, around_b = neighbours(a), neighbours(b)
        if around_a & around_b != opposite:
            continue
        if boundary:
            phi_a = np.arctan2(v[a, 2], v[a, 1])
            phi_m = phi_a + 0.5 * _wrap(np.arctan2(v[b, 2], v[b, 1]) - phi_a)
            target = _on_cylinder([0.5 * (v[a, 0] + v[b, 0])], [phi_m])[0]
        elif on[a]:
            target = v[a]
        elif on[b]:
            target = v[b]
        else:
            target = 0.5 * (v[a] + v[b])
        drop = {f for f, h in ((f1, h1), (f2, h2)) if h}
        changed = _collapse_faces(v, faces, on, a, b, target, faces_of(a) | faces_of(b), drop)
        if changed is None:
            continue
        v[a] = target
        for f in changed:
            faces[f][faces[f] == b] = a
        for f in drop:
            alive[f] = False
        locked.update(around_a | around_b | {a, b})
    faces = faces[alive]
    used = np.unique(faces)
    index = -np.ones(len(v), dtype=np.int64)
    index[used] = np.arange(len(used))
    return Mesh.from_faces(v[used], index[faces])


def _collapse_faces(v, faces, on, a, b, target, around, drop):
    """The faces round edge (a, b) that a collapse onto ``target`` changes, or None when it
    would turn one over or lay one flat on the fiber."""
    changed = []
    merged_on = on[a] or on[b]
    for f in around:
        if f in drop:
            continue
        tri = faces[f].copy()
        others = [q for q in tri.tolist() if q != a and q != b]
        if merged_on and all(on[q] for q in others):
            # the face would lie flat on the fiber with all three corners on the contact
            # line (an "ear"): its middle contact vertex would keep a single face and
            # vanishing area, which stalls Newton
            return None
        before = np.cross(v[tri[1]] - v[tri[0]], v[tri[2]] - v[tri[0]])
        p = v[tri].copy()
        p[(tri == a) | (tri == b)] = target
        after = np.cross(p[1] - p[0], p[2] - p[0])
        if np.dot(before, after) <= 0.0:
            return None
        changed.append(f)
    return changed


def absorb_slivers(mesh, height=SLIVER_HEIGHT):
    """Let the contact line pass over free vertices that lie on the fiber beside it.

    A face (i, j, k) on a contact edge (i -> j) whose free vertex k lies within
    ``height`` * |P_i - P_j| of the fiber surface (or inside it), and within half the height
    a regular face has at the mesh's wedge slope (SLIVER_SLOPE, _typical_slope), is a sliver
    flat on the fiber: the wetted patch already covers it. The face is removed and k moves
    radially onto the cylinder, becoming a contact vertex between i and j (the area and
    volume change at second order in the sliver's height). One pass; a vertex is absorbed at
    most once, and only while it has no other contact neighbour (the patch stays a disk).
    """
    v = mesh.vertices
    on = mesh.on_fiber
    faces = mesh.faces
    rho = np.hypot(v[:, 1], v[:, 2])
    edges = mesh.edges()
    cross = edges[on[edges[:, 0]] != on[edges[:, 1]]]
    # contact neighbours of each free vertex: its edges to the contact line
    contact_degree = np.bincount(np.where(on[cross[:, 0]], cross[:, 1], cross[:, 0]),
                                 minlength=len(v))
    ce = mesh.contact_edges
    found, beside, opposite = EdgeFaces(faces).lookup(ce[:, 0], ce[:, 1])  # face, free vertex
    if not found.all():
        raise ValueError("absorb_slivers: the mesh's contact edges are not edges of its faces")
    height = min(height, SLIVER_SLOPE * REGULAR_DEPTH * _typical_slope(mesh, opposite))
    drop, absorbed = [], []     # the sliver faces and their free vertices
    used = set()
    for (i, j), f, k in zip(ce.tolist(), beside.tolist(), opposite.tolist()):
        if on[k] or k in used or i in used or j in used or contact_degree[k] != 2:
            continue
        if rho[k] - 1.0 > height * np.linalg.norm(v[i] - v[j]):
            continue
        drop.append(f)
        absorbed.append(k)
        used.update((i, j, k))
    if not drop:
        return mesh
    v = v.copy()
    v[absorbed, 1:] /= rho[absorbed, None]
    keep = np.ones(len(faces), dtype=bool)
    keep[drop] = False
    return Mesh.from_faces(v, faces[keep])


def _typical_slope(mesh, opposite):
    """Median apparent slope of the faces on the contact line (``opposite``: the third vertex
    of each contact edge's face): the height of each one's free vertex above the fiber over
    its distance from the contact edge's line (~ sin of the liquid's wedge angle); inf
    without such faces."""
    edges, k = mesh.contact_edges, opposite
    free = ~mesh.on_fiber[k]
    if not np.any(free):
        return np.inf
    v = mesh.vertices
    a, b, p = v[edges[free, 0]], v[edges[free, 1]], v[k[free]]
    e = b - a
    dist = np.linalg.norm(np.cross(e, p - a), axis=1) / np.linalg.norm(e, axis=1)
    return float(np.median((np.hypot(p[:, 1], p[:, 2]) - 1.0) / np.maximum(dist, 1e-300)))


def upkeep(mesh, edge_length):
    """One round of mesh upkeep: slivers absorbed into the wetted patch, edge-length band
    (split long, collapse short), Delaunay flips, tangential smoothing, and flips again.

    Parameters
    ----------
    mesh : Mesh
    edge_length : float or Sizing
        Target edge length h [fiber radii]; edges are kept within
        [COLLAPSE_BELOW h, SPLIT_ABOVE h] of the target at their midpoint.
    """
    mesh = absorb_slivers(mesh)
    for _ in range(SPLIT_PASSES):
        split = split_long_edges(mesh, edge_length)
        if split is mesh:
            break
        mesh = split
    mesh = collapse_short_edges(mesh, edge_length)
    mesh = flip_edges(mesh)
    mesh = smooth(mesh)
    return keep_outside(flip_edges(mesh))


def keep_outside(mesh):
    """Free vertices that a midpoint or smoothing put inside the fiber, moved radially onto it
    (the one-sided constraint; they stay free)."""
    v = mesh.vertices
    rho = np.hypot(v[:, 1], v[:, 2])
    inside = (rho < 1.0) & ~mesh.on_fiber
    if not np.any(inside):
        return mesh
    v = v.copy()
    v[inside, 1:] /= rho[inside, None]
    return mesh.with_vertices(v)


def subdivide(mesh):
    """Split every face into four at its edge midpoints (edge length h -> h / 2).

    An interior midpoint is lifted toward the surface with the end normals (a circular-arc
    estimate, sagitta (n_a - n_b).(p_a - p_b) / 8; n_a.(p_a - p_b) / 4 with the free end's
    normal on edges from the fiber), a contact-edge midpoint is taken in (x, phi) on the fiber,
    so the refined surface starts close to the coarse one's smooth interpolant.
    """
    v = mesh.vertices
    faces = mesh.faces
    n = len(v)
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges, inverse = _unique_edge_rows(directed, return_inverse=True)
    inverse = inverse.ravel()
    a, b = edges[:, 0], edges[:, 1]
    normals = _vertex_normals(v, faces)
    mid = 0.5 * (v[a] + v[b])
    nm = normals[a] + normals[b]
    nm /= np.maximum(np.linalg.norm(nm, axis=1), 1e-300)[:, None]
    sag = np.einsum("ij,ij->i", normals[a] - normals[b], v[a] - v[b]) / 8.0
    # A contact vertex's normal sees faces on one side only: lift edges from the fiber with the
    # free end's normal alone (circle through both ends, tangent to that normal's plane).
    on = mesh.on_fiber
    for free, fixed in ((a, b), (b, a)):
        one = ~on[free] & on[fixed]
        nm[one] = normals[free[one]]
        sag[one] = np.einsum("ij,ij->i", normals[free[one]], v[free[one]] - v[fixed[one]]) / 4.0
    mid += sag[:, None] * nm
    contact = np.zeros(len(edges), dtype=bool)
    ce = np.sort(mesh.contact_edges, axis=1)
    key = edges[:, 0] * n + edges[:, 1]
    contact[np.isin(key, ce[:, 0] * n + ce[:, 1])] = True
    phi_a = np.arctan2(v[a, 2], v[a, 1])
    phi_m = phi_a + 0.5 * _wrap(np.arctan2(v[b, 2], v[b, 1]) - phi_a)
    mid[contact] = _on_cylinder(0.5 * (v[a, 0] + v[b, 0]), phi_m)[contact]
    # free midpoints stay outside the fiber
    rho = np.hypot(mid[:, 1], mid[:, 2])
    inside = (rho < 1.0) & ~contact
    mid[inside, 1:] /= rho[inside, None]
    m = len(faces)
    e01, e12, e20 = (n + inverse[k * m:(k + 1) * m] for k in range(3))
    f0, f1, f2 = faces[:, 0], faces[:, 1], faces[:, 2]
    new_faces = np.concatenate([np.column_stack([f0, e01, e20]), np.column_stack([e01, f1, e12]),
                                np.column_stack([e20, e12, f2]), np.column_stack([e01, e12, e20])])
    return Mesh.from_faces(np.concatenate([v, mid]), new_faces)
