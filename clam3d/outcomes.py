"""What a meshed scene ends in: an equilibrium, the other shape, no equilibrium, or a failure.

The mesh path of ``clam3d.solve`` runs the direct solve (clam3d.meshsolve.solve_mesh) and,
when it does not converge (or, 3, converges on an unstable barrel under gravity), these
fallbacks (issue 13), so that a hard case ends in physics:

1. A shape that turns into the other is followed into it. A barrel that rolled up is solved
   again as the clamshell placed where its liquid went (the rolled-up state's centroid
   direction in (y, z), or gravity's side); a clamshell whose contact line closed round the
   fiber is solved again as the barrel. The answer is that equilibrium, with outcome
   "became clamshell" / "became barrel", the events of both solves, and a reason that says
   what turned into what.
2. A direct solve that fails otherwise falls back on continuation (clam3d.branch.follow) from
   an easy state up to the scene's own parameters: in volume from a lighter drop (at
   DETACH_START of the force-balance scale 4 pi / Bo, where clam3d.detachment_volume
   starts; without gravity at LIGHTER x the scene's volume), in Bond number from a nearly
   weightless drop, in contact angle from a comfortable angle. If the branch reaches the
   scene, the last state is refined to the accuracy asked for; if it ends first, the end is
   the answer: a fold or a topological change located by clam3d.limits, with its
   uncertainty. The drop then goes to the other shape as in 1; when neither shape holds it
   under gravity, the outcome is "no equilibrium" (the drop falls off) with the end that
   shows it. A pendant clamshell's branch that folds before the scene is "no equilibrium"
   even when the barrel could not be solved (past that fold the drop falls off;
   _folds_before); past a barrel's fold the clamshell decides.
3. A converged barrel under gravity across the fiber that is unstable, near its weightless
   roll-up volume, is followed down in volume from a larger drop (_stable_barrel): the stable
   sagged barrel of that branch, where it reaches the scene, is the answer (DESCENT_START).
4. A barrel whose branch stops short of the scene (its corrector fails on the mesh before
   the end) is read off that branch's trend (clam3d.trend): an upper film that drains away
   before the scene is the barrel turning into a clamshell hanging below the fiber ("turned",
   the clamshell then asked; for a light drop only when no route reached the barrel); for a
   heavy drop, a barrel unstable at every state is no place to rest ("unstable"); the
   clamshell then decides (its equilibrium, or its branch end).
5. Only what remains is "failed", with its reason and the residual reached. A shape that was
   not found is "failed" even where the other shape holds the drop (the reason says so, with
   that shape's energy): not finding a state does not show that it does not exist.

A drop heavier than HEAVY_FACTOR times the force-balance scale (Bo V_R > HEAVY_FACTOR 4 pi)
is checked against the end of its shape's branch first, so that no direct solve is spent on
a drop no fiber can hold; the answer still comes from the computed branch.

The branch ends are expensive (1 to 15 minutes each) and do not depend on the volume asked
for, so they are cached within a process per (shape, contact angle, Bond number); each is
computed within what is left of the fallback budget of the scene that asks for it
(_cached_end), and the fallbacks of one scene, the heavy drop's check included, stay within
``fallback_time`` (clam3d.limits may finish a resolution it started past it); the other
shape's first direct solve has the caller's ``max_time`` whatever is left.
"""

import math
import time
from dataclasses import dataclass, replace

import numpy as np

import barrel

from . import branch as br
from . import levels as lv
from . import trend as tr
from .detachment import DETACH_START, DETACH_START_MAX, detachment_volume
from .limits import limit
from .meshsolve import TOPOLOGICAL, gravity_side, solve_mesh
from .result import Equilibrium, Estimates

#: Wall-time budget of the fallbacks after a failed direct solve [s] (clam3d.solve's
#: ``fallback_time``): at most FALLBACK_TIME, and FALLBACK_FACTOR times the direct solve's
#: ``max_time``, so that a caller's short budget stays short.
FALLBACK_TIME = 900.0
FALLBACK_FACTOR = 5.0
#: Relative tolerance to which a branch's end is located (clam3d.limits).
END_TOLERANCE = 0.01
#: A scene counts as past an end when its parameter lies beyond the end by more than
#: END_MARGIN times the end's uncertainty (and beyond the last state found on the branch).
END_MARGIN = 2.0
#: A fold seen at one resolution only (on the unstable part past a located loss of stability,
#: or a located end whose finer level was not, its uncertainty NaN: _beyond_end) counts as
#: before the scene when the scene lies beyond it by more than this fraction: the
#: located folds moved by 2 to 6 % between h = 0.8 (or 0.52) and their finest level (theta
#: 10 deg, Bo 0.0218: 649.2 -> 634.6; 90 deg, 0.01: 640.9 -> 622.3; 150 deg, 0.01: 54.85 ->
#: 51.70).
UNLOCATED_MARGIN = 0.1
#: Drops with Bo V_R above HEAVY_FACTOR x 4 pi are checked against their branch's end before
#: any direct solve: the pendant fold was measured at Bo V_R = 1.02 x 4 pi (Bo 0.0218,
#: theta 30 deg) and 1.3 x 4 pi (Bo 0.0044).
HEAVY_FACTOR = 2.0
#: The Bo route's second start, as a fraction of the scene's Bo, where the route from the
#: first (clam3d.branch.BOND_START) fails (_bond_route).
BOND_RETRY = 0.005
#: Without gravity the volume route starts from LIGHTER x the scene's volume, when that is
#: at least LIGHTER_MIN [r^3].
LIGHTER = 0.1
LIGHTER_MIN = 2.0
#: The contact-angle route starts from the nearest angle in this range [deg].
COMFORTABLE_ANGLES = (30.0, 120.0)
#: A rolled-up state whose liquid centroid lies within this distance of the axis [r] has no
#: side of its own: the clamshell is placed on gravity's side.
SIDE_MIN = 1e-3
#: solve_mesh's own default wall-time budget [s].
MAX_TIME = 600.0
#: Under gravity across the fiber a barrel is stable below its weightless roll-up volume on
#: the branch of larger drops (theta 20 deg, Bo 0.0044: stable from V_R 12 down to ~6, the
#: roll-up at 8.12), while a solve from the symmetric barrel, or through Bo from a nearly
#: weightless drop (unstable there), converges on an unstable barrel sagged upwards (V_R 7,
#: h = 0.25: lowest eigenvalue -0.099, liquid centroid at z = +0.38, energy 8.2926; the
#: stable one from V_R 12.2: 0.0038, below the axis, 8.2792). Such an unstable barrel is
#: followed down in volume from DESCENT_START x the roll-up volume, for drops of at least
#: DESCENT_FLOOR x that volume (the stable sagged barrels measured reach 0.71 x it: V_R 5.77
#: at theta 20 deg, Bo 0.0044; a barrel of V_R 5 at 30 deg, 0.28 x, is not tried) whose start
#: weighs Bo V_R <= DESCENT_MAX_WEIGHT, within DESCENT_TIME [s] of the fallback budget.
DESCENT_START = 1.5
DESCENT_FLOOR = 0.5
DESCENT_MAX_WEIGHT = 2.0 * math.pi
DESCENT_TIME = 180.0
#: Words for a shape's branch in the reasons.
BRANCH_NAME = {"barrel": "sagging barrel", "clamshell": "pendant clamshell"}


@dataclass(frozen=True)
class _Answer:
    """What one shape does at a scene.

    kind: "equilibrium" (``eq`` is it), "turned" (the shape turned into the other; ``eq`` the
    state that showed it, ``side`` where its liquid went), "ends" (its branch ends before the
    scene; ``limit`` the located end, ``last`` the last state before it), "unstable" (the
    state found, or the branch's last, is unstable: ``eq``), "failed" (``eq`` the best
    attempt). ``text`` says it in words.
    """

    kind: str
    text: str
    eq: Equilibrium = None
    side: tuple = None
    limit: object = None
    last: Equilibrium = None
    events: tuple = ()
    trend: object = None   # a failed route's "turned" reading of a light drop (_drained)


def solve(scene, accuracy=None, options=None):
    """The mesh path of clam3d.solve: the direct solve and, when it fails, the fallbacks.

    Parameters
    ----------
    scene : clam3d.Scene
        Shape "barrel" or "clamshell".
    accuracy : float, optional
        Relative energy accuracy (solve_mesh's default when None).
    options : dict, optional
        solve_mesh's options, plus ``fallbacks`` (bool, default True: False returns the
        direct solve as it is) and ``fallback_time`` [s] (default FALLBACK_TIME, at most
        FALLBACK_FACTOR x ``max_time``).

    Returns
    -------
    Equilibrium
        With ``outcome`` "converged", "became clamshell", "became barrel", "no equilibrium"
        (NaN geometry, the end in ``reason``, the last state before it in ``last_state``) or
        "failed".
    """
    options = dict(options or {})
    fallbacks = options.pop("fallbacks", True)
    budget = float(options.pop("fallback_time", min(
        FALLBACK_TIME, FALLBACK_FACTOR * options.get("max_time", MAX_TIME))))
    if not fallbacks or not _followable(scene, options):
        return solve_mesh(scene, accuracy=accuracy, **options)
    t0 = time.perf_counter()
    run = _Run(accuracy, options, scene.shape, t0 + budget)
    heavy = _heavy_end(scene, run)
    if heavy is not None:
        first = heavy
    else:
        checked = time.perf_counter() - t0   # the heavy drop's check is part of the budget
        direct = solve_mesh(scene, accuracy=accuracy, **options)
        if direct.converged:
            return _timed(_stable_barrel(scene, direct, run), t0)
        run.deadline = time.perf_counter() + budget - checked
        first = _one_shape(scene, direct, run)
    if first.kind == "equilibrium":
        return _timed(_stable_barrel(scene, first.eq, run), t0)
    twin = scene.with_shape(_other(scene.shape))
    if first.kind == "failed":
        # the shape asked for was not found: a numerical failure, whatever the other shape
        # does; where the other one holds (a direct solve of it, no fallbacks of its own),
        # the reason says so
        eq = run.direct(twin, own_time=True)
        other = (_Answer("equilibrium", "", eq=eq, events=eq.events)
                 if eq.converged and eq.stable else
                 _Answer("failed", f"its direct solve found no stable state "
                         f"(converged {eq.converged}, stable {eq.stable}: "
                         f"{_short(eq.reason, 160)})"))
        return _timed(_combine(scene, first, other), t0)
    other = _one_shape(twin, None, run, side=first.side)
    return _timed(_combine(scene, first, other), t0)


def _followable(scene, options):
    """Fallbacks need a scene a branch can follow (a horizontal fiber, one contact angle) and
    no start or per-loop angles of the caller's own."""
    if scene.shape not in ("barrel", "clamshell") or scene.has_hysteresis:
        return False
    if any(options.get(k) is not None for k in ("initial", "contact_angles")):
        return False
    try:
        br.check_parameter(scene, "volume")
    except ValueError:
        return False
    return True


class _Run:
    """What every solve of one fallback run shares: the accuracy, the caller's options, the
    shape asked for and the deadline."""

    def __init__(self, accuracy, options, asked, deadline):
        self.accuracy = accuracy
        self.options = options
        self.asked = asked
        self.deadline = deadline

    @property
    def left(self):
        return max(0.0, self.deadline - time.perf_counter())

    def direct(self, scene, side=None, own_time=False):
        """solve_mesh on ``scene`` with the caller's options, within the time left (the
        caller's ``max_time`` whatever is left when ``own_time``: the other shape's first
        solve, _one_shape); a clamshell at ``side`` when given (the caller's side
        only for the shape asked for)."""
        opts = dict(self.options)
        asked = opts.get("max_time", MAX_TIME)
        opts["max_time"] = asked if own_time else min(asked, self.left)
        if side is not None and scene.shape == "clamshell":
            opts["side"] = side
        elif scene.shape != self.asked:
            opts.pop("side", None)
        return solve_mesh(scene, accuracy=self.accuracy, **opts)

    def working(self, scene):
        """The branches' working resolution: the caller's edge length, else clam3d.limits'
        (the first level a solve plans, uniform for barrels), so that a branch followed here
        and an end located there share it."""
        h = self.options.get("edge_length")
        if h is not None:
            return h
        return lv.plan(scene, accuracy=lv.acc.DEFAULT_ACCURACY,
                       grade=0.0 if scene.shape == "barrel" else None).first


def _other(shape):
    return "clamshell" if shape == "barrel" else "barrel"


def _topological(eq):
    return tuple(e for e in eq.events if e.startswith(TOPOLOGICAL))


def _one_shape(scene, direct, run, side=None):
    """What ``scene``'s shape does: its direct solve (``direct`` if given), and if that fails
    without turning, the continuation routes."""
    if direct is None:
        heavy = _heavy_end(scene, run)
        if heavy is not None:
            return heavy
        # the other shape's first solve, a direct one as the shape asked for had, gets the
        # caller's max_time even when the fallbacks used up their budget: without it there
        # is no answer. Measured: theta 5 deg, Bo 0.1, V_R 5, the barrel's fallbacks (its
        # branch in Bo, then its fold located) took the 600 s, and the clamshell, which
        # converges alone in 75 s, was left seconds and read "time limit"
        direct = run.direct(scene, side, own_time=True)
    if direct.converged:
        return _Answer("equilibrium", "", eq=direct)
    turned = _topological(direct)
    if turned:
        return _turned(scene, direct, turned, run)
    tried, drained = [], None
    for route in _routes(scene):
        if run.left <= 0.0:
            tried.append("fallback time budget exhausted")
            break
        answer = route(scene, run)
        if answer is None:
            continue
        if answer.kind != "failed":
            return replace(answer, events=direct.events + answer.events)
        tried.append(answer.text)
        drained = drained or answer.trend
    text = (f"the direct solve did not converge ({_short(direct.reason)})"
            + ("; " + "; ".join(tried) if tried else "; no continuation route applies"))
    if drained is not None:
        # no route reached the barrel, and one saw its film drain away before the scene
        return replace(drained, text=f"{text}; so the barrel turns: {drained.text}",
                       events=direct.events + drained.events)
    return _Answer("failed", text, eq=direct, events=direct.events)


def _turned(scene, direct, turned, run):
    """A direct solve that turned into the other shape. Under gravity it started from the
    weightless shape, far from the sagged one, so the turn may be the path's: the branch is
    followed up in Bo first, and only if that does not reach the scene did the shape turn."""
    text = f"the {scene.shape} {_verb(scene.shape)} (" + "; ".join(turned) + ")"
    if scene.bond > 0.0 and run.left > 0.0:
        answer = _bond_route(scene, run)
        if answer.kind in ("equilibrium", "ends"):
            return replace(answer, events=direct.events + answer.events)
        if answer.kind == "turned":
            return replace(answer, text=f"{text}, and {answer.text}",
                           events=direct.events + answer.events)
        text += f"; {answer.text}"
    return _Answer("turned", text, eq=direct, side=_side_of(scene, direct),
                   events=direct.events)


def _verb(shape):
    return "rolled up" if shape == "barrel" else "closed round the fiber"


def _side_of(scene, eq):
    """Where the liquid of a turned state went: its centroid's (y, z) direction, else
    gravity's side."""
    if eq is not None and eq.centroid is not None:
        c = np.asarray(eq.centroid[1:], dtype=np.float64)
        if np.hypot(*c) > SIDE_MIN:
            return tuple(c / np.hypot(*c))
    return tuple(gravity_side(scene))


def _short(reason, limit_chars=300):
    return reason if len(reason) <= limit_chars else reason[:limit_chars] + " ..."


# --- the continuation routes -------------------------------------------------------------


def _routes(scene):
    """The continuation routes that apply to a scene, in the order they are tried."""
    routes = []
    if scene.bond > 0.0 and scene.volume > _volume_start(scene):
        routes.append(_volume_route)
    if scene.bond == 0.0 and LIGHTER * scene.volume >= LIGHTER_MIN:
        routes.append(_lighter_route)
    if scene.bond > 0.0:
        routes.append(_bond_route)
    lo, hi = COMFORTABLE_ANGLES
    if not lo <= scene.contact_angle <= hi:
        routes.append(_angle_route)
    return routes


def _volume_start(scene):
    return _start_volume(scene.bond)


def _start_volume(bond):
    """Where the volume route and the branch ends start: as clam3d.detachment's pendant
    branch, DETACH_START x 4 pi / Bo, at most DETACH_START_MAX."""
    return min(DETACH_START * 4.0 * math.pi / bond, DETACH_START_MAX)


def _volume_route(scene, run):
    """From a lighter drop (DETACH_START x 4 pi / Bo) in volume: where that branch ends is
    cached; the scene lies beyond the end, or the branch is followed up to it."""
    end = _volume_end(scene.shape, scene.contact_angle, scene.bond, run.left)
    past = _past_end(scene, end, "volume")
    if past is not None:
        return past
    return _follow_route(scene, "volume", _volume_start(scene), run, end)


def _lighter_route(scene, run):
    """Without gravity, from a drop LIGHTER times the scene's volume (the scene's size is what
    a cold start finds hard: at theta 90 deg the clamshell of V_R 300 converges from its
    start in 1 s, that of V_R 3000 does not)."""
    return _follow_route(scene, "volume", LIGHTER * scene.volume, run)


def _bond_route(scene, run):
    """From a nearly weightless drop in Bo: BOND_START x Bo, and where that fails, BOND_RETRY
    x Bo. Measured: the sagged barrel of V_R 300 at theta 5 deg, Bo 0.1 has its start at
    Bo 0.005 flattened onto the fiber at the contact line, while from 0.0005 it converges and
    the branch goes on to 0.013; the barrel of V_R 5 there stops converging at Bo 0.0053 from
    0.005, while from 0.0005 its branch reaches 0.0076 and its contact lines meet on top
    before 0.0082 (it turns into a clamshell)."""
    tried = []
    for fraction in (br.BOND_START, BOND_RETRY):
        answer = _follow_route(scene, "bond", fraction * scene.bond, run)
        if answer.kind != "failed" or run.left <= 0.0:
            return answer
        tried.append(answer.text)
    return replace(answer, text="; ".join(tried))


def _angle_route(scene, run):
    lo, hi = COMFORTABLE_ANGLES
    return _follow_route(scene, "contact_angle", min(max(scene.contact_angle, lo), hi), run)


def _follow_route(scene, parameter, origin, run, known_end=None,
                  why="the direct solve did not converge"):
    """Follow the branch from ``scene`` at ``origin`` of ``parameter`` to the scene's value.

    Returns an _Answer: "equilibrium" (reached and refined), "ends" (a fold located by
    clam3d.limits), "turned" (a topological change on the way), "failed".
    """
    target = br.value_of(scene, parameter)
    start_scene = br.with_value(scene, parameter, origin)
    label = f"continuation in {parameter} from {origin:.6g}"
    working = run.working(start_scene)
    start = solve_mesh(start_scene, edge_length=working, max_time=min(br.STATE_TIME, run.left))
    if not start.converged or start.morphology != scene.shape:
        return _Answer("failed", f"{label}: its start did not converge "
                       f"({_short(start.reason, 160)})")
    branch = br.follow(start_scene, parameter, target, start=start, edge_length=working,
                       max_time=run.left)
    states = len(branch.states)
    unstable = False
    while branch.end == "lost stability":
        # the branch goes on, unstable: follow it from the first state past the crossing
        value = branch.bracket[1]
        branch = br.follow(br.with_value(scene, parameter, value), parameter, target,
                           start=branch.failed_state, edge_length=working, max_time=run.left)
        states += len(branch.states)
        unstable = True
        label += f" (lost stability at {value:.6g}, followed on unstable)"
    if branch.end == "reached":
        return _refined(scene, branch, run, f"{label} ({states} states)", why)
    if branch.end == "topological change":
        past = branch.failed_state
        return _Answer("turned", f"the {scene.shape}'s branch ({label}) ends in a topological "
                       f"change: {branch.reason}", eq=past, side=_side_of(scene, past),
                       events=(f"{label}: {branch.reason}",))
    if branch.end == "fold":
        end = known_end if known_end is not None else _cached_limit(
            scene.shape, scene.contact_angle, scene.bond, scene.volume, parameter, origin,
            run.left)
        past = _past_end(scene, end, parameter)
        if past is None and unstable:
            past = _past_unstable_fold(scene, end, branch, parameter)
        if past is not None:
            return past
        return _Answer("failed", f"{label}: {branch.reason}; located, the end ("
                       f"{_end_words(end, parameter)}) does not lie clearly before the scene")
    drained = _drained(scene, branch, label)
    seen = _trend(scene, branch, label, drained)
    if seen is not None:
        return seen
    return _Answer("failed", f"{label}: {branch.reason}", trend=drained)


def _trend(scene, branch, label, drained):
    """For a heavy drop (Bo V_R > HEAVY_FACTOR x 4 pi), what its barrel's branch that stopped
    short shows (clam3d.trend): ``drained`` (_drained of that branch) when its upper film
    drains away before the scene (the clamshell then placed below the fiber), "unstable" when
    it is unstable all along; else None (a light drop's draining film: _one_shape)."""
    if scene.bond * scene.volume <= HEAVY_FACTOR * 4.0 * math.pi:
        return None
    if drained is not None:
        return drained
    unstable = tr.unstable_throughout(scene, branch)
    if unstable is not None:
        return _Answer("unstable", f"{label}: {unstable.text}", eq=unstable.last,
                       events=(f"{label}: {unstable.text}",))
    return None


def _drained(scene, branch, label):
    """A "turned" answer when the barrel's branch that stopped short thins its upper film away
    before the scene (clam3d.trend.film_drains), else None. For a light drop it is kept
    beside the failed route and taken only when every route failed (_one_shape), so that a
    route that reaches the barrel still answers. Measured: V_R 5, theta 5 deg, the barrel
    followed in Bo at h = 0.058 thins its film over the top from 0.186 at Bo 0.006 to 0.077
    at 0.0191, where its corrector fails (contact line crept), while at Bo 0.1 the clamshell
    converges, stable; that barrel had read "became clamshell" only through a contact line
    that crossed itself on the mesh (before clam3d.mesh.SLIVER_SLOPE)."""
    film = tr.film_drains(scene, branch)
    if film is None:
        return None
    return _Answer("turned", f"{label}: {film.text}", eq=film.last,
                   side=tuple(gravity_side(scene)), events=(f"{label}: {film.text}",))


def _stable_barrel(scene, eq, run):
    """``eq``, or a stable barrel of the same scene from the branch of larger drops when ``eq``
    is an unstable barrel under gravity across the fiber below DESCENT_START x the weightless
    roll-up volume (see DESCENT_START). The stable one is returned with the unstable one in
    its reason; where the branch does not reach the scene stable, ``eq`` with what it did."""
    # gravity along the fiber never gets here (_followable), so Bo > 0 is gravity across it
    if scene.shape != "barrel" or eq.morphology != "barrel" or eq.stable is not False or \
            scene.bond <= 0.0 or run.left <= 0.0:
        return eq
    try:
        rollup = barrel.rollup_volume(scene.contact_angle)
    except ValueError:   # theta >= 90 deg (no weightless barrel is stable) or theta ~ 0
        return eq
    origin = DESCENT_START * rollup
    if not DESCENT_FLOOR * rollup <= scene.volume < origin or \
            scene.bond * origin > DESCENT_MAX_WEIGHT:
        return eq
    found = (f"the barrel found first is unstable (lowest eigenvalue "
             f"{min(eq.eigenvalues):.3g}, energy {eq.energy:.6g}, liquid centroid at "
             f"z = {eq.centroid[2]:.3g})")
    sub = _Run(run.accuracy, run.options, run.asked,
               min(run.deadline, time.perf_counter() + DESCENT_TIME))
    answer = _follow_route(scene, "volume", origin, sub,
                           why=f"{found}; a stable barrel, sagged, lies on the branch of "
                           "larger drops")
    if answer.kind == "equilibrium" and answer.eq.stable:
        stable = answer.eq
        return replace(stable, events=eq.events + stable.events + (found,))
    what = (f"refined, unstable too (lowest eigenvalue {min(answer.eq.eigenvalues):.3g})"
            if answer.kind == "equilibrium" else answer.text)
    note = (f"the branch of larger drops (continuation in volume from {origin:.6g}) gives no "
            f"stable barrel here: {_short(what, 200)}")
    return replace(eq, reason=f"{eq.reason}; {note}", events=eq.events + (note,))


def _refined(scene, branch, run, label, why):
    """The branch's last state (at the scene) refined to the accuracy asked for; ``why`` the
    branch was followed, for the reason."""
    opts = {k: v for k, v in run.options.items() if k not in ("side", "refinements", "upkeep")}
    opts["max_time"] = min(opts.get("max_time", MAX_TIME), max(run.left, br.STATE_TIME))
    if opts.get("edge_length") is not None:
        opts["edge_length"] = branch.sizing
    # upkeep 0: the branch's mesh is converged and healthy, and the upkeep rounds of a cold
    # start undo that (a sagged barrel at V_R 13, theta 15 deg, Bo 0.0218: from residual 1e-8
    # to a stall at 67 with them, converged to accuracy 1e-3 in 9 s without)
    eq = solve_mesh(scene, accuracy=run.accuracy, initial=branch.last_mesh, upkeep=0, **opts)
    note = f"reached by {label}"
    if eq.converged:
        return _Answer("equilibrium", note, eq=replace(
            eq, reason=f"{why}; {note}: {eq.reason}",
            events=eq.events + (note,)))
    turned = _topological(eq)
    if turned:
        return _Answer("turned", f"{note}, then refined: " + "; ".join(turned), eq=eq,
                       side=_side_of(scene, eq), events=eq.events)
    return _Answer("failed", f"{note}, but refining it did not converge ({_short(eq.reason)})")


# --- branch ends ---------------------------------------------------------------------------


def _heavy_end(scene, run):
    """For a drop far heavier than the force-balance scale: the answer from its branch's end
    when the scene lies beyond it, else None (solve it directly)."""
    if scene.bond <= 0.0 or scene.bond * scene.volume <= HEAVY_FACTOR * 4.0 * math.pi:
        return None
    if scene.volume <= _volume_start(scene):
        return None
    end = _volume_end(scene.shape, scene.contact_angle, scene.bond, run.left)
    past = _past_end(scene, end, "volume")
    if past is None and end is not None and end.kind == "failed":
        label = f"its branch in volume from {_volume_start(scene):.6g}"
        past = _trend(scene, end.branch, label, _drained(scene, end.branch, label))
    if past is None:
        return None
    return replace(past, text=f"Bo V_R = {scene.bond * scene.volume:.4g} is more than "
                              f"{HEAVY_FACTOR:g} x 4 pi: checked against the branch's end "
                              f"first; {past.text}")


def _volume_end(shape, contact_angle, bond, budget):
    """Where the branch of ``shape`` started at _start_volume ends as V_R grows: for a
    clamshell clam3d.detachment_volume (the pendant drop's fold, through the sagging barrel
    where the clamshell closes round the fiber), for a barrel clam3d.limits; within
    ``budget`` [s] (at most FALLBACK_TIME), cached (_cached_end)."""
    start = _start_volume(bond)
    if shape != "clamshell":
        return _cached_limit(shape, contact_angle, bond, start, "volume", start, budget)
    return _cached_end(("detachment", contact_angle, bond), budget,
                       lambda seconds: detachment_volume(contact_angle, bond,
                                                         tolerance=END_TOLERANCE,
                                                         max_time=seconds))


def _cached_limit(shape, contact_angle, bond, volume, parameter, origin, budget):
    """clam3d.limits of the branch started at ``origin`` of ``parameter`` (the other values
    those of the scene), towards the scene's value, within ``budget`` [s]; None where limit
    refuses; cached (_cached_end)."""
    from .scene import Scene

    scene = Scene(volume, contact_angle, bond=bond, shape=shape)
    start = br.with_value(scene, parameter, origin)
    direction = 1 if br.value_of(scene, parameter) >= origin else -1
    return _cached_end(("limit", shape, start.volume, contact_angle, bond, parameter,
                        direction), budget,
                       lambda seconds: limit(start, parameter, direction,
                                             tolerance=END_TOLERANCE, max_time=seconds))


#: The branch ends computed in this process: key -> (end, the budget it had [s]). An end
#: does not depend on the scene that asked for it, so every scene of the same (shape,
#: contact angle, Bond number) shares it; it costs 1 to 15 minutes.
_ENDS = {}
#: An end that took at least this fraction of its budget may have been cut short by it.
BUDGET_USED = 0.9


def _cached_end(key, budget, compute):
    """The end for ``key``: the cached one when it had at least ``budget`` or finished well
    within its own (so more time would not change it), else compute(seconds) with seconds =
    min(budget, FALLBACK_TIME), kept for the next scene; None where compute refuses the
    scene (ValueError)."""
    seconds = min(max(budget, 0.0), FALLBACK_TIME)
    hit = _ENDS.get(key)
    if hit is not None:
        end, had = hit
        if had >= seconds or end is None or end.wall_time < BUDGET_USED * had:
            return end
    try:
        end = compute(seconds)
    except ValueError:
        end = None
    _ENDS[key] = (end, seconds)
    return end


def _past_end(scene, end, parameter):
    """An "ends" or "turned" _Answer when ``scene`` lies clearly beyond the located ``end``
    of its branch, else None."""
    if end is None or end.kind not in ("fold", "topological change") or \
            not math.isfinite(end.value):
        return None
    value = br.value_of(scene, parameter)
    d = end.direction
    if not (_beyond_end(value, end) and d * value > d * _last_found(end)):
        return None
    words = _end_words(end, parameter)
    if end.kind == "fold":
        return _Answer("ends", f"the {BRANCH_NAME[scene.shape]} branch folds at {words}, "
                       f"{'below' if end.direction > 0 else 'above'} this drop's "
                       f"{_symbol(parameter)} = {value:.6g}", limit=end, last=end.last,
                       events=(f"branch end: {end.reason}",))
    past = end.branch.failed_state if end.branch is not None else None
    return _Answer("turned", f"the {BRANCH_NAME[scene.shape]} branch turns into the other "
                   f"shape at {words}, {'below' if end.direction > 0 else 'above'} this "
                   f"drop's {_symbol(parameter)} = {value:.6g}", eq=past,
                   side=_side_of(scene, past), limit=end, last=end.last,
                   events=(f"branch end: {end.reason}",))


def _beyond_end(value, end):
    """``value`` lies past the located ``end`` by more than END_MARGIN times its uncertainty;
    for an end located at one resolution only (its uncertainty NaN: the finer level was not
    located, clam3d.limits._finer), by more than UNLOCATED_MARGIN of its value."""
    if math.isfinite(end.uncertainty):
        margin = END_MARGIN * end.uncertainty
    else:
        margin = UNLOCATED_MARGIN * abs(end.value)
    return end.direction * value > end.direction * end.value + margin


def _last_found(end):
    """The farthest parameter value at which an equilibrium was found before ``end`` at its
    finest resolution (the good side of that level's bracket): a coarser branch goes further
    (a pendant fold at theta 90 deg, Bo 0.1: 38.92 at h = 0.52, 38.03 at h = 0.13, located at
    37.97 +- 0.06), and a state found there only is the coarse mesh's."""
    if end.resolutions:
        return end.resolutions[-1]["bracket"][0]
    if end.branch is not None and end.branch.values:
        return end.branch.values[-1]
    return end.value


def _past_unstable_fold(scene, end, branch, parameter):
    """An "ends" _Answer when the located end is a loss of stability, the branch followed past
    it on its unstable part folds too (``branch``, at one resolution), and ``scene`` lies
    clearly beyond both: no state of this shape's branch, stable or not, reaches the scene.
    The fold, seen at the working resolution only, must lie more than UNLOCATED_MARGIN
    (relative) before the scene; else None."""
    if end is None or end.kind != "lost stability" or not math.isfinite(end.value) or \
            branch.end != "fold" or not branch.values:
        return None
    value = br.value_of(scene, parameter)
    d = end.direction
    fold = branch.values[-1]
    if not (_beyond_end(value, end) and d * (value - fold) > UNLOCATED_MARGIN * abs(fold)):
        return None
    side = "below" if d > 0 else "above"
    return _Answer("ends", f"the {BRANCH_NAME[scene.shape]} branch loses stability at "
                   f"{_end_words(end, parameter)} and, followed on its unstable part, folds "
                   f"near {_symbol(parameter)} = {fold:.6g} (one resolution, "
                   f"h = {branch.sizing.h:.3g}), both {side} this drop's {_symbol(parameter)} "
                   f"= {value:.6g}", limit=end, last=end.last,
                   events=(f"branch end: {end.reason}", f"unstable part: {branch.reason}"))


def _symbol(parameter):
    return br.SYMBOLS[parameter]


def _end_words(end, parameter):
    unit = " deg" if parameter == "contact_angle" else ""
    if end is None:
        return "not located"
    if math.isfinite(end.uncertainty):
        spread = f"+- {end.uncertainty:.2g}{unit}"
    else:  # a finer level not located (clam3d.limits._finer_end): no uncertainty to give
        spread = "one resolution, no uncertainty"
    return f"{_symbol(parameter)} = {end.value:.6g}{unit} ({spread}, clam3d.limits: {end.kind})"


# --- the answer ------------------------------------------------------------------------------


def _combine(scene, first, other):
    """The answer when the shape asked for did not hold: what the other shape does."""
    shape, twin = scene.shape, _other(scene.shape)
    if other.kind == "equilibrium" and other.eq.stable is False:
        # an unstable equilibrium of the other shape is not where the drop goes
        other = _Answer("unstable", f"the {twin} found is unstable (lowest eigenvalue "
                        f"{min(other.eq.eigenvalues):.3g})", eq=other.eq, events=other.events)
    if other.kind == "equilibrium" and first.kind == "failed":
        # not finding the shape asked for does not show that it does not exist: a failure,
        # with what the other shape does
        eq = other.eq
        return _failed(scene, _Answer(
            "failed", f"the {shape} was not found (neither its direct solve nor a "
            f"continuation reached this scene): {first.text}; a stable {twin} holds the drop "
            f"here (energy {eq.energy:.6g} +- {eq.energy_error:.2g}; solve the scene with "
            f"shape={twin!r} for it)", eq=first.eq, events=first.events + other.events))
    if other.kind == "equilibrium":
        eq = other.eq
        if first.kind == "turned":
            lead = f"the {shape} {_verb(shape)} into this {twin}"
        elif first.kind == "unstable":
            lead = f"the {shape} is unstable here, the drop is this {twin}"
        else:
            lead = f"the {shape} does not exist here, the drop is this {twin}"
        return replace(eq, outcome=f"became {twin}", scene=scene,
                       reason=f"{lead}: {first.text}; the {twin}: {eq.reason}",
                       events=first.events + other.events)
    ends = [a for a in (first, other) if a.kind == "ends"]
    if ends and scene.bond > 0.0 and (other.kind != "failed" or _folds_before(scene, first)):
        return _no_equilibrium(scene, first, other, ends[0])
    if first.kind == "turned" and other.kind in ("turned", "unstable"):
        text = (f"neither shape holds: {first.text}, and the {twin} placed where the liquid "
                f"went turned back ({other.text}); both are unstable here, and no "
                "equilibrium of either was found")
    else:
        text = f"{first.text}; the {twin}: {other.text}"
    base = first.eq if first.eq is not None else other.eq
    return _failed(scene, _Answer("failed", text, eq=base, events=first.events + other.events))


def _folds_before(scene, answer):
    """True when ``answer`` is the pendant clamshell's branch folding before the scene (a
    located fold, not a loss of stability): past that fold no pendant state exists, and the
    drop falls off the fiber (it detaches, DESIGN.md section 4) whatever the barrel does, so
    the answer does not wait on the barrel's solve. A branch that only loses stability
    leaves the drop free to go elsewhere, and so does a barrel's fold: past it the barrel
    turns into a clamshell, which a light drop does not fall off (theta 5 deg, Bo 0.1,
    V_R 5: the barrel's branch in Bo folds at 0.0195, the clamshell there converges,
    stable); those answers need the other shape."""
    return (scene.shape == "clamshell" and answer.kind == "ends"
            and getattr(answer.limit, "kind", None) == "fold")


def _no_equilibrium(scene, first, other, end):
    """No equilibrium: the drop falls off. NaN geometry, the located end in ``reason``."""
    nan = math.nan
    twin = _other(scene.shape)
    parts = [first.text, f"the {twin}: {other.text}" if other.kind != "failed" else
             f"the {twin} (another state of this drop, not what the falling {scene.shape} "
             f"becomes) was not resolved: {other.text}"]
    reason = "no equilibrium: " + "; ".join(parts)
    lim = end.limit
    return Equilibrium(
        energy=nan, pressure=nan, volume=scene.volume, area_lv=nan, area_sl=nan, length=nan,
        thickness=nan, morphology="none", converged=True, residual=0.0, iterations=0,
        wall_time=0.0, method="mesh", reason=reason, scene=scene, outcome="no equilibrium",
        events=first.events + other.events, last_state=end.last,
        estimates=Estimates(energy_error=0.0, method=(
            f"no static state: the branch's end located at two resolutions (clam3d.limits), "
            f"{lim.value:.6g} +- {lim.uncertainty:.2g}" if lim is not None else
            "no static state")))


def _failed(scene, answer):
    eq = answer.eq
    return replace(eq, outcome="failed", converged=False, scene=scene,
                   reason=f"failed: {answer.text}", events=answer.events)


def _timed(eq, t0):
    return replace(eq, wall_time=time.perf_counter() - t0)
