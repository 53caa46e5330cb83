"""Clamshells, per-loop contact angles, roll-up detection, stability and the extra metrics."""

import math
from pathlib import Path

import numpy as np
import pytest

import barrel
import clam3d
from clam3d.energy import Energy
from clam3d.mesh import Mesh, contact_crossings
from clam3d.measure import centroid, projected_area
from clam3d.stability import STABLE_TOL, stability
import clam3d.stability as stability_module


@pytest.fixture(scope="module")
def barrel_100_20():
    return clam3d.solve_mesh(clam3d.Scene(100.0, 20.0), edge_length=0.25)  # the h the notes quote


@pytest.fixture(scope="module")
def clamshell_60():
    # the default tol 1e-9 (it was relaxed to 1e-6 while Newton stalled near 5e-7 on clamshells)
    return clam3d.solve_mesh(clam3d.Scene(37.8, 60.0, shape="clamshell"), max_time=60.0)


def test_barrel_is_stable_and_its_metrics_match_the_exact_barrel(barrel_100_20):
    eq = barrel_100_20
    exact = barrel.from_volume(100.0, 20.0)
    assert eq.stable is True and eq.eigenvalues[0] > STABLE_TOL
    assert list(eq.eigenvalues) == sorted(eq.eigenvalues)
    # translation along x identified, removed and reported; rotation moves an axisymmetric
    # barrel only tangentially, so it has no normal image. The translation's discrete
    # eigenvalue is an exact zero up to O(h^2): measured 1.5e-4 at h = 0.25 against the lowest
    # kept 0.0402 (the m = 1 pair); 2 % of it fails if identification picks a physical mode
    # or the stability frame loses its tangential carry (then it is 0.0055)
    note = [e for e in eq.events if e.startswith("symmetry modes removed")]
    assert note and "translation x" in note[0]
    assert list(eq.symmetry_modes) == ["translation x"]
    assert 0.0 <= eq.symmetry_modes["translation x"] < 0.02 * eq.eigenvalues[0]
    # the axisymmetric barrel: centre of mass on the axis (to the mesh's asymmetry, far below
    # h^2 = 0.06); along the axis it sits where the solve left it: translation is a zero mode,
    # and the coarse first level (h ~ 0.42) lets it drift by ~0.01 from the start's apex plane
    assert np.abs(eq.centroid[1:]).max() < 1e-3
    assert abs(eq.centroid[0]) < 0.05
    # shadow on the x-z plane minus the fiber's: integral of 2 (r(x) - 1) dx of the exact
    # profile; the O(h^2) mesh error at h = 0.25 is ~2e-3 relative
    x, r = exact.profile(4000)
    assert eq.projected_area == pytest.approx(np.trapezoid(2.0 * (r - 1.0), x), rel=5e-3)
    assert len(eq.contact_loops) == 2 and eq.contact_angles == (20.0, 20.0)
    xs = [eq.vertices[loop, 0].mean() for loop in eq.contact_loops]
    assert xs[0] < xs[1]  # ordered by mean x, as the per-loop wetting


def test_centroid_moves_with_the_mesh_exactly(barrel_100_20):
    mesh = Mesh.from_faces(barrel_100_20.vertices, barrel_100_20.faces)
    shifted = mesh.with_vertices(mesh.vertices + np.array([1.5, 0.0, 0.0]))
    c0, c1 = np.array(centroid(mesh)), np.array(centroid(shifted))
    # flux integrals exact for flat faces: a rigid axial shift moves the centroid by the shift
    assert c1 - c0 == pytest.approx([1.5, 0.0, 0.0], abs=1e-10)


def test_rolled_up_barrel_is_not_a_stable_barrel():
    # V_R = 10, theta = 60 deg: well past roll-up (Carroll's inflection criterion fails)
    eq = clam3d.solve_mesh(clam3d.Scene(10.0, 60.0), max_time=60.0)
    assert math.isfinite(eq.energy)
    assert eq.morphology == "rolled up" or eq.stable is False
    assert not (eq.morphology == "barrel" and eq.stable)
    if eq.morphology == "barrel":
        # the unstable m = 1 pair against the exact 1D eigenvalue -0.56339 (barrel.stability);
        # the mesh error is ~0.2 h^2 (1.3e-2 at h = 0.25, 3.4e-3 at 0.125: bench_stability)
        exact = barrel.stability(10.0, 60.0).lowest
        assert eq.eigenvalues[0] == pytest.approx(exact, abs=0.3 * eq.edge_length**2)
        assert eq.eigenvalues[1] == pytest.approx(exact, abs=0.3 * eq.edge_length**2)


def test_sparse_and_dense_eigenvalues_agree(monkeypatch):
    # a coarse barrel (h = 0.5, ~600 vertices): the dense pencil costs n^3, and agreement of
    # the two eigensolvers does not depend on the resolution
    eq = clam3d.solve_mesh(clam3d.Scene(100.0, 20.0), edge_length=0.5)
    mesh = Mesh.from_faces(eq.vertices, eq.faces)
    energy = Energy(math.cos(math.radians(20.0)))
    sparse = stability(mesh, energy, eq.pressure)
    monkeypatch.setattr(stability_module, "DENSE_BELOW", 10**6)
    dense = stability(mesh, energy, eq.pressure)
    # the same constrained pencil two ways: agreement to the Lanczos tolerance
    assert sparse.eigenvalues == pytest.approx(dense.eigenvalues, rel=1e-7, abs=1e-9)


def test_sparse_eigenvalues_of_a_large_drop_with_its_own_shift(monkeypatch):
    # a pendant clamshell of V_R 1000 (h = 0.8, ~1100 vertices): its low eigenvalues are
    # ~1/R^2, and the shift-invert shift follows its size (shift_for, -0.07 here, not -1).
    # Lanczos returns the eigenvalues nearest the shift: a shift of +0.2 returns 0.094 to
    # 0.237 for 0.0016 to 0.128, and a factorisation at another shift than eigsh's wrong
    # values; either fails the comparison with the dense pencil.
    scene = clam3d.Scene(1000.0, 60.0, bond=0.001, shape="clamshell")
    eq = clam3d.solve_mesh(scene, edge_length=0.8)
    assert eq.converged
    mesh = Mesh.from_faces(eq.vertices, eq.faces)
    energy = clam3d.branch.energy_of(scene)
    sigma = stability_module.shift_for(stability_module.stability_frame(mesh)[4].sum())
    assert stability_module.SIGMA < sigma < -0.01
    sparse = stability(mesh, energy, eq.pressure)
    assert sparse.eigenvalues[0] < -sigma    # the lowest of the drop lie on the shift's scale
    monkeypatch.setattr(stability_module, "DENSE_BELOW", 10**6)
    dense = stability(mesh, energy, eq.pressure)
    assert sparse.eigenvalues == pytest.approx(dense.eigenvalues, rel=1e-7, abs=1e-9)


def test_symmetry_modes_are_identified_and_fall_to_zero_with_h():
    # the validation clamshell at Bo = 0: translation and rotation are exact symmetries. On the
    # mesh their eigenvalues (symmetries left in) are O(h^2), not 0. Measured 0.0165 / 0.0044
    # / 0.0011 (translation) and 0.0086 / 0.0021 / 0.00049 (rotation) at h = 0.25 / 0.125 /
    # 0.0625, against a lowest physical eigenvalue of 0.370; overlaps 0.9999 and above. (Pure
    # normal motion, without the stability frame's tangential carry, gave 0.034 / 0.019 /
    # 0.0098: first order.)
    scene = clam3d.Scene(37.8, 30.0, shape="clamshell")
    coarse, fine = (clam3d.solve_mesh(scene, edge_length=h, max_time=60.0) for h in (0.25, 0.125))
    for eq in (coarse, fine):
        assert eq.converged and eq.stable is True
        assert set(eq.symmetry_modes) == {"translation x", "rotation x"}
        assert all(0.0 < v < 0.05 * eq.eigenvalues[0] for v in eq.symmetry_modes.values())
    for name in ("translation x", "rotation x"):
        # second order: ~4x per halving; 3 fails at first order (2x) or if they stall
        assert coarse.symmetry_modes[name] > 3.0 * fine.symmetry_modes[name]
    # the physical spectrum converges meanwhile like h^2 (0.3811, 0.3724 at h = 0.25, 0.125,
    # towards ~0.3697: errors 3 % and 0.7 %, ratio 4.2), so the two levels differ by 3/4 of
    # the coarse level's error; 3 % allows that, and the eigenvalue must fall as h does
    assert fine.eigenvalues[0] == pytest.approx(coarse.eigenvalues[0], rel=3e-2)
    assert fine.eigenvalues[0] < coarse.eigenvalues[0]


def test_removing_the_symmetries_takes_out_exactly_their_eigenvalues(barrel_100_20, monkeypatch):
    # the kept spectrum (images projected out) is the full volume-preserving spectrum minus the
    # identified symmetry eigenvalue: nothing physical is projected away with it
    mesh = Mesh.from_faces(barrel_100_20.vertices, barrel_100_20.faces)
    energy = Energy(math.cos(math.radians(20.0)))
    kept = stability(mesh, energy, barrel_100_20.pressure)
    monkeypatch.setattr(stability_module, "symmetry_modes", lambda *args: {})
    full = stability(mesh, energy, barrel_100_20.pressure, count=7)
    assert full.symmetry == {}
    rest = sorted(set(full.eigenvalues) - {min(full.eigenvalues, key=lambda v: abs(
        v - kept.symmetry["translation x"]))})
    assert kept.symmetry["translation x"] == pytest.approx(min(full.eigenvalues), abs=1e-9)
    # the projection perturbs the others by the images' small overlap with them (< 1e-3)
    assert rest[:6] == pytest.approx(kept.eigenvalues, rel=1e-3)


def test_pendant_clamshell_keeps_only_the_translation_symmetry():
    # gravity across the fiber breaks the rotation but not the translation along it
    eq = clam3d.solve_mesh(clam3d.Scene(50.0, 30.0, bond=0.0218, shape="clamshell"),
                           max_time=60.0)
    assert eq.converged and eq.stable is True
    assert list(eq.symmetry_modes) == ["translation x"]
    # gravity lifts the rotation into a soft swinging mode, the lowest physical one: measured
    # 0.054 / 0.045 / 0.041 at h = 0.5 / 0.25 / 0.125, the translation 0.018 / 0.012 / 0.0033
    # (overlap 1.000): the identification must not take the swing for it
    assert 0.0 < eq.symmetry_modes["translation x"] < 0.5 * eq.eigenvalues[0]
    assert "overlap 1.000" in eq.events[-1] or "overlap 0.999" in eq.events[-1]


def test_clamshell_hangs_below_and_is_stable(clamshell_60):
    eq = clamshell_60
    assert eq.morphology == "clamshell" and not eq.events[:-1]
    assert eq.converged and eq.residual <= 1e-9
    for name in ("energy", "pressure", "area_lv", "area_sl", "length", "thickness",
                 "projected_area"):
        assert math.isfinite(getattr(eq, name)), name
    assert np.hypot(eq.vertices[:, 1], eq.vertices[:, 2]).min() >= 1.0 - 1e-12
    assert eq.centroid[2] < -1.0  # below the fiber (the default side)
    assert len(eq.contact_loops) == 1 and eq.contact_angles == (60.0,)
    assert eq.stable is True
    # both symmetries of a Bo = 0 clamshell removed
    assert "rotation x" in eq.events[-1] and "translation x" in eq.events[-1]
    # a clamshell is lower in energy than the barrel here (theta = 60 > roll-up angle)
    assert eq.energy < barrel.from_volume(37.8, 60.0).energy
    mesh = Mesh.from_faces(eq.vertices, eq.faces)
    assert contact_crossings(mesh) == 0


# Surface Evolver 2.70 on clam3d.to_evolver's datafile of the validation clamshell
# (clamshell_start at h = 0.5, three refinements; `python benchmarks/bench_clamshell.py
# --evolver`, re-run live in tests/test_clam3d_export.py when marked slow): energies 36.0492,
# 35.8471, 35.7947 at 2680, 10720, 42880 facets, Richardson estimate (error ~ h^2) 35.7772;
# thickness 1.9060 and wetted length 7.6715 at the finest level.
EVOLVER_VALIDATION_ENERGY = 35.7772
EVOLVER_VALIDATION_THICKNESS = 1.9060
EVOLVER_VALIDATION_LENGTH = 7.6715


def test_validation_clamshell_converges_to_the_evolver_estimate():
    # the seed paper's validation clamshell (V_R 37.8, theta 30, Bo 0) stalled at a KKT residual
    # ~0.3 (an inverted fan at the start's pole; the flux volume not closed along the wall)
    scene = clam3d.Scene(37.8, 30.0, shape="clamshell")
    coarse = clam3d.solve_mesh(scene, edge_length=0.25, stability=False, max_time=60.0)
    fine = clam3d.solve_mesh(scene, edge_length=0.125, stability=False, max_time=60.0)
    assert coarse.edge_length == 0.25
    for eq in (coarse, fine):
        assert eq.converged and eq.residual <= 1e-9 and eq.morphology == "clamshell", eq.reason
        assert not eq.events
    # second order from above (like Evolver's levels): the error falls ~4x per halving
    estimate = fine.energy + (fine.energy - coarse.energy) / 3.0
    assert coarse.energy > fine.energy > estimate
    # measured 1.4e-4 apart; 5e-4 leaves room for both Richardson estimates' own h^4 terms
    # and is well inside the h = 0.125 energy's own error (1.3e-3), so it can fail
    assert abs(estimate / EVOLVER_VALIDATION_ENERGY - 1) <= 5e-4
    # wetted length: ours extrapolates to 7.679, Evolver's finest is 7.6715 (its own h^2 error
    # ~1e-3); thickness is read off vertices sampling the apex, so only its h = 0.125 value,
    # to the 1 % the issue asks
    length = fine.length + (fine.length - coarse.length) / 3.0
    assert abs(length / EVOLVER_VALIDATION_LENGTH - 1) <= 2e-3
    assert abs(fine.thickness / EVOLVER_VALIDATION_THICKNESS - 1) <= 1e-2


def test_pendant_clamshell_converges():
    # Bo = 0.0218, theta = 30: stalled like the validation clamshell before the fixes
    eq = clam3d.solve_mesh(clam3d.Scene(50.0, 30.0, bond=0.0218, shape="clamshell"),
                           stability=False, max_time=60.0)
    assert eq.converged and eq.residual <= 1e-9 and eq.morphology == "clamshell", eq.reason
    assert eq.centroid[2] < -1.0


def test_clamshell_side_is_honoured():
    eq = clam3d.solve_mesh(clam3d.Scene(20.0, 70.0, shape="clamshell"), side=(0.0, 1.0),
                           max_time=60.0, stability=False)
    assert eq.centroid[2] > 1.0 and eq.morphology == "clamshell"
    assert eq.eigenvalues == () and eq.stable is None


def test_per_loop_contact_angles():
    scene = clam3d.Scene(60.0, 25.0)
    same = clam3d.solve_mesh(scene, edge_length=0.35, contact_angles=(25.0, 25.0),
                             stability=False)
    default = clam3d.solve_mesh(scene, edge_length=0.35, stability=False)
    assert same.energy == default.energy  # one angle per loop equal to the scene's: identical
    # a vertical fiber held by hysteresis: bottom loop at 35 deg, top at the force-balance
    # angle; reference: axisymmetric shooting (barrel.vertical_barrel), same energy convention
    # (x from the bottom contact line; the discrete energy is translation invariant at the
    # force balance)
    bond = 0.01
    vb = barrel.vertical_barrel(60.0, 35.0, 20.0, bond)
    mixed = clam3d.solve_mesh(clam3d.Scene(60.0, 30.0, bond=bond, gravity=(-1.0, 0.0, 0.0)),
                              edge_length=0.35, contact_angles=(vb.bottom_angle, vb.top_angle),
                              stability=False)
    assert mixed.converged and mixed.contact_angles == (vb.bottom_angle, vb.top_angle)
    # O(h^2) mesh error, C ~ 0.03 for drops this small (as in test_clam3d_solve), x 1.5
    assert mixed.energy == pytest.approx(vb.energy, rel=0.03 * 0.35**2 * 1.5)
    assert mixed.length == pytest.approx(vb.length, rel=0.02)  # measured 8e-3 at h = 0.35


def test_projected_area_of_a_revolved_profile():
    # geometry only: the exact barrel's meridian revolved at h = 0.1; its shadow beyond the
    # fiber's is the integral of 2 (r(x) - 1) dx, for gravity along -z and along -y alike
    from clam3d.mesh import revolve

    x, r = barrel.from_volume(200.0, 30.0).profile(4000)
    mesh = revolve(x, r, 0.1)
    exact = np.trapezoid(2.0 * (r - 1.0), x)
    for g in ((0.0, 0.0, -1.0), (0.0, -1.0, 0.0)):
        # polygonal cross-sections (chord sag h^2 / 8r) and slice sampling: ~1e-3
        assert projected_area(mesh, g) == pytest.approx(exact, rel=3e-3)


@pytest.mark.parametrize("volume, edge_length", [(10.0, None), (5.0, 0.1)])
def test_small_clamshell_far_from_its_start_converges(volume, edge_length):
    # at theta = 60 a small clamshell's contact line travels far from the sphere-cap start
    # (it wraps 250 deg of the fiber, the answer 160 deg): on a fine single level that squashed
    # the first row of triangles and Newton stalled (residual 27 to 9e3). The solver restarts
    # one level coarser and says so
    eq = clam3d.solve_mesh(clam3d.Scene(volume, 60.0, shape="clamshell"),
                           edge_length=edge_length, max_time=60.0, stability=False)
    assert eq.converged and eq.residual <= 1e-9 and eq.morphology == "clamshell", eq.reason
    assert eq.volume == pytest.approx(volume, rel=1e-9)
    restarts = [e for e in eq.events if e.startswith("restarted on a coarser first level")]
    assert len(eq.levels) >= 2 or not restarts


def _grid_mode_state():
    """A state of the theta 5 deg, Bo 0.1 pendant clamshell's branch (h = 0.52, 860 vertices,
    V_R 109.37) whose lowest eigenvalue, -2.89, is a mode on one contact vertex."""
    data = np.load(Path(__file__).parent / "data" / "grid_mode_theta5_bo0.1.npz")
    mesh = Mesh.from_faces(data["vertices"], data["faces"])
    scene = clam3d.Scene(float(data["volume"]), 5.0, bond=0.1, shape="clamshell")
    return mesh, clam3d.branch.energy_of(scene), float(data["pressure"])


def test_a_mode_on_one_vertex_is_a_grid_mode_not_an_instability(monkeypatch):
    mesh, energy, pressure = _grid_mode_state()
    # at the drop's own shift (shift_for) the -2.89 mode lies below the eigenvalues nearest
    # it and below where the check for deeper modes looks (down to about -2): the same
    # smooth spectrum and verdict, and no grid mode seen
    own = stability(mesh, energy, pressure)
    assert own.grid_modes == () and own.stable is True and 0.2 < own.eigenvalues[0] < 0.35
    # the filter itself, at the shift of -1, among whose nearest the mode is
    monkeypatch.setattr(stability_module, "shift_for", lambda area: stability_module.SIGMA)
    st = stability(mesh, energy, pressure)
    assert st.eigenvalues == pytest.approx(own.eigenvalues, rel=1e-7, abs=1e-9)
    # the -2.89 mode is reported as the grid's, on about one vertex, and the verdict comes
    # from the smooth modes (0.27, 0.44, ...: those of the state before it on the branch,
    # 0.264, 0.435, moved by the step); without the filter the state is "unstable"
    assert len(st.grid_modes) == 1
    value, carried, covered = st.grid_modes[0]
    assert value < -2.0 and carried < 1.5 and covered < 0.005
    assert st.stable is True and 0.2 < st.eigenvalues[0] < 0.35
    assert len(st.eigenvalues) == stability_module.DEFAULT_COUNT
    # what a solve reports: the grid mode in the record and in the events, not in the verdict
    record, notes = clam3d.meshsolve._stability_record(mesh, energy, pressure, True, 0.52)
    assert record.stable is True and len(record.grid_modes) == 1
    assert record.grid_modes[0] == pytest.approx(st.grid_modes[0], rel=1e-9)
    assert any(n.startswith("grid modes left out") and "-2.89" in n for n in notes)


def test_participation_counts_the_vertices_and_the_area_a_mode_lives_on():
    areas = np.full(100, 0.5)
    assert stability_module.participation(np.ones(100), areas) == pytest.approx((100.0, 1.0))
    one = np.zeros(100)
    one[7] = 1.0
    assert stability_module.participation(one, areas) == pytest.approx((1.0, 0.01))
    # a smooth mode on a graded mesh: two large vertices hold most of the area; few vertices
    # carry it, but over most of the surface, so it is not a grid mode
    graded = np.concatenate([np.full(98, 0.01), [20.0, 20.0]])
    carried, covered = stability_module.participation(np.ones(100), graded)
    assert carried < stability_module.GRID_MODE_VERTICES
    assert covered > 0.9
    smooth, grid = stability_module.split_grid_modes([0.5], np.ones((100, 1)), graded)
    assert list(smooth) == [0.5] and grid == []


def test_a_mode_below_the_surfaces_own_shift_is_looked_for_at_the_shift_of_minus_one():
    # a pencil with the low modes of a large drop (0.0002 to 0.01, bunched for a shift of -1)
    # and, or not, one far below them at -0.6, outside what the drop's own shift (-0.01)
    # would find first; the volume constraint on a last, stiff coordinate
    import scipy.sparse as sp

    values = np.concatenate([np.linspace(2e-4, 1e-2, 30), np.linspace(0.5, 5.0, 169), [50.0]])
    volume = np.zeros((200, 1))
    volume[-1] = 1.0
    mass = sp.identity(200, format="csc")

    def deeper(values):
        h = sp.diags(values).tocsc()
        at_sigma = stability_module._shifted_inverse(h, mass, volume, stability_module.SIGMA)
        return stability_module._deeper(h, mass, at_sigma, 2e-4)

    assert not deeper(values)
    values[40] = -0.6
    assert deeper(values)
