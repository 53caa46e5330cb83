"""Throughput of the exact barrel against the elliptic-integral primitives it replaces.

    python benchmarks/bench_barrel.py [--repeat 5]

Prints evaluations per second (median over repeats) for ``barrel.from_apex`` on 1e6 points
and ``barrel.from_volume`` on 1e5 points, and their ratio to one pass of
``scipy.special.ellipkinc`` plus ``ellipeinc`` over the same points (the cost of Carroll's
formulas evaluated the textbook way).
"""

import argparse
import time

import numpy as np
from scipy.special import ellipeinc, ellipkinc

import barrel
from barrel.elliptic import _geometry


def median_time(fn, repeat):
    fn()  # warm caches and page in the arrays
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def primitive_pass(n, theta_deg):
    """ellipkinc + ellipeinc at Carroll's (phi_1, k^2) for these barrels."""
    g = _geometry(n - 1.0, np.deg2rad(theta_deg))
    phi1 = np.arctan2(np.sqrt(g["s1sq"]), np.sqrt(g["x"]))
    m = g["m"]
    return lambda: (ellipkinc(phi1, m), ellipeinc(phi1, m))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(2026)

    rows = []
    n = 10.0 ** rng.uniform(np.log10(1.001), 3.0, 10**6)
    theta = rng.uniform(1.0, 179.0, n.size)
    t_prim = median_time(primitive_pass(n, theta), args.repeat)
    t_apex = median_time(lambda: barrel.from_apex(n, theta), args.repeat)
    rows.append(("from_apex", n.size, t_apex, t_prim))

    vol = 10.0 ** rng.uniform(-6.0, 9.0, 10**5)
    theta_v = rng.uniform(0.0, 179.99, vol.size)
    b = barrel.from_volume(vol, theta_v)
    t_prim_v = median_time(primitive_pass(b.n, theta_v), args.repeat)
    t_vol = median_time(lambda: barrel.from_volume(vol, theta_v), args.repeat)
    rows.append(("from_volume", vol.size, t_vol, t_prim_v))

    print(f"exact barrel throughput (median of {args.repeat} runs)")
    print(f"{'function':<12} {'points':>8} {'time [s]':>9} {'evals/s':>10} "
          f"{'primitive [s]':>13} {'ratio':>6}")
    for name, size, t, tp in rows:
        print(f"{name:<12} {size:>8.0e} {t:>9.3f} {size / t:>10.3g} {tp:>13.3f} {t / tp:>6.2f}")
    print("primitive = one pass of scipy.special.ellipkinc + ellipeinc over the same points")


if __name__ == "__main__":
    main()
