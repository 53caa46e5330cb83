"""Worst relative error of the exact barrel against the 40-digit mpmath reference.

    python benchmarks/accuracy_barrel.py

Prints the table of README.md's "Exact barrels" section (takes about a minute).
"""

import os
import sys

import numpy as np

# the checkout's packages, not an installed copy, when run as a script; and the reference
here = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(here, ".."), os.path.join(here, "..", "tests")]
import barrel  # noqa: E402
from reference import barrel_reference  # noqa: E402

QUANTITIES = ("length", "volume", "area_lv", "area_sl", "energy", "projected_area")


def worst(eps_values, angles):
    err = 0.0
    for eps in eps_values:
        for theta in angles:
            b = barrel.from_thickness(eps, theta)
            ref = barrel_reference(eps, theta)
            for q in QUANTITIES:
                err = max(err, abs(getattr(b, q) / float(ref[q]) - 1.0))
    return err


def main():
    rows = [
        ("n in [1.001, 1e3], theta in [1, 179] deg",
         worst(np.logspace(-3, np.log10(999.0), 15), np.linspace(1.0, 179.0, 15))),
        ("n - 1 in [1e-8, 1e-3]",
         worst(np.logspace(-8, -3, 6), [0.0, 0.5, 1.0, 10.0, 60.0, 90.0, 120.0, 179.0, 179.99])),
        ("n in [1e3, 1e6]",
         worst(np.logspace(3, 6, 4), [0.0, 0.5, 1.0, 30.0, 90.0, 150.0, 179.0, 179.99])),
        ("theta in [0, 1] and [179, 179.99] deg",
         worst(np.logspace(-3, 3, 7), [0.0, 1e-3, 0.5, 1.0, 179.0, 179.5, 179.99])),
    ]
    vol = np.logspace(-6, 9, 61)[:, None]
    theta = np.concatenate([[0.0, 1e-3, 0.5], np.linspace(1, 179, 15), [179.9, 179.99]])[None, :]
    rt = float(np.abs(barrel.from_volume(vol, theta).volume / vol - 1.0).max())
    print(f"{'range':<42} worst relative error")
    for name, e in rows:
        print(f"{name:<42} {e:.1e}")
    print(f"{'from_volume round trip, V_R in [1e-6, 1e9]':<42} {rt:.1e}")


if __name__ == "__main__":
    main()
