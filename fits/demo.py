"""The demo: one scene of each kind the toolkit answers, on built-in defaults.

``run_demo(outdir)`` solves an exact barrel, the seed paper's validation clamshell, a pendant
clamshell under gravity, and a drop on a vertical fiber held by hysteresis and one that
slides; it returns the summary table and writes ``demo.csv`` and ``demo.png``.
"""

import os
import time

import pandas as pd

import clam3d
from clam3d import Scene

from . import report

#: Water on a 0.4 mm fiber has Bo = 0.0218 (the seed's Fig. 4 caption).
PENDANT_BOND = 0.0218


def demo_scenes():
    """(label, scene, solve options) of the demo, reduced units."""
    vertical = (-1.0, 0.0, 0.0)
    return [
        ("exact barrel", Scene(37.8, 30.0), {}),
        ("validation clamshell (seed, McHale)", Scene(37.8, 30.0, shape="clamshell"), {}),
        ("pendant clamshell, Bo = 0.0218", Scene(200.0, 30.0, bond=PENDANT_BOND,
                                                  shape="clamshell"), {}),
        ("vertical fiber, held by hysteresis", Scene(100.0, 30.0, bond=0.01, gravity=vertical,
                                                     advancing_angle=40.0, receding_angle=20.0),
         {}),
        ("vertical fiber, slides", Scene(150.0, 30.0, bond=0.01, gravity=vertical,
                                         advancing_angle=40.0, receding_angle=20.0), {}),
    ]


def run_demo(outdir=".", progress=None):
    """Solve the demo scenes; write demo.csv and demo.png into ``outdir``.

    Returns
    -------
    pandas.DataFrame
        One row per scene: label, method, morphology, energy, pressure, wetted length,
        thickness, projected area, converged, wall time, reason.
    """
    os.makedirs(outdir, exist_ok=True)
    rows, results = [], []
    t0 = time.perf_counter()
    for label, scene, options in demo_scenes():
        if progress is not None:
            progress(label)
        try:
            eq = clam3d.solve(scene, **options)
        except NotImplementedError as exc:
            rows.append({"case": label, "method": "unsupported", "reason": str(exc)})
            continue
        results.append((label, eq))
        rows.append(report.summary_row(label, eq))
    frame = pd.DataFrame(rows)
    frame.to_csv(os.path.join(outdir, "demo.csv"), index=False)
    fig = report.gallery(results)
    fig.savefig(os.path.join(outdir, "demo.png"), dpi=110)
    frame.attrs["wall_time"] = time.perf_counter() - t0
    return frame
