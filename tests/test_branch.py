"""Branch following and branch ends: the locators on branches with a known end, the exact
roll-up, the mesh path against it, detachment, and bad input."""

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

import barrel
import clam3d
from clam3d.branch import BOND_START, follow, start_state, tangent
from clam3d.limits import fold_from_eigenvalues, limit, refine_end
from clam3d.mesh import Mesh
from clam3d.meshsolve import solve_mesh


def _fold(v_star, a=0.2):
    """A synthetic branch with a fold at v_star: equilibria for v < v_star only, the lowest
    eigenvalue sqrt(a (v_star - v)) (the saddle-node normal form)."""
    def evaluate(v):
        return (1, math.sqrt(a * (v_star - v))) if v < v_star else (-1, math.nan)
    return evaluate


def test_fold_locator_on_a_synthetic_fold():
    evaluate = _fold(3.7)
    history = [(v, evaluate(v)[1]) for v in (2.6, 2.8, 3.0)]
    found = refine_end(evaluate, "fold", 3.0, 4.0, history=history, tolerance=0.005)
    # the bracket shrinks to the tolerance and still holds the fold ...
    assert found.good < 3.7 <= found.bad and found.bad - found.good <= 0.005 * found.good
    # ... and the square-root fit of lambda^2 (exactly linear here) lands on it, far inside
    # the bracket's half-width: a midpoint would be off by up to 0.009
    assert found.value == pytest.approx(3.7, abs=1e-9)


def test_fold_fit_needs_states_near_the_fold():
    # two states only: no fit (NaN), never a made-up fold
    assert math.isnan(fold_from_eigenvalues([(1.0, 0.5), (2.0, 0.3)], 2.0, 3.0))
    # a zero far outside the bracket: the states are not near a fold
    lam = [(v, 1.0 - 0.01 * v) for v in (0.0, 1.0, 2.0)]
    assert math.isnan(fold_from_eigenvalues(lam, 2.0, 2.5))


def test_a_fold_is_seen_on_the_mode_that_goes_to_zero_not_only_the_lowest():
    # theta 80 deg, Bo 0.001 (measured): the lowest eigenvalue is a soft mode that stays
    # flat; the second falls like sqrt(v* - v). With the lowest alone this read "failed".
    from types import SimpleNamespace

    from clam3d.branch import _no_solution, fold_mode
    v_star = 11445.0
    values = [11050.5, 11170.7, 11231.5, 11262.1]
    states = [SimpleNamespace(eigenvalues=(8.2e-4 - 1e-8 * (v - 11050.5),
                                           math.sqrt(5.67e-9 * (v_star - v)), 0.018))
              for v in values]
    assert fold_mode(states, values, +1.0) == 1
    assert _no_solution(states, values, "volume", 11262.1, 11292.7)[0] == "fold"
    # nothing falls towards zero ahead (the same states followed the other way): no fold
    assert fold_mode(states, values, -1.0) is None
    flat = [SimpleNamespace(eigenvalues=(8.2e-4, 3e-3, 0.018)) for _ in values]
    assert _no_solution(flat, values, "volume", 11262.1, 11292.7)[0] == "failed"


def _stand_in_walk(monkeypatch, converged, scene, **state):
    """A clam3d.branch._Walk on ``scene`` whose corrector is a stand-in: it records each try's
    upkeep in ``tries`` and converges when converged(tries) says so; ``state`` sets the walk's
    own. Returns (walk, tries, start state)."""
    import clam3d.branch as branch
    tries = []

    def correct(scene, guess, sizing, calibration, upkeep, patient=False):
        tries.append(upkeep)
        return SimpleNamespace(converged=converged(tries), events=(), morphology="clamshell",
                               eigenvalues=(0.1,), newton_steps=10, chord_steps=0, vertices=None,
                               faces=None, reason="stand-in")

    monkeypatch.setattr(branch, "_correct", correct)
    monkeypatch.setattr(branch, "predict", lambda eq, mesh, energy, parameter, delta,
                        sizing: (None, delta))
    monkeypatch.setattr(branch, "energy_of", lambda scene: None)
    monkeypatch.setattr(branch, "film_of", lambda scene, eq: math.nan)
    monkeypatch.setattr(branch.Mesh, "from_faces", staticmethod(lambda v, f: None))
    start = SimpleNamespace(eigenvalues=(0.1,))
    walk = object.__new__(branch._Walk)
    walk.__dict__.update(scene=scene, parameter="volume", to=200.0, first=0.1,
                         keep_meshes=True, direction=1.0, sizing=None, calibration=math.nan,
                         mesh=None, current=start, tail=[], solves=1, retrying=False,
                         patient=False)
    walk.__dict__.update(state)
    walk.states = [start] * len(walk.values)
    walk.films = [math.nan] * len(walk.values)
    return walk, tries, start


def test_a_step_that_fails_with_upkeep_is_tried_again_without_it(monkeypatch):
    # theta 30 deg, Bo 0.001 (measured): a branch at small steps ended on its first failed
    # solve, one with mesh upkeep, which creeps where the same step without upkeep converges
    walk, tries, start = _stand_in_walk(
        monkeypatch, lambda tries: not tries[-1],
        clam3d.Scene(100.0, 30.0, bond=0.001, shape="clamshell"),
        size=0.1 / 60.0, value=100.0, values=[97.0, 98.0, 99.0, 100.0])
    # the fourth state's step carries upkeep; its failure is no reason to end the branch
    assert walk.step() is None and tries == [True]
    assert walk.step() is None and tries == [True, False]
    assert walk.values[-1] > 100.0 and len(walk.states) == 5
    # not in Bo (RETRY_WITHOUT_UPKEEP): there the step is halved, here below its minimum, so
    # it is tried once more, patiently (clam3d.branch.STATE_STALLS) and as a retry without
    # upkeep, which this stand-in converges
    walk.__dict__.update(parameter="bond", to=0.01, value=0.001, size=0.2 / 60.0,
                         first=0.2, states=[start] * 4, values=[7e-4, 8e-4, 9e-4, 1e-3],
                         retrying=False)
    assert walk.step() is None and walk.patient and tries == [True, False, True]
    assert walk.step() is None and not walk.patient and tries == [True, False, True, False]


def test_the_smallest_step_is_tried_once_more_recovering_from_stalls(monkeypatch):
    # theta 80 deg, Bo 0.0044 (measured): with correctors that end at their first stall, the
    # pendant branch failed early and the point fell back on the barrel route; its corrector
    # allowed to recover from stalls (as every corrector was before) goes on
    import clam3d.branch as branch
    walk, tries, _ = _stand_in_walk(
        monkeypatch, lambda tries: True,
        clam3d.Scene(1000.0, 80.0, bond=0.0044, shape="clamshell"),
        size=0.1 / 60.0, value=1000.0, values=[1000.0], first=0.1, to=2000.0)
    patience = []

    def correct(scene, guess, sizing, calibration, upkeep, patient=False):
        patience.append(patient)
        return SimpleNamespace(converged=patient, events=(), morphology="clamshell",
                               eigenvalues=(0.1,), newton_steps=10, chord_steps=0,
                               vertices=None, faces=None, reason="stand-in")

    monkeypatch.setattr(branch, "_correct", correct)
    assert walk.step() is None and patience == [False] and walk.patient   # at its minimum
    assert walk.step() is None and patience == [False, True] and not walk.patient
    assert walk.values[-1] > 1000.0 and len(walk.states) == 2
    # a patient try that fails too ends the branch
    monkeypatch.setattr(branch, "_correct", lambda *a, **k: SimpleNamespace(
        converged=False, events=(), morphology="clamshell", eigenvalues=(0.1,),
        newton_steps=25, chord_steps=0, vertices=None, faces=None, reason="stalled"))
    walk.size = 0.1 / 60.0
    assert walk.step() is None and walk.patient
    assert walk.step()[0] in ("failed", "fold")


def test_at_a_small_contact_angle_every_try_is_upkept_and_none_is_retried_without(
        monkeypatch):
    # theta 5 deg, Bo 0.1 (measured, clam3d.branch.EVERY_STATE_BELOW): a pendant clamshell
    # whose states were upkept every fourth step, and stepped again without upkeep where
    # that failed, stiffened on its unkept mesh and never located its fold
    walk, tries, _ = _stand_in_walk(
        monkeypatch, lambda tries: len(tries) != 2,
        clam3d.Scene(50.0, 5.0, bond=0.1, shape="clamshell"),
        size=0.1, value=50.0, values=[50.0])
    assert walk.step() is None and walk.values[-1] == pytest.approx(55.0)   # upkept: 5 deg
    assert walk.step() is None and walk.values[-1] == pytest.approx(55.0)   # failed: halved
    assert walk.size == pytest.approx(0.05)
    assert walk.step() is None and walk.values[-1] == pytest.approx(57.75)
    assert tries == [True, True, True]
    # at 30 deg the same walk upkeeps only every UPKEEP_EVERY-th state, and never a retry
    walk.scene = clam3d.Scene(50.0, 30.0, bond=0.1, shape="clamshell")
    assert not walk._every_state(57.75)
    assert walk.step() is None and tries == [True, True, True, False]   # a 4th state
    assert walk.step() is None and tries == [True, True, True, False, True]   # and a 5th
    # a branch in contact angle is judged at the angle it steps to (and 180 deg less it)
    walk.parameter = "contact_angle"
    assert walk._every_state(12.0) and walk._every_state(170.0)
    assert not walk._every_state(14.0) and not walk._every_state(166.0)


def test_crossing_locator_on_a_synthetic_crossing():
    # a transversal crossing at 17.83 with curvature: the secant, safeguarded, converges
    # in far fewer evaluations than bisection (which needs ~13 for 1e-3 of 10)
    def evaluate(v):
        lam = 0.01 * (v - 17.83) + 0.002 * (v - 17.83) ** 2
        return (1 if lam > 0 else -1), lam

    found = refine_end(evaluate, "lost stability", 25.0, 15.0, lowest_good=evaluate(25.0)[1],
                       lowest_bad=evaluate(15.0)[1], tolerance=1e-3)
    assert found.value == pytest.approx(17.83, abs=1e-4)
    assert found.evaluations <= 10


def test_exact_limit_is_the_roll_up_without_a_mesh(monkeypatch):
    import clam3d.branch as branch

    monkeypatch.setattr(branch, "follow", lambda *a, **k: pytest.fail("a branch was followed"))
    lim = limit(clam3d.Scene(40.0, 30.0), "volume", -1)
    assert lim.method == "exact" and lim.kind == "lost stability"
    assert lim.value == barrel.rollup_volume(30.0)
    # followed up in V the barrel never rolls up at Bo = 0: no end, said so
    up = limit(clam3d.Scene(40.0, 30.0), "volume", +1)
    assert up.kind == "none" and math.isnan(up.value) and "stays stable" in up.reason
    # in the contact angle: the angle whose roll-up volume is this barrel's
    angle = limit(clam3d.Scene(100.0, 40.0), "contact_angle", +1)
    assert barrel.rollup_volume(angle.value) == pytest.approx(100.0, rel=1e-9)


def test_tangent_predicts_the_next_state():
    # the tangent of the linearised equations moves a converged barrel towards the next
    # volume: its start is closer than the old state (measured 1.7x smaller KKT residual at
    # every step size; the stability frame's tangential carry, which keeps the contact row
    # healthy over many steps, leaves a first-order tangential part in the discrete residual)
    scene = clam3d.Scene(40.0, 30.0)
    eq = clam3d.solve_mesh(scene, edge_length=0.3, stability=False)
    mesh = Mesh.from_faces(eq.vertices, eq.faces)
    from clam3d.branch import energy_of
    from clam3d.newton import _residual, displace, frame

    energy = energy_of(scene)
    dt, dp, (dirs, conormal) = tangent(mesh, energy, eq.pressure, "volume", 30.0)
    d0, c0, a0 = frame(mesh)
    for dv in (0.8, 0.2):
        guess = displace(mesh, dirs, conormal, dt * dv)
        d, c, a = frame(guess)
        predicted = _residual(guess, energy, 40.0 + dv, eq.pressure + dp * dv, d, c, a)[0]
        plain = _residual(mesh, energy, 40.0 + dv, eq.pressure, d0, c0, a0)[0]
        assert predicted < plain / 1.5, (dv, predicted, plain)
        # and the predicted start holds the volume asked for to first order
        from clam3d.newton import closed_terms
        assert closed_terms(guess, energy)["volume"] == pytest.approx(40.0 + dv, abs=0.05 * dv)


def test_follow_reaches_its_target_and_states_are_complete():
    scene = clam3d.Scene(40.0, 30.0)
    b = follow(scene, "volume", 36.0, edge_length=0.3, step=0.05)
    assert b.end == "reached" and b.values[-1] == 36.0 and b.values[0] == 40.0
    assert all(eq.converged and eq.morphology == "barrel" and eq.stable for eq in b.states)
    assert np.all(np.diff(b.values) < 0)
    frame = b.to_frame()
    assert list(frame["volume [r^3]"]) == list(b.values)
    exact = barrel.from_volume(np.array(b.values), 30.0).energy
    # h = 0.3 on a barrel of thickness ~1.1: relative error ~3e-3 (C (h/n)^2, C ~ 0.16)
    assert np.allclose(frame["energy [gamma r^2]"], exact, rtol=6e-3)
    assert (frame["energy_error [gamma r^2]"] > 0).all()


@pytest.mark.parametrize("kwargs, match", [
    (dict(parameter="size", direction=-1), "parameter must be one of"),
    (dict(parameter="volume", direction=0), "direction must be"),
    (dict(parameter="volume", direction=-1, to=50.0), "not on the - side"),
    (dict(parameter="volume", direction=-1, tolerance=0.5), "tolerance"),
    (dict(parameter="volume", direction=-1, method="evolver"), "method"),
])
def test_limit_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        limit(clam3d.Scene(40.0, 30.0), **kwargs)


def test_follow_rejects_what_it_cannot_follow():
    with pytest.raises(ValueError, match="shape"):
        follow(clam3d.Scene(40.0, 30.0, shape="auto"), "volume", 30.0)
    with pytest.raises(ValueError, match="along the fiber"):
        follow(clam3d.Scene(40.0, 30.0, bond=0.01, gravity=(-1.0, 0.0, 0.0)), "volume", 30.0)
    with pytest.raises(ValueError, match="to must be"):
        follow(clam3d.Scene(40.0, 30.0), "volume", 40.0)
    with pytest.raises(ValueError, match="volume"):
        follow(clam3d.Scene(40.0, 30.0), "volume", -5.0)


@pytest.mark.parametrize("args, match", [((30.0, 0.0), "bond must be > 0"),
                                         ((180.0, 0.01), "contact_angle"),
                                         ((float("nan"), 0.01), "contact_angle")])
def test_detachment_rejects_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        clam3d.detachment_volume(*args)
    with pytest.raises(ValueError, match="tilt"):
        clam3d.detachment_volume_si(4e-4, 30.0, tilt=30.0)


@pytest.mark.parametrize("resolutions", [1, 4, 2.5, True, None])
def test_detachment_rejects_resolutions_other_than_two_or_three(resolutions):
    with pytest.raises(ValueError, match="resolutions must be 2 or 3"):
        clam3d.detachment_volume(30.0, 0.01, resolutions=resolutions)


@pytest.mark.parametrize("resolutions", [None, 3])
def test_detachment_locates_its_folds_at_the_resolutions_asked(monkeypatch, resolutions):
    # two by default (RESOLUTIONS; the stored table's three-level folds agree with their
    # first two levels' estimate); three when asked for, to check the observed order
    import clam3d.detachment as det
    asked = []

    def limit(scene, parameter, direction, **options):
        asked.append(options["min_resolutions"])
        return det.Limit(5000.0, 20.0, "fold", parameter, direction, "mesh", True, "fold",
                         branch=SimpleNamespace(states=(1,), values=[1000.0, 5000.0]))

    monkeypatch.setattr(det, "limit", limit)
    options = {} if resolutions is None else {"resolutions": resolutions}
    lim = det.detachment_volume(30.0, 0.001, max_time=60.0, **options)
    assert lim.kind == "fold" and lim.value == 5000.0
    assert asked == [det.RESOLUTIONS if resolutions is None else resolutions]
    assert det.RESOLUTIONS == 2


def test_the_detach_command_passes_its_resolutions_and_refuses_others(monkeypatch, capsys):
    import clam3d.detachment as det
    from fits.cli import main
    asked = []

    def stand_in(contact_angle, bond, **options):
        asked.append(options["resolutions"])
        return det.Limit(600.0, 3.0, "fold", "volume", 1, "mesh", True, "the fold")

    monkeypatch.setattr(clam3d, "detachment_volume", stand_in)
    assert main(["detach", "--contact-angle", "30", "--bond", "0.0218"]) == 0
    assert main(["detach", "--bond", "0.0218", "--resolutions", "3"]) == 0
    assert asked == [2, 3]
    with pytest.raises(SystemExit) as exc:
        main(["detach", "--bond", "0.0218", "--resolutions", "4"])
    assert exc.value.code == 2 and "--resolutions" in capsys.readouterr().err


def _angle_route_fails(note):
    """A stand-in for clam3d.detachment._angle_route that fails, calling ``note()`` first."""
    from clam3d.detachment import _route_failed

    def route(theta, bo, v0, run):
        note()
        return _route_failed("angle route: stand-in failure")
    return route


def test_a_sagging_barrel_that_loses_stability_is_followed_on_as_a_clamshell(monkeypatch):
    # theta 10 deg, Bo 0.001 (measured): no pendant clamshell start converged, the barrel
    # lost stability at 3748 +- 51 and that was stored as the detachment volume
    import clam3d.detachment as det
    from clam3d.limits import Limit
    calls = []

    def stand_in(scene, parameter, direction, **options):
        calls.append((scene.shape, scene.volume))
        if scene.shape == "barrel":
            return Limit(3748.0, 51.0, "lost stability", "volume", 1, "mesh", True, "crossed")
        if len(calls) == 1:   # the first pendant start: did not converge, no states
            return Limit(math.nan, math.nan, "failed", "volume", 1, "mesh", False, "stalled")
        return Limit(20000.0, 80.0, "fold", "volume", 1, "mesh", True, "the fold")

    monkeypatch.setattr(det, "limit", stand_in)
    monkeypatch.setattr(det, "_start_volumes", lambda v0: [v0])
    monkeypatch.setattr(det, "_angle_route",
                        _angle_route_fails(lambda: calls.append(("angle route", None))))
    lim = det.detachment_volume(10.0, 0.001)
    assert (lim.kind, lim.value) == ("fold", 20000.0)
    assert [c[0] for c in calls] == ["clamshell", "angle route", "barrel", "clamshell"]
    assert "angle route: stand-in failure" in lim.reason
    assert calls[-1][1] > 3748.0
    assert "lost stability at V_R = 3748" in lim.reason and "clamshell, followed on" in lim.reason


def test_a_pendant_branch_that_fails_far_below_its_fold_is_no_answer(monkeypatch):
    # theta 10 deg, Bo 0.0044 (measured): the pendant start at V_R 85.7 converged and its
    # branch failed at 86.75, which ended the point without the other routes; a branch that
    # failed beyond the default start (0.3 x 4 pi / Bo) is the answer as before
    import clam3d.detachment as det
    from clam3d.limits import Limit
    calls = []
    v0 = det.DETACH_START * 4.0 * math.pi / 0.0044

    def stand_in(scene, parameter, direction, **options):
        calls.append(scene.shape)
        if scene.shape == "barrel":
            return Limit(3000.0, 30.0, "fold", "volume", 1, "mesh", True, "the barrel's fold")
        branch = SimpleNamespace(states=("a state",), values=(scene.volume, failed_at))
        return Limit(math.nan, math.nan, "failed", "volume", 1, "mesh", False, "stalled",
                     branch=branch)

    monkeypatch.setattr(det, "limit", stand_in)
    monkeypatch.setattr(det, "_start_volumes", lambda v0: [0.1 * v0])
    monkeypatch.setattr(det, "_angle_route",
                        _angle_route_fails(lambda: calls.append("angle route")))
    failed_at = 86.75
    lim = det.detachment_volume(10.0, 0.0044)
    assert calls == ["clamshell", "angle route", "barrel"]
    assert (lim.kind, lim.value) == ("fold", 3000.0)
    assert "failed at 86.75, below" in lim.reason
    calls.clear()
    failed_at = 1.2 * v0
    lim = det.detachment_volume(10.0, 0.0044)
    assert calls == ["clamshell"] and lim.kind == "failed"


def test_where_neither_shape_starts_the_pendant_drop_is_carried_from_a_wider_angle(monkeypatch):
    # theta 5 deg, Bo 0.01 (measured): no pendant clamshell start converged (V_R 377, 126)
    # and the sagging barrel's branch failed at 549; carried from 20 deg at V_R 1200 the
    # pendant clamshell reached 5 deg in 8 steps
    import clam3d.detachment as det
    from clam3d.limits import Limit
    calls, followed = [], []

    def stand_in(scene, parameter, direction, **options):
        calls.append((scene.shape, scene.contact_angle, scene.volume, options.get("start")))
        if options.get("start") is not None:
            return Limit(1600.0, 15.0, "fold", "volume", 1, "mesh", True, "the fold", solves=7)
        return Limit(math.nan, math.nan, "failed", "volume", 1, "mesh", False, "stalled",
                     solves=3)

    def follow(scene, parameter, to, start=None, **options):
        followed.append((parameter, scene.contact_angle, scene.volume, to, start))
        starts = start is not None or parameter == "volume" or not grow
        last = SimpleNamespace(scene=SimpleNamespace(contact_angle=to if parameter ==
                                                     "contact_angle" else 30.0))
        return SimpleNamespace(end="reached" if starts else "failed",
                               states=("a state",) if starts else (), reason="stalled",
                               sizing=0.4, last_mesh=None, tail=((to, last, None),), solves=2)

    monkeypatch.setattr(det, "limit", stand_in)
    monkeypatch.setattr(det, "_start_volumes", lambda v0: [v0])
    monkeypatch.setattr(det.br, "follow", follow)
    target = det.ANGLE_ROUTE_VOLUME * det.seed_estimate(5.0, 0.01)
    for grow in (False, True):
        followed.clear()
        calls.clear()
        lim = det.detachment_volume(5.0, 0.01)
        assert (lim.kind, lim.value) == ("fold", 1600.0), lim.reason
        # started at 30 deg at the target (or grown there from the start volume when that
        # start fails), then carried to 5 deg at that volume
        steps = [f[:4] for f in followed]
        assert steps[0] == ("contact_angle", 30.0, target, 5.0)
        if grow:
            assert steps[1:] == [("volume", 30.0, pytest.approx(377.0, rel=1e-3), target),
                                 ("contact_angle", 30.0, target, 5.0)]
            assert followed[-1][4] is not None
        else:
            assert len(steps) == 1
        # the angle route first below ANGLE_ROUTE_FROM; it located the fold, so no barrel
        assert [c[:2] for c in calls] == [("clamshell", 5.0), ("clamshell", 5.0)]
        assert calls[-1][2] == target and calls[-1][3].scene.contact_angle == 5.0
        assert "angle route (from 30 deg" in lim.reason and "reached 5 deg" in lim.reason
        assert "barrel route" not in lim.reason
        # the point's solves are every route's: two limits (3 + 7) and the branches
        assert lim.solves == 10 + 2 * len(followed)

    # carried in angle, the clamshell closes round the fiber: stated, not a made-up fold
    def closes(scene, parameter, to, **options):
        return SimpleNamespace(end="topological change", states=("a state",),
                               reason="contact line closed round the fiber", sizing=0.4,
                               last_mesh=None, solves=4)

    monkeypatch.setattr(det.br, "follow", closes)
    calls.clear()
    lim = det.detachment_volume(5.0, 0.01)
    assert lim.kind == "failed" and math.isnan(lim.value)
    assert "did not reach 5 deg (contact line closed round the fiber" in lim.reason
    # then the barrel route, whose failure is the answer
    assert [c[0] for c in calls] == ["clamshell", "barrel"]
    assert lim.reason.index("did not reach 5 deg") < lim.reason.index("barrel route")
    assert lim.solves == 3 + 4 + 3     # a failed route still counts what it spent
    # not at angles from ANGLE_ROUTE_FROM up: the barrel route's failure is the answer
    calls.clear()
    lim = det.detachment_volume(40.0, 0.01)
    assert lim.kind == "failed" and "angle route" not in lim.reason
    assert all(c[3] is None for c in calls)


def test_the_angle_route_grows_its_start_only_from_smaller_drops(monkeypatch):
    # a start volume at or above the target would be a branch of zero length (follow refuses)
    import clam3d.detachment as det
    grown_from = []

    def follow(scene, parameter, to, **options):
        grown_from.append((scene.volume, to))
        return SimpleNamespace(end="failed", states=(), reason="stalled", solves=1)

    monkeypatch.setattr(det.br, "follow", follow)
    at = clam3d.Scene(100.0, 30.0, bond=50.0, shape="clamshell")
    run = det._Run(tolerance=0.01, edge_length=None, max_solves=10, max_time=60.0)
    spent = run.spent
    start, why = det._grown(at, 300.0, run)
    assert start is None and "stalled" in why
    assert spent == [1] * len(grown_from)
    assert grown_from and all(v < 100.0 and to == 100.0 for v, to in grown_from)


def test_limit_from_a_given_start_needs_its_mesh_and_resolution():
    scene = clam3d.Scene(60.0, 30.0, bond=0.1, shape="clamshell")
    with pytest.raises(ValueError, match="start must be a converged state"):
        limit(scene, "volume", 1, start=SimpleNamespace(vertices=np.zeros((3, 3))))
    with pytest.raises(ValueError, match="start must be a converged state"):
        limit(scene, "volume", 1, start=SimpleNamespace(vertices=None), edge_length=0.4)


def test_seed_estimate_is_the_seed_correlation():
    import clam3d.detachment as det
    # the seed's Eq. 8 and its point 3425 at Bo 0.0044, 30 deg (rounded coefficients)
    assert det.seed_estimate(30.0, 0.0044) == pytest.approx(3425.0, rel=2e-3)
    assert det.seed_estimate(0.0, 0.01) == pytest.approx(7.98 * 0.01 ** -1.129)


def test_a_drop_that_falls_off_small_is_started_small(monkeypatch):
    # theta 150 deg, Bo 0.1 (measured): the fold is at V_R 2.64 +- 0.08; the default start
    # (0.3 x 4 pi / Bo = 37.7) and a third of it lie past it, with no pendant state
    import clam3d.detachment as det
    from clam3d.limits import Limit
    tried = []

    def stand_in(scene, parameter, direction, **options):
        tried.append((scene.shape, scene.volume))
        if scene.shape == "clamshell" and scene.volume < 2.64:
            return Limit(2.64, 0.08, "fold", "volume", 1, "mesh", True, "the fold",
                         branch=SimpleNamespace(states=("a pendant state",)))
        return Limit(math.nan, math.nan, "failed", "volume", 1, "mesh", False, "stalled")

    monkeypatch.setattr(det, "limit", stand_in)
    lim = det.detachment_volume(150.0, 0.1)
    assert (lim.kind, lim.value) == ("fold", 2.64), lim.reason
    assert tried[0] == ("clamshell", pytest.approx(0.3 * 4.0 * math.pi / 0.1))
    assert all(shape == "clamshell" for shape, _ in tried)   # no barrel route needed
    assert min(v for _, v in tried) >= det.MIN_START


@pytest.mark.slow
def test_a_hydrophobic_pendant_drop_falls_off_below_v_r_5():
    # theta 150 deg, Bo 0.1: the V_R 5 clamshell's branch in Bo folds at 0.0615 +- 0.0009
    # (the robustness grid), so the branch in volume at Bo 0.1 must fold below V_R 5;
    # measured 2.66 +- 0.11 from the start at 1.26 (2.64 +- 0.08 from one at 2; the three
    # larger starts lie past the fold; 2 to 7 minutes)
    lim = clam3d.detachment_volume(150.0, 0.1, tolerance=0.01, max_time=900.0)
    assert lim.kind == "fold", lim.reason
    assert 1.0 < lim.value < 5.0 and lim.uncertainty < 0.1 * lim.value, lim.reason



@pytest.mark.slow
def test_a_nearly_wetting_pendant_drop_detaches_where_the_seeds_correlation_says():
    # theta 5 deg, Bo 0.1: the pendant clamshell's fold (at stop 37, located at three
    # resolutions: measured 111.7 +- 3.8 in 73 s, and in another run 111.30 +- 0.32 in
    # 324 s, its h = 0.52 branch failing early; before EVERY_STATE_BELOW every route
    # failed; two resolutions by default since stop 41). The seed's Eq. 8
    # gives 107.2 there, extrapolated beyond its range (theta >= 10 deg, Bo <= 0.0218):
    # hence 10 %, not its 1 % fit
    import clam3d.detachment as det
    lim = clam3d.detachment_volume(5.0, 0.1, tolerance=0.01, max_time=900.0)
    assert lim.kind == "fold", lim.reason
    assert lim.value == pytest.approx(det.seed_estimate(5.0, 0.1), rel=0.1), lim.reason
    assert lim.uncertainty < 0.06 * lim.value, lim.reason


@pytest.mark.slow
@pytest.mark.parametrize("theta", [30.0, 60.0])
def test_mesh_roll_up_matches_the_exact_limit(theta):
    # acceptance: the barrel followed down in V on the mesh ends where barrel.rollup_volume
    # says, within 0.5 %, its uncertainty covering the difference
    exact = barrel.rollup_volume(theta)
    start = clam3d.Scene(2.2 * exact if theta < 45 else 1.4 * exact, theta)
    lim = limit(start, "volume", -1, method="mesh")
    assert lim.kind == "lost stability" and lim.method == "mesh"
    assert abs(lim.value / exact - 1) <= 5e-3, (lim.value, exact)
    assert abs(lim.value - exact) <= lim.uncertainty, (lim.value, lim.uncertainty, exact)


def _fake_levels(monkeypatch, values, halfwidth=0.0):
    """clam3d.limits' finer-level search replaced by a stand-in whose level k finds the end
    at values[k] (a branch end converging like h^2): only the control of the levels runs."""
    import clam3d.limits as lim_mod
    calls = {"locate": 0}

    class _B:
        sizing = None
        tail = ()

    def fake_near_end(branch):
        return lim_mod._Near(None, 0.0, None, None, 1.0, None, [], branch=_B())

    def fake_finer(scene, parameter, kind, branch, coarse, max_solves, deadline):
        return lim_mod._Near(None, 0.0, None, None, 1.0, None, [], solves=1, branch=_B()), ""

    def fake_locate(scene, parameter, kind, near, tolerance, deadline, max_solves):
        k = calls["locate"]
        calls["locate"] += 1
        return {"value": values[k], "halfwidth": halfwidth, "solves": 2, "edge_length": 0.8 / 2 ** k}

    monkeypatch.setattr(lim_mod, "_near_end", fake_near_end)
    monkeypatch.setattr(lim_mod, "_finer", fake_finer)
    monkeypatch.setattr(lim_mod, "_locate", fake_locate)
    return lim_mod, calls


def test_a_third_resolution_when_two_leave_the_end_uncertain(monkeypatch):
    # ends at h = 0.8, 0.4, 0.2 of 1000 + 160 h^2: two levels give +- 25.6 (2.6 %), three +- 6.4
    ends = [1000.0 + 160.0 * h * h for h in (0.8, 0.4, 0.2)]
    lim_mod, calls = _fake_levels(monkeypatch, ends)
    located, solves, note = lim_mod._locate_levels(None, "volume", "fold", None, 0.01,
                                                   math.inf, 100, 0)
    assert len(located) == 3 and calls["locate"] == 3 and note == ""
    value, unc = lim_mod._richardson(located[-2], located[-1])
    assert value == pytest.approx(1000.0, rel=1e-12) and unc == pytest.approx(6.4, rel=1e-12)


def test_two_resolutions_suffice_within_the_tolerance(monkeypatch):
    ends = [1000.0 + 160.0 * h * h for h in (0.8, 0.4, 0.2)]
    lim_mod, calls = _fake_levels(monkeypatch, ends)
    located, _, note = lim_mod._locate_levels(None, "volume", "fold", None, 0.03, math.inf,
                                              100, 0)
    assert len(located) == 2 and calls["locate"] == 2 and note == ""


def test_an_end_still_uncertain_at_the_last_resolution_says_so(monkeypatch):
    ends = [1000.0 + 1600.0 * h * h for h in (0.8, 0.4, 0.2)]   # +- 64 at three levels
    lim_mod, _ = _fake_levels(monkeypatch, ends)
    located, _, note = lim_mod._locate_levels(None, "volume", "fold", None, 0.01, math.inf,
                                              100, 0)
    assert len(located) == lim_mod.MAX_LIMIT_LEVELS
    assert "exceeds the tolerance" in note and "resolutions at most" in note
    # and when the budget is gone, no finer level is started
    lim_mod, calls = _fake_levels(monkeypatch, ends)
    located, _, note = lim_mod._locate_levels(None, "volume", "fold", None, 0.01,
                                              time.perf_counter() - 1.0, 100, 0)
    assert len(located) == 2 and "overrun the budget" in note


def test_an_end_within_the_tolerance_but_short_of_the_asked_resolutions_says_that(monkeypatch):
    # two levels within 1 % (1010.24, 1002.56: +- 2.56 of 1000) with three asked for and no
    # budget for the third: the note must not claim the tolerance was missed (it said so at
    # (20 deg, Bo 0.001), +- 105 of 21490)
    ends = [1000.0 + 16.0 * h * h for h in (0.8, 0.4, 0.2)]
    lim_mod, _ = _fake_levels(monkeypatch, ends)
    located, _, note = lim_mod._locate_levels(None, "volume", "fold", None, 0.01,
                                              time.perf_counter() - 1.0, 100, 0,
                                              min_resolutions=3)
    assert len(located) == 2 and "not the 3 asked for" in note
    assert "exceeds the tolerance" not in note and "overrun the budget" in note


def test_the_next_levels_cost_grows_with_the_time_per_solve():
    import clam3d.limits as lim_mod
    # theta 40 deg, Bo 0.001: 0.7 s a solve at h = 0.8, 6 s at h = 0.4; LEVEL_COST the floor
    assert lim_mod._level_cost([0.7, 6.0]) == pytest.approx(6.0 / 0.7)
    assert lim_mod._level_cost([1.0, 2.0]) == lim_mod.LEVEL_COST
    assert lim_mod._level_cost([math.nan, 2.0]) == lim_mod.LEVEL_COST


def test_a_third_level_is_not_started_when_its_solves_would_overrun(monkeypatch):
    # the coarse states took 1 ms a solve, the second level ~17 ms (a 50 ms level of three
    # solves): 17 x the cost predicts ~0.8 s for a third, past a deadline 0.5 s away, where
    # LEVEL_COST x 50 ms alone (0.25 s) would have started it. The second level's branch runs
    # to its end (no deadline), a third's would stop at the deadline.
    ends = [1000.0 + 1600.0 * h * h for h in (0.8, 0.4, 0.2)]
    lim_mod, calls = _fake_levels(monkeypatch, ends)
    state = type("Eq", (), {"wall_time": 1e-3})()
    tail_branch = type("B", (), {"sizing": None, "tail": ((0.0, state, None),) * 3})()
    monkeypatch.setattr(lim_mod, "_near_end", lambda branch: lim_mod._Near(
        None, 0.0, None, None, 1.0, None, [], branch=tail_branch))
    deadlines = []

    def slow_finer(scene, parameter, kind, branch, coarse, max_solves, deadline):
        deadlines.append(deadline)
        time.sleep(0.05)
        return lim_mod._Near(None, 0.0, None, None, 1.0, None, [], solves=1,
                             branch=tail_branch), ""

    monkeypatch.setattr(lim_mod, "_finer", slow_finer)
    located, _, note = lim_mod._locate_levels(None, "volume", "fold", None, 0.01,
                                              time.perf_counter() + 0.5, 100, 0)
    assert len(located) == 2 and "overrun the budget" in note, note
    assert deadlines == [math.inf]
    # with time for it, the third level runs, its branch held to the deadline
    lim_mod, _ = _fake_levels(monkeypatch, ends)
    monkeypatch.setattr(lim_mod, "_near_end", lambda branch: lim_mod._Near(
        None, 0.0, None, None, 1.0, None, [], branch=tail_branch))
    monkeypatch.setattr(lim_mod, "_finer", slow_finer)
    deadlines.clear()
    deadline = time.perf_counter() + 100.0
    located, _, _ = lim_mod._locate_levels(None, "volume", "fold", None, 0.01, deadline, 100, 0)
    assert len(located) == 3 and deadlines == [math.inf, deadline]


def test_the_second_level_stops_at_its_late_deadline(monkeypatch):
    # the second level may run past the deadline, to ``late`` (SECOND_LEVEL_GRACE), and no
    # further: its branch and its location get ``late``, and a third level is not started
    # past the deadline. Measured: theta 20 deg, Bo 0.001 (600 s) ran 1660 s in an
    # unbounded second level at h = 0.1
    ends = [1000.0 + 1600.0 * h * h for h in (0.8, 0.4, 0.2)]
    lim_mod, _ = _fake_levels(monkeypatch, ends)
    finer_deadlines, locate_deadlines = [], []

    def finer(scene, parameter, kind, branch, coarse, max_solves, deadline):
        finer_deadlines.append(deadline)
        return lim_mod._Near(None, 0.0, None, None, 1.0, None, [], solves=1,
                             branch=type("B", (), {"sizing": None, "tail": ()})()), ""

    real_locate = lim_mod._locate

    def locate(scene, parameter, kind, near, tolerance, deadline, max_solves):
        locate_deadlines.append(deadline)
        return real_locate(scene, parameter, kind, near, tolerance, deadline, max_solves)

    monkeypatch.setattr(lim_mod, "_finer", finer)
    monkeypatch.setattr(lim_mod, "_locate", locate)
    deadline = time.perf_counter() - 1.0
    late = deadline + 1e6
    located, _, note = lim_mod._locate_levels(None, "volume", "fold", None, 0.01, deadline,
                                              100, 0, late=late)
    assert finer_deadlines == [late] and locate_deadlines == [deadline, late]
    assert len(located) == 2 and "overrun the budget" in note


def test_a_finer_level_is_not_started_past_its_deadline():
    import clam3d.limits as lim_mod
    # nothing is solved: the branch, scene and bracket are never looked at
    near, why = lim_mod._finer(None, "volume", "fold", None, None, 100,
                               deadline=time.perf_counter() - 1.0)
    assert near is None and "budget" in why


def test_a_finer_level_without_a_start_is_not_the_coarse_one_again(monkeypatch):
    # stop 17 found the h = 0.2 level of a fold "located" in the h = 0.4 bracket: with no start
    # at the finer resolution the coarse mesh had been re-solved as it was. Now no start means
    # no finer location: the uncertainty is unknown (NaN), never the bracket alone.
    ends = [1000.0 + 160.0 * h * h for h in (0.8, 0.4, 0.2)]
    lim_mod, calls = _fake_levels(monkeypatch, ends)

    class _S:
        h = 0.8

        def scaled(self, f):
            return type("S", (), {"h": self.h * f})()

    monkeypatch.setattr(lim_mod, "_near_end", lambda branch: lim_mod._Near(
        _S(), 0.0, None, None, 1.0, None, [], branch=object()))
    monkeypatch.setattr(lim_mod, "_finer", lambda *a: (None, "no state at the finer "
                                                           "resolution to start from"))
    located, _, note = lim_mod._locate_levels(None, "volume", "fold", None, 0.01, math.inf,
                                              100, 0)
    assert len(located) == 2 and calls["locate"] == 1 and "not located" in note
    value, unc = lim_mod._richardson(*located)
    assert math.isnan(unc) and located[1]["edge_length"] == pytest.approx(0.4)


def test_three_resolutions_outside_the_h2_regime_give_the_finest_value_and_a_wider_bar():
    import clam3d.limits as lim_mod
    # the pendant fold at theta 30 deg, Bo 0.0218 at h = 0.8, 0.4, 0.2 before the upkeep fix
    # (clam3d.mesh.SPLIT_PASSES), when stretched edges kept the levels out of the h^2 regime
    located = [{"value": v, "halfwidth": 0.07} for v in (606.798, 593.874, 580.432)]
    value, unc, note = lim_mod._estimate(located)
    assert value == 580.432 and unc == pytest.approx(13.442 + 0.07)
    assert "not in the h^2 regime" in note
    # 575.8 +- 0.4 (a uniform h = 0.28 branch) lies inside; the two-level +- 4.8 did not hold it
    assert abs(575.8 - value) < unc
    # in the h^2 regime the Richardson value stands, and the order is said
    located = [{"value": 1000.0 + 160.0 * h * h, "halfwidth": 0.0} for h in (0.8, 0.4, 0.2)]
    value, unc, note = lim_mod._estimate(located)
    assert value == pytest.approx(1000.0) and "observed order 2.00" in note


def test_a_fold_not_confirmed_at_the_first_pressure_step_is_tried_at_a_smaller_one(monkeypatch):
    # theta 30 deg, Bo 0.0044: no pressure-controlled state converged at the finest level's
    # last step; at a quarter of it three did, on the unstable side. A stand-in branch whose
    # states converge only for steps up to 1e-4 in size.
    import clam3d.limits as lim_mod
    steps = []

    def fake_states(branch, count, step=None):
        steps.append(step)
        ok = abs(step) <= 1e-4
        return [{"pressure": 0.1 + k * step, "volume": 90.0 - k, "energy": 0.0,
                 "converged": ok, "lowest": -1e-3 if ok else math.nan} for k in range(count)]

    monkeypatch.setattr(lim_mod.br, "pressure_states", fake_states)
    fine = {"branch": object(), "last": type("Eq", (), {"volume": 100.0})()}
    past, confirmed = lim_mod._pressure_round(fine, -2.6e-4)
    assert steps == [-2.6e-4, pytest.approx(-6.5e-5)]
    assert lim_mod._fold_confirmed(past, fine["last"]) and confirmed
    # confirmed at once: no second try
    steps.clear()
    lim_mod._pressure_round(fine, -5e-5)
    assert steps == [-5e-5]


def test_a_fold_is_confirmed_on_the_coarsest_level_that_shows_it(monkeypatch):
    # the pressure states are tried level by level, coarsest first, and stop at the first
    # level whose states land on the unstable side; a level that was not located is skipped
    import clam3d.limits as lim_mod
    tried = []

    def level(h, value=100.0):
        states = (type("Eq", (), {"pressure": 0.10})(), type("Eq", (), {"pressure": 0.09})())
        return {"edge_length": h, "value": value,
                "last": type("Eq", (), {"volume": 100.0})(),
                "branch": type("Branch", (), {"states": states, "h": h})()}

    def fake_states(branch, count, step=None):
        tried.append(branch.h)
        ok = {0.8: False, 0.4: True, 0.2: True}[branch.h]
        return [{"pressure": 0.1, "volume": 99.0 - k, "converged": ok, "lowest": -1e-3}
                for k in range(count)]

    monkeypatch.setattr(lim_mod.br, "pressure_states", fake_states)
    coarse = type("Branch", (), {"states": ()})()
    located = [level(0.8), level(0.4), level(0.2)]
    past, confirmed, h = lim_mod._fold_evidence(located, coarse)
    assert confirmed and h == 0.4 and len(past) == lim_mod.FOLD_EVIDENCE_STATES
    assert tried == [0.8, 0.8, 0.4]          # h = 0.8 at both steps, then 0.4; never 0.2
    tried.clear()
    located[0]["value"] = math.nan          # not located: skipped
    located[1] = level(0.4, value=math.nan)
    assert lim_mod._fold_evidence(located, coarse)[1:] == (True, 0.2)
    assert tried == [0.2]
    tried.clear()
    # no level confirms: not confirmed, with the finest level tried
    monkeypatch.setattr(lim_mod.br, "pressure_states", lambda b, n, step=None: [])
    assert lim_mod._fold_evidence([level(0.8), level(0.4)], coarse)[1:] == (
        False, 0.4)


def test_a_sagged_start_the_direct_solve_misses_is_reached_by_continuation_in_bo():
    # theta 15 deg, Bo 0.0218, V_R 13: the barrel sags until its upper film is ~0.15 thick;
    # the direct solve from the weightless barrel stalls, the Bo branch from 0.05 Bo gets there
    scene = clam3d.Scene(13.0, 15.0, bond=0.0218, shape="barrel")
    direct = solve_mesh(scene, edge_length=0.25, max_time=60.0)
    assert not direct.converged  # what the fallback is for
    start = start_state(scene, edge_length=0.25)
    assert start.converged and start.morphology == "barrel" and start.stable is True
    assert f"continuation in Bo from {BOND_START * 0.0218:.3g}" in start.reason
    assert start.residual < 1e-6 and abs(start.volume - 13.0) < 1e-6 * 13.0
    assert start.centroid[2] < -0.1  # sagged: the liquid's centroid well below the axis
    # a state of the same branch: a direct solve from it converges at once and stays there
    again = solve_mesh(scene, edge_length=0.25, initial=Mesh.from_faces(start.vertices,
                                                                        start.faces), upkeep=0)
    assert again.converged and abs(again.energy - start.energy) < 1e-6 * abs(start.energy)


def _stand_in_branch(end, reason, pressures, h=0.8, volumes=None):
    """A clam3d.branch.Branch with stand-in states (pressure, volume; no meshes needed)."""
    from clam3d.branch import Branch
    from clam3d.mesh import Sizing
    volumes = volumes or [600.0 + 10.0 * k for k in range(len(pressures))]
    states = tuple(type("Eq", (), {"pressure": p, "volume": v})()
                   for p, v in zip(pressures, volumes))
    return Branch(clam3d.Scene(volumes[0], 10.0, bond=0.0218, shape="clamshell"), "volume",
                  tuple(volumes), states, end, reason, (volumes[-1], volumes[-1] + 1.0),
                  sizing=Sizing(h, 0.5, 2.0), solves=len(volumes), last_mesh=object(),
                  tail=tuple((v, s, object()) for v, s in zip(volumes, states)))


def test_a_failed_branch_that_folds_under_pressure_control_ends_in_a_fold(monkeypatch):
    # theta 10 deg, Bo 0.0218, h 0.4: the corrector failed at 644.67 without the eigenvalue
    # signature; under pressure control the volume fell again with a negative eigenvalue
    import clam3d.limits as lim_mod
    coarse = _stand_in_branch("failed", "no clamshell converged beyond volume = 630 "
                              "(newton step limit)", [0.20, 0.19, 0.185, 0.18])
    steps = []

    def fake_states(branch, count, step=None):
        steps.append(step)
        return [{"pressure": 0.18 + step, "volume": 631.0, "converged": True, "lowest": 0.01},
                {"pressure": 0.18 + 2 * step, "volume": 620.0, "converged": True,
                 "lowest": -0.002}]

    monkeypatch.setattr(lim_mod.br, "follow", lambda *a, **k: coarse)
    monkeypatch.setattr(lim_mod.br, "pressure_states", fake_states)
    monkeypatch.setattr(lim_mod, "_follow_finer", lambda *a: pytest.fail("followed again"))
    got, solves = lim_mod._follow_to_end(coarse.scene, "volume", +1, 1e4, None, None, 100, 60.0)
    assert got.end == "fold" and "under pressure control" in got.reason and "620" in got.reason
    # the pressure falls along the branch: the step goes on down, half the mean of the last
    # three steps
    assert steps == [pytest.approx(0.5 * (0.18 - 0.20) / 3)]
    assert solves == coarse.solves + 2


def test_a_failed_branch_is_followed_again_on_a_finer_mesh(monkeypatch):
    # at h 0.8 the pressure states fall back along the stable branch (volume down, lowest
    # eigenvalue positive): no fold; the branch is followed again at h 0.4, where it folds
    import clam3d.limits as lim_mod
    coarse = _stand_in_branch("failed", "no clamshell converged beyond volume = 652.8 "
                              "(newton step limit)", [0.20, 0.19, 0.185, 0.18])
    fine = _stand_in_branch("fold", "fold: the branch turns back near volume = 644.7",
                            [0.20, 0.19, 0.185, 0.18], h=0.4)
    monkeypatch.setattr(lim_mod.br, "follow", lambda *a, **k: coarse)
    monkeypatch.setattr(lim_mod.br, "pressure_states", lambda b, n, step=None: [
        {"pressure": 0.18, "volume": 620.0, "converged": True, "lowest": 0.02}])
    monkeypatch.setattr(lim_mod, "_follow_finer", lambda *a: (fine, ""))
    got, solves = lim_mod._follow_to_end(coarse.scene, "volume", +1, 1e4, None, None, 100, 60.0)
    assert got.end == "fold" and got.sizing.h == 0.4
    assert got.reason.startswith("at h = 0.8 the branch failed") and "644.7" in got.reason
    assert solves == coarse.solves + 1 + fine.solves


def test_a_branch_out_of_budget_is_not_followed_again(monkeypatch):
    import clam3d.limits as lim_mod
    coarse = _stand_in_branch("failed", "budget exhausted (80 solves, 300 s) before volume = "
                              "1e4", [0.20, 0.19, 0.185, 0.18])
    monkeypatch.setattr(lim_mod.br, "follow", lambda *a, **k: coarse)
    monkeypatch.setattr(lim_mod.br, "pressure_states", lambda *a, **k: pytest.fail("pressure"))
    monkeypatch.setattr(lim_mod, "_follow_finer", lambda *a: pytest.fail("followed again"))
    got, _ = lim_mod._follow_to_end(coarse.scene, "volume", +1, 1e4, None, None, 100, 60.0)
    assert got is coarse


def test_a_finer_level_that_stops_at_a_corrector_failure_is_not_located(monkeypatch):
    # theta 5 deg, Bo 0.01 (measured): the h = 0.2 short branch stopped at 1473.8 (the
    # contact line crept) where pressure-controlled states go on growing in volume with every
    # eigenvalue positive; that stop had been taken for the finer fold (1411 +- 63)
    import clam3d.limits as lim_mod
    stopped = _stand_in_branch("failed", "no clamshell converged beyond volume = 1473.8 "
                               "(contact line crept)", [0.20, 0.19, 0.185, 0.18], h=0.2,
                               volumes=[1440.0, 1455.0, 1465.0, 1473.8])
    monkeypatch.setattr(lim_mod.br, "pressure_states", lambda b, n, step=None: [
        {"pressure": 0.175, "volume": 1480.0, "converged": True, "lowest": 0.02},
        {"pressure": 0.17, "volume": 1490.0, "converged": True, "lowest": 0.01}])
    got, solves, why = lim_mod._finer_end(stopped, "fold", 1700.0, "volume")
    assert got is None and solves == 2 and "without the signature of an end" in why
    # under pressure control the volume falls again with a negative eigenvalue: a fold
    monkeypatch.setattr(lim_mod.br, "pressure_states", lambda b, n, step=None: [
        {"pressure": 0.175, "volume": 1460.0, "converged": True, "lowest": -0.002}])
    got, solves, why = lim_mod._finer_end(stopped, "fold", 1700.0, "volume")
    assert got.end == "fold" and solves == 1 and why == ""
    # a crossing looked for on a branch in volume is the same zero eigenvalue: the fold
    # confirmed under pressure control counts (theta 50 deg, Bo 0.0218, measured)
    got, solves, why = lim_mod._finer_end(stopped, "lost stability", 1700.0, "volume")
    assert got.end == "fold" and solves == 1 and why == ""
    # in another parameter pressure control is not tried; the search's far end reached is
    # no end either; an end of a branch is taken as it is
    monkeypatch.setattr(lim_mod.br, "pressure_states", lambda *a, **k: pytest.fail("pressure"))
    assert lim_mod._finer_end(stopped, "lost stability", 1700.0, "contact_angle")[0] is None
    reached = _stand_in_branch("reached", "reached", [0.2, 0.19], h=0.2)
    assert "without an end" in lim_mod._finer_end(reached, "fold", 1700.0, "volume")[2]
    folded = _stand_in_branch("fold", "fold (test)", [0.2, 0.19], h=0.2)
    assert lim_mod._finer_end(folded, "fold", 1700.0, "volume") == (folded, 0, "")


def test_a_finer_level_without_an_end_signature_is_followed_again_at_a_smaller_step(
        monkeypatch):
    # theta 50 deg, Bo 0.0044, h = 0.4 (measured): one step of the coarse bracket's width
    # from 3068.6 reached 3099.9 and the corrector failed: two states, no signature; at a
    # quarter of the step the branch shows the fold (3099.7, its lowest eigenvalue falling
    # to zero like the square root of the distance)
    import clam3d.limits as lim_mod
    from clam3d.mesh import Sizing
    stopped = _stand_in_branch("failed", "no clamshell converged beyond volume = 3099.86",
                               [0.1583, 0.1560], h=0.4, volumes=[3068.64, 3099.86])
    folded = _stand_in_branch("fold", "fold: the branch turns back near volume = 3099.74",
                              [0.1583, 0.1570, 0.1561, 0.1558], h=0.4,
                              volumes=[3068.64, 3076.4, 3092.0, 3099.74])
    steps, branches = [], [stopped, folded]

    def fake_follow(scene, parameter, to, *, start, step, max_solves, max_time):
        steps.append(step)
        return branches.pop(0)

    monkeypatch.setattr(lim_mod, "_finer_start", lambda *a: (object(), 3068.64, 1))
    monkeypatch.setattr(lim_mod.br, "follow", fake_follow)
    monkeypatch.setattr(lim_mod, "_fold_under_pressure", lambda b, n: (b, n + 4))
    coarse = {"bracket": (3121.85, 3129.55)}
    branch = type("B", (), {"sizing": Sizing(0.8, 0.5, 2.0)})()
    near, why = lim_mod._finer(folded.scene, "volume", "fold", branch, coarse, 100)
    assert why == "" and near.value == 3099.74 and near.branch is folded
    width = 0.01 * 3121.85 / 3068.64        # relative steps in volume
    assert steps == [pytest.approx(width), pytest.approx(0.25 * width)]
    # neither step shows an end: not located, with the reason
    branches[:] = [stopped, stopped]
    near, why = lim_mod._finer(folded.scene, "volume", "fold", branch, coarse, 100)
    assert near is None and "without the signature of an end" in why


def test_the_finer_level_never_asks_for_a_value_out_of_range():
    # the finer level's search steps back from the branch's earliest state by doubling
    # widths (and aims four widths past the coarse end): from a small start that was
    # V_R -8.7, and a ValueError ended a map point (theta 10 deg, Bo 0.0218, barrel limit)
    import clam3d.limits as lim_mod

    assert lim_mod._in_range("volume", 2.1 - 4.0 * 2.7, 2.1) == pytest.approx(
        lim_mod.RANGE_FLOOR * 2.1)
    assert lim_mod._in_range("bond", -0.001, 0.002) > 0.0
    assert lim_mod._in_range("volume", 50.0, 40.0) == 50.0       # in range: unchanged
    assert lim_mod._in_range("contact_angle", 185.0, 170.0) < 180.0
    assert lim_mod._in_range("contact_angle", -3.0, 5.0) > 0.0
    assert lim_mod._in_range("contact_angle", 42.0, 40.0) == 42.0


def test_a_corrector_landing_on_another_state_is_not_a_loss_of_stability():
    # theta 5 deg, Bo 0 (measured): from V_R 5.635 at h = 0.276 the default steps went
    # 5.07 -> 4.56 -> 4.11, and the state at 4.11 had its lowest eigenvalue at -1.72 after
    # +1.75 (rising along the branch); the map stored a loss of stability at 4.09. With the
    # step halved on such a jump the branch goes on, stable, as it does at steps of 2 %.
    scene = clam3d.Scene(5.635, 5.0, shape="clamshell")
    branch = follow(scene, "volume", 4.0, edge_length=0.276)
    assert branch.end == "reached", branch.reason
    assert all(st.eigenvalues[0] > 0.5 for st in branch.states)
    assert min(branch.values) == pytest.approx(4.0)


def test_a_topological_change_is_taken_only_where_it_remains_at_the_smallest_step(monkeypatch):
    # theta 80 deg, Bo 0.0044 (measured): a step past the pendant clamshell's fold converged
    # on a drop whose contact line closed round the fiber, and the fold was taken for a closure
    import clam3d.branch as branch
    walk, _, _ = _stand_in_walk(
        monkeypatch, lambda tries: True,
        clam3d.Scene(2000.0, 80.0, bond=0.0044, shape="clamshell"),
        size=0.02, value=2000.0, values=[2000.0], first=0.02, to=3000.0)
    targets = []

    def correct(scene, guess, sizing, calibration, upkeep, patient=False):
        targets.append(scene.volume)
        closed = scene.volume > 2030.0
        return SimpleNamespace(converged=not closed, morphology="clamshell",
                               events=("contact line closed round the fiber",) if closed
                               else (), eigenvalues=(0.1,), newton_steps=10, chord_steps=0,
                               vertices=None, faces=None, reason="stand-in")

    monkeypatch.setattr(branch, "_correct", correct)
    assert walk.step() is None and targets == [2040.0]     # closed: halved, not an end
    assert walk.step() is None and walk.values[-1] == pytest.approx(2020.0)
    end = None
    while end is None:
        end = walk.step()
    assert end[0] == "topological change"
    # taken at the smallest step only: the bracket is no wider than it
    assert end[2][1] - end[2][0] <= branch.MIN_STEP_FRACTION * 0.02 * 2030.0 * 1.0001
