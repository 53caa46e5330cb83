"""The sagged barrel's branches near its roll-up under gravity, state by state.

    python benchmarks/sagged_barrel_branches.py --contact-angle 20 --bond 0.0044 --volume 9 \
        --edge-length 0.07 --to 11.6 7 [--step 0.02] [--pitchfork 9 11.2]

Solves the barrel at ``--volume`` on a fixed mesh (``--edge-length``), then follows its branch
in volume (clam3d.follow, relative steps ``--step``) to each ``--to`` in turn, and prints every
state: V_R, the liquid centroid (y, the tilt off the vertical plane through the fiber; z, the
sag), the upper film's thickness (evolver_barrel_check.upper_film), the energy
and the lowest eigenvalues, then how the branch ended. With ``--pitchfork lo hi`` it fits the
tilt's square against V_R over [lo, hi]: a pitchfork's square-root law makes it linear, zero
where the tilt is born.

These are the runs behind the README's account of the barrel limits at Bo 0.0044 ("Morphology
maps"): at theta 20 deg the symmetric barrel from V_R 12 (``--volume 12 --edge-length 0.1
--to 8 --step 0.03``) loses stability near 11.4, and the tilted one from V_R 9 (the command
above) is stable from there down; at 25 deg (``--volume 15 --to 21 8``) one branch.
"""

import argparse
import time

import numpy as np

import clam3d
from clam3d.meshsolve import solve_mesh
from evolver_barrel_check import upper_film


def describe(volume, eq):
    """One printed row of a state."""
    film = upper_film(eq.vertices)
    eig = ", ".join(f"{x:.5f}" for x in eq.eigenvalues[:3])
    return (f"{volume:9.4f} {eq.centroid[1]:+9.4f} {eq.centroid[2]:+9.4f} {film:8.4f} "
            f"{eq.energy:12.6f}  {eig}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--contact-angle", type=float, default=20.0)
    ap.add_argument("--bond", type=float, default=0.0044)
    ap.add_argument("--volume", type=float, default=9.0)
    ap.add_argument("--edge-length", type=float, default=0.07)
    ap.add_argument("--to", type=float, nargs="+", default=[11.6, 7.0])
    ap.add_argument("--step", type=float, default=0.02)
    ap.add_argument("--pitchfork", type=float, nargs=2, default=None, metavar=("LO", "HI"))
    args = ap.parse_args()
    t0 = time.perf_counter()
    scene = clam3d.Scene(args.volume, args.contact_angle, bond=args.bond, shape="barrel")
    start = solve_mesh(scene, edge_length=args.edge_length, max_time=600.0)
    header = f"{'V_R':>9} {'y':>9} {'z':>9} {'film':>8} {'energy':>12}  lowest eigenvalues"
    print(f"start: converged {start.converged}, stable {start.stable}")
    print(header)
    print(describe(args.volume, start))
    if not start.converged:
        raise SystemExit(f"the start did not converge: {start.reason}")
    rows = [(args.volume, start.centroid[1])]
    sizing = start.solver.sizing if start.solver.sizing is not None else args.edge_length
    for to in args.to:
        branch = clam3d.follow(scene, "volume", to, edge_length=sizing, start=start,
                               step=args.step, max_solves=200, max_time=3600.0,
                               keep_meshes=True)
        print(f"\n== towards V_R {to:g}")
        print(header)
        for value, eq in zip(branch.values[1:], branch.states[1:]):
            print(describe(value, eq))
            rows.append((value, eq.centroid[1]))
        print(f"end: {branch.end}: {branch.reason[:300]}")
    if args.pitchfork is not None:
        lo, hi = args.pitchfork
        v, y = (np.array(c) for c in zip(*rows))
        sel = (v >= lo) & (v <= hi)
        if sel.sum() >= 3:
            slope, icept = np.polyfit(v[sel], y[sel] ** 2, 1)
            resid = y[sel] ** 2 - (slope * v[sel] + icept)
            span = np.ptp(y[sel] ** 2)
            print(f"\ntilt^2 = {slope:.4g} V_R + {icept:.4g} over [{lo:g}, {hi:g}] "
                  f"({sel.sum()} states): zero at V_R {-icept / slope:.4f}, rms residual "
                  f"{np.sqrt(np.mean(resid ** 2)) / span:.1%} of its range")
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
