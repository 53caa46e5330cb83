"""What a barrel's branch that stopped short of a heavy drop still shows: its trend.

A drop whose weight is far beyond what a fiber holds (Bo V_R > HEAVY_FACTOR x 4 pi, the
force-balance scale of Lorenceau, Clanet and Quere; clam3d.outcomes) is answered from the
ends of its shapes' branches. The sagging barrel's branch often stops before its end, its
corrector failing on the mesh (README, "Hard cases"), so its end is not located. Two trends
of its last states then say what the barrel does on the way to the scene:

- **The upper film drains** (film_drains). A barrel sagging under gravity thins its film over
  the top of the fiber and its upper contact lines close in as it grows heavier, until the
  surface meets the fiber on top and the barrel becomes a clamshell hanging below it (the
  seed: a barrel turns into a clamshell before it detaches). Measured, V_R 300, theta 30 deg,
  in Bo at h = 0.73: the film 1.83 thick at Bo 0.005, 0.96 at 0.0098, 0.19 at 0.0131, the
  upper contact lines from x = -5.0, 5.2 to -2.1, 2.1; then the corrector fails on the
  receding upper line with the Hessian still positive (lowest eigenvalue 0.020). When the
  film (clam3d.branch.Branch.films) fell on each of the last FILM_STATES states, and by at
  least FILM_DRAINED of its value since the branch's start, the straight line through the
  last FIT_STATES states puts the film's end at value*: an extrapolation at one resolution,
  said as such. The scene counts
  as past it only when it lies FILM_MARGIN times as far beyond the last state as value* does
  (a film draining exponentially, at the last states' relative rate, would be down to
  exp(-FILM_MARGIN) = 5 % of its last thickness there).
- **The barrel stays unstable** (unstable_throughout). At theta >= 90 deg no weightless
  barrel is stable (barrel.rollup_volume); a barrel followed in Bo from a nearly weightless
  drop whose every state is unstable, its lowest eigenvalue lower at the last state than at
  the first, is no place for the drop to rest as far as it was followed (measured at
  theta 150 deg: README, "Outcomes").

The clamshell then decides (clam3d.outcomes): its equilibrium at the scene ("became
clamshell"), or for a heavy drop its branch end (past its located fold the drop falls off,
outcome "no equilibrium"). The draining film is read for any drop, the unstable barrel for
heavy drops only (the caller checks).
"""

import math
from dataclasses import dataclass

import numpy as np

from . import branch as br
from .measure import upper_film
from .meshsolve import gravity_side

#: States the film must have fallen on, one after the other, at the end of the branch.
FILM_STATES = 4
#: Least fraction of the film's thickness lost since the branch's start: 0.19 / 1.83 in the
#: run above, 0.18 / 0.60 for V_R 3000, theta 30 deg, Bo 0.01 in volume from V_R 377
#: (h = 0.8), 2.75 / 6.03 for V_R 3000, theta 5 deg, Bo 0.01 in Bo from 0.0005.
FILM_DRAINED = 0.4
#: States the film's straight line is fitted to.
FIT_STATES = 3
#: How many times farther beyond the last state than the film's extrapolated end the scene
#: must lie.
FILM_MARGIN = 3.0
#: A barrel's lowest eigenvalue below -UNSTABLE_TOL [gamma / r^2] counts as unstable
#: (clam3d.branch.STABILITY_TOL).
UNSTABLE_TOL = 1e-3


@dataclass(frozen=True)
class Trend:
    """What a branch's last states show.

    kind : "film drains" or "unstable"
    text : str, the trend in words with its numbers
    value : float, where the film's end was extrapolated to (NaN for "unstable")
    last : clam3d.Equilibrium, the branch's last state (with its mesh)
    """

    kind: str
    text: str
    value: float
    last: object


def film_drains(scene, branch):
    """A Trend "film drains" when ``branch`` (a barrel's, under gravity across the fiber,
    whose corrector failed) shows its upper film draining away before ``scene``'s value of
    the branch's parameter, else None."""
    if not _stopped_barrel(scene, branch):
        return None
    values, films = list(branch.values), list(branch.films)
    if len(films) != len(values) or len(films) < FILM_STATES or \
            not all(math.isfinite(f) for f in films):
        return None
    last = films[-FILM_STATES:]
    if not all(b < a for a, b in zip(last, last[1:])) or \
            films[-1] > (1.0 - FILM_DRAINED) * films[0]:
        return None
    slope, intercept = np.polyfit(values[-FIT_STATES:], films[-FIT_STATES:], 1)
    if not slope * (values[-1] - values[0]) < 0.0:
        return None
    end = -intercept / slope
    target = br.value_of(scene, branch.parameter)
    reach = end - values[-1]
    if reach == 0.0 or not (target - values[-1]) / reach > FILM_MARGIN:
        return None
    s = br.SYMBOLS[branch.parameter]
    up = -np.asarray(gravity_side(scene), dtype=np.float64)
    (v0, first, _), (v1, final, _) = branch.tail[0], branch.tail[-1]
    _, (a0, a1) = upper_film(first.vertices, first.faces, up)
    _, (b0, b1) = upper_film(final.vertices, final.faces, up)
    text = (f"the barrel's film over the top of the fiber drains as {s} grows ({films[0]:.3g} "
            f"thick at {s} = {values[0]:.6g}, {films[-1]:.3g} at {values[-1]:.6g}; the upper "
            f"contact lines at x = {a0:.3g}, {a1:.3g} at {v0:.6g}, {b0:.3g}, {b1:.3g} at "
            f"{v1:.6g}; h = {branch.sizing.h:.3g}) until the branch stops "
            f"({branch.reason[:160]}); extrapolated on a straight line through its last "
            f"{FIT_STATES} states (one resolution, not located), the film is gone near {s} = "
            f"{end:.6g}, where the barrel turns into a clamshell hanging below the fiber: this "
            f"drop's {s} = {target:.6g} lies more than {FILM_MARGIN:g} times as far beyond the "
            f"last state")
    return Trend("film drains", text, float(end), branch.tail[-1][1])


def unstable_throughout(scene, branch):
    """A Trend "unstable" when every state of ``branch`` (a barrel's in Bo from a nearly
    weightless drop, under gravity across the fiber, whose corrector failed) is unstable and
    its lowest eigenvalue ends lower than it started, else None."""
    if not _stopped_barrel(scene, branch) or branch.parameter != "bond" or \
            len(branch.states) < 2:
        return None
    lowest = [s.eigenvalues[0] if s.eigenvalues else math.nan for s in branch.states]
    if not all(x < -UNSTABLE_TOL for x in lowest) or not lowest[-1] <= lowest[0]:
        return None
    s = br.SYMBOLS[branch.parameter]
    text = (f"the barrel is unstable at every state of its branch ({len(lowest)} states, "
            f"{s} = {branch.values[0]:.6g} to {branch.values[-1]:.6g}, lowest eigenvalue "
            f"{lowest[0]:.3g} to {lowest[-1]:.3g}, h = {branch.sizing.h:.3g}) until the branch "
            f"stops ({branch.reason[:160]}): no barrel to rest in as far as it was followed")
    return Trend("unstable", text, math.nan, branch.tail[-1][1])


def _stopped_barrel(scene, branch):
    # a branch exists only with no gravity along the fiber (clam3d.branch.check_parameter),
    # so Bo > 0 is gravity across it
    return (scene.shape == "barrel" and scene.bond > 0.0 and branch is not None
            and branch.end == "failed" and not br.out_of_budget(branch)
            and len(branch.tail) >= 2)
