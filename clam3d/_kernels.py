"""Numba kernels for the clam3d energy: plain contiguous arrays in, arrays or scalars out.

Conventions shared by every kernel:

- ``vertices`` (n, 3) float64, ``faces`` (m, 3) int64, each face oriented so that
  (P1 - P0) x (P2 - P0) points out of the liquid.
- Per-face integrals over the flat triangle T with vector area c / 2, c = (P1 - P0) x (P2 - P0):
  area A = |c| / 2; volume V = (c_x / 2) mean_T(x); gravity G = (c_x / 2) mean_T(H) with
  H = -(gx x^2 / 2 + gy x y + gz x z), the antiderivative in x of the height -g.X.
  mean_T of a product of linear functions f, h is (sum f sum h + sum f_i h_i) / 12 (exact).
- ``wa, wv, wg`` weight the three integrals; gradients and Hessians are of wa A + wv V + wg G.
- Contact-line integral S = sum over edges (i -> j) of (x_i + x_j) dphi / 2, dphi = phi_j - phi_i
  wrapped into (-pi, pi]: exact for an edge straight in (x, phi).

The per-face gradient is written once, generic in its dtype; the per-face 9 x 9 Hessian is its
complex-step derivative (exact to rounding: every operation is analytic, sqrt not abs).
"""

import numpy as np
from numba import njit

# Complex-step increment: any tiny value works (no subtractive cancellation); this one keeps
# h * |coordinate|^2 far above the smallest normal number.
_COMPLEX_STEP = 1.0e-30


@njit(cache=True)
def _face_grad(p, wa, wv, wg, gx, gy, gz, out):
    """Gradient (9,) of wa A + wv V + wg G of one face with coordinates p (9,) into out (9,)."""
    e1x = p[3] - p[0]
    e1y = p[4] - p[1]
    e1z = p[5] - p[2]
    e2x = p[6] - p[0]
    e2y = p[7] - p[1]
    e2z = p[8] - p[2]
    cx = e1y * e2z - e1z * e2y
    cy = e1z * e2x - e1x * e2z
    cz = e1x * e2y - e1y * e2x
    nrm = np.sqrt(cx * cx + cy * cy + cz * cz)
    ux = cx / nrm
    uy = cy / nrm
    uz = cz / nrm
    sx = p[0] + p[3] + p[6]
    sy = p[1] + p[4] + p[7]
    sz = p[2] + p[5] + p[8]
    sxx = p[0] * p[0] + p[3] * p[3] + p[6] * p[6]
    sxy = p[0] * p[1] + p[3] * p[4] + p[6] * p[7]
    sxz = p[0] * p[2] + p[3] * p[5] + p[6] * p[8]
    q = (-0.5 * gx * (sx * sx + sxx) - gy * (sx * sy + sxy) - gz * (sx * sz + sxz)) / 12.0
    # d(c_x)/dP_i = (0, -dz, dy) with d = P_{i-1} - P_{i+1}; it multiplies mean(x)/2 and mean(H)/2.
    kc = 0.5 * (wv * sx / 3.0 + wg * q)
    half_cx = 0.5 * cx
    for i in range(3):
        im = 3 * ((i + 2) % 3)
        ip = 3 * ((i + 1) % 3)
        dx = p[im] - p[ip]
        dy = p[im + 1] - p[ip + 1]
        dz = p[im + 2] - p[ip + 2]
        xi = p[3 * i]
        yi = p[3 * i + 1]
        zi = p[3 * i + 2]
        dqx = (-gx * (sx + xi) - gy * (sy + yi) - gz * (sz + zi)) / 12.0
        dqy = -gy * (sx + xi) / 12.0
        dqz = -gz * (sx + xi) / 12.0
        out[3 * i] = 0.5 * wa * (uy * dz - uz * dy) + half_cx * (wv / 3.0 + wg * dqx)
        out[3 * i + 1] = 0.5 * wa * (uz * dx - ux * dz) - kc * dz + half_cx * wg * dqy
        out[3 * i + 2] = 0.5 * wa * (ux * dy - uy * dx) + kc * dy + half_cx * wg * dqz


@njit(cache=True)
def _face_hess(p, wa, wv, wg, gx, gy, gz, pc, oc, out):
    """Hessian (9, 9) of one face by complex step of _face_grad; pc, oc (9,) complex scratch."""
    for k in range(9):
        for j in range(9):
            pc[j] = p[j]
        pc[k] = p[k] + 1j * _COMPLEX_STEP
        _face_grad(pc, wa, wv, wg, gx, gy, gz, oc)
        for j in range(9):
            out[j, k] = oc[j].imag / _COMPLEX_STEP


@njit(cache=True)
def face_terms(vertices, faces, gx, gy, gz):
    """Totals (A, V, G) over faces: area, axial-field volume, gravity antiderivative flux."""
    area = 0.0
    vol = 0.0
    grav = 0.0
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        x0, y0, z0 = vertices[a, 0], vertices[a, 1], vertices[a, 2]
        x1, y1, z1 = vertices[b, 0], vertices[b, 1], vertices[b, 2]
        x2, y2, z2 = vertices[c, 0], vertices[c, 1], vertices[c, 2]
        e1x, e1y, e1z = x1 - x0, y1 - y0, z1 - z0
        e2x, e2y, e2z = x2 - x0, y2 - y0, z2 - z0
        cx = e1y * e2z - e1z * e2y
        cy = e1z * e2x - e1x * e2z
        cz = e1x * e2y - e1y * e2x
        area += 0.5 * np.sqrt(cx * cx + cy * cy + cz * cz)
        sx = x0 + x1 + x2
        vol += cx * sx / 6.0
        sxx = x0 * x0 + x1 * x1 + x2 * x2
        sxy = x0 * y0 + x1 * y1 + x2 * y2
        sxz = x0 * z0 + x1 * z1 + x2 * z2
        q = (-0.5 * gx * (sx * sx + sxx) - gy * (sx * (y0 + y1 + y2) + sxy)
             - gz * (sx * (z0 + z1 + z2) + sxz)) / 12.0
        grav += 0.5 * cx * q
    return area, vol, grav


@njit(cache=True)
def face_gradient(vertices, faces, wa, wv, wg, gx, gy, gz, out):
    """Accumulate the gradient of wa A + wv V + wg G into out (n, 3) (zeroed here)."""
    out[:, :] = 0.0
    p = np.empty(9)
    o = np.empty(9)
    for f in range(faces.shape[0]):
        for a in range(3):
            v = faces[f, a]
            p[3 * a] = vertices[v, 0]
            p[3 * a + 1] = vertices[v, 1]
            p[3 * a + 2] = vertices[v, 2]
        _face_grad(p, wa, wv, wg, gx, gy, gz, o)
        for a in range(3):
            v = faces[f, a]
            out[v, 0] += o[3 * a]
            out[v, 1] += o[3 * a + 1]
            out[v, 2] += o[3 * a + 2]


@njit(cache=True)
def face_hessian_blocks(vertices, faces, wa, wv, wg, gx, gy, gz, out):
    """Per-face Hessians out (m, 9, 9) of wa A + wv V + wg G (vertex-major: x0 y0 z0 x1 ...)."""
    p = np.empty(9)
    pc = np.empty(9, dtype=np.complex128)
    oc = np.empty(9, dtype=np.complex128)
    for f in range(faces.shape[0]):
        for a in range(3):
            v = faces[f, a]
            p[3 * a] = vertices[v, 0]
            p[3 * a + 1] = vertices[v, 1]
            p[3 * a + 2] = vertices[v, 2]
        _face_hess(p, wa, wv, wg, gx, gy, gz, pc, oc, out[f])


@njit(cache=True)
def face_hessian_reduced(vertices, faces, dirs, wa, wv, wg, gx, gy, gz, out):
    """Reduced per-face Hessian out (m, 3, 3): entry (a, b) = dirs[fa] . H_ab . dirs[fb]."""
    p = np.empty(9)
    pc = np.empty(9, dtype=np.complex128)
    oc = np.empty(9, dtype=np.complex128)
    h = np.empty((9, 9))
    for f in range(faces.shape[0]):
        for a in range(3):
            v = faces[f, a]
            p[3 * a] = vertices[v, 0]
            p[3 * a + 1] = vertices[v, 1]
            p[3 * a + 2] = vertices[v, 2]
        _face_hess(p, wa, wv, wg, gx, gy, gz, pc, oc, h)
        for a in range(3):
            va = faces[f, a]
            for b in range(3):
                vb = faces[f, b]
                s = 0.0
                for al in range(3):
                    for be in range(3):
                        s += dirs[va, al] * h[3 * a + al, 3 * b + be] * dirs[vb, be]
                out[f, a, b] = s


@njit(cache=True)
def _wrap(d):
    """Angle difference wrapped into (-pi, pi]."""
    while d > np.pi:
        d -= 2.0 * np.pi
    while d <= -np.pi:
        d += 2.0 * np.pi
    return d


@njit(cache=True)
def contact_integral(x, phi, edges, weights):
    """S = sum_e weights[e] (x_i + x_j) wrap(phi_j - phi_i) / 2 over edges (k, 2) (i -> j)."""
    s = 0.0
    for e in range(edges.shape[0]):
        i = edges[e, 0]
        j = edges[e, 1]
        s += weights[e] * 0.5 * (x[i] + x[j]) * _wrap(phi[j] - phi[i])
    return s


@njit(cache=True)
def contact_gradient(x, phi, edges, weights, gx, gphi):
    """Gradient of contact_integral into gx, gphi (n,) (zeroed here)."""
    gx[:] = 0.0
    gphi[:] = 0.0
    for e in range(edges.shape[0]):
        i = edges[e, 0]
        j = edges[e, 1]
        w = weights[e]
        d = _wrap(phi[j] - phi[i])
        gx[i] += 0.5 * w * d
        gx[j] += 0.5 * w * d
        half = 0.5 * w * (x[i] + x[j])
        gphi[j] += half
        gphi[i] -= half


@njit(cache=True)
def vertex_normals(vertices, faces, normals, areas):
    """Unit area-weighted vertex normals (n, 3) and vertex areas (n,) (one third of faces)."""
    normals[:, :] = 0.0
    areas[:] = 0.0
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        e1x = vertices[b, 0] - vertices[a, 0]
        e1y = vertices[b, 1] - vertices[a, 1]
        e1z = vertices[b, 2] - vertices[a, 2]
        e2x = vertices[c, 0] - vertices[a, 0]
        e2y = vertices[c, 1] - vertices[a, 1]
        e2z = vertices[c, 2] - vertices[a, 2]
        cx = e1y * e2z - e1z * e2y
        cy = e1z * e2x - e1x * e2z
        cz = e1x * e2y - e1y * e2x
        third = np.sqrt(cx * cx + cy * cy + cz * cz) / 6.0
        for v in (a, b, c):
            normals[v, 0] += cx
            normals[v, 1] += cy
            normals[v, 2] += cz
            areas[v] += third
    for v in range(vertices.shape[0]):
        nrm = np.sqrt(normals[v, 0] ** 2 + normals[v, 1] ** 2 + normals[v, 2] ** 2)
        if nrm > 0.0:
            normals[v, 0] /= nrm
            normals[v, 1] /= nrm
            normals[v, 2] /= nrm
