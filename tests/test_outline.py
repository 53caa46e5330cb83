"""Fitting Carroll's exact meridian to outline points: distances, recovery, coverage, flags."""

import numpy as np
import pytest

import barrel
from barrel import silhouette
from outlines import barrel_outline, mesh_silhouette

# A spread of barrels: small and fat drops, low and high angles, an overhanging one.
CASES = [(300.0, 30.0), (20.0, 80.0), (5000.0, 10.0), (50.0, 150.0), (1e4, 60.0), (8.2, 20.0)]


def exact_points(b, num=100):
    """Both sides of the exact meridian (Barrel.profile), no noise."""
    z, r = b.profile(num=num)
    return np.concatenate([z, z]), np.concatenate([r, -r])


def model_at(b, z, r):
    model = silhouette.Model(np.asarray(z), np.asarray(r), 1.0, np.ones(np.size(z)))
    return model, np.array([b.contact_angle, np.log(b.thickness), 0.0])


@pytest.mark.parametrize("volume, theta", CASES)
def test_residual_is_the_signed_distance_along_the_normal(volume, theta):
    # points put at known distances d along the normal of the exact profile, whose tangent
    # comes from np.gradient on a dense Barrel.profile (a different route from the fit's
    # analytic derivatives); inside the arc and closer than the radius of curvature
    b = barrel.from_volume(volume, theta)
    z, r = b.profile(num=4001)
    dz, dr = np.gradient(z), np.gradient(r)
    speed = np.hypot(dz, dr)
    rng = np.random.default_rng(1)
    k = rng.integers(400, 3600, 200)
    d = rng.uniform(-0.05, 0.05, k.size)
    pz, pr = z[k] - d * dr[k] / speed[k], r[k] + d * dz[k] / speed[k]
    model, p = model_at(b, pz, pr)
    # the gradient's O(h^2) direction error (h ~ 1e-3 in phi) times |d| is ~1e-8
    np.testing.assert_allclose(model.residuals(p), d, atol=1e-7)


@pytest.mark.parametrize("volume, theta", CASES)
def test_exact_points_have_zero_residual(volume, theta):
    b = barrel.from_volume(volume, theta)
    model, p = model_at(b, *exact_points(b))
    # the foot from a Taylor model and one exact Newton step, then the distance to its
    # tangent line: rounding plus the square of the foot's error; measured 1.5e-14 r at most
    assert np.abs(model.residuals(p)).max() <= 1e-12


# a = 0 (n cos theta = 1) at thickness 1 and 60 deg: the analytic foot velocity would cancel
# there and forward differences take over; 60.1 deg is just past that switch
@pytest.mark.parametrize("make", [lambda: barrel.from_volume(300.0, 30.0),
                                  lambda: barrel.from_volume(50.0, 150.0),
                                  lambda: barrel.from_thickness(1.0, 60.0),
                                  lambda: barrel.from_thickness(1.0, 60.1)],
                         ids=["V300-30", "V50-150", "a=0", "a=-0.002"])
@pytest.mark.parametrize("free_r", [False, True])
def test_jacobian_against_differences(make, free_r):
    b = make()
    theta = b.contact_angle
    z, r = barrel_outline(b, noise=0.01, outliers=0.05, rng=np.random.default_rng(3))
    z = np.concatenate([z, [-0.5 * b.length - 2.0, 0.5 * b.length + 2.0]])
    r = np.concatenate([r, [1.0, -1.0]])  # two points on the bare fiber
    model = silhouette.Model(z, r, None if free_r else 1.0, np.ones(z.size))
    p = np.array([theta, np.log(b.thickness), 0.0] + ([0.0] if free_r else []))
    J = model.jacobian(p)
    g = model.geometry(p)
    # where the distance is smooth: feet inside the arc, points near it (outliers far off
    # may switch their nearest node between p - h and p + h)
    smooth = (np.abs(g["s"]) < 0.95) & (np.abs(g["dist"]) < 0.1) & ~g["fiber"]
    h = 1e-5
    for j in range(p.size):
        e = np.zeros(p.size)
        e[j] = h
        fd = (model.residuals(p + e) - model.residuals(p - e)) / (2 * h)
        # the envelope theorem's derivative at fixed foot (analytic, or forward differences
        # near a = 0) against central differences with the feet recomputed: 1e-5 of the
        # column's size covers both (measured 1e-6 at most)
        err = np.abs(J[:, j] - fd)[smooth]
        assert err.max() <= 1e-5 * np.abs(fd).max()


@pytest.mark.parametrize("volume, theta", CASES)
def test_exact_outline_recovers_the_barrel(volume, theta):
    b = barrel.from_volume(volume, theta)
    z, r = exact_points(b)
    fit = barrel.fit_profile(z + 2.5, r, fiber_radius=1.0)
    # the residuals vanish to rounding at the truth (test above); the least squares stops on
    # scipy's 1e-8 tolerances (measured: 6e-14 at most)
    assert fit.contact_angle == pytest.approx(theta, rel=1e-8)
    assert fit.volume == pytest.approx(volume, rel=1e-8)
    assert fit.apex_radius == pytest.approx(b.n, rel=1e-8)
    assert fit.center == pytest.approx(2.5, abs=1e-8)
    assert fit.is_barrel and fit.converged


def test_fitted_fiber_radius_in_pixels():
    b = barrel.from_volume(200.0, 40.0)
    rng = np.random.default_rng(4)
    z, r = barrel_outline(b, rng=rng)
    zf = np.concatenate([rng.uniform(-0.5 * b.length - 3, -0.5 * b.length, 10),
                         rng.uniform(0.5 * b.length, 0.5 * b.length + 3, 10)])
    rf = np.where(rng.random(20) < 0.5, 1.0, -1.0) + rng.normal(0, 0.005, 20)
    scale = 37.0  # pixels per fiber radius
    fit = barrel.fit_profile(np.concatenate([z, zf]) * scale + 400.0,
                             np.concatenate([r, rf]) * scale)
    lo, hi = fit.interval("fiber_radius")
    assert lo <= scale <= hi
    lo, hi = fit.interval("contact_angle")
    assert lo <= 40.0 <= hi
    assert fit.fiber_radius_se > 0 and fit.is_barrel


def random_outlines(count, seed):
    """(theta, V_R, z, r): the acceptance ensemble, theta 5..85 deg, V_R 10..1e4 (log)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        theta, volume = rng.uniform(5.0, 85.0), 10.0 ** rng.uniform(1.0, 4.0)
        yield theta, volume, *barrel_outline(barrel.from_volume(volume, theta), rng=rng)


def coverage(count, seed):
    hits, errors, poly_errors, flags = 0, [], [], 0
    for theta, _, z, r in random_outlines(count, seed):
        fit = barrel.fit_profile(z, r, fiber_radius=1.0)
        lo, hi = fit.interval("contact_angle", 0.95)
        hits += lo <= theta <= hi
        flags += not fit.is_barrel
        errors.append(fit.contact_angle - theta)
        poly_errors.append(barrel.polynomial_contact_angle(z, r, 1.0, degree=2, window=0.2,
                                                           clip=3.0) - theta)
    return hits, np.abs(errors), np.abs(poly_errors), flags


def test_interval_covers_the_true_angle():
    # 30 outlines with noise 0.5 % of the fiber radius and 5 % outliers; with a true 95 %
    # interval P(fewer than 26 hits) = 0.06; the seed is fixed, so this is deterministic
    hits, err, poly, flags = coverage(30, seed=2026)
    assert hits >= 26
    assert flags == 0  # no exact barrel called "not a barrel"
    # the exact fit is better than the polynomial on the same points, by far (benchmark)
    assert np.median(err) < 0.2 * np.nanmedian(poly)


@pytest.mark.slow
def test_interval_coverage_over_500_outlines():
    # the coverage itself, not one batch's luck: 5 batches of 100 (the issue asks for 93 of
    # 100; at a true 95 % one batch in eight has fewer). Over 500 the binomial standard error
    # is 1 %: a pooled coverage outside [93, 97] % means the intervals are wrong.
    total = flags = 0
    for seed in range(100, 105):
        hits, _, _, flagged = coverage(100, seed)
        total, flags = total + hits, flags + flagged
    assert 465 <= total <= 485 and flags <= 1


def test_sag_is_flagged_without_a_mesh():
    # the upper outline from a thinner barrel than the lower: what gravity across the
    # fiber does (tests/test_outline mesh cases below do it with clam3d)
    rng = np.random.default_rng(6)
    zu, ru = barrel_outline(barrel.from_dimensions(9.0, 2.4), outliers=0.0, rng=rng)
    zl, rl = barrel_outline(barrel.from_dimensions(9.0, 2.7), outliers=0.0, rng=rng)
    z = np.concatenate([zu[ru > 0], zl[rl < 0]])
    r = np.concatenate([ru[ru > 0], rl[rl < 0]])
    fit = barrel.fit_profile(z, r, fiber_radius=1.0)
    assert not fit.is_barrel and "systematically" in fit.reason
    assert fit.side_offset < -0.1  # the upper side lies inside the fit


def test_scatter_beyond_sigma_is_flagged():
    b = barrel.from_volume(100.0, 30.0)
    z, r = barrel_outline(b, noise=0.02, outliers=0.0, rng=np.random.default_rng(8))
    assert barrel.fit_profile(z, r, fiber_radius=1.0, sigma=0.02).is_barrel
    fit = barrel.fit_profile(z, r, fiber_radius=1.0, sigma=0.005)
    assert not fit.is_barrel and "times sigma" in fit.reason


@pytest.fixture(scope="module")
def mesh_outlines():
    """Side views of clam3d drops: a Bo = 0 barrel (control) and one sagging at Bo = 0.003."""
    clam3d = pytest.importorskip("clam3d")
    rng = np.random.default_rng(0)
    out = {}
    for name, scene in (("bo0", clam3d.Scene(100.0, 20.0)),
                        ("sag", clam3d.Scene(100.0, 20.0, bond=0.003))):
        eq = clam3d.solve(scene, method="mesh", edge_length=0.5)
        assert eq.converged and eq.morphology == "barrel"
        out[name] = mesh_silhouette(eq.vertices, eq.faces, num=200, noise=0.005, rng=rng)
    return out


def test_mesh_barrel_at_zero_bond_is_a_barrel(mesh_outlines):
    fit = barrel.fit_profile(*mesh_outlines["bo0"], fiber_radius=1.0)
    assert fit.is_barrel
    # the h = 0.5 mesh is O(h^2) off the exact shape (its length by ~1e-3, README), which the
    # contact angle of a thin drop amplifies; 1 deg is about ten times what it shows
    assert fit.contact_angle == pytest.approx(20.0, abs=1.0)


def test_sagging_mesh_barrel_is_flagged(mesh_outlines):
    fit = barrel.fit_profile(*mesh_outlines["sag"], fiber_radius=1.0)
    assert not fit.is_barrel and "sagging" in fit.reason
    assert fit.side_offset < 0  # the upper outline is flatter than any barrel through both


@pytest.mark.slow
@pytest.mark.parametrize("scene_args, shape", [((37.8, 30.0), "clamshell"), ((100.0, 20.0), None)])
def test_clamshell_and_strong_sag_are_flagged(scene_args, shape):
    clam3d = pytest.importorskip("clam3d")
    if shape:
        scene = clam3d.Scene(*scene_args, shape=shape)
    else:
        scene = clam3d.Scene(*scene_args, bond=0.01)
    eq = clam3d.solve(scene, method="mesh", edge_length=0.5)
    assert eq.converged
    z, r = mesh_silhouette(eq.vertices, eq.faces, num=200, noise=0.005,
                           rng=np.random.default_rng(1))
    fit = barrel.fit_profile(z, r, fiber_radius=1.0)
    assert not fit.is_barrel


def test_polynomial_baseline_on_a_clean_dense_outline():
    # the polynomial works where it should: many clean points, a moderate angle
    b = barrel.from_volume(50.0, 45.0)
    z, r = exact_points(b, num=2000)
    got = barrel.polynomial_contact_angle(z, r, 1.0, degree=3, window=0.1)
    assert got == pytest.approx(45.0, abs=0.5)  # a cubic's slope over 10 % of the height
    z, r = barrel_outline(b, num=40, noise=0.0, outliers=0.0, rng=np.random.default_rng(2))
    assert np.isnan(barrel.polynomial_contact_angle(z, r, 1.0, degree=6, window=0.05))


@pytest.mark.parametrize("kwargs, needle", [
    (dict(z=[0, 1, 2], r=[1, 2, 1], fiber_radius=1.0), "at least 4 points to fit 3"),
    (dict(z=[0, 1, 2, 3], r=[1, 2, 2, 1]), "at least 5 points to fit 4"),
    (dict(z=[0, 1, np.nan, 3], r=[1, 2, 2, 1], fiber_radius=1.0), "z must be finite"),
    (dict(z=[0, 1, 2, 3], r=[1, 2, 2], fiber_radius=1.0), "z and r must be 1-d arrays of one"),
    (dict(z=[0, 1, 2, 3], r=[1, 2, 2, 1], fiber_radius=-1.0), "fiber_radius must be in (0"),
    (dict(z=[0, 1, 2, 3], r=[1, 2, 2, 1], fiber_radius=1.0, sigma=0.0), "sigma must be in (0"),
])
def test_bad_input_names_the_parameter(kwargs, needle):
    with pytest.raises(ValueError) as info:
        barrel.fit_profile(**kwargs)
    assert needle in str(info.value)


def test_fiber_radius_is_refused_without_the_bare_fiber():
    z, r = barrel_outline(barrel.from_volume(300.0, 30.0), rng=np.random.default_rng(1))
    with pytest.raises(ValueError, match="fiber_radius must be given for this outline"):
        barrel.fit_profile(z * 40.0, r * 40.0)


def test_interval_arguments():
    b = barrel.from_volume(100.0, 30.0)
    z, r = barrel_outline(b, rng=np.random.default_rng(9))
    fit = barrel.fit_profile(z, r, fiber_radius=1.0)
    with pytest.raises(ValueError, match="name must be one of"):
        fit.interval("energy")
    with pytest.raises(ValueError, match=r"level must be in \(0, 1\)"):
        fit.interval(level=95)
    lo, hi = fit.interval("volume", 0.5)
    assert lo < fit.volume < hi
