"""Starting surfaces for the minimiser: revolved barrels and one-sided clamshell caps.

A clamshell start is the part of a sphere that lies outside the fiber, meshed as a disk:
rings of constant polar angle about the sphere's far pole, the last ring placed exactly on the
cylinder. The sphere (radius R, centre at distance d from the axis towards ``side``) meets the
fiber in a single loop that does not encircle it when d - 1 < R < d + 1; R is chosen so that
the enclosed volume equals the scene's.
"""

import numpy as np
from scipy.optimize import brentq

import barrel

from .mesh import Mesh, _ring_zip, as_sizing, revolve

#: Samples of the starting meridian handed to the barrel mesher.
PROFILE_SAMPLES = 2000
#: The sphere's centre stays at least this far inside the single-loop window (d - 1, d + 1).
CAP_MARGIN = 0.2
#: Samples of the polar angle used to bracket where a meridian of the sphere meets the fiber.
CAP_SAMPLES = 400
#: Bisection steps from one sample interval (pi/400) down to rounding.
BISECTIONS = 52


def barrel_start(volume, contact_angle, edge_length):
    """The exact zero-gravity barrel of this volume and angle, revolved into a Mesh
    (edge_length: a float or a clam3d.mesh.Sizing [r])."""
    x, r = barrel.from_volume(volume, contact_angle).profile(PROFILE_SAMPLES)
    return revolve(x, r, edge_length)


def mesh_volume(vertices, faces):
    """Volume between a surface and the fiber wall [r^3]: the flux of (x, 0, 0), exact for flat faces."""
    p = vertices[faces]
    nx = 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 0]
    return float(np.sum(p[:, :, 0].mean(axis=1) * nx))


def clamshell_start(volume, contact_angle, edge_length, side=(0.0, -1.0)):
    """A one-sided drop on the fiber: a sphere cap outside the fiber, of the given volume.

    Parameters
    ----------
    volume : float
        Reduced volume V/r^3 [-].
    contact_angle : float
        Young contact angle [deg]; it places the sphere's centre as for a cap on a flat wall,
        1 - R cos(theta) from the axis, within the single-loop window.
    edge_length : float or clam3d.mesh.Sizing
        Target edge length [r], uniform or graded with the distance from the axis.
    side : (2,) float
        Direction (y, z) from the axis towards the drop; default below the fiber.

    Returns
    -------
    Mesh
        Faces oriented out of the liquid; one contact loop, exactly on the cylinder.
    """
    side = np.asarray(side, dtype=np.float64)
    norm = np.hypot(side[0], side[1])
    if not norm > 0:
        raise ValueError(f"side must be a non-zero (y, z) direction, got {tuple(side)}")
    side = side / norm
    c = np.cos(np.deg2rad(contact_angle))

    def offset(radius):
        return float(np.clip(1.0 - radius * c, radius - 1.0 + CAP_MARGIN,
                             radius + 1.0 - CAP_MARGIN))

    def mismatch(radius):
        m = _cap(radius, offset(radius), side, edge_length)
        return mesh_volume(m.vertices, m.faces) - volume

    r0 = np.cbrt(3.0 * volume / (4.0 * np.pi))
    lo, hi = 0.3 * r0, 3.0 * r0
    radius = brentq(mismatch, lo, hi, xtol=1e-8 * r0)
    return _cap(radius, offset(radius), side, edge_length)


def _cap(radius, offset, side, edge_length):
    """Mesh of the sphere |p - offset*side| = radius outside the unit cylinder."""
    s = np.array([0.0, side[0], side[1]])
    e1 = np.array([1.0, 0.0, 0.0])
    e2 = np.cross(s, e1)
    centre = offset * s

    def point(alpha, beta):
        alpha, beta = np.broadcast_arrays(alpha, beta)
        return (centre + radius * (np.cos(alpha)[..., None] * s
                + np.sin(alpha)[..., None] * (np.cos(beta)[..., None] * e1
                                              + np.sin(beta)[..., None] * e2)))

    def inside(alpha, beta):
        p = point(alpha, beta)
        return p[..., 1] ** 2 + p[..., 2] ** 2 - 1.0

    def reach(beta):
        """Polar angle (per azimuth in beta) where the sphere's meridian first meets the fiber."""
        grid = np.linspace(0.0, np.pi, CAP_SAMPLES)
        vals = inside(grid[None, :], beta[:, None])
        i = np.argmax(vals < 0.0, axis=1)
        lo, hi = grid[i - 1], grid[i]
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            out = inside(mid, beta) > 0.0
            lo, hi = np.where(out, mid, lo), np.where(out, hi, mid)
        return 0.5 * (lo + hi)

    sizing = as_sizing(edge_length)

    def ring_edge(alpha):
        """Target edge length on the ring at polar angle alpha: at its mean distance from the
        axis, sqrt((offset + R cos)^2 + R^2 sin^2 / 2) (the ring's rho over its azimuth)."""
        return sizing.at_radius(np.hypot(offset + radius * np.cos(alpha),
                                         radius * np.sin(alpha) / np.sqrt(2.0)))

    n_beta = max(12, int(round(2.0 * np.pi * radius / sizing.h)))
    beta_grid = 2.0 * np.pi * np.arange(n_beta + 1) / n_beta
    amax = reach(beta_grid[:-1])
    amax = np.append(amax, amax[0])
    # rings uniform in u = integral of R d(alpha) / h(alpha): spacing h sqrt(3)/2 where h is local
    grid = np.linspace(0.0, amax.max(), CAP_SAMPLES)
    du = radius * np.diff(grid) * 0.5 * (1.0 / ring_edge(grid[1:]) + 1.0 / ring_edge(grid[:-1]))
    u = np.concatenate([[0.0], np.cumsum(du)])
    rings = max(2, int(np.ceil(u[-1] / (np.sqrt(3.0) / 2.0))))
    fracs = np.interp(np.linspace(0.0, u[-1], rings + 1), u, grid) / amax.max()
    verts = [point(0.0, 0.0)[()]]
    ids = [np.array([0])]
    angles = [np.array([0.0, 2.0 * np.pi])]
    for i in range(1, rings + 1):
        frac = fracs[i]
        circumference = 2.0 * np.pi * radius * np.sin(min(frac * amax.max(), 0.5 * np.pi))
        count = max(6, int(round(circumference / ring_edge(frac * amax.max()))))
        beta = 2.0 * np.pi * (np.arange(count) + 0.5 * (i % 2)) / count
        if i == rings:
            alpha = reach(beta)
        else:
            alpha = frac * np.interp(beta % (2.0 * np.pi), beta_grid, amax)
        start = len(verts)
        verts += list(point(alpha, beta))
        ids.append(np.arange(start, start + count))
        angles.append(np.append(beta, beta[0] + 2.0 * np.pi))
    ring1 = ids[1]
    # The pole's fan runs ring 1 the way _ring_zip's faces do not (each interior edge once
    # in each direction: one consistent orientation).
    tris = [(0, ring1[(j + 1) % len(ring1)], ring1[j]) for j in range(len(ring1))]
    for k in range(1, rings):
        tris += _ring_zip(ids[k], angles[k], ids[k + 1], angles[k + 1])
    v = np.array(verts)
    f = np.array(tris, dtype=np.int64)
    edge = ids[-1]
    v[edge, 1:] /= np.hypot(v[edge, 1], v[edge, 2])[:, None]  # exactly on the cylinder
    p = v[f]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    if np.sum(np.einsum("ij,ij->i", normal, p.mean(axis=1) - centre)) < 0.0:
        f = f[:, ::-1].copy()
    return Mesh.from_faces(v, f)
