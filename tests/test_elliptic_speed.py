"""The closed form's fast paths: the lazy shadow area, the tiered quadrature, and the slope
d log V / d log(n - 1) and root finder behind ``from_volume``, each against an independent
reference (mpmath, scipy's incomplete integrals, many-node quadrature, finite differences)."""

import dataclasses

import mpmath as mp
import numpy as np
import pytest
from scipy.special import ellipe, ellipeinc, ellipkinc, ellipkm1

import barrel
from barrel import _volume_root, elliptic
from fits.report import barrel_frame
from reference import barrel_reference


def slope(eps, theta_deg):
    """The closed form's d log V / d log eps at 1-d eps and theta [deg]."""
    _, s, _ = elliptic._volume_and_slope(np.asarray(eps, dtype=float),
                                         np.deg2rad(np.asarray(theta_deg, dtype=float)), True)
    return s


# Both branches (closed form: fat drops; quadrature: thin ones), theta = 0 and -> 180 deg,
# a ~ 0 (theta near arccos(1/n), where 1 - k^2 = a^2/n^2 vanishes), and the thin-drop
# crossover eps ~ theta at tiny angles.
# Each point costs ~2 s of mpmath; the default run takes one per kind.
SLOW = pytest.mark.slow
SLOPE_POINTS = [(1e-8, 30.0), (1e-9, 1e-3), (2.0, 60.0), (9.0, 84.26082952273),
                pytest.param(1e-3, 0.0, marks=SLOW), pytest.param(1e-3, 179.0, marks=SLOW),
                pytest.param(0.05, 5.0, marks=SLOW), pytest.param(0.5, 120.0, marks=SLOW),
                pytest.param(50.0, 90.0, marks=SLOW), pytest.param(1e3, 150.0, marks=SLOW)]


@pytest.mark.parametrize("eps, theta", SLOPE_POINTS)
def test_slope_matches_mpmath_derivative_of_the_reference(eps, theta):
    with mp.workdps(30):
        ref = mp.diff(lambda u: mp.log(barrel_reference(mp.exp(u), theta)["volume"]),
                      mp.log(mp.mpf(eps)))
    # 1e-12: mpmath's derivative is good to ~20 digits; this is ~5000 ulp, room for the
    # closed form's few-bit losses, far below a wrong term (off by O(eps) or O(1)).
    assert slope([eps], [theta])[0] == pytest.approx(float(ref), rel=1e-12)


def test_slope_matches_differences_across_the_range():
    eps = np.logspace(-9, 6, 46)[:, None]
    theta = np.concatenate([[0.0, 1e-3, 0.5], np.linspace(1.0, 179.0, 25), [179.9, 179.99]])
    e, t = (x.ravel() for x in np.broadcast_arrays(eps, theta[None, :]))
    th = np.deg2rad(t)

    def central(h):
        up, _, _ = elliptic._volume_and_slope(e * np.exp(h), th, False)
        down, _, _ = elliptic._volume_and_slope(e * np.exp(-h), th, False)
        return np.log(up / down) / (2.0 * h)

    # Richardson from steps 1e-3 and 2e-3 in log eps: truncation ~h^4 ~ 1e-12, rounding
    # ~1e-16/h ~ 1e-13; 1e-10 leaves room and still catches any wrong term.
    fd = (4.0 * central(1e-3) - central(2e-3)) / 3.0
    rel = np.abs(slope(e, t) / fd - 1.0)
    assert rel.max() <= 1e-10, (rel.max(), e[rel.argmax()], t[rel.argmax()])


def test_tiered_quadrature_matches_many_nodes():
    rng = np.random.default_rng(7)
    eps = 10.0 ** rng.uniform(-10.0, 4.0, 50000)
    th = np.deg2rad(rng.uniform(0.0, 179.99, eps.size))
    g = elliptic._geometry(eps, th)
    rho = elliptic._bernstein_rho(g["phi1"], g)
    pick = np.flatnonzero(rho >= elliptic.GAUSS_MIN_RHO)
    d = elliptic._derivatives(g)
    params = ([g[k][pick] for k in ("s1sq", "n", "nma", "m")]
              + [d[k][pick] for k in ("s1sq", "nma", "m")])
    upper = g["phi1"][pick]
    tiered = elliptic._gauss_legendre(upper, rho[pick], elliptic._volume_integrands, *params)
    x, w = np.polynomial.legendre.leggauss(60)
    ref = [0.0, 0.0]
    for xi, wi in zip(x, w):
        vals = elliptic._volume_integrands(np.sin(0.5 * upper * (1.0 + xi)) ** 2, *params)
        ref = [r + wi * v for r, v in zip(ref, vals)]
    for got, want in zip(tiered, ref):
        # 2e-14: the 20-node rule alone differs from 60 nodes by 1e-14 here (rounding of
        # integrands that change sign where theta > 90 deg); a tier with too few nodes
        # would be off by 1e-10 or more.
        assert np.abs(got / (0.5 * upper * want) - 1.0).max() <= 2e-14
    # every tier took part
    assert set(elliptic._gauss_node_count(upper, rho[pick])) == set(elliptic.GAUSS_TIERS)


def test_shadow_end_is_the_half_period_point():
    # theta > 90 deg: F and E at the vertical tangent from complete integrals, against
    # scipy's incomplete integrals at that amplitude.
    b = barrel.from_apex(np.array([1.001, 1.3, 4.0, 60.0, 3e3]), np.array([91.0, 120.0, 150.0,
                                                                            170.0, 179.9]))
    g = elliptic._geometry(np.asarray(b.thickness), np.deg2rad(b.contact_angle))
    kp = g["kp"]
    phim = np.arctan2(np.sqrt(1.0 / (1.0 + kp)), np.sqrt(kp / (1.0 + kp)))
    # 1e-13: the two routes round differently near m -> 1 (fat drops), both to ~1e-15.
    assert np.allclose(ellipkinc(phim, g["m"]), 0.5 * ellipkm1(kp * kp), rtol=1e-13, atol=0)
    assert np.allclose(ellipeinc(phim, g["m"]), 0.5 * (ellipe(1.0 - kp * kp) + 1.0 - kp),
                       rtol=1e-13, atol=0)


def test_projected_area_is_computed_when_read_and_kept():
    b = barrel.from_apex(np.array([[1.5, 2.0], [3.0, 40.0]]), np.array([30.0, 120.0]))
    assert "projected_area" not in b.__dict__
    assert "projected_area" not in [f.name for f in dataclasses.fields(b)]
    area = b.projected_area
    assert area.shape == (2, 2) and b.__dict__["projected_area"] is area
    # without the kept integrals (a Barrel rebuilt from its fields) the same number
    again = dataclasses.replace(b).projected_area
    assert np.allclose(again, area, rtol=1e-15, atol=0)
    # and a replaced field is not answered from the old barrel's integrals
    other = dataclasses.replace(b, thickness=np.full((2, 2), 0.7))
    assert np.allclose(other.projected_area, barrel.from_thickness(0.7, b.contact_angle)
                       .projected_area, rtol=1e-14, atol=0)
    scalar = barrel.from_volume(37.8, 30.0).projected_area
    assert isinstance(scalar, float)
    frame = barrel_frame(b)
    assert np.allclose(frame["projected_area [r^2]"], area.ravel(), rtol=0, atol=0)


def test_round_trip_within_the_documented_bound():
    rng = np.random.default_rng(11)
    grid_v = np.logspace(-6, 9, 61)[:, None]
    grid_t = np.concatenate([[0.0, 1e-3, 0.5], np.linspace(1, 179, 15), [179.9, 179.99]])
    cases = [
        (grid_v, grid_t[None, :]),
        (10.0 ** rng.uniform(-6.0, 9.0, 20000), rng.uniform(0.0, 179.99, 20000)),
        # outside the guess table's volumes: the asymptotic guesses
        (np.array([1e-14, 1e-11, 1e13, 1e15])[:, None], np.array([0.0, 1.0, 90.0, 179.99])),
    ]
    for vol, theta in cases:
        b = barrel.from_volume(vol, theta)
        # RTOL where V_R's own rounding allows, NOISE_RTOL (6e-15) where it does not.
        assert np.abs(b.volume / vol - 1.0).max() <= _volume_root.NOISE_RTOL


def test_root_finder_needs_about_two_evaluations_per_point():
    # Counts, not times: the guess table and the Halley/Hermite steps are what make
    # from_volume cost about two volume evaluations per point. The benchmark's distribution.
    rng = np.random.default_rng(2026)
    vol = 10.0 ** rng.uniform(-6.0, 9.0, 20000)
    theta_deg = rng.uniform(0.0, 179.99, vol.size)
    calls = []

    def counting(eps, th, with_slope):
        calls.append(eps.size)
        return elliptic._volume_and_slope(eps, th, with_slope)

    _volume_root.guess_table(counting)
    calls.clear()
    eps, _ = _volume_root.solve_thickness(vol, np.deg2rad(theta_deg), counting)
    # measured 2.06; 2.3 catches a guess table or a step that stopped working
    assert sum(calls) / vol.size <= 2.3
    assert len(calls) <= 12
    assert np.array_equal(eps, np.asarray(barrel.from_volume(vol, theta_deg).thickness))
