"""Accuracy on request: Richardson estimates on known sequences, the solver's estimates against
exact barrels, interval comparisons in shape='auto', graded meshes, and bad input."""

import math

import numpy as np
import pytest

import barrel
import clam3d
from clam3d import accuracy as acc
from clam3d.measure import thickness, wetted_length
from clam3d.mesh import Sizing, revolve


def _levels(exact, a, b, h0=0.4, count=3):
    """q(h) = exact + a h^2 + b h^4 on nested levels h0, h0/2, ..."""
    return [exact + a * h**2 + b * h**4 for h in h0 / 2.0 ** np.arange(count)]


def test_richardson_on_an_h2_h4_sequence():
    q = _levels(10.0, 0.5, 0.2)
    est = acc.richardson(q)
    # three levels of an exact h^2 + h^4 expansion: the observed order is 2 (to the h^4
    # term's pollution), the extrapolation removes h^2 and its estimate is the true error
    # times 15 / RICHARDSON_DIVISOR (an h^4 remainder: |R_k - R_k-1| = 15 x the error)
    assert est.asymptotic and est.extrapolated and abs(est.order - 2.0) < 0.1
    true = abs(est.value - 10.0)
    assert est.error == pytest.approx(true * 15.0 / acc.RICHARDSON_DIVISOR, rel=1e-6)
    # without extrapolation the finest level's own error: |q_k - q_k-1| / 3, the h^2 part
    raw = acc.richardson(q, extrapolate=False)
    assert raw.value == q[-1] and raw.error == pytest.approx(abs(q[-1] - q[-2]) / 3.0)


def test_richardson_says_when_the_levels_are_not_asymptotic():
    # first-order convergence (order 1, outside ASYMPTOTIC_ORDER): no extrapolation, the
    # conservative bound |q_k - q_k-1|, asymptotic False
    q = [10.0 + 0.3 * h for h in (0.4, 0.2, 0.1)]
    est = acc.richardson(q)
    assert est.asymptotic is False and not est.extrapolated
    assert est.error == pytest.approx(abs(q[-1] - q[-2]))
    # slower than linear (order 0.5, monotone): the geometric tail |q_k - q_k-1| / (2^0.5 - 1),
    # which here is the true error exactly
    q = [10.0 + 0.3 * h**0.5 for h in (0.4, 0.2, 0.1)]
    est = acc.richardson(q)
    assert est.asymptotic is False and est.error == pytest.approx(abs(q[-1] - 10.0))
    # oscillating levels likewise
    est = acc.richardson([10.0, 10.1, 10.05])
    assert est.asymptotic is False


def test_first_order_levels_are_extrapolated_once_four_show_it():
    # q = 10 + 0.3 h + 0.5 h^2: differences halving (order -> 1). Until the last two observed
    # orders are both within FIRST_ORDER (1.42, 1.26, 1.15, 1.08 here), the conservative bound;
    # then the first-order extrapolation R1 = q_k + (q_k - q_k-1), its error |R1_k - R1_k-1|
    # (an h^2 remainder: 3 x the true error), never below it.
    q = [10.0 + 0.3 * h + 0.5 * h**2 for h in 0.4 / 2.0 ** np.arange(7)]
    for count in (3, 4, 5):
        assert not acc.richardson(q[:count]).extrapolated
    for count in (6, 7):
        est = acc.richardson(q[:count])
        assert est.extrapolated and est.asymptotic and acc.FIRST_ORDER[0] <= est.order <= 1.2
        assert est.value == pytest.approx(2.0 * q[count - 1] - q[count - 2])
        true = abs(est.value - 10.0)
        assert true <= est.error == pytest.approx(3.0 * true, rel=0.05)
        assert est.error < abs(q[count - 1] - q[count - 2])
    # differences halving (orders 1.0, 1.05) whose extrapolations do not settle (R1 changes
    # by 0, then by 1e-3) keep the conservative bound
    wild = [10.12, 10.06, 10.03, 10.0155]
    est = acc.richardson(wild)
    assert acc.FIRST_ORDER[0] <= est.order <= acc.FIRST_ORDER[1]
    assert not est.extrapolated and est.error == pytest.approx(abs(wild[-1] - wild[-2]))
    # and a fixed edge length (extrapolate=False) reports the finest level with the bound
    assert acc.richardson(q, extrapolate=False).value == q[-1]


def test_two_levels_are_checked_against_the_model():
    q = _levels(10.0, 0.5, 0.0, count=2)
    model = abs(q[1] - q[0])
    assert acc.richardson(q, model).asymptotic is True
    assert acc.richardson(q, model).error == pytest.approx(model / 3.0)
    # ten times off the model: the conservative bound
    off = acc.richardson(q, 10.0 * model)
    assert off.asymptotic is False and off.error == pytest.approx(model)


@pytest.mark.parametrize("volume, theta, accuracy", [(60.0, 40.0, 1e-3), (250.0, 55.0, 1e-4)])
def test_requested_accuracy_holds_against_the_exact_barrel(volume, theta, accuracy):
    # barrels outside the calibration set (benchmarks/accuracy_mesh.py) and the other tests
    eq = clam3d.solve_mesh(clam3d.Scene(volume, theta), accuracy=accuracy, stability=False)
    exact = barrel.from_volume(volume, theta)
    true = abs(eq.energy - exact.energy)
    assert eq.converged and eq.estimates.met and eq.estimates.requested == accuracy
    assert true <= accuracy * exact.energy
    # the criterion: the estimate within a factor 3 of the true error
    assert true / 3.0 <= eq.energy_error <= 3.0 * true, (true, eq.energy_error)
    assert eq.estimates.method and str(accuracy) in eq.reason or f"{accuracy:g}" in eq.reason


def test_an_accuracy_out_of_reach_in_time_is_not_converged():
    eq = clam3d.solve_mesh(clam3d.Scene(100.0, 20.0), accuracy=1e-9, max_time=3.0,
                           stability=False)
    assert not eq.converged and eq.estimates.met is False
    assert math.isfinite(eq.energy_error) and eq.energy_error > 1e-9 * eq.energy
    assert "NOT met" in eq.reason


@pytest.mark.parametrize("value", [0.0, -1e-3, 0.2, float("nan"), "high"])
def test_accuracy_outside_its_range_is_a_value_error(value):
    with pytest.raises(ValueError, match="accuracy"):
        clam3d.solve_mesh(clam3d.Scene(100.0, 20.0), accuracy=value)
    with pytest.raises(ValueError, match="accuracy"):
        clam3d.solve(clam3d.Scene(100.0, 20.0), accuracy=value)


def test_closed_form_and_shooting_report_their_errors():
    eq = clam3d.solve(clam3d.Scene(37.8, 30.0), accuracy=1e-6)
    assert eq.energy_error == pytest.approx(5e-12 * eq.energy) and eq.estimates.met
    vert = clam3d.solve(clam3d.Scene(100.0, 30.0, bond=0.01, gravity=(-1.0, 0.0, 0.0),
                                     advancing_angle=40.0, receding_angle=20.0), rtol=1e-8)
    # the shooting's error is tied to its rtol, and it is honest against a tighter shot
    tight = barrel.vertical_barrel(100.0, 40.0, 20.0, 0.01, rtol=1e-12)
    assert abs(vert.energy - tight.energy) <= vert.energy_error
    assert vert.energy_error == pytest.approx(6.0 * 1e-8 * vert.energy)


def test_auto_compares_intervals_and_refinement_decides():
    # the validation scene (V_R 37.8, theta 30 deg) lies within ~1e-4 of the equal-energy
    # line: the exact barrel is 35.7813, the converged clamshell 35.7770 (Evolver: 35.7772).
    # Asked at accuracy 1e-2, the clamshell's interval overlaps the barrel's; the mesh
    # candidate is refined until they separate, and the lower (the clamshell) wins.
    eq = clam3d.solve(clam3d.Scene(37.8, 30.0, shape="auto"), accuracy=1e-2)
    assert eq.morphology == "clamshell"
    assert "overlapped at accuracy 0.01" in eq.reason
    barrel_c = [c for c in eq.candidates if c["shape"] == "barrel"][0]
    clam_c = [c for c in eq.candidates if c["shape"] == "clamshell"][0]
    assert barrel_c["method"] == "closed_form" and clam_c["method"] == "mesh"
    # the intervals are disjoint now, and the clamshell is the lower
    assert clam_c["energy"] + clam_c["energy_error"] < barrel_c["energy"] - barrel_c["energy_error"]
    assert clam_c["accuracy"] < 1e-2


def test_graded_revolve_follows_its_sizing():
    exact = barrel.from_volume(3000.0, 20.0)
    sizing = Sizing(0.5, 0.5)
    mesh = revolve(*exact.profile(2000), sizing)
    v, e = mesh.vertices, mesh.edges()
    length = np.linalg.norm(v[e[:, 1]] - v[e[:, 0]], axis=1)
    target = sizing(0.5 * (v[e[:, 0]] + v[e[:, 1]]))
    ratio = length / target
    # triangles near equilateral at the local target: edges within the upkeep band
    assert 0.5 < np.median(ratio) < 1.3 and ratio.max() < 2.0
    # and the far surface is coarser than the near one: edges grow like rho^0.5
    rho = np.hypot(v[:, 1], v[:, 2])
    near = length[rho[e[:, 0]] < 1.5].mean()
    far = length[rho[e[:, 0]] > 6.0].mean()
    assert far > 1.8 * near


def test_extrema_are_read_between_vertices():
    # a barrel revolved at h = 0.5: its vertices miss the apex circle and the contact
    # circles' positions by O(h^2) in a way that jumps with h; the interpolated thickness
    # and length are within a few 1e-4 of the exact ones at every h, the vertex maximum not
    exact = barrel.from_volume(100.0, 20.0)
    for h in (0.5, 0.35, 0.25):
        mesh = revolve(*exact.profile(4000), h)
        assert abs(thickness(mesh) - exact.thickness) < 2e-3 * exact.thickness
        assert abs(wetted_length(mesh) - exact.length) < 1e-3 * exact.length
