"""Mesh builders and upkeep: topology, orientation, the fiber constraint; and the divergence-
theorem integrals on closed polyhedra against tetrahedra."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import barrel
from clam3d import _kernels
from clam3d.mesh import (COLLAPSE_BELOW, SPLIT_ABOVE, EdgeFaces, _interior_pairs,
                         absorb_slivers, collapse_short_edges, flip_edges, revolve, smooth,
                         split_long_edges, subdivide, upkeep)
from clam3d.meshsolve import morphology


def _closed_polyhedron(seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.standard_normal((200, 3))
    pts = 1.7 * pts / np.linalg.norm(pts, axis=1)[:, None] * (1 + 0.1 * rng.random((200, 1)))
    pts += np.array([2.0, 3.0, -4.0])
    faces = ConvexHull(pts).simplices.copy()
    p = pts[faces]
    c = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    outward = np.einsum("ij,ij->i", c, p.mean(axis=1) - pts.mean(axis=0)) > 0
    faces[~outward] = faces[~outward][:, ::-1]
    return pts, faces


@pytest.mark.parametrize("g", [(0.0, 0.0, -1.0), (-1.0, 0.0, 0.0), (0.3, -0.5, 0.81)])
def test_axial_field_integrals_equal_tetrahedral_moments(g):
    # For a closed polyhedron the divergence theorem is exact: the axis-field fluxes must equal
    # the volume and first moment summed over tetrahedra from the origin (another route).
    pts, faces = _closed_polyhedron()
    p = pts[faces]
    tet = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])) / 6.0
    moment = (tet[:, None] * p.sum(axis=1) / 4.0).sum(axis=0)
    g = np.asarray(g) / np.linalg.norm(g)
    _, vol, grav = _kernels.face_terms(pts, faces, *g)
    # exact identities, rounding of ~400 terms of size ~50 only
    assert vol == pytest.approx(tet.sum(), rel=1e-12)
    assert grav == pytest.approx(-g @ moment, rel=1e-11, abs=1e-11 * np.abs(moment).max())


def _perturbed_barrel(h=0.4, amount=0.12, seed=1):
    """A barrel mesh with vertices jiggled mostly within the surface (by amount * h), a little
    off it (amount * h / 10): a rough but unfolded mesh."""
    mesh = revolve(*barrel.from_volume(100.0, 30.0).profile(1000), h)
    rng = np.random.default_rng(seed)
    v = mesh.vertices.copy()
    free = ~mesh.on_fiber
    normals = np.empty_like(v)
    _kernels.vertex_normals(v, mesh.faces, normals, np.empty(len(v)))
    d = amount * h * rng.standard_normal((free.sum(), 3))
    n = normals[free]
    d -= 0.9 * np.einsum("ij,ij->i", d, n)[:, None] * n
    v[free] += d
    phi = mesh.phi[mesh.on_fiber] + amount * h * rng.standard_normal(mesh.on_fiber.sum())
    x = v[mesh.on_fiber, 0] + amount * h * rng.standard_normal(mesh.on_fiber.sum())
    v[mesh.on_fiber] = np.column_stack([x, np.cos(phi), np.sin(phi)])
    out = mesh.with_vertices(v)
    _check_valid(out)
    return out


def _check_valid(mesh):
    v, f = mesh.vertices, mesh.faces
    # a barrel's liquid surface is an annulus: Euler characteristic V - E + F = 0
    assert len(v) - len(mesh.edges()) + len(f) == 0
    assert morphology(mesh) == "barrel"
    assert len(mesh.contact_loops()) == 2
    rho = np.hypot(v[:, 1], v[:, 2])
    assert np.allclose(rho[mesh.on_fiber], 1.0, atol=1e-12)  # contact vertices on the fiber
    # every vertex is used, no degenerate face, and neighbours agree in orientation
    assert np.array_equal(np.unique(f), np.arange(len(v)))
    c = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert np.linalg.norm(c, axis=1).min() > 0
    unit = c / np.linalg.norm(c, axis=1)[:, None]
    pairs = _interior_pairs(f)
    assert np.einsum("ij,ij->i", unit[pairs[:, 2]], unit[pairs[:, 4]]).min() > -0.5


def test_revolve_builds_an_outward_barrel():
    exact = barrel.from_volume(100.0, 30.0)
    mesh = revolve(*exact.profile(1000), 0.3)
    _check_valid(mesh)
    _, vol, _ = _kernels.face_terms(mesh.vertices, mesh.faces, 0.0, 0.0, -1.0)
    assert vol == pytest.approx(exact.volume, rel=1e-2)  # O(h^2) chord deficit, h = 0.3
    lengths = mesh.edge_lengths()
    assert 0.5 * 0.3 < lengths.min() and lengths.max() < 1.6 * 0.3  # near-equilateral rings


def test_split_and_collapse_enforce_the_band():
    mesh = _perturbed_barrel()
    h = 0.4
    before = mesh.edge_lengths()
    assert before.max() > SPLIT_ABOVE * h and before.min() < COLLAPSE_BELOW * h
    out = mesh
    for _ in range(4):
        out = collapse_short_edges(split_long_edges(out, h), h)
    _check_valid(out)
    after = out.edge_lengths()
    # each pass fixes disjoint edges; four passes leave at most a few percent outside the band
    outside = np.mean((after > SPLIT_ABOVE * h) | (after < COLLAPSE_BELOW * h))
    assert outside < 0.5 * np.mean((before > SPLIT_ABOVE * h) | (before < COLLAPSE_BELOW * h))


def test_flips_make_the_mesh_more_delaunay():
    mesh = _perturbed_barrel()

    def bad(m):
        a, b, f1, c1, f2, c2 = _interior_pairs(m.faces).T
        v = m.vertices

        def ang(c):
            u, w = v[a] - v[c], v[b] - v[c]
            return np.arctan2(np.linalg.norm(np.cross(u, w), axis=1),
                              np.einsum("ij,ij->i", u, w))
        return np.sum(ang(c1) + ang(c2) > np.pi + 1e-9)

    out = flip_edges(mesh)
    _check_valid(out)
    assert bad(out) < 0.2 * bad(mesh)  # most violations removed (some flips are forbidden)


def test_smoothing_is_tangential_and_keeps_contact_on_fiber():
    exact = barrel.from_volume(100.0, 30.0)
    mesh = revolve(*exact.profile(1000), 0.3)
    rng = np.random.default_rng(2)
    v = mesh.vertices.copy()
    free = ~mesh.on_fiber
    # slide free vertices within the surface of revolution (along the ring) only
    phi = np.arctan2(v[free, 2], v[free, 1]) + 0.02 * rng.standard_normal(free.sum())
    rho = np.hypot(v[free, 1], v[free, 2])
    v[free, 1], v[free, 2] = rho * np.cos(phi), rho * np.sin(phi)
    out = smooth(mesh.with_vertices(v))
    _check_valid(out)
    _, v0, _ = _kernels.face_terms(mesh.vertices, mesh.faces, 0.0, 0.0, -1.0)
    _, v1, _ = _kernels.face_terms(out.vertices, out.faces, 0.0, 0.0, -1.0)
    # tangential motion changes the volume at second order only: far below the 1e-2 chord error
    assert abs(v1 / v0 - 1) < 2e-3


def test_upkeep_and_subdivide_keep_a_valid_barrel():
    mesh = upkeep(_perturbed_barrel(), 0.4)
    _check_valid(mesh)
    fine = subdivide(mesh)
    _check_valid(fine)
    assert len(fine.faces) == 4 * len(mesh.faces)
    assert fine.on_fiber.sum() == 2 * mesh.on_fiber.sum()


@pytest.mark.parametrize("theta", [3.0, 5.0, 10.0, 30.0])
def test_slivers_are_flat_faces_not_a_small_angles_regular_first_ring(theta):
    """At a small contact angle every face on the contact line is low: its free vertex rises
    at the wedge angle. Only a face flatter than its neighbours is a sliver to absorb. Before
    the slope rule (SLIVER_SLOPE) the revolved 3-deg barrel lost 20 of its 42 contact faces
    to one upkeep (a converged 5-deg clamshell at h = 0.18, 25 of 160: clam3d.mesh)."""
    x, r = barrel.from_volume(100.0, theta).profile(2000)
    mesh = revolve(x, r, 0.3)
    assert absorb_slivers(mesh) is mesh
    # flatten one contact face: its free vertex pressed onto the fiber
    i, j = mesh.contact_edges[0]
    k = EdgeFaces(mesh.faces)[(int(i), int(j))][1]
    v = mesh.vertices.copy()
    v[k, 1:] /= np.hypot(v[k, 1], v[k, 2])
    flat = mesh.with_vertices(v)
    out = absorb_slivers(flat)
    assert out.on_fiber.sum() == flat.on_fiber.sum() + 1
    assert len(out.faces) == len(flat.faces) - 1
    assert out.on_fiber[k]


def test_edge_bookkeeping_matches_the_row_sort_it_replaced():
    """unique_edges, boundary_edges and EdgeFaces (int64 keys, sorted and searched) give what
    np.unique(..., axis=0) and the face-by-face dictionary gave, on an open mesh and with a
    directed edge repeated (a face turned over: the later face wins)."""
    from clam3d.mesh import _unique_edge_rows, boundary_edges, unique_edges

    mesh = revolve(*barrel.from_volume(40.0, 30.0).profile(400), 0.4)
    faces = mesh.faces
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    rows, inverse, counts = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True,
                                      return_counts=True)
    assert np.array_equal(unique_edges(faces), rows)
    got = _unique_edge_rows(directed, return_inverse=True, return_counts=True)
    assert np.array_equal(got[0], rows) and np.array_equal(got[1].ravel(), inverse.ravel())
    assert np.array_equal(got[2], counts)
    assert np.array_equal(boundary_edges(faces), directed[counts[inverse.ravel()] == 1])
    assert len(boundary_edges(faces)) == len(mesh.contact_edges) > 0

    def loop(fs):
        out = {}
        for f, (a, b, c) in enumerate(fs.tolist()):
            out[(a, b)], out[(b, c)], out[(c, a)] = (f, c), (f, a), (f, b)
        return out

    assert EdgeFaces(faces).to_dict() == loop(faces)
    # face 0 = (p, q, r) again as (r, p, q): its edges twice, (r, p) from the new face's
    # first edge and face 0's last, so building by columns alone would let face 0 win
    p, q, r = faces[0].tolist()
    turned = np.concatenate([faces, [[r, p, q]]])
    assert EdgeFaces(turned).to_dict() == loop(turned)
    assert EdgeFaces(turned)[(r, p)] == (len(faces), q)
    # looked up in bulk: found where a face has the edge, -1 elsewhere (the reverse of a
    # contact edge, an index past the mesh)
    i, j = mesh.contact_edges[:3].T
    found, face, third = EdgeFaces(faces).lookup(np.r_[i, j[:1], len(mesh.vertices)],
                                                 np.r_[j, i[:1], 0])
    want = [loop(faces)[(a, b)] for a, b in zip(i.tolist(), j.tolist())]
    assert found.tolist() == [True] * 3 + [False, False]
    assert list(zip(face[:3].tolist(), third[:3].tolist())) == want
    assert face[3:].tolist() == third[3:].tolist() == [-1, -1]
    assert (int(j[0]), int(i[0])) not in EdgeFaces(faces)
