"""solve_mesh(scene) -> Equilibrium: the triangulated-surface route of clam3d.solve."""

import math
import time

import numpy as np

import barrel

from .energy import Energy
from .mesh import Mesh, contact_loops, revolve, subdivide
from .newton import minimise
from .result import Equilibrium
from .scene import Scene

#: Default target edge length [fiber radii]: DEFAULT_PER_THICKNESS times the drop's thickness,
#: at least DEFAULT_EDGE_LENGTH, at most COARSEST_EDGE_LENGTH, and resolving the drop
#: (EDGES_PER_THICKNESS, EDGES_PER_LENGTH). The relative energy error is about C (h / thickness)^2
#: with C ~ 0.05 (benchmarks/bench_clam3d.py), so the default aims near 1e-3.
DEFAULT_EDGE_LENGTH = 0.25
DEFAULT_PER_THICKNESS = 0.13
#: Default KKT residual to stop at [gamma / r] (max pointwise mismatch of 2H - p and of the
#: discrete Young condition).
DEFAULT_TOL = 1e-9
#: Nested iteration starts on a mesh no coarser than this [fiber radii] ...
COARSEST_EDGE_LENGTH = 0.8
#: Every level resolves the drop: at least this many edges across its thickness and along its
#: wetted length (this also caps the default edge length of small drops).
EDGES_PER_THICKNESS = 4
EDGES_PER_LENGTH = 10
#: KKT residual the coarse levels of nested iteration are converged to [gamma / r].
COARSE_TOL = 1e-7
#: Newton-then-upkeep rounds on the first level of nested iteration.
FIRST_LEVEL_UPKEEP_ROUNDS = 2
#: Samples of the starting meridian handed to the mesher.
PROFILE_SAMPLES = 2000


def morphology(mesh):
    """'barrel', 'clamshell' or 'other' from the winding of the contact loops around the fiber."""
    phi = mesh.phi
    windings = []
    for loop in contact_loops(mesh.contact_edges):
        d = np.diff(phi[np.append(loop, loop[0])])
        windings.append(int(round(np.sum((d + np.pi) % (2 * np.pi) - np.pi) / (2 * np.pi))))
    if len(windings) == 2 and all(abs(w) == 1 for w in windings) and sum(windings) == 0:
        return "barrel"
    if len(windings) == 1 and windings[0] == 0:
        return "clamshell"
    return "other"


def coarse_edge_length(scene, edge_length, refinements=None):
    """Edge length of the first level of nested iteration, edge_length * 2^k [r].

    k = refinements if given, else the largest k >= 0 whose level is not coarser than
    COARSEST_EDGE_LENGTH nor than the drop's own size allows."""
    if refinements is not None:
        return edge_length * 2.0 ** int(refinements)
    exact = barrel.from_volume(scene.volume, scene.contact_angle)
    cap = min(COARSEST_EDGE_LENGTH, _resolving_edge_length(exact))
    levels = max(0, int(math.floor(math.log2(cap / edge_length)))) if cap > edge_length else 0
    return edge_length * 2.0**levels


def _resolving_edge_length(exact):
    return min(float(exact.thickness) / EDGES_PER_THICKNESS,
               float(exact.length) / EDGES_PER_LENGTH)


def default_edge_length(scene):
    """The edge length solve() uses when none is given [r] (see DEFAULT_PER_THICKNESS)."""
    exact = barrel.from_volume(scene.volume, scene.contact_angle)
    h = max(DEFAULT_EDGE_LENGTH, DEFAULT_PER_THICKNESS * float(exact.thickness))
    return min(h, COARSEST_EDGE_LENGTH, _resolving_edge_length(exact))


def solve_mesh(scene, edge_length=None, tol=None, *, initial=None, refinements=None,
               max_gradient_steps=10, max_newton_steps=100, max_time=600.0, callback=None):
    """Equilibrium shape of a drop on a fiber by 3D surface-energy minimisation.

    Parameters
    ----------
    scene : Scene
    edge_length : float, optional
        Target edge length h [r]; the energy error falls like h^2. Default
        (default_edge_length): 0.13 times the exact barrel's thickness, clipped to [0.25, 0.8],
        and no more than a quarter of the thickness nor a tenth of the wetted length; it aims
        at a relative energy error near 1e-3.
    tol : float, optional
        KKT residual to stop at [gamma / r]. Default DEFAULT_TOL (1e-9).
    initial : Mesh or (x, r) tuple of arrays, optional
        Starting surface. A meridian (x, r) is revolved into a mesh on the coarsest level and
        refined by nested iteration (converge, subdivide, converge); a Mesh is used as it is, at
        its own resolution. Default: the exact zero-gravity barrel of the scene's volume and
        contact angle (barrel.from_volume).
    refinements : int, optional
        Number of nested-iteration subdivisions: the first level has edge length
        edge_length * 2^refinements. Default: as many as keep the first level no coarser than
        COARSEST_EDGE_LENGTH (0.8), a quarter of the drop's thickness and a tenth of its
        wetted length.
    max_gradient_steps, max_newton_steps : int
        Iteration budgets of the projected-gradient and Newton phases (over all levels).
    max_time : float
        Wall-time budget [s].
    callback : callable, optional
        Progress hook, called as callback(stage, mesh, residual) after every accepted change
        of the mesh (stage "gradient", "newton", "upkeep" or "refine"; residual NaN when not
        evaluated), e.g. for a progress bar.

    Returns
    -------
    Equilibrium
        Never NaN: a run that stops early is returned with converged=False, its residual, and the
        reason.

    Notes
    -----
    Energy E = A_LV - cos(theta) A_SL + Bo * integral of height dV (the last term only when
    bond > 0), at fixed volume; see clam3d.energy and DESIGN.md section 3.
    """
    start = time.perf_counter()
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a clam3d.Scene, got {type(scene).__name__}")
    if scene.shape != "barrel":
        raise NotImplementedError(f"shape={scene.shape!r}: only barrels are meshed so far")
    h = default_edge_length(scene) if edge_length is None else float(edge_length)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"edge_length must be a positive number of fiber radii, got {edge_length}")
    tol = DEFAULT_TOL if tol is None else float(tol)
    if not (math.isfinite(tol) and tol > 0.0):
        raise ValueError(f"tol must be a positive residual, got {tol}")
    cos_theta = math.cos(math.radians(scene.contact_angle))

    if isinstance(initial, Mesh):
        mesh, level_h = initial, h
    else:
        if initial is None:
            x, r = barrel.from_volume(scene.volume, scene.contact_angle).profile(PROFILE_SAMPLES)
        else:
            x, r = (np.asarray(q, dtype=np.float64) for q in initial)
        h0 = coarse_edge_length(scene, h, refinements)
        mesh, level_h = revolve(x, r, h0), h0
    levels = []
    gradient_steps = newton_steps = 0
    residuals = []
    deadline = start + max_time
    energy = Energy(wetting=cos_theta, bond=scene.bond, gravity=scene.gravity)
    while True:
        final = level_h <= h * (1.0 + 1e-9)
        first = not levels
        # Projected-gradient steps and upkeep on the first level only: a subdivided level
        # starts close to its answer on a mesh as healthy as its parent's.
        result = minimise(mesh, energy, scene.volume, edge_length=level_h,
                          tol=tol if final else max(tol, COARSE_TOL),
                          max_gradient_steps=max_gradient_steps if first else 0,
                          max_newton_steps=max(0, max_newton_steps - newton_steps),
                          max_time=max(0.0, deadline - time.perf_counter()),
                          upkeep_rounds=FIRST_LEVEL_UPKEEP_ROUNDS if first else 0,
                          callback=callback)
        gradient_steps += result.gradient_steps
        newton_steps += result.newton_steps
        residuals += result.newton_residuals
        mesh = result.mesh
        levels.append(_level_record(mesh, energy, result, level_h))
        if final or not result.converged:
            break
        mesh = subdivide(mesh)
        level_h *= 0.5
        if callback is not None:
            callback("refine", mesh, float("nan"))
    terms = energy.terms(mesh)
    reason = (result.reason
              + ("" if final else f" on the level with edge length {level_h:g}"))
    return Equilibrium(
        energy=float(terms["energy"]), pressure=result.pressure, volume=float(terms["volume"]),
        area_lv=float(terms["area_lv"]), area_sl=float(terms["area_sl"]),
        length=_length(mesh), thickness=_thickness(mesh),
        morphology=morphology(mesh), vertices=mesh.vertices, faces=mesh.faces,
        contact_loops=tuple(contact_loops(mesh.contact_edges)), converged=result.converged,
        residual=result.residual, iterations=gradient_steps + newton_steps,
        gradient_steps=gradient_steps, newton_steps=newton_steps,
        newton_residuals=tuple(residuals), wall_time=time.perf_counter() - start,
        method="mesh", reason=reason, edge_length=h, tol=tol, levels=tuple(levels))


def _length(mesh):
    """Extent of the contact line along the fiber axis [r]."""
    return float(np.ptp(mesh.vertices[mesh.on_fiber, 0]))


def _thickness(mesh):
    """Largest distance of a vertex from the fiber surface [r]."""
    return float(np.hypot(mesh.vertices[:, 1], mesh.vertices[:, 2]).max() - 1.0)


def _level_record(mesh, energy, result, edge_length):
    terms = energy.terms(mesh)
    return {"edge_length": edge_length, "triangles": len(mesh.faces),
            "energy": float(terms["energy"]), "pressure": result.pressure,
            "length": _length(mesh), "thickness": _thickness(mesh),
            "residual": result.residual, "newton_steps": result.newton_steps}
