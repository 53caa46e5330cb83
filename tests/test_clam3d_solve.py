"""clam3d.Scene validation and the mesh solver's contract: complete, reproducible, never NaN."""

import math

import numpy as np
import pytest

import barrel
import clam3d
from clam3d.mesh import revolve
from clam3d.meshsolve import DEFAULT_TOL


@pytest.mark.parametrize("kwargs, name", [
    ({"volume": float("nan"), "contact_angle": 20}, "volume"),
    ({"volume": 0.0, "contact_angle": 20}, "volume"),
    ({"volume": -3.0, "contact_angle": 20}, "volume"),
    ({"volume": 100, "contact_angle": float("nan")}, "contact_angle"),
    ({"volume": 100, "contact_angle": -1.0}, "contact_angle"),
    ({"volume": 100, "contact_angle": 180.0}, "contact_angle"),
    ({"volume": 100, "contact_angle": 20, "bond": -0.1}, "bond"),
    ({"volume": 100, "contact_angle": 20, "bond": float("nan")}, "bond"),
    ({"volume": 100, "contact_angle": 20, "gravity": (0.0, 0.0, 0.0)}, "gravity"),
    ({"volume": 100, "contact_angle": 20, "gravity": (0.0, float("nan"), 1.0)}, "gravity"),
    ({"volume": 100, "contact_angle": 20, "gravity": (0.0, 1.0)}, "gravity"),
    ({"volume": 100, "contact_angle": 20, "shape": "puddle"}, "shape"),
])
def test_scene_rejects_bad_input_naming_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        clam3d.Scene(**kwargs)


def test_scene_is_frozen_and_copies():
    s = clam3d.Scene(100, 20, gravity=(0.0, 0.0, -2.0))
    assert s.gravity == (0.0, 0.0, -1.0)  # normalised direction
    with pytest.raises(AttributeError):
        s.volume = 3.0
    t = s.with_volume(200.0).with_contact_angle(30.0).with_bond(0.01)
    assert (t.volume, t.contact_angle, t.bond) == (200.0, 30.0, 0.01)
    assert (s.volume, s.contact_angle, s.bond) == (100.0, 20.0, 0.0)
    with pytest.raises(ValueError, match="volume"):
        s.with_volume(-1.0)


def test_solve_default_is_complete_and_accurate():
    eq = clam3d.solve_mesh(clam3d.Scene(100.0, 20.0))
    exact = barrel.from_volume(100.0, 20.0)
    assert eq.converged and eq.residual <= DEFAULT_TOL
    assert eq.method == "mesh" and eq.reason and eq.morphology == "barrel"
    # the documented defaults: accuracy 1e-3 in the energy, KKT residual 1e-9
    assert eq.estimates.requested == 1e-3 and eq.estimates.met and eq.tol == 1e-9
    # the accuracy holds against the exact barrel, and the estimate is honest: within a factor
    # 3 of the true error (the calibration's criterion, benchmarks/accuracy_mesh.py)
    error = abs(eq.energy - exact.energy)
    assert error <= 1e-3 * exact.energy
    assert error / 3.0 <= eq.energy_error <= 3.0 * error
    assert eq.iterations == eq.gradient_steps + eq.newton_steps + eq.chord_steps
    assert eq.wall_time > 0 and len(eq.newton_residuals) == eq.newton_steps + eq.chord_steps
    for name in ("energy", "pressure", "volume", "area_lv", "area_sl", "length", "thickness",
                 "residual", "energy_error", "pressure_error", "length_error",
                 "thickness_error"):
        assert math.isfinite(getattr(eq, name)), name
    # areas and energy of the finest mesh are consistent: E = A_LV - cos(theta) A_SL at Bo = 0
    # (the reported energy may be the levels' extrapolation; the areas are the finest mesh's)
    assert eq.levels[-1]["energy"] == pytest.approx(
        eq.area_lv - math.cos(math.radians(20)) * eq.area_sl, rel=1e-12)  # rounding only


def test_same_input_same_output():
    scene = clam3d.Scene(60.0, 25.0)
    a = clam3d.solve_mesh(scene, edge_length=0.3)
    b = clam3d.solve_mesh(scene, edge_length=0.3)
    # no randomness anywhere: bit-identical
    assert a.energy == b.energy and a.pressure == b.pressure
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)


def test_iteration_limit_gives_unconverged_result_not_nan():
    start = barrel.from_volume(100.0, 40.0).profile(1000)
    eq = clam3d.solve_mesh(clam3d.Scene(100.0, 20.0), edge_length=0.3, initial=start,
                      max_gradient_steps=1, max_newton_steps=1)
    assert not eq.converged
    assert math.isfinite(eq.residual) and eq.residual > eq.tol
    assert math.isfinite(eq.energy) and math.isfinite(eq.pressure)
    assert "limit" in eq.reason


def test_solve_accepts_a_mesh_start():
    exact = barrel.from_volume(80.0, 30.0)
    mesh = revolve(*barrel.from_volume(80.0, 45.0).profile(1000), 0.35)
    eq = clam3d.solve_mesh(clam3d.Scene(80.0, 30.0), edge_length=0.35, initial=mesh)
    assert eq.converged
    # one level at h = 0.35: the O(h^2) error, C ~ 0.03 for this small drop
    assert abs(eq.energy / exact.energy - 1) < 0.03 * 0.35**2 * 1.5
    assert len(eq.levels) == 1


@pytest.mark.parametrize("volume, theta", [(5.0, 20.0), (3000.0, 20.0), (100.0, 5.0),
                                           (50.0, 70.0)])
def test_hard_corners_converge_or_say_why(volume, theta):
    # drops barely thicker than the fiber, huge drops, near-complete wetting, larger angles
    eq = clam3d.solve_mesh(clam3d.Scene(volume, theta), max_time=60.0)
    exact = barrel.from_volume(volume, theta)
    assert math.isfinite(eq.energy) and math.isfinite(eq.residual)
    assert eq.converged, eq.reason
    # default resolution: within a few 1e-3 of the exact energy
    assert abs(eq.energy / exact.energy - 1) < 5e-3
    assert np.hypot(eq.vertices[:, 1], eq.vertices[:, 2]).min() >= 1.0 - 1e-12


@pytest.mark.parametrize("theta", [0.0, 2.0])  # 12 to 25 s each
@pytest.mark.slow
def test_near_complete_wetting_is_a_stated_outcome(theta):
    # Below about 4 deg the discrete contact line creeps (the first ring of triangles flattens
    # onto the fiber) and Newton may stall before 1e-9: the result must then say so, and still
    # carry finite numbers as close to the exact barrel as the resolution allows.
    eq = clam3d.solve_mesh(clam3d.Scene(100.0, theta), max_time=60.0)
    exact = barrel.from_volume(100.0, theta)
    assert math.isfinite(eq.energy) and math.isfinite(eq.residual)
    error = abs(eq.energy - exact.energy)
    if eq.converged:
        # the accuracy asked for (default 1e-3), with the calibration's worst case x 2
        assert error / exact.energy < 2e-3
    else:
        # a stated failure (at theta = 0 every level stalls and the coarsest is returned):
        # the reason says so, and the error bar it carries covers the true error
        assert eq.residual > eq.tol and "stalled" in eq.reason and eq.outcome != "converged"
        assert error <= eq.energy_error


def test_bad_solve_arguments():
    scene = clam3d.Scene(100.0, 20.0)
    with pytest.raises(ValueError, match="method"):
        clam3d.solve(scene, method="magic")
    with pytest.raises(ValueError, match="edge_length"):
        clam3d.solve_mesh(scene, edge_length=-1.0)
    with pytest.raises(ValueError, match="tol"):
        clam3d.solve_mesh(scene, tol=float("nan"))
    with pytest.raises(ValueError, match="contact_angles"):
        clam3d.solve_mesh(scene, contact_angles=(20.0,))  # a barrel has two loops
    with pytest.raises(ValueError, match="side"):
        clam3d.solve_mesh(scene.with_shape("clamshell"), side=(0.0, 0.0))


def test_import_compiles_nothing():
    import subprocess
    import sys

    code = ("import sys, clam3d, clam3d._kernels as k; "
            "print(sum(len(f.signatures) for f in vars(k).values() if hasattr(f, 'signatures')),"
            " 'matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    # kernels compile (or load from cache) on first call, not at import; no plotting stack
    assert out == ["0", "False"]


def _unit_normals(mesh):
    p = mesh.vertices[mesh.faces]
    c = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return c / np.linalg.norm(c, axis=1)[:, None]


def test_no_face_turns_over_and_no_vertex_enters_the_fiber_during_a_solve():
    from clam3d.mesh import _interior_pairs

    start = barrel.from_volume(100.0, 45.0).profile(1000)  # far start: contact lines move 15%
    states = []

    def watch(stage, mesh, residual):
        states.append((stage, mesh))

    eq = clam3d.solve_mesh(clam3d.Scene(100.0, 20.0), edge_length=0.2, initial=start, callback=watch)
    assert eq.converged
    stages = {stage for stage, _ in states}
    assert {"gradient", "newton", "upkeep", "refine"} <= stages
    previous = None
    for stage, mesh in states:
        # every state: vertices outside the fiber (contact ones on it, to rounding) ...
        assert np.hypot(mesh.vertices[:, 1], mesh.vertices[:, 2]).min() >= 1.0 - 1e-12
        # ... neighbouring faces agree in orientation (no fold) ...
        u = _unit_normals(mesh)
        pairs = _interior_pairs(mesh.faces)
        assert np.einsum("ij,ij->i", u[pairs[:, 2]], u[pairs[:, 4]]).min() > 0.0, stage
        # ... and a vertex move with the same connectivity turns no face over
        if previous is not None and np.array_equal(previous.faces, mesh.faces):
            assert np.einsum("ij,ij->i", _unit_normals(previous), u).min() > 0.0, stage
        previous = mesh
