"""Accuracy against cost of the Young-Laplace shooting solvers.

Run ``python benchmarks/bench_shooting.py``. Prints, for each ODE tolerance, the worst
relative error of ``barrel.shoot`` against the closed form ``barrel.from_apex`` over
theta in {10, 30, 60, 90, 120, 150, 170} deg and n in {1.05, 1.5, 3, 10, 100} (length,
volume, area_lv, energy, pressure), and the median wall time per solve. Every shot starts
from the pressure 2/n of a sphere of the apex radius, not from the closed form, so the
pressure it finds is an independent check. Then the vertical
fiber with hysteresis (``barrel.vertical_barrel``, advancing 40 deg, receding 20 deg,
V_R = 100): wall time per solve, shots, and the axial force imbalance the shape reached.
"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from barrel.elliptic import from_apex  # noqa: E402
from barrel.shooting import shoot  # noqa: E402
from barrel.vertical import vertical_barrel  # noqa: E402

ANGLES = (10.0, 30.0, 60.0, 90.0, 120.0, 150.0, 170.0)
APEX = (1.05, 1.5, 3.0, 10.0, 100.0)
RTOLS = (1e-4, 1e-6, 1e-8, 1e-10, 1e-12)
QUANTITIES = ("length", "volume", "area_lv", "energy", "pressure")
VERTICAL = dict(volume=100.0, advancing_angle=40.0, receding_angle=20.0)
VERTICAL_BONDS = (0.0, 0.001, 0.01)
VERTICAL_RTOLS = (1e-6, 1e-10)
REPEATS = 7


def shooting_table():
    """Rows (rtol, worst error, worst/rtol, where, median ms, median shots)."""
    rows = []
    for rtol in RTOLS:
        worst, where, times, shots = 0.0, None, [], []
        for theta in ANGLES:
            for n in APEX:
                t0 = time.perf_counter()
                shot = shoot(n, theta, rtol=rtol, pressure_guess=2.0 / n)
                times.append(time.perf_counter() - t0)
                shots.append(shot.iterations)
                exact = from_apex(n, theta)
                for k in QUANTITIES:
                    err = abs(getattr(shot, k) / getattr(exact, k) - 1.0)
                    if err > worst or not shot.converged:
                        worst = err if shot.converged else np.inf
                        where = f"{k} n={n:g} theta={theta:g}"
        rows.append((rtol, worst, worst / rtol, where, 1e3 * np.median(times), np.median(shots)))
    return rows


def vertical_table():
    """Rows (bond, rtol, median ms, shots, top angle, force imbalance, converged)."""
    rows = []
    for bond in VERTICAL_BONDS:
        for rtol in VERTICAL_RTOLS:
            times = []
            for _ in range(REPEATS):
                t0 = time.perf_counter()
                drop = vertical_barrel(bond=bond, rtol=rtol, **VERTICAL)
                times.append(time.perf_counter() - t0)
            rows.append((bond, rtol, 1e3 * np.median(times), drop.iterations, drop.top_angle,
                         drop.force_residual, drop.converged))
    return rows


def main():
    print("barrel.shoot against barrel.from_apex, 35 barrels per row")
    print(f"{'rtol':>8} {'worst rel err':>14} {'/rtol':>7} {'median ms':>10} {'shots':>6}"
          "  worst at")
    for rtol, worst, ratio, where, ms, shots in shooting_table():
        print(f"{rtol:8.0e} {worst:14.3e} {ratio:7.2f} {ms:10.2f} {shots:6.0f}  {where}")
    print()
    print("barrel.vertical_barrel, V_R = 100, advancing 40 deg, receding 20 deg")
    print(f"{'bond':>7} {'rtol':>7} {'median ms':>10} {'shots':>6} {'top deg':>10} "
          f"{'force imbalance':>16} converged")
    for bond, rtol, ms, shots, top, force, ok in vertical_table():
        print(f"{bond:7g} {rtol:7.0e} {ms:10.2f} {shots:6d} {top:10.5f} {force:16.2e} {ok}")


if __name__ == "__main__":
    main()
