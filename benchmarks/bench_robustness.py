"""The 72-case robustness grid through the front door: what each hard scene ends in, and when.

    python benchmarks/bench_robustness.py [--json out.json] [--only 'V,theta,Bo,shape' ...]

Solves every case of tests/test_robustness.py's WIDE grid (V_R 5, 300, 3000 x theta 5, 30,
90, 150 deg x Bo 0, 0.01, 0.1 x barrel / clamshell) with ``clam3d.solve(scene,
method="mesh", max_time=120)``, as the slow test does, one case at a time, and prints one
row per case: outcome, morphology returned, residual, wall time and the start of the reason;
then the counts per outcome and the total wall time. ``--json`` writes every row (the full
reason and events included) for later comparison; ``--workers N`` solves N (theta, Bo) groups
at once. Last, the scenes whose barrel and clamshell answers contradict each other (issue 13).
"""

import argparse
import json
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor

import clam3d
from clam3d import Scene

VOLUMES = (5.0, 300.0, 3000.0)
ANGLES = (5.0, 30.0, 90.0, 150.0)
BONDS = (0.0, 0.01, 0.1)
SHAPES = ("barrel", "clamshell")
MAX_TIME = 120.0
REASON_CHARS = 90


def grid():
    return [(v, t, bo, s) for v in VOLUMES for t in ANGLES for bo in BONDS for s in SHAPES]


def run_case(case):
    v, t, bo, shape = case
    t0 = time.perf_counter()
    eq = clam3d.solve(Scene(v, t, bond=bo, shape=shape), method="mesh", max_time=MAX_TIME)
    wall = time.perf_counter() - t0
    return {"volume": v, "contact_angle": t, "bond": bo, "shape": shape,
            "outcome": eq.outcome, "morphology": eq.morphology, "converged": eq.converged,
            "residual": eq.residual, "energy": eq.energy,
            "stable": None if eq.stable is None else bool(eq.stable),
            "wall_time": wall,
            "reason": eq.reason, "events": list(eq.events)}


def run_group(cases):
    return [run_case(case) for case in cases]


def short(reason):
    """The reason without the chooser's preamble (method forced, why the mesh)."""
    head, sep, rest = reason.partition("); ")
    return (rest if sep and head.startswith("method 'mesh' forced") else reason)[:REASON_CHARS]


def contradictions(rows):
    """Scenes whose two shapes' answers contradict each other, as (scene, why) pairs: the
    barrel became a clamshell and the clamshell a barrel (unless both states returned are
    unstable, and then the answer says so), or one shape's solve returned a converged state of
    the other shape while that shape's own solve said "no equilibrium"."""
    by_scene = {}
    for r in rows:
        by_scene.setdefault((r["volume"], r["contact_angle"], r["bond"]), {})[r["shape"]] = r
    found = []
    for scene, pair in sorted(by_scene.items()):
        b, c = pair.get("barrel"), pair.get("clamshell")
        if b is None or c is None:
            continue
        if b["outcome"] == "became clamshell" and c["outcome"] == "became barrel":
            if not (b["stable"] is False and c["stable"] is False):
                found.append((scene, "the barrel became a clamshell and the clamshell a barrel"))
        for asked, other in ((b, c), (c, b)):
            if (asked["outcome"] == "no equilibrium"
                    and other["outcome"] == f"became {asked['shape']}"):
                found.append((scene, f"the {asked['shape']} has no equilibrium, but the "
                                     f"{other['shape']} became a converged {asked['shape']}"))
    return found


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write every row here")
    parser.add_argument("--only", nargs="*", default=None,
                        help="cases as 'V,theta,Bo,shape' (default: the whole grid)")
    parser.add_argument("--workers", type=int, default=1,
                        help="(theta, Bo) groups solved at once, one process each "
                             "(default 1; the wall times are each case's own)")
    args = parser.parse_args()
    if args.workers < 1:
        parser.error(f"--workers must be at least 1, got {args.workers}")
    cases = grid()
    if args.only:
        cases = [(float(a), float(b), float(c), d) for a, b, c, d in
                 (o.split(",") for o in args.only)]
    rows = []
    print(f"{'V_R':>6} {'theta':>5} {'Bo':>5} {'shape':<9} {'outcome':<16} {'returned':<10} "
          f"{'residual':>9} {'time [s]':>8}  reason")
    # one (theta, Bo) at a time in one process: its branch ends are cached there, so the
    # second shape and the other volumes of a (theta, Bo) reuse them, as in one process
    groups = {}
    for case in cases:
        groups.setdefault((case[1], case[2]), []).append(case)
    with ProcessPoolExecutor(args.workers) as pool:
        for row in (r for done in pool.map(run_group, groups.values()) for r in done):
            rows.append(row)
            print(f"{row['volume']:6g} {row['contact_angle']:5g} {row['bond']:5g} "
                  f"{row['shape']:<9} {row['outcome']:<16} {row['morphology']:<10} "
                  f"{row['residual']:9.2e} {row['wall_time']:8.1f}  {short(row['reason'])}",
                  flush=True)
            if args.json:
                with open(args.json, "w") as f:
                    json.dump(rows, f, indent=1)
    counts = Counter(r["outcome"] for r in rows)
    print()
    print("outcomes: " + ", ".join(f"{k} {counts[k]}" for k in clam3d.result.OUTCOMES
                                   if counts[k]))
    print(f"total wall time {sum(r['wall_time'] for r in rows):.0f} s over {len(rows)} cases "
          f"({args.workers} worker{'s' if args.workers > 1 else ''})")
    found = contradictions(rows)
    print(f"contradicting neighbours: {len(found)}")
    for scene, why in found:
        print(f"  V_R {scene[0]:g}, theta {scene[1]:g}, Bo {scene[2]:g}: {why}")


if __name__ == "__main__":
    main()
