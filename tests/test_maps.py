"""fits.maps on stand-in branch ends: what a map claims from the ends it was given."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

import clam3d
from fits import maps


def fake_limit(ends, calls=None):
    """A clam3d.limit stand-in: ``ends[direction]`` is (kind, value, branch values); an end
    past ``to`` is not reached ("none"), as clam3d.limit's branch stops at ``to``."""
    def limit(scene, parameter, direction, to, **kwargs):
        if calls is not None:
            calls.append((scene.volume, direction, to))
        kind, value, values = ends[direction]
        if math.isfinite(value) and direction * (value - to) > 0:
            kind, value = "none", math.nan
        return SimpleNamespace(kind=kind, value=value, uncertainty=0.01 * value,
                               reason=f"stand-in {kind}",
                               branch=SimpleNamespace(values=tuple(values)))
    return limit


def test_a_failed_end_claims_the_window_only_as_far_as_its_branch_got(monkeypatch):
    # the barrel is stable from the start of the default grid at V_R 15.9 on; its branch
    # stopped converging at 13.76 going down (a numerical failure, no end located) and folds
    # at 191.5; upwards it is followed from each start of the grid to the next
    monkeypatch.setattr(maps, "_is_stable", lambda volume, *a: 10.0 < volume < 191.5)
    calls = []
    monkeypatch.setattr(clam3d, "limit", fake_limit({
        -1: ("failed", math.nan, (15.9, 14.3, 13.76)),
        +1: ("fold", 191.5, (15.9, 100.0, 191.0))}, calls))
    crossings, windows, _ = maps.shape_windows("barrel", 0.0218, 15.0)
    assert windows[0] == (13.76, 191.5)  # not (2, 191.5): stability below 13.76 is unknown
    starts = list(maps._grid(2.0, 1000.0, maps.START_GRID)[1:-1])
    assert [round(c[0], 3) for c in calls] == [round(v, 3) for v in starts[1:2] + starts[1:4]]
    assert [round(c[2], 3) for c in calls[1:]] == [round(v, 3) for v in starts[2:5]]
    failed = [c for c in crossings if c.kind == "failed"]
    assert len(failed) == 1 and math.isnan(failed[0].volume)
    # first, so that the map point's reason (each crossing's cut at 200 characters) keeps it
    assert failed[0].reason.startswith("stable as far as V_R = 13.76, where the branch stopped")
    m = maps.MorphologyMap(0.0218, (15.0,), maps.VOLUMES, tuple(crossings),
                           {("barrel", 15.0): windows})
    assert not m.stable("barrel", 15.0, 5.0) and m.stable("barrel", 15.0, 50.0)


def test_a_start_whose_branch_has_no_state_claims_only_the_start(monkeypatch):
    monkeypatch.setattr(maps, "_is_stable", lambda *a: True)
    monkeypatch.setattr(clam3d, "limit", fake_limit({-1: ("failed", math.nan, ()),
                                                     +1: ("failed", math.nan, ())}))
    _, windows, _ = maps.shape_windows("clamshell", 0.0218, 30.0, volumes=(2.0, 1000.0))
    starts = maps._grid(2.0, 1000.0, maps.START_GRID)[1:-1]
    assert windows == [(float(s), float(s)) for s in starts]


def test_the_map_figure_shades_each_cell_with_the_regime_there():
    from matplotlib.collections import QuadMesh

    from fits.figures import REGIME_COLOURS

    angles = (15.0, 25.0, 35.0)
    windows = {("clamshell", t): [(2.0, 600.0)] for t in angles}
    windows[("barrel", 15.0)] = [(13.76, 192.6)]
    fold = [maps.Crossing("clamshell limit", t, 600.0, 1.0, "fold", "below", "stand-in")
            for t in angles]
    m = maps.MorphologyMap(0.0218, angles, (2.0, 1000.0), tuple(fold), windows)
    fig = m.figure()
    cells = [c for c in fig.axes[0].collections if isinstance(c, QuadMesh)]
    assert len(cells) == 1
    grid = np.asarray(cells[0].get_array()).reshape(-1, len(angles))
    names = sorted(REGIME_COLOURS)
    edges = np.exp(np.linspace(np.log(2.0), np.log(1000.0), len(grid) + 1))
    for row, (a, b) in enumerate(zip(edges, edges[1:])):
        v = math.sqrt(a * b)
        assert [names[int(k)] for k in grid[row]] == [m.regime(t, v) for t in angles]
    assert {names[int(k)] for k in grid[:, 0]} == {"clamshell only", "both (unknown preferred)",
                                                   "none"}


def test_a_stored_failed_crossing_reads_back_as_nan():
    import pandas as pd

    failed = maps.Crossing("barrel limit", 15.0, math.nan, math.nan, "failed", "above", "why")
    row = {"contact_angle": 15.0, "curve": "barrel limit", "status": "failed",
           "reason": "why", "windows": [[13.76, 192.6]],
           "crossings": [{**failed.to_dict(), "volume": None, "uncertainty": None}]}  # JSON
    m = maps.map_from_frame(pd.DataFrame([row]), 0.0218, (15.0,), (2.0, 1000.0))
    assert math.isnan(m.crossings[0].volume) and math.isnan(m.crossings[0].uncertainty)
    assert m.windows[("barrel", 15.0)] == [(13.76, 192.6)] and len(m.failures) == 1
    m.figure()  # draws: a NaN crossing is left out of the curves


def test_a_shape_whose_window_was_not_bounded_is_not_called_unstable():
    failed = maps.Crossing("barrel limit", 15.0, math.nan, math.nan, "failed", "above", "why")
    windows = {("clamshell", 15.0): [(2.0, 600.0)], ("barrel", 15.0): [(13.76, 192.6)]}
    known = maps.MorphologyMap(0.0218, (15.0,), (2.0, 1000.0), (), windows)
    unsure = maps.MorphologyMap(0.0218, (15.0,), (2.0, 1000.0), (failed,), windows)
    assert known.regime(15.0, 5.0) == "clamshell only"
    assert unsure.regime(15.0, 5.0) == "clamshell; barrel undetermined"
    assert known.regime(15.0, 50.0) == unsure.regime(15.0, 50.0) == "both (unknown preferred)"
    assert known.regime(15.0, 800.0) == "none" and unsure.regime(15.0, 800.0) == "undetermined"
    assert set(r for *_, r in unsure.regimes(15.0)) <= set(maps.REGIMES) | {
        "both (unknown preferred)"}


def test_an_unstable_state_has_no_energy_for_the_line(monkeypatch):
    # the line compares the shapes where both are stable: a solve that converges on an
    # unstable state of the shape (the barrel sagged upwards near its roll-up under gravity)
    # gives no sample, a stable one (or one whose stability was not judged) does
    for stable, expected in ((False, None), (True, (7.5, 0.01)), (None, (7.5, 0.01))):
        monkeypatch.setattr(clam3d, "solve", lambda scene, **kw: SimpleNamespace(
            converged=True, morphology=scene.shape, stable=stable, energy=7.5,
            energy_error=0.01))
        assert maps._energy(7.0, 20.0, 0.0044, "barrel", 1e-3) == expected


def test_a_coarse_energy_sign_within_its_errors_is_refined_before_it_counts(monkeypatch):
    # a stand-in difference whose coarse values all say "barrel lower" within errors larger
    # than the difference; the finer ones change sign at V_R 30
    asked = []

    def difference(volume, theta, bond, accuracy, **_):
        asked.append(accuracy)
        d = 0.1 * math.log(volume / 30.0)
        return (abs(d) + 0.01, 1.0) if accuracy == maps.START_ACCURACY else (d, 1e-4)

    monkeypatch.setattr(maps, "_difference", difference)
    found = maps.equal_energy(0.0218, 15.0)
    assert maps.ENERGY_ACCURACY in asked
    assert len(found) == 1 and abs(found[0].volume - 30.0) <= found[0].uncertainty + 0.02 * 30
    assert found[0].stable_side == "barrel"  # the difference grows with V: barrel lower above


def test_a_map_point_counts_the_solves_it_made(monkeypatch):
    from clam3d import meshsolve

    def windows(shape, bond, theta, volumes, tolerance, max_time):
        for v in (20.0, 30.0):  # two real (coarse) solves stand for the point's work
            meshsolve.solve_mesh(clam3d.Scene(v, 40.0), edge_length=0.8, stability=False)
        return [], [(2.0, 1000.0)], "stand-in"

    monkeypatch.setattr(maps, "shape_windows", windows)
    point = {"bond": 0.0, "contact_angle": 40.0, "curve": "clamshell limit",
             "volume_min": 2.0, "volume_max": 1000.0, "tolerance": 0.02, "max_time": None}
    out = maps.map_point(point)
    assert out["solves"] == 2
    import pandas as pd

    rows = [{**point, "status": "ok", "reason": "", "crossings": [], "windows": [[2, 1000]],
             "solves": out["solves"], "wall_time": 3.0},
            {**point, "curve": "barrel limit", "status": "ok", "reason": "", "crossings": [],
             "windows": [], "wall_time": 1.0}]  # stored before solves were counted
    effort = maps.map_from_frame(pd.DataFrame(rows), 0.0, (40.0,), (2.0, 1000.0)).effort_frame()
    effort = effort.set_index("curve")
    assert effort.loc["clamshell limit", "solves"] == 2
    assert math.isnan(effort.loc["barrel limit", "solves"])  # unknown, not 0


def test_the_equal_energy_search_is_held_to_where_both_shapes_are_stable(monkeypatch):
    # a stand-in difference E_c - E_b with sign changes at V_R 10 (inside the band where
    # both are stable) and at 300 (outside it, where only one shape is stable)
    asked = []

    def difference(volume, theta, bond, accuracy, **_):
        asked.append(volume)
        return (volume - 10.0) * (volume - 300.0) * 1e-3, 1e-6
    monkeypatch.setattr(maps, "_difference", difference)
    band = maps.overlap_windows([(5.0, 60.0), (400.0, 1000.0)], [(2.0, 200.0)])
    assert band == [(5.0, 60.0)]
    # two branches of one shape overlap (theta 15 deg, Bo 0.0044): one band, searched once
    assert maps.overlap_windows([(4.79, 6.16), (6.09, 408.0)],
                                [(2.0, 95.8), (5.6, 121.1)]) == [(4.79, 121.1)]
    assert maps.overlap_windows([(1.0, 2.0)], [(3.0, 4.0)]) == []
    found = maps.equal_energy(0.0218, 15.0, within=band)
    assert len(found) == 1 and abs(found[0].volume - 10.0) <= found[0].uncertainty + 0.2
    assert all(5.0 <= v <= 60.0 for v in asked)
    everywhere = maps.equal_energy(0.0218, 15.0)
    assert sorted(round(c.volume) for c in everywhere) == [10, 300]
    # a band the line does not cross says which shape is lower there
    crossings, preferences = maps.equal_energy_bands(0.0218, 15.0, within=[(20.0, 200.0)])
    assert crossings == [] and len(preferences) == 1
    lo, hi, shape = preferences[0]
    assert shape == "clamshell" and 20.0 < lo < 21.0 and 190.0 < hi < 200.0  # d < 0 there
    asked.clear()
    assert maps.equal_energy(0.0218, 15.0, within=[]) == [] and not asked


def test_an_equal_energy_point_without_a_band_makes_no_solve():
    point = {"bond": 0.0218, "contact_angle": 45.0, "curve": "equal energy",
             "volume_min": 2.0, "volume_max": 1000.0, "tolerance": 0.02, "max_time": None,
             "within": []}
    out = maps.map_point(point)
    assert out["solves"] == 0 and out["crossings"] == [] and out["status"] == "ok"
    assert "no volume where both shapes are stable" in out["reason"]


def test_limit_points_keep_the_identity_they_were_stored_under():
    # the committed Bo 0.0218 map's rows are found by the points map_points makes today, and
    # an equal-energy point with its band is a point of its own
    import os

    import fits
    from fits.store import point_key
    from fits.tasks import TASKS

    store = os.path.join(os.path.dirname(__file__), "..", "docs", "maps", "map-bo0.0218.sqlite")
    stored = set(fits.load(store, task="map")["key"])
    task = TASKS["map"]
    points = maps.map_points(0.0218, range(5, 90, 10), max_time=900.0)
    keys = [point_key(task.name, task.prepare(p), task.unkeyed) for p in points]
    assert len(keys) == 27 and set(keys) <= stored
    banded = {**points[2], "within": [[15.9, 44.7]]}
    assert points[2]["curve"] == "equal energy"
    assert point_key(task.name, task.prepare(banded), task.unkeyed) not in stored
    for bad in ([[44.7, 15.9]], [[1.0, 20.0]], "15:44", [[15.9]]):
        with pytest.raises(ValueError, match="within"):
            task.prepare({**points[2], "within": bad})
    with pytest.raises(ValueError, match="within"):
        task.prepare({**points[0], "within": [[15.9, 44.7]]})


def test_a_map_sweeps_its_limits_then_searches_energies_in_their_overlap(monkeypatch, tmp_path):
    import concurrent.futures

    seen = {}

    def windows(shape, bond, theta, volumes, tolerance, max_time):
        w = [(10.0, 200.0)] if shape == "barrel" else [(2.0, 50.0)]
        return [], w, "stand-in"

    def energies(bond, theta, volumes, tolerance, max_time, within=None):
        seen[theta] = within
        if theta == 25.0:  # no crossing: the clamshell lower throughout the band
            return [], [(10.2, 49.0, "clamshell")]
        return [maps.Crossing("equal energy", theta, 20.0, 1.0, "equal energy", "barrel")], []

    monkeypatch.setattr(maps, "shape_windows", windows)
    monkeypatch.setattr(maps, "equal_energy_bands", energies)
    store = str(tmp_path / "map.sqlite")
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        m = maps.morphology_map(0.0218, (15.0, 25.0), store=store, executor=pool,
                                progress=False)
    assert seen == {15.0: [[10.0, 50.0]], 25.0: [[10.0, 50.0]]}
    assert m.regime(15.0, 30.0) == "both (barrel preferred)"
    assert m.regime(15.0, 5.0) == "clamshell only" and m.regime(15.0, 100.0) == "barrel only"
    assert m.regime(25.0, 30.0) == "both (clamshell preferred)"  # from the band's sign
    assert set(m.effort_frame()["curve"]) == set(maps.CURVES)
    # a rerun finds every point stored: nothing is computed again
    seen.clear()
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        again = maps.morphology_map(0.0218, (15.0, 25.0), store=store, executor=pool,
                                    progress=False)
    assert seen == {} and again.to_frame().equals(m.to_frame())


def test_a_climb_whose_next_start_is_not_stable_carries_on_from_its_own_start(monkeypatch):
    # the branch from V_R 15.9 reaches the next start (44.7) stable, but a fresh start there
    # is not (a coarser check): the branch from 15.9 carries on past it to its fold
    monkeypatch.setattr(maps, "_is_stable", lambda volume, *a: 10.0 < volume < 20.0)
    calls = []
    monkeypatch.setattr(clam3d, "limit", fake_limit({-1: ("fold", 12.0, ()),
                                                     +1: ("fold", 191.5, ())}, calls))
    crossings, windows, _ = maps.shape_windows("clamshell", 0.0218, 30.0)
    assert windows == [(12.0, 191.5)]
    assert [c.kind for c in crossings] == ["fold", "fold"]
    assert [(round(v, 1), d, round(to, 1)) for v, d, to in calls] == [
        (15.9, -1, 2.0), (15.9, 1, 44.7), (15.9, 1, 1000.0)]


def test_a_crossing_equal_within_its_errors_is_uncertain_by_the_shift_they_allow(monkeypatch):
    # E_c - E_b = (V - 10) 1e-3 with errors 0.005: equal within the errors over V_R ~ 10 +- 10;
    # the old answer claimed +- 0.02 there (a slope made up from a bracket of zero width)
    from clam3d.accuracy import COMPARE_SAFETY

    monkeypatch.setattr(maps, "_difference", lambda v, *a, **_: ((v - 10.0) * 1e-3, 0.005))
    (found,) = maps.equal_energy(0.0218, 15.0, within=[(5.0, 60.0)])
    shift = COMPARE_SAFETY * 0.005 / 1e-3
    assert abs(found.uncertainty - shift) < 0.01 * shift
    assert abs(found.volume - 10.0) <= found.uncertainty
    assert "zero within its errors" in found.reason


def test_a_crossing_uncertain_by_its_errors_is_located_again_at_finer_accuracies(monkeypatch):
    # E_c - E_b = 0.005 (V - 30) with errors 50 x the accuracy asked (the barrel under
    # gravity at two levels): at 1e-3 the errors alone allow +- 20 in V, at 1e-4 +- 2; the
    # line is at 30 and every pass must say so within its uncertainty
    asked = []

    def difference(volume, theta, bond, accuracy, **_):
        asked.append(accuracy)
        return 0.005 * (volume - 30.0), 50.0 * accuracy

    monkeypatch.setattr(maps, "_difference", difference)
    (found,) = maps.equal_energy(0.0218, 15.0, within=[(5.0, 200.0)])
    assert set(maps.CROSSING_ACCURACIES) <= set(asked)
    assert abs(found.volume - 30.0) <= found.uncertainty < 2.2
    assert "at accuracy 0.0001" in found.reason
    # within the tolerance at the first accuracy: no finer solve
    asked.clear()
    monkeypatch.setattr(maps, "_difference", lambda v, t, b, a, **_: (
        asked.append(a) or (0.005 * (v - 30.0), 1e-6)))
    (found,) = maps.equal_energy(0.0218, 15.0, within=[(5.0, 200.0)])
    assert min(asked) == maps.ENERGY_ACCURACY and found.uncertainty <= 0.02 * found.volume
    # a finer pass whose solves fail keeps the coarser crossing, and says so
    monkeypatch.setattr(maps, "_difference", lambda v, t, b, a, **_: (
        None if a < maps.ENERGY_ACCURACY else (0.005 * (v - 30.0), 50.0 * a)))
    (found,) = maps.equal_energy(0.0218, 15.0, within=[(5.0, 200.0)])
    assert abs(found.volume - 30.0) <= found.uncertainty and found.uncertainty > 10.0
    assert "not refined at accuracy 0.0003" in found.reason


def test_a_finer_pass_follows_the_line_out_of_the_coarse_bracket(monkeypatch):
    # the coarse energies put the line at 80 (a barrel at two levels too high by its
    # error); the finer ones at 20, two samples lower: the finer pass moves its bracket
    # there, and the coarse crossing is not kept
    def difference(volume, theta, bond, accuracy, **_):
        if accuracy >= maps.ENERGY_ACCURACY:
            return 0.005 * (volume - 80.0), 0.05
        return 0.005 * (volume - 20.0), 1e-4

    monkeypatch.setattr(maps, "_difference", difference)
    (found,) = maps.equal_energy(0.0218, 15.0, within=[(5.0, 200.0)])
    assert abs(found.volume - 20.0) <= found.uncertainty <= 0.02 * 20.0
    # the finer line outside the band (below its lowest sample): no crossing claimed
    monkeypatch.setattr(maps, "_difference", lambda v, t, b, a, **_: (
        (0.005 * (v - 80.0), 0.05) if a >= maps.ENERGY_ACCURACY else (0.005 * (v - 1.0), 1e-4)))
    crossings, bands = maps.equal_energy_bands(0.0218, 15.0, within=[(5.0, 200.0)])
    assert crossings == [] and len(bands) == 1
    lo, hi, shape = bands[0]  # the finer ends of the lowest bracket, the barrel lower at both
    assert shape == "barrel" and 5.0 < lo < hi < 15.0
    # refuted at the coarse bracket, and the finer solves fail below 50: the line is not
    # found again, and a failed crossing says so (never the refuted one as an answer)
    monkeypatch.setattr(maps, "_difference", lambda v, t, b, a, **_: (
        (0.005 * (v - 80.0), 0.5) if a >= maps.ENERGY_ACCURACY else
        ((0.005 * (v - 20.0), 1e-4) if v > 50.0 else None)))
    (failed,) = maps.equal_energy(0.0218, 15.0, within=[(5.0, 200.0)])
    assert failed.kind == "failed" and math.isnan(failed.volume)
    assert "not found again" in failed.reason


def test_a_finer_pass_keeps_to_the_points_budget(monkeypatch):
    # finer solves that would take 30 s each: a pass that cannot afford one starts none,
    # and the coarser crossing is kept with the reason
    clock, finer = [0.0], []
    monkeypatch.setattr(maps.time, "perf_counter", lambda: clock[0])

    def difference(volume, theta, bond, accuracy, max_time=300.0, fallback_time=None):
        if accuracy < maps.ENERGY_ACCURACY:
            finer.append((max_time, fallback_time, 40.0 - clock[0]))
        clock[0] += 1.0 if accuracy >= maps.ENERGY_ACCURACY else 30.0
        return 0.005 * (volume - 30.0), 50.0 * accuracy

    monkeypatch.setattr(maps, "_difference", difference)
    (found,) = maps.equal_energy(0.0218, 15.0, within=[(5.0, 200.0)], max_time=40.0)
    assert len(finer) == 1  # one finer solve fits what is left; none is started after it
    # the solve and its fallbacks, for each of the two shapes, get what is left between them
    assert all(4.0 * t <= left + 1e-9 and f == t for t, f, left in finer)
    assert abs(found.volume - 30.0) <= found.uncertainty and "not refined" in found.reason


def test_a_barrel_is_also_started_just_above_its_weightless_rollup():
    import barrel

    starts = maps._starts("barrel", 65.0, 2.0, 1000.0)
    grid = list(maps._grid(2.0, 1000.0, maps.START_GRID)[1:-1])
    extra = sorted(set(starts) - set(grid))
    assert len(starts) == len(grid) + 1 and starts == sorted(starts)
    assert extra == [maps.ROLLUP_START * barrel.rollup_volume(65.0)]  # ~458: between 355, 1000
    assert maps._starts("clamshell", 65.0, 2.0, 1000.0) == grid
    assert maps._starts("barrel", 85.0, 2.0, 1000.0) == grid  # its roll-up is past the range


def test_a_lower_end_located_above_its_start_overrules_the_coarse_windows():
    # theta 35 deg, Bo 0.0044 (measured): the barrel from V_R 31.0 (stable at the start's
    # accuracy) loses stability at 19.1 on its own mesh, at 44.3 and 45.1 on finer ones; its
    # branch up stopped at 36.7, and a second start at 44.7 stopped going down at 32.4
    windows, note = maps._overrule([(45.0965, 36.6566), (32.3984, 1000.0)],
                                   [(True, 31.029), (False, 44.721)])
    assert windows == [(45.0965, 1000.0)] and "45.0965" in note
    # a located end below its start, and a window below the end, stand as they are
    kept = [(12.3, 1000.0)]
    assert maps._overrule(kept, [(True, 15.9)]) == (kept, "")
    windows, _ = maps._overrule([(2.0, 9.0), (45.0, 50.0), (30.0, 1000.0)],
                                [(False, 5.6), (True, 31.0), (False, 44.7)])
    assert windows == [(2.0, 9.0), (45.0, 50.0), (45.0, 1000.0)]


def _stand_in_map(monkeypatch, store, clamshell_top):
    """A map at Bo 0.0218, 15 and 25 deg, swept with stand-in curves: the clamshell is stable
    up to ``clamshell_top``, the equal-energy line at its window's middle."""
    import concurrent.futures

    def windows(shape, bond, theta, volumes, tolerance, max_time):
        if shape == "barrel":
            return [], [(10.0, 200.0)], "stand-in"
        return ([maps.Crossing("clamshell limit", theta, clamshell_top, 1.0, "fold",
                               "below")], [(2.0, clamshell_top)], "stand-in")

    def energies(bond, theta, volumes, tolerance, max_time, within=None):
        (lo, hi), = within
        return [maps.Crossing("equal energy", theta, (lo * hi) ** 0.5, 1.0, "equal energy",
                              "barrel")], []

    monkeypatch.setattr(maps, "shape_windows", windows)
    monkeypatch.setattr(maps, "equal_energy_bands", energies)
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        return maps.morphology_map(0.0218, (15.0, 25.0), store=store, executor=pool,
                                   progress=False)


def test_a_map_read_from_its_store_shows_the_newest_row_of_each_angle_and_curve(
        monkeypatch, tmp_path):
    import sqlite3

    import fits

    store = str(tmp_path / "map.sqlite")
    first = _stand_in_map(monkeypatch, store, 50.0)
    again = maps.map_from_store(store, 0.0218)
    assert again.contact_angles == (15.0, 25.0) and again.wall_time == 0.0
    assert again.to_frame().equals(first.to_frame())
    # the limit rows deleted and run again with a changed clamshell window: the equal-energy
    # points get another band (input "within"), so new rows; the old ones stay stored
    with sqlite3.connect(store) as db:
        db.execute("delete from points where inputs not like '%equal energy%'")
    rerun = _stand_in_map(monkeypatch, store, 80.0)
    assert len(fits.load(store, task="map")) == 8
    shown = maps.map_from_store(store, 0.0218)
    assert shown.to_frame().equals(rerun.to_frame())
    line = shown.to_frame().query("curve == 'equal energy'")["volume"]
    assert np.allclose(line, 800.0 ** 0.5)  # not the superseded 500 ** 0.5
    assert maps.map_from_store(store, 0.0218, [25.0]).contact_angles == (25.0,)
    with pytest.raises(ValueError, match="bond = 0.0044"):
        maps.map_from_store(store, 0.0044)
    with pytest.raises(ValueError, match="contact_angle"):
        maps.map_from_store(store, 0.0218, [40.0])


def test_fiberdrop_map_from_store_draws_the_stored_map_and_computes_nothing(
        monkeypatch, tmp_path, capsys):
    import pandas as pd

    from fits.cli import main

    store = str(tmp_path / "map.sqlite")
    _stand_in_map(monkeypatch, store, 50.0)
    monkeypatch.setattr(maps, "shape_windows", lambda *a, **k: pytest.fail("computed"))
    out = tmp_path / "drawn"
    assert main(["map", "--bond", "0.0218", "--from-store", "--store", store,
                 "--out", str(out)]) == 0
    assert (out / "map.png").stat().st_size > 0
    drawn = pd.read_csv(out / "map.csv")
    assert sorted(set(drawn["contact_angle"])) == [15.0, 25.0] and len(drawn) == 4
    assert main(["map", "--bond", "0.0218", "--from-store", "--store",
                 str(tmp_path / "none.sqlite"), "--out", str(out)]) == 2
    assert "--store" in capsys.readouterr().err
    assert main(["map", "--bond", "0.1", "--from-store", "--store", store,
                 "--out", str(out)]) == 2
