"""Frame-coordinate gradient and Hessian of the Lagrangian against finite differences."""

import numpy as np
import pytest

import barrel
from clam3d.energy import Energy
from clam3d.mesh import revolve
from clam3d.newton import closed_terms, displace, frame, reduced_gradient, reduced_hessian

GRAVITY = np.array([0.2, 0.4, -0.9]) / np.linalg.norm([0.2, 0.4, -0.9])


def _setup(bond):
    exact = barrel.from_volume(60.0, 35.0)
    mesh = revolve(*exact.profile(800), 0.7)
    rng = np.random.default_rng(3)
    dirs, conormal, _ = frame(mesh)
    # jiggle along the frame so the test point is no equilibrium and not axisymmetric
    mesh = displace(mesh, dirs, conormal, 0.05 * rng.standard_normal(len(mesh.vertices)))
    dirs, conormal, _ = frame(mesh)
    # unequal loops, as with hysteresis
    wetting = (np.cos(np.radians(50.0)), np.cos(np.radians(35.0)))
    energy = Energy(wetting=wetting, bond=bond, gravity=tuple(GRAVITY))
    return mesh, energy, dirs, conormal


def _lagrangian(mesh, energy, p):
    # the functional the minimiser works with: volume closed along the fiber wall
    t = closed_terms(mesh, energy)
    return t["energy"] - p * t["volume"]


@pytest.mark.parametrize("bond", [0.0, 0.3])
def test_reduced_gradient_matches_central_differences(bond):
    mesh, energy, dirs, conormal = _setup(bond)
    p = 0.4
    g, b, _ = reduced_gradient(mesh, energy, p, dirs, conormal)
    eps = 1e-6  # truncation eps^2 ~ 1e-12; rounding 1e-16 |L| / eps ~ 1e-8 of O(0.1) entries
    n = len(mesh.vertices)
    picks = np.concatenate([np.flatnonzero(mesh.on_fiber)[::4], np.arange(0, n, 17)])
    for i in picks:
        t = np.zeros(n)
        t[i] = eps
        lp = _lagrangian(displace(mesh, dirs, conormal, t), energy, p)
        lm = _lagrangian(displace(mesh, dirs, conormal, -t), energy, p)
        # the criterion: relative 1e-6 (of the largest gradient entry)
        assert (lp - lm) / (2 * eps) == pytest.approx(g[i], abs=1e-6 * np.abs(g).max())


@pytest.mark.parametrize("bond", [0.0, 0.3])
def test_reduced_hessian_matches_differences_of_gradient(bond):
    mesh, energy, dirs, conormal = _setup(bond)
    p = 0.4
    _, _, grad3 = reduced_gradient(mesh, energy, p, dirs, conormal)
    h = reduced_hessian(mesh, energy, p, dirs, conormal, grad3)
    rng = np.random.default_rng(4)
    v = rng.standard_normal(len(mesh.vertices))
    eps = 1e-6  # truncation eps^2 |v|^3 ~ 1e-11, rounding 1e-16 |g| / eps ~ 1e-10
    gp = reduced_gradient(displace(mesh, dirs, conormal, eps * v), energy, p, dirs, conormal)[0]
    gm = reduced_gradient(displace(mesh, dirs, conormal, -eps * v), energy, p, dirs, conormal)[0]
    fd = (gp - gm) / (2 * eps)
    hv = h @ v
    # the criterion: relative 1e-5 against differences of the gradient
    assert np.abs(fd - hv).max() <= 1e-5 * np.abs(hv).max()
    # and the contact-vertex rows (wetting and path-curvature terms) on their own scale
    c = mesh.on_fiber
    assert np.abs(fd[c] - hv[c]).max() <= 1e-5 * np.abs(hv[c]).max()
    assert abs(h - h.T).max() <= 1e-12 * abs(h).max()  # symmetric to rounding


def test_reduced_volume_gradient_matches_central_differences():
    mesh, energy, dirs, conormal = _setup(0.0)
    _, b, _ = reduced_gradient(mesh, energy, 0.0, dirs, conormal)
    rng = np.random.default_rng(5)
    v = rng.standard_normal(len(mesh.vertices))
    eps = 1e-6  # volume is cubic: truncation ~ eps^2, rounding 1e-16 * V / eps
    vp = closed_terms(displace(mesh, dirs, conormal, eps * v), energy)["volume"]
    vm = closed_terms(displace(mesh, dirs, conormal, -eps * v), energy)["volume"]
    # relative 1e-6, the gradient criterion
    assert (vp - vm) / (2 * eps) == pytest.approx(b @ v, rel=1e-6)


def test_wetting_follows_the_mesh_through_upkeep():
    from clam3d.mesh import split_long_edges

    mesh = revolve(*barrel.from_volume(60.0, 35.0).profile(800), 0.7)
    energy = Energy(wetting=(0.25, 0.75))
    # a tight band splits contact edges too: the weights must be rebuilt, not reused
    finer = mesh
    for _ in range(3):  # each pass splits edges of disjoint faces
        finer = split_long_edges(finer, 0.3)
    assert len(finer.contact_edges) > len(mesh.contact_edges)
    w = energy.edge_weights(finer)
    assert len(w) == len(finer.contact_edges)
    left = finer.vertices[finer.contact_edges[:, 0], 0] < 0
    # loops ordered by mean x: the left loop takes the first value
    assert np.all(w[left] == 0.25) and np.all(w[~left] == 0.75)
    with pytest.raises(ValueError, match="loops"):
        Energy(wetting=(0.1, 0.2, 0.3)).edge_weights(finer)


def test_closed_volume_and_gravity_follow_a_translation_exactly():
    from clam3d.start import clamshell_start

    barrel_mesh, _, _, _ = _setup(0.3)
    clamshell = clamshell_start(37.8, 30.0, 0.4)
    energy = Energy(wetting=0.8, bond=0.3, gravity=tuple(GRAVITY))  # axial component 0.2
    for mesh in (barrel_mesh, clamshell):
        shifted = mesh.with_vertices(mesh.vertices + [2.5, 0.0, 0.0])
        before, after = closed_terms(mesh, energy), closed_terms(shifted, energy)
        # the liquid is the same: the volume closed along the wall does not see the shift
        # (rounding only), and the integral of height -g.X dV changes by -g_x * 2.5 * V
        assert after["volume"] == pytest.approx(before["volume"], rel=1e-12)
        assert after["gravity"] - before["gravity"] == pytest.approx(
            -GRAVITY[0] * 2.5 * before["volume"], rel=1e-10)
    # the open flux formula alone does see it on a clamshell (its chord polygon's projected
    # area; a revolved barrel's two loops cancel)
    shifted = clamshell.with_vertices(clamshell.vertices + [2.5, 0.0, 0.0])
    assert abs(energy.terms(shifted)["volume"] - energy.terms(clamshell)["volume"]) > 1e-4


def _jiggled_barrel_minimum(monkeypatch, chord_below):
    """Minimise a jiggled (60, 35 deg) barrel mesh with chord steps from ``chord_below`` on
    (0: none); returns (Minimum, factorisations)."""
    import clam3d.newton as nw
    exact = barrel.from_volume(60.0, 35.0)
    mesh = revolve(*exact.profile(400), 0.7)
    dirs, conormal, _ = frame(mesh)
    mesh = displace(mesh, dirs, conormal, 0.02 * np.random.default_rng(5).standard_normal(
        len(mesh.vertices)))
    energy = Energy(wetting=(np.cos(np.radians(35.0)),) * 2, bond=0.0)
    count = {"lu": 0}
    real = nw.factor

    def counted(matrix):
        count["lu"] += 1
        return real(matrix)

    monkeypatch.setattr(nw, "factor", counted)
    monkeypatch.setattr(nw, "CHORD_BELOW", chord_below)
    res = nw.minimise(mesh, energy, 60.0, edge_length=0.7, tol=1e-9)
    return res, count["lu"]


def test_chord_steps_reach_the_same_state_with_fewer_factorisations(monkeypatch):
    # the reused LU only changes how the KKT point is reached: the same upkeep decisions are
    # taken (chord steps start below ROUND_TOL), so the state agrees to the tolerance
    plain, lus_plain = _jiggled_barrel_minimum(monkeypatch, 0.0)
    chord, lus_chord = _jiggled_barrel_minimum(monkeypatch, 1e-4)
    assert plain.converged and chord.converged
    assert plain.chord_steps == 0 and chord.chord_steps > 0
    assert lus_chord < lus_plain
    assert len(chord.newton_residuals) == chord.newton_steps + chord.chord_steps
    e_plain = closed_terms(plain.mesh, Energy(wetting=(np.cos(np.radians(35.0)),) * 2))
    e_chord = closed_terms(chord.mesh, Energy(wetting=(np.cos(np.radians(35.0)),) * 2))
    assert e_chord["energy"] == pytest.approx(e_plain["energy"], rel=1e-9)
    assert chord.pressure == pytest.approx(plain.pressure, rel=1e-6)


@pytest.mark.parametrize("max_stalls", [0, 2])
def test_a_stalled_round_gets_upkeep_only_max_stalls_times(monkeypatch, max_stalls):
    import clam3d.newton as nw
    rounds = []

    def stalling(state, *args):
        rounds.append(1)
        return 1.0, "stalled"

    monkeypatch.setattr(nw, "_newton_round", stalling)
    monkeypatch.setattr(nw, "upkeep", lambda mesh, edge_length: mesh)
    exact = barrel.from_volume(60.0, 35.0)
    mesh = revolve(*exact.profile(200), 1.0)
    res = nw.minimise(mesh, Energy(wetting=(np.cos(np.radians(35.0)),) * 2), 60.0,
                      edge_length=1.0, max_gradient_steps=0, max_stalls=max_stalls)
    assert not res.converged and res.reason == "stalled"
    assert len(rounds) == 1 + max_stalls


def test_a_corrector_recovers_from_stalls_only_at_small_contact_angles():
    from clam3d.branch import (EVERY_STATE_BELOW, PRESSURE_STALLS, STATE_STALLS,
                               corrector_stalls)
    from clam3d.newton import MAX_STALLS
    assert corrector_stalls(40.0) == STATE_STALLS == 0
    assert corrector_stalls(40.0, 3) == 3 and PRESSURE_STALLS == MAX_STALLS
    for theta in (5.0, EVERY_STATE_BELOW - 0.5, 180.0 - EVERY_STATE_BELOW + 0.5):
        assert corrector_stalls(theta) == MAX_STALLS
