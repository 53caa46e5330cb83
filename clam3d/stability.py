"""Stability of a meshed equilibrium: the lowest eigenvalues of the constrained Hessian.

At an equilibrium (mesh, pressure p) the second variation of L = E - p V over normal motions t
(t_i the normal displacement of vertex i) is the sparse matrix H = d^2 L / dt^2 (assembled by
clam3d.newton in the frame of stability_frame). The state is stable when

    H v = lambda M v,   b . v = 0   (b = dV/dt: volume-preserving motions)

has no negative eigenvalue. M = diag(vertex areas) is the lumped mass matrix, so lambda
approximates the continuous operator's eigenvalues [gamma / r^2] and converges like h^2.

The frame. Contact vertices must stay on the fiber, so they move along the wall, which carries
them tangentially to the liquid surface by cot(theta) per unit normal displacement. The
minimiser's frame moves every other vertex along its normal only; its Hessian is right for
Newton steps but, as a second variation, charges the O(1 / h) tangential strain this leaves
across the first row of triangles, and its eigenvalues converge only like h (the translation
mode of the (100, 20) barrel: 0.0070 / 0.0055 / 0.0034 at h = 0.5 / 0.25 / 0.125, against
5.1e-4 / 1.5e-4 / 4.5e-5 here). stability_frame carries the free vertices tangentially too,
by a harmonic extension of the contact line's tangential motion: a smooth reparametrisation,
which costs nothing in the continuum.

Exact symmetries give zero modes that are not instabilities: translation along the fiber
(exact whenever gravity has no axial component) and rotation about it (exact when gravity is
off or along the fiber). Their images s (the normal component of the rigid motion) are exact
eigenvectors only in the limit h -> 0, so they are handled in two ways:

- identified: the lowest eigenpairs of the volume-constrained pencil are computed with the
  symmetries left in; each symmetry is matched to the eigenvector with the largest M-overlap
  |v^T M s| / (|v|_M |s|_M) (above 0.9999 on resolved meshes) and its eigenvalue is reported
  (``symmetry``): the discrete image of the exact zero, falling like h^2;
- removed: the verdict and ``eigenvalues`` come from the pencil with the images projected out
  (M-orthogonal to every s), so a symmetry can never be counted, even where it mixes with a
  physical mode of nearly the same eigenvalue.

Grid modes. A mode confined to a vertex or two is the mesh's, not the liquid's: a continuum
mode spreads over the surface. Two measures of its eigenvector v say how far: the
participation ratio 1 / sum w_i^2 (w_i = a_i v_i^2 / sum a v^2), the number of vertices that
carry it, and the area it covers, (sum a v^2)^2 / sum a v^4, as a fraction of the surface's.
On a graded mesh a smooth mode can sit on a few large triangles (participation 3.8, yet 15 %
of the area, at theta 5 deg, Bo 0.01, V_R 1687, h = 0.8, where vertex areas span 0.004 to
31), so a grid mode must be small by both. Measured at theta 5 deg, Bo 0.1 on the pendant
clamshell's branch (h = 0.52, 860 vertices): an eigenvalue -2.89 whose mode sits on one
contact vertex (participation 1.1, 0.2 % of the area) appeared between V_R 109.10 and 109.37
with the rest of the spectrum unchanged (0.264, 0.435, 0.654 -> 0.270, 0.442, 0.662) and was
read as the branch losing stability; on the same branch at uniform h = 0.52 the lowest
eigenvalue, 0.19 to 0.23, is such a mode (participation 1.5), the smooth modes starting at
1.15. The low modes of well-resolved states are carried by 32 to 65 % of their vertices
(unstable barrels (10, 60) and (3, 20), the (100, 20) barrel, the validation clamshell, a
sagged barrel and a pendant clamshell under gravity). Modes carried by fewer than
GRID_MODE_VERTICES vertices over less than GRID_MODE_AREA of the surface are reported in
``grid_modes`` and left out of ``eigenvalues`` and of the verdict.

Solver: shift-invert Lanczos (scipy eigsh) on the bordered system
[[H - sigma M, b], [b^T, 0]] factorised once by sparse LU (eigenvalues nearest sigma, below
the spectrum's bottom, come first); the extra constraints M s are added by a Schur
complement on the same factorisation. The shift follows the surface's size (shift_for): a
large drop's soft modes lie at ~1/R^2, and a fixed shift far below them would leave them
bunched in the inverted spectrum, for Lanczos to separate slowly.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigsh

from . import _kernels
from .newton import factor, frame, reduced_gradient, reduced_hessian

#: Eigenvalues computed by default.
DEFAULT_COUNT = 6
#: An eigenvalue below -STABLE_TOL [gamma / r^2] counts as an instability. It absorbs rounding
#: and the equilibrium's residual (a KKT residual of 1e-9 moves eigenvalues by far less), not
#: the discretisation error: eigenvalues converge like h^2 (about 4e-4 off at h = 0.125 for the
#: (100, 20) barrel's lowest, 0.0399), so a lowest eigenvalue within a few times that of zero
#: is marginal and needs a finer mesh to decide.
STABLE_TOL = 1e-3
#: Shift of the shift-invert iteration [gamma / r^2]: below the eigenvalues of interest; the
#: most negative one used (shift_for).
SIGMA = -1.0
#: ... and nearer zero on a large surface: -SHIFT_MODE / R^2, R = sqrt(area / 4 pi), the
#: lowest shape mode (l = 2) of a free sphere of the same area lying as far above zero
#: (shift_for). A large drop's low eigenvalues are ~1/R^2: on the pendant clamshell at
#: theta 30 deg, Bo 0.0002 (h = 0.4, 9000 to 12000 vertices, R ~ 20) they were 0.0002 to
#: 0.007, which a shift of -1 inverts to 0.993 to 0.9998; there shift-invert Lanczos took
#: ~880 iterations a call and 79 % of a detachment point's time (cProfile, 422 s). With a
#: shift of -0.01 the same eigenvalues (to 5e-15) came 3 to 5 times faster; with the check
#: below, a call at 9594 vertices took 0.56 s against 1.52 s. A mode far below the
#: shift's nearest eigenvalues is looked for at SIGMA (_deeper): what is found is what a
#: shift of SIGMA finds down to about -2 (a mode below that may be left out, as before).
SHIFT_MODE = 4.0
#: Relative tolerance of the check for modes below those nearest the surface's own shift
#: (_deeper): Lanczos at SIGMA to this tolerance, loose enough for modes bunched within 1 %
#: of the inverted spectrum to pass in a few iterations; its values (to about DEEP_TOL x
#: their distance from SIGMA) are only compared, with a margin of DEEP_MARGIN of them.
DEEP_TOL = 1e-2
DEEP_MARGIN = 3.0
#: A component of gravity (a unit vector) below this, along the fiber or across it, breaks the
#: translation or the rotation symmetry too little to count.
AXIAL_TOL = 1e-12
#: A symmetry whose normal-motion image has an M-norm below this fraction of sqrt(area) is
#: tangential on this surface (rotation of an axisymmetric barrel): nothing to remove.
NEGLIGIBLE_MODE = 0.02
#: Smallest w . n (sine of the discrete contact angle) a contact vertex's motion is scaled by
#: (stability_frame): below it (theta < ~3 deg) the tangential carry would exceed 20 x the
#: normal motion.
MIN_LIFT = 0.05
#: Constrained problems smaller than this are solved densely.
DENSE_BELOW = 400
#: A mode carried by fewer vertices than GRID_MODE_VERTICES (participation ratio) over less
#: than GRID_MODE_AREA of the surface is a grid mode (see "Grid modes"). Measured: the grid
#: modes 1.1 and 1.5 vertices (0.2 % of the area); smooth modes down to 3.8 vertices on a
#: graded mesh, but then over 15 % of the area.
GRID_MODE_VERTICES = 3.0
GRID_MODE_AREA = 0.02
#: Eigenpairs computed beyond ``count`` so that grid modes leave ``count`` smooth ones.
GRID_EXTRA = 4


@dataclass(frozen=True)
class Stability:
    """Lowest eigenvalues of the volume-preserving normal-motion Hessian.

    Attributes
    ----------
    eigenvalues : tuple of float
        Ascending, symmetry modes removed [gamma / r^2].
    stable : bool
        No eigenvalue below -tol.
    tol : float
        The threshold used [gamma / r^2].
    grid_modes : tuple of (float, float, float)
        (eigenvalue, participation, area fraction) of each grid mode among those computed
        (carried by fewer than GRID_MODE_VERTICES vertices over less than GRID_MODE_AREA
        of the surface): the mesh's, left out of ``eigenvalues`` and of ``stable`` ("Grid
        modes" above) [gamma / r^2, vertices, -].
    symmetry : dict
        Eigenvalue of each exact symmetry mode ("translation x", "rotation x") as the
        discrete pencil has it, symmetries left in [gamma / r^2]: the image of an exact zero,
        near zero when the mesh resolves the state (it falls like h). NaN when no computed
        eigenvector matches the mode. A symmetry that moves the surface only tangentially
        (rotation of a barrel) has no normal image and is absent.
    overlap : dict
        M-overlap in [0, 1] of each symmetry's normal image with its matched eigenvector
        (1: the eigenvector is the symmetry).
    """

    eigenvalues: tuple
    stable: bool
    tol: float
    symmetry: dict
    overlap: dict
    grid_modes: tuple = ()


def stability_frame(mesh, carry=True):
    """Motion directions for the stability pencil: normal motion, carried tangentially so that
    the contact line slides without straining the triangles next to it.

    A contact vertex moves along its path tangent w on the fiber; per unit of *normal*
    displacement that is w / (w . n) = n + tau, with tau = w / (w . n) - n tangent to the liquid
    surface (|tau| = |cot theta|). A free vertex moving along its normal alone would leave an
    O(1) jump of tangential motion across the first row of triangles, i.e. an O(1 / h) strain,
    which the discrete energy charges (eigenvalues then converge like h). Here tau is extended
    from the contact line over the surface as a harmonic field (graph Laplacian, Dirichlet
    values on the contact vertices), projected onto each vertex's tangent plane, and a free
    vertex moves along n + tau: a smooth reparametrisation, free in the continuum, so the
    pencil converges like h^2. Every coordinate t_i is then the normal displacement of vertex
    i, and the lumped mass diag(vertex areas) is the continuum's integral of t^2 dA.

    Parameters
    ----------
    mesh : clam3d.mesh.Mesh
    carry : bool
        Carry free vertices tangentially (default). False: the minimiser's frame (vertex
        normals), with contact motion still scaled to normal displacement: first-order
        eigenvalues, kept for comparison (benchmarks/bench_stability.py).

    Returns
    -------
    dirs : (n, 3) float64
        Direction per unit normal displacement (contact rows: the scaled path tangent).
    conormal : (n, 2) float64
        The contact vertices' (nu_x, nu_phi) per unit normal displacement.
    normals : (n, 3) float64
        Unit vertex normals.
    lift : (n,) float64
        w . n on contact vertices (~ -sin theta, at least MIN_LIFT in size), 1 elsewhere.
    areas : (n,) float64
    """
    dirs, conormal, areas = frame(mesh)
    n = len(areas)
    normals = np.empty((n, 3))
    _kernels.vertex_normals(mesh.vertices, mesh.faces, normals, np.empty(n))
    c = np.flatnonzero(mesh.on_fiber)
    free = np.flatnonzero(~mesh.on_fiber)
    lift = np.ones(n)
    dot = np.einsum("ij,ij->i", dirs[c], normals[c])  # -sin(theta): w points out of the drop
    lift[c] = np.copysign(np.maximum(np.abs(dot), MIN_LIFT), dot)
    tau = np.zeros((n, 3))
    tau[c] = dirs[c] / lift[c, None] - normals[c]
    if carry and len(c) and len(free):
        e = mesh.edges()
        adj = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
        adj = (adj + adj.T).tocsr()
        lap = (sp.diags(np.asarray(adj.sum(axis=1)).ravel()) - adj).tocsr()
        lu = factor(lap[free][:, free])
        tau[free] = lu.solve(-(lap[free][:, c] @ tau[c]))
    tau -= np.einsum("ij,ij->i", tau, normals)[:, None] * normals
    out = normals + tau
    out[c] = dirs[c] / lift[c, None]
    conormal = conormal / lift[:, None]
    return out, conormal, normals, lift, areas


def symmetry_modes(mesh, normals, path, lift, bond, gravity):
    """Images of the exact symmetries in normal-displacement coordinates, {name: (n,)}.

    A rigid motion with velocity u(X) has normal displacement n . u at a free vertex; a contact
    vertex follows it along its unit path tangent ``path`` by path . u, which is
    (path . u) lift of normal displacement (see stability_frame)."""
    v = mesh.vertices
    c = mesh.on_fiber
    velocities = {}
    if bond == 0.0 or abs(gravity[0]) <= AXIAL_TOL:
        velocities["translation x"] = np.tile([1.0, 0.0, 0.0], (len(v), 1))
    if bond == 0.0 or np.hypot(gravity[1], gravity[2]) <= AXIAL_TOL:
        velocities["rotation x"] = np.column_stack([np.zeros(len(v)), -v[:, 2], v[:, 1]])
    modes = {}
    for name, u in velocities.items():
        t = np.einsum("ij,ij->i", normals, u)
        t[c] = np.einsum("ij,ij->i", path[c], u[c]) * lift[c]
        modes[name] = t
    return modes


def stability(mesh, energy, pressure, count=DEFAULT_COUNT, tol=STABLE_TOL, carry=True):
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
        Instability threshold [gamma / r^2] (STABLE_TOL).
    carry : bool
        The frame (see stability_frame): True for the second-order one.

    Returns
    -------
    Stability
    """
    dirs, conormal, normals, lift, areas = stability_frame(mesh, carry)
    g, b, grad3 = reduced_gradient(mesh, energy, pressure, dirs, conormal)
    h = reduced_hessian(mesh, energy, pressure, dirs, conormal, grad3)
    h = 0.5 * (h + h.T)
    n = len(areas)
    modes = symmetry_modes(mesh, normals, dirs * lift[:, None], lift, energy.bond,
                           energy.gravity)
    modes = {name: s / np.sqrt(s @ (areas * s)) for name, s in modes.items()
             if np.sqrt(s @ (areas * s) / areas.sum()) > NEGLIGIBLE_MODE}
    volume = (b / np.linalg.norm(b))[:, None]
    images = np.column_stack([areas * s for s in modes.values()]) if modes else np.zeros((n, 0))
    count = int(min(count, n - 1 - len(modes) - 2))
    wanted = count + len(modes)
    computed = int(min(count + GRID_EXTRA, n - 1 - len(modes) - 2))
    if n - 1 - len(modes) <= DENSE_BELOW:
        dense = h.toarray()
        with_modes, vectors = _dense(dense, areas, volume, wanted)
        kept, kept_vectors = _dense(dense, areas, np.column_stack([volume, images]), computed)
    else:
        mass = sp.diags(areas, format="csc")
        sigma = shift_for(areas.sum())
        spectra = _sparse(h, mass, _shifted_inverse(h, mass, volume, sigma), images, wanted,
                          computed, sigma)
        if sigma > SIGMA:
            at_sigma = _shifted_inverse(h, mass, volume, SIGMA)    # the check's, reused
            if _deeper(h, mass, at_sigma, spectra[0][0]):
                spectra = _sparse(h, mass, at_sigma, images, wanted, computed, SIGMA)
        with_modes, vectors, kept, kept_vectors = spectra
    symmetry, overlap = _match(modes, with_modes, vectors, areas)
    smooth, grid = split_grid_modes(kept, kept_vectors, areas)
    if not len(smooth):   # no smooth mode among those computed: no filter to apply
        smooth, grid = np.asarray(kept, dtype=float), []
    smooth = smooth[:count]
    top = smooth[-1]
    return Stability(eigenvalues=tuple(float(x) for x in smooth),
                     stable=bool(smooth[0] >= -tol), tol=tol, symmetry=symmetry,
                     overlap=overlap, grid_modes=tuple(g for g in grid if g[0] <= top))


def participation(vector, areas):
    """(how many vertices carry a mode, the fraction of the surface's area it covers):
    1 / sum w_i^2 with w_i = a_i v_i^2 / sum a v^2, and (sum a v^2)^2 / sum a v^4 / sum a."""
    av2 = areas * vector * vector
    total = av2.sum()
    w = av2 / total
    return float(1.0 / np.sum(w * w)), float(total**2 / np.sum(av2 * vector * vector)
                                             / areas.sum())


def split_grid_modes(values, vectors, areas):
    """(the smooth eigenvalues, ascending; [(eigenvalue, participation, area fraction)] of
    the grid modes): see "Grid modes"."""
    smooth, grid = [], []
    for k, value in enumerate(values):
        carried, covered = participation(vectors[:, k], areas)
        if carried < GRID_MODE_VERTICES and covered < GRID_MODE_AREA:
            grid.append((float(value), carried, covered))
        else:
            smooth.append(float(value))
    return np.array(smooth), grid


def _shifted_inverse(h, mass, volume, sigma):
    """rhs -> (H - sigma M)^-1 rhs on the volume-preserving space (the bordered system's LU)."""
    n = h.shape[0]
    lu = factor(sp.bmat([[h - sigma * mass, sp.csc_matrix(volume)],
                         [sp.csc_matrix(volume.T), None]], format="csc"))
    return lambda rhs: lu.solve(np.concatenate([rhs, np.zeros(1)]))[:n]


def _sparse(h, mass, solve, images, wanted, computed, sigma):
    """(values, vectors) with the symmetry modes left in (``wanted``) and without them
    (``computed``), by shift-invert Lanczos at ``sigma`` on the volume-preserving space
    (``solve``: _shifted_inverse at ``sigma``)."""
    with_modes, vectors = _lanczos(h, mass, solve, wanted if images.shape[1] else computed,
                                   sigma, vectors=True)
    if not images.shape[1]:
        return with_modes, vectors, with_modes, vectors
    z = np.column_stack([solve(c) for c in images.T])
    schur = images.T @ z

    def solve_kept(rhs):  # ... and M-orthogonal to the symmetry images
        x = solve(rhs)
        return x - z @ np.linalg.solve(schur, images.T @ x)

    return (with_modes, vectors) + _lanczos(h, mass, solve_kept, computed, sigma, vectors=True)


def _deeper(h, mass, solve, lowest):
    """Whether the eigenvalue nearest SIGMA lies below ``lowest``, the lowest found at the
    surface's own shift: a mode far below zero (down to 2 SIGMA - lowest, where a shift of
    SIGMA would find it first), which shift_for's shift may have left out. Found to
    DEEP_TOL, which modes bunched near zero meet in one Lanczos build (``solve``:
    _shifted_inverse at SIGMA); then the spectrum is taken again at SIGMA (stability)."""
    try:
        deep = _lanczos(h, mass, solve, 1, SIGMA, tol=DEEP_TOL)[0]
    except ArpackNoConvergence:
        return True    # undecided: the spectrum at SIGMA, as without the surface's shift
    margin = DEEP_MARGIN * DEEP_TOL * abs(lowest - SIGMA)
    return bool(deep[0] < lowest - margin - STABLE_TOL)


def shift_for(area):
    """The shift of the shift-invert iteration for a liquid surface of this area [r^2]:
    -SHIFT_MODE / R^2 with R = sqrt(area / 4 pi), never below SIGMA [gamma / r^2]."""
    return max(SIGMA, -SHIFT_MODE * 4.0 * np.pi / float(area))


def _lanczos(h, mass, solve, count, sigma, vectors=False, tol=1e-10):
    """The count eigenvalues of (h, mass) nearest sigma, ascending, by shift-invert with the
    given inverse of (h - sigma mass); with their M-normalised eigenvectors when asked."""
    n = h.shape[0]
    op = LinearOperator((n, n), matvec=lambda y: solve(np.ravel(y)), dtype=np.float64)
    out = eigsh(h, k=count, M=mass, sigma=sigma, which="LM", OPinv=op,
                return_eigenvectors=vectors, tol=tol)
    if not vectors:
        return np.sort(out), None
    values, vecs = out
    order = np.argsort(values)
    return values[order], vecs[:, order]


def _dense(h, areas, cons, count):
    """The count lowest eigenpairs on the space orthogonal to cons by dense algebra (small
    meshes); eigenvectors M-normalised, in vertex coordinates."""
    from scipy.linalg import eigh, null_space

    z = null_space(cons.T)
    values, y = eigh(z.T @ h @ z, (z * areas[:, None]).T @ z)
    return values[:count], (z @ y)[:, :count]


def _match(modes, values, vectors, areas):
    """Assign each symmetry image (M-normalised) the eigenvector of largest M-overlap, each
    eigenvector at most once: ({name: eigenvalue}, {name: overlap})."""
    symmetry, overlap = {}, {}
    if not modes:
        return symmetry, overlap
    o = np.abs(np.column_stack([vectors.T @ (areas * s) for s in modes.values()]))
    taken = set()
    for col in np.argsort(-o.max(axis=0)):
        name = list(modes)[col]
        for row in np.argsort(-o[:, col]):
            if row not in taken:
                taken.add(row)
                symmetry[name] = float(values[row])
                overlap[name] = float(o[row, col])
                break
        else:
            symmetry[name], overlap[name] = float("nan"), 0.0
    return {k: symmetry[k] for k in modes}, {k: overlap[k] for k in modes}
