"""Stability of a meshed equilibrium: the lowest eigenvalues of the constrained Hessian.

At an equilibrium (mesh, pressure p) the second variation of L = E - p V over normal motions t
(one per vertex, the minimiser's frame: vertex normals, contact vertices along the contact
line's conormal on the fiber) is the sparse matrix H = d^2 L / dt^2 (clam3d.newton). The state
is stable when

    H v = lambda M v,   b . v = 0   (b = dV/dt: volume-preserving motions)

has no negative eigenvalue. M = diag(vertex areas) is the lumped mass matrix, so lambda
approximates the continuous operator's eigenvalues and converges with the edge length
[gamma / r^4 per unit area, i.e. 1 / r^2 in reduced units].

Exact symmetries give zero modes that are not instabilities: translation along the fiber
(exact whenever gravity has no axial component) and rotation about it (exact only when the
gravity term is off). Their normal-motion images (n_x; on contact vertices nu_x, and
n . (e_x x X); nu_phi) are projected out in the M inner product, together with the volume
constraint, and their Rayleigh quotients are reported so one can see they are near zero.

Solver: shift-invert Lanczos (scipy eigsh) on the bordered system
[[H - sigma M, C], [C^T, 0]] (C = [b, M s_k]) factorised once by sparse LU; eigenvalues
nearest sigma = SIGMA below the spectrum's bottom come first.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, eigsh, splu

from .newton import frame, reduced_gradient, reduced_hessian

#: Eigenvalues computed by default.
DEFAULT_COUNT = 6
#: An eigenvalue below -STABLE_TOL [1 / r^2] counts as an instability. Discretisation error
#: and the residual of an unconverged equilibrium perturb eigenvalues by far less than this
#: on meshes the solver accepts (the symmetry modes' Rayleigh quotients are ~1e-4 and below).
STABLE_TOL = 1e-3
#: Shift of the shift-invert iteration [1 / r^2]: below the eigenvalues of interest.
SIGMA = -1.0
#: An axial component of gravity below this breaks the translation symmetry too little to count.
AXIAL_TOL = 1e-12
#: A symmetry whose normal-motion image has an M-norm below this fraction of sqrt(area) is
#: tangential on this surface (rotation of an axisymmetric barrel): nothing to remove.
NEGLIGIBLE_MODE = 0.02
#: Constrained problems smaller than this are solved densely.
DENSE_BELOW = 400


@dataclass(frozen=True)
class Stability:
    """Lowest eigenvalues of the volume-preserving normal-motion Hessian.

    Attributes
    ----------
    eigenvalues : tuple of float
        Ascending, symmetry modes removed [1 / r^2].
    stable : bool
        No eigenvalue below -tol.
    tol : float
        The threshold used [1 / r^2].
    symmetry : dict
        Rayleigh quotient of each removed symmetry mode ("translation x", "rotation x")
        [1 / r^2]: near zero when the mesh resolves the state. A symmetry that moves the
        surface only tangentially (rotation of a barrel) has no normal image and is absent.
    """

    eigenvalues: tuple
    stable: bool
    tol: float
    symmetry: dict


def symmetry_modes(mesh, conormal, dirs, bond, gravity):
    """Normal-motion images of the exact symmetries, {name: (n,) float64}."""
    v = mesh.vertices
    c = mesh.on_fiber
    modes = {}
    if bond == 0.0 or abs(gravity[0]) <= AXIAL_TOL:
        t = dirs[:, 0].copy()
        t[c] = conormal[c, 0]
        modes["translation x"] = t
    if bond == 0.0:
        rot = np.column_stack([np.zeros(len(v)), -v[:, 2], v[:, 1]])
        t = np.einsum("ij,ij->i", dirs, rot)
        t[c] = conormal[c, 1]
        modes["rotation x"] = t
    return modes


def stability(mesh, energy, pressure, count=DEFAULT_COUNT, tol=STABLE_TOL):
    """Lowest eigenvalues of the constrained, normal-motion Hessian at an equilibrium.

    Parameters
    ----------
    mesh : clam3d.mesh.Mesh
        The equilibrium surface.
    energy : clam3d.energy.Energy
    pressure : float
        Its Laplace pressure [gamma / r].
    count : int
        Eigenvalues wanted.
    tol : float
        Instability threshold [1 / r^2] (STABLE_TOL).

    Returns
    -------
    Stability
    """
    dirs, conormal, areas = frame(mesh)
    g, b, grad3 = reduced_gradient(mesh, energy, pressure, dirs, conormal)
    h = reduced_hessian(mesh, energy, pressure, dirs, conormal, grad3)
    h = 0.5 * (h + h.T)
    n = len(areas)
    mass = sp.diags(areas, format="csc")
    modes = symmetry_modes(mesh, conormal, dirs, energy.bond, energy.gravity)
    modes = {name: s for name, s in modes.items()
             if np.sqrt(s @ (areas * s) / areas.sum()) > NEGLIGIBLE_MODE}
    symmetry = {name: float(s @ (h @ s) / (s @ (areas * s))) for name, s in modes.items()}
    cons = np.column_stack([b] + [areas * s for s in modes.values()])
    cons, _ = np.linalg.qr(cons)
    k = cons.shape[1]
    bordered = sp.bmat([[h - SIGMA * mass, sp.csc_matrix(cons)],
                        [sp.csc_matrix(cons.T), None]], format="csc")
    lu = splu(bordered)

    def apply(y):
        rhs = np.concatenate([np.ravel(y), np.zeros(k)])  # eigsh applies M itself
        return lu.solve(rhs)[:n]

    count = int(min(count, n - k - 2))
    op = LinearOperator((n, n), matvec=apply, dtype=np.float64)
    if n - k <= DENSE_BELOW:
        values = _dense(h.toarray(), areas, cons)
    else:
        values = eigsh(h, k=count, M=mass, sigma=SIGMA, which="LM", OPinv=op,
                       return_eigenvectors=False, tol=1e-10)
    values = np.sort(np.asarray(values, dtype=np.float64))[:count]
    return Stability(eigenvalues=tuple(float(x) for x in values),
                     stable=bool(values[0] >= -tol), tol=tol, symmetry=symmetry)


def _dense(h, areas, cons):
    """All eigenvalues on the constrained space by dense algebra (small meshes)."""
    from scipy.linalg import eigh, null_space

    z = null_space(cons.T)
    return eigh(z.T @ h @ z, (z * areas[:, None]).T @ z, eigvals_only=True)
