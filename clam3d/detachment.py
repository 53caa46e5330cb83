"""Detachment: the largest drop a horizontal fiber holds, the fold of the pendant branch.

``detachment_volume(contact_angle, bond)`` follows the pendant clamshell in volume from a
drop well below the force-balance scale 4 pi / Bo (Lorenceau, Clanet and Quere 2004) to the
fold where no equilibrium is left (clam3d.limits.limit), with the fold's uncertainty from two
resolutions and its evidence (the square-root law, states round the fold under pressure
control).
"""

import math
import time
from dataclasses import replace

from . import branch as br
from .limits import Limit, limit, working_resolution
from .scene import Scene

#: detachment_volume starts the pendant branch at this fraction of the force-balance scale
#: 4 pi / Bo (Lorenceau, Clanet and Quere): well below the fold (measured at 0.5 to 1.6 of it),
#: where the pendant clamshell exists at every angle; but no larger than DETACH_START_MAX,
#: where a start converges from its sphere cap within a corrector's budget (at Bo 0.0002 the
#: 0.3 x 4 pi / Bo = 18850 start did not in 120 s; at theta 20 deg 3000 stalled); the branch
#: grows it from there. A start that fails is tried at a third and a tenth of its volume, then
#: the sagging barrel (small angles, where the clamshell closes round the fiber).
DETACH_START = 0.3
DETACH_START_MAX = 1000.0
#: Resolutions at which a fold is always located (clam3d.limits min_resolutions; a third
#: follows, budget allowing, while the uncertainty of the last two exceeds the tolerance):
#: two. A third as a rule checks the observed order, but it is the costliest level (four
#: times the triangles) and its fold the costliest to confirm under pressure control. On the
#: 29 folds of the stored detachment table located at h = 0.8, 0.4 and 0.2 (stop 35/37,
#: docs/detachment/runs.sqlite) the first two levels' Richardson estimate lies within 1.3 %
#: of the three-level value at every point (median 0.13 %), within their combined
#: uncertainties at 25 (at most 1.28 of them) and within its own at 21: where the two coarse
#: levels agree by chance it understates the error (README, "The detachment table"). 24 of
#: the 29 are within 1 % from two levels; the other 5 (1.1 to 1.5 %) get the third anyway.
#: Measured at theta 60 deg, Bo 0.001: the third level took 75 s and the fold's confirmation,
#: which only the third level's states gave, 128 s of the point's 225 s (63 s with two). At
#: theta 30 deg, Bo 0.0218 three give 576.42 +- 2.0, two 573.94 +- 4.5, in 32 s against 11 s
#: (benchmarks/bench_limits.py). ``resolutions=3`` asks for the check.
RESOLUTIONS = 2
#: Solves allowed a detachment volume (each branch and its location). From a start at
#: DETACH_START_MAX to a fold at up to ~1.4e5 (Bo 0.0002) a branch of large drops, whose
#: states take 10 or more Newton steps and so never earn a longer step, makes ~100 steps:
#: at theta 30 deg, Bo 0.0002 the earlier 150 ran out on the branch, in 83 s.
DETACH_SOLVES = 400


def detachment_volume(contact_angle, bond, *, tolerance=0.01, edge_length=None, start=None,
                      max_solves=DETACH_SOLVES, max_time=1800.0, resolutions=RESOLUTIONS):
    """The largest drop a horizontal fiber holds: V_R at the fold of the pendant branch.

    The pendant clamshell is followed up in volume to its fold. Where it has no start (it
    closes round the fiber: small angles at low Bo), other routes are tried (_other_routes).
    Below ANGLE_ROUTE_FROM a pendant clamshell is first carried in contact angle from
    there, at a volume below the fold (_angle_route). Where that fails, or from
    ANGLE_ROUTE_FROM up, the sagging barrel is followed: to its own fold, or to where it
    rolls up into a clamshell or loses stability, past which the clamshell is followed on
    (_barrel_route). The reason says which route.

    Parameters
    ----------
    contact_angle : float
        Young contact angle [deg], in (0, 180).
    bond : float
        Bond number rho g r^2 / gamma [-], > 0 (gravity across the fiber).
    tolerance : float
        Relative tolerance of the located fold (default 1 %).
    edge_length : float or clam3d.mesh.Sizing, optional
        Working resolution (clam3d.limits.limit).
    start : float, optional
        V_R at which the pendant branch starts (default DETACH_START x 4 pi / Bo, at most
        DETACH_START_MAX).
    max_solves, max_time : int, float
        Budgets: corrector solves (default DETACH_SOLVES) and wall time [s].
    resolutions : int
        Resolutions at which the fold is located at least, 2 or 3 (default RESOLUTIONS = 2:
        Richardson from two; a third, budget allowing, while their uncertainty exceeds the
        tolerance). 3 also checks the observed order of convergence, at about four times
        the cost of the second level.

    Returns
    -------
    Limit
        kind "fold" with ``last`` the drop on the verge of dripping; the evidence holds the
        pressure-controlled states past the fold. For comparison, the force balance of the
        weight against surface tension on two contact circles gives ~4 pi / Bo (Lorenceau,
        Clanet and Quere 2004), and the seed paper's correlation 7.98 (cos theta)^0.442
        Bo^-1.129 (its point 3425 at Bo 0.0044, 30 deg).

    Raises
    ------
    ValueError
        Naming the parameter: a contact angle outside (0, 180), a Bond number <= 0, NaN,
        resolutions other than 2 or 3.
    """
    theta = _positive_angle(contact_angle)
    if resolutions not in (2, 3) or isinstance(resolutions, bool):
        raise ValueError(f"resolutions must be 2 or 3 (levels at which the fold is located; "
                         f"clam3d.limits.MAX_LIMIT_LEVELS is 3), got {resolutions!r}")
    bo = float(bond)
    if not (math.isfinite(bo) and bo > 0.0):
        raise ValueError(f"bond must be > 0 for a drop to detach (gravity across the fiber), "
                         f"got {bond!r}")
    v0 = (min(DETACH_START * 4.0 * math.pi / bo, DETACH_START_MAX) if start is None
          else float(start))
    run = _Run(tolerance, edge_length, max_solves, max_time, resolutions)
    lim = None
    for v in _start_volumes(v0):
        lim = run.limit(Scene(v, theta, bond=bo, shape="clamshell"))
        if lim.kind != "failed" or (lim.branch is not None and lim.branch.states):
            break
        run.notes.append(f"no pendant clamshell to start from at V_R = {v:.4g} "
                         f"({lim.reason[:160]})")
    early = _failed_early(lim, v0)
    if early:
        run.notes.append(f"the pendant branch from V_R = {lim.branch.values[0]:.6g} failed "
                         f"at {lim.branch.values[-1]:.6g}, below {v0:.6g}, far from any "
                         f"fold ({lim.reason[:160]})")
    if lim.kind == "topological change" or not _started(lim) or early:
        lim = _other_routes(theta, bo, v0, run)
    prefix = f"detachment of a pendant drop, theta {theta:g} deg, Bo {bo:g}: "
    return replace(lim, reason=prefix + "; ".join(run.notes + [lim.reason]),
                   solves=sum(run.spent), wall_time=time.perf_counter() - run.t0)


class _Run:
    """One detachment point's budgets, the notes of its routes, and ``spent``: the solves of
    every branch and limit it runs (the point's solves are their sum). Each limit is of the
    volume, upwards, located at ``resolutions`` levels at least; each gets what is left of
    the time."""

    def __init__(self, tolerance, edge_length, max_solves, max_time, resolutions=RESOLUTIONS):
        self.tolerance, self.edge_length, self.resolutions = tolerance, edge_length, resolutions
        self.max_solves, self.max_time = max_solves, max_time
        self.t0 = time.perf_counter()
        self.notes, self.spent = [], []

    def left(self):
        """Wall time left [s], at least a minute."""
        return max(60.0, self.max_time - (time.perf_counter() - self.t0))

    def limit(self, scene, **options):
        """clam3d.limits.limit of ``scene`` in volume, upwards (``options`` as there; the
        working resolution the point's unless given)."""
        options.setdefault("edge_length", self.edge_length)
        lim = limit(scene, "volume", +1, tolerance=self.tolerance, max_solves=self.max_solves,
                    max_time=self.left(), min_resolutions=self.resolutions, **options)
        self.spent.append(lim.solves)
        return lim

    def follow(self, scene, parameter, to, **options):
        """clam3d.branch.follow within the point's budgets."""
        branch = br.follow(scene, parameter, to, max_time=self.left(),
                           max_solves=self.max_solves, **options)
        self.spent.append(branch.solves)
        return branch


#: Starts tried after v0, as fractions of it, and the smallest start volume [r^3]. A start
#: past the fold has no pendant clamshell, so a drop that falls off small needs a small
#: start. Measured: theta 150 deg, Bo 0.1 (v0 = 37.7), the starts 37.7 and 12.6 lie past
#: the fold, which is at V_R 2.64 +- 0.08 (from a start at 2); with a floor of 10 it was
#: never found.
START_FRACTIONS = (1.0 / 3.0, 0.1, 1.0 / 30.0, 0.01)
MIN_START = 1.0


def _start_volumes(v0):
    """Start volumes to try, largest first: v0, then v0 x START_FRACTIONS, none below
    MIN_START."""
    return [v0] + [v0 * f for f in START_FRACTIONS if v0 * f >= MIN_START]


def _started(lim):
    return lim is not None and lim.branch is not None and bool(lim.branch.states)


def _failed_early(lim, v0):
    """Whether the pendant branch started (at a fraction of ``v0``) and failed before
    reaching ``v0``, 0.3 of the force-balance scale and below every fold measured (0.5 to
    1.6 of it): that failure says nothing of the fold, and the other routes are tried.
    Measured: theta 10 deg, Bo 0.0044, the start at V_R 85.7 (the larger ones close round
    the fiber) converged and its branch failed at 86.75 (stalled), which had ended the
    point in 11 s without the angle route."""
    return (lim.kind == "failed" and _started(lim) and bool(lim.branch.values)
            and lim.branch.values[-1] < v0)


def _other_routes(theta, bo, v0, run):
    """The fold by the routes for a pendant clamshell that does not start at its own angle
    (small angles at low Bo, where it closes round the fiber): below ANGLE_ROUTE_FROM the
    angle route first and then the barrel route, from it up the barrel route alone; the
    first that does not fail is the answer. The angle route goes first because it is the
    one that locates these points: in the stored detachment table (stop 35/37) and its rerun
    at stop 41 the barrel route was tried 9 times at 5 points and located none (at an earlier
    stop it gave (10 deg, Bo 0.01), 1570 +- 18, which the angle route now gives), and at Bo
    0.0002 it spent 570 to 583 s of the 600 s budgets following the sagging barrel up to
    V_R 1e6 on its uniform mesh, leaving the angle route a minute; the angle route located
    (10 deg, Bo 0.0044) and (10 deg, 0.01). Where both branches exist the two routes find
    different folds (the clamshell's, the sagging barrel's): the answer is the pendant
    clamshell's when it is found."""
    if theta < ANGLE_ROUTE_FROM:
        lim = _angle_route(theta, bo, v0, run)
        if lim.kind != "failed":
            return lim
        run.notes.append(lim.reason[:300])
    return _barrel_route(theta, bo, v0, run)


#: Ends of the sagging barrel past which the liquid is a clamshell, still held: it rolls up
#: (topological change) or loses stability to a sideways mode. Measured: theta 10 deg,
#: Bo 0.001, the barrel loses stability at V_R 3748 +- 51, while pendant clamshells hang to
#: ~2e4 at 20 and 30 deg; that end had been stored as the detachment volume.
TURNS_CLAMSHELL = ("topological change", "lost stability")


def _barrel_route(theta, bo, v0, run):
    """The sagging barrel followed up in volume: its fold, or where it rolls up into a
    clamshell or loses stability, from where the clamshell is followed on to its fold."""
    barrel_lim = run.limit(Scene(v0, theta, bond=bo, shape="barrel"))
    run.notes.append(f"barrel route: {barrel_lim.kind} at V_R = {barrel_lim.value:.6g}")
    if barrel_lim.kind not in TURNS_CLAMSHELL or not math.isfinite(barrel_lim.value):
        return barrel_lim
    run.notes.append("past it the liquid is a clamshell, followed on")
    v = barrel_lim.value * (1.0 + 2.0 * run.tolerance)
    return run.limit(Scene(v, theta, bond=bo, shape="clamshell"))


#: The angle route (_angle_route) starts from a pendant clamshell at this contact angle
#: [deg], where it exists from DETACH_START on at every Bo of the detachment table.
ANGLE_ROUTE_FROM = 30.0
#: ... started (or grown) there at this fraction of the seed paper's correlation at the
#: drop's own angle (seed_estimate), then carried to that angle at that volume: below the
#: fold at both angles (our located folds are 0.95 to 1.31 times the correlation, the
#: detachment table), and heavy enough that the pendant clamshell exists at the small
#: angle. Measured: theta 5 deg, Bo 0.01, the
#: pendant clamshell carried from 20 deg at V_R 600 closed round the fiber between 9 and 6
#: deg; at V_R 1200 (0.83 of the correlation) it reached 5 deg in 8 steps.
ANGLE_ROUTE_VOLUME = 0.8


def seed_estimate(contact_angle, bond):
    """The seed paper's correlation V_R,critical = 7.98 (cos theta)^0.442 Bo^-1.129 (its
    Eq. 8): a place to start from, never an answer (theta < 90 deg)."""
    return 7.98 * math.cos(math.radians(contact_angle)) ** 0.442 * bond ** -1.129


def _angle_route(theta, bo, v0, run):
    """The pendant clamshell reached from ANGLE_ROUTE_FROM: started there at
    ANGLE_ROUTE_VOLUME x seed_estimate(theta) (or grown there in volume from a smaller
    drop when that start fails, _grown), carried in contact angle to theta at that volume,
    and followed on in volume to its fold (clam3d.limits.limit from that state). For small
    angles, where neither a pendant clamshell nor the sagging barrel starts or gets far at
    the drop's own angle."""
    target = ANGLE_ROUTE_VOLUME * seed_estimate(theta, bo)
    route = f"angle route (from {ANGLE_ROUTE_FROM:g} deg at V_R {target:.6g})"
    at = Scene(target, ANGLE_ROUTE_FROM, bond=bo, shape="clamshell")
    carried = run.follow(at, "contact_angle", theta, edge_length=run.edge_length)
    if not carried.states:    # no start at the target itself: grow one from a smaller drop
        start, why = _grown(at, v0, run)
        if start is None:
            return _route_failed(f"{route}: no pendant clamshell at {ANGLE_ROUTE_FROM:g} deg "
                                 f"and V_R {target:.6g} ({why})")
        carried = run.follow(at, "contact_angle", theta, start=start)
    if carried.end != "reached":
        return _route_failed(f"{route}: carried in contact angle, the pendant clamshell did "
                             f"not reach {theta:g} deg ({carried.reason[:200]})")
    run.notes.append(f"{route}: reached {theta:g} deg")
    # the branch's last state with its mesh (Branch.tail keeps them) starts the next one
    return run.limit(Scene(target, theta, bond=bo, shape="clamshell"),
                     edge_length=carried.sizing, start=carried.tail[-1][1])


def _grown(at, v0, run):
    """(state, "") at ``at``'s volume with its mesh, grown in volume from the first of
    _start_volumes(v0) below it whose pendant clamshell starts, or (None, why)."""
    why = "no start below it"
    for v in (v for v in _start_volumes(v0) if v < at.volume):
        small = at.with_volume(v)
        grown = run.follow(small, "volume", at.volume,
                           edge_length=working_resolution(small, run.edge_length))
        if grown.end == "reached":
            return grown.tail[-1][1], ""
        why = f"from V_R {v:.4g}: {grown.reason[:160]}"
        if grown.states:
            break    # it started but ended short of the target: smaller starts end there too
    return None, why


def _route_failed(reason):
    return Limit(math.nan, math.nan, "failed", "volume", 1, "mesh", False, reason)


def detachment_volume_si(fiber_radius, contact_angle, surface_tension=0.072, density=998.0,
                         gravity=9.81, tilt=0.0, **options):
    """detachment_volume from SI values: returns (Limit, volume [m^3]).

    Raises
    ------
    ValueError
        For a tilted fiber (tilt != 0: gravity along the fiber slides the drop instead) and
        the checks of clam3d.Scene.from_si.
    """
    if tilt != 0.0:
        raise ValueError(f"tilt must be 0 (a horizontal fiber) for detachment; on a tilted "
                         f"fiber the drop slides, got tilt = {tilt!r}")
    scene = Scene.from_si(fiber_radius, fiber_radius**3, contact_angle,
                          surface_tension=surface_tension, density=density, gravity=gravity)
    lim = detachment_volume(contact_angle, scene.bond, **options)
    return lim, lim.value * fiber_radius**3


def _positive_angle(contact_angle):
    try:
        theta = float(contact_angle)
    except (TypeError, ValueError):
        raise ValueError(f"contact_angle must be a number in (0, 180) deg, got "
                         f"{contact_angle!r}") from None
    if not (math.isfinite(theta) and 0.0 < theta < 180.0):
        raise ValueError(f"contact_angle must be in (0, 180) deg, got {contact_angle!r}")
    return theta
