"""Carroll's closed form against an independent mpmath quadrature of the first integral."""

import subprocess
import sys

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import barrel
from reference import barrel_reference

QUANTITIES = ("length", "volume", "area_lv", "area_sl", "energy", "projected_area")


def worst_error(eps_values, angles):
    """Largest relative error of each quantity against the mpmath reference."""
    worst = dict.fromkeys(QUANTITIES, 0.0)
    for eps in eps_values:
        for theta in angles:
            b = barrel.from_thickness(eps, theta)
            ref = barrel_reference(eps, theta)
            for q in QUANTITIES:
                err = abs(getattr(b, q) - float(ref[q])) / abs(float(ref[q]))
                worst[q] = max(worst[q], err)
    return worst


# The acceptance grid: n in [1.001, 1e3] (log), theta in [1, 179] deg. 1e-12 relative is
# about 5000 ulps: room for the few bits F - J1 and the I_V reduction lose, far below any
# formula error (a wrong term is off by O(1)).
MAIN_EPS = np.logspace(-3, np.log10(999.0), 7)
MAIN_ANGLES = [1.0, 20.0, 45.0, 89.0, 90.0, 91.0, 135.0, 179.0]


def test_closed_form_matches_quadrature_main_grid():
    worst = worst_error(MAIN_EPS, MAIN_ANGLES)
    assert max(worst.values()) <= 1e-12, worst


@pytest.mark.slow
def test_closed_form_matches_quadrature_fine_grid():
    worst = worst_error(np.logspace(-3, np.log10(999.0), 25), np.linspace(1.0, 179.0, 25))
    assert max(worst.values()) <= 1e-12, worst


# Corners: drops barely thicker than the fiber, huge drops, near 0 and near 180 deg, each
# crossed with the other variable's range. 1e-9 is the acceptance bound; the formulas keep
# the small factors explicit, so they should in fact do far better.
CORNERS = [  # 15-40 s of mpmath each: pytest -m slow runs them (the main grid runs always)
    pytest.param(np.logspace(-8, -3, 6), [0.0, 0.5, 1.0, 10.0, 60.0, 90.0, 120.0, 179.0, 179.99],
                 marks=pytest.mark.slow),
    pytest.param(np.logspace(3, 6, 4), [0.0, 0.5, 1.0, 30.0, 90.0, 150.0, 179.0, 179.99],
                 marks=pytest.mark.slow),
    pytest.param(np.logspace(-3, 3, 4), [0.0, 1e-3, 0.5, 1.0, 179.0, 179.5, 179.99],
                 marks=pytest.mark.slow),
]


@pytest.mark.parametrize("eps_values, angles", CORNERS)
def test_closed_form_matches_quadrature_corners(eps_values, angles):
    worst = worst_error(eps_values, angles)
    assert max(worst.values()) <= 1e-9, worst


@pytest.mark.parametrize("eps, theta", [(1e-4, 30.0), (0.5, 10.0), (2.0, 60.0), (50.0, 120.0)])
def test_pressure_is_dE_dV_of_the_reference(eps, theta):
    # An independent pressure: the derivative dE/dV of the quadrature reference itself
    # (mpmath differentiation, 30 digits outside, more inside), against the closed form 2(n - c)/(n^2 - 1).
    with mp.workdps(30):
        def e_of(x):
            return barrel_reference(x, theta)["energy"]

        def v_of(x):
            return barrel_reference(x, theta)["volume"]

        x0 = mp.mpf(eps)
        p_ref = mp.diff(e_of, x0) / mp.diff(v_of, x0)
    b = barrel.from_thickness(eps, theta)
    # 1e-12: mpmath's differences are good to ~20 digits; this tests the formula, not rounding.
    assert b.pressure == pytest.approx(float(p_ref), rel=1e-12)


def test_dE_dV_equals_pressure_across_grid():
    vol = np.logspace(-3, 8, 12)[:, None]
    theta = np.array([0.0, 5.0, 30.0, 60.0, 90.0, 120.0, 170.0])[None, :]
    h = 1e-5
    up = barrel.from_volume(vol * (1 + h), theta)
    down = barrel.from_volume(vol * (1 - h), theta)
    mid = barrel.from_volume(vol, theta)
    dEdV = (up.energy - down.energy) / (up.volume - down.volume)
    # Central difference with relative step 1e-5: truncation ~ h^2 = 1e-10, rounding
    # ~ 1e-16 E / (h V p) <~ 1e-10 here; the acceptance bound is 1e-7.
    rel = np.abs(dEdV / mid.pressure - 1.0)
    assert rel.max() <= 1e-7, rel.max()


def test_from_volume_round_trip_full_range():
    vol = np.logspace(-6, 9, 61)[:, None]
    theta = np.concatenate([[0.0, 1e-3, 0.5], np.linspace(1, 179, 15), [179.9, 179.99]])[None, :]
    b = barrel.from_volume(vol, theta)
    rel = np.abs(b.volume / vol - 1.0)
    # Acceptance 1e-12; the root finder stops at 2e-15 in log V.
    assert rel.max() <= 1e-12, rel.max()
    assert b.volume.shape == (61, 20)


def test_volume_is_monotone_in_apex_radius():
    # Documents why from_volume's answer is unique: V_R(n) increases at every angle.
    eps = np.logspace(-10, 7, 300)[:, None]
    theta = np.linspace(0.0, 179.99, 60)[None, :]
    v = barrel.from_thickness(eps, theta).volume
    assert np.all(np.diff(v, axis=0) > 0)


def test_scalar_in_scalar_out_and_broadcasting():
    b = barrel.from_volume(37.8, 30.0)
    assert isinstance(b.volume, float) and isinstance(b.has_inflection, bool)
    arr = barrel.from_apex(np.array([1.5, 2.0, 3.0]), 30.0)
    assert arr.volume.shape == (3,)
    assert arr.energy[1] == pytest.approx(barrel.from_apex(2.0, 30.0).energy, rel=1e-15)


def test_energy_and_areas_are_consistent():
    b = barrel.from_apex(np.array([1.01, 2.0, 40.0]), np.array([10.0, 70.0, 150.0]))
    c = np.cos(np.deg2rad(b.contact_angle))
    assert np.allclose(b.energy, b.area_lv - c * b.area_sl, rtol=1e-13)
    assert np.allclose(b.area_sl, 2 * np.pi * b.length, rtol=1e-15)


@pytest.mark.parametrize("n, theta", [(3.0, 30.0), (1.2, 100.0), (10.0, 160.0)])
def test_profile_ends_on_fiber_and_integrates_to_the_volume(n, theta):
    b = barrel.from_apex(n, theta)
    z, r = b.profile(num=4001)
    assert r[0] == pytest.approx(1.0, abs=1e-12) and r[-1] == pytest.approx(1.0, abs=1e-12)
    assert z[-1] - z[0] == pytest.approx(b.length, rel=1e-12)
    assert r.max() == pytest.approx(n, rel=1e-12)
    # Pappus on the sampled meridian (works through overhangs: signed dz). Trapezoid
    # error ~ (L/num)^2: 1e-5 relative leaves room at this resolution.
    f = np.pi * (r ** 2 - 1.0)
    vol = np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(z))
    assert vol == pytest.approx(b.volume, rel=1e-5)


def test_inflection_limit_is_where_a_n_equals_one():
    theta = np.array([5.0, 30.0, 60.0, 85.0])
    b = barrel.inflection_limit(theta)
    assert np.allclose(b.a * b.n, 1.0, rtol=1e-13)
    assert np.allclose(b.n, np.tan(np.pi / 4 + np.deg2rad(theta) / 2), rtol=1e-13)
    assert np.all(barrel.from_apex(b.n * 1.01, theta).has_inflection)
    assert not np.any(barrel.from_apex(b.n * 0.99, theta).has_inflection)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: barrel.from_apex(1.0, 30.0), r"n must be in \(1, inf\), got 1.0"),
        (lambda: barrel.from_apex(np.array([2.0, 0.5]), 30.0), r"n .* got 0.5 at index 1"),
        (lambda: barrel.from_apex(np.nan, 30.0), "n must be finite"),
        (lambda: barrel.from_apex(2.0, np.inf), "contact_angle must be finite"),
        (lambda: barrel.from_apex(2.0, 180.0), r"contact_angle must be in \[0, 180\) deg"),
        (lambda: barrel.from_apex(2.0, -1.0), r"contact_angle must be in \[0, 180\) deg"),
        (lambda: barrel.from_volume(0.0, 30.0), r"volume must be in \(0, inf\)"),
        (lambda: barrel.from_volume(-3.0, 30.0), "volume"),
        (lambda: barrel.from_volume("abc", 30.0), "volume must be a real number"),
        (lambda: barrel.inflection_limit(90.0), r"contact_angle must be in \(0, 90\) deg"),
        (lambda: barrel.from_apex(2.0, 30.0).profile(1), "num must be"),
    ],
)
def test_bad_input_raises_clear_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_import_barrel_is_light():
    code = "import sys, barrel; print('numba' in sys.modules, 'matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


# Property tests over the whole acceptance ranges.
apex = st.floats(min_value=1.0 + 1e-8, max_value=1e6)
angle = st.floats(min_value=0.0, max_value=179.99)
volumes = st.floats(min_value=1e-6, max_value=1e9)


@settings(max_examples=300, deadline=None)
@given(n=apex, theta=angle, factor=st.floats(min_value=1.0 + 1e-6, max_value=10.0))
def test_property_finite_positive_and_increasing(n, theta, factor):
    b = barrel.from_apex(n, theta)
    for q in ("pressure", "length", "volume", "area_lv", "area_sl", "energy", "projected_area"):
        assert np.isfinite(getattr(b, q)), q
    assert b.length > 0 and b.volume > 0 and b.area_lv > 0 and b.energy > 0
    assert b.projected_area > 0
    assert barrel.from_apex(n * factor, theta).volume > b.volume


@settings(max_examples=200, deadline=None)
@given(vol=volumes, theta=angle)
def test_property_from_volume_round_trip(vol, theta):
    b = barrel.from_volume(vol, theta)
    assert b.volume == pytest.approx(vol, rel=1e-12)
    assert b.n > 1 and np.isfinite(b.energy)
