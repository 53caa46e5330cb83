"""Following a branch of equilibria in one parameter: volume, contact angle or Bond number.

``follow(scene, parameter, to)`` solves the scene, then steps the parameter towards ``to``.
Each state starts from the last converged mesh moved along the branch's tangent (the
linearised equilibrium equations, :func:`tangent`), is converged at the branch's working
resolution, and gets its lowest eigenvalues. Steps grow when a state converges easily and
halve when it does not. Every state is checked: same morphology and contact loops as the
start, no topological event (a barrel's surface reaching the fiber, a clamshell's contact
line closing round it), the sign of the lowest eigenvalue. The branch ends (DESIGN.md
section 4) by

- "reached": the parameter got to ``to``;
- "lost stability": the lowest eigenvalue crossed zero between two converged states;
- "fold": no equilibrium beyond the last state (the corrector fails however small the step,
  and the lowest eigenvalue falls towards zero);
- "topological change": the shape turned into another between two states;
- "failed": a numerical failure, said as such.

clam3d.limits locates the end to a tolerance; this module only brackets it.
"""

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .energy import Energy
from .locate import fold_from_eigenvalues
from .measure import upper_film
from .mesh import Mesh
from .meshsolve import gravity_side, solve_mesh
from .newton import MAX_STALLS, displace, factor, frame, reduced_gradient, reduced_hessian
from .scene import Scene
from .stability import stability_frame

PARAMETERS = ("volume", "contact_angle", "bond")
#: Each parameter's symbol in the reasons.
SYMBOLS = {"volume": "V_R", "contact_angle": "theta", "bond": "Bo"}
ENDS = ("reached", "lost stability", "fold", "topological change", "failed")

#: Default first step, as a fraction of the parameter's value (volume, bond) or in degrees.
FIRST_STEP = {"volume": 0.1, "contact_angle": 2.0, "bond": 0.2}
#: Volume and Bond number are stepped in proportion to their value: relative steps.
RELATIVE = {"volume": True, "contact_angle": False, "bond": True}
#: Step control: grow after an easy state (at most EASY_STEPS Newton or chord steps), halve
#: after a failure, stop below MIN_STEP_FRACTION of the first step.
GROW = 1.5
EASY_STEPS = 6
MIN_STEP_FRACTION = 1.0 / 64.0
#: The predictor moves no vertex by more than this many local edge lengths; a longer tangent
#: step is shortened (near a fold the tangent grows without bound). Farther, a free vertex next
#: to the contact line can land inside the fiber (measured: 0.56 h gave a residual of 1e3).
PREDICTOR_CAP = 0.5
PREDICTOR_HALVINGS = 10
#: An eigenvalue below -STABILITY_TOL [gamma / r^2] counts as negative (clam3d.stability).
STABILITY_TOL = 1e-3
#: States whose meshes a branch keeps at its end (Branch.tail).
TAIL_MESHES = 8
#: Newton steps allowed a corrector: a warm start converges in 3 to 10; one that has not
#: by then is past an end (near a fold a failing corrector otherwise runs ~55 steps).
STATE_NEWTON_STEPS = 25
#: Stalled Newton rounds a corrector may recover from by mesh upkeep: none. A warm start
#: whose Newton round stalls is past an end (no equilibrium near the predicted state): at
#: (40 deg, Bo 0.0218) all 20 failing correctors of a detachment point stalled in their first
#: round and then spent 500 Newton steps (30.8 of its 48.6 s) in upkeep and further rounds,
#: while none of the 36 converged ones had stalled. The step is halved instead, and the
#: smallest step is tried once more with every recovery (_Walk.patient) before the branch
#: ends: at (80 deg, Bo 0.0044) without that last try the pendant branch failed early and the
#: point fell back on the barrel route (V_R 6258, not converged; the fold is at 2003). Not below
#: EVERY_STATE_BELOW (corrector_stalls), where the liquid's wedge is thin and upkeep is what
#: lets a stalled corrector go on: at (5 deg, Bo 0.1) with no stalls the h = 0.26 branch ended
#: at V_R 87.5 (contact line crept) where with them it reaches the fold at 111.
STATE_STALLS = 0
#: The same for a pressure-controlled state past a fold (pressure_states): all of
#: clam3d.newton's MAX_STALLS. They are the evidence of a fold, and with one the fold at
#: (50 deg, Bo 0.0218) went unconfirmed at h = 0.4 and (20 deg, 0.0044) at h = 0.8, for a
#: saving of a few seconds a point.
PRESSURE_STALLS = MAX_STALLS
#: Wall-time budget of one corrector solve [s].
STATE_TIME = 120.0
#: KKT residual of the states [gamma / r]: energies move by O(residual^2), eigenvalues by
#: O(residual), both far below their discretisation errors at 1e-8.
STATE_TOL = 1e-8
#: Mesh upkeep on every UPKEEP_EVERY-th state, never on a retry after a failed corrector
#: (Walk.step): warm starts converge in a few Newton steps on the mesh they come with, and
#: upkeep on every state would double that.
UPKEEP_EVERY = 4
#: Parameters whose branches try a step again without upkeep when its solve with upkeep
#: failed, before halving it. Measured: theta 30 deg, Bo 0.001, the pendant branch at steps
#: of 0.27 % ended at V_R 8366 ("contact line crept") on its first failure, a solve with
#: upkeep; the same step without it converges in 11 Newton steps. Not in Bo: the short
#: continuation of start_state then reaches the sagged barrel at theta 15 deg, Bo 0.0218,
#: V_R 13 on a mesh whose refinement stalls, and clam3d.solve said "became clamshell" for a
#: stable barrel (tests/test_robustness.py); halving there keeps the path it had.
RETRY_WITHOUT_UPKEEP = ("volume",)
#: Below this contact angle [deg] (or above 180 deg less it) every state is upkept, retries
#: included, and no step is taken without upkeep: the liquid's wedge at the contact line is
#: thin (its first row of vertices ~h tan(theta) off the fiber), and a mesh left unkept for a
#: few states stiffens the surface. Measured: theta 5 deg, Bo 0.1, the pendant clamshell at
#: h = 0.26 from V_R 50, upkept every 4th state: the lowest eigenvalue 0.346 at V_R 60.0
#: (three states after an upkeep), 0.184 at 63.3 (just upkept); from V_R 110.5 on the upkeep
#: failed at every 4th state, each step was taken again without it, and on the one mesh kept
#: from V_R 107.7 the lowest eigenvalue rose from 0.095 to 0.558 at 124.65 (a face there of
#: quality 2e-4), where the same states upkept and converged again at their own volume had it
#: at 0.063 (110.46) and failed from 111.5 on. Upkept every state the lowest eigenvalue falls
#: smoothly (0.216 at 60.0, 0.086 at 107.3, 0.062 at 111.0).
EVERY_STATE_BELOW = 13.0
#: |component| of the (unit) gravity direction along the fiber below which it counts as zero.
AXIS_TOL = 1e-9
#: A start under gravity that does not converge directly is reached by continuation in Bo
#: from this fraction of its Bond number (start_state). Measured: a barrel at V_R 13,
#: theta 15 deg, Bo 0.0218 sags until its upper film is 0.15 thick; started from the
#: weightless barrel it stalls at every level (residual 16 to 248), while the Bo branch from
#: 0.05 Bo reaches it in 8 to 10 states (4 to 15 s).
BOND_START = 0.05


@dataclass(frozen=True)
class Branch:
    """A branch of equilibria followed in one parameter.

    Attributes
    ----------
    scene : clam3d.Scene
        The start.
    parameter : str
        "volume" [r^3], "contact_angle" [deg] or "bond" [-].
    values : tuple of float
        The parameter at each state.
    states : tuple of clam3d.Equilibrium
        The converged states, in order (their meshes dropped unless keep_meshes).
    end : str
        How the branch ended (ENDS).
    reason : str
        The end in words.
    bracket : (float, float) or None
        (last parameter value on the branch, first value past its end) for every end but
        "reached"; the end lies between them.
    sizing : clam3d.mesh.Sizing
        The working resolution.
    solves : int
        Corrector solves, failed ones included.
    wall_time : float [s]
    last_mesh : clam3d.mesh.Mesh or None
        The last converged state's mesh (always kept: the start of further work on the end).
    tail : tuple of (float, clam3d.Equilibrium, clam3d.mesh.Mesh)
        The last TAIL_MESHES states with their meshes (to restart near the end at another
        resolution).
    failed_state : clam3d.Equilibrium or None
        The first state past the end when it was a solve that converged to something else
        (a topological change, a sign change of the lowest eigenvalue).
    films : tuple of float
        A barrel's film over the top of the fiber (against gravity, +z without it) at each
        state [r] (clam3d.measure.upper_film); NaN for a clamshell. A sagging barrel drains
        it before it turns into a clamshell hanging below the fiber (clam3d.trend).
    """

    scene: Scene
    parameter: str
    values: tuple
    states: tuple
    end: str
    reason: str
    bracket: tuple = None
    sizing: object = None
    solves: int = 0
    wall_time: float = 0.0
    last_mesh: Mesh = field(default=None, repr=False)
    failed_state: object = field(default=None, repr=False)
    tail: tuple = field(default=(), repr=False)
    films: tuple = ()

    def to_frame(self):
        """One row per state: parameter, energy and its error, pressure, wetted length,
        thickness, lowest eigenvalue, morphology, stable, converged (pandas.DataFrame)."""
        import pandas as pd

        unit = {"volume": "r^3", "contact_angle": "deg", "bond": "-"}[self.parameter]
        rows = []
        films = self.films if len(self.films) == len(self.states) else \
            (math.nan,) * len(self.states)
        for value, eq, film in zip(self.values, self.states, films):
            rows.append({
                f"{self.parameter} [{unit}]": value,
                "energy [gamma r^2]": eq.energy, "energy_error [gamma r^2]": eq.energy_error,
                "pressure [gamma/r]": eq.pressure, "length [r]": eq.length,
                "thickness [r]": eq.thickness,
                "lowest eigenvalue [gamma/r^2]": eq.eigenvalues[0] if eq.eigenvalues else
                math.nan,
                "upper film [r]": film,
                "morphology": eq.morphology, "stable": eq.stable, "converged": eq.converged,
            })
        frame = pd.DataFrame(rows)
        frame.attrs.update(end=self.end, reason=self.reason, bracket=self.bracket)
        return frame


def check_parameter(scene, parameter):
    """ValueError unless ``parameter`` is one the scene can vary along a branch."""
    if parameter not in PARAMETERS:
        raise ValueError(f"parameter must be one of {PARAMETERS}, got {parameter!r}")
    if scene.shape not in ("barrel", "clamshell"):
        raise ValueError("follow a branch of one shape: scene.shape must be 'barrel' or "
                         f"'clamshell', got {scene.shape!r}")
    if abs(scene.gravity[0]) > AXIS_TOL and (scene.bond > 0.0 or parameter == "bond"):
        raise ValueError("gravity has a component along the fiber: with a single contact "
                         "angle the drop slides, there is no branch to follow (branches are "
                         "followed on horizontal fibers)")
    if scene.has_hysteresis:
        raise ValueError("branches are followed with a single contact angle; the scene has "
                         "advancing and receding angles")


def value_of(scene, parameter):
    return float(getattr(scene, parameter))


def with_value(scene, parameter, value):
    """The scene with the parameter set (ValueError naming it when out of range)."""
    return replace(scene, **{parameter: float(value)})


def tangent(mesh, energy, pressure, parameter, contact_angle):
    """The branch's tangent at a converged state: (dt, dp) per unit of the parameter.

    Linearising g(t, p; lambda) = 0 and V(t) = V0(lambda) at the state (t = 0):

        H dt - b dp = -dg/dlambda,   b . dt = dV0/dlambda,

    with H, b, g the minimiser's reduced Hessian, volume gradient and gradient in its frame
    (clam3d.newton; at a discrete equilibrium g vanishes in that frame, so the predictor is
    second order), held orthogonal to the symmetry modes. The displacement is returned in
    the stability frame (clam3d.stability.stability_frame), which moves every vertex by the
    same normal displacement but carries the free ones tangentially with the sliding
    contact line. The gradient is linear in cos(theta) and in Bo, so dg/dlambda is exact
    from two gradient evaluations: g(w = 1) - g(w = 0) times -sin(theta) [per radian] for the
    contact angle, g(Bo = 1) - g(Bo = 0) for the Bond number; the volume moves only V0.

    Returns
    -------
    dt : (n,) float64
        Displacement of each vertex along its stability-frame direction per unit parameter
        (per degree for the contact angle).
    dp : float
        Pressure change per unit parameter [gamma / r].
    frame : tuple
        (dirs, conormal) to apply dt with clam3d.newton.displace.
    """
    dirs, conormal, areas = frame(mesh)
    g, b, grad3 = reduced_gradient(mesh, energy, pressure, dirs, conormal)
    lu = factor(reduced_hessian(mesh, energy, pressure, dirs, conormal, grad3))
    dv = 0.0
    if parameter == "volume":
        dg = np.zeros_like(g)
        dv = 1.0
    elif parameter == "contact_angle":
        one = replace(energy, wetting=1.0)
        zero = replace(energy, wetting=0.0)
        dw = reduced_gradient(mesh, one, pressure, dirs, conormal)[0] - \
            reduced_gradient(mesh, zero, pressure, dirs, conormal)[0]
        dg = dw * (-math.sin(math.radians(contact_angle))) * (math.pi / 180.0)
    else:
        one = replace(energy, bond=1.0)
        zero = replace(energy, bond=0.0)
        dg = reduced_gradient(mesh, one, pressure, dirs, conormal)[0] - \
            reduced_gradient(mesh, zero, pressure, dirs, conormal)[0]
    # The symmetries (translation along the fiber; rotation about it at Bo = 0) make H nearly
    # singular along their images; a tangent with a component there is a large normal motion
    # that is no rigid motion at all, so the tangent is held orthogonal to them.
    sym = _symmetry_images(mesh, dirs, areas, energy)
    z = lu.solve(-dg)
    y = lu.solve(b)
    w = np.column_stack([lu.solve(c) for c in sym.T]) if sym.shape[1] else np.zeros((len(g), 0))
    # unknowns (dp, mu): b.(z + y dp - w mu) = dv, S^T (z + y dp - w mu) = 0
    k = sym.shape[1]
    a = np.empty((1 + k, 1 + k))
    rhs = np.empty(1 + k)
    rows = np.column_stack([b, sym])
    a[:, 0] = rows.T @ y
    a[:, 1:] = -(rows.T @ w)
    rhs[0] = dv - b @ z
    rhs[1:] = -(sym.T @ z)
    sol = np.linalg.solve(a, rhs)
    dp, mu = sol[0], sol[1:]
    dt = z + y * dp - w @ mu
    # Applied in the stability frame, which carries the free vertices tangentially with the
    # sliding contact line: the same normal displacement (a contact vertex's path motion t is
    # t lift of normal displacement there), but a shrinking drop's first row of triangles
    # moves with its contact line instead of being squashed against it (the minimiser's
    # normal-only motion squashed it within 3 steps of 5 % in volume).
    sdirs, sconormal, _, lift, _ = stability_frame(mesh)
    return dt * lift, float(dp), (sdirs, sconormal)


def _symmetry_images(mesh, dirs, areas, energy):
    """Area-weighted images (n, k) of the rigid motions that are symmetries of the scene in the
    minimiser's frame: translation along x always (gravity across the fiber keeps it), and
    rotation about x when Bo = 0, each dropped where it barely moves the surface normally."""
    v = mesh.vertices
    motions = [np.tile([1.0, 0.0, 0.0], (len(v), 1))]
    if energy.bond == 0.0:
        motions.append(np.column_stack([np.zeros(len(v)), -v[:, 2], v[:, 1]]))
    cols = []
    for u in motions:
        s = np.einsum("ij,ij->i", dirs, u)
        if np.sqrt(s @ (areas * s) / areas.sum()) > 0.02:
            cols.append(areas * s)
    return np.column_stack(cols) if cols else np.zeros((len(v), 0))


def predict(eq, mesh, energy, parameter, delta, sizing):
    """The predicted start of the next state: ``mesh`` moved along the tangent by ``delta``
    of the parameter, shortened (halved) until no vertex moves more than PREDICTOR_CAP local
    edge lengths and no free vertex would enter the fiber (the one-sided constraint would
    project it onto the wall, a kink Newton takes many steps to undo). Returns (mesh, the
    delta actually taken)."""
    dt, _, (dirs, conormal) = tangent(mesh, energy, eq.pressure, parameter,
                                      eq.scene.contact_angle)
    move = np.max(np.abs(dt * delta) / sizing(mesh.vertices))
    if move > PREDICTOR_CAP:
        delta *= PREDICTOR_CAP / move
    free = ~mesh.on_fiber
    for _ in range(PREDICTOR_HALVINGS):
        guess = mesh.with_vertices(mesh.vertices + (dt * delta)[:, None] * dirs)
        rho = np.hypot(guess.vertices[free, 1], guess.vertices[free, 2])
        if rho.min(initial=np.inf) > 1.0:
            break
        delta *= 0.5
    return displace(mesh, dirs, conormal, dt * delta), delta


def energy_of(scene, contact_angles=None):
    angles = contact_angles or (scene.contact_angle,)
    wetting = (math.cos(math.radians(angles[0])) if len(set(angles)) == 1 else
               tuple(math.cos(math.radians(a)) for a in angles))
    return Energy(wetting=wetting, bond=scene.bond, gravity=scene.gravity)


def follow(scene, parameter, to, *, step=None, accuracy=1e-3, edge_length=None, start=None,
           keep_meshes=False, max_solves=80, max_time=1800.0, callback=None):
    """Follow the branch of ``scene``'s shape in ``parameter`` from its value towards ``to``.

    Parameters
    ----------
    scene : clam3d.Scene
        The start; its shape ("barrel" or "clamshell") is the branch followed.
    parameter : str
        "volume", "contact_angle" or "bond".
    to : float
        Where to stop if the branch goes on [the parameter's unit].
    step : float, optional
        First step: relative for volume and Bond number (default 0.1 and 0.2), in degrees
        for the contact angle (default 2).
    accuracy : float
        Relative energy accuracy of the start's solve; its finest level is the working
        resolution of the whole branch (ignored with ``edge_length``).
    edge_length : float or clam3d.mesh.Sizing, optional
        The working resolution [r].
    start : clam3d.Equilibrium, optional
        An already converged start (with its mesh) at the working resolution. Default:
        start_state (the direct solve, or under gravity the continuation in Bo when that
        stalls).
    keep_meshes : bool
        Keep every state's mesh (memory: ~100 bytes per triangle per state).
    max_solves : int
        Corrector solves allowed.
    max_time : float
        Wall-time budget [s]; the branch ends "failed" when it runs out.
    callback : callable, optional
        Called as callback(branch_so_far_values, state) after every converged state.

    Returns
    -------
    Branch

    Raises
    ------
    ValueError
        For a parameter the scene cannot vary, or ``to`` equal to the start.
    """
    t0 = time.perf_counter()
    check_parameter(scene, parameter)
    origin = value_of(scene, parameter)
    to = float(to)
    if not math.isfinite(to) or to == origin:
        raise ValueError(f"to must be a finite {parameter} different from the start's "
                         f"{origin:g}, got {to}")
    with_value(scene, parameter, to)  # ValueError naming the parameter when out of range
    first = FIRST_STEP[parameter] if step is None else float(step)
    if not first > 0.0:
        raise ValueError(f"step must be > 0, got {step}")
    if start is None:
        start = start_state(scene, edge_length=edge_length, accuracy=accuracy,
                            max_time=max_time)
    if not start.converged or start.morphology != scene.shape:
        return Branch(scene, parameter, (), (), "failed",
                      f"the start did not converge as a {scene.shape}: {start.reason}",
                      solves=1, wall_time=time.perf_counter() - t0)
    walk = _Walk(scene, parameter, to, first, keep_meshes, start)
    end = None
    while end is None:
        if walk.solves >= max_solves or time.perf_counter() - t0 > max_time:
            end = ("failed", (f"{BUDGET_EXHAUSTED} ({walk.solves} solves, "
                              f"{time.perf_counter() - t0:.0f} s) before {parameter} = {to:g}"),
                   (walk.value, walk.value), None)
            break
        end = walk.step(callback)
    kind, reason, bracket, failed_state = end
    return Branch(scene, parameter, tuple(walk.values), tuple(walk.states), kind, reason,
                  bracket, sizing=walk.sizing, solves=walk.solves,
                  wall_time=time.perf_counter() - t0, last_mesh=walk.mesh,
                  failed_state=failed_state, tail=tuple(walk.tail), films=tuple(walk.films))


#: How the reason of a branch that ran out of its solves or time begins (out_of_budget).
BUDGET_EXHAUSTED = "budget exhausted"


def out_of_budget(branch):
    """The branch ended "failed" because its solves or time ran out, not its corrector."""
    return branch.end == "failed" and branch.reason.startswith(BUDGET_EXHAUSTED)


def start_state(scene, *, edge_length=None, accuracy=1e-3, max_time=STATE_TIME):
    """A converged state of ``scene``'s shape to start a branch from: the direct solve (at
    ``edge_length`` if given, else to ``accuracy``), and when that does not converge under
    gravity, the branch in Bond number from BOND_START x Bo at the direct solve's resolution,
    whose last state is the scene. Returns the direct solve when neither converges (its
    reason then says that the continuation was tried)."""
    t0 = time.perf_counter()
    budget = min(STATE_TIME, max_time)
    direct = (solve_mesh(scene, edge_length=edge_length, max_time=budget)
              if edge_length is not None else
              solve_mesh(scene, accuracy=accuracy, max_time=budget))
    if (direct.converged and direct.morphology == scene.shape) or not scene.bond > 0.0:
        return direct
    h = edge_length if edge_length is not None else direct.solver.sizing
    light = with_value(scene, "bond", BOND_START * scene.bond)
    origin = solve_mesh(light, edge_length=h, max_time=budget)
    if not (origin.converged and origin.morphology == scene.shape):
        return replace(direct, reason=f"{direct.reason}; continuation in Bo not tried: its "
                                      f"start at Bo = {light.bond:.3g} did not converge")
    walk = follow(light, "bond", scene.bond, start=origin, max_time=max(
        0.0, max_time - (time.perf_counter() - t0)))
    if walk.end != "reached":
        return replace(direct, reason=f"{direct.reason}; continuation in Bo from "
                                      f"{light.bond:.3g} ended: {walk.reason[:200]}")
    last = walk.tail[-1][1]
    note = (f"started by continuation in Bo from {light.bond:.3g} ({len(walk.states)} "
            f"states): the direct solve did not converge")
    return replace(last, events=last.events + (note,), reason=f"{note}; {last.reason}")


class _Walk:
    """The state of a branch being followed: its states so far, the step size, the last mesh;
    ``step`` makes one predictor-corrector step."""

    def __init__(self, scene, parameter, to, first, keep_meshes, start):
        self.scene, self.parameter, self.to = scene, parameter, to
        self.first = self.size = first
        self.keep_meshes = keep_meshes
        self.direction = 1.0 if to > value_of(scene, parameter) else -1.0
        self.sizing = start.solver.sizing
        self.calibration = _calibration(start)
        self.mesh = Mesh.from_faces(start.vertices, start.faces)
        self.value = value_of(scene, parameter)
        self.current = start
        self.states, self.values = [_keep(start, keep_meshes)], [self.value]
        self.films = [film_of(scene, start)]
        self.tail = [(self.value, start, self.mesh)]
        self.solves, self.retrying = 1, False
        self.patient = False  # the last try of a step: its corrector recovers from stalls

    def step(self, callback=None):
        """One step; returns None to go on, or (end, reason, bracket, failed state)."""
        scene, parameter, value = self.scene, self.parameter, self.value
        delta = self.direction * (self.size * abs(value) if RELATIVE[parameter] else self.size)
        if self.direction * (value + delta - self.to) > 0.0:
            delta = self.to - value
        guess, taken = predict(self.current, self.mesh,
                               energy_of(with_value(scene, parameter, value)), parameter,
                               delta, self.sizing)
        target = value + taken
        # upkeep perturbs the mesh along every mode, the soft one near a fold too: only on
        # a branch moving at full steps, never on a retry (at small angles on every try)
        strict = self._every_state(target)
        upkeep = strict or (len(self.states) % UPKEEP_EVERY == 0 and not self.retrying)
        eq = _correct(with_value(scene, parameter, target), guess, self.sizing,
                      self.calibration, upkeep, patient=self.patient)
        self.solves += 1
        verdict = _judge(scene, self.current, eq)
        if verdict == "ok":
            self._accept(target, eq, callback)
            easy = eq.newton_steps + eq.chord_steps <= EASY_STEPS
            if easy and abs(taken) >= 0.999 * abs(delta):
                self.size *= GROW
            return ("reached", f"{parameter} reached {self.to:g}", None, None) \
                if target == self.to else None
        # an end that may be the corrector's, not the branch's, is tried at the smaller step
        # and taken only where it remains: a loss of stability that looks like a jump to
        # another state (_jumped), and any topological change, since a corrector past a fold
        # may land on another shape. Measured: theta 80 deg, Bo 0.0044, the pendant
        # clamshell at h = 0.8 stepped from V_R 2064.4 to 2114, past its fold (~2067), and
        # converged there on a drop whose contact line closed round the fiber; the
        # detachment, taking that for a closure, went on by the barrel route (V_R 6258, not
        # converged, where the fold is at 2003)
        doubtful = verdict == "topological change" or (verdict == "lost stability"
                                                       and self._jumped(eq))
        if doubtful and self._halve(taken):
            self.retrying = True
            return None
        if verdict in ("lost stability", "topological change"):
            return (verdict, _end_reason(verdict, parameter, value, target, eq),
                    (value, target), eq)
        self.retrying = True
        if upkeep and parameter in RETRY_WITHOUT_UPKEEP and not strict:
            # the upkeep, not the step, may be what failed: the same step again without it
            return None
        # the corrector failed
        if self._halve(taken):
            return None
        if not self.patient:
            # the smallest step once more, its corrector recovering from stalls (STATE_STALLS)
            self.patient = True
            return None
        end, bracket, k = _no_solution(self.states, self.values, parameter, value, target)
        reason = (f"no {scene.shape} converged beyond {parameter} = {value:.6g} "
                  f"(last try {target:.6g}: {eq.reason[:200]})")
        if end == "fold":
            which = "lowest" if k == 0 else f"{_ORDINALS[k]} lowest"
            reason = (f"fold: the branch turns back near {parameter} = {value:.6g}: no "
                      f"equilibrium beyond it, and the {which} eigenvalue falls to zero like "
                      f"the square root of the distance ({reason})")
        return end, reason, bracket, None

    def _every_state(self, value):
        """Whether a state at ``value`` of the parameter is upkept on every try
        (EVERY_STATE_BELOW)."""
        angle = value if self.parameter == "contact_angle" else self.scene.contact_angle
        return min(angle, 180.0 - angle) < EVERY_STATE_BELOW

    def _halve(self, taken):
        """Halve the step actually taken (the predictor may have shortened it already);
        False, the size unchanged, when that would go below MIN_STEP_FRACTION of the first."""
        size = 0.5 * min(self.size, abs(taken) / abs(self.value) if RELATIVE[self.parameter]
                         else abs(taken))
        if size < MIN_STEP_FRACTION * self.first:
            return False
        self.size = size
        return True

    def _jumped(self, eq):
        """Whether a loss of stability may be the corrector landing on another state rather
        than a crossing on this branch: the lowest eigenvalue fell within the step by more
        than JUMP_RATIO times its fall over the step before (or rose then); on a branch with
        one state, it fell further below zero than it was above it. The step is then halved
        and tried again (Walk.step). Measured: the clamshell at theta 5 deg, Bo 0 from V_R
        5.635 at h = 0.276 down in volume: at the default step the state at 4.11 had its
        lowest eigenvalue at -1.72 after +1.75 (stored as a loss of stability at 4.09 +-
        0.16; it had risen from 1.56 over the step before); at steps of 2 % the branch goes
        on stable to V_R 3, lowest 1.4 to 2.2."""
        lowest = [st.eigenvalues[0] if st.eigenvalues else math.nan
                  for st in self.states[-2:]]
        before, after = lowest[-1], eq.eigenvalues[0]
        if len(lowest) == 2 and math.isfinite(lowest[0]):
            # the fall within this step against the fall over the step before (a step is
            # at most GROW times the one before it, so a steady crossing passes)
            return (before - after) > JUMP_RATIO * max(lowest[0] - before, 0.0)
        return -after > before

    def _accept(self, target, eq, callback):
        self.retrying = self.patient = False
        self.mesh = Mesh.from_faces(eq.vertices, eq.faces)
        self.tail = (self.tail + [(target, eq, self.mesh)])[-TAIL_MESHES:]
        self.states.append(_keep(eq, self.keep_meshes))
        self.values.append(target)
        self.films.append(film_of(self.scene, eq))
        self.current, self.value = eq, target
        if callback is not None:
            callback(tuple(self.values), eq)


#: A loss of stability within a step counts (_Walk._jumped) when the lowest eigenvalue falls
#: by no more than JUMP_RATIO times its fall over the step before; else the step is halved.
JUMP_RATIO = 4.0


def corrector_stalls(contact_angle, stalls=STATE_STALLS):
    """Stalled rounds a corrector at this contact angle [deg] may recover from: ``stalls``
    (default STATE_STALLS), but below EVERY_STATE_BELOW clam3d.newton.MAX_STALLS."""
    if min(contact_angle, 180.0 - contact_angle) < EVERY_STATE_BELOW:
        return MAX_STALLS
    return stalls


def _correct(scene, guess, sizing, calibration, upkeep, patient=False):
    """Converge a predicted state at the working resolution; its energy error from the start's
    a-posteriori estimate (the same relative error, ``calibration``). ``patient``: recover
    from stalls (clam3d.newton.MAX_STALLS) whatever the contact angle."""
    stalls = MAX_STALLS if patient else corrector_stalls(scene.contact_angle)
    eq = solve_mesh(scene, edge_length=sizing, initial=guess, max_time=STATE_TIME,
                    tol=STATE_TOL, upkeep=1 if upkeep else 0, max_newton_steps=STATE_NEWTON_STEPS,
                    stalls=stalls)
    if math.isfinite(calibration):
        est = replace(eq.estimates, energy_error=calibration * abs(eq.energy),
                      method=f"single level at the branch's resolution; relative error "
                             f"{calibration:.2g} taken from the start's levels")
        eq = replace(eq, estimates=est)
    return eq


def _calibration(start):
    """The start's relative energy error estimate at its finest level (not extrapolated):
    what every state at the same resolution is given."""
    levels = start.levels
    if len(levels) >= 2:
        return abs(levels[-1]["energy"] - levels[-2]["energy"]) / 3.0 / abs(levels[-1]["energy"])
    return start.energy_error / abs(start.energy) if start.energy else math.nan


def film_of(scene, eq):
    """A barrel state's film over the top of the fiber [r], against gravity (clam3d.measure.
    upper_film); NaN for other shapes."""
    if scene.shape != "barrel" or eq.vertices is None:
        return math.nan
    return upper_film(eq.vertices, eq.faces, -np.asarray(gravity_side(scene)))[0]


def _keep(eq, keep_meshes):
    return eq if keep_meshes else replace(eq, vertices=None, faces=None, contact_loops=())


def judge(scene, eq):
    """'ok', 'topological change' or 'failed' for a state solved on the branch of ``scene``."""
    topological = [e for e in eq.events if e.startswith(("rolled up", "contact line closed",
                                                         "morphology changed"))]
    if topological or eq.morphology != scene.shape:
        return "topological change"
    return "ok" if eq.converged else "failed"


def _judge(scene, previous, eq):
    """judge(), and 'lost stability' when the lowest eigenvalue changed sign from + to -
    (eigenvalues come to the Lanczos tolerance, ~1e-10, so the sign is the mesh's own, with
    its O(h^2) discretisation error: what clam3d.limits' two resolutions account for)."""
    verdict = judge(scene, eq)
    if verdict != "ok":
        return verdict
    before = previous.eigenvalues[0] if previous.eigenvalues else math.nan
    after = eq.eigenvalues[0] if eq.eigenvalues else math.nan
    if before > 0.0 > after:
        return "lost stability"
    return "ok"


def _end_reason(kind, parameter, value, target, eq):
    if kind == "lost stability":
        return (f"lost stability between {parameter} = {value:.6g} and {target:.6g}: the "
                f"lowest eigenvalue crossed zero (now {eq.eigenvalues[0]:.3g}); the branch "
                "continues, unstable")
    events = "; ".join(e for e in eq.events if not e.startswith("symmetry"))
    return (f"topological change between {parameter} = {value:.6g} and {target:.6g}: "
            f"{events or eq.morphology}")


def _no_solution(states, values, parameter, value, target):
    """('fold' or 'failed', bracket, the fold's mode or None) when no corrector converges past
    ``value``: a fold when one of the lowest eigenvalues of the last states falls towards zero
    (fold_mode)."""
    mode = fold_mode(states, values, target - value)
    return ("fold" if mode is not None else "failed"), (value, target), mode


#: The lowest eigenvalues searched for a fold's signature (fold_mode). A large pendant drop
#: has a soft mode that does not take part in the fold: at theta 80 deg, Bo 0.001 the lowest
#: eigenvalue stays at 8.9e-4 to 8.1e-4 from V_R 9225 to 11262, the last state before the
#: corrector fails, while the second falls from 3.3e-3 to 1.0e-3 (its square extrapolates to
#: zero 183 further on); with the lowest alone that fold was called "failed".
FOLD_MODES = 3
_ORDINALS = ("first", "second", "third")


def fold_mode(states, values, direction):
    """The index of the eigenvalue (among the lowest FOLD_MODES) that goes to zero like the
    square root of the distance to a fold ahead of the last state in ``direction`` (the sign
    of the step), or None: positive and falling on the last three states, whose squares
    extrapolate to zero within three of their spans (clam3d.locate.fold_from_eigenvalues).
    Eigenvalues are sorted, so the lowest that does so is the one that reaches zero first."""
    v = [float(x) for x in values[-3:]]
    if len(v) < 3:
        return None
    for k in range(FOLD_MODES):
        lam = [s.eigenvalues[k] if len(s.eigenvalues or ()) > k else math.nan
               for s in states[-3:]]
        if not all(x > 0.0 for x in lam) or not lam[-1] < lam[0]:   # NaN fails both
            continue
        zero = fold_from_eigenvalues(list(zip(v, lam)), v[-1], v[-1] + direction, points=3,
                                     reach=3.0 * abs(v[-1] - v[0]))
        if math.isfinite(zero):
            return k
    return None


def pressure_states(branch, count=4, step=None):
    """Continue a branch round a fold in the volume by pressure control.

    From the last state, the pressure keeps moving the way it moved along the branch; each
    state is a stationary point of E - p V at a fixed pressure (clam3d.newton.minimise with
    volume=None), which passes smoothly round a volume fold. Past the fold its volume falls
    again and its volume-constrained eigenvalues have one more negative one: the evidence
    that the branch folded.

    Returns
    -------
    list of dict
        ``pressure``, ``volume``, ``energy``, ``lowest`` (lowest volume-constrained
        eigenvalue), ``converged``, per state.
    """
    from .newton import closed_terms, minimise
    from .stability import stability

    if branch.parameter != "volume" or branch.last_mesh is None or not branch.states:
        return []
    last = branch.states[-1]
    if step is None:
        if len(branch.states) < 2:
            return []
        step = last.pressure - branch.states[-2].pressure
    p_step = step
    energy = energy_of(branch.scene.with_volume(branch.values[-1]))
    mesh, out = branch.last_mesh, []
    p = last.pressure
    for _ in range(count):
        p += p_step
        res = minimise(mesh, energy, None, pressure=p, edge_length=branch.sizing, tol=1e-7,
                       max_newton_steps=60, upkeep_rounds=0, max_time=STATE_TIME,
                       max_stalls=PRESSURE_STALLS)
        terms = closed_terms(res.mesh, energy)
        row = {"pressure": p, "volume": float(terms["volume"]),
               "energy": float(terms["energy"]), "converged": res.converged,
               "lowest": math.nan}
        if res.converged:
            st = stability(res.mesh, energy, p)
            row["lowest"] = st.eigenvalues[0]
            mesh = res.mesh
        out.append(row)
    return out


