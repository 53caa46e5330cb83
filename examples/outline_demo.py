"""A synthetic photograph's outline of a barrel, written as CSV and fitted.

    python examples/outline_demo.py [--out outline.csv] [--volume 300] [--contact-angle 30]

The outline is what an edge detector gives in pixels (37 px per fiber radius): both sides of
the drop, the bare fiber beyond the contact lines, Gaussian noise of 0.2 px and 5 % stray
points. Then ``fiberdrop measure --profile outline.csv`` fits it, with the fiber radius fitted
as well.
"""

import argparse

import numpy as np
import pandas as pd

import barrel

PIXELS_PER_RADIUS = 37.0


def synthetic_outline(volume, contact_angle, num=240, noise=0.2, outliers=0.05, seed=1):
    """(z, r) in pixels of a barrel's side view, r < 0 below the axis, with the bare fiber."""
    rng = np.random.default_rng(seed)
    b = barrel.from_volume(volume, contact_angle)
    z, r = b.profile(num=4000)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(z), np.diff(r)))])
    drop = int(0.85 * num)
    u = rng.uniform(0.0, arc[-1], drop)
    side = np.where(rng.random(drop) < 0.5, 1.0, -1.0)
    zd, rd = np.interp(u, arc, z), side * np.interp(u, arc, r)
    fiber = num - drop
    zf = np.where(rng.random(fiber) < 0.5, -1.0, 1.0) * rng.uniform(0.5 * b.length,
                                                                      0.5 * b.length + 3.0,
                                                                      fiber)
    rf = np.where(rng.random(fiber) < 0.5, 1.0, -1.0)
    zs = np.concatenate([zd, zf]) * PIXELS_PER_RADIUS + 640.0
    rs = np.concatenate([rd, rf]) * PIXELS_PER_RADIUS
    zs += rng.normal(0.0, noise, num)
    rs += rng.normal(0.0, noise, num)
    stray = rng.random(num) < outliers
    zs[stray] = rng.uniform(zs.min(), zs.max(), stray.sum())
    rs[stray] = rng.uniform(rs.min(), rs.max(), stray.sum())
    return zs, rs


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="outline.csv")
    parser.add_argument("--volume", type=float, default=300.0)
    parser.add_argument("--contact-angle", type=float, default=30.0)
    args = parser.parse_args(argv)
    z, r = synthetic_outline(args.volume, args.contact_angle)
    pd.DataFrame({"z": z, "r": r}).to_csv(args.out, index=False)
    fit = barrel.fit_profile(z, r)
    lo, hi = fit.interval()
    print(f"wrote {args.out} ({z.size} points, pixels)")
    print(f"true: theta {args.contact_angle:g} deg, V_R {args.volume:g}, R "
          f"{PIXELS_PER_RADIUS:g} px")
    print(f"fit:  theta {fit.contact_angle:.3f} +- {fit.contact_angle_se:.3f} deg (95 %: "
          f"{lo:.3f} - {hi:.3f}), V_R {fit.volume:.2f} +- {fit.volume_se:.2f}, R "
          f"{fit.fiber_radius:.3f} +- {fit.fiber_radius_se:.3f} px; {fit.reason}")
    return fit


if __name__ == "__main__":
    main()
