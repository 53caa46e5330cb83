"""Where a branch ends, to a tolerance: stability limits, folds, topological changes.

``limit(scene, parameter, direction)`` follows the branch of ``scene`` (clam3d.branch) to its
end and locates the end (DESIGN.md section 4):

- a transversal eigenvalue crossing ("lost stability") by the secant method on the lowest
  eigenvalue, each iterate a state solved from its nearest neighbour on the branch;
- a fold by bisection between the last state and the first parameter with no equilibrium,
  refined by the square-root law (the lowest eigenvalue squared is linear in the distance to
  the fold, fitted on the last states) and confirmed by continuing round the fold under
  pressure control, where the states carry one more negative eigenvalue
  (clam3d.branch.pressure_states; on the coarsest located level that shows it);
- a topological change by bisection between the last state before and the first after.

The end is then located again on the branch's meshes subdivided once (h / 2): the two
resolutions give a Richardson value (the end moves like h^2) and the discretisation part of
the uncertainty, |end_h - end_h/2| / 3; the bracket of the finer location is the other part.
A third resolution (h / 4) is added when two leave the uncertainty above the tolerance, or
when asked (min_resolutions=3); with three the observed order is checked (_estimate).
At Bo = 0 a barrel's stability limit is exact (barrel.rollup_volume), no mesh. The locators
themselves (refine_end, the square-root fit) are clam3d.locate; the detachment volume, the
fold of the pendant branch, is clam3d.detachment.
"""

import math
import statistics
import time
from dataclasses import dataclass, field, replace

from scipy.optimize import brentq

import barrel

from . import branch as br
from . import levels as lv
from .accuracy import ASYMPTOTIC_ORDER
from .locate import DEFAULT_TOLERANCE, MAX_LOCATE, fold_from_eigenvalues, refine_end
from .mesh import Mesh, subdivide
from .meshsolve import solve_mesh

#: Coarsest working edge length of a barrel's branch [r]: 12.6 edges round the fiber, enough
#: for the sideways (m = 1) mode whose eigenvalue ends the branch at roll-up (see _mesh_limit).
BARREL_EDGE_LENGTH = 0.5

KINDS = ("lost stability", "fold", "topological change", "none", "failed")
#: Bounds of the parameters a branch is followed to when no end comes first.
BOUNDS = {"volume": (1.0, 1e6), "contact_angle": (0.5, 179.5), "bond": (1e-6, 10.0)}
#: Pressure-controlled states computed past a fold as its evidence.
FOLD_EVIDENCE_STATES = 3


@dataclass(frozen=True)
class Limit:
    """Where a branch ends.

    Attributes
    ----------
    value : float
        The parameter at the end [its unit] (NaN when the branch did not end: kind "none").
    uncertainty : float
        Combined uncertainty of ``value``: the bracket of the finest location plus the
        discretisation estimate |end_h - end_h/2| / 3 (0 for an exact limit).
    kind : str
        One of KINDS: "lost stability", "fold", "topological change", "none" (no end
        before the bound), "failed" (numerics; ``reason`` says what).
    parameter : str
    direction : int
        +1 (the parameter grew) or -1.
    method : str
        "exact" (barrel.rollup_volume) or "mesh".
    converged : bool
        Whether the end was located to the tolerance at both resolutions.
    reason : str
    branch : clam3d.branch.Branch or None
        The branch at the working resolution.
    last : clam3d.Equilibrium or None
        The last equilibrium before the end (the drop on the verge), at the finer resolution.
    resolutions : tuple of dict
        Per resolution: edge_length [r], value, bracket, solves.
    evidence : dict
        What shows the kind: the eigenvalues across a crossing, the square-root fit and the
        pressure-controlled states past a fold ("pressure_states", "fold_confirmed", and
        "fold_confirmed_at": the edge length of the level they came from), the events of a
        topological change.
    solves : int
        Solves in all (branch and locators).
    wall_time : float [s]
    """

    value: float
    uncertainty: float
    kind: str
    parameter: str
    direction: int
    method: str
    converged: bool
    reason: str
    branch: object = field(default=None, repr=False)
    last: object = field(default=None, repr=False)
    resolutions: tuple = ()
    evidence: dict = field(default_factory=dict, repr=False)
    solves: int = 0
    wall_time: float = 0.0

    def to_dict(self):
        """JSON-ready summary (no meshes)."""
        from .result import _plain

        return _plain({"value": self.value, "uncertainty": self.uncertainty,
                       "kind": self.kind, "parameter": self.parameter,
                       "direction": self.direction, "method": self.method,
                       "converged": self.converged, "reason": self.reason,
                       "resolutions": list(self.resolutions), "solves": self.solves,
                       "wall_time": self.wall_time,
                       "evidence": {k: v for k, v in self.evidence.items()
                                    if isinstance(v, (int, float, str, list, tuple, dict))}})


def limit(scene, parameter, direction, *, tolerance=DEFAULT_TOLERANCE, edge_length=None,
          method="auto", to=None, step=None, max_solves=120, max_time=1800.0,
          min_resolutions=2, start=None):
    """Where the branch of ``scene``'s shape ends as ``parameter`` moves in ``direction``.

    Parameters
    ----------
    scene : clam3d.Scene
        The start: a converged, stable state of its shape ("barrel" or "clamshell").
    parameter : str
        "volume", "contact_angle" or "bond".
    direction : int
        +1 or -1: the way the parameter moves.
    tolerance : float
        Relative tolerance of the located end (default 0.5 %), in (0, 0.2].
    edge_length : float or clam3d.mesh.Sizing, optional
        The working resolution [r]; default the first level a solve of the start would use
        (clam3d.levels.plan: the coarsest level that resolves the drop, graded for large
        drops). The end is located there and again at half that edge length.
    method : str
        "auto": exact where it exists (a barrel at Bo = 0, in volume or contact angle), else
        the mesh; "mesh": always the mesh (to check the exact limit).
    to : float, optional
        How far to follow at most (default BOUNDS).
    step : float, optional
        The branch's first step (clam3d.branch.follow).
    max_solves, max_time : int, float
        Budgets over everything: the branch, and the levels past the second (whose cost is
        predicted before one is started, and whose branch stops at the deadline). The
        second level, without which the end has no uncertainty, may run past the deadline
        by SECOND_LEVEL_GRACE x ``max_time`` and stops there, so a limit takes at most about
        1.5 x ``max_time`` (and a finer level that did not end in time leaves the end at one
        resolution, not converged).
    min_resolutions : int
        2 or 3: with 3 the end is always located at h / 4 too, so that the observed order
        is checked (clam3d.detachment does this: graded pendant meshes at h = 0.8 and 0.4
        are not yet in the h^2 regime). A third is added anyway when two leave the
        uncertainty above the tolerance.
    start : clam3d.Equilibrium, optional
        A converged state of the scene with its mesh (a clam3d.meshsolve.solve_mesh result,
        or the last state of a Branch.tail), the branch's first state instead of a solve of
        the scene: a state reached along another parameter (clam3d.detachment's route from
        a comfortable contact angle). It needs ``edge_length``, the resolution it was
        solved at.

    Returns
    -------
    Limit

    Raises
    ------
    ValueError
        A parameter the scene cannot vary, a direction other than +1 / -1, ``to`` on the
        wrong side of the start, a tolerance outside (0, 0.2], an unknown method.
    """
    t0 = time.perf_counter()
    br.check_parameter(scene, parameter)
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    if not (isinstance(tolerance, (int, float)) and 0.0 < tolerance <= 0.2):
        raise ValueError(f"tolerance must be in (0, 0.2] (relative), got {tolerance!r}")
    if method not in ("auto", "mesh"):
        raise ValueError(f"method must be 'auto' or 'mesh', got {method!r}")
    if min_resolutions not in (2, 3):
        raise ValueError(f"min_resolutions must be 2 or 3, got {min_resolutions!r}")
    if start is not None and (edge_length is None or not getattr(start, "converged", False)
                              or getattr(start, "vertices", None) is None):
        raise ValueError("start must be a converged state with its mesh (vertices), given "
                         "with the edge_length it was solved at")
    origin = br.value_of(scene, parameter)
    bound = BOUNDS[parameter][0 if direction < 0 else 1] if to is None else float(to)
    if (bound - origin) * direction <= 0.0:
        raise ValueError(f"to = {bound:g} is not on the {'+' if direction > 0 else '-'} side "
                         f"of the start's {parameter} = {origin:g}")
    if method == "auto" and _exact_applies(scene, parameter):
        return _exact_limit(scene, parameter, direction, bound, t0)
    return _mesh_limit(scene, parameter, direction, bound, tolerance, edge_length, step,
                       max_solves, max_time, t0, min_resolutions, start)


def _exact_applies(scene, parameter):
    return scene.shape == "barrel" and scene.bond == 0.0 and parameter in ("volume",
                                                                         "contact_angle")


def _exact_limit(scene, parameter, direction, bound, t0):
    """The barrel's roll-up at Bo = 0 (barrel.rollup_volume), where the m = 1 eigenvalue
    crosses zero: barrels are stable above the roll-up volume and below the roll-up angle."""
    theta, volume = scene.contact_angle, scene.volume
    note = "exact: barrel.rollup_volume (the m = 1 eigenvalue of the axisymmetric problem)"
    if parameter == "volume":
        try:
            value = barrel.rollup_volume(theta)
        except ValueError as exc:
            return Limit(math.nan, math.nan, "none", parameter, direction, "exact", True,
                         f"no stable barrel at theta = {theta:g} deg: {exc}",
                         wall_time=time.perf_counter() - t0)
        ends = direction < 0 and value < volume and value > bound
    else:
        value = _rollup_angle(volume)
        ends = direction > 0 and value > theta and value < bound
    if not ends:
        return Limit(math.nan, 0.0, "none", parameter, direction, "exact", True,
                     f"the barrel stays stable up to {parameter} = {bound:g} ({note}: the "
                     f"roll-up is at {value:.6g}, not on this side)",
                     wall_time=time.perf_counter() - t0)
    return Limit(value, value * 1e-10, "lost stability", parameter, direction, "exact", True,
                 f"the barrel loses stability (rolls up) at {parameter} = {value:.8g}; {note}",
                 evidence={"rollup_volume": value if parameter == "volume" else volume},
                 wall_time=time.perf_counter() - t0)


def _rollup_angle(volume):
    """The contact angle [deg] at which a barrel of this volume rolls up (rollup_volume is
    increasing in the angle)."""
    return brentq(lambda t: math.log(barrel.rollup_volume(t) / volume), 0.01, 89.0,
                  xtol=1e-10)


def _mesh_limit(scene, parameter, direction, bound, tolerance, edge_length, step, max_solves,
                max_time, t0, min_resolutions=2, start=None):
    # the branch runs on the coarsest level a solve of the scene would start from; the end
    # is located there and on that mesh subdivided once. Barrels are meshed uniformly and no
    # coarser than BARREL_EDGE_LENGTH: their sideways (m = 1) mode moves the whole drop round
    # the fiber. The theta = 60 deg roll-up (214.7) came out 153 and 166 graded at h = 0.79
    # and 0.39, 153 and 196 uniform at those h, 214.2 +- 7.1 uniform at h = 0.5 and 0.25.
    working = working_resolution(scene, edge_length)
    branch, solves = _follow_to_end(scene, parameter, direction, bound, working, step,
                                    max_solves, max_time, start)
    if branch.end in ("reached",):
        return Limit(math.nan, 0.0, "none", parameter, direction, "mesh", True,
                     f"no end before {parameter} = {bound:g}: {branch.reason}", branch=branch,
                     solves=solves, wall_time=time.perf_counter() - t0)
    if branch.end == "failed" or len(branch.states) < 2:
        return Limit(math.nan, math.nan, "failed", parameter, direction, "mesh", False,
                     branch.reason, branch=branch, solves=solves,
                     wall_time=time.perf_counter() - t0)
    kind = branch.end
    deadline = t0 + max_time
    located, solves, short = _locate_levels(scene, parameter, kind, branch, tolerance,
                                            deadline, max_solves, solves, min_resolutions,
                                            late=deadline + SECOND_LEVEL_GRACE * max_time)
    fine = located[-1]
    evidence = dict(fine["evidence"])
    if kind == "fold":
        (evidence["pressure_states"], evidence["fold_confirmed"],
         evidence["fold_confirmed_at"]) = _fold_evidence(located, branch)
    value, uncertainty, how = _estimate(located)
    converged = math.isfinite(uncertainty) and all(loc["converged"] for loc in located)
    resolutions = tuple({"edge_length": loc["edge_length"], "value": loc["value"],
                         "bracket": loc["bracket"], "solves": loc["solves"],
                         "converged": loc["converged"]} for loc in located)
    at = ", ".join(f"{loc['value']:.6g} at h = {loc['edge_length']:.3g}" for loc in located)
    reason = (f"{kind} at {parameter} = {value:.6g} +- {uncertainty:.2g} ({how}; {at})"
              f"{short}; {branch.reason}")
    if kind == "fold":
        reason += (f"; round the fold under pressure control (h = "
                   f"{evidence['fold_confirmed_at']:.3g}) the volume falls again and the "
                   "states carry one more negative eigenvalue" if evidence["fold_confirmed"] else
                   "; NOT confirmed under pressure control")
    return Limit(value, uncertainty, kind, parameter, direction, "mesh", converged, reason,
                 branch=branch, last=fine["last"], resolutions=resolutions, evidence=evidence,
                 solves=solves, wall_time=time.perf_counter() - t0)


#: Resolutions at most (each halving the edge length) at which an end is located: a third
#: when the first two leave an uncertainty above the tolerance.
MAX_LIMIT_LEVELS = 3
#: Least cost of a level against the one before it, to decide whether a finer level fits
#: the time budget: 4 x the triangles, a little more per Newton step (theta 30, Bo 0.0044:
#: the third level took 150 s after 79 s for the first two). Where a solve at the finer
#: level took longer against one at the level before than that (_level_cost), the measured
#: ratio is used instead.
LEVEL_COST = 5.0
#: How far past the deadline the second level may run, as a fraction of the budget: without
#: it an end has no uncertainty, so it is not cut at the deadline itself, but it is cut. The
#: stored table's 600 s points took up to 830 s. Measured at 167f5c6: theta 20 deg, Bo 0.001
#: (600 s), the working branch went from h = 0.8 to 0.4 to 0.2 (each failing where the
#: contact line crept or the corrector stalled) and ended at 253 s; the second level, at h =
#: 0.1 on ~58000 triangles and more, had run 1660 s without finishing when it was stopped.
SECOND_LEVEL_GRACE = 0.5


def working_resolution(scene, edge_length=None):
    """The resolution a branch of ``scene`` runs on: ``edge_length`` when given, else the
    coarsest level a solve of the scene would start from (uniform and no coarser than
    BARREL_EDGE_LENGTH for a barrel, _mesh_limit)."""
    if edge_length is not None:
        return edge_length
    if scene.shape == "barrel":
        return min(lv.plan(scene, accuracy=lv.acc.DEFAULT_ACCURACY, grade=0.0).first.h,
                   BARREL_EDGE_LENGTH)
    return lv.plan(scene, accuracy=lv.acc.DEFAULT_ACCURACY).first


def _locate_levels(scene, parameter, kind, branch, tolerance, deadline, max_solves, solves,
                   min_resolutions=2, late=math.inf):
    """The end located on the branch's own meshes, then on them subdivided once (its branch
    stops at ``late``), and once more while the uncertainty of the last two exceeds the
    tolerance (or fewer than min_resolutions were located) and the budget allows: the next
    level's cost is predicted from the last one's (_level_cost), and its branch stops at the
    deadline.
    Returns (the located ends, coarsest first; the solves so far; a note when the tolerance
    was not reached, else "")."""
    near = _near_end(branch)
    located = [_locate(scene, parameter, kind, near, tolerance, deadline,
                       max(4, max_solves - solves))]
    solves += located[0]["solves"]
    per_solve = [_time_per_solve(near)]
    while True:
        started, solves_before = time.perf_counter(), solves
        # the second level, without which the end has no uncertainty, stops at ``late``
        # (SECOND_LEVEL_GRACE); a third at the deadline
        until = deadline if len(located) >= 2 else late
        finer, why = _finer(scene, parameter, kind, near.branch, located[-1],
                            max(4, max_solves - solves), until)
        if finer is None:
            if len(located) == 1:    # one resolution only: its discretisation error unknown
                located.append(dict(located[0], value=math.nan, halfwidth=math.nan,
                                    converged=False, solves=0,
                                    edge_length=near.sizing.scaled(0.5).h))
            return located, solves, f"; the finer level not located: {why}"
        near = finer
        solves += near.solves
        located.append(_locate(scene, parameter, kind, near, tolerance, until,
                               max(4, max_solves - solves)))
        solves += located[-1]["solves"]
        elapsed = time.perf_counter() - started
        per_solve.append(elapsed / max(1, solves - solves_before))
        value, uncertainty, _ = _estimate(located)
        within = uncertainty <= tolerance * abs(value)
        if not math.isfinite(uncertainty) or (within and len(located) >= min_resolutions):
            return located, solves, ""
        if len(located) >= MAX_LIMIT_LEVELS:
            why = f"{MAX_LIMIT_LEVELS} resolutions at most"
        elif (time.perf_counter() + _level_cost(per_solve) * elapsed > deadline
              or solves >= max_solves):
            why = "a finer resolution would overrun the budget"
        else:
            continue
        if within:   # the tolerance is met, but short of min_resolutions
            return located, solves, (f"; {len(located)} resolutions, not the {min_resolutions} "
                                     f"asked for (the observed order unchecked): {why}")
        return located, solves, (f"; the uncertainty exceeds the tolerance "
                                 f"({tolerance:.2g} relative): {why}")


def _time_per_solve(near):
    """Median wall time [s] of the solves of the last states on a branch (its tail), NaN when
    it kept none."""
    times = [eq.wall_time for _, eq, _ in getattr(near.branch, "tail", ())
             if math.isfinite(getattr(eq, "wall_time", math.nan))]
    return statistics.median(times) if times else math.nan


def _level_cost(per_solve):
    """The cost of the next level against the last one: the growth of the time per solve from
    the level before to the last one, no less than LEVEL_COST (NaN-safe). Measured: theta 40
    deg, Bo 0.001, h 0.8 -> 0.4 took 0.7 -> 6 s a solve (72 s for the second level), and the
    third level, started on the old prediction of 5 x 72 s = 360 s, was still running after
    460 s; the ratio 8.6 predicts 620 s, over the 600 s budget, so it is not started."""
    before, last = per_solve[-2:] if len(per_solve) >= 2 else (math.nan, math.nan)
    if before > 0.0 and math.isfinite(before + last):
        return max(LEVEL_COST, last / before)
    return LEVEL_COST


def _estimate(located):
    """(value, uncertainty, how) of the end from its resolutions, coarsest first: Richardson
    from the last two. With three the observed order is checked: outside ASYMPTOTIC_ORDER
    (clam3d.accuracy's, as for the energy) the levels are not in the h^2 regime and the answer is the finest value, with the last
    difference (plus the bracket) as its uncertainty, the bound for first-order convergence.
    Where a level was not located the uncertainty is NaN and the value the finest located.
    Measured: the pendant fold at theta 30 deg, Bo 0.0218 came out 606.8, 593.9, 580.4 at
    h = 0.8, 0.4, 0.2 (order 0) while stretched edges survived the mesh upkeep, and the first
    two alone extrapolated to 589.6 +- 4.8; with the upkeep fixed (clam3d.mesh.SPLIT_PASSES)
    591.4, 578.4, 576.35 (order 2.6, so 576.35 +- 2.1), beside a uniform h = 0.28 branch's
    575.8 +- 0.4 (fits.maps)."""
    values = [loc["value"] for loc in located]
    if not all(math.isfinite(v) for v in values[-2:]):
        finite = [v for v in values if math.isfinite(v)]
        return (finite[-1] if finite else math.nan), math.nan, "a finer level not located"
    value, uncertainty = _richardson(located[-2], located[-1])
    if len(located) < 3:
        return value, uncertainty, "Richardson from the last two"
    d1, d2 = values[-2] - values[-3], values[-1] - values[-2]
    order = math.log2(d1 / d2) if d1 * d2 > 0.0 else math.nan
    if ASYMPTOTIC_ORDER[0] <= order <= ASYMPTOTIC_ORDER[1]:
        return value, uncertainty, f"Richardson from the last two, observed order {order:.2f}"
    return (values[-1], abs(d2) + located[-1]["halfwidth"],
            f"the resolutions are not in the h^2 regime (observed order {order:.2g}): the "
            f"finest value, with the last difference as its uncertainty")


def _richardson(coarse, fine):
    """The end extrapolated from two resolutions (it moves like h^2) and its uncertainty:
    the discretisation part |end_h - end_h/2| / 3 plus the finer bracket's half-width."""
    return (fine["value"] + (fine["value"] - coarse["value"]) / 3.0,
            abs(fine["value"] - coarse["value"]) / 3.0 + fine["halfwidth"])


#: Factor on the pressure step for a second try round a fold when no state of the first
#: converged on the unstable side: at theta 30 deg, Bo 0.0044 none of three converged at the
#: finest level's last step (2.6e-4), while at a quarter of it all three did (volumes 3648.7,
#: 3640.1, 3627.9 below the last state's 3691.4, lowest eigenvalues -1.1e-3 to -1.6e-3).
PRESSURE_RETRY = 0.25


def _fold_evidence(located, branch):
    """(states, confirmed, edge_length): states round a fold under pressure control, and
    whether they confirm it (_fold_confirmed), tried on the located levels coarsest first
    (_pressure_round) until one does; the edge length of the level that did (of the finest
    tried when none did). The confirmation says what the end is (a turning point, not a
    corrector that gave up), which any level that folds shows; the value and its uncertainty
    come from the levels. Coarsest first because it is cheapest: at theta 30 deg, Bo 0.0044
    the pressure states at the finest level (h = 0.2) had taken 87 s of the fold's 226 s."""
    past, edge_length = [], math.nan
    for loc in located:
        if loc.get("branch") is None or not math.isfinite(loc["value"]):
            continue
        past, ok = _pressure_round(loc, _pressure_step(branch, loc["branch"]))
        edge_length = loc["edge_length"]
        if ok:
            return past, True, edge_length
    return past, False, edge_length


def _pressure_round(level, step):
    """(states, confirmed): states round a fold under pressure control from one located
    level's branch at ``step``, and once more at PRESSURE_RETRY x step when those do not
    confirm the fold (_fold_confirmed)."""
    past = br.pressure_states(level["branch"], FOLD_EVIDENCE_STATES, step=step)
    ok = _fold_confirmed(past, level["last"])
    if step and not ok:
        past = br.pressure_states(level["branch"], FOLD_EVIDENCE_STATES,
                                  step=PRESSURE_RETRY * step)
        ok = _fold_confirmed(past, level["last"])
    return past, ok


#: A branch whose corrector failed on its working mesh is followed again on that mesh
#: subdivided, and again, to no finer than REFOLLOW_FINEST [r]: a coarse mesh may not resolve
#: what the drop goes through. Measured (clam3d.detachment_volume, theta 10 deg, Bo 0.0218):
#: at h = 0.8 the pendant branch failed at V_R 649.2, its wetted length jumping from state to
#: state and its lowest eigenvalue at ~0.019 (pressure control there falls back along the
#: stable branch); at h = 0.4 it failed at 641.06 (pressure-controlled states there jump to
#: neighbouring equilibria: volumes 637.0 to 634.8, lowest eigenvalues positive); at h = 0.2
#: it folds at 641.8 on the square-root law, located at h = 0.2 and 0.1: 634.6 +- 3.0.
REFOLLOW_FINEST = 0.2
#: Pressure-controlled states tried from a failed branch's last state, and their step against
#: the branch's mean pressure step over its last three (_fold_under_pressure). theta 10 deg,
#: Bo 0.0218, h = 0.4: from the fold at 638.83 (mean step -0.0047) a quarter step gave volumes
#: 635.30, 632.87, 628.62 with lowest eigenvalues 2.2e-3, 1.7e-4, -1.7e-3: the negative one
#: only at the third.
UNDER_PRESSURE_STATES = 4
UNDER_PRESSURE_STEP = 0.5


def _follow_to_end(scene, parameter, direction, bound, working, step, max_solves, max_time,
                   start=None):
    """(branch, solves): the branch followed to its end; where its corrector failed, the end
    is looked for under pressure control, then on finer meshes (_follow_finer, halving the
    edge length down to REFOLLOW_FINEST)."""
    t0 = time.perf_counter()
    branch = br.follow(scene, parameter, bound, step=step, edge_length=working, start=start,
                       max_solves=max_solves, max_time=max_time)
    solves = branch.solves
    pressure = parameter == "volume" and direction > 0
    notes = []
    while _corrector_failed(branch):
        if pressure:
            branch, solves = _fold_under_pressure(branch, solves)
        if not _corrector_failed(branch) or 0.5 * branch.sizing.h < REFOLLOW_FINEST * 0.999:
            break
        finer, why = _follow_finer(scene, parameter, bound, branch, step, max_solves - solves,
                                   max_time - (time.perf_counter() - t0))
        if finer is None:
            notes.append(f"at h = {branch.sizing.h:.3g} the branch failed; not followed "
                         f"again at h = {0.5 * branch.sizing.h:.3g}: {why}")
            break
        solves += finer.solves
        notes.append(f"at h = {branch.sizing.h:.3g} the branch failed "
                     f"({branch.reason[:200]}); followed again at h = {finer.sizing.h:.3g} "
                     f"from {parameter} = {finer.values[0]:.6g}")
        branch = finer
    if notes:
        branch = replace(branch, reason="; ".join(notes) + ": " + branch.reason)
    return branch, solves


def _corrector_failed(branch):
    """The branch ended because its corrector failed (not its budget), with states to go on
    from."""
    return (branch.end == "failed" and len(branch.states) >= 2 and branch.last_mesh is not None
            and not br.out_of_budget(branch))


def _follow_finer(scene, parameter, bound, branch, step, max_solves, max_time):
    """(branch, "") with the branch followed again on its meshes subdivided once, from the
    earliest state of its tail (that mesh subdivided and converged again), or (None, why)
    when there is no such start, it does not converge on the branch, or the budget is
    spent."""
    if not branch.tail:
        return None, "no state of the branch's tail to start from"
    if max_solves < 4 or max_time <= 0.0:
        return None, "the budget is spent"
    value, _, mesh = branch.tail[0]
    sizing = branch.sizing.scaled(0.5)
    at = br.with_value(scene, parameter, value)
    start = _subdivided(at, mesh, sizing, min(br.STATE_TIME, max_time))
    if br.judge(at, start) != "ok":
        return None, (f"its start (the state at {value:.6g} on the mesh subdivided) did not "
                      "converge on the branch")
    finer = br.follow(at, parameter, bound, step=step, start=start, max_solves=max_solves - 1,
                      max_time=max(0.0, max_time - start.wall_time))
    return replace(finer, solves=finer.solves + 1), ""


def _subdivided(scene, mesh, sizing, max_time=br.STATE_TIME):
    """A branch state's mesh subdivided once and converged again at ``sizing`` (h / 2): the
    start of a finer level (_finer) or of a refollow (_follow_finer)."""
    return solve_mesh(scene, edge_length=sizing, initial=subdivide(mesh), tol=br.STATE_TOL,
                      upkeep=0, max_time=max_time)


def _fold_under_pressure(branch, solves):
    """(branch, solves): a growing branch whose corrector failed without the eigenvalue
    signature of a fold is continued from its last state under pressure control
    (UNDER_PRESSURE_STATES states); when the volume falls again there with one more negative
    eigenvalue (_fold_confirmed), the end was a fold, and the branch says so. Measured:
    theta 10 deg, Bo 0.0218, h = 0.4 (from V_R 173), the branch failed at V_R 644.67 with its
    lowest eigenvalue at 0.0099 (its last three 0.0109, 0.0102, 0.0099: no square-root law);
    under pressure control (a quarter of its last step) the next states had V_R 644.97
    (lowest 0.0096), then 628.51 (-0.0013) and 619.68 (-0.0033). At h = 0.2 the same branch
    folds at 642.3 with the lowest eigenvalue falling to 0.0043, the signature seen. Called
    on branches that _corrector_failed accepts."""
    # the mean step of the pressure over the last states (on a coarse mesh the last step
    # alone may go back; after halvings it may be too short to pass the fold)
    k = min(4, len(branch.states))
    step = UNDER_PRESSURE_STEP * (branch.states[-1].pressure
                                  - branch.states[-k].pressure) / (k - 1)
    past = br.pressure_states(branch, UNDER_PRESSURE_STATES, step=step)
    solves += len(past)
    if not _fold_confirmed(past, branch.states[-1]):
        seen = ", ".join(f"{p['volume']:.6g}" + ("" if p["converged"] else " (not converged)")
                         for p in past)
        return replace(branch, reason=(f"{branch.reason}; under pressure control from its "
                                       f"last state no fold is seen (volumes {seen})")), solves
    falls = min(p["volume"] for p in past if p["converged"] and p["lowest"] < 0.0)
    reason = (f"fold: no equilibrium beyond volume = {branch.values[-1]:.6g} without the "
              f"eigenvalue signature, but under pressure control from there the volume falls "
              f"again (to {falls:.6g}) with one more negative eigenvalue ({branch.reason})")
    return replace(branch, end="fold", reason=reason), solves


def _fold_confirmed(past, last):
    """Some pressure-controlled state past the fold is converged with a volume below the last
    state's and a negative lowest (volume-constrained) eigenvalue: the unstable side."""
    if not past or last is None:
        return False
    return any(p["converged"] and p["volume"] < last.volume and p["lowest"] < 0.0
               for p in past)


@dataclass
class _Near:
    """The states around an end at one resolution: the last state on the branch (value,
    Equilibrium, mesh), the first value past the end (with its state when one converged),
    the states known on the branch side, and the solves spent finding them."""

    sizing: object
    value: float
    state: object
    mesh: Mesh
    past: float
    past_state: object
    history: list
    solves: int = 0
    branch: object = None


def _near_end(branch):
    """The bracket of the branch's end at its own resolution."""
    return _Near(branch.sizing, branch.values[-1], branch.states[-1], branch.last_mesh,
                 branch.bracket[1], branch.failed_state,
                 list(zip(branch.values, branch.states)), branch=branch)


#: Tries, stepping back (or on) by the bracket's width doubled each time, to re-establish a
#: bracket on the finer level (the end moves with the resolution by O(h^2)).
REBRACKET_TRIES = 6
#: Steps back along the coarse branch (from its earliest kept state, widths doubling) to
#: find a finer start when no kept state lies far enough behind the end.
STEP_BACK_TRIES = 3
#: How far the finer level's searches may go past the values they hold: volume and Bond
#: number no lower than RANGE_FLOOR of the nearest value held, the contact angle within
#: its BOUNDS. Measured: the barrel at theta 10 deg, Bo 0.0218 (a map
#: point), followed up in V_R from a small start, stepped back from its earliest kept state
#: by doubling widths to find a finer start, to V_R -8.7, and the point ended in a
#: ValueError; the finer branch's target (four widths past the bad side) could go as far.
RANGE_FLOOR = 0.25


def _in_range(parameter, value, held):
    """``value`` if the parameter may take it, else the nearest value that stays in range
    (volume, Bond number: RANGE_FLOOR x ``held``, a value the search holds; contact angle:
    its BOUNDS)."""
    if parameter == "contact_angle":
        lo, hi = BOUNDS["contact_angle"]
        return min(max(value, lo), hi)
    return max(value, RANGE_FLOOR * held)


#: Steps of the finer level's short branch, as fractions of the coarse bracket's width: the
#: second is taken when the first stopped without an end's signature (_finer_end), so that
#: enough states lie near the end for it (clam3d.branch.fold_mode needs three). Measured:
#: theta 50 deg, Bo 0.0044, h = 0.4, from V_R 3068.6 one step (31) reached 3099.9, lowest
#: eigenvalue 1.75e-3 -> 4.2e-4 (its square extrapolates to zero at 3101.8), and the
#: corrector failed beyond: two states, no signature, and pressure-controlled states from
#: there did not converge.
FINER_STEPS = (1.0, 0.25)


def _finer(scene, parameter, kind, branch, coarse, max_solves, deadline=math.inf):
    """The end on the finer level (meshes subdivided once): a short branch at h / 2 from a
    state behind the coarse end (_finer_start), followed to its own end, which must be an
    end of a branch (_finer_end; followed again at a quarter of the step when it is not,
    FINER_STEPS). It is not started past the deadline, its starts are solved within it, and
    the short branch stops at it. Returns (the _Near
    of that end, "") or (None, why) when no start was found, the branch ran out of time
    before its end, or it stopped without an end's signature (the finer level cannot be
    located: never the coarse state, nor a corrector's stop, passed off as a finer end)."""
    if time.perf_counter() >= deadline:
        return None, "the budget was spent before the finer level started"
    sizing = branch.sizing.scaled(0.5)
    good, bad = coarse["bracket"]
    width = max(abs(bad - good), 0.01 * abs(good))
    toward_end = math.copysign(1.0, bad - good)
    start, origin, solves = _finer_start(scene, parameter, kind, branch, sizing, good, width,
                                         toward_end, deadline)
    if start is None and time.perf_counter() >= deadline:
        return None, "the budget ran out while the finer level's start was solved"
    if start is None:
        return None, ("no state at the finer resolution to start from (every start tried "
                      "lies past its end there)")
    far = _in_range(parameter, bad + toward_end * 4.0 * width, bad)
    step = (width / abs(origin)) if br.RELATIVE[parameter] else width
    for share in FINER_STEPS:
        fine = br.follow(br.with_value(scene, parameter, origin), parameter, far, start=start,
                         step=share * step, max_solves=max(4, max_solves - solves),
                         max_time=max(0.0, deadline - time.perf_counter()))
        if br.out_of_budget(fine):
            return None, (f"the finer branch ran out of its budget before its end "
                          f"({fine.reason})")
        solves += fine.solves - 1
        fine, spent, why = _finer_end(fine, kind, far, parameter)
        solves += spent
        if fine is not None:
            break
    if fine is None:
        return None, why
    past = fine.bracket[1] if fine.bracket is not None else far
    return _Near(sizing, fine.values[-1], fine.states[-1], fine.last_mesh, past,
                 fine.failed_state, list(zip(fine.values, fine.states)), solves,
                 branch=fine), ""


def _finer_start(scene, parameter, kind, branch, sizing, good, width, toward_end,
                 deadline=math.inf):
    """(start, origin, solves): the finer level's first state, the latest state of the coarse
    branch's tail at least one bracket ``width`` behind the end whose mesh subdivided and
    converged again lies on the stable side (for a fold or a crossing: the lowest eigenvalue
    positive); when the tail holds none, the coarse branch is stepped back from its earliest
    kept state (widths doubling) for one. (None, good, solves) when none is found or the
    deadline passes; each start's solve is held within it."""
    solves = 0

    def try_start(value, mesh):
        eq = _subdivided(br.with_value(scene, parameter, value), mesh, sizing,
                         max(0.0, min(br.STATE_TIME, deadline - time.perf_counter())))
        ok = _side(scene, kind, eq) > 0 and (kind == "topological change" or _lowest(eq) > 0.0)
        return eq if ok else None

    candidates = [(v, eq, m) for v, eq, m in reversed(branch.tail)
                  if (good - v) * toward_end >= width]
    for value, _, mesh in candidates[:REBRACKET_TRIES]:
        if time.perf_counter() >= deadline:
            return None, good, solves
        start = try_start(value, mesh)
        solves += 1
        if start is not None:
            return start, value, solves
    if not branch.tail:
        return None, good, solves
    v0, eq0, mesh0 = branch.tail[0]
    back = max(width, abs(good - v0))
    for _ in range(STEP_BACK_TRIES):
        if time.perf_counter() >= deadline:
            break
        value = v0 - toward_end * back
        if _in_range(parameter, value, v0) != value:
            break   # stepping back further would leave the parameter's range
        eq, mesh = _solve_at(scene, parameter, value, eq0, mesh0, branch.sizing)
        solves += 1
        if mesh is not None and eq.converged:
            start = try_start(value, mesh)
            solves += 1
            if start is not None:
                return start, value, solves
        back *= 2.0
    return None, good, solves


def _finer_end(fine, kind, far, parameter):
    """(branch, solves, "") when the finer level's short branch ended at an end of a branch,
    else (None, solves, why). A branch whose corrector failed (a corrector's stop, not an
    end) counts for a fold only when pressure control from its last state confirms one
    (_fold_under_pressure); one that reached ``far`` has no end within the search. Measured:
    theta 5 deg, Bo 0.01, the pendant fold at h = 0.4 (1662, with the square-root
    signature); at h = 0.2 the short branch stopped at 1473.8 (the contact line crept), where
    pressure-controlled states go on growing in volume with every eigenvalue positive, and
    that stop had been located as the finer fold (1411 +- 63, biased low). A crossing looked
    for on a branch in volume is confirmed the same way: there a fold and a loss of stability
    are the same zero of the lowest volume-constrained eigenvalue, the coarse level seeing a
    crossing when its corrector lands on the unstable side of the turn. Measured: theta 50 deg,
    Bo 0.0218, the coarse end a crossing at V_R 475.48 (lowest -8.9e-5), the h = 0.4 branch
    stopping at 475.43 (stalled), confirmed a fold under pressure control: 475.94 +- 0.51,
    the stored fold 475.92 +- 0.55; without it the finer level was not located."""
    if fine.end == "reached":
        return None, 0, (f"the finer branch reached {br.SYMBOLS[parameter]} = {far:.6g}, four "
                         f"coarse brackets past the coarse end, without an end")
    if fine.end != "failed":
        return fine, 0, ""
    solves = 0
    crossing_in_volume = kind == "lost stability" and parameter == "volume"
    if (kind == "fold" or crossing_in_volume) and _corrector_failed(fine):
        fine, solves = _fold_under_pressure(fine, 0)
        if fine.end == "fold":
            return fine, solves, ""
    return None, solves, (f"the finer branch stopped without the signature of an end "
                          f"({fine.reason[:300]})")


def _pressure_step(branch, fine_branch):
    """Pressure change per step to continue round a fold: the finer branch's last step, else a
    quarter of the coarse branch's (near a fold the pressure changes fast with the volume:
    measured, two coarse steps past the last state no longer converge)."""
    for states, share in ((fine_branch.states if fine_branch else (), 1.0),
                          (branch.states, 0.25)):
        if len(states) >= 2:
            return share * (states[-1].pressure - states[-2].pressure)
    return None


def _locate(scene, parameter, kind, near, tolerance, deadline, max_solves):
    """refine_end on mesh solves at one resolution, each started from the nearest state on
    the branch side. Returns a dict of the located end."""
    latest = {"state": near.state, "mesh": near.mesh}
    states = [(near.value, near.state)]
    mode = _fold_index(near) if kind == "fold" else 0

    def evaluate(value):
        eq, mesh = _solve_at(scene, parameter, value, latest["state"], latest["mesh"],
                             near.sizing)
        side = _side(scene, kind, eq)
        if side > 0:
            latest.update(state=eq, mesh=mesh)
            states.append((value, eq))
        return side, _eigenvalue(eq, mode)

    history = [(v, _eigenvalue(s, mode)) for v, s in near.history]
    lam_bad = _eigenvalue(near.past_state, mode) if near.past_state is not None else math.nan
    found = refine_end(evaluate, kind, near.value, near.past,
                       lowest_good=_eigenvalue(near.state, mode),
                       lowest_bad=lam_bad, history=history, tolerance=tolerance,
                       max_evaluations=min(MAX_LOCATE, max_solves), deadline=deadline)
    evidence, branch_like = {}, None
    if kind == "lost stability":
        evidence["lowest eigenvalue either side"] = [found.lowest_good, found.lowest_bad]
    elif kind == "fold":
        evidence["fold_fit"] = fold_from_eigenvalues(found.history, found.good, found.bad)
        evidence["fold_fit_points"] = [list(p) for p in found.history[-4:]]
        branch_like = br.Branch(scene, parameter, tuple(v for v, _ in states),
                                tuple(s for _, s in states), "fold", "", (found.good, found.bad),
                                sizing=near.sizing, last_mesh=latest["mesh"])
    elif kind == "topological change" and near.past_state is not None:
        evidence["events past the end"] = [e for e in near.past_state.events
                                           if not e.startswith("symmetry")]
    return {"value": found.value, "halfwidth": found.halfwidth,
            "bracket": (found.good, found.bad), "solves": found.evaluations,
            "converged": abs(found.bad - found.good) <= tolerance * abs(found.good),
            "last": latest["state"], "mesh": latest["mesh"], "edge_length": near.sizing.h,
            "evidence": evidence, "branch": branch_like}


def _side(scene, kind, eq):
    """+1 when a solve lies on the branch before its end, -1 past it, 0 for a failed solve of
    a crossing (counted past it: the bracket shrinks towards the states known good)."""
    verdict = br.judge(scene, eq)
    if kind == "lost stability":
        if verdict != "ok":
            return 0
        return 1 if _lowest(eq) > 0.0 else -1
    # a fold or a topological change: the state exists (a converged state with a negative
    # lowest eigenvalue lies on the unstable side of a fold, at a volume that still has one)
    return 1 if verdict == "ok" else -1


def _solve_at(scene, parameter, value, state, mesh, sizing):
    """A state at ``value`` of the parameter started from ``state`` moved along the tangent."""
    target = br.with_value(scene, parameter, value)
    guess, taken = br.predict(state, mesh, br.energy_of(br.with_value(scene, parameter,
                                                                     br.value_of(state.scene, parameter))),
                              parameter, value - br.value_of(state.scene, parameter), sizing)
    if abs(taken - (value - br.value_of(state.scene, parameter))) > 1e-12 * max(1.0, abs(value)):
        guess = mesh  # the predictor had to shorten the step: start from the state itself
    eq = solve_mesh(target, edge_length=sizing, initial=guess, tol=br.STATE_TOL, upkeep=0,
                    max_newton_steps=br.STATE_NEWTON_STEPS,
                    stalls=br.corrector_stalls(target.contact_angle),
                    max_time=br.STATE_TIME)
    new_mesh = Mesh.from_faces(eq.vertices, eq.faces) if eq.vertices is not None else None
    return eq, new_mesh


def _lowest(eq):
    return _eigenvalue(eq, 0)


def _eigenvalue(eq, k):
    """The k-th lowest eigenvalue of a state (NaN when it has fewer)."""
    return eq.eigenvalues[k] if eq is not None and len(eq.eigenvalues or ()) > k else math.nan


def _fold_index(near):
    """Which eigenvalue goes to zero at the fold ahead of ``near`` (clam3d.branch.fold_mode;
    the lowest when no mode shows it): the square-root fit of the fold (locate) is made on it."""
    values = [v for v, _ in near.history]
    states = [s for _, s in near.history]
    mode = br.fold_mode(states, values, near.past - near.value)
    return 0 if mode is None else mode


