"""Surface Evolver on either side of a detachment volume: does it hold the drop 2 % below the
fold clam3d located, and what does it do 2 % above?

    python benchmarks/evolver_detach_check.py [--contact-angle 30] [--bond 0.0218]
                                              [--margin 0.02] [--rounds 12]
                                              [--sides below above]

Both datafiles start from the drop on the verge that clam3d.detachment_volume returns
(``Limit.last``, converged just below the fold at its finest resolution, taken as it is;
or, when the located states keep no mesh, the working branch's last mesh, which Evolver
refines once) and differ only in the fixed volume. Evolver relaxes it as its fd_run does
(at Bo 0.0218, theta 30 deg clam3d's fold at h = 0.4 lies 0.4 % above the one it reports,
inside the 2 % margin), then runs ``rounds`` rounds of
200 gradient steps and a Hessian seek, printing energy and the sag (the lowest point's depth
below the fiber's surface) after each. Below the fold the sag settles; above it, if there is
no equilibrium, it keeps growing. Needs evolver-nox on PATH.
"""

import argparse
import os
import tempfile

import clam3d
from clam3d.evolver import run_evolver, write_datafile
from clam3d.mesh import Mesh

WATCH = """
fd_watch := { for ( fd_k := 1 ; fd_k <= ROUNDS ; fd_k += 1 ) { g 200; hessian_seek; fd_lev := 100 + fd_k; fd_report } }
"""


def run(datafile, rounds, timeout):
    """Evolver's fd_run, then the watch rounds: one FDROP record per stage."""
    with open(datafile, "a") as fh:
        fh.write(WATCH.replace("ROUNDS", str(int(rounds))))
    return run_evolver(datafile, timeout=timeout, commands="fd_run\nfd_watch")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--contact-angle", type=float, default=30.0)
    ap.add_argument("--bond", type=float, default=0.0218)
    ap.add_argument("--margin", type=float, default=0.02)
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--timeout", type=float, default=3000.0)
    ap.add_argument("--sides", nargs="+", choices=("below", "above"),
                    default=["below", "above"], help="which runs (default both)")
    args = ap.parse_args()
    theta, bo = args.contact_angle, args.bond
    lim = clam3d.detachment_volume(theta, bo)
    vc = lim.value
    if lim.last is not None and lim.last.faces is not None:
        mesh, levels, where = Mesh.from_faces(lim.last.vertices, lim.last.faces), 0, "finest"
    else:   # the located states keep no mesh: the working branch's last one, refined once
        mesh, levels, where = lim.branch.last_mesh, 1, "working, refined once by Evolver"
    print(f"clam3d: V_R,critical = {lim.value:.2f} +- {lim.uncertainty:.2f} ({lim.kind}); "
          f"start: the {where} resolution's last state, {len(mesh.faces)} triangles")
    below = (1.0 - args.margin) * vc
    scene = lim.branch.scene
    tmp = tempfile.mkdtemp()
    sides = (("below", below), ("above", (1.0 + args.margin) * vc))
    for name, v in (s for s in sides if s[0] in args.sides):
        path = os.path.join(tmp, f"{name}.fe")
        write_datafile(path, mesh.vertices, mesh.faces, mesh.on_fiber, theta, v, bond=bo,
                       gravity=scene.gravity, levels=levels, gradient_steps=50)
        rows = run(path, args.rounds, args.timeout)
        print(f"\n== Evolver, V_R {v:.1f} ({name} the fold), {rows[-1]['wall_time']:.0f} s")
        print(f"{'stage':>10} {'facets':>7} {'energy':>14} {'volume':>10} {'sag':>9}")
        for r in rows:
            lev = r["level"]
            stage = f"level {lev}" if lev < 100 else f"round {lev - 100}"
            print(f"{stage:>10} {r['facets']:>7} {r['energy']:14.6f} {r['volume']:10.3f} "
                  f"{r['thickness']:9.4f}")


if __name__ == "__main__":
    main()
