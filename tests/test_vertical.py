"""Drops on a vertical fiber held by hysteresis (barrel.vertical)."""

import math

import numpy as np
import pytest

from barrel.elliptic import from_volume
from barrel.vertical import DropSlides, VerticalBarrel, sliding_volume, vertical_barrel

# Issue 5's case: advancing 40 deg, receding 20 deg, V_R = 100.
ADV, REC, VOL = 40.0, 20.0, 100.0


@pytest.mark.parametrize("bond", [0.001, 0.01])
def test_force_balance(bond):
    # The shooting imposes only the volume; the top angle comes out of the ODE. The exact
    # balance 2 pi (cos top - cos bottom) = Bo V must then hold to the ODE tolerance: 10 x
    # rtol (the acceptance factor of the shooting) on each of the O(2 pi) force terms.
    rtol = 1e-10
    drop = vertical_barrel(VOL, ADV, REC, bond, rtol=rtol)
    assert drop.converged
    balance = 2.0 * math.pi * (math.cos(math.radians(drop.top_angle))
                               - math.cos(math.radians(ADV)))
    assert abs(balance - bond * drop.volume) <= 10.0 * rtol * 2.0 * math.pi
    assert abs(drop.force_residual) <= 10.0 * rtol * 2.0 * math.pi
    # volume matched to the root-finder's stopping tolerance (rtol / 10, with margin)
    assert abs(drop.volume / VOL - 1.0) <= rtol
    assert drop.bottom_angle == ADV and REC <= drop.top_angle < ADV


def test_zero_bond_is_carroll_barrel():
    # At Bo = 0 the shot from the contact line must reproduce the closed form (issue 2's
    # acceptance, 10 x rtol), and be up-down symmetric.
    rtol = 1e-10
    drop = vertical_barrel(VOL, ADV, ADV, 0.0, rtol=rtol)
    exact = from_volume(VOL, ADV)
    for k in ("length", "area_lv", "energy", "thickness", "pressure"):
        assert abs(getattr(drop, k) / getattr(exact, k) - 1.0) <= 10.0 * rtol, k
    assert abs(drop.top_angle - ADV) <= math.degrees(10.0 * rtol)
    # symmetry: centroid and apex at mid-length, to 10 x rtol of the length
    assert abs(drop.centroid_x - 0.5 * drop.length) <= 10.0 * rtol * drop.length
    assert abs(drop.apex_x - 0.5 * drop.length) <= 10.0 * rtol * drop.length


def test_small_bond_tends_to_carroll_like_bond():
    # The difference from Carroll's barrel at the advancing angle is first order in Bo:
    # fit log|diff| against log Bo over Bo in 1e-4..1e-2. Measured slopes are 1.01-1.07 (the
    # top end, V close to the sliding volume 109, adds O(Bo^2)); 0.1 admits that and
    # rejects any other integer order.
    bonds = np.logspace(-4.0, -2.0, 5)
    drops = vertical_barrel(VOL, ADV, REC, bonds, rtol=1e-10)
    exact = from_volume(VOL, ADV)
    assert np.all(drops.converged)
    for k in ("length", "area_lv", "energy", "thickness"):
        diff = np.abs(getattr(drops, k) / getattr(exact, k) - 1.0)
        slope = np.polyfit(np.log(bonds), np.log(diff), 1)[0]
        assert abs(slope - 1.0) <= 0.1, (k, slope)
    pressure_mid = drops.pressure - bonds * drops.centroid_x
    slope = np.polyfit(np.log(bonds), np.log(np.abs(pressure_mid / exact.pressure - 1.0)), 1)[0]
    assert abs(slope - 1.0) <= 0.1


def test_sliding_volume_formula():
    # Independent arithmetic of 2 pi (cos 20 - cos 40) / Bo; exact to rounding (1e-14).
    for bond in (0.001, 0.01, 1.0):
        expect = 2.0 * math.pi * (math.cos(math.radians(REC)) - math.cos(math.radians(ADV))) / bond
        assert abs(sliding_volume(ADV, REC, bond) / expect - 1.0) <= 1e-14
    assert sliding_volume(ADV, REC, 0.0) == math.inf
    assert sliding_volume(ADV, ADV, 0.01) == 0.0
    out = sliding_volume(ADV, REC, np.array([0.0, 0.01]))
    assert out.shape == (2,) and out[0] == math.inf


def test_slides_beyond_sliding_volume():
    bond = 0.01
    limit = sliding_volume(ADV, REC, bond)
    held = vertical_barrel(0.999 * limit, ADV, REC, bond, rtol=1e-8)
    # on the verge: top angle just above the receding angle (Bo V = 0.999 of the limit)
    assert held.converged and REC < held.top_angle < REC + 0.5
    with pytest.raises(DropSlides) as err:
        vertical_barrel(1.001 * limit, ADV, REC, bond)
    assert err.value.sliding_volume == limit and "slides" in str(err.value)
    # no hysteresis and gravity along the fiber: slides at any volume
    with pytest.raises(DropSlides):
        vertical_barrel(1e-3, ADV, ADV, 1e-6)


@pytest.mark.parametrize("vol, adv, rec, load", [
    (1.0, 40.0, 20.0, 0.9),        # tiny drop, Bo ~ 1
    (20.0, 150.0, 10.0, 0.9),      # overhanging bottom, wide hysteresis
    (1e4, 40.0, 20.0, 0.9),        # big drop
    (0.01, 60.0, 30.0, 0.9),       # Bo ~ 200
    (50.0, 10.0, 0.0, 0.999),      # top contact nearly tangent (top angle ~ 0.3 deg)
    (20.0, 179.0, 178.0, 0.9),     # near-180 deg angles at both ends
    (10.0, 0.5, 0.0, 0.9),         # bottom nearly tangent to the fiber
])
def test_hard_cases(vol, adv, rec, load):
    # bond = load x the largest the hysteresis holds at this volume.
    # Converged, finite, and the force balance to 10 x rtol on the 2 pi force scale.
    rtol = 1e-9
    bond = load * sliding_volume(adv, rec, 1.0) / vol
    drop = vertical_barrel(vol, adv, rec, bond, rtol=rtol)
    assert drop.converged
    assert all(math.isfinite(getattr(drop, k)) for k in
               ("length", "area_lv", "energy", "pressure", "top_angle", "thickness"))
    assert abs(drop.force_residual) <= 10.0 * rtol * 2.0 * math.pi
    assert rec <= drop.top_angle <= adv


def test_profile_closes_on_fiber():
    drop = vertical_barrel(VOL, ADV, REC, 0.01, rtol=1e-10)
    x, r = drop.profile(101)
    assert x.shape == r.shape == (101,)
    # re-integration at rtol/10 reproduces the ends to well within 1e-8 of the fiber radius
    assert abs(r[0] - 1.0) <= 1e-8 and abs(r[-1] - 1.0) <= 1e-8
    assert abs(x[-1] - drop.length) <= 1e-8 * drop.length
    assert abs(r.max() - 1.0 - drop.thickness) <= 1e-3 * drop.thickness  # sampled maximum


def test_broadcasting_and_fields():
    drops = vertical_barrel(np.array([[50.0], [100.0]]), ADV, REC, np.array([0.0, 0.005, 0.01]))
    assert isinstance(drops, VerticalBarrel) and drops.method == "vertical shooting"
    for k in ("volume", "top_angle", "pressure", "length", "energy", "converged", "wall_time"):
        assert np.shape(getattr(drops, k)) == (2, 3), k
    x, r = drops.profile(20)
    assert x.shape == (2, 3, 20)
    one = vertical_barrel(100.0, ADV, REC, 0.005)
    assert isinstance(one.length, float)
    assert abs(one.length - drops.length[1, 1]) <= 1e-12 * one.length


@pytest.mark.parametrize("args, words", [
    ((0.0, 40.0, 20.0, 0.01), ["volume", "(0, inf)"]),
    ((10.0, 40.0, 50.0, 0.01), ["receding_angle", "advancing_angle", "50.0"]),
    ((10.0, 180.0, 20.0, 0.01), ["advancing_angle", "(0, 180)"]),
    ((10.0, 0.0, 0.0, 0.0), ["advancing_angle", "(0, 180)"]),
    ((10.0, 40.0, -1.0, 0.01), ["receding_angle", "[0, 180)"]),
    ((10.0, 40.0, 20.0, -0.01), ["bond", "[0, inf)"]),
    ((float("nan"), 40.0, 20.0, 0.01), ["volume", "finite"]),
    ((10.0, 40.0, [10.0, 45.0], 0.01), ["receding_angle", "45.0", "index 1"]),
])
def test_bad_input(args, words):
    with pytest.raises(ValueError) as err:
        vertical_barrel(*args)
    for word in words:
        assert word in str(err.value)


@pytest.mark.parametrize("volume, advancing, receding", [(100.0, 40.0, 20.0), (20.0, 120.0, 100.0)])
def test_projected_area_tends_to_the_exact_barrels(volume, advancing, receding):
    # independent routes: the closed form's envelope integral vs the sampled ODE meridian;
    # at Bo = 1e-7 gravity shifts it by ~1e-7, the 2001-point trapezoid by ~1e-6
    vb = vertical_barrel(volume, advancing, receding, 1e-7)
    exact = from_volume(volume, advancing)
    assert vb.projected_area() == pytest.approx(exact.projected_area, rel=1e-5)
