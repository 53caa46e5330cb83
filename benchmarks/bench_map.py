"""What a morphology map costs: solves and wall time per curve and per point, from its store.

    python benchmarks/bench_map.py --store docs/maps/map-bo0.0218.sqlite --bond 0.0218 \
        [--contact-angle 5:85:10] [--run --workers 2 --max-time 900]

With ``--run`` the map is computed first (fits.morphology_map into the store: points already
stored are not run again, so a finished store is only read). Prints, as Markdown tables, per
curve: the points, their solves (calls of the mesh solver; "n/a" for points stored before
solves were counted), the median solves per point, the summed and median worker wall time;
then every point. The elapsed time of the run is the span from the first point's start to
the last one's finish in the store (one uninterrupted run; a resumed one spans its pauses).
The issue's target: theta 5-85 deg in 5-deg steps, three curves, 20 minutes with 2 workers.
"""

import argparse
import math
import os
import sys
from datetime import datetime

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from fits.cli import _values  # noqa: E402
from fits.maps import VOLUMES, map_from_frame, morphology_map, stored_rows  # noqa: E402


def _span(frame):
    start = min(datetime.fromisoformat(t) for t in frame["started"])
    end = max(datetime.fromisoformat(t) for t in frame["finished"])
    return (end - start).total_seconds()


def _solves(value):
    return "n/a" if not math.isfinite(value) else f"{value:.0f}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", required=True)
    parser.add_argument("--bond", type=float, required=True)
    parser.add_argument("--contact-angle", type=_values, default=[5.0 + 10.0 * k for k in range(9)])
    parser.add_argument("--run", action="store_true", help="compute the map first")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--max-time", type=float, default=None)
    args = parser.parse_args()
    if args.run:
        morphology_map(args.bond, args.contact_angle, store=args.store, workers=args.workers,
                       max_time=args.max_time, progress=False)
    frame = stored_rows(args.store, args.bond, args.contact_angle)
    m = map_from_frame(frame, args.bond, args.contact_angle, VOLUMES)
    effort = m.effort_frame()
    print(f"Bo = {args.bond:g}: {len(frame)} points, {len(args.contact_angle)} angles; "
          f"worker time {frame['wall_time'].sum():.0f} s; run span {_span(frame):.0f} s")
    print("\n| curve | points | solves | median solves per point | worker time [s] | "
          "median per point [s] |")
    print("|---|---|---|---|---|---|")
    for _, row in effort.iterrows():
        times = frame.loc[frame["curve"] == row["curve"], "wall_time"]
        print(f"| {row['curve']} | {row['points']} | {_solves(row['solves'])} | "
              f"{_solves(row['median_solves'])} | {row['wall_time']:.0f} | "
              f"{times.median():.0f} |")
    print("\n| theta [deg] | curve | status | solves | wall time [s] |")
    print("|---|---|---|---|---|")
    for (curve, theta), (solves, wall) in sorted(m.effort.items(), key=lambda kv: kv[0][::-1]):
        status = frame.loc[(frame["curve"] == curve) & (frame["contact_angle"] == theta),
                           "status"].iloc[0]
        print(f"| {theta:g} | {curve} | {status} | {_solves(solves)} | {wall:.0f} |")


if __name__ == "__main__":
    main()
