"""Hard mesh cases end in physics: an equilibrium, the other shape, no equilibrium, or a
failure said in the result (clam3d.outcomes, issue 13).

Never NaN in a state returned, never a vertex inside the fiber, never a silently wrong shape
(a barrel that rolled up is not reported as a converged barrel).
"""

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

import clam3d
from clam3d import Scene, outcomes
from clam3d.result import OUTCOMES

GEOMETRY = ("energy", "pressure", "volume", "area_lv", "area_sl", "length", "thickness")


def check_state(eq):
    """A state with a mesh: finite numbers, no vertex inside the fiber."""
    for name in GEOMETRY + ("residual",):
        assert math.isfinite(getattr(eq, name)), name
    r = np.hypot(eq.vertices[:, 1], eq.vertices[:, 2])
    # the one-sided constraint projects vertices onto r = 1; rounding may leave 1 - 1e-15
    assert r.min() >= 1.0 - 1e-12


def check_outcome(eq):
    assert eq.outcome in OUTCOMES and eq.reason
    if eq.outcome == "no equilibrium":
        # no static state: NaN geometry by design, the end that shows it in the reason
        assert eq.morphology == "none" and math.isnan(eq.energy)
        assert "no equilibrium" in eq.reason
        if eq.last_state is not None:
            check_state(eq.last_state)
        return
    check_state(eq)
    if eq.converged:
        assert eq.residual <= eq.tol
        assert eq.morphology in ("barrel", "clamshell")
        assert eq.volume == pytest.approx(eq.scene.volume, rel=1e-9)
    if eq.outcome.startswith("became "):
        # the equilibrium returned is the other shape's, and the reason says what turned
        assert eq.converged and eq.morphology == eq.outcome.split()[1] != eq.scene.shape
    if eq.outcome == "converged":
        assert eq.converged and eq.morphology == eq.scene.shape
    if eq.morphology not in ("barrel", "clamshell"):
        assert not eq.converged


DEFAULT = [  # (V_R, theta, Bo, shape)
    (5.0, 150.0, 0.0, "clamshell"),
    (50.0, 30.0, 0.0218, "clamshell"),
    (200.0, 5.0, 0.0, "barrel"),
    # the barrel's branch in Bo stops converging at ~0.019 and no route reaches Bo 0.05: a
    # stated failure, with the stable clamshell in its reason (25 to 70 s): with the slow cases
    pytest.param(100.0, 20.0, 0.05, "barrel", marks=pytest.mark.slow),
]
WIDE = [(v, t, bo, shape) for v in (5.0, 300.0, 3000.0) for t in (5.0, 30.0, 90.0, 150.0)
        for bo in (0.0, 0.01, 0.1) for shape in ("barrel", "clamshell")]


@pytest.mark.parametrize("volume, theta, bond, shape", DEFAULT)
def test_hard_cases_state_their_outcome(volume, theta, bond, shape):
    eq = clam3d.solve(Scene(volume, theta, bond=bond, shape=shape), method="mesh", max_time=60.0)
    check_outcome(eq)


@pytest.mark.slow
@pytest.mark.grid  # hours: pytest -m grid, or benchmarks/bench_robustness.py for the table
@pytest.mark.parametrize("volume, theta, bond, shape", WIDE)
def test_wide_grid_states_its_outcome(volume, theta, bond, shape):
    eq = clam3d.solve(Scene(volume, theta, bond=bond, shape=shape), method="mesh", max_time=120.0)
    check_outcome(eq)


# --- each outcome reached by a scene ------------------------------------------------------


def test_a_drop_that_slides_has_no_equilibrium():
    # a vertical fiber without hysteresis holds no drop: exact, no mesh
    eq = clam3d.solve(Scene(100.0, 30.0, bond=0.01, gravity=(-1.0, 0.0, 0.0)))
    assert eq.outcome == "no equilibrium" and eq.morphology == "none"


def test_a_direct_solve_that_stalls_is_failed_with_its_residual_without_fallbacks():
    # V_R 300, 90 deg, Bo 0.1 (Bo V_R = 30, 2.4 x 4 pi): the direct solve stalls on main in
    # ~6 s; without fallbacks that is the answer, "failed", with the residual it reached
    eq = clam3d.solve(Scene(300.0, 90.0, bond=0.1), method="mesh", max_time=60.0,
                      fallbacks=False)
    check_outcome(eq)
    assert eq.outcome == "failed" and not eq.converged and eq.residual > eq.tol


@pytest.fixture(scope="module")
def small_states():
    """Converged barrel and clamshell of a small easy drop (a few seconds each)."""
    barrel_eq = clam3d.solve_mesh(Scene(5.0, 90.0, shape="barrel"), max_time=60.0)
    clam_eq = clam3d.solve_mesh(Scene(5.0, 90.0, shape="clamshell"), max_time=60.0)
    assert barrel_eq.converged and clam_eq.converged
    return barrel_eq, clam_eq


def test_a_shape_that_turns_becomes_the_stable_other(small_states):
    # the decision rules on real states: a barrel that turned, a clamshell that holds
    barrel_eq, clam_eq = small_states
    scene = barrel_eq.scene
    first = outcomes._Answer("turned", "the barrel rolled up (test)", eq=barrel_eq)
    other = outcomes._Answer("equilibrium", "", eq=clam_eq)
    eq = outcomes._combine(scene, first, other)
    check_outcome(eq)
    assert eq.outcome == "became clamshell" and eq.scene is scene
    assert "rolled up into this clamshell" in eq.reason
    # an unstable other shape is not where the drop goes: no "became", and no equilibrium
    # claimed (both shapes failed to hold)
    unstable = outcomes._Answer("equilibrium", "", eq=_unstable(clam_eq))
    eq = outcomes._combine(scene, first, unstable)
    check_outcome(eq)
    assert eq.outcome == "failed" and "unstable" in eq.reason


def test_a_shape_not_found_is_failed_though_the_other_holds(small_states):
    # not finding the barrel is no proof that it does not exist: "failed", the stable
    # clamshell named in the reason, never "became clamshell"
    barrel_eq, clam_eq = small_states
    scene = barrel_eq.scene
    first = outcomes._Answer("failed", "no route reached this scene (test)", eq=barrel_eq)
    other = outcomes._Answer("equilibrium", "", eq=clam_eq)
    eq = outcomes._combine(scene, first, other)
    check_outcome(eq)
    assert eq.outcome == "failed" and not eq.converged
    assert "was not found" in eq.reason and "a stable clamshell holds the drop" in eq.reason


def test_a_branch_end_under_gravity_is_no_equilibrium(small_states):
    # a branch that ends (a fold located before the scene) and another shape that does not
    # hold: the drop falls off; the drop on the verge is kept
    barrel_eq, clam_eq = small_states
    scene = Scene(500.0, 90.0, bond=0.1, shape="clamshell")
    end = outcomes._Answer("ends", "the pendant clamshell branch folds at V_R = 100 (test)",
                           last=clam_eq)
    other = outcomes._Answer("turned", "the barrel rolled up (test)", eq=barrel_eq)
    eq = outcomes._combine(scene, end, other)
    check_outcome(eq)
    assert eq.outcome == "no equilibrium" and "folds at V_R = 100" in eq.reason
    assert eq.last_state is clam_eq
    # without gravity nothing falls off: the same ends are a failure, said as such
    eq = outcomes._combine(scene.with_bond(0.0), end, other)
    assert eq.outcome == "failed"


def test_a_located_fold_is_no_equilibrium_though_the_other_shape_failed(small_states):
    # past its branch's located fold the clamshell falls off, whatever the barrel does: a
    # barrel that could not be solved does not make the answer "failed"; a branch that only
    # lost stability does (the drop may go to the barrel, which was not resolved)
    barrel_eq, clam_eq = small_states
    scene = Scene(500.0, 90.0, bond=0.1, shape="clamshell")
    fold = SimpleNamespace(kind="fold", value=100.0, uncertainty=0.5)
    lost = SimpleNamespace(kind="lost stability", value=100.0, uncertainty=0.5)
    other = outcomes._Answer("failed", "its direct solve found no stable state (test)",
                             eq=barrel_eq)
    end = outcomes._Answer("ends", "the pendant clamshell branch folds at V_R = 100 (test)",
                           limit=fold, last=clam_eq)
    eq = outcomes._combine(scene, end, other)
    check_outcome(eq)
    assert eq.outcome == "no equilibrium" and "folds at V_R = 100" in eq.reason
    assert "was not resolved" in eq.reason and "100 +- 0.5" in eq.estimates.method
    unstable = outcomes._Answer("ends", "the pendant clamshell branch loses stability at "
                                "V_R = 100 (test)", limit=lost, last=clam_eq)
    assert outcomes._combine(scene, unstable, other).outcome == "failed"
    # without gravity the fold is no detachment
    assert outcomes._combine(scene.with_bond(0.0), end, other).outcome == "failed"
    # past a barrel's fold the barrel turns into a clamshell, which a light drop does not
    # fall off (theta 5 deg, Bo 0.1, V_R 5, measured): with the clamshell unresolved, that
    # is a failure, and with it resolved, the clamshell
    light = Scene(5.0, 5.0, bond=0.1, shape="barrel")
    folds = outcomes._Answer("ends", "the sagging barrel branch folds at Bo = 0.0195 (test)",
                             limit=fold, last=barrel_eq)
    eq = outcomes._combine(light, folds, other)
    check_outcome(eq)
    assert eq.outcome == "failed" and "folds at Bo = 0.0195" in eq.reason
    held = outcomes._Answer("equilibrium", "", eq=clam_eq)
    assert outcomes._combine(light, folds, held).outcome == "became clamshell"


def _unstable(eq):
    from dataclasses import replace

    return replace(eq, stability=replace(eq.stability, stable=False,
                                         eigenvalues=(-0.5,) + tuple(eq.eigenvalues)))


REAL_OUTCOMES = [  # (V_R, theta, Bo, shape, outcome), measured with benchmarks/bench_robustness.py
    # the clamshell's contact line closes round the fiber (continued in theta from 30 deg:
    # between 20 and 18 deg); the barrel holds (~20 s)
    (300.0, 5.0, 0.0, "clamshell", "became barrel"),
    # the direct solve stalls; continued in Bo from 0.0005 the barrel reaches the scene (~45 s)
    (300.0, 5.0, 0.01, "barrel", "converged"),
    # ... and the clamshell closes round the fiber into that barrel: the neighbours agree
    (300.0, 5.0, 0.01, "clamshell", "became barrel"),
    # the direct solve from the weightless barrel turns: its contact lines meet (2 crossings);
    # the sagging barrel's branch in Bo stops converging at ~0.019 (from 0.0025) and ~0.024
    # (from 0.00025) without an end, so the turn stands and the clamshell placed below holds
    # (12 s at 8b2e88a and 17 s now, quiet machine). On a loaded machine at an older commit
    # the direct solve ended otherwise (stalled, not turned) and this read "failed" (~70 s):
    # a solve cut by its time budget depends on the machine's load
    (100.0, 20.0, 0.05, "barrel", "became clamshell"),
    # the small drops that stalled (issue 13): the barrel's branch in Bo folds at 0.0195 and
    # the clamshell holds, the same energy as its own row (4.5465; 904 s, stop 37) ...
    (5.0, 5.0, 0.1, "barrel", "became clamshell"),
    # ... and the V_R 5 barrel at Bo 0.01, which had read "became clamshell" from a contact
    # line crossing itself on the mesh, converges (stable, metastable: 22 s)
    (5.0, 5.0, 0.01, "barrel", "converged"),
    # Bo V_R = 30: the pendant clamshell at 5 deg folds at V_R 111.7 +- 3.8 (6 s, its fold
    # computed first in that process: 73 s)
    (300.0, 5.0, 0.1, "clamshell", "no equilibrium"),
    # Bo V_R = 30 against a pendant fold at V_R ~ 38 and a barrel that rolls up at ~76 (~6 min)
    (300.0, 90.0, 0.1, "clamshell", "no equilibrium"),
    # just past that fold (37.97 +- 0.06): the coarse meshes hold it (their fold is at 38.92
    # at h = 0.52), the finer do not; never "converged" (~9 min)
    (38.5, 90.0, 0.1, "clamshell", "no equilibrium"),
    # Bo V_R = 30: the pendant branch folds at V_R 97.5 +- 0.04; past its fold the clamshell
    # falls off whatever the barrel does (~195 s alone in a process)
    (300.0, 30.0, 0.1, "clamshell", "no equilibrium"),
    # ... and the barrel's branch in Bo stops at 0.0131 with its upper film draining (1.83 to
    # 0.19 thick, extrapolated to zero near 0.015): it turns into that clamshell, which
    # falls off (clam3d.trend; ~110 s alone in a process)
    (300.0, 30.0, 0.1, "barrel", "no equilibrium"),
    # theta 150 deg: the barrel is unstable at every state of its branch in Bo (to 0.042),
    # the clamshell's pendant branch folds at V_R 2.66 (~140 s)
    (300.0, 150.0, 0.1, "barrel", "no equilibrium"),
]


@pytest.mark.slow
@pytest.mark.grid  # 1 to 15 minutes a scene
@pytest.mark.parametrize("volume, theta, bond, shape, outcome", REAL_OUTCOMES)
def test_each_outcome_is_reached_by_a_scene(volume, theta, bond, shape, outcome):
    eq = clam3d.solve(Scene(volume, theta, bond=bond, shape=shape), method="mesh",
                      max_time=120.0)
    check_outcome(eq)
    assert eq.outcome == outcome, eq.reason
    if outcome == "became barrel":
        # the barrel it became is the barrel solved as such: the same energy to its error bars
        direct = clam3d.solve(Scene(volume, theta, bond=bond, shape="barrel"), method="mesh",
                              max_time=120.0)
        assert direct.outcome == "converged", direct.reason
        assert abs(eq.energy - direct.energy) <= 2.0 * (eq.energy_error + direct.energy_error)


@pytest.mark.slow
def test_a_sagged_barrel_reached_in_bo_is_refined_from_its_branch_mesh():
    # theta 15 deg, Bo 0.0218, V_R 13: the direct solve stalls, the Bo route reaches the
    # scene; refining its converged mesh with the upkeep of a cold start stalled again (at a
    # residual of 67) and the answer was "became clamshell", though this barrel is stable
    eq = clam3d.solve(clam3d.Scene(13.0, 15.0, bond=0.0218, shape="barrel"))
    assert eq.outcome == "converged" and eq.morphology == "barrel" and eq.stable is True
    assert "reached by continuation in bond" in eq.reason
    assert eq.estimates.met is True


def test_a_branch_that_loses_stability_and_then_folds_ends_before_a_far_scene():
    # the rule on a branch that loses stability at V_R 72.2 +- 2.8 and whose unstable part
    # folds near 81.3 (the pendant clamshell at theta 5 deg, Bo 0.1 as measured before the
    # step halving of clam3d.branch; with it, and with grid modes left out of the stability
    # verdict, that branch now stops converging at 81.3 without a crossing): a drop of
    # V_R 3000 lies past both
    from types import SimpleNamespace as NS

    end = NS(kind="lost stability", value=72.2, uncertainty=2.8, direction=1, last=None,
             reason="lost stability at volume = 72.2 (test)", branch=None)
    folded = NS(end="fold", values=[70.0, 81.3], sizing=NS(h=0.52),
                reason="fold: the branch turns back near volume = 81.3 (test)")
    scene = Scene(3000.0, 5.0, bond=0.1, shape="clamshell")
    got = outcomes._past_unstable_fold(scene, end, folded, "volume")
    assert got.kind == "ends" and "loses stability" in got.text and "81.3" in got.text
    # a scene between the loss of stability and the unlocated fold, or within
    # UNLOCATED_MARGIN past that fold, is not claimed
    for volume in (78.0, 81.3 * (1.0 + 0.5 * outcomes.UNLOCATED_MARGIN)):
        assert outcomes._past_unstable_fold(scene.with_volume(volume), end, folded,
                                            "volume") is None
    # a branch that did not fold past the loss of stability, or an end of another kind
    assert outcomes._past_unstable_fold(scene, end, NS(**{**vars(folded), "end": "failed"}),
                                        "volume") is None
    assert outcomes._past_unstable_fold(scene, NS(**{**vars(end), "kind": "fold"}), folded,
                                        "volume") is None


def test_a_branch_end_is_computed_within_the_budget_asked_and_kept(monkeypatch):
    # ends are cached per process; one computed with less time than a later scene has, and
    # that used up its time, is computed again with the more time; one that finished well
    # within its time is not
    from types import SimpleNamespace as NS

    monkeypatch.setattr(outcomes, "_ENDS", {})
    calls = []

    def compute(seconds, took):
        calls.append(seconds)
        return NS(wall_time=took * seconds)

    quick = lambda s: compute(s, 0.2)          # noqa: E731
    cut = lambda s: compute(s, 1.0)            # noqa: E731
    a = outcomes._cached_end("a", 100.0, quick)
    assert outcomes._cached_end("a", 400.0, quick) is a and calls == [100.0]
    b = outcomes._cached_end("b", 100.0, cut)
    assert outcomes._cached_end("b", 50.0, cut) is b
    assert outcomes._cached_end("b", 400.0, cut) is not b
    assert calls == [100.0, 100.0, 400.0]
    # never more than FALLBACK_TIME, never a negative budget
    outcomes._cached_end("c", 1e6, quick)
    outcomes._cached_end("d", -5.0, quick)
    assert calls[-2:] == [outcomes.FALLBACK_TIME, 0.0]


def test_the_other_shape_is_solved_with_its_own_time_when_the_fallbacks_used_theirs(
        monkeypatch):
    # theta 5 deg, Bo 0.1, V_R 5 (measured): the barrel's fallbacks took their 600 s and the
    # clamshell, which converges alone in 75 s, was left seconds; its first solve has the
    # caller's max_time, a fallback solve only what is left
    asked = []
    monkeypatch.setattr(outcomes, "solve_mesh",
                        lambda scene, accuracy=None, **opts: asked.append(opts["max_time"]))
    run = outcomes._Run(None, {"max_time": 120.0}, "barrel", time.perf_counter() - 1.0)
    clam = Scene(5.0, 5.0, bond=0.1, shape="clamshell")
    run.direct(clam)
    run.direct(clam, own_time=True)
    assert asked == [0.0, 120.0]


def test_a_scene_past_the_located_fold_ends_though_a_coarser_branch_went_further():
    # the pendant fold at theta 90 deg, Bo 0.1 (measured): 38.92 at h = 0.52, 38.03 at
    # h = 0.13, located at 37.97 +- 0.06; the working branch (h = 0.52) has states up to
    # 38.88. A drop of V_R 38.5 is past the end: only the coarse mesh holds it
    from types import SimpleNamespace as NS

    from clam3d.limits import Limit

    branch = NS(values=(37.7, 38.3, 38.88), failed_state=None)
    end = Limit(37.97, 0.06, "fold", "volume", 1, "mesh", True, "fold (test)", branch=branch,
                resolutions=({"edge_length": 0.52, "bracket": (38.88, 38.95)},
                             {"edge_length": 0.26, "bracket": (38.18, 38.2)},
                             {"edge_length": 0.13, "bracket": (38.03, 38.04)}))
    scene = Scene(38.5, 90.0, bond=0.1, shape="clamshell")
    got = outcomes._past_end(scene, end, "volume")
    assert got is not None and got.kind == "ends" and "37.97" in got.text
    # not past it: within END_MARGIN of its uncertainty, or where the finest level found a
    # state
    for volume in (38.05, 38.02):
        assert outcomes._past_end(scene.with_volume(volume), end, "volume") is None


def test_a_fold_located_at_one_resolution_ends_only_scenes_well_beyond_it():
    # theta 5 deg, Bo 0.01 (measured): the pendant fold at h = 0.4 lies at 1662, and the
    # h = 0.2 level is not located (its short branch stopped at a corrector's failure), so
    # the end's uncertainty is NaN. A drop of V_R 3000 lies 1.8 x beyond it: past the fold;
    # one within UNLOCATED_MARGIN of it is not claimed
    from types import SimpleNamespace as NS

    from clam3d.limits import Limit

    branch = NS(values=(1500.0, 1640.0, 1660.0), failed_state=None)
    end = Limit(1662.0, math.nan, "fold", "volume", 1, "mesh", False, "fold (test)",
                branch=branch, resolutions=({"edge_length": 0.4, "bracket": (1660.0, 1664.0)},
                                            {"edge_length": 0.2, "bracket": (1660.0, 1664.0),
                                             "value": math.nan}))
    scene = Scene(3000.0, 5.0, bond=0.01, shape="clamshell")
    got = outcomes._past_end(scene, end, "volume")
    assert got is not None and got.kind == "ends" and "1662" in got.text
    # the words say the end has no uncertainty, not "+- nan"
    assert "nan" not in got.text and "one resolution, no uncertainty" in got.text
    for volume in (1700.0, 1662.0 * (1.0 + 0.9 * outcomes.UNLOCATED_MARGIN)):
        assert outcomes._past_end(scene.with_volume(volume), end, "volume") is None
    assert outcomes._past_end(scene.with_volume(1662.0 * (1.0 + 1.1 * outcomes.UNLOCATED_MARGIN)),
                              end, "volume") is not None


def test_an_unstable_sagged_barrel_is_followed_from_larger_drops_to_a_stable_one():
    # theta 20 deg, Bo 0.0044, V_R 7 (below the weightless roll-up, 8.12), h = 0.25: the
    # direct solve from the symmetric barrel converges on a barrel sagged upwards, unstable
    # (lowest eigenvalue -0.099); the branch of larger drops, followed down from 1.5 x 8.12,
    # reaches the drop stable, sagged downwards, at a lower energy (measured 8.2792 against
    # 8.2926)
    scene = Scene(7.0, 20.0, bond=0.0044, shape="barrel")
    direct = clam3d.solve(scene, method="mesh", edge_length=0.25, fallbacks=False)
    assert direct.converged and direct.stable is False and direct.centroid[2] > 0.0
    eq = clam3d.solve(scene, method="mesh", edge_length=0.25)
    check_outcome(eq)
    assert eq.outcome == "converged" and eq.stable is True and eq.centroid[2] < 0.0
    assert eq.energy < direct.energy
    assert "branch of larger drops" in eq.reason and "found first is unstable" in eq.reason


def test_the_bo_route_starts_again_from_a_lighter_drop_when_it_fails(monkeypatch):
    # measured: the barrel of V_R 5 at theta 5 deg, Bo 0.1 stops converging at Bo 0.0053 from
    # 0.005 x Bo, and from 0.0005 x Bo reaches 0.0076 where its contact lines meet on top
    starts = []

    def route(scene, parameter, origin, run, known_end=None, why=None):
        starts.append(origin)
        return outcomes._Answer("failed" if len(starts) == 1 else "turned", f"from {origin:g}")

    monkeypatch.setattr(outcomes, "_follow_route", route)
    run = outcomes._Run(None, {}, "barrel", math.inf)
    scene = Scene(5.0, 5.0, bond=0.1, shape="barrel")
    answer = outcomes._bond_route(scene, run)
    assert answer.kind == "turned" and starts == pytest.approx([0.005, 0.0005])
    # both fail: one failure that says what each start did
    starts.clear()
    monkeypatch.setattr(outcomes, "_follow_route", lambda scene, parameter, origin, run:
                        starts.append(origin) or outcomes._Answer("failed", f"from {origin:g}"))
    answer = outcomes._bond_route(scene, run)
    assert answer.kind == "failed" and answer.text == "from 0.005; from 0.0005"
