"""What accuracy costs: requested, achieved and estimated energy error against wall time.

    python benchmarks/bench_accuracy.py [--repeat 3] [--accuracy 1e-2 1e-3 1e-4 1e-5]
                                        [--scenes barrel validation pendant vertical large]
                                        [--evolver]

Per scene and requested accuracy: the true relative energy error against an independent
reference, the solver's own estimate (energy_error / |energy|), whether the answer is a
Richardson extrapolation, the finest level's triangles and the median wall time of
``repeat`` warm runs (the default clam3d.solve path, stability included). References:

- barrel (500, 20 deg): the exact barrel (barrel.from_volume);
- validation clamshell (37.8, 30 deg) and pendant clamshell (50, 30 deg, Bo 0.0218):
  Surface Evolver on clam3d's exported datafile, its own Richardson estimate from its two
  finest levels (EVOLVER_REFERENCE: measured with --evolver, evolver-nox 2.70, three
  refinements of the datafile; the pendant's at 50496 facets);
- vertical-fiber barrel (100, advancing 40, receding 20 deg, Bo 0.01): shooting at
  rtol 1e-12, against the mesh solve (one wetting coefficient per contact loop) and the
  shooting at rtol 1e-4 .. 1e-10;
- large pendant clamshell (2600, 30 deg, Bo 0.0044): Evolver's extrapolation (--evolver).

With --evolver the clamshells and the barrel are also run in Surface Evolver side by side
(clam3d.to_evolver, levels 0..EVOLVER_LEVELS): per level its facets, error against the same
reference and the whole run's time; then, per requested accuracy, the time of the first
Evolver level within it. The vertical barrel has two contact angles, which the datafile
does not pose: no Evolver column.
"""

import argparse
import os
import tempfile
import time

import numpy as np

import barrel
import clam3d

#: Surface Evolver's Richardson energies [gamma r^2] on clam3d's datafiles, measured with
#: --evolver (evolver-nox 2.70; README "Clamshells, gravity and stability").
EVOLVER_REFERENCE = {"validation": 35.77720, "pendant": 43.1160}
EVOLVER_LEVELS = {"barrel": 3, "validation": 3, "pendant": 3, "large": 2}
VERTICAL = dict(advancing_angle=40.0, receding_angle=20.0, bond=0.01, gravity=(-1.0, 0.0, 0.0))


def scenes():
    return {
        "barrel": clam3d.Scene(500.0, 20.0),
        "validation": clam3d.Scene(37.8, 30.0, shape="clamshell"),
        "pendant": clam3d.Scene(50.0, 30.0, bond=0.0218, shape="clamshell"),
        "vertical": clam3d.Scene(100.0, 30.0, **VERTICAL),
        "large": clam3d.Scene(2600.0, 30.0, bond=0.0044, shape="clamshell"),
    }


def reference(name, scene, evolver_rows=None):
    if name == "barrel":
        return barrel.from_volume(scene.volume, scene.contact_angle).energy, "exact barrel"
    if name == "vertical":
        vb = barrel.vertical_barrel(scene.volume, 40.0, 20.0, scene.bond, rtol=1e-12)
        return vb.energy, "shooting, rtol 1e-12"
    if evolver_rows:
        a, b = evolver_rows[-2], evolver_rows[-1]
        return b["energy"] + (b["energy"] - a["energy"]) / 3.0, "Evolver Richardson (this run)"
    if name in EVOLVER_REFERENCE:
        return EVOLVER_REFERENCE[name], "Evolver Richardson (README)"
    return None, "no reference (run with --evolver)"


def timed(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))


def evolver_run(name, scene):
    """Surface Evolver on the scene's datafile: one record per level (cumulative time)."""
    from clam3d.evolver import run_evolver, to_evolver

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, f"{name}.fe")
        h = 1.0 if name == "barrel" else 0.5
        to_evolver(scene, path, edge_length=h if name != "large" else 1.5,
                   levels=EVOLVER_LEVELS[name])
        t0 = time.perf_counter()
        rows = run_evolver(path, timeout=3600)
        wall = time.perf_counter() - t0
    # run_evolver reports one wall time for the whole run; spread it by facets (Evolver's
    # cost per level grows with its facet count), an estimate of the time to each level
    facets = np.array([r["facets"] for r in rows], dtype=float)
    share = np.cumsum(facets) / facets.sum()
    for r, s in zip(rows, share):
        r["time"] = wall * s
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--accuracy", type=float, nargs="+", default=[1e-2, 1e-3, 1e-4, 1e-5])
    ap.add_argument("--scenes", nargs="+", default=["barrel", "validation", "pendant",
                                                    "vertical"])
    ap.add_argument("--evolver", action="store_true")
    args = ap.parse_args()
    clam3d.solve_mesh(clam3d.Scene(100.0, 20.0), edge_length=0.5)  # compile / load kernels
    all_scenes = scenes()
    for name in args.scenes:
        scene = all_scenes[name]
        rows = evolver_run(name, scene) if args.evolver and name != "vertical" else None
        ref, ref_name = reference(name, scene, rows)
        print(f"== {name}: V_R {scene.volume:g}, theta {scene.contact_angle:g}, Bo {scene.bond:g}"
              f" ({scene.shape}); reference {ref_name}: {ref}")
        print(f"{'method':>18} {'requested':>9} {'achieved':>9} {'estimated':>9} {'extrap':>6} "
              f"{'triangles':>9} {'time [s]':>8} {'Evolver [s]':>11}")
        method = "mesh"  # the barrel too: "auto" would answer it in closed form
        for a in args.accuracy:
            repeat = args.repeat if a >= 1e-4 else 1
            eq, wall = timed(lambda: clam3d.solve(scene, method=method, accuracy=a,
                                                  max_time=900.0), repeat)
            achieved = abs(eq.energy / ref - 1.0) if ref else float("nan")
            est = eq.energy_error / abs(eq.energy)
            tri = eq.levels[-1]["triangles"] if eq.levels else 0
            se = ""
            if rows:
                hit = [r for r in rows if abs(r["energy"] / ref - 1.0) <= a]
                se = f"{hit[0]['time']:.0f}" if hit else f"> {rows[-1]['time']:.0f}"
            print(f"{eq.method:>18} {a:9.0e} {achieved:9.1e} {est:9.1e} "
                  f"{str(eq.energy_extrapolated):>6} {tri:9d} {wall:8.2f} {se:>11}"
                  + ("" if eq.converged else "  (not converged: " + eq.reason[-80:] + ")"))
        if name == "vertical":
            for rtol in (1e-4, 1e-6, 1e-8, 1e-10):
                eq, wall = timed(lambda: clam3d.solve(scene, rtol=rtol), args.repeat)
                print(f"{eq.method:>18} {'rtol ' + format(rtol, '.0e'):>9} "
                      f"{abs(eq.energy / ref - 1.0):9.1e} {eq.energy_error / abs(eq.energy):9.1e} "
                      f"{'':>6} {'':>9} {wall:8.3f}")
        if rows:
            print("  Surface Evolver levels: " + "; ".join(
                f"{r['facets']} facets E = {r['energy']:.6f} (error {abs(r['energy'] / ref - 1):.1e},"
                f" ~{r['time']:.0f} s)" for r in rows))
        print()


if __name__ == "__main__":
    main()
