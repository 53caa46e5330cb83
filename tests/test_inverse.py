"""Carroll's inverse problem against the forward closed form and the mpmath reference."""

import numpy as np
import pytest

import barrel
from barrel.inverse import THETA_MAX
from reference import barrel_reference

EPS = np.finfo(float).eps

# The acceptance grid: theta 1..89 deg, V_R 2..1e5.
GRID_ANGLES = np.linspace(1.0, 89.0, 23)
GRID_VOLUMES = np.logspace(np.log10(2.0), 5.0, 16)


@pytest.fixture(scope="module")
def grid():
    theta, vol = np.meshgrid(GRID_ANGLES, GRID_VOLUMES, indexing="ij")
    return theta, vol, barrel.from_volume(vol, theta)


def test_round_trip_through_length_and_thickness(grid):
    theta, vol, b = grid
    back = barrel.from_dimensions(b.length, b.thickness)
    err = np.abs(back.contact_angle / theta - 1.0)
    kappa = barrel.sensitivity(vol, theta).condition
    # The thickness is passed exactly and the length carries the forward closed form's
    # rounding (a few ulps, README), so theta can be off by about kappa ulps: 20 ulps of
    # headroom per unit of condition (the benchmark measures at most 8).
    assert np.all(err <= 20.0 * EPS * kappa)
    # well conditioned here: kappa stays below 1e4 on this grid, so 1e-10 holds everywhere
    assert kappa.max() < 1e4 and err.max() <= 1e-10
    # the volume depends on theta weakly (d ln V / d theta small): at the forward's accuracy
    assert np.abs(back.volume / vol - 1.0).max() <= 1e-13


def test_round_trip_against_the_mpmath_reference():
    # independent: the length comes from a 40-digit quadrature of the first integral, not
    # from the closed form the inverse inverts
    for eps, theta in [(0.3, 5.0), (2.0, 30.0), (10.0, 60.0), (0.05, 85.0), (3.0, 120.0)]:
        length = float(barrel_reference(eps, theta)["length"])
        got = barrel.from_dimensions(length, eps).contact_angle
        kappa = barrel.sensitivity(barrel.from_thickness(eps, theta).volume, theta).condition
        # the closed form agrees with the reference to ~1e-13 (README): that, times kappa
        assert abs(got / theta - 1.0) <= 1e-13 * max(kappa, 1.0) + 1e-14


def test_round_trip_with_volume(grid):
    theta, vol, b = grid
    sel = (slice(None, None, 3), slice(None, None, 3))
    tv = barrel.from_thickness_and_volume(b.thickness[sel], vol[sel])
    lv = barrel.from_length_and_volume(b.length[sel], vol[sel])
    # theta from (t, V) has condition 1 / (theta d ln V / d theta), large where V is flat in
    # theta (quadratic near 0, and nearly a sphere's for fat drops): measured 6e-11 at 1 deg
    # and V_R 1e5, 8e-13 for (L, V). 1e-9 leaves an order of magnitude over the worst.
    assert np.abs(tv.contact_angle / theta[sel] - 1.0).max() <= 1e-9
    assert np.abs(lv.contact_angle / theta[sel] - 1.0).max() <= 1e-9
    assert np.abs(lv.thickness / b.thickness[sel] - 1.0).max() <= 1e-9


@pytest.mark.parametrize("thickness", [1e-6, 1e-3, 0.1, 1.0, 10.0, 1e3, 1e4])
def test_length_and_volume_fall_with_the_angle_so_the_answer_is_unique(thickness):
    theta = np.linspace(0.0, THETA_MAX, 4001)
    b = barrel.from_thickness(thickness, theta)
    assert np.all(np.diff(b.length) < 0) and np.all(np.diff(b.volume) < 0)


@pytest.mark.parametrize("volume", [1e-4, 1.0, 100.0, 1e4, 1e6])
def test_length_at_fixed_volume_falls_with_the_angle(volume):
    theta = np.linspace(0.0, THETA_MAX, 1001)
    assert np.all(np.diff(barrel.from_volume(volume, theta).length) < 0)


def test_the_range_ends_exactly():
    t = 1.4
    longest = barrel.from_thickness(t, 0.0).length
    shortest = barrel.from_thickness(t, THETA_MAX).length
    assert barrel.from_dimensions(longest, t).contact_angle == 0.0
    with pytest.raises(ValueError, match=r"length .* is too large for thickness 1.4"):
        barrel.from_dimensions(longest * (1 + 1e-12), t)
    with pytest.raises(ValueError, match=r"length .* is too small for thickness 1.4"):
        barrel.from_dimensions(shortest, t)  # the range is open at THETA_MAX


def test_nan_mode_flags_the_entries_without_a_barrel():
    b = barrel.from_dimensions([8.1, 20.0, 1.0, 0.5], [1.4, 1.4, 1.4, 1.4], errors="nan")
    assert np.isnan(b.contact_angle[1]) and np.isnan(b.volume[3])
    assert not b.has_inflection[1]
    assert b.contact_angle[0] == pytest.approx(barrel.from_dimensions(8.1, 1.4).contact_angle,
                                               rel=1e-15)
    assert np.isfinite(b.contact_angle[2])


def test_error_names_the_entry():
    with pytest.raises(ValueError, match=r"length 20 \[r\] at index \(1, 0\) is too large"):
        barrel.from_dimensions([[8.1], [20.0]], 1.4)
    with pytest.raises(ValueError, match=r"volume 1e\+06 \[r\^3\] is too large for thickness"):
        barrel.from_thickness_and_volume(1.4, 1e6)
    with pytest.raises(ValueError, match=r"length 100 \[r\] is too large for volume 10"):
        barrel.from_length_and_volume(100.0, 10.0)


@pytest.mark.parametrize("call, needle", [
    (lambda: barrel.from_dimensions(-1.0, 1.4), "length must be in (0, inf)"),
    (lambda: barrel.from_dimensions(8.1, 0.0), "thickness must be in (0, inf)"),
    (lambda: barrel.from_dimensions(np.nan, 1.4), "length must be finite"),
    (lambda: barrel.from_dimensions(8.1, [1.4, np.inf]), "thickness must be finite"),
    (lambda: barrel.from_dimensions(8.1, 1.4, fiber_radius=-1.0), "fiber_radius must be in"),
    (lambda: barrel.from_dimensions(8.1, 1.4, errors="ignore"), "errors must be one of"),
    (lambda: barrel.from_thickness_and_volume(1.4, -2.0), "volume must be in (0, inf)"),
    (lambda: barrel.from_length_and_volume("x", 2.0), "length must be a real number"),
    (lambda: barrel.sensitivity(10.0, 180.0), "contact_angle must be in [0, 179.99]"),
])
def test_bad_input_names_the_parameter(call, needle):
    with pytest.raises(ValueError) as info:
        call()
    assert needle in str(info.value)


def test_si_form_and_shapes():
    R = 1.25e-4
    ref = barrel.from_dimensions([[8.1, 9.0]], [[1.4], [2.0]])
    si = barrel.from_dimensions(np.array([[8.1, 9.0]]) * R, np.array([[1.4], [2.0]]) * R,
                                fiber_radius=R)
    assert ref.contact_angle.shape == (2, 2)
    # dividing by R rounds each input once: a few ulps, times kappa ~ 10 here
    np.testing.assert_allclose(si.contact_angle, ref.contact_angle, rtol=1e-13)
    b = barrel.from_volume(50.0, 40.0)
    got = barrel.from_length_and_volume(b.length * R, 50.0 * R**3, fiber_radius=R)
    assert got.contact_angle == pytest.approx(40.0, rel=1e-11)
    assert isinstance(barrel.from_dimensions(8.1, 1.4).contact_angle, float)


@pytest.mark.parametrize("volume, theta", [(10.0, 20.0), (100.0, 5.0), (1e4, 45.0),
                                           (37.8, 80.0), (300.0, 120.0)])
def test_sensitivity_against_differences_of_the_inverse(volume, theta):
    # an independent route: solve the inverse at perturbed measurements
    s = barrel.sensitivity(volume, theta)
    b = barrel.from_volume(volume, theta)
    h = 1e-6

    def solve(dl, dt):
        return barrel.from_dimensions(b.length * np.exp(dl), b.thickness * np.exp(dt))

    up, down = solve(h, 0.0), solve(-h, 0.0)
    dth_dl = (up.contact_angle - down.contact_angle) / (2 * h)
    dv_dl = np.log(up.volume / down.volume) / (2 * h)
    up, down = solve(0.0, h), solve(0.0, -h)
    dth_dt = (up.contact_angle - down.contact_angle) / (2 * h)
    dv_dt = np.log(up.volume / down.volume) / (2 * h)
    # both are differences: ~1e-16 kappa / h rounding in the inverse plus O(h^2), well
    # below 1e-6 relative
    assert s.dtheta_dlength == pytest.approx(dth_dl, rel=1e-6)
    assert s.dtheta_dthickness == pytest.approx(dth_dt, rel=1e-6)
    assert s.dvolume_dlength == pytest.approx(dv_dl, rel=1e-6, abs=1e-9)
    assert s.dvolume_dthickness == pytest.approx(dv_dt, rel=1e-6)
    kappa = (abs(dth_dl) + abs(dth_dt)) / theta
    assert s.condition == pytest.approx(kappa, rel=1e-6)


def test_small_angles_and_fat_drops_are_ill_conditioned():
    # the known ill-conditioning: at fixed thickness L depends on theta only through
    # |theta| near 0, and for fat drops (nearly spheres) hardly at all
    kappa = barrel.sensitivity([100.0, 100.0, 100.0, 1e5], [1.0, 10.0, 60.0, 10.0]).condition
    assert kappa[0] > kappa[1] > kappa[2]
    assert kappa[3] > 10 * kappa[1]
    assert barrel.sensitivity(100.0, 0.0).condition == np.inf
