"""The front door: choose's rules, effects switched on only when the scene has them, SI."""

import json
import math

import numpy as np
import pytest

import barrel
import clam3d
from clam3d import Scene, choose

HORIZONTAL = (0.0, 0.0, -1.0)
VERTICAL = (-1.0, 0.0, 0.0)
TILTED = (-0.5, 0.0, -math.sqrt(0.75))
HYST = dict(advancing_angle=40.0, receding_angle=20.0)


@pytest.mark.parametrize(
    "scene, method, effects, words",
    [
        (Scene(37.8, 30.0), "closed_form", ("surface tension", "wetting"), "Carroll"),
        (Scene(37.8, 30.0, shape="clamshell"), "mesh", ("surface tension", "wetting"), "clamshell"),
        (Scene(37.8, 30.0, bond=0.0218), "mesh", ("surface tension", "wetting", "gravity"),
         "gravity across"),
        (Scene(37.8, 30.0, shape="auto"), "compare", ("surface tension", "wetting"), "compared"),
        (Scene(100.0, 30.0, bond=0.01, gravity=VERTICAL), "slides",
         ("surface tension", "wetting", "gravity"), "slides"),
        (Scene(100.0, 30.0, bond=0.01, gravity=TILTED), "slides",
         ("surface tension", "wetting", "gravity"), "single Young angle"),
        (Scene(100.0, 30.0, bond=0.01, gravity=VERTICAL, **HYST), "vertical_shooting",
         ("surface tension", "wetting", "gravity", "hysteresis"), "no mesh"),
        (Scene(120.0, 30.0, bond=0.01, gravity=VERTICAL, **HYST), "slides",
         ("surface tension", "wetting", "gravity", "hysteresis"), "exceeds"),
        (Scene(100.0, 30.0, bond=0.01, gravity=TILTED, **HYST), "unsupported",
         ("surface tension", "wetting", "gravity", "hysteresis"), "not modelled"),
        (Scene(100.0, 30.0, bond=0.01, gravity=VERTICAL, shape="clamshell", **HYST),
         "unsupported", ("surface tension", "wetting", "gravity", "hysteresis"), "clamshell"),
        # hysteresis without gravity along the fiber changes nothing: the Young angle is used
        (Scene(100.0, 30.0, **HYST), "closed_form", ("surface tension", "wetting"), "Carroll"),
        # a vertical fiber at Bo = 0 is just a barrel
        (Scene(100.0, 30.0, gravity=VERTICAL), "closed_form", ("surface tension", "wetting"),
         "Carroll"),
    ],
)
def test_choose_rules(scene, method, effects, words):
    c = choose(scene)
    assert c.method == method
    assert c.effects == effects
    assert words in c.reason


@pytest.fixture
def no_mesh(monkeypatch):
    """Make every way of building a mesh fail loudly."""
    def refuse(*args, **kwargs):
        raise AssertionError("a mesh was built")
    monkeypatch.setattr(clam3d.outcomes, "solve_mesh", refuse)
    monkeypatch.setattr(clam3d.mesh, "revolve", refuse)
    monkeypatch.setattr(clam3d.start, "clamshell_start", refuse)


def test_no_mesh_for_a_zero_gravity_barrel(no_mesh):
    eq = clam3d.solve(Scene(37.8, 30.0))
    exact = barrel.from_volume(37.8, 30.0)
    assert eq.method == "closed_form" and eq.vertices is None
    assert eq.energy == exact.energy and eq.pressure == exact.pressure
    assert eq.projected_area == exact.projected_area
    assert "gravity" not in eq.effects
    # stability from the axisymmetric eigenproblem, still no mesh: V_R 37.8 is above the
    # 30 deg roll-up volume 17.83, so stable; the lowest pair is the m = 1 roll-up mode
    exact_st = barrel.stability(37.8, 30.0)
    assert eq.stable is True
    assert eq.eigenvalues[:2] == pytest.approx((exact_st.lowest,) * 2, rel=1e-10)
    assert abs(eq.symmetry_modes["translation x"]) < 1e-9
    assert "m = 1" in eq.events[0]


def test_closed_form_barrel_below_roll_up_is_unstable(no_mesh):
    eq = clam3d.solve(Scene(10.0, 60.0))
    assert eq.method == "closed_form" and eq.stable is False and eq.eigenvalues[0] < 0.0


def test_closed_form_outside_the_stability_range_says_so(no_mesh):
    # theta = 0 is a valid barrel but outside barrel.stability's [0.001, 179.999] deg: the
    # shape is returned, the verdict left unknown, and the reason given
    eq = clam3d.solve(Scene(100.0, 0.0))
    assert eq.method == "closed_form" and eq.converged
    assert eq.stable is None and eq.eigenvalues == ()
    assert eq.events[0].startswith("stability not computed") and "contact_angle" in eq.events[0]


def test_no_mesh_for_a_vertical_fiber_barrel(no_mesh):
    eq = clam3d.solve(Scene(100.0, 30.0, bond=0.01, gravity=VERTICAL, **HYST))
    assert eq.method == "vertical_shooting" and eq.vertices is None and eq.converged
    bottom, top = eq.contact_angles
    assert bottom == 40.0
    # the axial force balance 2 pi (cos top - cos bottom) = Bo V holds to the ODE tolerance
    balance = 2 * math.pi * (math.cos(math.radians(top)) - math.cos(math.radians(bottom)))
    assert balance == pytest.approx(0.01 * 100.0, rel=1e-8)


@pytest.mark.parametrize("bond", [0.001, 0.01])
def test_sliding_volume_matches_the_force_balance(bond):
    held = 2 * math.pi * (math.cos(math.radians(20)) - math.cos(math.radians(40))) / bond
    below = clam3d.solve(Scene(0.999 * held, 30.0, bond=bond, gravity=VERTICAL, **HYST))
    above = clam3d.solve(Scene(1.001 * held, 30.0, bond=bond, gravity=VERTICAL, **HYST))
    assert below.method == "vertical_shooting"
    assert above.method == "slides" and above.morphology == "none"
    assert above.sliding_volume == pytest.approx(held, rel=1e-14)
    assert math.isnan(above.energy)


def test_tilted_fiber_without_hysteresis_slides_and_with_it_is_unsupported():
    eq = clam3d.solve(Scene(50.0, 30.0, bond=0.01, gravity=TILTED))
    assert eq.method == "slides" and eq.vertices is None
    with pytest.raises(NotImplementedError, match="tilted"):
        clam3d.solve(Scene(50.0, 30.0, bond=0.01, gravity=TILTED, **HYST))


def test_forced_method_is_recorded_and_checked():
    eq = clam3d.solve(Scene(100.0, 20.0), method="mesh", edge_length=0.35)
    assert eq.method == "mesh" and "forced" in eq.reason and "closed_form" in eq.reason
    exact = barrel.from_volume(100.0, 20.0)
    # h = 0.35: the mesh's O(h^2) energy error is ~2e-3 (issue 3 benchmark)
    assert eq.energy == pytest.approx(exact.energy, rel=5e-3)
    with pytest.raises(ValueError, match="bond = 0"):
        clam3d.solve(Scene(100.0, 20.0, bond=0.01), method="closed_form")
    with pytest.raises(ValueError, match="method must be one of"):
        clam3d.solve(Scene(100.0, 20.0), method="evolver")


def test_si_round_trip_water_on_a_04_mm_fiber():
    r = 4e-4
    scene = Scene.from_si(r, 37.8 * r**3, 30.0, shape="barrel")
    # water: rho g r^2 / gamma = 998 * 9.81 * (4e-4)^2 / 0.072
    assert round(scene.bond, 4) == 0.0218
    assert scene.volume == pytest.approx(37.8, rel=1e-14)
    flat = Scene.from_si(r, 37.8 * r**3, 30.0, gravity=0.0, shape="barrel")
    eq = clam3d.solve(flat)
    si = eq.si()
    exact = barrel.from_volume(37.8, 30.0)
    gamma = 0.072
    assert si["energy_si"] == pytest.approx(exact.energy * gamma * r**2, rel=1e-14)
    assert si["pressure_si"] == pytest.approx(exact.pressure * gamma / r, rel=1e-14)
    assert si["volume_si"] == pytest.approx(37.8 * r**3, rel=1e-14)
    assert si["length_si"] == pytest.approx(exact.length * r, rel=1e-14)
    assert si["projected_area_si"] == pytest.approx(exact.projected_area * r**2, rel=1e-14)


def test_from_si_tilt_sets_the_gravity_direction():
    assert Scene.from_si(1e-4, 1e-12, 30.0).gravity == (0.0, 0.0, -1.0)
    assert Scene.from_si(1e-4, 1e-12, 30.0, tilt=90.0).gravity == (-1.0, 0.0, 0.0)
    g = Scene.from_si(1e-4, 1e-12, 30.0, tilt=30.0).gravity
    assert g == pytest.approx((-0.5, 0.0, -math.sqrt(0.75)), abs=1e-15)


def test_result_serialises():
    eq = clam3d.solve(Scene.from_si(4e-4, 1e-9, 30.0, gravity=0.0, shape="barrel"))
    data = json.loads(json.dumps(eq.to_dict()))
    assert data["method"] == "closed_form" and data["scene"]["si"]["fiber_radius"] == 4e-4
    frame = eq.to_frame()
    assert len(frame) == 1
    assert frame["energy [gamma r^2]"].item() == eq.energy
    assert frame["energy_si [J]"].item() == pytest.approx(eq.energy * 0.072 * 4e-4**2)
    slid = clam3d.solve(Scene(50.0, 30.0, bond=0.01, gravity=VERTICAL))
    assert json.loads(json.dumps(slid.to_dict()))["energy"] is None  # NaN -> null


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(volume=float("nan"), contact_angle=30.0), "volume must be finite"),
        (dict(volume=-1.0, contact_angle=30.0), "volume must be > 0"),
        (dict(volume=10.0, contact_angle=180.0), r"contact_angle must be in \[0, 180\)"),
        (dict(volume=10.0, contact_angle=30.0, bond=-0.1), "bond must be >= 0"),
        (dict(volume=10.0, contact_angle=30.0, gravity=(0, 0, 0)), "gravity must be a non-zero"),
        (dict(volume=10.0, contact_angle=30.0, shape="drop"), "shape must be one of"),
        (dict(volume=10.0, contact_angle=30.0, advancing_angle=40.0), "given together"),
        (dict(volume=10.0, contact_angle=50.0, **HYST), "receding_angle <= contact_angle"),
    ],
)
def test_scene_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Scene(**kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(fiber_radius=0.0, volume=1e-9, contact_angle=30.0), "fiber_radius must be > 0"),
        (dict(fiber_radius=1e-4, volume=1e-9, contact_angle=30.0, tilt=100.0), "tilt must be in"),
        (dict(fiber_radius=1e-4, volume=1e-9, contact_angle=30.0, surface_tension=0.0),
         "surface_tension must be > 0"),
        (dict(fiber_radius=1e-4, volume=-1e-9, contact_angle=30.0), "volume must be > 0"),
    ],
)
def test_from_si_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Scene.from_si(**kwargs)


def test_vertical_barrel_tends_to_carroll_as_bond_vanishes():
    # the difference from the Carroll barrel at the advancing angle falls like Bo
    exact = barrel.from_volume(100.0, 40.0)
    bonds = np.array([1e-4, 1e-3, 1e-2])
    diffs = []
    for bo in bonds:
        eq = clam3d.solve(Scene(100.0, 30.0, bond=bo, gravity=VERTICAL, **HYST))
        diffs.append(abs(eq.area_lv / exact.area_lv - 1.0))
    slope = np.polyfit(np.log(bonds), np.log(diffs), 1)[0]
    # first order in Bo; 0.9..1.15 allows the O(Bo^2) curvature over two decades
    assert 0.9 < slope < 1.15, slope


@pytest.mark.parametrize("volume, theta, winner", [(100.0, 20.0, "barrel"),
                                                   (37.8, 60.0, "clamshell")])
def test_auto_returns_the_stable_state_of_lowest_energy(volume, theta, winner):
    eq = clam3d.solve(Scene(volume, theta, shape="auto"))
    assert eq.morphology == winner and eq.converged and eq.stable is True
    assert "barrel: E =" in eq.reason and "clamshell: E =" in eq.reason
    if winner == "barrel":
        # the exact barrel is returned, with its exact stability (no mesh for it)
        assert eq.method == "closed_form" and eq.vertices is None
        assert eq.energy == barrel.from_volume(volume, theta).energy
    else:
        # no inflection at theta = 60 deg, V_R = 37.8: below the roll-up volume 214.7, the
        # barrel is unstable (barrel.stability, m = 1)
        assert not barrel.from_volume(volume, theta).has_inflection
        exact = [c for c in eq.candidates if c["method"] == "closed_form"][0]
        assert exact["energy"] == barrel.from_volume(volume, theta).energy
        assert exact["stable"] is False and ", unstable" in eq.reason
