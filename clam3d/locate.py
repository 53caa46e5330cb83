"""Bracketing the end of a branch: pure numerics on an evaluation function.

``refine_end`` shrinks a bracket [good, bad] around where a branch ends, from evaluations
that say on which side a parameter value lies (and the lowest eigenvalue there): the secant
method on the lowest eigenvalue for a transversal crossing, bisection for a fold or a
topological change; ``fold_from_eigenvalues`` fits the square-root law of a fold. clam3d.limits
runs them on mesh solves; the tests run them on synthetic branches with known ends.
"""

import math
import time
from dataclasses import dataclass

import numpy as np

#: Default tolerance of a located end, relative to the parameter's value (0.5 %).
DEFAULT_TOLERANCE = 0.005
#: Evaluations of a locator per resolution.
MAX_LOCATE = 24
#: A fold's square-root fit may place it this far (relative) beyond the last state found.
FOLD_REACH = 0.05


@dataclass(frozen=True)
class Bracket:
    """An end bracketed between ``good`` (on the branch) and ``bad`` (past its end).

    Attributes
    ----------
    good, bad : float
        Parameter values either side of the end.
    value : float
        Best estimate of the end: the secant zero of the lowest eigenvalue (a crossing), the
        square-root fit (a fold), else the midpoint; always within [good, bad] widened by one
        bracket width for a fold fit.
    evaluations : int
    lowest_good, lowest_bad : float
        Lowest eigenvalue at the two ends of the bracket (NaN where unknown).
    history : tuple of (value, lowest)
        Every point on the branch side, in order (the fold fit's data).
    """

    good: float
    bad: float
    value: float
    evaluations: int
    lowest_good: float = math.nan
    lowest_bad: float = math.nan
    history: tuple = ()

    @property
    def halfwidth(self):
        """Half the bracket, or half the distance from the good end to a fitted fold beyond
        it, whichever is larger."""
        return 0.5 * max(abs(self.bad - self.good), abs(self.value - self.good))


def refine_end(evaluate, kind, good, bad, *, lowest_good=math.nan, lowest_bad=math.nan,
               history=(), tolerance=DEFAULT_TOLERANCE, max_evaluations=MAX_LOCATE,
               deadline=math.inf):
    """Shrink the bracket of a branch's end.

    Parameters
    ----------
    evaluate : callable
        value -> (side, lowest): side +1 on the branch before its end, -1 past it, 0 for a
        failed evaluation (counted past the end, so the bracket shrinks towards known-good
        points); lowest the lowest eigenvalue there (NaN when unknown).
    kind : str
        "lost stability" (secant on ``lowest``, safeguarded to the bracket's middle 80 %),
        "fold" or "topological change" (bisection).
    good, bad : float
        The initial bracket.
    lowest_good, lowest_bad : float
        Lowest eigenvalues known at the bracket's ends.
    history : sequence of (value, lowest)
        Branch points already known (for the fold's square-root fit).
    tolerance : float
        Stop when |bad - good| <= tolerance |good|.
    max_evaluations : int
    deadline : float
        time.perf_counter() after which no evaluation starts.

    Returns
    -------
    Bracket
    """
    history = list(history)
    count = 0
    secant = kind == "lost stability"
    while abs(bad - good) > tolerance * abs(good) and count < max_evaluations and \
            time.perf_counter() < deadline:
        trial = 0.5 * (good + bad)
        if secant and lowest_good > 0.0 >= lowest_bad:
            lo, hi = sorted((good, bad))
            trial = min(max(good + (bad - good) * lowest_good / (lowest_good - lowest_bad),
                            lo + 0.1 * (hi - lo)), hi - 0.1 * (hi - lo))
        side, lowest = evaluate(trial)
        count += 1
        if side > 0:
            good, lowest_good = trial, lowest
            history.append((trial, lowest))
        else:
            bad = trial
            if side < 0:
                lowest_bad = lowest
    value = 0.5 * (good + bad)
    if secant and lowest_good > 0.0 >= lowest_bad:
        value = good + (bad - good) * lowest_good / (lowest_good - lowest_bad)
    elif kind == "fold":
        fit = fold_from_eigenvalues(history, good, bad)
        if math.isfinite(fit):
            value = fit
    return Bracket(good, bad, value, count, lowest_good, lowest_bad, tuple(history))


def fold_from_eigenvalues(history, good, bad, points=4, reach=None):
    """Where the lowest eigenvalue of a branch goes to zero like sqrt(v* - v): the zero v* of
    a straight line fitted to lambda^2 on the ``points`` states nearest the bracket's good end
    (either side of the fold: states on its unstable side have lambda = -sqrt(...), the same
    square).

    A corrector can give up short of the fold (Newton's basin shrinks like the square root of
    the distance), so the zero may lie past the bracket's bad end; it is accepted on the far
    side of ``good`` within ``reach`` (default FOLD_REACH |good|, at least the bracket's
    width). NaN with fewer than three states, a rising lambda^2, or a zero outside that range.
    """
    pts = sorted(((float(v), float(lam)) for v, lam in history if math.isfinite(lam)),
                 key=lambda p: abs(p[0] - good))[:points]
    if len(pts) < 3:
        return math.nan
    v = np.array([p[0] for p in pts])
    lam2 = np.array([p[1] for p in pts]) ** 2
    slope, offset = np.polyfit(v, lam2, 1)
    toward = math.copysign(1.0, bad - good)
    if slope == 0.0 or slope * toward >= 0.0:
        return math.nan  # lambda^2 does not fall towards the end: no fold in sight
    zero = -offset / slope
    reach = max(abs(bad - good), FOLD_REACH * abs(good)) if reach is None else reach
    return float(zero) if 0.0 <= (zero - good) * toward <= reach else math.nan
