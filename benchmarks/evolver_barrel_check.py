"""Surface Evolver's second opinion on a sagged barrel: does a barrel that clam3d finds
stable under gravity stay a barrel in Evolver, and is its Hessian free of negative
eigenvalues?

    python benchmarks/evolver_barrel_check.py [--contact-angle 15] [--bond 0.0218]
                                              [--volume 20] [--edge-length 0.25] [--rounds 6]

The seed reports that at Bo = 0.0218 and theta ~ 15 deg a growing drop is clamshell-only
below V_R ~ 35, where clam3d finds a stable barrel (its lowest eigenvalue ~ 0.09). The datafile
starts from clam3d's converged barrel (clam3d.branch.start_state at the edge length given).
Evolver relaxes it (fd_run), runs ``rounds`` rounds of 200 gradient steps and a Hessian seek
(which would follow a descent direction if there were one), counts the Hessian's eigenvalues
below -0.01 and 0.01 (eigenprobe), refines once and does it again. Printed: energy, the
upper film's thickness (the largest radius above the fiber's top, minus 1) and the lowest
point. Needs evolver-nox on PATH.
"""

import argparse
import os
import subprocess
import tempfile
import time

import numpy as np

import clam3d
from clam3d.branch import start_state
from clam3d.evolver import EVOLVER, write_datafile
from clam3d.mesh import Mesh

WATCH = """
fd_top := { printf "TOP %d %.15g %.15g %.15g\\n", facet_count, total_energy, max(vertex where z > 0 and abs(y) < 0.2, sqrt(y^2+z^2)) - 1, min(vertex, z) }
fd_watch := { for ( fd_k := 1 ; fd_k <= ROUNDS ; fd_k += 1 ) { g 200; hessian_seek; fd_top } }
"""
ROUND = "fd_top\nfd_watch\neigenprobe -0.01\neigenprobe 0.01\n"


def upper_film(vertices):
    """The upper film's thickness: the largest radius above the fiber's top, minus 1."""
    rho = np.hypot(vertices[:, 1], vertices[:, 2])
    top = (vertices[:, 2] > 0) & (np.abs(vertices[:, 1]) < 0.2)
    return float(rho[top].max() - 1.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--contact-angle", type=float, default=15.0)
    ap.add_argument("--bond", type=float, default=0.0218)
    ap.add_argument("--volume", type=float, default=20.0)
    ap.add_argument("--edge-length", type=float, default=0.25)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--timeout", type=float, default=3000.0)
    args = ap.parse_args()
    scene = clam3d.Scene(args.volume, args.contact_angle, bond=args.bond, shape="barrel")
    eq = start_state(scene, edge_length=args.edge_length)
    if not (eq.converged and eq.morphology == "barrel"):
        raise SystemExit(f"clam3d found no barrel to start from: {eq.reason}")
    print(f"clam3d: barrel, stable {eq.stable}, lowest eigenvalues "
          f"{', '.join(f'{x:.4f}' for x in eq.eigenvalues[:3])}; energy {eq.energy:.6f}, "
          f"upper film {upper_film(eq.vertices):.4f}, lowest point {eq.vertices[:, 2].min():.4f}, "
          f"{len(eq.faces)} triangles")
    mesh = Mesh.from_faces(eq.vertices, eq.faces)
    path = os.path.join(tempfile.mkdtemp(), "barrel.fe")
    write_datafile(path, mesh.vertices, mesh.faces, mesh.on_fiber, args.contact_angle,
                   args.volume, bond=args.bond, gravity=scene.gravity, levels=0,
                   gradient_steps=50)
    with open(path, "a") as fh:
        fh.write(WATCH.replace("ROUNDS", str(int(args.rounds))))
    commands = "fd_run\n" + ROUND + "r\ng 100\nhessian_seek\nhessian\n" + ROUND + "q\n"
    t0 = time.perf_counter()
    proc = subprocess.run([EVOLVER, "-x", path], input=commands, capture_output=True,
                          text=True, timeout=args.timeout)
    print(f"\n== Evolver ({time.perf_counter() - t0:.0f} s)")
    print(f"{'facets':>7} {'energy':>14} {'upper film':>11} {'lowest z':>9}")
    for line in proc.stdout.splitlines():
        if line.startswith("TOP"):
            f = line.split()
            print(f"{int(f[1]):>7} {float(f[2]):14.6f} {float(f[3]):11.4f} {float(f[4]):9.4f}")
        elif line.startswith("Eigencounts"):
            print("  ", line.strip())


if __name__ == "__main__":
    main()
