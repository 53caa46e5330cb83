"""The mesh solver against the exact zero-gravity barrel (barrel.from_volume)."""

import numpy as np
import pytest

import barrel
import clam3d

# (V_R, theta [deg], finest edge length): each finest h is chosen from the measured error
# constant (relative energy error ~ C h^2) so the finest level is below 1e-4; two nested
# subdivisions give three resolutions h, 2h, 4h.
# Measured with the volume closed along the fiber wall (clam3d.newton.closed_terms): C =
# 0.019, 0.0058, 0.034, 0.0034 for the four cases; V1000's finest h is 0.15 (0.2 gave 1.35e-4).
# Only (500, 20) runs in the default suite (about 10 s); the other three take 15 to 35 s each
# and run with pytest -m slow.
CASES = [pytest.param((100.0, 20.0, 0.0625), marks=pytest.mark.slow, id="V100-theta20"),
         pytest.param((500.0, 20.0, 0.125), id="V500-theta20"),
         pytest.param((37.8, 30.0, 0.05), marks=pytest.mark.slow, id="V37.8-theta30"),
         pytest.param((1000.0, 40.0, 0.15), marks=pytest.mark.slow, id="V1000-theta40")]
START_OFFSET = 10.0  # [deg] the start is the exact barrel of a larger angle: not the answer


@pytest.fixture(scope="module", params=CASES)
def solved(request):
    volume, theta, h = request.param
    start = barrel.from_volume(volume, theta + START_OFFSET).profile(2000)
    eq = clam3d.solve_mesh(clam3d.Scene(volume, theta), edge_length=h, initial=start, refinements=2)
    return barrel.from_volume(volume, theta), eq


def test_converges_from_a_different_shape(solved):
    exact, eq = solved
    assert eq.converged and eq.residual <= 1e-9  # the KKT target
    assert eq.morphology == "barrel"
    assert eq.gradient_steps > 0 and eq.newton_steps > 0
    # the start was a different barrel: its contact lines sit percents (20x the 1e-3 the
    # solver must reach) away, so they had to move
    start = barrel.from_volume(exact.volume, exact.contact_angle + START_OFFSET)
    assert abs(start.length / exact.length - 1) > 2e-2


def test_finest_errors_against_exact_barrel(solved):
    exact, eq = solved
    # issue 3 acceptance at the finest resolution: 1e-4 in energy, 1e-3 in pressure and length
    assert abs(eq.energy / exact.energy - 1) <= 1e-4
    assert abs(eq.pressure / exact.pressure - 1) <= 1e-3
    assert abs(eq.length / exact.length - 1) <= 1e-3
    # the volume constraint holds to the residual (relative to the area-weighted scale)
    assert eq.volume == pytest.approx(exact.volume, rel=1e-9)
    # thickness is read off vertices, which sample the apex circle: O(h^2) like the rest
    assert abs(eq.thickness / exact.thickness - 1) <= 1e-2


def test_energy_error_is_second_order(solved):
    exact, eq = solved
    h = np.array([lev["edge_length"] for lev in eq.levels])
    err = np.array([abs(lev["energy"] / exact.energy - 1) for lev in eq.levels])
    assert len(h) >= 3
    slope = np.polyfit(np.log(h), np.log(err), 1)[0]
    # the band around the expected order 2 of flat triangles
    assert 1.8 <= slope <= 2.2, (h, err, slope)
    # the discrete energy approaches from one side, from above (measured on all four cases:
    # the errors fall by 4.0 per halving with one sign). It came from below while the flux
    # volume counted the fiber's skin between the chord polygon of a contact loop and the
    # cylinder as liquid; with the volume closed along the wall the liquid really holds V.
    assert all(lev["energy"] > exact.energy for lev in eq.levels)


def test_no_vertex_inside_fiber_and_no_folded_face(solved):
    _, eq = solved
    rho = np.hypot(eq.vertices[:, 1], eq.vertices[:, 2])
    assert rho.min() >= 1.0 - 1e-12  # contact vertices sit on r = 1 to rounding
    faces = eq.faces
    p = eq.vertices[faces]
    c = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    unit = c / np.linalg.norm(c, axis=1)[:, None]
    # neighbours across every interior edge agree in orientation (a fold would reverse one)
    from clam3d.mesh import _interior_pairs

    pairs = _interior_pairs(faces)
    assert np.einsum("ij,ij->i", unit[pairs[:, 2]], unit[pairs[:, 4]]).min() > 0.5


@pytest.mark.parametrize("theta", [0.5, 2.0])
def test_a_nearly_wetting_barrel_converges_with_a_true_error_estimate(theta):
    """Below ~6.6 deg every face on the contact line is lower than a tenth of an edge; mesh
    upkeep took them all for slivers and bit the contact line a ring deep, and these barrels
    stalled at every resolution ("failed", 4.4e-3 to 4.8e-3 off the exact energy). With the
    sliver rule that looks at the wedge's slope (clam3d.mesh.SLIVER_SLOPE) they converge, and
    their error estimate holds against the exact barrel (measured: 3.1e-4 actual and
    estimated)."""
    exact = barrel.from_volume(100.0, theta)
    eq = clam3d.solve_mesh(clam3d.Scene(100.0, theta), accuracy=1e-3, max_time=120)
    assert eq.converged and eq.outcome == "converged" and eq.estimates.met
    true = abs(eq.energy - exact.energy)
    # the estimate is the Richardson one (an estimate, not a bound): within the factor 3 the
    # accuracy tests allow (tests/test_accuracy.py), measured within 1 %
    assert true / 3.0 <= eq.energy_error <= 3.0 * true, (true, eq.energy_error)
    assert true / abs(exact.energy) <= 1e-3
