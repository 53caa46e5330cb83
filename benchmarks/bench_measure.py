"""From a photograph to a contact angle: the figures of README.md's section of that name.

    python benchmarks/bench_measure.py [--repeat 5] [--cases 100] [--silhouettes]

Prints (markdown tables):

1. throughput of ``barrel.from_dimensions`` (and its volume siblings), median of repeats;
2. the round trip theta 1..89 deg, V_R 2..1e5 -> (length, thickness) -> theta, V_R, against the
   condition number ``barrel.sensitivity`` reports;
3. the sensitivity table: how far a 1 % error in the length or the thickness moves theta;
4. profile fitting on synthetic outlines (the exact barrel, 200 points, Gaussian noise of 0.5 %
   of the fiber radius, 5 % outliers): coverage of the 95 % interval, its width, the error of
   ``barrel.fit_profile`` against the polynomial method on the same outlines, time per fit;
5. with ``--batches B``: the coverage in B further batches (about 5 s per 100 outlines);
6. with ``--calibration FITS``: repeated fits of five barrels, their spread against the
   reported standard error;
7. with ``--silhouettes``: side views of clam3d drops (a Bo = 0 mesh barrel, sagging barrels,
   the validation clamshell) and whether the fit flags them (about a minute).
"""

import argparse
import os
import sys
import time

import numpy as np

import barrel

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
from outlines import barrel_outline, mesh_silhouette  # noqa: E402

EPS = np.finfo(float).eps
#: The polynomial method's settings, chosen as the best of a small grid on these outlines
#: (degree 2 and 3, windows 0.1 to 0.5 of the drop's height, with and without clipping).
POLY = dict(degree=2, window=0.2, clip=3.0)


def median_time(fn, repeat):
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def throughput(repeat):
    rng = np.random.default_rng(2026)
    print("## throughput (median of %d)\n" % repeat)
    print("| function | points | time [s] | evaluations/s |")
    print("|---|---|---|---|")
    for name, size in (("from_dimensions", 10**5), ("from_thickness_and_volume", 10**5),
                       ("from_length_and_volume", 10**4)):
        vol = 10.0 ** rng.uniform(np.log10(2.0), 5.0, size)
        theta = rng.uniform(1.0, 89.0, size)
        b = barrel.from_volume(vol, theta)
        call = {
            "from_dimensions": lambda: barrel.from_dimensions(b.length, b.thickness),
            "from_thickness_and_volume": lambda: barrel.from_thickness_and_volume(b.thickness,
                                                                                  vol),
            "from_length_and_volume": lambda: barrel.from_length_and_volume(b.length, vol),
        }[name]
        t = median_time(call, repeat)
        print(f"| `{name}` | {size:.0e} | {t:.3f} | {size / t:.3g} |")
    b = barrel.from_volume(37.8, 30.0)
    t = median_time(lambda: barrel.from_dimensions(b.length, b.thickness), 20 * repeat)
    print(f"| `from_dimensions`, one scalar | 1 | {t:.4f} | {1 / t:.3g} |\n")


def round_trip():
    theta, vol = np.meshgrid(np.linspace(1.0, 89.0, 45), np.logspace(np.log10(2.0), 5.0, 30),
                             indexing="ij")
    b = barrel.from_volume(vol, theta)
    back = barrel.from_dimensions(b.length, b.thickness)
    err = np.abs(back.contact_angle / theta - 1.0)
    err_v = np.abs(back.volume / vol - 1.0)
    kappa = barrel.sensitivity(vol, theta).condition
    tv = barrel.from_thickness_and_volume(b.thickness, vol)
    lv = barrel.from_length_and_volume(b.length, vol)
    print("## round trip: from_volume -> (length, thickness) -> from_dimensions\n")
    print(f"{theta.size} barrels, theta 1..89 deg x V_R 2..1e5; kappa = "
          "|d ln theta / d ln L| + |d ln theta / d ln t| from barrel.sensitivity\n")
    print("| kappa | barrels | worst theta error (rel.) | worst error / (kappa eps) "
          "| worst V_R error (rel.) |")
    print("|---|---|---|---|---|")
    edges = [1.0, 10.0, 100.0, 1e3, 1e4]
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (kappa >= lo) & (kappa < hi)
        if sel.any():
            ratio = (err[sel] / (kappa[sel] * EPS)).max()
            print(f"| {lo:g} - {hi:g} | {sel.sum()} | {err[sel].max():.1e} | {ratio:.1f} "
                  f"| {err_v[sel].max():.1e} |")
    worst = np.unravel_index(np.argmax(kappa), kappa.shape)
    print(f"\nlargest kappa {kappa.max():.0f} at theta {theta[worst]:g} deg, V_R "
          f"{vol[worst]:.3g}; cases above 1e-10: {(err > 1e-10).sum()}")
    print(f"(thickness, volume) -> theta: worst {np.abs(tv.contact_angle / theta - 1).max():.1e};"
          f" (length, volume) -> theta: worst {np.abs(lv.contact_angle / theta - 1).max():.1e}\n")


def sensitivity_table():
    angles = [2.0, 5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 75.0, 89.0]
    volumes = [10.0, 100.0, 1e3, 1e4, 1e5]
    print("## sensitivity: |theta change| [deg] per 1 % error in length / in thickness\n")
    print("| theta [deg] | " + " | ".join(f"V_R = {v:g}" for v in volumes) + " |")
    print("|---|" + "---|" * len(volumes))
    for theta in angles:
        cells = []
        for vol in volumes:
            s = barrel.sensitivity(vol, theta)
            b = barrel.from_volume(vol, theta)
            longer = barrel.from_dimensions(b.length * 1.01, b.thickness, errors="nan")
            mark = " *" if np.isnan(longer.contact_angle) else ""
            cells.append(f"{0.01 * abs(s.dtheta_dlength):.2g} / "
                         f"{0.01 * abs(s.dtheta_dthickness):.2g}{mark}")
        print(f"| {theta:g} | " + " | ".join(cells) + " |")
    print("\n`*`: a 1 % longer length belongs to no barrel of that thickness (beyond theta = 0)."
          "\n")


def coverage_batches(batches, cases):
    """Hits of the 95 % interval in further independent batches of ``cases`` outlines."""
    hits = []
    for seed in range(100, 100 + batches):
        rng = np.random.default_rng(seed)
        count = 0
        for _ in range(cases):
            theta, vol = rng.uniform(5.0, 85.0), 10.0 ** rng.uniform(1.0, 4.0)
            z, r = barrel_outline(barrel.from_volume(vol, theta), rng=rng)
            lo, hi = barrel.fit_profile(z, r, fiber_radius=1.0).interval("contact_angle")
            count += lo <= theta <= hi
        hits.append(int(count))
    total = sum(hits) / (batches * cases)
    se = np.sqrt(total * (1 - total) / (batches * cases))
    print(f"{batches} more batches of {cases} (seeds 100..{99 + batches}): hits {hits}; "
          f"pooled coverage {100 * total:.1f} +- {100 * se:.1f} %; batches with at least "
          f"{int(np.ceil(0.93 * cases))}: {sum(h >= 0.93 * cases for h in hits)} / {batches}\n")


def calibration(fits):
    """Spread of repeated fits of one barrel against the standard error they report."""
    print(f"## calibration: {fits} noisy outlines of each barrel, std of the fitted theta / "
          "mean reported se\n")
    print("| V_R | theta [deg] | std of theta [deg] | mean se [deg] | ratio | bias / std |")
    print("|---|---|---|---|---|---|")
    for seed, (vol, theta) in enumerate([(100.0, 50.0), (15.0, 20.0), (12.0, 80.0),
                                         (3000.0, 60.0), (5000.0, 10.0)]):
        rng = np.random.default_rng(1000 + seed)
        b = barrel.from_volume(vol, theta)
        est = np.empty((fits, 2))
        for k in range(fits):
            fit = barrel.fit_profile(*barrel_outline(b, rng=rng), fiber_radius=1.0)
            est[k] = fit.contact_angle, fit.contact_angle_se
        std = est[:, 0].std(ddof=1)
        print(f"| {vol:g} | {theta:g} | {std:.4f} | {est[:, 1].mean():.4f} | "
              f"{std / est[:, 1].mean():.3f} | {(est[:, 0].mean() - theta) / std:+.2f} |")
    print(f"\n(the ratio's own standard error is about {100 / np.sqrt(2 * fits):.0f} %)\n")


def profile_fits(cases, repeat):
    rng = np.random.default_rng(15)
    rows = []
    for _ in range(cases):
        theta, vol = rng.uniform(5.0, 85.0), 10.0 ** rng.uniform(1.0, 4.0)
        z, r = barrel_outline(barrel.from_volume(vol, theta), rng=rng)
        fit = barrel.fit_profile(z, r, fiber_radius=1.0)
        lo, hi = fit.interval("contact_angle", 0.95)
        poly = barrel.polynomial_contact_angle(z, r, 1.0, **POLY)
        plain = barrel.polynomial_contact_angle(z, r, 1.0, degree=2, window=0.2)
        rows.append((theta, fit.contact_angle - theta, hi - lo, lo <= theta <= hi,
                     poly - theta, plain - theta, fit.is_barrel, fit.wall_time,
                     fit.volume / vol - 1.0))
    a = np.array(rows, dtype=float)
    hits, width = int(a[:, 3].sum()), a[:, 2]
    print(f"## profile fitting: {cases} synthetic outlines (theta 5..85 deg, V_R 10..1e4, "
          "200 points, noise 0.5 % of R, 5 % outliers)\n")
    print(f"theta within its 95 % interval: {hits} / {cases}; interval width median "
          f"{np.median(width):.3f} deg (10-90 %: {np.percentile(width, 10):.3f} - "
          f"{np.percentile(width, 90):.3f}); flagged as not a barrel: "
          f"{int(cases - a[:, 6].sum())}\n")
    print("| method | median abs. theta error [deg] | RMS [deg] | worst [deg] | no answer |")
    print("|---|---|---|---|---|")
    for label, col in (("`fit_profile` (exact meridian, robust)", 1),
                       (f"polynomial, {POLY} (best of the grid)", 4),
                       ("polynomial, same, no outlier clipping", 5)):
        e = a[:, col]
        ok = np.isfinite(e)
        print(f"| {label} | {np.median(np.abs(e[ok])):.3g} | {np.sqrt(np.mean(e[ok] ** 2)):.3g} "
              f"| {np.abs(e[ok]).max():.3g} | {int((~ok).sum())} |")
    print(f"\n`fit_profile` volume error: median {np.median(np.abs(a[:, 8])):.1e}, worst "
          f"{np.abs(a[:, 8]).max():.1e} (relative)")
    b = barrel.from_volume(300.0, 30.0)
    z, r = barrel_outline(b, rng=np.random.default_rng(5))
    t_one = median_time(lambda: barrel.fit_profile(z, r, fiber_radius=1.0), 10 * repeat)
    print(f"time per fit: median over the {cases} outlines {1e3 * np.median(a[:, 7]):.1f} ms "
          f"(90 %: {1e3 * np.percentile(a[:, 7], 90):.1f} ms); one outline (V_R 300, 30 deg) "
          f"repeated {10 * repeat} times: {1e3 * t_one:.1f} ms\n")

    # the fiber radius as a nuisance parameter, in pixels, with the bare fiber in view
    hits_t = hits_r = 0
    widths = []
    for _ in range(cases):
        theta, vol = rng.uniform(5.0, 85.0), 10.0 ** rng.uniform(1.0, 4.0)
        b = barrel.from_volume(vol, theta)
        z, r = barrel_outline(b, rng=rng)
        zf = np.concatenate([rng.uniform(-0.5 * b.length - 3, -0.5 * b.length, 10),
                             rng.uniform(0.5 * b.length, 0.5 * b.length + 3, 10)])
        rf = np.where(rng.random(20) < 0.5, 1.0, -1.0) + rng.normal(0.0, 0.005, 20)
        fit = barrel.fit_profile(np.concatenate([z, zf]) * 37.0 + 400.0,
                                 np.concatenate([r, rf]) * 37.0)
        lo, hi = fit.interval("contact_angle")
        hits_t += lo <= theta <= hi
        widths.append(hi - lo)
        lo, hi = fit.interval("fiber_radius")
        hits_r += lo <= 37.0 <= hi
    print(f"fiber radius fitted too (pixels, R = 37, 20 more points on the bare fiber): theta "
          f"within its 95 % interval {hits_t} / {cases}, R within its {hits_r} / {cases}; "
          f"theta interval width median {np.median(widths):.3f} deg\n")


def silhouettes():
    import clam3d

    print("## side views of clam3d drops (h = 0.5, noise 0.5 % of R, 200 points)\n")
    print("| drop | mesh | fitted theta [deg] | lack-of-fit p | misfit [R] | upper - lower "
          "[R] | verdict |")
    print("|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    scenes = [("barrel V_R 100, 20 deg, Bo 0", clam3d.Scene(100.0, 20.0)),
              ("barrel V_R 100, 20 deg, Bo 0.001", clam3d.Scene(100.0, 20.0, bond=0.001)),
              ("barrel V_R 100, 20 deg, Bo 0.003", clam3d.Scene(100.0, 20.0, bond=0.003)),
              ("barrel V_R 100, 20 deg, Bo 0.01", clam3d.Scene(100.0, 20.0, bond=0.01)),
              ("barrel V_R 100, 20 deg, Bo 0.05", clam3d.Scene(100.0, 20.0, bond=0.05)),
              ("clamshell V_R 37.8, 30 deg", clam3d.Scene(37.8, 30.0, shape="clamshell"))]
    for label, scene in scenes:
        eq = clam3d.solve(scene, method="mesh", edge_length=0.5)
        state = eq.morphology + ("" if eq.converged else ", not converged")
        z, r = mesh_silhouette(eq.vertices, eq.faces, num=200, noise=0.005, rng=rng)
        fit = barrel.fit_profile(z, r, fiber_radius=1.0)
        verdict = "barrel" if fit.is_barrel else "flagged: not a barrel"
        print(f"| {label} | {state} | {fit.contact_angle:.2f} | {fit.lack_of_fit:.1e} | "
              f"{fit.systematic:.3g} | {fit.side_offset:+.3g} | {verdict} |")
    print()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--cases", type=int, default=100)
    parser.add_argument("--batches", type=int, default=0,
                        help="further batches of --cases outlines for the coverage alone")
    parser.add_argument("--calibration", type=int, default=0, metavar="FITS",
                        help="repeated fits per barrel for the standard-error calibration")
    parser.add_argument("--silhouettes", action="store_true")
    args = parser.parse_args()
    throughput(args.repeat)
    round_trip()
    sensitivity_table()
    profile_fits(args.cases, args.repeat)
    if args.batches:
        coverage_batches(args.batches, args.cases)
    if args.calibration:
        calibration(args.calibration)
    if args.silhouettes:
        silhouettes()


if __name__ == "__main__":
    main()
