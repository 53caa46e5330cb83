"""Accuracy against cost of the clam3d mesh solver on exact zero-gravity barrels.

    python benchmarks/bench_clam3d.py [--repeat 3] [--quick] [--no-compile] [--evolver]

For (V_R, theta) = (100, 20) and (500, 20), each edge length h is solved from a start that is
not the answer (the exact barrel of theta + 10 deg at the same volume, nested iteration down to
h, KKT residual tol 1e-9) and compared with barrel.from_volume. Printed per h: triangles,
relative errors of energy, pressure and wetted length, the median wall time over `repeat` warm
runs, gradient and Newton steps; then the Newton residual sequence of the finest run of each
case. Last, the numba compile cost: a small solve in a fresh process with an empty numba cache
(first call), again in a fresh process (kernels loaded from the on-disk cache), and warm in
process.

Reference quoted from issue 3: Surface Evolver 2.70 on (500, 20) reached a 1.7e-3 energy error
with 2304 facets in about 7 s on this machine. With --evolver (and evolver-nox on PATH) the same
problem is also run here through clam3d.evolver (its datafile and fd_run script, started from
the exact barrel at h = 1, 0-2 refinements; one run per level count, whole-run wall time), and
each Evolver row is set against the fastest clam3d row at least as accurate.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import barrel
import clam3d

CASES = {(100.0, 20.0): (0.5, 0.35, 0.25, 0.18, 0.125, 0.09, 0.07),
         (500.0, 20.0): (0.7, 0.5, 0.35, 0.25, 0.18, 0.125)}
QUICK = {(100.0, 20.0): (0.35, 0.18), (500.0, 20.0): (0.5, 0.25)}
START_OFFSET = 10.0  # [deg]
EVOLVER_REFERENCE = "Surface Evolver 2.70 on (500, 20): 1.7e-3 energy error, 2304 facets, ~7 s"

SMALL_SOLVE = ("import time, clam3d; t = time.perf_counter(); "
               "eq = clam3d.solve_mesh(clam3d.Scene(100.0, 20.0), edge_length=0.35); "
               "print(time.perf_counter() - t, eq.converged)")


def run_case(volume, theta, h, repeat):
    exact = barrel.from_volume(volume, theta)
    start = barrel.from_volume(volume, theta + START_OFFSET).profile(2000)
    scene = clam3d.Scene(volume, theta)
    clam3d.solve_mesh(scene, edge_length=h, initial=start)  # warm: kernels compiled / loaded
    times = []
    for _ in range(repeat):
        eq = clam3d.solve_mesh(scene, edge_length=h, initial=start)
        times.append(eq.wall_time)
    return exact, eq, float(np.median(times))


def evolver_rows(levels=(0, 1, 2)):
    """(facets, energy error, wall time [s]) of Surface Evolver on (500, 20)."""
    from clam3d.evolver import run_evolver, to_evolver

    exact = barrel.from_volume(500.0, 20.0)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "barrel.fe")
        for lev in levels:
            to_evolver(clam3d.Scene(500.0, 20.0), path, edge_length=1.0, levels=lev)
            last = run_evolver(path)[-1]
            rows.append((last["facets"], last["energy"] / exact.energy - 1, last["wall_time"]))
    return rows


def compile_times():
    """(first call with an empty numba cache, first call with a warm cache) [s] of SMALL_SOLVE,
    each in a fresh interpreter, plus the in-process warm time."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold cache", "warm cache"):
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, "-c", SMALL_SOLVE], env=env, check=True,
                                 capture_output=True, text=True)
            total = time.perf_counter() - t0
            solve_time = float(res.stdout.split()[0])
            out[label] = (solve_time, total)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="two edge lengths per case")
    parser.add_argument("--no-compile", action="store_true", help="skip the compile timing")
    parser.add_argument("--evolver", action="store_true", help="run Surface Evolver too")
    args = parser.parse_args()
    cases = QUICK if args.quick else CASES
    sequences = {}
    ours = []
    print(f"clam3d mesh solver vs exact barrel (median of {args.repeat} warm runs, start: "
          f"exact barrel at theta + {START_OFFSET:g} deg, tol 1e-9)")
    header = (f"{'V_R':>6} {'theta':>5} {'h':>6} {'triangles':>9} {'E err':>9} {'p err':>9} "
              f"{'L err':>9} {'time [s]':>9} {'grad':>5} {'newton':>6} {'residual':>9}")
    print(header)
    print("-" * len(header))
    for (volume, theta), hs in cases.items():
        for h in hs:
            exact, eq, t = run_case(volume, theta, h, args.repeat)
            e_err = eq.energy / exact.energy - 1
            p_err = eq.pressure / exact.pressure - 1
            l_err = eq.length / exact.length - 1
            print(f"{volume:6g} {theta:5g} {h:6.3f} {len(eq.faces):9d} {e_err:9.2e} "
                  f"{p_err:9.2e} {l_err:9.2e} {t:9.3f} {eq.gradient_steps:5d} "
                  f"{eq.newton_steps:6d} {eq.residual:9.1e}" + ("" if eq.converged else " !"))
            sequences[(volume, theta)] = (h, eq)
            if (volume, theta) == (500.0, 20.0):
                ours.append((abs(e_err), t, len(eq.faces)))
    print()
    for (volume, theta), (h, eq) in sequences.items():
        print(f"Newton residual sequence, ({volume:g}, {theta:g}) at h = {h:g} "
              f"(levels {[lev['edge_length'] for lev in eq.levels]}):")
        print("  " + " ".join(f"{r:.1e}" for r in eq.newton_residuals))
    print()
    print("reference (quoted from issue 3, not measured here): " + EVOLVER_REFERENCE)
    if args.evolver:
        print()
        print("Surface Evolver (clam3d.evolver datafile) on (500, 20), against clam3d:")
        print(f"{'facets':>7} {'E err':>9} {'time [s]':>9} | {'clam3d tri':>10} {'E err':>9} "
              f"{'time [s]':>9} {'speed-up':>8}")
        for facets, err, t_se in evolver_rows():
            match = [row for row in ours if row[0] <= abs(err)]
            if match:
                e_us, t_us, tri = min(match, key=lambda row: row[1])
                print(f"{facets:7d} {err:9.2e} {t_se:9.2f} | {tri:10d} {e_us:9.2e} {t_us:9.3f} "
                      f"{t_se / t_us:8.1f}")
            else:
                print(f"{facets:7d} {err:9.2e} {t_se:9.2f} | (no clam3d row this accurate)")
    if not args.no_compile:
        print()
        ct = compile_times()
        warm = [clam3d.solve_mesh(clam3d.Scene(100.0, 20.0), edge_length=0.35).wall_time
                for _ in range(3)]
        print("small solve, (100, 20) at h = 0.35, default start:")
        print(f"  fresh process, empty numba cache : solve {ct['cold cache'][0]:.2f} s "
              f"(process incl. imports {ct['cold cache'][1]:.2f} s)")
        print(f"  fresh process, cached kernels    : solve {ct['warm cache'][0]:.2f} s "
              f"(process incl. imports {ct['warm cache'][1]:.2f} s)")
        print(f"  warm, in process (median of 3)   : solve {np.median(warm):.3f} s")


if __name__ == "__main__":
    main()
