"""The ``fiberdrop`` command line.

Exit status: 0 on success, 2 on bad input (one line on stderr, no traceback).
"""

import argparse
import sys

import numpy as np

import barrel

from . import report


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser():
    parser = _Parser(
        prog="fiberdrop",
        description="Shape, stability and detachment of liquid drops on fibers "
        "(reduced units: lengths in fiber radii, surface tension 1).",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser(
        "barrel",
        help="exact axisymmetric barrel at zero Bond number (Carroll's closed form)",
        description="Exact barrel-shaped drop at Bo = 0. Several values of --volume (or --apex) "
        "and --contact-angle give every combination.",
    )
    size = p.add_mutually_exclusive_group()
    size.add_argument("--volume", type=float, nargs="+", metavar="V_R",
                      help="reduced volume V/r^3 (default 37.8)")
    size.add_argument("--apex", type=float, nargs="+", metavar="N",
                      help="apex radius / fiber radius, > 1")
    p.add_argument("--contact-angle", type=float, nargs="+", default=[30.0], metavar="DEG",
                   help="Young contact angle in degrees, [0, 180) (default 30)")
    p.add_argument("--csv", metavar="PATH", help="write the table as CSV ('-' for stdout)")
    p.set_defaults(func=_cmd_barrel)
    return parser


def _cmd_barrel(args):
    theta = np.asarray(args.contact_angle, dtype=float)
    if args.apex is not None:
        grid_n, grid_t = np.meshgrid(np.asarray(args.apex, dtype=float), theta, indexing="ij")
        b = barrel.from_apex(grid_n.ravel(), grid_t.ravel())
    else:
        vol = np.asarray(args.volume if args.volume is not None else [37.8], dtype=float)
        grid_v, grid_t = np.meshgrid(vol, theta, indexing="ij")
        b = barrel.from_volume(grid_v.ravel(), grid_t.ravel())
    frame = report.barrel_frame(b)
    if args.csv == "-":
        frame.to_csv(sys.stdout, index=False)
        return 0
    print("exact barrel, Bo = 0 (Carroll's closed form); reduced units")
    print(report.format_table(frame))
    if args.csv:
        frame.to_csv(args.csv, index=False)
        print(f"wrote {args.csv}")
    return 0


def main(argv=None):
    """Entry point of the ``fiberdrop`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"fiberdrop: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
