"""Nested iteration: the levels of a mesh solve, planned from an accuracy or an edge length.

A solve converges a coarse mesh, subdivides it (every edge halves), converges again, and so
on: the levels are one family of meshes, and their energies give the error estimate
(clam3d.accuracy). With an ``accuracy`` the levels continue until the estimate meets it, or
the time budget, the triangle budget or a failure stops them; with an ``edge_length`` they
end at that resolution. Large drops are meshed graded (clam3d.mesh.Sizing): fine near the
fiber and the contact line, coarser on the far free surface.
"""

import math
import time
from dataclasses import dataclass, replace

import barrel

from . import accuracy as acc
from .measure import thickness, wetted_length
from .mesh import Mesh, Sizing, as_sizing, subdivide, upkeep
from .newton import MAX_STALLS, closed_terms, minimise

#: No level starts coarser than this at the fiber [r] (8 edges round the fiber) ...
COARSEST_EDGE_LENGTH = 0.8
#: ... nor coarser than resolves the drop: this many edges across its thickness and along
#: its wetted length (for a clamshell, across and along the sphere of its volume).
EDGES_PER_THICKNESS = 4
EDGES_PER_LENGTH = 10
#: KKT residual the levels are converged to before the last one is polished to ``tol``
#: [gamma / r]; the energy moves by O(residual^2) with it, far below any level difference.
COARSE_TOL = 1e-7
#: Below THIN_FILM_ANGLE [deg] the first level is no coarser than THIN_FILM_EDGE_LENGTH [r]: the
#: liquid's wedge is thinner than coarser faces resolve. Measured on the (100, 0..2 deg) barrels
#: before mesh upkeep's sliver rule looked at the wedge's slope (clam3d.mesh.SLIVER_SLOPE):
#: there the first ring of triangles was absorbed into the wetted patch at every upkeep and
#: Newton stalled at any resolution, this cap keeping the stalled answer within ~1.3e-3 of the
#: exact energy (at 0.4: 1.1e-2). With it they converge: (100, 0.5 deg) and (100, 2 deg) at
#: accuracy 1e-3 from levels 0.25 and 0.125, energy errors 3.1e-4 against the exact barrel's,
#: estimated 3.1e-4 (tests/test_clam3d_barrel.py).
THIN_FILM_ANGLE = 4.0
THIN_FILM_EDGE_LENGTH = 0.25
#: Newton-then-upkeep rounds on the first level.
FIRST_LEVEL_UPKEEP_ROUNDS = 2
#: Drops whose size (clam3d.accuracy.model_size) is at least GRADE_FROM fiber radii are
#: meshed graded, h ~ rho^GRADE: on (3000, 20) and (500, 20) barrels this reached the same
#: energy error with 1.5 to 1.65 times fewer triangles than a uniform mesh (grade 1: 1.2x).
GRADE = 0.5
GRADE_FROM = 4.0
#: Upkeep passes that carry a uniformly converged first level over to the graded sizing.
ADAPT_ROUNDS = 4
#: A level costs about this many times the one before (four times the triangles, sparse LU
#: a little worse than linear); a level predicted to overrun the time budget is not started.
NEXT_LEVEL_COST = 5.0
#: No level is built with more triangles than this (memory: ~1 kB per triangle in the solve).
MAX_TRIANGLES = 2_000_000


@dataclass(frozen=True)
class Plan:
    """How the levels of one solve are laid out.

    Attributes
    ----------
    first : clam3d.mesh.Sizing
        Sizing of the first level.
    final : float or None
        Edge length at the fiber of the last level [r] (a fixed resolution), or None: the
        accuracy decides when to stop.
    accuracy : float or None
        Relative energy accuracy requested [-].
    adapt : bool
        Converge the first level on a uniform mesh, then carry it over to the graded sizing
        (a clamshell's start is a sphere cap far from its answer; graded, the fine rows near
        the fiber would have to travel as far as the coarse ones).
    upkeep_rounds : int or None
        Newton-then-upkeep rounds on the first level (None: FIRST_LEVEL_UPKEEP_ROUNDS; 0 for
        a warm start that is already a healthy mesh near its answer).
    stalls : int or None
        Stalled Newton rounds that get upkeep and another round (None: clam3d.newton.MAX_STALLS;
        0 for a branch's corrector, clam3d.branch.STATE_STALLS).
    """

    first: Sizing
    final: float = None
    accuracy: float = None
    adapt: bool = False
    upkeep_rounds: int = None
    stalls: int = None

    @property
    def grade(self):
        return self.first.grade

    @property
    def extrapolate(self):
        """Richardson values may be the answer only when the accuracy decides the levels; a
        fixed edge length reports that resolution's own values."""
        return self.final is None


def resolving_edge_length(scene):
    """Largest edge length [r] that resolves the drop (EDGES_PER_THICKNESS, EDGES_PER_LENGTH)."""
    if scene.shape == "clamshell":
        # a clamshell is about as thick as the sphere of its volume and 3.7 times as long
        # (the validation clamshell: 1.90 and 7.68 against radius 2.08)
        radius = (3.0 * scene.volume / (4.0 * math.pi)) ** (1.0 / 3.0)
        return min(radius / EDGES_PER_THICKNESS, 3.7 * radius / EDGES_PER_LENGTH)
    exact = barrel.from_volume(scene.volume, scene.contact_angle)
    return min(float(exact.thickness) / EDGES_PER_THICKNESS, float(exact.length) / EDGES_PER_LENGTH)


def plan(scene, edge_length=None, accuracy=None, refinements=None, grade=None, initial=None):
    """The levels of a solve.

    Parameters
    ----------
    scene : clam3d.Scene
    edge_length : float or clam3d.mesh.Sizing, optional
        Fixed resolution of the last level [r] (the expert's knob; overrides ``accuracy``).
    accuracy : float, optional
        Relative energy accuracy; used when ``edge_length`` is None.
    refinements : int, optional
        Fixed resolution: subdivisions between the first and the last level (default: as many
        as keep the first level within COARSEST_EDGE_LENGTH and resolving_edge_length).
    grade : float, optional
        Grading exponent (default GRADE for drops of size >= GRADE_FROM in accuracy mode,
        uniform with a fixed edge length).
    initial : clam3d.mesh.Mesh, optional
        A start used as it is: the first level, at the resolution ``edge_length`` says (or
        its median edge length).

    Returns
    -------
    Plan
    """
    cap = min(COARSEST_EDGE_LENGTH, resolving_edge_length(scene))
    if scene.contact_angle < THIN_FILM_ANGLE:
        cap = min(cap, THIN_FILM_EDGE_LENGTH)
    if edge_length is not None:
        final = as_sizing(edge_length)
        if grade is not None:
            final = replace(final, grade=float(grade))
        if isinstance(initial, Mesh):
            return Plan(first=final, final=final.h, accuracy=accuracy)
        if refinements is not None:
            k = int(refinements)
        else:
            k = max(0, int(math.floor(math.log2(cap / final.h)))) if cap > final.h else 0
        return Plan(first=final.scaled(2.0**k), final=final.h, accuracy=accuracy)
    size = acc.model_size(scene)
    if grade is None:
        grade = GRADE if size >= GRADE_FROM else 0.0
    if isinstance(initial, Mesh):
        h = float(_median_edge(initial))
        return Plan(first=Sizing(h, grade, _grade_cap(h, grade, scene)), accuracy=accuracy)
    # the first level as coarse as allowed: coarse levels are cheap, and every level adds to
    # the estimates; the levels then halve until the estimate meets the accuracy
    first = Sizing(cap, grade, _grade_cap(cap, grade, scene))
    return Plan(first=first, accuracy=accuracy,
                adapt=grade > 0.0 and scene.shape == "clamshell")


def _grade_cap(h, grade, scene):
    """rho beyond which a graded edge stops growing: where it would exceed what resolves the
    drop, at least 1."""
    if grade == 0.0:
        return math.inf
    largest = max(h, resolving_edge_length(scene))
    return max(1.0, (largest / h) ** (1.0 / grade))


def _median_edge(mesh):
    import numpy as np

    return float(np.median(mesh.edge_lengths()))


@dataclass(frozen=True)
class Attempt:
    """One run of nested iteration.

    Attributes
    ----------
    results : tuple of clam3d.newton.Minimum
        Every level's minimiser result, coarsest first.
    levels : tuple of dict
        Every level's record (level_record).
    sizing : clam3d.mesh.Sizing
        The last level's sizing.
    stop : str
        Why the levels stopped: "final level", "accuracy met", "failed", "time limit",
        "triangle limit".
    """

    results: tuple
    levels: tuple
    sizing: Sizing
    stop: str

    @property
    def result(self):
        return self.results[-1]

    @property
    def final(self):
        return self.stop in ("final level", "accuracy met")


def run(mesh, plan_, scene, energy, tol, *, max_gradient_steps, max_newton_steps, deadline,
        callback=None):
    """Nested iteration from ``mesh`` (the first level) as ``plan_`` lays it out.

    Returns
    -------
    Attempt
    """
    results, levels = [], []
    sizing = plan_.first
    if plan_.adapt:
        mesh = _adapt(mesh, sizing, scene, energy, max_gradient_steps, deadline, callback)
    while True:
        first = not levels
        fixed_final = plan_.final is not None and sizing.h <= plan_.final * (1.0 + 1e-9)
        t0 = time.perf_counter()
        result = minimise(mesh, energy, scene.volume, edge_length=sizing,
                          tol=tol if fixed_final else max(tol, COARSE_TOL),
                          max_gradient_steps=max_gradient_steps if first and not plan_.adapt
                          else 0,
                          max_newton_steps=max(0, max_newton_steps
                                               - sum(r.newton_steps for r in results)),
                          max_time=max(0.0, deadline - time.perf_counter()),
                          upkeep_rounds=(FIRST_LEVEL_UPKEEP_ROUNDS if plan_.upkeep_rounds is None
                                         else plan_.upkeep_rounds) if first else 0,
                          callback=callback,
                          max_stalls=MAX_STALLS if plan_.stalls is None else plan_.stalls)
        results.append(result)
        mesh = result.mesh
        levels.append(level_record(mesh, energy, result, sizing, time.perf_counter() - t0))
        stop = _stop(plan_, scene, levels, result, fixed_final, deadline)
        if stop is not None:
            if stop == "accuracy met" and result.residual > tol:
                result = _polish(mesh, energy, scene, sizing, tol, deadline, callback,
                                 max_newton_steps - sum(r.newton_steps for r in results))
                results[-1] = _merge(results[-1], result)
                levels[-1] = level_record(result.mesh, energy, result, sizing,
                                          levels[-1]["wall_time"] + result.wall_time)
                if not result.converged:
                    stop = "failed"
            return Attempt(tuple(results), tuple(levels), sizing, stop)
        mesh = subdivide(mesh)
        sizing = sizing.scaled(0.5)
        if callback is not None:
            callback("refine", mesh, float("nan"))


def _stop(plan_, scene, levels, result, fixed_final, deadline):
    """Why the levels stop after this one, or None to go on."""
    if not result.converged:
        return "failed"
    if plan_.final is not None:
        return "final level" if fixed_final else None
    if len(levels) >= 2:
        _, est = acc.estimate_levels(scene, levels, plan_.accuracy, plan_.extrapolate)
        if est.met:
            return "accuracy met"
    last = levels[-1]
    if time.perf_counter() + NEXT_LEVEL_COST * last["wall_time"] > deadline:
        return "time limit"
    if 4 * last["triangles"] > MAX_TRIANGLES:
        return "triangle limit"
    return None


def _adapt(mesh, sizing, scene, energy, max_gradient_steps, deadline, callback):
    """Converge a start on a uniform mesh at the graded sizing's coarse end, then carry it
    over to the grading (ADAPT_ROUNDS upkeep passes); the first level continues from there."""
    uniform = min(sizing.largest, COARSEST_EDGE_LENGTH)
    result = minimise(mesh, energy, scene.volume, edge_length=uniform, tol=COARSE_TOL,
                      max_gradient_steps=max_gradient_steps,
                      max_time=max(0.0, deadline - time.perf_counter()), callback=callback)
    mesh = result.mesh
    for _ in range(ADAPT_ROUNDS):
        mesh = upkeep(mesh, sizing)
    return mesh


def _polish(mesh, energy, scene, sizing, tol, deadline, callback, max_newton_steps):
    """Newton steps that carry a level converged to COARSE_TOL on to ``tol``."""
    return minimise(mesh, energy, scene.volume, edge_length=sizing, tol=tol,
                    max_gradient_steps=0, max_newton_steps=max(0, max_newton_steps),
                    max_time=max(0.0, deadline - time.perf_counter()), upkeep_rounds=0,
                    callback=callback)


def _merge(first, second):
    """One Minimum for a level converged in two calls."""
    return replace(second, gradient_steps=first.gradient_steps + second.gradient_steps,
                   newton_steps=first.newton_steps + second.newton_steps,
                   chord_steps=first.chord_steps + second.chord_steps,
                   newton_residuals=first.newton_residuals + second.newton_residuals,
                   wall_time=first.wall_time + second.wall_time)


def level_record(mesh, energy, result, sizing, wall_time):
    """What one level reached: edge length [r], grade, triangles, energy, pressure, wetted
    length, thickness, residual, Newton steps and wall time [s]."""
    terms = closed_terms(mesh, energy)
    return {"edge_length": sizing.h, "grade": sizing.grade, "triangles": len(mesh.faces),
            "energy": float(terms["energy"]), "pressure": result.pressure,
            "length": wetted_length(mesh), "thickness": thickness(mesh),
            "residual": result.residual, "newton_steps": result.newton_steps,
            "wall_time": wall_time}
