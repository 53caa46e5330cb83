"""Young-Laplace shooting (barrel.shooting) against the closed form and an mpmath reference."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from barrel.elliptic import from_apex, from_thickness
from barrel.shooting import ShotBarrel, shoot
from reference import barrel_reference

QUANTITIES = ("length", "volume", "area_lv", "energy", "pressure")
ANGLES = (10.0, 30.0, 60.0, 90.0, 120.0, 150.0, 170.0)
APEX = (1.05, 1.5, 3.0, 10.0, 100.0)

# Issue 2's acceptance: shooting agrees with the closed form within 10 x rtol.
ACCEPT = 10.0


def _worst(shot, exact):
    return max(abs(getattr(shot, k) / getattr(exact, k) - 1.0) for k in QUANTITIES)


@pytest.mark.parametrize("rtol", [1e-4, 1e-8, 1e-12])
def test_agrees_with_closed_form_on_grid(rtol):
    # The whole grid in one broadcast call; rtol 1e-6 and 1e-10 are in the benchmark.
    n, theta = np.meshgrid(APEX, ANGLES)
    shot = shoot(n, theta, rtol=rtol)
    exact = from_apex(n, theta)
    assert np.all(shot.converged)
    for k in QUANTITIES:
        err = np.abs(getattr(shot, k) / getattr(exact, k) - 1.0)
        assert err.max() <= ACCEPT * rtol, (k, err.max() / rtol)


@pytest.mark.parametrize("eps, theta", [
    (0.05, 10.0), (0.5, 90.0), (2.0, 120.0), (9.0, 170.0), (99.0, 150.0), (1e-3, 60.0),
])
def test_agrees_with_mpmath_quadrature(eps, theta):
    # The mpmath first-integral quadrature (40 digits) is independent of both the ODE and
    # the elliptic closed form; at rtol = 1e-12 the ODE error must stay within 10 x rtol.
    rtol = 1e-12
    shot = shoot(1.0 + eps, theta, rtol=rtol)
    ref = barrel_reference(eps, theta)
    for k in ("length", "volume", "area_lv", "area_sl", "energy"):
        assert abs(getattr(shot, k) / float(ref[k]) - 1.0) <= ACCEPT * rtol, k
    c = math.cos(math.radians(theta))
    n = 1.0 + eps
    assert abs(shot.pressure / (2.0 * (n - c) / (eps * (2.0 + eps))) - 1.0) <= ACCEPT * rtol


@pytest.mark.parametrize("factor", [0.02, 0.5, 3.0, 30.0])
def test_pressure_is_found_by_shooting(factor):
    # From a wrong starting pressure the iteration must find Carroll's pressure by itself.
    # 0.02 and 30 put the first shots outside the range where the meridian meets the fiber
    # (a neck, or a nodoid loop), exercising the bracketing extension of the residual.
    n, theta, rtol = 3.0, 120.0, 1e-10
    exact = from_apex(n, theta)
    shot = shoot(n, theta, rtol=rtol, pressure_guess=factor * exact.pressure)
    assert shot.converged
    assert shot.iterations > 2  # the guess alone is far off; the root finder did the work
    assert _worst(shot, exact) <= ACCEPT * rtol


@pytest.mark.parametrize("n, theta", [
    (1.5, 0.0), (10.0, 0.0), (1.5, 0.5), (1.5, 179.0), (1.5, 179.99), (10.0, 179.9),
    (1.001, 179.0), (1e3, 30.0), (1e6, 60.0),
])
def test_hard_corners(n, theta):
    # Near-tangent contacts (theta -> 0, 180 deg) and extreme sizes: converged, finite, and
    # still within the acceptance factor of the closed form (read at phi = theta, see shoot).
    rtol = 1e-8
    shot = shoot(n, theta, rtol=rtol)
    assert shot.converged
    assert _worst(shot, from_apex(n, theta)) <= ACCEPT * rtol


def test_barely_thicker_than_fiber():
    # n - 1 = 1e-6: the radius is carried as r - 1, so no digits are lost to n - 1.
    eps, rtol = 1e-6, 1e-10
    shot = shoot(1.0 + eps, 30.0, rtol=rtol)
    exact = from_thickness((1.0 + eps) - 1.0, 30.0)
    assert _worst(shot, exact) <= ACCEPT * rtol


def test_energy_derivative_is_pressure():
    # dE/dV = p along the family at fixed theta, by central differences in n of the shot
    # energies and volumes. Step h = 1e-4 relative: truncation ~ h^2 = 1e-8, ODE noise
    # ~ rtol / h = 1e-8, so 1e-6 leaves a margin of 100 and still fails a wrong sign or factor.
    rtol, h = 1e-12, 1e-4
    for n, theta in [(2.0, 40.0), (5.0, 130.0)]:
        hi, lo = shoot(n * (1 + h), theta, rtol), shoot(n * (1 - h), theta, rtol)
        mid = shoot(n, theta, rtol)
        dEdV = (hi.energy - lo.energy) / (hi.volume - lo.volume)
        assert abs(dEdV / mid.pressure - 1.0) <= 1e-6


def test_energy_is_area_balance():
    # The energy has its own ODE component; it must equal area_lv - cos(theta) area_sl up to
    # the ODE tolerance (x 10, the acceptance factor, relative to the largest term).
    rtol = 1e-10
    shot = shoot(np.array([1.5, 4.0, 20.0]), np.array([20.0, 90.0, 160.0]), rtol=rtol)
    c = np.cos(np.radians(shot.contact_angle))
    balance = shot.area_lv - c * shot.area_sl
    assert np.all(np.abs(shot.energy - balance) <= ACCEPT * rtol * shot.area_lv)


def test_broadcasting_and_fields():
    n = np.array([[1.5], [4.0]])
    theta = np.array([30.0, 100.0, 150.0])
    shot = shoot(n, theta, rtol=1e-8)
    assert isinstance(shot, ShotBarrel) and shot.method == "shooting"
    for k in QUANTITIES + ("area_sl", "thickness", "residual", "converged", "iterations",
                           "nfev", "wall_time"):
        assert np.shape(getattr(shot, k)) == (2, 3), k
    one = shoot(4.0, 150.0, rtol=1e-8)
    assert isinstance(one.volume, float) and isinstance(one.converged, bool)
    assert one.volume == shot.volume[1, 2]
    assert one.thickness == 3.0 and one.rtol == 1e-8
    assert 0.0 < one.wall_time < 5.0
    assert np.all(shot.nfev > 0) and np.all(shot.residual >= 0.0)


@pytest.mark.parametrize("kwargs, words", [
    (dict(n=1.0, contact_angle=30.0), ["n", "(1, inf)", "1.0"]),
    (dict(n=float("nan"), contact_angle=30.0), ["n", "finite", "nan"]),
    (dict(n=2.0, contact_angle=float("inf")), ["contact_angle", "finite"]),
    (dict(n=2.0, contact_angle=180.0), ["contact_angle", "[0, 180)", "180.0"]),
    (dict(n=2.0, contact_angle=-1.0), ["contact_angle", "[0, 180)", "-1.0"]),
    (dict(n=[2.0, 3.0, 0.5], contact_angle=30.0), ["n", "0.5", "index 2"]),
    (dict(n=2.0, contact_angle=30.0, rtol=1.0), ["rtol"]),
    (dict(n=2.0, contact_angle=30.0, pressure_guess=-1.0), ["pressure_guess"]),
])
def test_bad_input(kwargs, words):
    with pytest.raises(ValueError) as err:
        shoot(**kwargs)
    for word in words:
        assert word in str(err.value)


@settings(max_examples=25, deadline=None)
@given(
    log_eps=st.floats(min_value=-3.0, max_value=3.0),
    theta=st.floats(min_value=0.0, max_value=179.9),
)
# Drawn once in CI: a thin barrel wetting the fiber completely (neck tangent to it), whose
# volume was off by 12.7 rtol while the pressure iteration scored cos(phi) - cos(theta).
@example(log_eps=-0.875, theta=0.0)
def test_property_matches_closed_form(log_eps, theta):
    # Anywhere in the range: converged, finite, within the acceptance factor at rtol = 1e-8.
    rtol = 1e-8
    n = 1.0 + 10.0 ** log_eps
    shot = shoot(n, theta, rtol=rtol)
    assert shot.converged
    assert all(math.isfinite(getattr(shot, k)) for k in QUANTITIES)
    assert _worst(shot, from_apex(n, theta)) <= ACCEPT * rtol
