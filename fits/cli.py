"""The ``fiberdrop`` command line.

Exit status: 0 on success, 2 on bad input or a scene the toolkit does not model (one line on
stderr, no traceback), 3 when a solve did not converge, a sweep left points failed or not
stored, or (``measure``) the outline is not a barrel, 130 when a sweep was interrupted
(Ctrl-C; what finished is stored).
"""

import argparse
import json
import math
import sys
import time

import numpy as np

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_NOT_CONVERGED = 3
EXIT_INTERRUPTED = 130

#: Most values one --name a:b:step list may expand to (a typo guard, not a limit of sweeps).
MAX_VALUES = 100_000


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
    p.add_argument("--stability", action="store_true",
                   help="add the exact stability (lowest eigenvalue, its azimuthal mode, "
                   "stable) and the roll-up volume of each angle (barrel.stability)")
    p.add_argument("--csv", metavar="PATH", help="write the table as CSV ('-' for stdout)")
    p.set_defaults(func=_cmd_barrel)

    p = sub.add_parser(
        "solve",
        help="one drop: the cheapest method that answers it (closed form, ODE or mesh)",
        description="Solve one scene. The method is chosen from the scene (and said why): "
        "Carroll's closed form for a barrel without gravity, ODE shooting on a vertical fiber "
        "with hysteresis, 'slides' when no static state exists, else the 3D mesh minimiser.",
    )
    p.add_argument("--volume", type=float, default=37.8, metavar="V_R",
                   help="reduced volume V/r^3 (default 37.8)")
    p.add_argument("--contact-angle", type=float, default=30.0, metavar="DEG",
                   help="Young contact angle [deg] (default 30)")
    p.add_argument("--bond", type=float, default=0.0, help="Bond number rho g r^2/gamma "
                   "(default 0; with --si it is computed from the fluid and fiber)")
    p.add_argument("--tilt", type=float, default=0.0, metavar="DEG",
                   help="fiber angle from horizontal [deg], 0..90 (90 = vertical fiber)")
    p.add_argument("--shape", choices=("auto", "barrel", "clamshell"), default="auto",
                   help="morphology (default auto: the stable state of lowest energy)")
    p.add_argument("--advancing", type=float, metavar="DEG", help="advancing angle [deg]")
    p.add_argument("--receding", type=float, metavar="DEG", help="receding angle [deg]")
    p.add_argument("--method", default="auto",
                   choices=("auto", "closed_form", "vertical_shooting", "mesh"),
                   help="force a method (default auto)")
    p.add_argument("--accuracy", type=float, metavar="A",
                   help="relative energy error to reach, in (0, 0.1] (default 1e-3): the mesh "
                   "refines until its own error estimate meets it")
    p.add_argument("--edge-length", type=float, metavar="H",
                   help="fixed mesh edge length [r] (overrides --accuracy)")
    p.add_argument("--max-time", type=float, metavar="S",
                   help="wall-time budget of a mesh solve [s] (default 600)")
    si = p.add_argument_group("SI units (--volume stays V/r^3; SI values are reported too)")
    si.add_argument("--si", action="store_true", help="take Bo from the fluid and fiber below")
    si.add_argument("--radius", type=float, default=4e-4, help="fiber radius [m] (4e-4)")
    si.add_argument("--surface-tension", type=float, default=0.072, help="[N/m] (0.072)")
    si.add_argument("--density", type=float, default=998.0, help="[kg/m^3] (998)")
    si.add_argument("--gravity", type=float, default=9.81, help="[m/s^2] (9.81)")
    out = p.add_argument_group("outputs")
    out.add_argument("--json", metavar="PATH", help="write the full result as JSON")
    out.add_argument("--mesh", metavar="PATH", help="write the surface (.ply, .obj or .vtk)")
    out.add_argument("--plot", metavar="PATH", help="write a figure (axial, side, 3D view)")
    p.set_defaults(func=_cmd_solve)

    _add_sweep_parsers(sub)
    p = sub.add_parser("report", help="HTML and Markdown report of a sweep store",
                       description="Write report.html (self-contained, figures embedded) and "
                       "its Markdown twin report.md (figures beside it) from a sweep store: the "
                       "detachment table, the fitted correlation against the seed's and the "
                       "force balance, residuals, morphology maps, provenance.")
    p.add_argument("--store", required=True, metavar="PATH", help="the sweep store (SQLite)")
    p.add_argument("--out", default="report", metavar="DIR", help="output folder (./report)")
    p.add_argument("--level", type=float, default=0.95,
                   help="confidence level of the intervals, in (0, 1) (default 0.95)")
    p.set_defaults(func=_cmd_report)

    from . import cli_limits

    cli_limits.add_commands(sub)

    p = sub.add_parser(
        "measure",
        help="contact angle and volume of a photographed barrel: from its dimensions or "
        "by fitting its outline",
        description="Carroll's inverse problem: give two of --length, --thickness, --volume, "
        "or an outline (--profile). Lengths are in fiber radii, or in the unit of --radius "
        "when it is given (e.g. m or pixels; volumes in that unit cubed). Exit status 3 when "
        "the outline is visibly not a barrel or its fit did not converge.",
    )
    p.add_argument("--length", type=float, help="wetted length, contact line to contact line")
    p.add_argument("--thickness", type=float,
                   help="maximal thickness: the apex's height above the fiber surface")
    p.add_argument("--volume", type=float, help="drop volume (e.g. from a syringe)")
    p.add_argument("--profile", metavar="CSV",
                   help="outline points: columns z (along the fiber) and r (from its axis, "
                   "negative below it); fits Carroll's exact meridian")
    p.add_argument("--radius", type=float, metavar="R",
                   help="fiber radius in the unit of the other inputs; for --profile it is "
                   "fitted when omitted")
    p.add_argument("--sigma", type=float,
                   help="--profile: measurement error of the points [unit] (default: estimated)")
    p.add_argument("--plot", metavar="PATH", help="--profile: write a figure of the fit")
    p.add_argument("--json", metavar="PATH", help="write the result table as JSON")
    p.set_defaults(func=_cmd_measure)

    p = sub.add_parser("demo", help="the built-in demo: one scene of each kind; table, CSV, figure")
    p.add_argument("--out", default="fiberdrop-demo", metavar="DIR",
                   help="folder for demo.csv and demo.png (default ./fiberdrop-demo)")
    p.set_defaults(func=_cmd_demo)
    return parser


def _values(text):
    """A list of numbers from "1,2,5" and inclusive ranges "10:80:10" (mixed: "10:30:10,45")."""
    out = []
    for item in text.split(","):
        parts = item.strip().split(":")
        try:
            nums = [float(p) for p in parts]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{item.strip()!r} is not a number or a:b:step")
        if not all(math.isfinite(x) for x in nums):
            raise argparse.ArgumentTypeError(f"{item.strip()!r}: values must be finite")
        if len(nums) == 1:
            out.append(nums[0])
            continue
        if len(nums) != 3:
            raise argparse.ArgumentTypeError(f"{item.strip()!r}: a range is start:stop:step")
        start, stop, step = nums
        if not step > 0 or stop < start:
            raise argparse.ArgumentTypeError(f"{item.strip()!r}: a range needs step > 0 and "
                                             f"stop >= start")
        count = math.floor((stop - start) / step + 1e-9) + 1  # stop included up to rounding
        if count > MAX_VALUES:
            raise argparse.ArgumentTypeError(f"{item.strip()!r} expands to {count} values, "
                                             f"more than {MAX_VALUES}")
        out.extend(float(f"{start + i * step:.12g}") for i in range(count))
    return out


def _add_sweep_parsers(sub):
    p = sub.add_parser("sweep", help="run a task over a grid, stored and resumable",
                       description="Run a task at every combination of the values given, "
                       "storing each point in a SQLite file as it finishes. Rerunning the same "
                       "command skips what is stored; failed points rerun with --retry-failed. "
                       "Value lists: 1,2,5 or inclusive ranges start:stop:step (10:80:10).")
    tasks = p.add_subparsers(dest="task", required=True, parser_class=_Parser)
    common = _Parser(add_help=False)
    common.add_argument("--store", required=True, metavar="PATH", help="the sweep store (SQLite)")
    where = common.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="local worker processes (default: the CPUs available)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on a Dask cluster: its scheduler's address "
                       "(needs pip install \"fiberdrop[cluster]\")")
    common.add_argument("--retry-failed", action="store_true",
                        help="rerun the points stored as failed")
    common.add_argument("--no-progress", action="store_true", help="no progress bar")

    t = tasks.add_parser("detach", parents=[common], help="detachment volume V_R,critical",
                         description="clam3d.detachment_volume at each (contact angle, Bond).")
    t.add_argument("--contact-angle", type=_values, required=True, metavar="DEG")
    t.add_argument("--bond", type=_values, required=True, metavar="BO")
    t.add_argument("--tolerance", type=float, default=0.01,
                   help="relative tolerance of each located volume (0.01)")
    t.add_argument("--max-time", type=float, metavar="S", help="wall-time budget per point [s]")
    t.set_defaults(grid=("contact_angle", "bond"),
                   fixed=("tolerance", "max_time"))

    t = tasks.add_parser("barrel", parents=[common], help="Carroll's closed-form barrel, Bo = 0")
    t.add_argument("--volume", type=_values, required=True, metavar="V_R")
    t.add_argument("--contact-angle", type=_values, required=True, metavar="DEG")
    t.set_defaults(grid=("volume", "contact_angle"), fixed=())

    t = tasks.add_parser("solve", parents=[common], help="clam3d.solve on each scene")
    t.add_argument("--volume", type=_values, required=True, metavar="V_R")
    t.add_argument("--contact-angle", type=_values, required=True, metavar="DEG")
    t.add_argument("--bond", type=_values, default=[0.0], metavar="BO")
    t.add_argument("--shape", choices=("auto", "barrel", "clamshell"), default="barrel")
    t.add_argument("--method", default="auto",
                   choices=("auto", "closed_form", "vertical_shooting", "mesh"))
    t.add_argument("--edge-length", type=float, metavar="H", help="mesh edge length [r]")
    t.add_argument("--max-time", type=float, metavar="S", help="wall-time budget per point [s]")
    t.set_defaults(grid=("volume", "contact_angle", "bond"),
                   fixed=("shape", "method", "edge_length", "max_time"))

    t = tasks.add_parser("sleep", parents=[common], help="machinery test: wait, no physics")
    t.add_argument("--index", type=_values, required=True, metavar="I")
    t.add_argument("--seconds", type=float, default=0.1, help="wait per point [s] (0.1)")
    t.set_defaults(grid=("index",), fixed=("seconds",))
    p.set_defaults(func=_cmd_sweep)


def _dask_client(address):
    try:
        from distributed import Client
    except ImportError:
        raise ValueError("--scheduler needs dask distributed: pip install "
                         "\"fiberdrop[cluster]\"") from None
    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise ValueError(f"--scheduler: cannot reach {address!r} ({exc})") from None


def _cmd_sweep(args):
    from itertools import product

    from .sweep import SweepInterrupted, sweep

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    fixed = {name: getattr(args, name) for name in args.fixed}
    points = [{**dict(zip(args.grid, combo)), **fixed}
              for combo in product(*(getattr(args, name) for name in args.grid))]
    client = _dask_client(args.scheduler) if args.scheduler else None
    try:
        summary = sweep(args.task, points, store=args.store, executor=client,
                        workers=args.workers, progress=not args.no_progress,
                        retry_failed=args.retry_failed)
    except NotImplementedError as exc:
        print(f"fiberdrop: not supported: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SweepInterrupted as exc:
        _print_summary(exc.summary)
        print("fiberdrop: interrupted; rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if client is not None:
            client.close()
    _print_summary(summary)
    return EXIT_OK if summary.ok == summary.requested else EXIT_NOT_CONVERGED


def _print_summary(s):
    print(f"{s.task}: {s.ok} ok, {s.failed} failed, {s.requested - s.ok - s.failed} not stored "
          f"of {s.requested} points; this run stored {s.stored} ({s.skipped} were stored "
          f"already) in {s.wall_time:.1f} s -> {s.store}")
    if s.message:
        print(f"note: {s.message}")


def _cmd_report(args):
    from .reporting import write_report

    if not 0.0 < args.level < 1.0:
        raise ValueError(f"--level must be in (0, 1), got {args.level}")
    paths = write_report(args.store, args.out, level=args.level)
    for path in paths:
        print(f"wrote {path}")
    return EXIT_OK


def _scene_from_args(args):
    from clam3d import Scene

    t = math.radians(args.tilt)
    if not 0.0 <= args.tilt <= 90.0:
        raise ValueError(f"tilt must be in [0, 90] degrees from horizontal, got {args.tilt}")
    hyst = dict(advancing_angle=args.advancing, receding_angle=args.receding)
    if args.si:
        r = args.radius
        if not r > 0:
            raise ValueError(f"radius must be > 0 [m], got {r}")
        return Scene.from_si(r, args.volume * r**3, args.contact_angle,
                             surface_tension=args.surface_tension, density=args.density,
                             gravity=args.gravity, tilt=args.tilt, shape=args.shape, **hyst)
    gravity = (0.0 if args.tilt == 0.0 else -math.sin(t), 0.0,
               0.0 if args.tilt == 90.0 else -math.cos(t))
    return Scene(args.volume, args.contact_angle, bond=args.bond, gravity=gravity,
                 shape=args.shape, **hyst)


class _Progress:
    """A one-line progress display on a terminal, for solves longer than about a second."""

    DELAY = 1.0

    def __init__(self, stream=sys.stderr):
        self.stream = stream
        self.active = stream.isatty()
        self.start = time.perf_counter()
        self.shown = False

    def __call__(self, stage, mesh, residual):
        elapsed = time.perf_counter() - self.start
        if not self.active or elapsed < self.DELAY:
            return
        res = "" if not math.isfinite(residual) else f"residual {residual:.2e}"
        self.stream.write(f"\r  {elapsed:6.1f} s  {stage:<10} {len(mesh.faces):>7d} triangles"
                          f"  {res:<20}")
        self.stream.flush()
        self.shown = True

    def close(self):
        if self.shown:
            self.stream.write("\r" + " " * 70 + "\r")
            self.stream.flush()


def _cmd_solve(args):
    import clam3d

    from . import report

    scene = _scene_from_args(args)
    choice = clam3d.choose(scene)
    options = {}
    if args.accuracy is not None:
        options["accuracy"] = args.accuracy
    if args.edge_length is not None:
        options["edge_length"] = args.edge_length
    if args.max_time is not None:
        if not args.max_time > 0:
            raise ValueError(f"max-time must be > 0 seconds, got {args.max_time}")
        options["max_time"] = args.max_time
    progress = _Progress()
    if choice.method in ("mesh", "compare") or args.method == "mesh":
        options["callback"] = progress
    try:
        eq = clam3d.solve(scene, method=args.method, **options)
    except NotImplementedError as exc:
        print(f"fiberdrop: not supported: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        progress.close()
    print(f"method:  {eq.method}")
    print(f"reason:  {eq.reason}")
    print(f"effects: {', '.join(eq.effects)}")
    if eq.method == "slides":
        print("answer:  the drop slides: no static state exists")
        if eq.sliding_volume is not None:
            print(f"sliding volume V_R = {eq.sliding_volume:.6g}")
    else:
        frame = eq.to_frame()
        print(report.format_table(frame))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(eq.to_dict(), fh, indent=1)
    if args.mesh:
        from clam3d.export import write_mesh
        from clam3d.plot import surface

        v, f = surface(eq)
        if v is None:
            raise ValueError("--mesh: this result has no surface (the drop slides)")
        write_mesh(args.mesh, v, f)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        clam3d.plot(eq).savefig(args.plot, dpi=110)
    if not eq.converged:
        print(f"fiberdrop: the solve did not converge (residual {eq.residual:.3g}): {eq.reason}",
              file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_OK


def _cmd_demo(args):
    from .demo import run_demo

    t0 = time.perf_counter()
    frame = run_demo(args.out, progress=lambda label: print(f"  solving: {label}", file=sys.stderr))
    shown = frame.drop(columns=["reason"])
    with np.errstate(all="ignore"):
        print(shown.to_string(index=False, float_format=lambda v: f"{v:.6g}"))
    print(f"\nwrote {args.out}/demo.csv and {args.out}/demo.png "
          f"({time.perf_counter() - t0:.1f} s)")
    failed = frame["converged"].eq(False).any()
    return EXIT_NOT_CONVERGED if failed else EXIT_OK


def _cmd_measure(args):
    import barrel

    from . import measure, report

    if args.profile is None:
        for name in ("sigma", "plot"):
            if getattr(args, name) is not None:
                raise ValueError(f"--{name} needs --profile")
        b = measure.from_measurements(args.length, args.thickness, args.volume, args.radius)
        frame = measure.measurement_frame(b, args.radius)
        print("Carroll's inverse problem: the exact barrel (Bo = 0) with these dimensions")
        print(report.format_table(frame))
        status = EXIT_OK
    else:
        given = [k for k in ("length", "thickness", "volume") if getattr(args, k) is not None]
        if given:
            raise ValueError(f"--profile takes no --{given[0]}")
        z, r = measure.read_outline(args.profile)
        fit = barrel.fit_profile(z, r, fiber_radius=args.radius, sigma=args.sigma)
        frame = measure.fit_frame(fit)
        print(f"Carroll's exact meridian fitted to {z.size} outline points")
        print(report.format_table(frame))
        print(f"verdict: {fit.reason}")
        if args.plot:
            measure.fit_figure(fit, z, r).savefig(args.plot, dpi=110)
        status = EXIT_OK if fit.is_barrel else EXIT_NOT_CONVERGED
    if args.json:
        frame.iloc[0].to_json(args.json, indent=1)
    return status


def _cmd_barrel(args):
    # imported here so that `fiberdrop sweep` and its worker processes start light
    import pandas as pd

    import barrel

    from . import report

    theta = np.asarray(args.contact_angle, dtype=float)
    if args.apex is not None:
        grid_n, grid_t = np.meshgrid(np.asarray(args.apex, dtype=float), theta, indexing="ij")
        b = barrel.from_apex(grid_n.ravel(), grid_t.ravel())
    else:
        vol = np.asarray(args.volume if args.volume is not None else [37.8], dtype=float)
        grid_v, grid_t = np.meshgrid(vol, theta, indexing="ij")
        b = barrel.from_volume(grid_v.ravel(), grid_t.ravel())
    frame = report.barrel_frame(b)
    if args.stability:
        extra = report.stability_frame(np.ravel(b.volume), np.ravel(b.contact_angle))
        frame = pd.concat([frame, extra], axis=1)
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
