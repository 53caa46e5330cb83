"""Throughput of the exact barrel against the elliptic-integral primitives it replaces.

    python benchmarks/bench_barrel.py [--repeat 5]

``barrel.from_apex`` on 1e6 points and ``barrel.from_volume`` on 1e5 points, each timed
round-robin with one pass of ``scipy.special.ellipkinc`` plus ``ellipeinc`` over the same
barrels (the cost of Carroll's formulas evaluated the textbook way). The ratio is the median
over repeats of each time over the pass time of the same repeat, so the load of a shared
machine largely cancels. Then where the time goes: for ``from_apex`` the geometry, Carlson's
R_F and R_D, the volume integral and the rest (validation, assembly), and what reading the
lazily computed ``projected_area`` adds; for ``from_volume`` the first guess, the volume
evaluations per point, and the assembly.
"""

import argparse
import os
import sys
import time

import numpy as np
from scipy.special import ellipeinc, ellipkinc

# the checkout's packages, not an installed copy, when run as a script
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import barrel  # noqa: E402
from barrel import _volume_root, elliptic  # noqa: E402


def round_robin(fns, repeat, rest=None):
    """{name: (median time [s], median of time / first fn's time)}, timed in turn each repeat.

    ``rest`` = (name, total, parts) adds ``name``: total's time less the parts', per repeat.
    """
    for fn in fns.values():
        fn()  # warm caches, build the guess table, page in the arrays
    times = {name: [] for name in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    times = {name: np.array(t) for name, t in times.items()}
    if rest is not None:
        name, total, parts = rest
        times[name] = times[total] - sum(times[p] for p in parts)
    base = next(iter(times.values()))
    return {name: (float(np.median(t)), float(np.median(t / base))) for name, t in times.items()}


def primitive_pass(n, theta_deg):
    """ellipkinc + ellipeinc at Carroll's (phi_1, k^2) for these barrels."""
    g = elliptic._geometry(n - 1.0, np.deg2rad(theta_deg))
    phi1, m = g["phi1"], g["m"]
    return lambda: (ellipkinc(phi1, m), ellipeinc(phi1, m))


def apex_rows(repeat, rng):
    n = 10.0 ** rng.uniform(np.log10(1.001), 3.0, 10**6)
    theta = rng.uniform(1.0, 179.0, n.size)
    eps, th = n - 1.0, np.deg2rad(theta)
    g = elliptic._geometry(eps, th)
    F, J1 = elliptic._integrals(g)
    b = barrel.from_apex(n, theta)
    parts = ("  geometry", "  Carlson R_F, R_D", "  volume integral")
    res = round_robin({
        "primitive": primitive_pass(n, theta),
        "from_apex": lambda: barrel.from_apex(n, theta),
        "  geometry": lambda: elliptic._geometry(eps, th),
        "  Carlson R_F, R_D": lambda: elliptic._integrals(g),
        "  volume integral": lambda: elliptic._volume_integral(g, F, J1),
        "projected_area, when read": lambda: type(b).projected_area.func(b),
    }, repeat, rest=("  rest (checks, assembly)", "from_apex", parts))
    order = ["from_apex", *parts, "  rest (checks, assembly)", "projected_area, when read"]
    return n.size, res["primitive"][0], [(k, *res[k]) for k in order]


def volume_rows(repeat, rng):
    vol = 10.0 ** rng.uniform(-6.0, 9.0, 10**5)
    theta_deg = rng.uniform(0.0, 179.99, vol.size)
    theta = np.deg2rad(theta_deg)
    b = barrel.from_volume(vol, theta_deg)
    evaluate = elliptic._volume_and_slope
    res = round_robin({
        "primitive": primitive_pass(b.n, theta_deg),
        "from_volume": lambda: barrel.from_volume(vol, theta_deg),
        "  first guess": lambda: _volume_root.first_guess(np.log(vol), theta, evaluate),
        "  root finder": lambda: _volume_root.solve_thickness(vol, theta, evaluate),
    }, repeat, rest=("  rest (checks, assembly)", "from_volume", ("  root finder",)))
    order = ["from_volume", "  first guess", "  root finder", "  rest (checks, assembly)"]

    count = []

    def counting(eps, th, slope):
        count.append((eps.size, slope))
        return evaluate(eps, th, slope)

    _volume_root.guess_table(counting)  # its own table: count the solve's evaluations only
    count.clear()
    _volume_root.solve_thickness(vol, theta, counting)
    per_point = sum(size for size, _ in count) / vol.size
    with_slope = sum(size for size, slope in count if slope) / vol.size
    return vol.size, res["primitive"][0], [(k, *res[k]) for k in order], per_point, with_slope


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(2026)
    print(f"exact barrel throughput (median of {args.repeat} runs; load average "
          f"{os.getloadavg()[0]:.2f} at start)")
    print("ratio = time / one pass of scipy.special.ellipkinc + ellipeinc over the same "
          "barrels, median of per-run ratios")
    apex = apex_rows(args.repeat, rng)
    vol = volume_rows(args.repeat, rng)
    for size, prim, rows in (apex, vol[:3]):
        print(f"\n{'':<28} {'points':>8} {'time [s]':>9} {'evals/s':>10} {'ratio':>6}")
        print(f"{'ellipkinc + ellipeinc':<28} {size:>8.0e} {prim:>9.3f} {size / prim:>10.3g} "
              f"{1.0:>6.2f}")
        for name, t, r in rows:
            rate = f"{size / t:>10.3g}" if not name.startswith(" ") else f"{'':>10}"
            print(f"{name:<28} {size:>8.0e} {t:>9.3f} {rate} {r:>6.2f}")
    print(f"\nfrom_volume: {vol[3]:.2f} volume evaluations per point, {vol[4]:.2f} with the "
          f"slope; the root finder's time includes the first guess")


if __name__ == "__main__":
    main()
