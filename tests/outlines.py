"""Synthetic outlines of drops on fibers, for the profile-fitting tests and benchmark.

``barrel_outline`` samples an exact barrel's silhouette the way an edge detector would (uniform
in arc length, both sides of the axis), with Gaussian noise and outliers. ``mesh_silhouette``
projects a 3D surface from ``clam3d`` to its side view: the outline of the liquid and the fiber
seen along y, gravity along -z.
"""

import numpy as np


def barrel_outline(b, num=200, noise=0.005, outliers=0.05, rng=None):
    """Points of a barrel's side view in fiber radii: (z, r), r < 0 on the lower side.

    Parameters
    ----------
    b : barrel.Barrel
        A scalar barrel.
    num : int
        Number of points in all.
    noise : float
        Standard deviation of the Gaussian noise added to each coordinate [r].
    outliers : float
        Fraction of the points replaced by points uniform in the box one fiber radius around
        the drop.
    rng : numpy.random.Generator

    Returns
    -------
    z, r : (num,) float, shuffled
    """
    rng = np.random.default_rng() if rng is None else rng
    z, r = b.profile(num=4000)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(z), np.diff(r)))])
    k_out = int(round(outliers * num))
    k_in = num - k_out
    u = rng.uniform(0.0, 2.0 * arc[-1], k_in)
    lower = u >= arc[-1]
    u = np.where(lower, u - arc[-1], u)
    zi = np.interp(u, arc, z) + rng.normal(0.0, noise, k_in)
    ri = (np.interp(u, arc, r) + rng.normal(0.0, noise, k_in)) * np.where(lower, -1.0, 1.0)
    zo = rng.uniform(z.min() - 1.0, z.max() + 1.0, k_out)
    ro = rng.uniform(-b.n - 1.0, b.n + 1.0, k_out)
    order = rng.permutation(num)
    return np.concatenate([zi, zo])[order], np.concatenate([ri, ro])[order]


def mesh_silhouette(vertices, faces, num=200, noise=0.0, rng=None):
    """Side view (along y) of a triangulated liquid surface on the unit fiber along x.

    At ``num // 2`` stations x uniform over the surface's extent, the upper outline is the
    higher of the surface's largest z and the fiber's top (z = 1), the lower one the lower of
    its smallest z and -1; z of each triangle's cut by the plane x = const is exact.

    Returns
    -------
    z, r : (2 (num // 2),) float
        Axial position and signed height of the outline points [r] (r < 0: lower outline).
    """
    rng = np.random.default_rng() if rng is None else rng
    tri = vertices[faces]  # (F, 3, 3)
    lo, hi = vertices[:, 0].min(), vertices[:, 0].max()
    stations = np.linspace(lo, hi, num // 2 + 2)[1:-1]
    top = np.full(stations.size, 1.0)
    bottom = np.full(stations.size, -1.0)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        p, q = tri[:, i], tri[:, j]
        dx = q[:, 0] - p[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (stations[:, None] - p[None, :, 0]) / dx[None, :]
        cut = (t >= 0.0) & (t <= 1.0) & (dx[None, :] != 0.0)
        zc = np.where(cut, p[None, :, 2] + t * (q[None, :, 2] - p[None, :, 2]), np.nan)
        top = np.fmax(top, np.nanmax(np.where(cut, zc, -np.inf), axis=1))
        bottom = np.fmin(bottom, np.nanmin(np.where(cut, zc, np.inf), axis=1))
    z = np.concatenate([stations, stations])
    r = np.concatenate([top, bottom])
    return z + rng.normal(0.0, noise, z.size), r + rng.normal(0.0, noise, r.size)
