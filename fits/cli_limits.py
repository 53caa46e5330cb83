"""``fiberdrop limit``, ``fiberdrop detach`` and ``fiberdrop map``: where branches end.

Exit status as for the rest of the command line: 0 when the end was located, 2 on bad input
(one line naming the parameter), 3 when it was not located to the tolerance or the branch
failed.
"""

import json
import math
import sys
import time

EXIT_OK = 0
EXIT_NOT_LOCATED = 3
#: ``fiberdrop map``'s default contact angles [deg]: 10 to 80 in 5-deg steps.
MAP_ANGLES = [10.0 + 5.0 * k for k in range(15)]


def add_commands(sub):
    """Register the subcommands on an argparse subparsers object."""
    p = sub.add_parser(
        "limit", help="where a branch of equilibria ends (stability limit, fold, topology)",
        description="Follow the branch of one shape in one parameter and locate its end: a "
        "stability limit, a fold, or a topological change, with an uncertainty from the "
        "bracket and two resolutions. A barrel at Bo = 0 has an exact limit (no mesh) unless "
        "--method mesh.")
    p.add_argument("--shape", choices=("barrel", "clamshell"), default="barrel")
    p.add_argument("--volume", type=float, default=40.0, metavar="V_R",
                   help="start's reduced volume V/r^3 (default 40)")
    p.add_argument("--contact-angle", type=float, default=30.0, metavar="DEG",
                   help="start's Young contact angle [deg] (default 30)")
    p.add_argument("--bond", type=float, default=0.0, help="start's Bond number (default 0)")
    p.add_argument("--parameter", choices=("volume", "contact_angle", "bond"),
                   default="volume", help="the parameter varied (default volume)")
    p.add_argument("--direction", choices=("up", "down"), default="down",
                   help="the way it moves (default down)")
    p.add_argument("--tolerance", type=float, default=0.005,
                   help="relative tolerance of the end (default 0.005)")
    p.add_argument("--method", choices=("auto", "mesh"), default="auto")
    _outputs(p)
    p.set_defaults(func=_cmd_limit)

    p = sub.add_parser(
        "detach", help="detachment volume: the largest drop a horizontal fiber holds",
        description="The fold of the pendant branch as the volume grows, at one contact "
        "angle and Bond number, compared with the force balance 4 pi / Bo.")
    p.add_argument("--contact-angle", type=float, default=30.0, metavar="DEG")
    p.add_argument("--bond", type=float, default=0.0218,
                   help="Bond number rho g r^2 / gamma (default 0.0218, water on a 0.4 mm "
                   "fiber)")
    p.add_argument("--tolerance", type=float, default=0.01,
                   help="relative tolerance of the volume (default 0.01)")
    p.add_argument("--resolutions", type=int, choices=(2, 3),
                   help="resolutions the fold is located at, at least (default "
                   "clam3d.detachment.RESOLUTIONS, 2; 3 also checks the observed order of "
                   "convergence, at about four times the cost of the second)")
    _outputs(p)
    p.set_defaults(func=_cmd_detach)

    p = sub.add_parser(
        "map", help="morphology map at one Bond number: barrel and clamshell limits, equal "
        "energy, regimes",
        description="The (theta, V_R) map at one Bo: where barrels and clamshells are stable "
        "and which is preferred. Points run as a resumable sweep (rerun the same command to "
        "continue); map.csv and map.png are written into --out.")
    p.add_argument("--bond", type=float, required=True, help="Bond number (>= 0)")
    p.add_argument("--contact-angle", type=_values, default=None, metavar="DEG",
                   help="angles: 10,20,30 or start:stop:step (default 10:80:5; with "
                   "--from-store, every angle stored)")
    p.add_argument("--volume-min", type=float, default=2.0)
    p.add_argument("--volume-max", type=float, default=1000.0)
    p.add_argument("--tolerance", type=float, default=0.02,
                   help="relative tolerance of every crossing (default 0.02)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes")
    p.add_argument("--store", metavar="PATH",
                   help="sweep store (default DIR/map-bo<BOND>.sqlite)")
    p.add_argument("--out", default="fiberdrop-map", metavar="DIR")
    p.add_argument("--max-time", type=float, default=None, metavar="S",
                   help="wall-time budget per point [s]")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--from-store", action="store_true",
                   help="compute nothing: draw map.csv and map.png from the rows already in "
                   "--store (the newest of each angle and curve; the angles stored unless "
                   "--contact-angle is given)")
    p.set_defaults(func=_cmd_map)


def _outputs(p):
    p.add_argument("--json", metavar="PATH", help="write the result as JSON")
    p.add_argument("--plot", metavar="PATH",
                   help="figure: energy and lowest eigenvalue along the branch, the end "
                   "marked, beside the last shape")
    p.add_argument("--max-time", type=float, default=1800.0, metavar="S")


class _Progress:
    """One line on a terminal: solves and the parameter reached."""

    def __init__(self, stream=sys.stderr):
        self.stream, self.start = stream, time.perf_counter()
        self.active = stream.isatty()

    def __call__(self, values, eq):
        if self.active:
            self.stream.write(f"\r  {time.perf_counter() - self.start:6.1f} s  "
                              f"{len(values):4d} states  at {values[-1]:.6g}   ")
            self.stream.flush()

    def close(self):
        if self.active:
            self.stream.write("\r" + " " * 60 + "\r")


def _values(text):
    from .cli import _values as parse

    return parse(text)


def _cmd_map(args):
    import os

    from .figures import png
    from .maps import map_from_store, morphology_map

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    store = args.store or os.path.join(args.out, f"map-bo{args.bond:g}.sqlite")
    volumes = (args.volume_min, args.volume_max)
    if args.from_store and not os.path.exists(store):
        raise ValueError(f"--from-store needs an existing --store, got {store}")
    os.makedirs(args.out, exist_ok=True)
    if args.from_store:
        mmap = map_from_store(store, args.bond, args.contact_angle, volumes)
    else:
        angles = MAP_ANGLES if args.contact_angle is None else args.contact_angle
        mmap = morphology_map(args.bond, angles, volumes, store=store,
                              tolerance=args.tolerance, workers=args.workers,
                              max_time=args.max_time, progress=not args.no_progress)
    csv = mmap.to_csv(os.path.join(args.out, "map.csv"))
    with open(os.path.join(args.out, "map.png"), "wb") as fh:
        fh.write(png(mmap.figure()))
    frame = mmap.to_frame().drop(columns=["reason"])
    print(frame.to_string(index=False, float_format=lambda v: f"{v:.5g}"))
    print(mmap.effort_frame().to_string(index=False, float_format=lambda v: f"{v:.0f}"))
    for note in mmap.failures:
        print(f"failed: {note}", file=sys.stderr)
    print(f"wrote {csv} and {args.out}/map.png ({mmap.wall_time:.0f} s; store {store})")
    return EXIT_NOT_LOCATED if mmap.failures else EXIT_OK


def _cmd_limit(args):
    import clam3d

    scene = clam3d.Scene(args.volume, args.contact_angle, bond=args.bond, shape=args.shape)
    lim = clam3d.limit(scene, args.parameter, 1 if args.direction == "up" else -1,
                       tolerance=args.tolerance, method=args.method, max_time=args.max_time)
    return _report(lim, args)


def _cmd_detach(args):
    import clam3d
    from clam3d.detachment import RESOLUTIONS, seed_estimate
    from fits.fit import lorenceau_volume

    lim = clam3d.detachment_volume(args.contact_angle, args.bond, tolerance=args.tolerance,
                                   max_time=args.max_time,
                                   resolutions=args.resolutions or RESOLUTIONS)
    status = _report(lim, args)
    print(f"force balance 4 pi / Bo = {float(lorenceau_volume(args.bond)):.6g}; seed "
          f"correlation 7.98 (cos theta)^0.442 Bo^-1.129 = "
          f"{seed_estimate(args.contact_angle, args.bond):.6g}")
    return status


def _report(lim, args):
    print(f"kind:        {lim.kind}")
    print(f"value:       {lim.value:.6g} {lim.parameter}")
    print(f"uncertainty: {lim.uncertainty:.3g}")
    print(f"method:      {lim.method}; solves {lim.solves}; {lim.wall_time:.1f} s")
    for r in lim.resolutions:
        print(f"  edge length {r['edge_length']:.4g}: {float(r['value']):.6g}, bracket "
              f"{tuple(round(float(b), 6) for b in r['bracket'])}, {r['solves']} solves")
    print(f"reason:      {lim.reason}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(lim.to_dict(), fh, indent=1)
    if args.plot:
        _plot(lim, args.plot)
    located = lim.kind not in ("failed",) and lim.converged
    return EXIT_OK if located else EXIT_NOT_LOCATED


def _plot(lim, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from clam3d.plot import draw_side, surface

    fig, (ax_e, ax_s) = plt.subplots(1, 2, figsize=(11, 4))
    if lim.branch is not None and lim.branch.states:
        frame = lim.branch.to_frame()
        x = frame.iloc[:, 0]
        ax_e.plot(x, frame["energy [gamma r^2]"], "o-", label="energy")
        ax_e.set_xlabel(frame.columns[0])
        ax_e.set_ylabel("energy [gamma r^2]")
        ax_l = ax_e.twinx()
        ax_l.plot(x, frame["lowest eigenvalue [gamma/r^2]"], "s--", color="C1",
                  label="lowest eigenvalue")
        ax_l.axhline(0.0, color="0.6", lw=0.8)
        ax_l.set_ylabel("lowest eigenvalue [gamma/r^2]")
    if math.isfinite(lim.value):
        ax_e.axvline(lim.value, color="C3", lw=1.2)
        ax_e.set_title(f"{lim.kind} at {lim.value:.5g} +- {lim.uncertainty:.2g}", fontsize=9)
    if lim.last is not None and lim.last.vertices is not None:
        v, f = surface(lim.last)
        draw_side(ax_s, v, f)
        ax_s.set_title("the last state before the end", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
