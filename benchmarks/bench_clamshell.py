"""Clamshells, pendant drops and stability through the clam3d mesh route: the issue-4 tables.

    python benchmarks/bench_clamshell.py [--quick] [--evolver]

1. The validation clamshell (V_R = 37.8, theta = 30 deg, Bo = 0) over a sequence of edge
   lengths: energy, thickness, wetted length, pressure, residual, converged, wall time, and a
   Richardson estimate of the energy from the two finest levels (error ~ h^2). With --evolver
   the same scene through clam3d.to_evolver / run_evolver from clamshell_start at h = 0.5.
2. Pendant clamshells at Bo = 0.0218, theta = 30 deg, V_R in {50, 200, 400}.
3. Stability: the validation clamshell, the (100, 20) barrel and the (10, 60) barrel.
Every number printed is measured here. Evolver's levels get the same h^2 Richardson estimate
(each refinement halves its edges).
"""

import argparse
import tempfile
import time

import clam3d

VALIDATION = clam3d.Scene(37.8, 30.0, shape="clamshell")
H_FULL = (0.5, 0.25, 0.125, 0.0625, 0.03125)
H_QUICK = (0.5, 0.25)
PENDANT = (50.0, 200.0, 400.0)
BOND = 0.0218


def row(eq):
    return (f"{len(eq.faces):7d} {eq.energy:12.6f} {eq.thickness:9.5f} {eq.length:9.5f} "
            f"{eq.pressure:9.5f} {eq.residual:9.2e} {str(eq.converged):>5} {eq.wall_time:7.2f}")


def sequence(scene, hs):
    print(f"{'h':>6} {'faces':>7} {'energy':>12} {'thick':>9} {'length':>9} {'p':>9} "
          f"{'resid':>9} {'conv':>5} {'time':>7}")
    out = []
    for h in hs:
        eq = clam3d.solve_mesh(scene, edge_length=h, max_time=300.0, stability=False)
        out.append((h, eq))
        print(f"{h:6.3f} {row(eq)}  {eq.morphology}")
    if len(out) >= 2:
        (h1, a), (h2, b) = out[-2], out[-1]
        rich = b.energy + (b.energy - a.energy) / ((h1 / h2) ** 2 - 1.0)
        print(f"Richardson energy (h^2) from h = {h1:g}, {h2:g}: {rich:.6f}")
    return out


def evolver(scene):
    """The same scene in Surface Evolver (datafile from clam3d.to_evolver), three refinements."""
    with tempfile.TemporaryDirectory() as tmp:
        path = clam3d.to_evolver(scene, f"{tmp}/s.fe", edge_length=0.5, levels=3)
        t = time.perf_counter()
        rows = clam3d.run_evolver(path, timeout=1800)
        for r in rows:
            print(f"Evolver level {r['level']}: {r['facets']:6d} facets E = {r['energy']:.6f}"
                  f" thick {r['thickness']:.5f} length {r['length']:.5f} p {r['pressure']:.5f}")
        a, b = rows[-2], rows[-1]
        print(f"Evolver Richardson energy (h^2): {b['energy'] + (b['energy'] - a['energy']) / 3:.6f};"
              f" wall time {time.perf_counter() - t:.1f} s")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--evolver", action="store_true")
    args = ap.parse_args()
    hs = H_QUICK if args.quick else H_FULL
    clam3d.solve_mesh(clam3d.Scene(20.0, 60.0, shape="clamshell"), edge_length=0.5)  # warm
    print("== validation clamshell V_R = 37.8, theta = 30, Bo = 0 ==")
    sequence(VALIDATION, hs)
    if args.evolver and clam3d.evolver.evolver_available():
        evolver(VALIDATION)
    print(f"== pendant clamshells Bo = {BOND}, theta = 30 ==")
    for v in PENDANT[:1] if args.quick else PENDANT:
        print(f"-- V_R = {v:g}")
        scene = clam3d.Scene(v, 30.0, bond=BOND, shape="clamshell")
        out = sequence(scene, hs[:2] if v > 50.0 else hs[:4])
        print(f"   centroid depth z = {out[-1][1].centroid[2]:.5f}")
        if v == 50.0 and args.evolver and clam3d.evolver.evolver_available():
            evolver(scene)
    print("== stability ==")
    for scene in (VALIDATION, clam3d.Scene(100.0, 20.0), clam3d.Scene(10.0, 60.0)):
        eq = clam3d.solve_mesh(scene, max_time=120.0)
        print(f"V_R={scene.volume:g} theta={scene.contact_angle:g} {scene.shape}: "
              f"morphology {eq.morphology}, stable {eq.stable}, lowest "
              f"{[round(x, 4) for x in eq.eigenvalues[:3]]}, converged {eq.converged}; "
              f"{eq.events[-1] if eq.events else ''}")


if __name__ == "__main__":
    main()
