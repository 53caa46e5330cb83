"""The large pendant clamshell (V_R 2600, theta 30 deg, Bo 0.0044) against Surface Evolver.

    python benchmarks/evolver_large_pendant.py [--edge-length 0.8] [--levels 1]

clam3d.solve at accuracy 1e-3 gives energy, wetted length and thickness with their error
estimates. Evolver evolves clam3d's datafile started from clam3d's converged mesh at
``--edge-length`` (at the fiber, graded as clam3d grades it), at that resolution and after
each of ``--levels`` refinements; its Richardson value from the last two levels is the
reference (the energy error falls like h^2 in both codes). Needs evolver-nox on PATH.
"""

import argparse
import os
import tempfile
import time

import clam3d
from clam3d.evolver import run_evolver, write_datafile
from clam3d.mesh import Mesh


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--edge-length", type=float, default=0.8)
    ap.add_argument("--levels", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=3600.0)
    args = ap.parse_args()
    scene = clam3d.Scene(2600.0, 30.0, bond=0.0044, shape="clamshell")
    t0 = time.perf_counter()
    eq = clam3d.solve(scene, method="mesh", accuracy=1e-3)
    t_c3d = time.perf_counter() - t0
    e = eq.estimates
    print(f"clam3d, accuracy 1e-3: {eq.outcome}, {len(eq.faces)} triangles, {t_c3d:.1f} s")
    print(f"  energy {eq.energy:.5f} +- {e.energy_error:.2g}, length {eq.length:.4f} +- "
          f"{e.length_error:.2g}, thickness {eq.thickness:.4f} +- {e.thickness_error:.2g}")
    start = clam3d.solve_mesh(scene, edge_length=args.edge_length)
    mesh = Mesh.from_faces(start.vertices, start.faces)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "large.fe")
        write_datafile(path, mesh.vertices, mesh.faces, mesh.on_fiber, scene.contact_angle,
                       scene.volume, bond=scene.bond, gravity=scene.gravity,
                       levels=args.levels, gradient_steps=50)
        rows = run_evolver(path, timeout=args.timeout)
    print(f"\nEvolver from clam3d's h = {args.edge_length} mesh ({len(mesh.faces)} triangles), "
          f"{rows[-1]['wall_time']:.0f} s")
    print(f"{'level':>5} {'facets':>7} {'energy':>12} {'length':>9} {'thickness':>9}")
    for r in rows:
        print(f"{r['level']:>5} {r['facets']:>7} {r['energy']:12.5f} {r['length']:9.4f} "
              f"{r['thickness']:9.4f}")
    if len(rows) >= 2:
        a, b = rows[-2], rows[-1]
        ref = {k: b[k] + (b[k] - a[k]) / 3.0 for k in ("energy", "length", "thickness")}
        print(f"{'Richardson':>13} {ref['energy']:12.5f} {ref['length']:9.4f} "
              f"{ref['thickness']:9.4f}")
        print(f"\nclam3d against it: energy {(eq.energy - ref['energy']) / ref['energy']:+.2e} "
              f"(estimate {e.energy_error / eq.energy:.2e}), length "
              f"{(eq.length - ref['length']) / ref['length']:+.2%}, thickness "
              f"{(eq.thickness - ref['thickness']) / ref['thickness']:+.2%}")


if __name__ == "__main__":
    main()
