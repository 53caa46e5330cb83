"""Branch ends on the mesh: stability limits against the exact roll-up, and detachment volumes.

    python benchmarks/bench_limits.py [--only rollup|detach|clamshell] [--bond 0.0218 0.0044]
        [--resolutions 2 3] [--repeat N]

1. The barrel at Bo = 0 followed on the mesh (clam3d.limit(..., method="mesh")): down in V_R
   at theta 30 and 60 deg, up in theta at V_R = 100, against barrel.rollup_volume (and the
   angle whose roll-up volume is 100). Printed: the located value and its uncertainty, the
   exact one, the relative error, whether the uncertainty covers it, solves and time.
2. Detachment (clam3d.detachment_volume) at theta 30 deg for each Bond number, with the
   fold located at two resolutions and at three (--resolutions): V_R,critical and its
   uncertainty, the resolutions, whether pressure control confirmed the fold,
   solves, time, time per solve and the share of it spent in eigenvalues; beside the force
   balance 4 pi / Bo and the seed's correlation 7.98 (cos theta)^0.442 Bo^-1.129.
3. The clamshell limit at Bo = 0 (fits.maps.shape_windows over V_R 2 to 1000, the map's
   clamshell curve) at theta 5 to 25 deg: every end of a stable window, what ends it (a loss
   of stability, the contact line closing round the fiber, a fold), its uncertainty, the
   value at each resolution, and the time.
"""

import argparse
import math
import statistics
import time

import barrel
import clam3d
import clam3d.meshsolve as meshsolve
from clam3d.detachment import seed_estimate
from clam3d.limits import _rollup_angle


class _EigenTimer:
    """Wraps clam3d.meshsolve's stability call to add up the time spent in eigenvalues."""

    def __init__(self):
        self.seconds = 0.0
        self.calls = 0
        self._inner = meshsolve._stability

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self._inner(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - t0
            self.calls += 1

    def __enter__(self):
        meshsolve._stability = self
        return self

    def __exit__(self, *exc):
        meshsolve._stability = self._inner


def rollup_rows():
    cases = [("volume", clam3d.Scene(40.0, 30.0), -1, barrel.rollup_volume(30.0)),
             ("volume", clam3d.Scene(300.0, 60.0), -1, barrel.rollup_volume(60.0)),
             ("contact_angle", clam3d.Scene(100.0, 44.0), +1, _rollup_angle(100.0))]
    print("== barrel roll-up on the mesh (Bo = 0) against the exact limit ==")
    print(f"{'parameter':>13} {'start':>12} {'located':>12} {'+-':>9} {'exact':>10} "
          f"{'rel err':>9} {'covered':>7} {'solves':>6} {'time [s]':>8}")
    for parameter, scene, direction, exact in cases:
        t0 = time.perf_counter()
        lim = clam3d.limit(scene, parameter, direction, method="mesh")
        wall = time.perf_counter() - t0
        err = lim.value / exact - 1.0
        print(f"{parameter:>13} {f'({scene.volume:g}, {scene.contact_angle:g})':>12} "
              f"{lim.value:12.5f} {lim.uncertainty:9.4f} {exact:10.5f} {err:9.2e} "
              f"{str(abs(lim.value - exact) <= lim.uncertainty):>7} {lim.solves:6d} "
              f"{wall:8.1f}")
        for r in lim.resolutions:
            print(f"{'':>13}   edge length {r['edge_length']:.4g}: {float(r['value']):.5f}")


def detach_rows(bonds, theta=30.0, resolutions=(2, 3), repeat=1):
    """One row per Bond number and number of resolutions: what the third level buys (the
    order check, a finer value) and what it costs; the time is the median of ``repeat``
    runs (the values are the same each run: the solver is deterministic)."""
    print(f"== detachment volume at theta {theta:g} deg (time: median of {repeat}) ==")
    print(f"{'Bo':>8} {'levels':>6} {'V_R,crit':>10} {'+-':>8} {'4pi/Bo':>9} {'seed':>9} "
          f"{'Bo V':>7} {'confirmed':>9} {'solves':>6} {'time [s]':>8} {'s/solve':>7} "
          f"{'eig share':>9}")
    for bo in bonds:
        seed = seed_estimate(theta, bo)
        for k in resolutions:
            walls, eig = [], []
            for _ in range(repeat):
                with _EigenTimer() as timer:
                    t0 = time.perf_counter()
                    lim = clam3d.detachment_volume(theta, bo, resolutions=k)
                    walls.append(time.perf_counter() - t0)
                eig.append(timer.seconds / walls[-1])
            wall = statistics.median(walls)
            print(f"{bo:8g} {k:6d} {lim.value:10.2f} {lim.uncertainty:8.2f} "
                  f"{4 * math.pi / bo:9.1f} {seed:9.1f} {bo * lim.value:7.3f} "
                  f"{str(lim.evidence.get('fold_confirmed')):>9} {lim.solves:6d} {wall:8.1f} "
                  f"{wall / max(lim.solves, 1):7.2f} {statistics.median(eig):9.2f}")
            for r in lim.resolutions:
                print(f"{'':>15}   edge length {r['edge_length']:.4g}: "
                      f"{float(r['value']):.2f} (bracket {float(r['bracket'][0]):.2f} .. "
                      f"{float(r['bracket'][1]):.2f})")


def clamshell_rows(angles=(5.0, 10.0, 15.0, 20.0, 25.0), bond=0.0):
    from fits.maps import shape_windows

    print(f"== clamshell limit at Bo = {bond:g}: the ends of its stable windows in V_R 2..1000 ==")
    for theta in angles:
        t0 = time.perf_counter()
        crossings, windows, _ = shape_windows("clamshell", bond, theta)
        wall = time.perf_counter() - t0
        print(f"theta {theta:g} deg: stable windows "
              f"{[(round(a, 3), round(b, 3)) for a, b in windows]} ({wall:.0f} s)")
        for c in crossings:
            print(f"    V_R = {c.volume:.5g} +- {c.uncertainty:.2g} ({c.kind}; stable "
                  f"{c.stable_side}): {c.reason[:300]}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("rollup", "detach", "clamshell"))
    ap.add_argument("--bond", type=float, nargs="+", default=[0.0218, 0.0044])
    ap.add_argument("--resolutions", type=int, nargs="+", choices=(2, 3), default=[2, 3],
                    help="detachment: the fold's resolutions at least, one row each")
    ap.add_argument("--repeat", type=int, default=1,
                    help="detachment: runs per row, the median time printed")
    args = ap.parse_args()
    clam3d.solve_mesh(clam3d.Scene(100.0, 20.0), edge_length=0.5)  # compile / load kernels
    if args.only in (None, "rollup"):
        rollup_rows()
    if args.only in (None, "detach"):
        detach_rows(args.bond, resolutions=args.resolutions, repeat=args.repeat)
    if args.only in (None, "clamshell"):
        clamshell_rows()


if __name__ == "__main__":
    main()
