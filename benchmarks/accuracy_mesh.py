"""Calibration of the mesh solver's accuracy requests against exact barrels.

    python benchmarks/accuracy_mesh.py [--accuracy 1e-3 1e-4] [--cases 20] [--calibrate]

The barrels are a Halton sequence over theta 10..80 deg and log V_R over 10..3000 (none is a
fixed case of the tests). Each is solved with clam3d.solve_mesh(Scene(V, theta),
accuracy=a, stability=False) and compared with barrel.from_volume: the true relative error,
the estimated one (energy_error / |energy|), their ratio, the levels and the wall time. The
summary states the acceptance figures of the accuracy issue: the share of cases whose true
error is within the request, the worst true error over the request, and the range of
estimate / true error.

--calibrate prints, per case, the error-model constant C = e / (h / s)^2 of every level
(e the level's true relative error, h its edge length at the fiber, s the drop's size,
clam3d.accuracy.model_size): what clam3d.accuracy.MODEL_CONSTANT is set from.
"""

import argparse
import time

import numpy as np

import barrel
import clam3d
from clam3d import accuracy as acc


def halton(i, base):
    f, r = 1.0, 0.0
    while i > 0:
        f /= base
        r += f * (i % base)
        i //= base
    return r


def cases(count):
    """(V_R, theta) pairs: theta from the base-2 and log10 V_R from the base-3 sequence."""
    out = []
    for i in range(1, count + 1):
        volume = 10.0 ** (1.0 + np.log10(300.0) * halton(i, 3))
        theta = 10.0 + 70.0 * halton(i, 2)
        out.append((round(volume, 1), round(theta, 1)))
    return out


def run(volume, theta, accuracy):
    exact = barrel.from_volume(volume, theta)
    t0 = time.perf_counter()
    eq = clam3d.solve_mesh(clam3d.Scene(volume, theta), accuracy=accuracy, stability=False)
    wall = time.perf_counter() - t0
    true = abs(eq.energy / exact.energy - 1.0)
    est = eq.energy_error / abs(eq.energy)
    return eq, true, est, wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--accuracy", type=float, nargs="+", default=[1e-3, 1e-4])
    ap.add_argument("--cases", type=int, default=20)
    ap.add_argument("--calibrate", action="store_true")
    args = ap.parse_args()
    clam3d.solve_mesh(clam3d.Scene(100.0, 20.0), edge_length=0.5, stability=False)  # compile
    for a in args.accuracy:
        print(f"== accuracy {a:g}: {args.cases} exact barrels ==")
        print(f"{'V_R':>7} {'theta':>5} {'true':>9} {'estimate':>9} {'est/true':>8} "
              f"{'extrap':>6} {'levels (h at the fiber)':>28} {'triangles':>9} {'time':>6}")
        rows = []
        for volume, theta in cases(args.cases):
            eq, true, est, wall = run(volume, theta, a)
            levels = " ".join(f"{lev['edge_length']:.3f}" for lev in eq.levels)
            print(f"{volume:7g} {theta:5g} {true:9.2e} {est:9.2e} {est / true:8.2f} "
                  f"{str(eq.energy_extrapolated):>6} {levels:>28} "
                  f"{eq.levels[-1]['triangles']:9d} {wall:6.2f}" + ("" if eq.converged else " !"))
            rows.append((true, est, wall, eq.converged))
            if args.calibrate:
                exact = barrel.from_volume(volume, theta)
                s = acc.model_size(clam3d.Scene(volume, theta))
                print("        C per level: " + " ".join(
                    f"{abs(lev['energy'] / exact.energy - 1) / (lev['edge_length'] / s) ** 2:.3f}"
                    for lev in eq.levels))
        true = np.array([r[0] for r in rows])
        est = np.array([r[1] for r in rows])
        ratio = est / true
        print(f"within the request: {np.mean(true <= a) * 100:.0f} % of cases; worst true error "
              f"{true.max() / a:.2f} x the request; estimate / true error in "
              f"[{ratio.min():.2f}, {ratio.max():.2f}]; all converged: "
              f"{all(r[3] for r in rows)}; median time {np.median([r[2] for r in rows]):.2f} s")
        print()


if __name__ == "__main__":
    main()
