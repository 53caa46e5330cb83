"""The front door: choose the cheapest method that answers a scene, say why, and run it.

``choose(scene)`` is a small explicit rule set, pure and cheap; ``solve(scene)`` follows it.
Effects enter only when the scene has them: no mesh when a closed form or an axisymmetric ODE
answers the question, no gravity term when Bo = 0.
"""

import math
import time
from dataclasses import dataclass, replace

import barrel

from . import accuracy as acc
from . import outcomes
from .result import Equilibrium, Estimates, StabilityRecord
from .scene import Scene

METHODS = ("auto", "closed_form", "vertical_shooting", "mesh")

#: KKT residual the candidates of shape="auto" are converged to [gamma / r].
COMPARE_TOL = 1e-6
#: Azimuthal numbers and number of eigenvalues (with multiplicity, as the mesh route lists
#: them) of the closed-form barrel's exact stability.
EXACT_MODES = (0, 1, 2, 3, 4, 5)
EXACT_EIGENVALUES = 6
#: |component| of the gravity direction below which it counts as zero (horizontal or
#: vertical fiber); gravity directions are normalised, so this is a pure angle (~2e-7 deg).
AXIS_TOL = 1e-9
#: Relative error of the closed form's outputs: rounding. The worst measured against the
#: 40-digit mpmath reference (tests/reference.py, README) is 4.5e-12, for drops with
#: n - 1 below 1e-3; 6e-14 elsewhere.
CLOSED_FORM_ERROR = 5e-12
#: Shooting's outputs are within this many times its rtol of the closed form (worst 5.3 over
#: 35 barrels and rtol 1e-4 .. 1e-12, benchmarks/bench_shooting.py).
SHOOTING_ERROR = 6.0
#: shape="auto": candidates whose energy intervals overlap are re-solved with the accuracy
#: divided by COMPARE_REFINE, down to COMPARE_FLOOR, until the intervals separate.
COMPARE_REFINE = 10.0
COMPARE_FLOOR = 1e-6


@dataclass(frozen=True)
class Choice:
    """Which method answers a scene, why, and which physical effects it includes.

    Attributes
    ----------
    method : str
        "closed_form" (Carroll's exact barrel), "vertical_shooting" (axisymmetric ODE with
        hydrostatics and hysteresis), "mesh" (3D minimiser), "compare" (shape="auto": several
        candidates), "slides" (no static state exists) or "unsupported" (not modelled yet).
    reason : str
        One sentence a user can read.
    effects : tuple of str
        Effects the method includes: "surface tension", "wetting", "gravity", "hysteresis".
    """

    method: str
    reason: str
    effects: tuple


def choose(scene):
    """The method that answers ``scene``, and why (no computation beyond a comparison).

    Rules, in order:

    1. Gravity with a component along the fiber and no hysteresis: no static state (the two
       contact lines pull equally and oppositely; nothing balances the axial weight) -> "slides".
    2. Vertical fiber with hysteresis: the barrel is axisymmetric -> "vertical_shooting" if
       Bo V_R <= 2 pi (cos(receding) - cos(advancing)), else "slides".
    3. Fiber neither horizontal nor vertical, with hysteresis -> "unsupported".
    4. No gravity and a barrel -> "closed_form".
    5. shape="auto" -> "compare" the candidates; otherwise -> "mesh".
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a clam3d.Scene, got {type(scene).__name__}")
    gravity = scene.bond > 0.0
    axial = abs(scene.axial_gravity) > AXIS_TOL
    vertical = gravity and math.hypot(scene.gravity[1], scene.gravity[2]) <= AXIS_TOL
    effects = ["surface tension", "wetting"] + (["gravity"] if gravity else [])
    if axial and not scene.has_hysteresis:
        return Choice("slides", (
            f"gravity has a component {scene.gravity[0]:+.3g} along the fiber and the scene has a "
            "single Young angle: the two contact lines pull equally and oppositely, nothing "
            "balances the axial weight, so the drop slides (give advancing_angle and "
            "receding_angle to model hysteresis)"), tuple(effects))
    if scene.has_hysteresis:
        effects.append("hysteresis")
    if vertical:
        if scene.shape == "clamshell":
            return Choice("unsupported", (
                "a clamshell on a vertical fiber with hysteresis is not modelled: it needs a "
                "contact-angle range along a non-axisymmetric contact line"), tuple(effects))
        held = barrel.sliding_volume(scene.advancing_angle, scene.receding_angle, scene.bond)
        if scene.volume > held:
            return Choice("slides", (
                f"vertical fiber: Bo V_R = {scene.bond * scene.volume:.4g} exceeds "
                f"2 pi (cos(receding) - cos(advancing)) = {scene.bond * held:.4g}, the most "
                f"hysteresis can hold; drops above V_R = {held:.4g} slide"), tuple(effects))
        return Choice("vertical_shooting", (
            "vertical fiber with hysteresis: the barrel is axisymmetric, bottom contact line at "
            "the advancing angle, top angle from the axial force balance; an ODE shooting "
            "answers it, no mesh"), tuple(effects))
    if axial:
        return Choice("unsupported", (
            "a fiber tilted between horizontal and vertical with hysteresis is not modelled yet: "
            "it needs a contact-angle range along a non-axisymmetric contact line (pinning), "
            "which the mesh solver does not have"), tuple(effects))
    if scene.has_hysteresis:
        effects.remove("hysteresis")  # gravity across the fiber pulls no contact line along it
    if not gravity and scene.shape == "barrel":
        return Choice("closed_form", (
            "no gravity and a barrel: Carroll's exact solution (elliptic integrals) answers it, "
            "and its stability the axisymmetric eigenproblem, no mesh"), tuple(effects))
    if scene.shape == "auto":
        what = "the exact barrel (exact stability) and a meshed clamshell" if not gravity else \
            "a meshed barrel and a meshed clamshell"
        return Choice("compare", (
            f"shape='auto': {what} are compared; the stable state of lower energy is returned"),
            tuple(effects))
    return Choice("mesh", (
        f"a {scene.shape}" + (" under gravity across the fiber" if gravity else "")
        + " is not axisymmetric: the 3D mesh minimiser, with energy terms "
        + ", ".join(effects)), tuple(effects))


def solve(scene, method="auto", accuracy=None, **options):
    """Solve a scene by the method :func:`choose` picks, or by the one forced.

    Parameters
    ----------
    scene : Scene
    method : str
        "auto" (follow :func:`choose`), or force "closed_form", "vertical_shooting" or "mesh"
        (for cross-checks; a forced method must be able to pose the scene).
    accuracy : float, optional
        Relative energy error to reach, in (0, 0.1] (default 1e-3 for the mesh; the closed
        form and shooting are far more accurate and report their own errors against it).
        shape="auto" compares candidates' energies as intervals at this accuracy and refines
        them while the intervals overlap.
    **options
        Passed to the mesh solver (edge_length, tol, initial, refinements, max_time,
        callback, ...) and, for vertical_shooting, ``rtol``. The mesh path's fallbacks
        (clam3d.outcomes) take ``fallbacks`` (default True; False returns the direct solve
        as it is) and ``fallback_time`` [s], their budget after a failed direct solve
        (default clam3d.outcomes.FALLBACK_TIME, at most FALLBACK_FACTOR x ``max_time``;
        ``max_time`` stays the direct solve's).

    Returns
    -------
    Equilibrium
        With ``method``, ``reason``, ``effects`` and ``outcome``. For a scene that slides, an
        Equilibrium with morphology "none", NaN geometry, ``converged=True`` (the answer is
        exact), outcome "no equilibrium" and the sliding volume where one exists. A meshed
        scene whose direct solve fails is followed into the other shape ("became
        clamshell" / "became barrel": the equilibrium returned is the other shape's), to
        the end of its branch ("no equilibrium": NaN geometry, the end in ``reason``, the
        drop on the verge in ``last_state``), or reported "failed" (clam3d.outcomes).
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if accuracy is not None:
        accuracy = acc.check_accuracy(accuracy)
    choice = choose(scene)
    if method == "auto":
        if choice.method == "unsupported":
            raise NotImplementedError(choice.reason)
        method = choice.method
        reason = choice.reason
    else:
        reason = f"method {method!r} forced (the chooser would pick {choice.method!r}: {choice.reason})"
    effects = choice.effects
    if method == "slides":
        return _slides(scene, reason, effects)
    if method == "closed_form":
        return _closed_form(scene, reason, effects, accuracy)
    if method == "vertical_shooting":
        return _vertical(scene, reason, effects, options.get("rtol", 1e-10), accuracy)
    if method == "compare":
        return _compare(scene, reason, effects, accuracy, options)
    if scene.has_hysteresis and choice.method in ("vertical_shooting", "slides") \
            and scene.bond > 0.0:
        if choice.method == "slides":
            raise ValueError(f"no static state to mesh: {choice.reason}")
        # one wetting coefficient per contact loop: bottom (lower x) at the advancing angle,
        # top from the axial force balance, as for the shooting (DESIGN.md section 2)
        options.setdefault("contact_angles", vertical_contact_angles(scene))
    eq = outcomes.solve(scene, accuracy, options)
    return replace(eq, method="mesh", reason=f"{reason}; {eq.reason}", effects=effects,
                   scene=scene)


def vertical_contact_angles(scene):
    """(bottom, top) contact angles [deg] of a barrel on a vertical fiber on the verge of sliding.

    The bottom contact line sits at the advancing angle; the top one follows from the exact
    axial force balance 2 pi (cos(theta_top) - cos(theta_bottom)) = Bo V_R.
    """
    bottom = scene.advancing_angle
    cos_top = math.cos(math.radians(bottom)) + scene.bond * scene.volume / (2.0 * math.pi)
    if cos_top > 1.0:
        raise ValueError(f"no static state: Bo V_R = {scene.bond * scene.volume:.4g} is more "
                         "than any top contact angle can balance")
    return bottom, math.degrees(math.acos(cos_top))


def _closed_form(scene, reason, effects, accuracy=None):
    if scene.bond > 0.0:
        raise ValueError("method 'closed_form' needs bond = 0 (Carroll's barrel has no gravity)")
    if scene.shape == "clamshell":
        raise ValueError("method 'closed_form' answers barrels only, got shape='clamshell'")
    t0 = time.perf_counter()
    b = barrel.from_volume(scene.volume, scene.contact_angle)
    record, events = _exact_stability(scene)
    estimates = _relative_estimates(
        b, CLOSED_FORM_ERROR, accuracy, "closed form: rounding (worst 4.5e-12 relative against "
        "a 40-digit mpmath quadrature)")
    return Equilibrium(
        energy=b.energy, pressure=b.pressure, volume=b.volume, area_lv=b.area_lv,
        area_sl=b.area_sl, length=b.length, thickness=b.thickness, morphology="barrel",
        converged=True, residual=abs(b.volume / scene.volume - 1.0), iterations=0,
        wall_time=time.perf_counter() - t0, method="closed_form", reason=reason,
        effects=effects, centroid=(0.0, 0.0, 0.0), projected_area=b.projected_area,
        stability=record, events=events,
        contact_angles=(scene.contact_angle, scene.contact_angle), scene=scene,
        estimates=estimates)


def _relative_estimates(result, relative, accuracy, method):
    """Estimates of a result whose outputs are each within ``relative`` of the exact value."""
    errors = {name: relative * abs(getattr(result, name))
              for name in ("energy", "pressure", "length", "thickness")}
    met = None if accuracy is None else bool(errors["energy"] <= accuracy * abs(result.energy))
    return Estimates(**{f"{k}_error": v for k, v in errors.items()}, requested=accuracy,
                     met=met, method=method)


def _exact_stability(scene):
    """(StabilityRecord, events) of the exact barrel at Bo = 0 from the axisymmetric
    eigenproblem (barrel.stability), in the mesh route's convention: the lowest
    EXACT_EIGENVALUES over all azimuthal numbers, an m >= 1 eigenvalue listed twice (cos and
    sin), the translation removed and reported. Outside its range, or unconverged: unknown."""
    try:
        st = barrel.stability(scene.volume, scene.contact_angle, modes=EXACT_MODES)
    except ValueError as exc:
        return StabilityRecord(), (f"stability not computed: {exc}",)
    values = sorted(v for m, vals in st.eigenvalues.items() for v in vals * (1 if m == 0 else 2))
    note = (f"stability from the exact axisymmetric eigenproblem (barrel.stability, no mesh): "
            f"lowest eigenvalue {st.lowest:.6g} in azimuthal mode m = {st.lowest_mode}, "
            f"error estimate {st.error:.1g}" + ("" if st.converged else
                                                "; not converged: no verdict"))
    return (StabilityRecord(eigenvalues=tuple(values[:EXACT_EIGENVALUES]),
                            stable=bool(st.stable) if st.converged else None,
                            symmetry_modes={"translation x": st.translation}), (note,))


def _vertical(scene, reason, effects, rtol, accuracy=None):
    if not scene.has_hysteresis:
        raise ValueError("method 'vertical_shooting' needs advancing_angle and receding_angle")
    vb = barrel.vertical_barrel(scene.volume, scene.advancing_angle, scene.receding_angle,
                                scene.bond, rtol=rtol)
    estimates = _relative_estimates(
        vb, SHOOTING_ERROR * rtol, accuracy,
        f"ODE shooting: {SHOOTING_ERROR:g} x rtol = {rtol:g} (the worst error over 35 barrels "
        "against the closed form, benchmarks/bench_shooting.py)")
    return Equilibrium(estimates=estimates,
        energy=vb.energy, pressure=vb.pressure, volume=vb.volume, area_lv=vb.area_lv,
        area_sl=vb.area_sl, length=vb.length, thickness=vb.thickness, morphology="barrel",
        converged=bool(vb.converged), residual=vb.residual, iterations=vb.iterations,
        wall_time=vb.wall_time, method="vertical_shooting",
        reason=reason + "; x measured up the fiber from the bottom contact line",
        effects=effects, centroid=(vb.centroid_x, 0.0, 0.0),
        projected_area=vb.projected_area(), contact_angles=(vb.bottom_angle, vb.top_angle),
        scene=scene,
        sliding_volume=vb.sliding_volume)


def _slides(scene, reason, effects):
    held = None
    if scene.has_hysteresis and scene.bond > 0.0:
        held = barrel.sliding_volume(scene.advancing_angle, scene.receding_angle, scene.bond)
    nan = math.nan
    return Equilibrium(
        energy=nan, pressure=nan, volume=scene.volume, area_lv=nan, area_sl=nan, length=nan,
        thickness=nan, morphology="none", converged=True, residual=0.0, iterations=0,
        wall_time=0.0, method="slides", reason=reason, effects=effects, scene=scene,
        sliding_volume=held, outcome="no equilibrium",
        estimates=Estimates(energy_error=0.0, method="no static state: exact statement"))


def _compare(scene, reason, effects, accuracy, options):
    """shape='auto': solve each candidate; return the stable one of lowest energy, comparing
    energies as intervals (energy -+ energy_error).

    A zero-gravity barrel candidate is the closed form with its exact stability
    (barrel.stability: unstable below the roll-up volume), no mesh. Mesh candidates are
    solved at ``accuracy`` (default 1e-3) and converged to COMPARE_TOL unless ``tol`` is given.
    While the two best candidates' intervals overlap, the mesh ones are re-solved with the
    accuracy divided by COMPARE_REFINE (down to COMPARE_FLOOR); if they still overlap, the
    result says "equal within the error". Every candidate is in ``candidates``.
    """
    opts = dict(options)
    opts.setdefault("tol", COMPARE_TOL)
    # each shape is a candidate of its own: a candidate that turns into the other is not
    # followed into it (clam3d.outcomes), the other candidate answers for it
    opts.setdefault("fallbacks", False)
    level = acc.DEFAULT_ACCURACY if accuracy is None else accuracy
    candidates, missing = [], []
    for shape in ("barrel", "clamshell"):
        sub = scene.with_shape(shape)
        try:
            eq = (solve(sub, accuracy=accuracy) if choose(sub).method == "closed_form"
                  else solve(sub, accuracy=level, **opts))
        except NotImplementedError as exc:
            missing.append(f"{shape} not available: {exc}")
            continue
        candidates.append(eq)
    if not candidates:
        raise NotImplementedError("; ".join(missing))
    # a candidate that became the other shape, or found no equilibrium (a caller's
    # fallbacks=True), has no energy of its own to compare: it is listed, and answers only
    # when no other candidate is left
    held = [c for c in candidates if c.outcome in ("converged", "failed")]
    if not held:
        first = candidates[0]
        return replace(first, reason=f"{reason} (no candidate is an equilibrium of its own "
                       "shape: " + "; ".join(f"{c.scene.shape}: {c.outcome}" for c in candidates)
                       + f"; {first.reason})", effects=effects, scene=scene,
                       candidates=_table(candidates))
    dropped = [c for c in candidates if c.outcome != "converged"]
    candidates = held
    notes = []
    while True:
        ranked = sorted(candidates, key=_rank)
        best = ranked[0]
        rival = ranked[1] if len(ranked) > 1 and _rank(ranked[1])[0] == _rank(best)[0] else None
        if rival is None or not acc.overlap(best, rival):
            break
        finer = level / COMPARE_REFINE
        if finer < COMPARE_FLOOR or "edge_length" in opts:
            notes.append(f"equal within the error: {_interval(best)} and {_interval(rival)} "
                         "overlap; the lower is returned")
            break
        notes.append(f"energies {_interval(best)} and {_interval(rival)} overlapped at "
                     f"accuracy {level:g}: mesh candidates re-solved at {finer:g}")
        level = finer
        candidates = [c if c.method != "mesh" else
                      solve(scene.with_shape(c.scene.shape), accuracy=level, **opts)
                      for c in candidates]
    summary = "; ".join(
        f"{c.morphology}: E = {_interval(c)}, "
        + ("stable" if c.stable else "unstable" if c.stable is False else "stability unknown")
        + ("" if c.converged else ", not converged") for c in candidates)
    if not (best.converged and best.stable):
        summary += "; no candidate is both converged and known stable"
    summary = "; ".join([summary] + notes + missing + [
        f"the {c.scene.shape} candidate: {c.outcome}" for c in dropped])
    return replace(best, reason=f"{reason} ({summary})", effects=effects, scene=scene,
                   candidates=_table(candidates + dropped))


def _table(candidates):
    """shape="auto": one dict per candidate compared (Equilibrium.candidates)."""
    return tuple({"morphology": c.morphology, "shape": c.scene.shape, "energy": c.energy,
                  "energy_error": c.energy_error, "stable": c.stable,
                  "converged": c.converged, "method": c.method, "outcome": c.outcome,
                  "accuracy": c.estimates.requested} for c in candidates)


def _rank(c):
    """Sort key: converged and stable first, then stability unknown, then the rest; by energy."""
    return (0 if (c.converged and c.stable) else 1 if (c.converged and c.stable is None) else 2,
            c.energy)


def _interval(c):
    err = c.energy_error
    return f"{c.energy:.7g} +- {err:.2g}" if math.isfinite(err) else f"{c.energy:.7g} (no estimate)"
