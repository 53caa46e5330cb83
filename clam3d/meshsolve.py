"""solve_mesh(scene) -> Equilibrium: the triangulated-surface route of clam3d.solve.

The levels of the solve (clam3d.levels) are planned from the accuracy asked for, or from a
fixed edge length; the answer's error estimates come from those levels (clam3d.accuracy);
the geometry is read off the finest mesh (clam3d.measure); the stability verdict is
clam3d.stability's.
"""

import math
import time
from dataclasses import dataclass, replace

import numpy as np

import barrel

from . import accuracy as acc
from . import levels as lv
from .energy import Energy
from .measure import centroid, ordered_loops, projected_area
from .mesh import Mesh, as_sizing, contact_crossings, contact_loops, revolve
from .newton import closed_terms
from .result import Equilibrium, Estimates, SolverRecord, StabilityRecord
from .scene import Scene
from .stability import GRID_MODE_AREA, GRID_MODE_VERTICES
from .stability import stability as _stability
from .start import clamshell_start

#: Default KKT residual to stop at [gamma / r] (max pointwise mismatch of 2H - p and of the
#: discrete Young condition).
DEFAULT_TOL = 1e-9
#: A built start whose first (and only) level fails is rebuilt one level coarser, at most
#: MAX_RESTARTS times and never coarser than RESTART_EDGE_LENGTH [r]: a small drop far from its start (a clamshell's contact line moving a long way) can
#: squash the fine first level's triangles before upkeep helps, while on a coarser level the
#: same change is a few steps.
MAX_RESTARTS = 2
RESTART_EDGE_LENGTH = 1.0
#: Samples of the starting meridian handed to the mesher.
PROFILE_SAMPLES = 2000
#: A free vertex within this distance of the fiber surface [r] is held there by the one-sided
#: constraint (the minimiser projects vertices that would enter the fiber onto it).
PINNED_WITHIN = 1e-9
#: Free vertices held on the fiber no more than CREEP_RINGS rings of triangles from the
#: contact line are the contact line creeping: at a small contact angle the liquid's wedge
#: is thinner than an edge is long, and its first ring flattens onto the fiber (measured on
#: the (100, 2 deg) barrel: one vertex, in the first ring). A roll-up is the surface reaching
#: the fiber away from the contact line.
CREEP_RINGS = 2
#: The prefixes of the events that say the shape turned into another (classify).
TOPOLOGICAL = ("rolled up", "contact line closed", "morphology changed")

#: solve_mesh calls made in this process (solve_count): what a sweep's point reports as its
#: number of solves.
_SOLVES = 0


def solve_count():
    """How many times solve_mesh has been called in this process (each call one equilibrium
    asked for, whatever its levels: a direct solve, a branch's corrector, a refinement)."""
    return _SOLVES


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


def gravity_side(scene, side=None):
    """(y, z) direction from the axis where a clamshell starts: ``side`` if given, else where
    gravity pulls it across the fiber, else below the fiber."""
    if side is not None:
        side = np.asarray(side, dtype=np.float64)
        if side.shape != (2,) or not np.all(np.isfinite(side)) or not np.hypot(*side) > 0:
            raise ValueError(f"side must be a non-zero (y, z) direction, got {side!r}")
        return side
    g = np.asarray(scene.gravity, dtype=np.float64)
    if scene.bond > 0.0 and np.hypot(g[1], g[2]) > 1e-12:
        return g[1:].copy()
    return np.array([0.0, -1.0])


def solve_mesh(scene, edge_length=None, tol=None, *, accuracy=None, grade=None, initial=None,
               refinements=None, max_gradient_steps=10, max_newton_steps=100, max_time=600.0,
               callback=None, side=None, contact_angles=None, stability=True, upkeep=None,
               stalls=None):
    """Equilibrium shape of a drop on a fiber by 3D surface-energy minimisation.

    Parameters
    ----------
    scene : Scene
    edge_length : float or clam3d.mesh.Sizing, optional
        Fixed resolution: edge length h of the last level [r] (the expert's knob; it overrides
        ``accuracy``, which then only judges the result). Uniform unless ``grade`` is given.
    tol : float, optional
        KKT residual to stop at [gamma / r]. Default DEFAULT_TOL (1e-9).
    accuracy : float, optional
        Relative energy error to reach [-], in (0, 0.1]; default
        clam3d.accuracy.DEFAULT_ACCURACY (1e-3) when no ``edge_length`` is given. Levels are
        added (each halving h) until the a-posteriori estimate from the levels meets it; the
        answer may be the Richardson extrapolation of the levels (``estimates`` and
        ``reason`` say so).
    grade : float, optional
        Grading of the edge length with the distance rho from the axis, h ~ rho^grade
        (clam3d.mesh.Sizing). Default: clam3d.levels.GRADE for large drops with an accuracy,
        uniform with an edge length.
    initial : Mesh or (x, r) tuple of arrays, optional
        Starting surface. A meridian (x, r) is revolved into a mesh on the first level; a
        Mesh is the first level as it is (at the resolution ``edge_length`` gives, else its
        median edge length). Default: the exact zero-gravity barrel of the scene's volume and
        contact angle (barrel.from_volume), or a sphere cap for a clamshell.
    refinements : int, optional
        Fixed resolution: subdivisions from the first level to the last (default: as many as
        keep the first level within clam3d.levels.COARSEST_EDGE_LENGTH and what resolves
        the drop).
    max_gradient_steps, max_newton_steps : int
        Iteration budgets of the projected-gradient and Newton phases (over all levels).
    max_time : float
        Wall-time budget [s]; a level predicted to overrun it is not started.
    callback : callable, optional
        Progress hook, called as callback(stage, mesh, residual) after every accepted change
        of the mesh (stage "gradient", "newton", "upkeep" or "refine"; residual NaN when not
        evaluated), e.g. for a progress bar.
    side : (2,) float, optional
        Clamshells: direction (y, z) from the axis where the drop starts. Default: where
        gravity pulls it across the fiber; below the fiber (0, -1) when Bo = 0.
    contact_angles : tuple of float, optional
        One contact angle per contact loop [deg], loops ordered by mean x (e.g. the bottom
        and top loops of a barrel on a vertical fiber with hysteresis). Default: the scene's
        contact angle on every contact line.
    stability : bool
        Compute the lowest eigenvalues of the volume-preserving normal-motion Hessian
        (clam3d.stability) on the finest level and fill ``eigenvalues`` and ``stable``.
    upkeep : int, optional
        Newton-then-upkeep rounds on the first level (default
        clam3d.levels.FIRST_LEVEL_UPKEEP_ROUNDS); 0 for a warm start (a branch's corrector),
        whose mesh is healthy and near its answer: upkeep would only perturb it.
    stalls : int, optional
        Stalled Newton rounds given mesh upkeep and another round (default
        clam3d.newton.MAX_STALLS); 0 for a branch's corrector (clam3d.branch.STATE_STALLS).

    Returns
    -------
    Equilibrium
        Never NaN. ``energy``, ``pressure``, ``length``, ``thickness``: the best estimates
        (the finest level's, or its Richardson extrapolation), with ``estimates`` (their
        errors, how they were made, whether the accuracy was met). ``converged`` is True
        when the finest level reached ``tol`` and the accuracy (if any) was met. A barrel
        whose surface reaches the fiber (it rolls up) or a clamshell whose contact line
        closes round the fiber is reported in ``events`` and ``reason``, with morphology
        "rolled up" / "other" and converged=False; it is never returned as a barrel. If a
        built start fails on its only level, it is rebuilt one level coarser (at most
        MAX_RESTARTS times), the best attempt is kept, and ``events`` says so.

    Notes
    -----
    Energy E = A_LV - cos(theta) A_SL + Bo * integral of height dV (the last term only when
    bond > 0), at fixed volume; see clam3d.energy and DESIGN.md section 3. Error estimates:
    clam3d.accuracy; levels: clam3d.levels.
    """
    global _SOLVES
    start = time.perf_counter()
    _SOLVES += 1
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a clam3d.Scene, got {type(scene).__name__}")
    if scene.shape not in ("barrel", "clamshell"):
        raise ValueError(f"solve_mesh meshes shape 'barrel' or 'clamshell', got {scene.shape!r} "
                         "(shape='auto' is compared by clam3d.solve)")
    if edge_length is not None:
        as_sizing(edge_length)  # ValueError naming edge_length for a bad value
    if accuracy is not None or edge_length is None:
        accuracy = acc.check_accuracy(acc.DEFAULT_ACCURACY if accuracy is None else accuracy)
    tol = DEFAULT_TOL if tol is None else float(tol)
    if not (math.isfinite(tol) and tol > 0.0):
        raise ValueError(f"tol must be a positive residual, got {tol}")
    angles, wetting = _wetting(scene, contact_angles)
    energy = Energy(wetting=wetting, bond=scene.bond, gravity=scene.gravity)
    plan = replace(lv.plan(scene, edge_length, accuracy, refinements, grade, initial),
                   upkeep_rounds=upkeep, stalls=stalls)
    deadline = start + max_time

    attempts = []
    while True:
        first = plan.first.scaled(2.0 ** len(attempts))
        mesh = _start_mesh(scene, initial, first, side)
        last = lv.run(mesh, replace(plan, first=first), scene, energy, tol,
                      max_gradient_steps=max_gradient_steps, max_newton_steps=max_newton_steps,
                      deadline=deadline, callback=callback)
        attempts.append(last)
        if (last.result.converged or isinstance(initial, Mesh) or len(last.levels) > 1
                or len(attempts) > MAX_RESTARTS
                or last.result.reason in ("time limit", "newton step limit")
                or 2.0 * first.h > RESTART_EDGE_LENGTH
                or time.perf_counter() > deadline):
            break
    return _equilibrium(scene, energy, attempts, angles, plan, tol, stability, start)


def _wetting(scene, contact_angles):
    """(contact angle per loop [deg], wetting coefficient(s) cos(theta)) of a solve."""
    loops_expected = 2 if scene.shape == "barrel" else 1
    if contact_angles is None:
        return ((scene.contact_angle,) * loops_expected,
                math.cos(math.radians(scene.contact_angle)))
    angles = tuple(float(a) for a in contact_angles)
    if len(angles) != loops_expected or not all(0.0 <= a < 180.0 for a in angles):
        raise ValueError(f"contact_angles must hold {loops_expected} angle(s) in [0, 180) "
                         f"deg for a {scene.shape}, got {contact_angles!r}")
    return angles, tuple(math.cos(math.radians(a)) for a in angles)


def _start_mesh(scene, initial, sizing, side):
    """The first level's mesh: ``initial`` as it is, or a start built at ``sizing`` (uniform
    at its coarse end when the plan adapts it to the grading later)."""
    if isinstance(initial, Mesh):
        return initial
    if initial is None and scene.shape == "clamshell":
        build = sizing if sizing.grade == 0.0 else min(sizing.largest, lv.COARSEST_EDGE_LENGTH)
        return clamshell_start(scene.volume, scene.contact_angle, build,
                               side=gravity_side(scene, side))
    if initial is None:
        x, r = barrel.from_volume(scene.volume, scene.contact_angle).profile(PROFILE_SAMPLES)
    else:
        x, r = (np.asarray(q, dtype=np.float64) for q in initial)
    return revolve(x, r, sizing)


@dataclass(frozen=True)
class _Totals:
    """Steps summed over every attempt."""

    gradient_steps: int
    newton_steps: int
    newton_residuals: tuple
    chord_steps: int

    @classmethod
    def of(cls, attempts):
        results = [r for a in attempts for r in a.results]
        return cls(sum(r.gradient_steps for r in results), sum(r.newton_steps for r in results),
                   tuple(x for r in results for x in r.newton_residuals),
                   sum(r.chord_steps for r in results))


def _equilibrium(scene, energy, attempts, angles, plan, tol, stability, start):
    """The Equilibrium of the best attempt: values and estimates, morphology, stability."""
    # converged first, then free of topological events (a coarse restart can roll a barrel
    # up that a resolved one does not), then the lowest residual
    best = min(attempts, key=lambda a: (not a.result.converged,
                                        bool(classify(a.result.mesh, scene.shape)[1]),
                                        a.result.residual))
    result, mesh, levels = best.result, best.result.mesh, best.levels
    values, estimates = acc.estimate_levels(scene, levels, plan.accuracy, plan.extrapolate)
    if len(levels) == 1:
        estimates = _model_estimates(scene, values, best.sizing, plan.accuracy)
    shape, events = classify(mesh, scene.shape)
    # a contact line that crept is a limit of the resolution, not a change of shape
    turned = any(e.startswith(TOPOLOGICAL) for e in events)
    converged = result.converged and not turned and estimates.met is not False
    events = _restart_events(attempts, best) + events
    reason = _reason(result, best, estimates, plan)
    if events:
        reason = "; ".join(events) + f" (minimiser: {reason})"
    record = StabilityRecord()
    if stability and shape in ("barrel", "clamshell"):
        record, note = _stability_record(mesh, energy, result.pressure, converged, best.sizing.h)
        events = events + note
    terms = closed_terms(mesh, energy)
    totals = _Totals.of(attempts)
    return Equilibrium(
        energy=values["energy"], pressure=values["pressure"], volume=float(terms["volume"]),
        area_lv=float(terms["area_lv"]), area_sl=float(terms["area_sl"]),
        length=values["length"], thickness=values["thickness"],
        morphology=shape, vertices=mesh.vertices, faces=mesh.faces,
        contact_loops=ordered_loops(mesh), converged=converged,
        centroid=centroid(mesh), projected_area=projected_area(mesh, scene.gravity, best.sizing.h),
        events=events, contact_angles=angles, residual=result.residual,
        iterations=totals.gradient_steps + totals.newton_steps + totals.chord_steps,
        wall_time=time.perf_counter() - start, method="mesh", reason=reason,
        estimates=estimates, stability=record, scene=scene,
        solver=SolverRecord(gradient_steps=totals.gradient_steps,
                            newton_steps=totals.newton_steps,
                            newton_residuals=totals.newton_residuals,
                            chord_steps=totals.chord_steps,
                            edge_length=best.sizing.h, grade=best.sizing.grade, tol=tol,
                            levels=levels, sizing=best.sizing))


def _model_estimates(scene, values, sizing, requested):
    """A single level has no a-posteriori estimate: the error model's, said as such."""
    error = acc.energy_model(scene, sizing.h) * abs(values["energy"])
    met = None if requested is None else bool(error <= requested * abs(values["energy"]))
    return Estimates(energy_error=error, requested=requested, met=met,
                     method=f"one level (h = {sizing.h:.4g}): a-priori error model "
                            f"C (h/s)^2 only, not checked against a second level")


def _reason(result, best, estimates, plan):
    """How the solve ended, in words."""
    h = best.sizing.h
    text = result.reason + ("" if best.final or not result.converged
                            else f" on the level with edge length {h:g}")
    if not result.converged and best.stop != "failed":
        text = best.stop
    if plan.accuracy is not None:
        target = f"accuracy {plan.accuracy:g}"
        if estimates.met:
            text += f"; {target} met: {estimates.method}"
        else:
            rel = estimates.energy_error / max(abs(best.levels[-1]["energy"]), 1e-300)
            why = best.stop if best.stop in ("time limit", "triangle limit") else "levels ended"
            text += (f"; {target} NOT met ({why}): relative energy error estimate {rel:.2g} "
                     f"({estimates.method})")
    else:
        text += f"; {estimates.method}"
    return text


def _restart_events(attempts, best):
    events = [
        f"restarted on a coarser first level (edge length {b.levels[0]['edge_length']:g}): the "
        f"one at {a.levels[0]['edge_length']:g} ended '{a.result.reason}' with residual "
        f"{a.result.residual:.3g}" for a, b in zip(attempts, attempts[1:])]
    if best is not attempts[-1]:
        events.append(f"kept the attempt from edge length {best.levels[0]['edge_length']:g}: "
                      "the restarts ended farther off")
    return tuple(events)


def _stability_record(mesh, energy, pressure, converged, edge_length):
    """(StabilityRecord, events) of the final mesh."""
    st = _stability(mesh, energy, pressure)
    stable = st.stable
    notes = []
    if not converged:
        notes.append("eigenvalues taken at an unconverged state: not a stability verdict")
        stable = None
    notes.append("symmetry modes removed: " + (", ".join(
        f"{k} (eigenvalue {v:.2g}, overlap {st.overlap[k]:.3f})"
        for k, v in st.symmetry.items()) or "none"))
    if st.grid_modes:
        notes.append(f"grid modes left out (a mode on fewer than {GRID_MODE_VERTICES:g} "
                     f"vertices and {GRID_MODE_AREA:.0%} of the area is the mesh's): " +
                     ", ".join(f"eigenvalue {v:.3g} on {pr:.1f} vertices, {a:.1%} of the area"
                               for v, pr, a in st.grid_modes))
    return (StabilityRecord(eigenvalues=st.eigenvalues, stable=stable,
                            symmetry_modes=st.symmetry, edge_length=edge_length,
                            grid_modes=st.grid_modes), tuple(notes))


def classify(mesh, asked):
    """(morphology, events) of a final mesh; events name what went wrong, empty when fine.

    A barrel asked for rolls up when free vertices away from the contact line are held on
    the fiber by the one-sided constraint (its surface reached the fiber on one side); held
    vertices only within CREEP_RINGS of the contact line are the contact line creeping (a
    limit of the discretisation at small angles, not a change of shape). A clamshell's
    contact line closes round the fiber when it crosses itself in the unrolled plane or
    stops being one loop that does not encircle the fiber. Events that say the shape turned
    start with one of TOPOLOGICAL."""
    shape = morphology(mesh)
    events = []
    rho = np.hypot(mesh.vertices[:, 1], mesh.vertices[:, 2])
    pinned = ~mesh.on_fiber & (rho <= 1.0 + PINNED_WITHIN)
    if pinned.any():
        near = _near_contact_line(mesh, CREEP_RINGS)
        far = int(np.count_nonzero(pinned & ~near))
        if far:
            events.append(f"rolled up: {far} free vertices of the liquid surface away from the "
                          "contact line lie on the fiber (the one-sided constraint holds "
                          f"them); the {asked} does not exist as such at this volume and angle")
            if asked == "barrel":
                shape = "rolled up"
        else:
            events.append(f"contact line crept: {int(np.count_nonzero(pinned))} free vertices "
                          f"within {CREEP_RINGS} rings of the contact line lie on the fiber (the "
                          "liquid's wedge there is thinner than the mesh resolves and flattened "
                          "onto the fiber): a limit of the discretisation, not a change of shape")
    crossings = contact_crossings(mesh)
    if crossings:
        events.append(f"contact line closed round the fiber: {crossings} crossings of the "
                      "contact line in the unrolled (x, phi) plane")
        shape = "other"
    if shape != asked and not events:
        events.append(f"morphology changed: asked for a {asked}, the contact line now reads "
                      f"as {shape!r}")
    return shape, tuple(events)


def _near_contact_line(mesh, rings):
    """(n,) bool: vertices within ``rings`` rings of triangles of a contact-line vertex."""
    near = mesh.on_fiber.copy()
    for _ in range(rings):
        near[mesh.faces[near[mesh.faces].any(axis=1)].ravel()] = True
    return near
