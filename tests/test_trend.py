"""clam3d.trend: what a sagging barrel's branch that stopped short shows (stand-in branches
of revolved barrels shifted down, whose film over the top is known in closed form)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from clam3d import Scene
from clam3d.branch import Branch, film_of
from clam3d.measure import upper_film
from clam3d.mesh import Sizing, revolve
from clam3d.trend import FILM_MARGIN, film_drains, unstable_throughout

#: The stand-in barrel: meridian r(x) = 1 + A (1 - (x / L)^2), its film over the top A.
A, L, H = 1.0, 3.0, 0.2


def _barrel(sag):
    """The revolved barrel moved down by ``sag`` [r]: its top film is A - sag (exactly, at
    the vertex the meridian puts at x = 0 on the top line)."""
    x = np.linspace(-L, L, 61)
    mesh = revolve(x, 1.0 + A * (1.0 - (x / L) ** 2), H)
    v = mesh.vertices.copy()
    v[:, 2] -= sag
    return v, mesh.faces


def _branch(values, sags, eigenvalue=0.02, end="failed"):
    tail = []
    for value, sag in zip(values, sags):
        v, f = _barrel(sag)
        tail.append((value, SimpleNamespace(vertices=v, faces=f, eigenvalues=(eigenvalue,)),
                     None))
    states = tuple(eq for _, eq, _ in tail)
    scene = Scene(300.0, 30.0, bond=values[0], shape="barrel")
    films = tuple(film_of(scene, eq) for eq in states)
    return Branch(scene, "bond", tuple(values), states, end,
                  "no barrel converged beyond bond = ... (contact line crept)",
                  sizing=Sizing(H), tail=tuple(tail), films=films)


def test_the_upper_film_of_a_revolved_barrel_is_its_bulge_less_its_sag():
    # the cut runs over flat triangles inside the convex smooth surface: below it by at most
    # a chord's sag, h^2 / (8 rho) <= h^2 / 8 round the fiber (rho >= 1), plus the
    # meridian's, (2 A / L^2) (h sqrt(3) / 2)^2 / 8 along it; a shift in z moves the cut
    # (in the plane y = 0) rigidly, so the film falls by the sag exactly
    chord = H ** 2 / 8.0 + (2.0 * A / L ** 2) * (H * math.sqrt(3.0) / 2.0) ** 2 / 8.0
    film0 = upper_film(*_barrel(0.0), (0.0, 1.0))[0]
    assert A - chord <= film0 <= A + 1e-12
    for sag in (0.3, 0.7):
        film, (x0, x1) = upper_film(*_barrel(sag), (0.0, 1.0))
        assert film == pytest.approx(film0 - sag, abs=1e-12)
        # the cut's ends are the contact lines at x = -L, L (the end rings are on the fiber)
        assert (x0, x1) == pytest.approx((-L, L), abs=1e-9)
    # against the side below the fiber the same drop is thicker by the sag
    below = upper_film(*_barrel(0.3), (0.0, -1.0))[0]
    assert A + 0.3 - chord <= below <= A + 0.3 + 1e-12


def test_a_draining_film_puts_the_barrels_change_where_its_line_reaches_zero():
    # the film A - sag falls linearly in Bo, reaching zero at Bo 0.02
    values = np.linspace(0.005, 0.014, 8)
    sags = A * values / 0.02
    trend = film_drains(Scene(300.0, 30.0, bond=0.1, shape="barrel"), _branch(values, sags))
    assert trend is not None and trend.kind == "film drains"
    # the film is film0 - sag exactly (above), so its straight line reaches zero where the
    # sag is film0: at Bo 0.02 film0 / A
    film0 = upper_film(*_barrel(0.0), (0.0, 1.0))[0]
    assert trend.value == pytest.approx(0.02 * film0 / A, rel=1e-9)
    assert "hanging below the fiber" in trend.text
    # a scene closer than FILM_MARGIN times the extrapolation's reach is not called past it
    close = 0.014 + 0.9 * FILM_MARGIN * (0.02 - 0.014)
    assert film_drains(Scene(300.0, 30.0, bond=close, shape="barrel"),
                       _branch(values, sags)) is None


@pytest.mark.parametrize("sags, why", [
    # it drained by only 20 % since the branch's start (FILM_DRAINED is 40 %)
    (A * np.linspace(0.0, 0.2, 8), "too little"),
    # it thickened again on the last state
    (np.r_[A * np.linspace(0.0, 0.8, 7), 0.7], "not falling"),
])
def test_a_film_that_does_not_drain_shows_nothing(sags, why):
    values = np.linspace(0.005, 0.014, 8)
    assert film_drains(Scene(300.0, 30.0, bond=0.1, shape="barrel"),
                       _branch(values, sags)) is None, why


def test_only_a_stopped_barrel_under_gravity_across_the_fiber_shows_a_trend():
    values = np.linspace(0.005, 0.014, 8)
    sags = A * values / 0.02
    reached = _branch(values, sags, end="reached")
    assert film_drains(Scene(300.0, 30.0, bond=0.1, shape="barrel"), reached) is None
    clamshell = Scene(300.0, 30.0, bond=0.1, shape="clamshell")
    assert film_drains(clamshell, _branch(values, sags)) is None


def test_a_barrel_unstable_at_every_state_and_more_so_at_the_end():
    values = np.linspace(0.005, 0.014, 8)
    branch = _branch(values, np.zeros(8), eigenvalue=-0.05)
    branch = Branch(branch.scene, "bond", branch.values,
                    tuple(SimpleNamespace(eigenvalues=(-0.05 - 0.01 * k,)) for k in range(8)),
                    "failed", branch.reason, sizing=branch.sizing, tail=branch.tail)
    trend = unstable_throughout(Scene(3000.0, 150.0, bond=0.1, shape="barrel"), branch)
    assert trend is not None and trend.kind == "unstable" and math.isnan(trend.value)
    # one stable state on the way, or an eigenvalue rising back towards zero: no trend
    rising = Branch(branch.scene, "bond", branch.values,
                    tuple(SimpleNamespace(eigenvalues=(-0.05 + 0.005 * k,)) for k in range(8)),
                    "failed", branch.reason, sizing=branch.sizing, tail=branch.tail)
    assert unstable_throughout(Scene(3000.0, 150.0, bond=0.1, shape="barrel"), rising) is None
    stable = _branch(values, np.zeros(8), eigenvalue=0.02)
    assert unstable_throughout(Scene(3000.0, 150.0, bond=0.1, shape="barrel"), stable) is None


def test_a_heavy_barrel_whose_film_drains_turns_and_falls_with_the_clamshells_fold():
    # the barrel turned, and the clamshell's located fold before the scene makes it fall off
    from clam3d import outcomes

    values = np.linspace(0.005, 0.014, 8)
    branch = _branch(values, A * values / 0.02)
    heavy = Scene(300.0, 30.0, bond=0.1, shape="barrel")         # Bo V_R = 30 > 8 pi
    label = "continuation in bond (test)"
    turned = outcomes._trend(heavy, branch, label, outcomes._drained(heavy, branch, label))
    assert turned.kind == "turned" and turned.side == pytest.approx((0.0, -1.0))
    assert "film over the top of the fiber drains" in turned.text
    # a light drop's draining film is read beside its failed route (taken when every route
    # failed), not in place of it ...
    light = Scene(200.0, 30.0, bond=0.1, shape="barrel")         # Bo V_R = 20 < 8 pi
    drained = outcomes._drained(light, branch, label)
    assert outcomes._trend(light, branch, label, drained) is None
    assert drained.kind == "turned"
    # ... and a barrel unstable all along is read as no place to rest for heavy drops only
    steady = _branch(values, np.zeros(8), eigenvalue=-0.05)
    unstable = Branch(steady.scene, "bond", steady.values,
                      tuple(SimpleNamespace(eigenvalues=(-0.05 - 0.01 * k,)) for k in range(8)),
                      "failed", steady.reason, sizing=steady.sizing, tail=steady.tail,
                      films=steady.films)
    heavy_wet = Scene(3000.0, 150.0, bond=0.1, shape="barrel")  # Bo V_R = 300
    light_wet = Scene(5.0, 150.0, bond=0.1, shape="barrel")     # Bo V_R = 0.5
    assert outcomes._trend(heavy_wet, unstable, "test",
                           outcomes._drained(heavy_wet, unstable, "test")).kind == "unstable"
    assert outcomes._trend(light_wet, unstable, "test",
                           outcomes._drained(light_wet, unstable, "test")) is None
    fold = SimpleNamespace(kind="fold", value=97.5, uncertainty=0.05, last=None)
    ends = outcomes._Answer("ends", "the pendant clamshell branch folds at V_R = 97.5 (test)",
                            limit=fold)
    eq = outcomes._combine(heavy, turned, ends)
    assert eq.outcome == "no equilibrium" and eq.morphology == "none"
    assert "film is gone near Bo" in eq.reason and "folds at V_R = 97.5" in eq.reason
