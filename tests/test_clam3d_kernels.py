"""clam3d numba kernels against plain-numpy twins and finite differences."""

import numpy as np
import pytest

from clam3d import _kernels
from clam3d.mesh import revolve

GRAVITY = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])


def _test_mesh(h=0.8, seed=0):
    """A non-axisymmetric surface: an axisymmetric bump with every vertex jiggled."""
    s = np.linspace(0.0, 1.0, 400)
    x = 6.0 * s - 3.0 + 0.5 * np.sin(2 * np.pi * s)
    r = 1.0 + 2.0 * np.sin(np.pi * s) ** 1.5
    mesh = revolve(x, r, h)
    rng = np.random.default_rng(seed)
    v = mesh.vertices + 0.05 * h * rng.standard_normal(mesh.vertices.shape)
    phi = np.arctan2(v[:, 2], v[:, 1])
    on = mesh.on_fiber
    v[on, 1] = np.cos(phi[on])
    v[on, 2] = np.sin(phi[on])
    return mesh.with_vertices(v)


def _twin_terms(vertices, faces, g):
    """Area, axial-field volume and gravity integral by edge-midpoint quadrature (exact for
    quadratics), a different route from the kernels' closed forms."""
    p = vertices[faces]
    c = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = 0.5 * np.linalg.norm(c, axis=1)
    mids = 0.5 * (p + np.roll(p, -1, axis=1))
    mx, my, mz = mids[..., 0], mids[..., 1], mids[..., 2]
    gx, gy, gz = g
    big_h = -(0.5 * gx * mx**2 + gy * mx * my + gz * mx * mz)
    n_x_area = 0.5 * c[:, 0]
    vol = n_x_area * mx.mean(axis=1)
    grav = n_x_area * big_h.mean(axis=1)
    return area.sum(), vol.sum(), grav.sum()


def _twin_contact(x, phi, edges, weights):
    """Contact-line integral with numpy's angle wrapping."""
    d = np.angle(np.exp(1j * (phi[edges[:, 1]] - phi[edges[:, 0]])))
    return np.sum(weights * 0.5 * (x[edges[:, 0]] + x[edges[:, 1]]) * d)


def _energy(vertices, faces, w, g):
    a, v, gr = _kernels.face_terms(vertices, faces, *g)
    return w[0] * a + w[1] * v + w[2] * gr


def test_face_terms_match_numpy_twin():
    mesh = _test_mesh()
    got = _kernels.face_terms(mesh.vertices, mesh.faces, *GRAVITY)
    want = _twin_terms(mesh.vertices, mesh.faces, GRAVITY)
    # Both are exact for flat triangles; only rounding of sums of ~1e3 terms separates them.
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_contact_integral_matches_numpy_twin():
    mesh = _test_mesh()
    x = mesh.vertices[:, 0].copy()
    w = np.linspace(0.2, 0.9, len(mesh.contact_edges))
    got = _kernels.contact_integral(x, mesh.phi, mesh.contact_edges, w)
    # Same sum, different wrapping code: agreement to rounding.
    assert got == pytest.approx(_twin_contact(x, mesh.phi, mesh.contact_edges, w), rel=1e-13)


@pytest.mark.parametrize("w", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0),
                               (1.0, -0.7, 0.3)])
def test_face_gradient_matches_central_differences(w):
    mesh = _test_mesh()
    grad = np.empty_like(mesh.vertices)
    _kernels.face_gradient(mesh.vertices, mesh.faces, *w, *GRAVITY, grad)
    rng = np.random.default_rng(1)
    eps = 1e-5  # truncation eps^2 ~ 1e-10, rounding 1e-14 * |E| / eps ~ 1e-8: both below 1e-6
    picks = rng.choice(grad.size, 40, replace=False)
    fd = np.empty(len(picks))
    for k, flat in enumerate(picks):
        v = mesh.vertices.copy().ravel()
        v[flat] += eps
        e_plus = _energy(v.reshape(-1, 3), mesh.faces, w, GRAVITY)
        v[flat] -= 2 * eps
        e_minus = _energy(v.reshape(-1, 3), mesh.faces, w, GRAVITY)
        fd[k] = (e_plus - e_minus) / (2 * eps)
    # The acceptance criterion of issue 3: relative 1e-6 against central differences.
    scale = np.abs(grad).max()
    assert np.abs(fd - grad.ravel()[picks]).max() <= 1e-6 * scale


def test_contact_gradient_matches_central_differences():
    mesh = _test_mesh()
    x = mesh.vertices[:, 0].copy()
    phi = mesh.phi.copy()   # perturbed in place below (a Mesh's own phi is read-only)
    w = np.linspace(0.2, 0.9, len(mesh.contact_edges))
    gx = np.empty_like(x)
    gphi = np.empty_like(x)
    _kernels.contact_gradient(x, phi, mesh.contact_edges, w, gx, gphi)
    eps = 1e-6  # S is bilinear in (x, phi): central differences are exact up to rounding
    idx = np.flatnonzero(mesh.on_fiber)[::3]
    for i in idx:
        for arr, g in ((x, gx), (phi, gphi)):
            keep = arr[i]
            arr[i] = keep + eps
            sp = _kernels.contact_integral(x, phi, mesh.contact_edges, w)
            arr[i] = keep - eps
            sm = _kernels.contact_integral(x, phi, mesh.contact_edges, w)
            arr[i] = keep
            # relative 1e-6 of the largest gradient entry, the criterion
            assert (sp - sm) / (2 * eps) == pytest.approx(g[i], abs=1e-6 * np.abs(gphi).max())


def test_face_hessian_matches_differences_of_gradient():
    mesh = _test_mesh()
    w = (1.0, -0.7, 0.3)
    m = len(mesh.faces)
    blocks = np.empty((m, 9, 9))
    _kernels.face_hessian_blocks(mesh.vertices, mesh.faces, *w, *GRAVITY, blocks)
    n = len(mesh.vertices)
    rng = np.random.default_rng(2)
    v = rng.standard_normal((n, 3))
    hv = np.zeros((n, 3))
    vf = v[mesh.faces].reshape(m, 9)
    prod = np.einsum("fij,fj->fi", blocks, vf).reshape(m, 3, 3)
    np.add.at(hv, mesh.faces, prod)
    eps = 1e-6  # truncation eps^2 |v|^3 ~ 1e-11; rounding 1e-16 |g| / eps ~ 1e-10
    gp = np.empty((n, 3))
    gm = np.empty((n, 3))
    _kernels.face_gradient(mesh.vertices + eps * v, mesh.faces, *w, *GRAVITY, gp)
    _kernels.face_gradient(mesh.vertices - eps * v, mesh.faces, *w, *GRAVITY, gm)
    fd = (gp - gm) / (2 * eps)
    # The acceptance criterion of issue 3: relative 1e-5 against differences of the gradient.
    assert np.abs(fd - hv).max() <= 1e-5 * np.abs(hv).max()


def test_face_hessian_is_symmetric():
    mesh = _test_mesh(h=1.2)
    blocks = np.empty((len(mesh.faces), 9, 9))
    _kernels.face_hessian_blocks(mesh.vertices, mesh.faces, 1.0, -0.4, 0.2, *GRAVITY, blocks)
    # A Hessian is symmetric; the complex step keeps it so to rounding of O(1) entries.
    assert np.abs(blocks - blocks.transpose(0, 2, 1)).max() <= 1e-12 * np.abs(blocks).max()


def test_volume_of_revolution_converges_to_exact_integral():
    # A unit-free check of orientation and the divergence-theorem volume: a meridian with known
    # volume of revolution, minus the fiber core, is reproduced to O(h^2).
    s = np.linspace(0.0, np.pi, 2001)
    x = s
    r = 1.0 + np.sin(s)
    exact = np.pi * np.trapezoid(r**2 - 1.0, x)
    errs = []
    for h in (0.2, 0.1):
        mesh = revolve(x, r, h)
        _, vol, _ = _kernels.face_terms(mesh.vertices, mesh.faces, 0.0, 0.0, -1.0)
        errs.append(abs(vol / exact - 1))
    # chords under-fill the surface by O(h^2): a halving of h cuts the error by ~4 (3 allows
    # for the non-nested ring counts of the two meshes)
    assert errs[1] < errs[0] / 3 and errs[1] < 1e-2


def test_vertex_normals_point_out_of_the_liquid():
    mesh = _test_mesh()
    normals = np.empty_like(mesh.vertices)
    areas = np.empty(len(mesh.vertices))
    _kernels.vertex_normals(mesh.vertices, mesh.faces, normals, areas)
    radial = mesh.vertices.copy()
    radial[:, 0] = 0.0
    # the test surface bulges outward: normals have a positive radial part away from the ends
    inner = ~mesh.on_fiber
    assert np.all(np.einsum("ij,ij->i", normals[inner], radial[inner]) > 0)
    # vertex areas partition the total area exactly
    a, _, _ = _kernels.face_terms(mesh.vertices, mesh.faces, 0.0, 0.0, -1.0)
    assert areas.sum() == pytest.approx(a, rel=1e-12)  # rounding only
