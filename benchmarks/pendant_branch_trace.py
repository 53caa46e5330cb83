"""Trace a pendant clamshell's branch in volume, state by state: where does it stop, and why?

    python benchmarks/pendant_branch_trace.py [--contact-angle 5] [--bond 0.01]
                                              [--start 1000] [--to 3000]
                                              [--edge-length 0.4] [--pressure-walk 0.1 8]

The branch (clam3d.follow) starts from a direct solve of the pendant clamshell at ``start``
and prints, for every state, V_R, the Laplace pressure, the three lowest volume-constrained
eigenvalues, the gap the contact line leaves on top of the fiber (the angle from the top to
its nearest contact vertex) and the wetted length. After the branch ends, ``--pressure-walk
SHARE COUNT`` continues it from its last state under pressure control (clam3d.branch.
pressure_states) at SHARE times the mean pressure step of its last three states. This is the
diagnostic behind the README's account of the theta 5 deg, Bo 0.01 failures of the
robustness grid: a branch that stops without a fold's eigenvalue signature.
"""

import argparse
import time

import numpy as np

import clam3d
from clam3d import branch as br


def top_gap_deg(eq):
    """Angle [deg] from the top of the fiber (+z) to the nearest vertex of the contact line."""
    if not eq.contact_loops:
        return float("nan")
    v = eq.vertices[np.concatenate(eq.contact_loops)]
    phi = np.arctan2(v[:, 2], v[:, 1])
    d = np.abs((phi - 0.5 * np.pi + np.pi) % (2.0 * np.pi) - np.pi)
    return float(np.degrees(d.min()))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--contact-angle", type=float, default=5.0)
    ap.add_argument("--bond", type=float, default=0.01)
    ap.add_argument("--start", type=float, default=1000.0, help="V_R of the first state")
    ap.add_argument("--to", type=float, default=3000.0, help="V_R to follow to at most")
    ap.add_argument("--edge-length", type=float, default=0.4)
    ap.add_argument("--pressure-walk", type=float, nargs=2, metavar=("SHARE", "COUNT"))
    args = ap.parse_args()
    scene = clam3d.Scene(args.start, args.contact_angle, bond=args.bond, shape="clamshell")
    t0 = time.perf_counter()
    start = clam3d.solve_mesh(scene, edge_length=args.edge_length, max_time=300.0)
    print(f"start V_R {args.start:g}: converged {start.converged}, stable {start.stable}")
    print("| V_R | pressure | lowest eigenvalues | gap on top [deg] | wetted length [r] |")
    print("|---|---|---|---|---|")

    def show(values, eq):
        lam = ", ".join(f"{x:.4g}" for x in (eq.eigenvalues or ())[:3])
        print(f"| {values[-1]:.2f} | {eq.pressure:.5f} | {lam} | {top_gap_deg(eq):.1f} "
              f"| {eq.length:.2f} |", flush=True)

    branch = br.follow(scene, "volume", args.to, start=start, edge_length=args.edge_length,
                       callback=show, max_time=1800.0)
    print(f"\nend: {branch.end}: {branch.reason}  ({time.perf_counter() - t0:.0f} s)")
    if args.pressure_walk and len(branch.states) >= 2:
        share, count = args.pressure_walk
        k = min(4, len(branch.states))
        mean = (branch.states[-1].pressure - branch.states[-k].pressure) / (k - 1)
        print(f"\nunder pressure control, step {share:g} x {mean:.4g}:")
        print("| pressure | V_R | converged | lowest eigenvalue |")
        print("|---|---|---|---|")
        for row in br.pressure_states(branch, int(count), step=share * mean):
            print(f"| {row['pressure']:.6f} | {row['volume']:.3f} | {row['converged']} "
                  f"| {row['lowest']:.4g} |", flush=True)


if __name__ == "__main__":
    main()
