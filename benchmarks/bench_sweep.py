"""What the sweep machinery costs per point, and what resuming a finished sweep costs.

    python benchmarks/bench_sweep.py [--points 400] [--repeat 3] [--no-dask]

Runs the "sleep" task with zero wait (so only the machinery is timed: submitting, the worker
round trip, one SQLite commit fsynced per point) on a fresh store, then the same call again on
the filled store (every point skipped). Executors: 1 and 2 local worker processes, and a Dask
LocalCluster of 2 single-threaded worker processes when dask is installed. Prints medians
over the repeats; pool or cluster start-up is timed separately.
"""

import argparse
import os
import tempfile
import time

import numpy as np

from fits.sweep import sweep


def one(points, store, **where):
    t0 = time.perf_counter()
    summary = sweep("sleep", points, store=store, progress=False, **where)
    assert summary.ok == len(points), summary
    return time.perf_counter() - t0


def measure(label, points, repeat, **where):
    fresh, again = [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            store = os.path.join(tmp, "bench.sqlite")
            fresh.append(one(points, store, **where))
            again.append(one(points, store, **where))
    t, r = float(np.median(fresh)), float(np.median(again))
    print(f"| {label} | {len(points)} | {t:.2f} | {1e3 * t / len(points):.2f} | {1e3 * r:.0f} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=400)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-dask", action="store_true")
    args = parser.parse_args()
    points = [{"index": i, "seconds": 0.0} for i in range(args.points)]
    print(f"machine load (1-min average) at start: {os.getloadavg()[0]:.2f}")
    print("| executor | points | sweep [s] (incl. pool start) | per point [ms] | "
          "rerun, all skipped [ms] |")
    print("|---|---|---|---|---|")
    for workers in (1, 2):
        measure(f"local processes x {workers}", points, args.repeat, workers=workers)
    if args.no_dask:
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        print("(dask not installed: pip install \"fiberdrop[cluster]\")")
        return
    t0 = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        started = time.perf_counter() - t0
        measure("dask LocalCluster, 2 workers", points, args.repeat, executor=client)
    print(f"(LocalCluster start: {started:.1f} s, not included)")


if __name__ == "__main__":
    main()
