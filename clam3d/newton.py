"""Volume-constrained minimiser: projected gradient steps, then Newton on normal motion.

Degrees of freedom. Each vertex moves along one direction d_i (the *frame*): a free vertex
along its unit vertex normal, a contact vertex on the cylinder along the
in-surface conormal nu = (nu_x, nu_phi) of the contact line (perpendicular to it in the unrolled
(x, phi) plane), i.e. X(s) = (x + s nu_x, cos(phi + s nu_phi), sin(phi + s nu_phi)). Tangential
motion changes the energy only at high order and would make the Hessian nearly singular; the mesh
upkeep (clam3d.mesh) looks after it between rounds.

KKT system for L = E - p V at fixed V = V0, in frame coordinates t:
    [H   -b] [dt]   [-g      ]
    [b^T  0] [dp] = [V0 - V  ],   g = dL/dt, b = dV/dt, H = d^2 L / dt^2,
solved by one sparse LU of H and its Schur complement. H is assembled from the complex-step
per-face Hessians (clam3d._kernels), the contact-line term, and the curvature of the contact
vertices' path on the cylinder. Near the solution (residual below REFRAME_ABOVE) the frame is
frozen, so the iteration is exact Newton and converges quadratically; farther out it is rebuilt
every step. Steps are capped (STEP_CAP) and halved until no face folds and either the residual
or the merit E + (|p| + 1)|V - V0| decreases. A stalled round gets mesh upkeep and a fresh frame.
Since a frozen frame leaves a small tangential gradient behind, convergence is confirmed in a
fresh frame (MAX_REFRAMES).

Reused factorisations. Close to the solution (residual below CHORD_BELOW) the Hessian hardly
moves from one step to the next, nor across a fresh frame, so a step is first tried with the
last LU of the same mesh (a chord step: one gradient and two solves instead of a Hessian and
its LU). It is kept only if it folds nothing and cuts the residual CHORD_GAIN-fold; otherwise
the Hessian is assembled and factorised afresh from the same state. The fixed point is the same
KKT system, so the states and their tolerance are unchanged; only the cost of reaching them is.

Closure of the volume. The flux formula V = integral over LV of x n_x dA (clam3d.energy) is
exact for a surface closed by the fiber wall, but the mesh's contact edges are chords while the
wetted patch's boundary runs along the cylinder (straight in (x, phi)): each contact edge leaves
a thin gap between chord and arc whose flux, x_mid (d - sin d) / 2 for an edge spanning
d = phi_j - phi_i (the circular segment's signed area times the mean x), is missing. Without it
the discrete volume depends on the origin of x (it changes by c times the chord polygon's
projected area under a shift by c), and that spurious term enters the gradient and, through
the curvature of the contact vertices' path on the cylinder, the Hessian of contact vertices
in proportion to their x: on an elongated clamshell it makes single contact vertices at the
drop's ends look unstable (negative diagonal) and Newton stalls there. The gap term is added
here (closure_volume, and in the gradient and Hessian), so the volume is translation invariant;
the gravity integral's flux formula has the same gap, closed likewise (gravity_closure).

Residual (the stopping test): max over vertices of |g_i| / a_i (a_i: one third of the adjacent
face area), a pressure-like quantity [gamma / r]: the pointwise mismatch of 2H - p on free vertices
and of the force balance (the discrete Young condition) on contact vertices; together with the
volume mismatch |V - V0| / A_LV.
"""

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from . import _kernels
from .mesh import Mesh, as_sizing, contact_crossings, upkeep

# Displacement cap of one step, in edge lengths: keeps triangles from folding on a far start.
STEP_CAP = 0.4
# Explicit projected-gradient step, in h^2 (the stability limit of discrete mean-curvature flow).
GRADIENT_DT = 0.1
# Newton rounds converge first to this looser residual before mesh upkeep.
ROUND_TOL = 1e-4
# Tangential-upkeep rounds before the final Newton convergence.
UPKEEP_ROUNDS = 2
# Step halvings tried when a step folds a triangle or raises both residual and merit.
MAX_HALVINGS = 8
# A Newton round has stalled when STALL_STEPS steps have not halved its residual; the mesh
# then gets upkeep and a fresh frame, at most MAX_STALLS times.
STALL_STEPS = 6
MAX_STALLS = 8
# Fresh frames tried for the final convergence (the frame moves a little with the mesh); the
# first fresh frame is taken once the residual is below REFRAME_AT, not at full convergence.
# Each fresh frame cuts the residual it shows by a factor of ~20 to 50 (measured on small
# clamshells: 1e-7, 3e-9, 1e-10 ...), one or two Newton steps apiece, so 5 could stop just
# above tol = 1e-9.
MAX_REFRAMES = 10
REFRAME_AT = 1e-6
# Above this residual the frame follows the mesh every Newton step.
REFRAME_ABOVE = 1e-3
# Below this residual a step first reuses the last factorisation of the same mesh (chord step),
# kept only if it cuts the residual at least CHORD_GAIN-fold (a fresh Newton step otherwise).
CHORD_BELOW = 1e-4
CHORD_GAIN = 0.1


@dataclass(frozen=True)
class Minimum:
    """What the minimiser reached.

    Attributes
    ----------
    mesh : Mesh
    pressure : float
        Lagrange multiplier of the volume constraint, the Laplace pressure [gamma / r].
    converged : bool
    residual : float
        Final KKT residual (see module docstring) [gamma / r].
    gradient_steps, newton_steps : int
        Projected-gradient steps; Newton steps with a freshly factorised Hessian.
    newton_residuals : tuple of float
        Residual after each Newton or chord step, in order.
    reason : str
        Why it stopped.
    wall_time : float [s]
    chord_steps : int
        Steps taken with a reused factorisation (module docstring).
    """

    mesh: Mesh
    pressure: float
    converged: bool
    residual: float
    gradient_steps: int
    newton_steps: int
    newton_residuals: tuple
    reason: str
    wall_time: float
    chord_steps: int = 0


@dataclass
class _State:
    mesh: Mesh
    pressure: float
    gradient_steps: int = 0
    newton_steps: int = 0
    chord_steps: int = 0
    residuals: list = field(default_factory=list)
    callback: object = None
    # (faces array, LU) of the last factorised Hessian: reused while the mesh's faces are the
    # same object (displace keeps them; upkeep builds new ones)
    factored: tuple = None

    def report(self, stage, residual):
        if self.callback is not None:
            self.callback(stage, self.mesh, float(residual))

    def upkeep(self, edge_length):
        self.mesh = upkeep(self.mesh, edge_length)
        self.report("upkeep", np.nan)


def _wrap(d):
    return (d + np.pi) % (2.0 * np.pi) - np.pi


def _closure_parts(mesh):
    """Per contact edge (i -> j): i, j, mean x m, and the segment function S(d) = (d - sin d)/2
    of the edge's angle d with its first two derivatives (the gap's flux is m S(d); the faces'
    orientation makes the chord polygon's projected area -sum S, so the sum cancels it)."""
    e = mesh.contact_edges
    i, j = e[:, 0], e[:, 1]
    x = mesh.vertices[:, 0]
    d = _wrap(mesh.phi[j] - mesh.phi[i])
    m = 0.5 * (x[i] + x[j])
    return i, j, m, 0.5 * (d - np.sin(d)), 0.5 * (1.0 - np.cos(d)), 0.5 * np.sin(d)


def closure_volume(mesh):
    """Volume between the contact edges' chords and the fiber wall (see module docstring) [r^3]:
    add to the flux volume of clam3d.energy for the volume enclosed with the wall."""
    _, _, m, s, _, _ = _closure_parts(mesh)
    return float(np.sum(m * s))


def _plus(a, b):
    return None if a is None else a + b


class _Dual:
    """Value, gradient (k, 4) and Hessian (k, 4, 4) of k per-edge functions of the contact
    edge's (x_i, phi_i, x_j, phi_j): second-order forward differentiation, exact to rounding.
    A gradient or Hessian of None is not carried (gravity_closure's ``order``)."""

    __slots__ = ("v", "g", "h")
    __array_ufunc__ = None     # ndarray * _Dual: numpy defers to _Dual.__rmul__

    def __init__(self, v, g, h):
        self.v, self.g, self.h = v, g, h

    def __add__(self, o):
        if isinstance(o, _Dual):
            return _Dual(self.v + o.v, _plus(self.g, o.g), _plus(self.h, o.h))
        return _Dual(self.v + o, self.g, self.h)

    __radd__ = __add__

    def __neg__(self):
        return _Dual(-self.v, None if self.g is None else -self.g,
                     None if self.h is None else -self.h)

    def __sub__(self, o):
        return self + (-o)

    def __rsub__(self, o):
        return (-self) + o

    def __mul__(self, o):
        if not isinstance(o, _Dual):
            og, oh = (o[:, None], o[:, None, None]) if np.ndim(o) else (o, o)
            return _Dual(self.v * o, None if self.g is None else self.g * og,
                         None if self.h is None else self.h * oh)
        if self.g is None:
            return _Dual(self.v * o.v, None, None)
        g = self.v[:, None] * o.g + o.v[:, None] * self.g
        if self.h is None:
            return _Dual(self.v * o.v, g, None)
        outer = self.g[:, :, None] * o.g[:, None, :]
        return _Dual(self.v * o.v, g, self.v[:, None, None] * o.h + o.v[:, None, None] * self.h
                     + outer + outer.transpose(0, 2, 1))

    __rmul__ = __mul__

    def _chain(self, f, f1, f2):
        if self.g is None:
            return _Dual(f, None, None)
        g = f1[:, None] * self.g
        if self.h is None:
            return _Dual(f, g, None)
        outer = self.g[:, :, None] * self.g[:, None, :]
        return _Dual(f, g, f1[:, None, None] * self.h + f2[:, None, None] * outer)

    def sin(self):
        s = np.sin(self.v)
        return self._chain(s, None if self.g is None else np.cos(self.v), -s)

    def cos(self):
        c = np.cos(self.v)
        return self._chain(c, None if self.g is None else -np.sin(self.v), -c)


def _cross(u, v):
    return u[0] * v[1] - u[1] * v[0]


# Gauss-Legendre nodes on [0, 1] for the gap's flux along a contact edge (the integrand is
# analytic in s; 8 nodes are exact to rounding for edges spanning up to ~1 rad).
_GAP_NODES, _GAP_WEIGHTS = np.polynomial.legendre.leggauss(8)
_GAP_NODES, _GAP_WEIGHTS = 0.5 * (_GAP_NODES + 1.0), 0.5 * _GAP_WEIGHTS


def gravity_closure(mesh, gravity, order=2):
    """The gravity integral's flux through the chord-arc gaps of the contact edges, with its
    derivatives in (x_i, phi_i, x_j, phi_j) per edge: (total, grad (k, 4), hess (k, 4, 4)).
    ``order`` 0 or 1 leaves out the derivatives not asked for (returned as None): the energy
    alone, or its gradient, costs a fraction of the Hessian.

    The gap of edge i -> j is the ruled ribbon q(s, u) = c(s) + u (h(s) - c(s)) between the
    chord c(s) and the arc h(s) = (cos, sin)(phi_i + s d) at x(s) = x_i + s (x_j - x_i); the flux
    of (H, 0, 0), H = -(gx x^2/2 + gy x y + gz x z) (clam3d.energy), integrated exactly in u and
    by Gauss-Legendre in s, with the sign that closes the flux volume (closure_volume is the
    same integral with H = x)."""
    e = mesh.contact_edges
    k = len(e)
    i, j = e[:, 0], e[:, 1]
    x = mesh.vertices[:, 0]
    phi = mesh.phi
    # One row per (edge, Gauss node): the quadrature is a sum over rows, not a Python loop.
    nodes = len(_GAP_NODES)
    rows = k * nodes
    zero_g = np.zeros((rows, 4)) if order >= 1 else None
    zero_h = np.zeros((rows, 4, 4)) if order >= 2 else None

    def var(value, slot):
        value = np.repeat(value, nodes)
        if zero_g is None:
            return _Dual(value, None, None)
        g = zero_g.copy()
        g[:, slot] = 1.0
        return _Dual(value, g, zero_h)

    xi, pi, xj = var(x[i], 0), var(phi[i], 1), var(x[j], 2)
    d = var(_wrap(phi[j] - phi[i]), 3) - _Dual(np.zeros(rows), _plus(zero_g, [0, 1, 0, 0]),
                                                zero_h)
    gx, gy, gz = (float(q) for q in gravity)
    s = np.tile(_GAP_NODES, k)
    pj = pi + d
    a = (pi.cos(), pi.sin())
    b = (pj.cos(), pj.sin())
    cp = (b[0] - a[0], b[1] - a[1])
    c = (a[0] + s * cp[0], a[1] + s * cp[1])
    theta = pi + s * d
    ct, st = theta.cos(), theta.sin()
    dd = (ct - c[0], st - c[1])
    ddp = (-(d * st) - cp[0], d * ct - cp[1])
    alpha = _cross(cp, dd)
    beta = _cross(ddp, dd)
    xs = xi + s * (xj - xi)
    gc = gy * c[0] + gz * c[1]
    gd = gy * dd[0] + gz * dd[1]
    moment = gc * alpha + 0.5 * (gc * beta + gd * alpha) + (1.0 / 3.0) * (gd * beta)
    flux = (-0.5 * gx) * (xs * xs) * (alpha + 0.5 * beta) - xs * moment
    w = -_GAP_WEIGHTS
    grad = (None if flux.g is None
            else np.einsum("kqa,q->ka", flux.g.reshape(k, nodes, 4), w))
    hess = (None if flux.h is None
            else np.einsum("kqab,q->kab", flux.h.reshape(k, nodes, 4, 4), w))
    return float(np.sum(flux.v.reshape(k, nodes) @ w)), grad, hess


def closed_terms(mesh, energy):
    """energy.terms(mesh) with the volume (closure_volume) and, when Bo > 0, the gravity
    integral (gravity_closure) closed along the fiber wall."""
    out = dict(energy.terms(mesh))
    out["volume"] = out["volume"] + closure_volume(mesh)
    if energy.bond != 0.0:
        gap = gravity_closure(mesh, energy.gravity, order=0)[0]
        out["gravity"] = out["gravity"] + gap
        out["energy"] = out["energy"] + energy.bond * gap
    return out


def _closure_gradient(mesh):
    """d(closure_volume)/dx and /dphi per vertex, (n,) each."""
    n = len(mesh.vertices)
    i, j, m, s, s1, _ = _closure_parts(mesh)
    gx = np.zeros(n)
    gphi = np.zeros(n)
    np.add.at(gx, i, 0.5 * s)
    np.add.at(gx, j, 0.5 * s)
    np.add.at(gphi, i, -m * s1)
    np.add.at(gphi, j, m * s1)
    return gx, gphi


def frame(mesh):
    """Motion directions of the vertices.

    Returns
    -------
    dirs : (n, 3) float64
        Unit displacement direction of each vertex (vertex normal; for contact vertices the
        tangent of their path on the cylinder).
    conormal : (n, 2) float64
        (nu_x, nu_phi) of contact vertices (zero elsewhere).
    areas : (n,) float64
        Vertex areas (a third of the adjacent faces).
    """
    n = len(mesh.vertices)
    normals = np.empty((n, 3))
    areas = np.empty(n)
    _kernels.vertex_normals(mesh.vertices, mesh.faces, normals, areas)
    conormal = np.zeros((n, 2))
    e = mesh.contact_edges
    x = mesh.vertices[:, 0]
    phi = mesh.phi
    nxt = np.empty(n, dtype=np.int64)
    prv = np.empty(n, dtype=np.int64)
    nxt[e[:, 0]] = e[:, 1]
    prv[e[:, 1]] = e[:, 0]
    c = np.flatnonzero(mesh.on_fiber)
    tx = x[nxt[c]] - x[prv[c]]
    tphi = _wrap(phi[nxt[c]] - phi[prv[c]])
    norm = np.hypot(tx, tphi)
    # Perpendicular to the contact line, pointing to the liquid side's outside: the faces'
    # orientation runs the boundary with the liquid on the left in the (x, phi) plane, so
    # (t_phi, -t_x) points away from the liquid.
    conormal[c, 0] = tphi / norm
    conormal[c, 1] = -tx / norm
    return _path_tangents(mesh, normals, conormal), conormal, areas


def displace(mesh, dirs, conormal, t):
    """Move every vertex by t (n,) along its frame direction; contact vertices stay on the fiber;
    free vertices are kept outside the fiber (radial projection onto r = 1)."""
    v = mesh.vertices + t[:, None] * dirs
    c = mesh.on_fiber
    phi = mesh.phi[c] + t[c] * conormal[c, 1]
    v[c, 0] = mesh.vertices[c, 0] + t[c] * conormal[c, 0]
    v[c, 1] = np.cos(phi)
    v[c, 2] = np.sin(phi)
    rho = np.hypot(v[:, 1], v[:, 2])
    inside = rho < 1.0
    if np.any(inside):
        v[inside, 1:] /= rho[inside, None]
    return mesh.with_vertices(v)


def _path_tangents(mesh, dirs, conormal):
    """dirs with the contact rows set to the path tangent at the current angle phi."""
    c = mesh.on_fiber
    phi = mesh.phi[c]
    out = dirs.copy()
    out[c, 0] = conormal[c, 0]
    out[c, 1] = -np.sin(phi) * conormal[c, 1]
    out[c, 2] = np.cos(phi) * conormal[c, 1]
    return out


def reduced_gradient(mesh, energy, pressure, dirs, conormal):
    """g = dL/dt (n,) and b = dV/dt (n,) in frame coordinates, and the 3D surface gradient."""
    dirs = _path_tangents(mesh, dirs, conormal)
    grad3, grad_v, grad_x, grad_phi = energy.gradients(mesh, pressure)
    g = np.einsum("ij,ij->i", grad3, dirs)
    g += grad_x * conormal[:, 0] + grad_phi * conormal[:, 1]
    b = np.einsum("ij,ij->i", grad_v, dirs)
    cx, cphi = _closure_gradient(mesh)
    cb = cx * conormal[:, 0] + cphi * conormal[:, 1]
    b += cb
    g -= pressure * cb
    if energy.bond != 0.0:
        _, gg, _ = gravity_closure(mesh, energy.gravity, order=1)
        e = mesh.contact_edges
        for k, col in ((0, 0), (1, 2)):
            np.add.at(g, e[:, k], energy.bond * (gg[:, col] * conormal[e[:, k], 0]
                                                 + gg[:, col + 1] * conormal[e[:, k], 1]))
    return g, b, grad3


def reduced_hessian(mesh, energy, pressure, dirs, conormal, grad3):
    """H = d^2 L / dt^2 (n, n) sparse CSC in frame coordinates."""
    n = len(mesh.vertices)
    faces = mesh.faces
    dirs = _path_tangents(mesh, dirs, conormal)
    gx, gy, gz = (float(c) for c in energy.gravity)
    blocks = np.empty((len(faces), 3, 3))
    _kernels.face_hessian_reduced(mesh.vertices, faces, dirs, 1.0, -pressure, energy.bond,
                                  gx, gy, gz, blocks)
    rows = [np.repeat(faces, 3, axis=1).ravel()]
    cols = [np.tile(faces, (1, 3)).ravel()]
    vals = [blocks.ravel()]
    # Curvature of a contact vertex's path on the cylinder: d^2X/ds^2 = -(0, cos phi, sin phi) nu_phi^2.
    c = np.flatnonzero(mesh.on_fiber)
    phi = mesh.phi[c]
    curv = -(grad3[c, 1] * np.cos(phi) + grad3[c, 2] * np.sin(phi)) * conormal[c, 1] ** 2
    rows.append(c)
    cols.append(c)
    vals.append(curv)
    # Wetting term w (x_i + x_j)(phi_j - phi_i)/2 per edge: bilinear, d2/dx_i dphi_i = -w/2,
    # d2/dx_i dphi_j = w/2, d2/dx_j dphi_i = -w/2, d2/dx_j dphi_j = w/2.
    e = mesh.contact_edges
    i, j = e[:, 0], e[:, 1]
    w = energy.edge_weights(mesh)
    nx, nphi = conormal[:, 0], conormal[:, 1]
    hij = 0.5 * w * (nx[i] * nphi[j] - nphi[i] * nx[j])
    rows += [i, j, i, j]
    cols += [i, j, j, i]
    vals += [-w * nx[i] * nphi[i], w * nx[j] * nphi[j], hij, hij]
    # Closure of the volume, -p m S(d) per contact edge (m = (x_i + x_j)/2, d = phi_j - phi_i):
    # d2/dx dphi = -+ S'/2, d2/dphi_i^2 = d2/dphi_j^2 = m S'', d2/dphi_i dphi_j = -m S''.
    ci, cj, m, _, s1, s2 = _closure_parts(mesh)
    cij = -pressure * (0.5 * s1 * (nx[ci] * nphi[cj] - nphi[ci] * nx[cj])
                       - m * s2 * nphi[ci] * nphi[cj])
    rows += [ci, cj, ci, cj]
    cols += [ci, cj, cj, ci]
    vals += [-pressure * (-s1 * nx[ci] * nphi[ci] + m * s2 * nphi[ci] ** 2),
             -pressure * (s1 * nx[cj] * nphi[cj] + m * s2 * nphi[cj] ** 2), cij, cij]
    if energy.bond != 0.0:
        # the gravity integral's gap term, bond * (x_i, phi_i, x_j, phi_j) Hessian per edge
        _, _, gh = gravity_closure(mesh, energy.gravity)
        u = np.column_stack([nx[ci], nphi[ci], nx[cj], nphi[cj]])
        ui = u.copy()
        ui[:, 2:] = 0.0
        uj = u - ui
        hii = np.einsum("ka,kab,kb->k", ui, gh, ui)
        hjj = np.einsum("ka,kab,kb->k", uj, gh, uj)
        hij = np.einsum("ka,kab,kb->k", ui, gh, uj)
        rows += [ci, cj, ci, cj]
        cols += [ci, cj, cj, ci]
        vals += [energy.bond * hii, energy.bond * hjj, energy.bond * hij, energy.bond * hij]
    h = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n, n))
    return h.tocsc()


def factor(matrix):
    """Sparse LU (SuperLU, its default COLAMD ordering) of the Hessians and pencils here.

    Not MMD on A^T + A: with SuperLU's default partial pivoting that ordering took 24 s on a
    9400-vertex barrel Hessian against COLAMD's 0.21 s (similar fill); the pencils of
    clam3d.stability have a zero diagonal (the volume row), so pivoting must stay on.
    """
    return splu(sp.csc_matrix(matrix))


def _residual(mesh, energy, volume, pressure, dirs, conormal, areas):
    """KKT residual (module docstring); volume None: pressure control, no volume term."""
    g, b, grad3 = reduced_gradient(mesh, energy, pressure, dirs, conormal)
    terms = closed_terms(mesh, energy)
    res = np.abs(g / areas).max()
    if volume is not None:
        res = max(res, abs(terms["volume"] - volume) / terms["area_lv"])
    return res, g, b, grad3, terms


def _best_pressure(mesh, energy, dirs, conormal, areas):
    """Least-squares multiplier: p minimising sum (g_E - p b)^2 / a."""
    g, b, _ = reduced_gradient(mesh, energy, 0.0, dirs, conormal)
    return float(np.sum(g * b / areas) / np.sum(b * b / areas))


def _folds(old, new, before=None):
    """True if any face turned over (its normal reversed) between two meshes, or the contact
    line crossed itself (in a clamshell, its two sides meeting round the fiber). ``before``:
    _fold_reference(old), when several trials are tested against one old mesh."""
    crossings, co = _fold_reference(old) if before is None else before
    if contact_crossings(new) > crossings:
        return True
    pn = new.vertices[new.faces]
    cn = np.cross(pn[:, 1] - pn[:, 0], pn[:, 2] - pn[:, 0])
    return bool(np.any(np.einsum("ij,ij->i", co, cn) <= 0.0))


def _fold_reference(old):
    """What _folds compares a trial with: the old mesh's contact-line crossings and its faces'
    (unnormalised) normals."""
    po = old.vertices[old.faces]
    return contact_crossings(old), np.cross(po[:, 1] - po[:, 0], po[:, 2] - po[:, 0])


def _step_scale(t, sizing, mesh):
    """Largest factor <= 1 that keeps every vertex's move within STEP_CAP local edge lengths."""
    big = np.max(np.abs(t) / sizing(mesh.vertices))
    return min(1.0, STEP_CAP / big) if big > 0 else 1.0


def _gradient_phase(state, energy, volume, edge_length, max_steps, switch_tol):
    """Projected (volume-constrained) gradient flow with a mass-lumped metric."""
    for _ in range(max_steps):
        dirs, conormal, areas = frame(state.mesh)
        p = _best_pressure(state.mesh, energy, dirs, conormal, areas)
        res, g, b, _, terms = _residual(state.mesh, energy, volume, p, dirs, conormal, areas)
        state.pressure = p
        if res <= switch_tol:
            return
        velocity = -g / areas
        sizing = as_sizing(edge_length)
        dt = GRADIENT_DT * sizing.h**2  # the finest edges set the explicit step's limit
        t = velocity * dt * _step_scale(velocity * dt, sizing, state.mesh)
        # restore the volume to first order along the a^-1-weighted volume gradient
        t += (volume - terms["volume"] - b @ t) / np.sum(b * b / areas) * b / areas
        new = displace(state.mesh, dirs, conormal, t)
        if _folds(state.mesh, new):
            return
        state.mesh = new
        state.gradient_steps += 1
        state.report("gradient", res)


def _merit(terms, volume, weight):
    """Exact-penalty merit E + weight |V - V0| (weight above the multiplier |p|)."""
    return terms["energy"] + weight * abs(terms["volume"] - volume)


def _newton_round(state, energy, volume, edge_length, tol, max_steps, deadline):
    """Newton steps until the residual is <= tol. Returns (residual, status).

    The frame is frozen (exact Newton, quadratic convergence) once the residual is below
    REFRAME_ABOVE; farther out it is refreshed every step so the steps follow the surface.
    A step is capped at STEP_CAP edge lengths and halved until it folds no face and lowers
    either the residual or the merit E + (|p| + 1)|V - V0|. Below CHORD_BELOW a step with the
    last factorisation is tried first (module docstring).
    """
    dirs, conormal, areas = frame(state.mesh)
    res, g, b, grad3, terms = _residual(state.mesh, energy, volume, state.pressure, dirs,
                                        conormal, areas)
    history = [res]
    while res > tol:
        if len(history) > STALL_STEPS and history[-1] > 0.5 * history[-1 - STALL_STEPS]:
            return res, "stalled"
        if state.newton_steps >= max_steps:
            return res, "newton step limit"
        if time.perf_counter() > deadline:
            return res, "time limit"
        if res > REFRAME_ABOVE and len(history) > 1:
            dirs, conormal, areas = frame(state.mesh)
            res, g, b, grad3, terms = _residual(state.mesh, energy, volume, state.pressure,
                                                dirs, conormal, areas)
        lu, step = _reusable(state, res), None
        if lu is not None:
            step = _try_step(state, energy, volume, lu, (dirs, conormal, areas), g, b, terms,
                             edge_length, res, chord=True)
            if step is not None:
                state.chord_steps += 1
        if step is None:
            h = reduced_hessian(state.mesh, energy, state.pressure, dirs, conormal, grad3)
            try:
                lu = factor(h)
            except RuntimeError:
                return res, "singular Hessian"
            state.factored = (state.mesh.faces, lu)
            step = _try_step(state, energy, volume, lu, (dirs, conormal, areas), g, b, terms,
                             edge_length, res, chord=False)
            if isinstance(step, str):
                return res, step
            if step is None:
                return res, "stalled"
            state.newton_steps += 1
        state.mesh, state.pressure = step[0], step[1]
        res, g, b, grad3, terms = step[2]
        state.residuals.append(float(res))
        state.report("newton", res)
        history.append(res)
    return res, "converged"


def _reusable(state, res):
    """The last LU, when the residual is below CHORD_BELOW and the mesh's faces are its own."""
    if res > CHORD_BELOW or state.factored is None:
        return None
    faces, lu = state.factored
    return lu if faces is state.mesh.faces else None


def _try_step(state, energy, volume, lu, framing, g, b, terms, edge_length, res, chord):
    """One step solved with ``lu``: (mesh, pressure, residual terms) when accepted, None when
    not (a chord step must cut the residual CHORD_GAIN-fold at full length; a Newton step is
    halved up to MAX_HALVINGS times), or a failure's status."""
    dirs, conormal, areas = framing
    z = lu.solve(-g)
    if volume is None:  # pressure control: H dt = -g
        dp, dt = 0.0, z
    else:
        y = lu.solve(b)
        dv = volume - terms["volume"]
        # H dt - b dp = -g, b.dt = dv  ->  dt = z + dp y, dp = (dv - b.z) / (b.y)
        dp = (dv - b @ z) / (b @ y)
        dt = z + dp * y
    if not np.all(np.isfinite(dt)):
        return None if chord else "non-finite Newton step"
    scale = _step_scale(dt, as_sizing(edge_length), state.mesh)
    weight = abs(state.pressure) + 1.0
    merit = None if volume is None or chord else _merit(terms, volume, weight)
    before = _fold_reference(state.mesh)
    for _ in range(1 if chord else MAX_HALVINGS):
        trial = displace(state.mesh, dirs, conormal, scale * dt)
        if not _folds(state.mesh, trial, before):
            p_new = state.pressure + scale * dp
            after = _residual(trial, energy, volume, p_new, dirs, conormal, areas)
            r_new = after[0]
            if chord:
                if np.isfinite(r_new) and r_new <= CHORD_GAIN * res:
                    return trial, p_new, after
                return None
            # under pressure control the state sought is a saddle of E - p V, which
            # no merit function descends to: the residual alone decides
            if np.isfinite(r_new) and (r_new < res or (
                    volume is not None and _merit(after[4], volume, weight) < merit)):
                return trial, p_new, after
        scale *= 0.5
    return None


def minimise(mesh, energy, volume, *, edge_length, tol=1e-9, max_gradient_steps=10,
             max_newton_steps=100, max_time=600.0, upkeep_rounds=UPKEEP_ROUNDS, callback=None,
             pressure=None, max_stalls=MAX_STALLS):
    """Minimise E at fixed volume from a starting mesh (or, with ``volume=None``, find a
    stationary point of E - p V at a fixed pressure).

    Parameters
    ----------
    mesh : Mesh
        Starting surface (need not be an equilibrium).
    energy : clam3d.energy.Energy
    volume : float or None
        Target volume V0 [r^3]; None: pressure control at ``pressure`` (the volume follows;
        used to continue a branch round a fold in the volume, clam3d.branch). Under pressure
        control there are no gradient steps and the start must be close (a warm start).
    pressure : float, optional
        The fixed Laplace pressure [gamma / r] of pressure control.
    edge_length : float or clam3d.mesh.Sizing
        Target edge length h of the mesh upkeep [r], uniform or graded.
    tol : float
        KKT residual to stop at [gamma / r].
    max_gradient_steps, max_newton_steps : int
        Iteration budgets (Newton steps counted over all rounds).
    max_time : float
        Wall-time budget [s].
    upkeep_rounds : int
        Newton rounds to ROUND_TOL each followed by mesh upkeep, before the final convergence.
    max_stalls : int
        Stalled rounds that get mesh upkeep and another round (default MAX_STALLS); 0 ends the
        minimisation at the first stall (reason "stalled").
    callback : callable, optional
        Called as callback(stage, mesh, residual) after every accepted change of the mesh;
        stage is "gradient", "newton" or "upkeep" (residual NaN: not evaluated).

    Returns
    -------
    Minimum
    """
    start = time.perf_counter()
    deadline = start + max_time
    state = _State(mesh=mesh, pressure=0.0, callback=callback)
    if volume is None:
        if pressure is None:
            raise ValueError("pressure control (volume=None) needs a pressure")
        state.pressure = float(pressure)
        max_gradient_steps = 0
    _gradient_phase(state, energy, volume, edge_length, max_gradient_steps, switch_tol=1e-2)
    if state.gradient_steps == 0 and volume is not None:
        dirs, conormal, areas = frame(state.mesh)
        state.pressure = _best_pressure(state.mesh, energy, dirs, conormal, areas)
    upkeep_left, stalls_left, reframes_left = upkeep_rounds, max_stalls, MAX_REFRAMES
    early_reframe = True
    while True:
        if upkeep_left > 0:
            round_tol = max(tol, ROUND_TOL)
        elif early_reframe:
            round_tol = max(tol, REFRAME_AT)
        else:
            round_tol = tol
        res, status = _newton_round(state, energy, volume, edge_length, round_tol,
                                    max_newton_steps, deadline)
        if status == "stalled" and stalls_left > 0:
            stalls_left -= 1
            state.upkeep(edge_length)
            continue
        if status != "converged":
            break
        if upkeep_left > 0:
            upkeep_left -= 1
            state.upkeep(edge_length)
            continue
        if early_reframe:
            early_reframe = False
            continue
        dirs, conormal, areas = frame(state.mesh)
        res = _residual(state.mesh, energy, volume, state.pressure, dirs, conormal, areas)[0]
        if res <= tol or reframes_left == 0:
            break
        reframes_left -= 1
    dirs, conormal, areas = frame(state.mesh)
    res = _residual(state.mesh, energy, volume, state.pressure, dirs, conormal, areas)[0]
    converged = bool(np.isfinite(res) and res <= tol)
    if not converged and status == "converged":
        status = "residual above tol after re-framing"
    return Minimum(mesh=state.mesh, pressure=float(state.pressure), converged=converged,
                   residual=float(res), gradient_steps=state.gradient_steps,
                   newton_steps=state.newton_steps, newton_residuals=tuple(state.residuals),
                   reason=status, wall_time=time.perf_counter() - start,
                   chord_steps=state.chord_steps)
