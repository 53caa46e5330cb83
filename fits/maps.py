"""Morphology maps: where barrels and clamshells are stable in the (theta, V_R) plane at one Bo.

For each contact angle the map locates (DESIGN.md section 4, the seed's Figs. 3, 5, 6):

- the **barrel limit**: the ends of the volume windows in which a barrel is a stable
  equilibrium (barrel -> clamshell below or above them). At Bo = 0 it is exact: the roll-up
  volume (barrel.rollup_volume), stable above it. With gravity across the fiber the barrel
  sags, and its window comes from the mesh: from a stable barrel the branch is followed down
  and up in volume to its ends (clam3d.limit), each with its kind and uncertainty;
- the **clamshell limit**: the same for the clamshell (clamshell -> barrel when its contact
  line closes round the fiber; a fold at detachment);
- the **equal-energy line**: the volumes where the two shapes' energies are equal, located
  from energies with error bars (a sign change of E_clamshell - E_barrel, bisected in log V
  until the bracket meets the tolerance; where the difference is within the errors the
  energies are refined first). It says which shape is preferred where both are stable, so a
  map searches it only there: the limit points are swept first, and each equal-energy point
  gets the overlap of the two shapes' windows at its angle (input ``within``; none, no
  search: at Bo 0.0218 the barrel is stable at no volume from 25 deg up, and these points
  cost 1456 s of the map's 7858 before).

Every curve may be crossed more than once as V_R grows (re-entrance): a window is searched
from every stable start on a grid of volumes that no earlier window covers (upwards one
stretch of the grid at a time, each from its own start and at its resolution), and the
energy difference is sampled over each band where both shapes are stable. Between the curves, at each volume, the regime is
"barrel only", "clamshell only", "both (barrel preferred)", "both (clamshell preferred)" or
"none" (no stable state: past detachment, or neither shape stable). Where a shape's window
could not be bounded (a failed end, a start that did not converge), the map does not claim
that shape unstable outside its computed windows: there the regime is "barrel; clamshell
undetermined", "clamshell; barrel undetermined" or "undetermined".

The points are tasks of fits.sweep (task "map": one row per contact angle and curve, resumable,
on local processes or a Dask cluster).
"""

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

CURVES = ("barrel limit", "clamshell limit", "equal energy")
REGIMES = ("barrel only", "clamshell only", "both (barrel preferred)",
           "both (clamshell preferred)", "none", "barrel; clamshell undetermined",
           "clamshell; barrel undetermined", "undetermined")
#: Default volume range of a map [-].
VOLUMES = (2.0, 1000.0)
#: Stable starts are looked for on this many log-spaced volumes of the range.
START_GRID = 7
#: The energy difference is sampled on this many log-spaced volumes of the range.
ENERGY_GRID = 7
#: Accuracy of the energies compared near an equal-energy crossing.
ENERGY_ACCURACY = 1e-3
#: Accuracies a crossing is located at in turn, the first ENERGY_ACCURACY, while its
#: uncertainty exceeds the tolerance and the point's budget lasts. At 1e-3 a barrel under
#: gravity often stops at two levels, its error |q_1 - q_0| / 3 ~ 7e-4 E, and that error,
#: not the bracket, is most of a crossing's uncertainty: at theta 30 deg, Bo 0.0044, V_R 59
#: the barrel is 50.4207 +- 0.036 at 1e-3 and 50.384976 +- 2.5e-5 at 3e-4 (three levels,
#: Richardson; 3.2 s against 1.1 s), the clamshell 50.46366 +- 0.0009 at both.
CROSSING_ACCURACIES = (1e-3, 3e-4, 1e-4)
#: Time budget [s] of one solve of the energy search (a finer pass's solves also get no more
#: than what is left of the point's budget), and the least a finer pass starts one with.
SOLVE_TIME = 300.0
MIN_SOLVE_TIME = 5.0
#: Accuracy of the solves that test a start for stability.
START_ACCURACY = 1e-2
#: A barrel under gravity is also started at this multiple of its weightless roll-up volume.
ROLLUP_START = 1.2
#: An interval where both shapes are stable is sampled inset from its ends by this fraction
#: of its log-width (at an end one shape's branch stops: a fold, a loss of stability).
ENERGY_INSET = 0.02


def overlap_windows(a, b):
    """The volumes where a window of ``a`` and one of ``b`` overlap, as disjoint intervals
    [(lo, hi), ...] in order (both lists of (V_lo, V_hi), whose windows may overlap each
    other: two branches of one shape; intervals of zero width are left out)."""
    pieces = sorted((max(a0, b0), min(a1, b1)) for a0, a1 in a for b0, b1 in b
                    if min(a1, b1) > max(a0, b0))
    out = []
    for lo, hi in pieces:
        if out and lo <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], float(hi)))
        else:
            out.append((float(lo), float(hi)))
    return out


def check_within(within, volumes):
    """ValueError unless ``within`` is a list of [lo, hi] with lo < hi inside ``volumes``."""
    lo, hi = volumes
    ok = isinstance(within, (list, tuple)) and all(
        isinstance(w, (list, tuple)) and len(w) == 2 and
        all(isinstance(x, (int, float)) and math.isfinite(x) for x in w) and
        lo * (1 - 1e-9) <= w[0] < w[1] <= hi * (1 + 1e-9) for w in within)
    if not ok:
        raise ValueError(f"within must be a list of [lo, hi] volume intervals with "
                         f"{lo:g} <= lo < hi <= {hi:g}, got {within!r}")


@dataclass(frozen=True)
class Crossing:
    """One point of a map curve.

    Attributes
    ----------
    curve : str
        One of CURVES.
    contact_angle : float [deg]
    volume : float
        V_R of the crossing [-] (NaN for a stated failure).
    uncertainty : float
        Its uncertainty [-].
    kind : str
        How it was located: "lost stability", "fold", "topological change" (clam3d.limit),
        "exact" (the roll-up at Bo = 0), "equal energy", or "failed".
    stable_side : str
        For a limit: "above" or "below", the side on which the shape is stable; for the
        equal-energy line, the shape preferred above it ("barrel" / "clamshell"; "unknown"
        for a failed one).
    reason : str
    """

    curve: str
    contact_angle: float
    volume: float
    uncertainty: float
    kind: str
    stable_side: str
    reason: str = ""

    def to_dict(self):
        return {"curve": self.curve, "contact_angle": self.contact_angle,
                "volume": self.volume, "uncertainty": self.uncertainty, "kind": self.kind,
                "stable_side": self.stable_side, "reason": self.reason}


def _scene(volume, theta, bond, shape):
    import clam3d

    return clam3d.Scene(float(volume), float(theta), bond=float(bond), shape=shape)


def _grid(lo, hi, count):
    return np.exp(np.linspace(math.log(lo), math.log(hi), count))


def _is_stable(volume, theta, bond, shape):
    """Whether the scene's shape converges as itself and is stable (a cheap solve; under
    gravity reached by continuation in Bo when the direct solve stalls, as a sagged barrel's
    does: clam3d.branch.start_state)."""
    from clam3d.branch import start_state

    eq = start_state(_scene(volume, theta, bond, shape), accuracy=START_ACCURACY,
                     max_time=120.0)
    return eq.converged and eq.stable is True and eq.morphology == shape


def shape_windows(shape, bond, theta, volumes=VOLUMES, tolerance=0.02, max_time=1800.0):
    """The ends of the volume windows in which ``shape`` is stable, within ``volumes``.

    Returns
    -------
    crossings : list of Crossing
        Each window's ends inside the range (a window reaching past the range has no end
        there), ordered by volume.
    windows : list of (float, float)
        The windows [V_lo, V_hi] (the range's bounds where they reach past it). Where an end
        failed, the window reaches only as far as its branch converged: stability beyond is
        not claimed.
    note : str
        What was found, in words.
    """
    import barrel

    curve = f"{shape} limit"
    lo, hi = volumes
    if shape == "barrel" and bond == 0.0:
        try:
            v = barrel.rollup_volume(theta)
        except ValueError as exc:
            return [], [], f"no stable barrel at any volume: {exc}"
        if v >= hi:
            return [], [], f"the barrel is stable only above V_R = {v:.6g}, past the range"
        crossing = Crossing(curve, theta, v, 1e-10 * v, "exact", "above",
                            "the barrel's roll-up (barrel.rollup_volume)")
        return ([crossing] if v > lo else []), [(max(lo, v), hi)], "exact at Bo = 0"
    t0 = time.perf_counter()

    def left():
        return max(60.0, max_time - (time.perf_counter() - t0))

    starts = _starts(shape, theta, lo, hi)
    crossings, windows, tried, lower = [], [], [], []
    for i, start in enumerate(starts):
        if any(a <= start <= b for a, b in windows) or time.perf_counter() - t0 > max_time:
            continue
        tried.append(start)
        if not _is_stable(start, theta, bond, shape):
            continue
        n = len(crossings)
        bottom = _window_end(shape, bond, theta, start, -1, lo, tolerance, left(), crossings)
        lower.append((len(crossings) > n and math.isfinite(crossings[n].volume), start))
        top = _climb(shape, bond, theta, starts, i, hi, tolerance, left, crossings, tried)
        windows.append((bottom, top))
    windows, overruled = _overrule(windows, lower)
    note = (f"stable windows {[(round(a, 4), round(b, 4)) for a, b in windows]} from starts "
            f"{[round(s, 3) for s in tried]}" if windows else
            f"no stable {shape} among the starts V_R = {[round(s, 3) for s in tried]}")
    note += overruled
    return sorted(crossings, key=lambda c: (math.isnan(c.volume), c.volume)), windows, note


def _overrule(windows, lower):
    """Windows reconciled with the lower ends located above their own starts.

    A window's start is tested at START_ACCURACY and its branch followed at the start's
    resolution; clam3d.limit locates the end again on finer meshes. When the located lower
    end lies above the start, the finer resolutions find the start itself unstable (measured:
    theta 35 deg, Bo 0.0044, a barrel stable from 31 at h = 0.25 loses stability at 19.1
    there, at 44.3 and 45.1 at h = 0.126 and 0.063). The finer word is kept: a window whose
    located lower end lies above its upper one is dropped, and a window whose lower end was
    not located (its branch only stopped) starts no lower than such an end inside it.
    ``lower``: per window, (whether its lower end was located, its start). Returns (windows,
    a note saying what was overruled)."""
    floors = [a for (a, _), (ok, start) in zip(windows, lower) if ok and a > start]
    if not floors:
        return windows, ""
    out = []
    for (a, b), (ok, _) in zip(windows, lower):
        if not ok:
            a = max([a] + [f for f in floors if a < f <= b])
        if a <= b:
            out.append((a, b))
    return out, (f"; the lower ends located at {[round(f, 4) for f in floors]} lie above "
                 f"the starts of their windows: the finer resolutions find those starts "
                 f"unstable, and no window is claimed below them")


def _starts(shape, theta, lo, hi):
    """Where stable states are looked for: the inner START_GRID volumes of the range, and for
    a barrel also just above its weightless roll-up (ROLLUP_START x barrel.rollup_volume),
    where its window begins at small Bo: at theta 65 deg, Bo 0.0002 that window (from ~382)
    holds no start of the grid (355, then the range's end 1000)."""
    import barrel

    starts = [float(v) for v in _grid(lo, hi, START_GRID)[1:-1]]
    if shape == "barrel":
        try:
            v = ROLLUP_START * barrel.rollup_volume(theta)
        except ValueError:
            v = math.nan
        if lo < v < hi and all(abs(math.log(v / s)) > 0.05 for s in starts):
            starts = sorted(starts + [v])
    return starts


def _window_end(shape, bond, theta, start, direction, bound, tolerance, max_time, crossings):
    """Follow the shape's branch from ``start`` towards ``bound`` (clam3d.limit): the volume
    its stable window reaches that way (``bound`` when no end comes first; where the branch
    failed, as far as it converged). The end found is appended to ``crossings``."""
    import clam3d

    curve = f"{shape} limit"
    lim = clam3d.limit(_scene(start, theta, bond, shape), "volume", direction, to=bound,
                       tolerance=tolerance, max_time=max_time)
    if lim.kind == "none":
        return float(bound)
    side = "above" if direction < 0 else "below"
    if lim.kind == "failed" or not math.isfinite(lim.value):
        # the window is known only as far as the branch got: its end is not claimed
        reached = _reached(lim, start)
        crossings.append(Crossing(curve, theta, math.nan, math.nan, "failed", side,
                                  f"stable as far as V_R = {reached:.6g}, where the branch "
                                  f"stopped: {lim.reason}"))
        return reached
    crossings.append(Crossing(curve, theta, lim.value, lim.uncertainty, lim.kind, side,
                              lim.reason))
    return float(lim.value)


def _climb(shape, bond, theta, starts, i, hi, tolerance, left, crossings, tried):
    """The upper end of the window holding ``starts[i]``, followed one stretch of the start
    grid at a time: from each start only as far as the next, which then carries on at its own
    resolution (clam3d.limit works at the resolution its start needs; a drop 200 times the
    start's volume on the start's mesh costs ~30 times the triangles: at theta 5 deg,
    Bo 0.0044 the barrel from V_R 5.6 at h = 0.063 took 27 s a state). Returns the volume the
    window reaches; its end (or failure) is appended to ``crossings``."""
    while True:
        start = starts[i]
        to = starts[i + 1] if i + 1 < len(starts) else hi
        reached = _window_end(shape, bond, theta, start, +1, to, tolerance, left(), crossings)
        if reached < to or to >= hi:
            return reached
        i += 1
        tried.append(to)
        if not _is_stable(to, theta, bond, shape):
            # the branch reached it stable, a fresh start there (coarser) is not: the branch
            # carries on from where it began, at its own resolution (theta 25 deg,
            # Bo 0.0002: the clamshell from 126 reached 355, a start at 355 was not stable)
            return _window_end(shape, bond, theta, start, +1, hi, tolerance, left(), crossings)


def _reached(lim, start):
    """The last volume a failed limit's branch converged at (the start when it has none)."""
    values = lim.branch.values if lim.branch is not None else ()
    return float(values[-1]) if len(values) else float(start)


def _energy(volume, theta, bond, shape, accuracy, max_time=SOLVE_TIME, fallback_time=None):
    """(energy, error) of the shape at this volume, or None when it is not a stable
    equilibrium of that shape (it turned into the other, did not converge, or is unstable:
    the line compares the shapes where both are stable, and a solve can land on an unstable
    state of a shape that is stable there too, such as the barrel sagged upwards under
    gravity near its roll-up, clam3d.outcomes.DESCENT_START)."""
    import clam3d

    extra = {} if fallback_time is None else {"fallback_time": fallback_time}
    eq = clam3d.solve(_scene(volume, theta, bond, shape), accuracy=accuracy, max_time=max_time,
                      **extra)
    if not eq.converged or eq.morphology != shape or eq.stable is False:
        return None
    return eq.energy, eq.energy_error


def _difference(volume, theta, bond, accuracy, max_time=SOLVE_TIME, fallback_time=None):
    """(E_clamshell - E_barrel, its error) at a volume and accuracy; None where either shape
    has no equilibrium of its own morphology. ``max_time``, ``fallback_time`` [s]: each
    shape's solve (clam3d.solve; None: its default fallback budget)."""
    b = _energy(volume, theta, bond, "barrel", accuracy, max_time, fallback_time)
    c = _energy(volume, theta, bond, "clamshell", accuracy, max_time, fallback_time)
    if b is None or c is None:
        return None
    return c[0] - b[0], b[1] + c[1]


def equal_energy(bond, theta, volumes=VOLUMES, tolerance=0.02, max_time=1800.0, within=None):
    """Volumes where E_barrel = E_clamshell within ``volumes``: list of Crossing
    (equal_energy_bands without the bands' preferences).
    """
    return equal_energy_bands(bond, theta, volumes, tolerance, max_time, within)[0]


def equal_energy_bands(bond, theta, volumes=VOLUMES, tolerance=0.02, max_time=1800.0,
                       within=None):
    """Volumes where E_barrel = E_clamshell within ``volumes``, and which shape is lower in
    a band the line does not cross: (list of Crossing, list of (lo, hi, shape)).

    The difference is sampled on ENERGY_GRID log-spaced volumes at a coarse accuracy
    (START_ACCURACY) where both shapes are equilibria, again at ENERGY_ACCURACY where the
    coarse difference lies within its errors; each sign change is then refined by
    regula falsi in log V at ENERGY_ACCURACY (the energies near the line differ by ~1e-4
    relative, so a coarse sign is trusted only to bracket), until the bracket is within
    ``tolerance`` or the difference is within its error. The uncertainty is the remaining
    bracket plus the shift the energies' errors allow, err / |d(E_c - E_b)/dV|; while it
    exceeds ``tolerance`` the crossing is located again at the finer CROSSING_ACCURACIES, as
    far as ``max_time`` [s] allows (checked between solves: a sample's or a first-pass solve
    may run past it by its own budget, SOLVE_TIME and clam3d.solve's fallbacks; a finer
    pass's solves are held within it).

    ``within``: the volume intervals [(lo, hi), ...] where both shapes are stable (the
    overlap of the limit curves' windows, overlap_windows). Given, each interval is sampled
    on its own (ENERGY_GRID volumes, inset by ENERGY_INSET at its ends, where a branch ends)
    and only sign changes inside it count: the line says which shape is preferred where
    both are stable (DESIGN.md section 4). An empty ``within`` is no search at all. None:
    the whole range. A band whose samples all have one sign, each outside its errors, is
    returned as (its first and last sampled volume, the shape lower there).
    """
    from clam3d.accuracy import COMPARE_SAFETY

    t0 = time.perf_counter()
    runs = []
    for grid in _energy_grids(volumes, within):
        samples = []
        for v in grid:
            if time.perf_counter() - t0 > max_time:
                break
            d = _difference(v, theta, bond, START_ACCURACY)
            if d is not None and abs(d[0]) <= COMPARE_SAFETY * d[1]:
                # a coarse sign within its errors is no sign: at theta 15 deg, Bo 0.0218 the
                # difference is -0.065 at V_R 16 and +0.069 at 50 (errors ~0.007 at 1e-3),
                # and the coarse samples missed that crossing
                d = _difference(v, theta, bond, ENERGY_ACCURACY)
            if d is not None:
                samples.append((v, d[0], d[1]))
        runs.append(samples)
    preferences = [p for p in map(_one_sign, runs) if p is not None]
    crossings, beyond = _refine_crossings(runs, theta, bond, tolerance, max_time, t0)
    return crossings, preferences + beyond


def _one_sign(samples):
    """(first volume, last volume, the lower shape) of a band's samples [(V, E_c - E_b, err)]
    when every one has the same sign outside its errors; else None."""
    from clam3d.accuracy import COMPARE_SAFETY

    signs = {d > 0.0 for _, d, _ in samples}
    if len(samples) < 2 or len(signs) != 1 or \
            any(abs(d) <= COMPARE_SAFETY * e for _, d, e in samples):
        return None
    return samples[0][0], samples[-1][0], "barrel" if signs.pop() else "clamshell"


def _energy_grids(volumes, within):
    """The volumes the energy difference is sampled at: one log-spaced grid per interval."""
    if within is None:
        return [_grid(*volumes, ENERGY_GRID)]
    grids = []
    for lo, hi in within:
        inset = ENERGY_INSET * math.log(hi / lo)
        a, b = math.exp(math.log(lo) + inset), math.exp(math.log(hi) - inset)
        if b > a:
            grids.append(_grid(a, b, ENERGY_GRID if b / a > 1.5 else 3))
    return grids


def _refine_crossings(runs, theta, bond, tolerance, max_time, t0):
    """Each sign change between consecutive samples of a run [(V, E_c - E_b, err), ...],
    refined (equal_energy): (crossings, bands of one sign [(lo, hi, lower shape)] where a
    finer pass found the line beyond the run's samples)."""
    out, brackets, beyond = [], set(), []
    for samples in runs:
        volumes = [v for v, _, _ in samples]
        coarse = {(v, math.inf): (d, e) for v, d, e in samples}  # the samples' differences
        for k, ((_, da, _), (_, db, _)) in enumerate(zip(samples, samples[1:])):
            if da * db > 0.0 or time.perf_counter() - t0 > max_time:
                continue
            crossing, bracket, band = _located(volumes, k, db > 0.0, coarse, theta, bond,
                                               tolerance, max_time, t0)
            if band is not None:
                beyond.append(band)
            if crossing is not None and bracket not in brackets:
                brackets.add(bracket)
                out.append(crossing)
    return out, beyond


def _located(volumes, k, rising, coarse, theta, bond, tolerance, max_time, t0):
    """The crossing the samples bracket in [volumes[k], volumes[k + 1]], located at
    CROSSING_ACCURACIES in turn until its uncertainty is within ``tolerance`` (relative) or
    the budget is spent: (Crossing or None, the bracket's ends, a band of one sign
    (lo, hi, shape) or None).

    A finer pass that finds one sign at both ends, each outside its errors, moves its
    bracket a sample that way (``rising``: E_c - E_b grows with V across the line): the
    coarser errors had put the sign change in the wrong interval (theta 30 deg, Bo 0.0044:
    the barrel 0.036 too high at 1e-3, and the line below the samples' bracket [31, 78]).
    Where no sample is left that way, the line is not within the band: no crossing, and the
    last bracket is returned as a band of one sign, (lo, hi, the lower shape); where
    the line is not found again (the budget, a failed solve), a failed Crossing says so. A
    pass that fails, or is no tighter, keeps the coarser crossing and its reason says so.
    ``coarse``: {(V, inf): (E_c - E_b, err)} of the samples."""
    crossing, cache = None, dict(coarse)
    lo, hi = k, k + 1
    for accuracy in CROSSING_ACCURACIES:
        if crossing is not None and (crossing.uncertainty <= tolerance * crossing.volume
                                     or time.perf_counter() - t0 >= max_time):
            break
        limit = None if crossing is None else t0 + max_time  # a finer pass: hard budget
        found, why, sign = _refine_pair(volumes[lo], volumes[hi], theta, bond, accuracy,
                                        tolerance, max_time, t0, limit, cache)
        if crossing is None:  # the first pass: the samples' sign change, or none
            if found is None:
                return None, (volumes[lo], volumes[hi]), None
            crossing = found
            continue
        refuted = why == "one sign"
        while why == "one sign":
            step = -1 if (sign > 0.0) == rising else 1  # the line lies below / above
            if not (0 <= lo + step and hi + step < len(volumes)):
                lower = "barrel" if sign > 0.0 else "clamshell"
                return None, (volumes[lo], volumes[hi]), (volumes[lo], volumes[hi], lower)
            if time.perf_counter() > limit:
                why = "the budget ran out"
                break
            lo, hi = lo + step, hi + step
            found, why, sign = _refine_pair(volumes[lo], volumes[hi], theta, bond, accuracy,
                                            tolerance, max_time, t0, limit, cache)
        if refuted and found is None:
            lost = Crossing("equal energy", theta, math.nan, math.nan, "failed", "unknown",
                            f"{crossing.reason}; at accuracy {accuracy:g} E_clamshell - "
                            f"E_barrel has one sign across that bracket, outside its errors, "
                            f"and the line was not found again: {why}")
            return lost, ("failed", volumes[k]), None
        if found is None or (not refuted and found.uncertainty >= crossing.uncertainty):
            why = why or f"{found.volume:.6g} +- {found.uncertainty:.2g} there, no tighter"
            kept = replace(crossing, reason=crossing.reason + (
                f"; not refined at accuracy {accuracy:g}: {why}"))
            return kept, (volumes[lo], volumes[hi]), None
        crossing = found
    return crossing, (volumes[lo], volumes[hi]), None


def _refine_pair(va, vb, theta, bond, accuracy, tolerance, max_time, t0, limit, cache):
    """One pass of _located at one accuracy: regula falsi in log V on [va, vb].
    (Crossing, "", 0) or (None, why, the ends' sign): why "one sign" where the ends'
    differences agree in sign (at a finer accuracy: each outside its errors), else the
    failure. ``cache``: {(V, accuracy): difference} of the ends already solved. ``limit``:
    None (each solve SOLVE_TIME, as the samples'), or the perf_counter time no solve may run
    past (fallbacks included; a solve that would is not started)."""
    from clam3d.accuracy import COMPARE_SAFETY

    for v in (va, vb):
        if (v, accuracy) not in cache:
            cache[(v, accuracy)] = _bounded(v, theta, bond, accuracy, limit)
    ends = [cache[(v, accuracy)] for v in (va, vb)]
    own = [e is not None for e in ends]
    if accuracy != CROSSING_ACCURACIES[0]:
        # an end whose finer solve fails keeps the sign a coarser one gave it outside its
        # errors (theta 30 deg, Bo 0.0044, V_R 27.2: -0.27 +- 0.075 at 1e-2, nothing at
        # 3e-4); that end's coarse error is not the line's (it bounds the sign only)
        ends = [e if e is not None else _trusted(cache, v) for e, v in zip(ends, (va, vb))]
    if None in ends or not any(own):
        return None, "a solve at an end did not give both shapes' stable equilibria", 0.0
    if ends[0][0] * ends[1][0] > 0.0:
        sign = math.copysign(1.0, ends[0][0])
        if accuracy == CROSSING_ACCURACIES[0] or all(abs(d) > COMPARE_SAFETY * e
                                                     for d, e in ends):
            return None, "one sign", sign  # the sign change is not in this bracket
        return None, "the ends' differences have one sign, within their errors", sign
    (lo, (dlo, _)), (hi, (dhi, _)) = (va, ends[0]), (vb, ends[1])
    err, level = max(e for (_, e), o in zip(ends, own) if o), None
    for _ in range(12):
        if hi / lo - 1.0 <= tolerance or time.perf_counter() - t0 > max_time:
            break
        # regula falsi in log V, kept inside the bracket's middle 80 %
        u = math.log(lo) + (math.log(hi) - math.log(lo)) * dlo / (dlo - dhi)
        u = min(max(u, math.log(lo) + 0.1 * math.log(hi / lo)),
                math.log(hi) - 0.1 * math.log(hi / lo))
        mid = math.exp(u)
        d = _bounded(mid, theta, bond, accuracy, limit)
        if d is None:
            break
        err = max(err, d[1])
        if abs(d[0]) <= COMPARE_SAFETY * d[1]:
            level = mid  # equal within the errors here: no finer bracket can be trusted
            break
        if d[0] * dlo > 0.0:
            lo, dlo = mid, d[0]
        else:
            hi, dhi = mid, d[0]
    found = _crossing(theta, lo, hi, dlo, dhi, err, level)
    if accuracy != CROSSING_ACCURACIES[0]:
        found = replace(found, reason=found.reason + f" at accuracy {accuracy:g}")
    return found, "", 0.0


def _bounded(volume, theta, bond, accuracy, limit):
    """_difference with each solve held to what is left before ``limit`` (None: SOLVE_TIME
    each): half of it for each shape's direct solve and its fallbacks; None once too little
    is left to start one (MIN_SOLVE_TIME)."""
    if limit is None:
        return _difference(volume, theta, bond, accuracy)
    left = limit - time.perf_counter()
    if left < 2.0 * MIN_SOLVE_TIME:
        return None
    each = min(SOLVE_TIME, left / 4.0)  # per shape: the direct solve, then its fallbacks
    return _difference(volume, theta, bond, accuracy, max_time=each, fallback_time=each)


def _trusted(cache, volume):
    """The finest difference the cache holds at ``volume`` that is outside its errors (its
    sign can be trusted), or None."""
    from clam3d.accuracy import COMPARE_SAFETY

    held = sorted((a, d) for (v, a), d in cache.items() if v == volume and d is not None)
    for _, d in held:
        if abs(d[0]) > COMPARE_SAFETY * d[1]:
            return d
    return None


def _crossing(theta, lo, hi, dlo, dhi, err, level=None):
    """The equal-energy Crossing of a bracket [lo, hi] with E_c - E_b = dlo, dhi at its ends
    and errors ~err: the secant's zero, uncertain by half the bracket plus the shift the
    errors allow, COMPARE_SAFETY err / |slope|. ``level``: a volume inside where the
    difference was already equal within its errors; the crossing is there, uncertain by that
    shift alone (the slope from the bracket's ends: a difference within its errors says
    nothing of the slope)."""
    from clam3d.accuracy import COMPARE_SAFETY

    slope = (dhi - dlo) / (hi - lo)
    shift = COMPARE_SAFETY * err / abs(slope) if slope else math.inf
    if level is None:
        volume, uncertainty = lo - dlo / slope, 0.5 * (hi - lo) + shift
        where = f"changes sign in [{lo:.6g}, {hi:.6g}]"
    else:
        volume, uncertainty = level, shift
        where = (f"changes sign in [{lo:.6g}, {hi:.6g}] and is zero within its errors at "
                 f"{level:.6g}")
    above = "clamshell" if dhi < 0.0 else "barrel"
    return Crossing("equal energy", theta, volume, uncertainty, "equal energy", above,
                    f"E_clamshell - E_barrel {where} ({dlo:+.3g} to {dhi:+.3g}, errors "
                    f"~{err:.2g})")


def map_point(point):
    """Task "map": one curve at one contact angle (fits.tasks). Value: the first crossing's
    V_R with its uncertainty; ``crossings``: every crossing (re-entrance); ``windows``: the
    stable windows of a limit curve; ``solves``: the solve_mesh calls the point made."""
    from clam3d.meshsolve import solve_count

    solves0 = solve_count()
    bond, theta, curve = point["bond"], point["contact_angle"], point["curve"]
    volumes = (point["volume_min"], point["volume_max"])
    tolerance = point["tolerance"]
    max_time = point["max_time"] or 1800.0
    preferences = []
    if curve == "equal energy":
        within = point.get("within")
        crossings, preferences = equal_energy_bands(bond, theta, volumes, tolerance, max_time,
                                                    within=within)
        windows, note = [], ""
        if within:
            note = (f"searched where both shapes are stable, V_R in "
                    f"{[(round(a, 4), round(b, 4)) for a, b in within]}")
        elif within is not None:
            note = ("no volume where both shapes are stable (the limit curves' windows do "
                    "not overlap): no equal-energy crossing is looked for")
    else:
        crossings, windows, note = shape_windows(curve.split()[0], bond, theta, volumes,
                                                 tolerance, max_time)
    found = [c for c in crossings if math.isfinite(c.volume)]
    failed = [c for c in crossings if not math.isfinite(c.volume)]
    status = "failed" if failed and not found else "ok"
    first = found[0] if found else None
    reason = (note + "; " if note else "") + ("; ".join(c.reason[:200] for c in crossings)
                                              or "no crossing in the range")
    for lo, hi, shape in preferences:
        reason += f"; the {shape} is lower at every sample in [{lo:.6g}, {hi:.6g}]"
    out = {"status": status, "value": first.volume if first else None,
           "uncertainty": first.uncertainty if first else None, "reason": reason,
           "kind": first.kind if first else ("failed" if failed else "none"),
           "crossings": [c.to_dict() for c in crossings],
           "windows": [list(w) for w in windows], "solves": solve_count() - solves0}
    if curve == "equal energy":
        out["preferred"] = [list(p) for p in preferences]
    return out


@dataclass(frozen=True)
class MorphologyMap:
    """A morphology map at one Bond number.

    Attributes
    ----------
    bond : float [-]
    contact_angles : tuple of float [deg]
    volumes : (float, float)
        The V_R range [-].
    crossings : tuple of Crossing
        Every located point of every curve.
    windows : dict
        {(shape, contact_angle): [(V_lo, V_hi), ...]}: the stable windows.
    failures : tuple of str
        Points that failed, with their reasons.
    wall_time : float [s]
        What computing the map took (0 for one read from its store, map_from_store).
    effort : dict
        {(curve, contact_angle): (solves, wall time [s])} of each point as stored (solves
        NaN for a point stored before they were counted).
    preferences : dict
        {contact_angle: [(V_lo, V_hi, shape), ...]}: bands where both shapes are stable, the
        equal-energy line does not cross, and ``shape`` is the lower at every sample.
    """

    bond: float
    contact_angles: tuple
    volumes: tuple
    crossings: tuple
    windows: dict = field(default_factory=dict)
    failures: tuple = ()
    wall_time: float = 0.0
    effort: dict = field(default_factory=dict)
    preferences: dict = field(default_factory=dict)

    def effort_frame(self):
        """Per curve: points, solves (sum, NaN unless every point counted them; median per
        point) and wall time [s] (sum)."""
        import pandas as pd

        rows = [{"curve": c, "contact_angle": t, "solves": s, "wall_time": w}
                for (c, t), (s, w) in self.effort.items()]
        frame = pd.DataFrame(rows, columns=["curve", "contact_angle", "solves", "wall_time"])
        return frame.groupby("curve", sort=False).agg(
            points=("contact_angle", "size"), solves=("solves", lambda v: v.sum(min_count=len(v))),
            median_solves=("solves", "median"), wall_time=("wall_time", "sum")).reset_index()

    def to_frame(self):
        """Tidy table: bond, contact_angle, curve, volume, uncertainty, kind, stable_side."""
        import pandas as pd

        rows = [{"bond": self.bond, **c.to_dict()} for c in self.crossings]
        cols = ["bond", "contact_angle", "curve", "volume", "uncertainty", "kind",
                "stable_side", "reason"]
        return pd.DataFrame(rows, columns=cols)

    def to_csv(self, path):
        self.to_frame().to_csv(path, index=False)
        return str(path)

    def stable(self, shape, contact_angle, volume):
        """Whether ``shape`` is stable at (theta, V_R) by the located windows."""
        return any(a <= volume <= b for a, b in self.windows.get((shape, contact_angle), ()))

    def regime(self, contact_angle, volume):
        """The regime (REGIMES) at one point of the map."""
        b = self.stable("barrel", contact_angle, volume)
        c = self.stable("clamshell", contact_angle, volume)
        if b and c:
            return f"both ({self.preferred(contact_angle, volume)} preferred)"
        b_open = not b and self.undetermined("barrel", contact_angle)
        c_open = not c and self.undetermined("clamshell", contact_angle)
        if b:
            return "barrel; clamshell undetermined" if c_open else "barrel only"
        if c:
            return "clamshell; barrel undetermined" if b_open else "clamshell only"
        return "undetermined" if b_open or c_open else "none"

    def undetermined(self, shape, contact_angle):
        """Whether ``shape``'s windows at this angle are not known to be all of them: one of
        its ends failed, or the curve was not computed there."""
        return (shape, contact_angle) not in self.windows or any(
            c.curve == f"{shape} limit" and c.contact_angle == contact_angle
            and c.kind == "failed" for c in self.crossings)

    def preferred(self, contact_angle, volume):
        """The shape of lower energy at (theta, V_R), from the equal-energy crossings below
        the volume (the last one's side), else from the nearest one above; with no crossing,
        from a band of one sign (``preferences``) holding the volume, else "unknown"."""
        eq = sorted((c for c in self.crossings if c.curve == "equal energy"
                     and c.contact_angle == contact_angle and math.isfinite(c.volume)),
                    key=lambda c: c.volume)
        if not eq:
            return next((shape for lo, hi, shape in self.preferences.get(contact_angle, ())
                         if lo <= volume <= hi), "unknown")
        below = [c for c in eq if c.volume <= volume]
        if below:
            return below[-1].stable_side
        return "barrel" if eq[0].stable_side == "clamshell" else "clamshell"

    def regimes(self, contact_angle, samples=200):
        """[(V_lo, V_hi, regime), ...] along V_R at one contact angle (sampled on a log grid)."""
        v = _grid(*self.volumes, samples)
        names = [self.regime(contact_angle, x) for x in v]
        out, start = [], 0
        for i in range(1, len(v) + 1):
            if i == len(v) or names[i] != names[start]:
                out.append((float(v[start]), float(v[i - 1]), names[start]))
                start = i
        return out

    def figure(self, ax=None):
        """The seed-like map: theta across, V_R up (log), the curves with error bars, the
        regimes shaded and labelled."""
        from .figures import morphology_map_figure

        return morphology_map_figure(self, ax)


def morphology_map(bond, contact_angles, volumes=VOLUMES, *, store, tolerance=0.02,
                   workers=None, executor=None, max_time=None, progress=True,
                   retry_failed=False, curves=CURVES):
    """The morphology map at one Bond number, its points swept into ``store``.

    Parameters
    ----------
    bond : float
        Bond number [-], >= 0 (gravity across a horizontal fiber).
    contact_angles : sequence of float
        Contact angles [deg], in (0, 90].
    volumes : (float, float)
        V_R range [-], 0 < lo < hi.
    store : str or os.PathLike
        The sweep store (SQLite): finished points are kept and not run again.
    tolerance : float
        Relative tolerance of every located crossing (default 2 %).
    workers, executor, progress, retry_failed
        As fits.sweep.
    max_time : float, optional
        Wall-time budget per point [s].
    curves : sequence of str
        Which of CURVES to compute. The limit curves are swept first; the equal-energy
        points then search only where both shapes are stable (the overlap of their windows,
        the points' input ``within``), or the whole range when a limit curve is not asked.

    Returns
    -------
    MorphologyMap

    Raises
    ------
    ValueError
        Naming the parameter: a negative or non-finite Bond number, angles outside (0, 90],
        a bad volume range or tolerance, an unknown curve.
    """
    import pandas as pd

    t0 = time.perf_counter()
    limits = [c for c in curves if c != "equal energy"]
    points = map_points(bond, contact_angles, volumes, tolerance=tolerance, max_time=max_time,
                        curves=limits)
    frame = _swept(points, store, workers, executor, progress, retry_failed)
    if "equal energy" in curves:
        both = {"barrel limit", "clamshell limit"} <= set(limits)
        energy = map_points(bond, contact_angles, volumes, tolerance=tolerance,
                            max_time=max_time, curves=("equal energy",))
        if both:  # held to where both shapes are stable (equal_energy)
            windows = map_from_frame(frame, bond, contact_angles, volumes).windows
            for p in energy:
                t = p["contact_angle"]
                p["within"] = [list(w) for w in overlap_windows(
                    windows.get(("barrel", t), []), windows.get(("clamshell", t), []))]
        frame = pd.concat([frame, _swept(energy, store, workers, executor, progress,
                                         retry_failed)], ignore_index=True)
    return map_from_frame(frame, bond, contact_angles, volumes, time.perf_counter() - t0)


def _swept(points, store, workers, executor, progress, retry_failed):
    """Sweep the points into the store; their rows (a fits.load frame)."""
    import pandas as pd

    from .store import point_key
    from .sweep import load, sweep
    from .tasks import TASKS

    if not points:
        return pd.DataFrame()
    sweep("map", points, store=store, workers=workers, executor=executor, progress=progress,
          retry_failed=retry_failed)
    task = TASKS["map"]
    keys = {point_key(task.name, task.prepare(p), task.unkeyed) for p in points}
    frame = load(store, task="map")
    return frame[frame["key"].isin(keys)]


def map_points(bond, contact_angles, volumes=VOLUMES, *, tolerance=0.02, max_time=None,
               curves=CURVES):
    """The sweep points of a map (one per contact angle and curve); checks the inputs."""
    bond = float(bond)
    if not (math.isfinite(bond) and bond >= 0.0):
        raise ValueError(f"bond must be a finite number >= 0, got {bond}")
    angles = np.asarray(contact_angles, dtype=float).ravel()
    if angles.size == 0 or not np.all(np.isfinite(angles)) or np.any(angles <= 0) or \
            np.any(angles > 90):
        raise ValueError(f"contact_angles must be finite angles in (0, 90] deg, got "
                         f"{contact_angles!r}")
    lo, hi = (float(v) for v in volumes)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise ValueError(f"volumes must be (lo, hi) with 0 < lo < hi, got {volumes!r}")
    if not 0.0 < tolerance <= 0.2:
        raise ValueError(f"tolerance must be in (0, 0.2], got {tolerance!r}")
    for c in curves:
        if c not in CURVES:
            raise ValueError(f"curves must be among {CURVES}, got {c!r}")
    return [{"bond": bond, "contact_angle": float(t), "curve": c, "volume_min": lo,
             "volume_max": hi, "tolerance": float(tolerance), "max_time": max_time}
            for t in angles for c in curves]


def _listed(value):
    """A stored list output (NaN/None when the row has none)."""
    return value if isinstance(value, list) else []


def current_rows(frame):
    """The rows of a map frame that a map shows: the newest finished row of each (bond,
    contact angle, curve). A point run again (another budget, or an equal-energy point
    searched in its band after one over the whole range) keeps its older rows in the store;
    they are superseded, not averaged."""
    if frame.empty:
        return frame
    return (frame.sort_values("finished", kind="stable")
            .groupby(["bond", "contact_angle", "curve"], sort=False).tail(1)
            .sort_values(["bond", "contact_angle", "curve"]).reset_index(drop=True))


def stored_rows(store, bond, contact_angles=None):
    """The current rows (current_rows) of the map at ``bond`` in ``store``: a fits.load
    frame, only ``contact_angles`` [deg] when given.

    Raises
    ------
    ValueError
        When the store is missing, or holds no map row at this Bo and these angles.
    """
    from .sweep import load

    frame = load(store, task="map")
    if not frame.empty:
        frame = frame[np.isclose(frame["bond"].astype(float), float(bond), rtol=1e-9, atol=0.0)]
        if contact_angles is not None:
            frame = frame[frame["contact_angle"].astype(float).isin(
                [float(t) for t in contact_angles])]
    if frame.empty:
        raise ValueError(f"store {store} holds no map rows at bond = {bond:g}"
                         + ("" if contact_angles is None else
                            f" and contact_angle in {list(contact_angles)}"))
    return current_rows(frame)


def map_from_store(store, bond, contact_angles=None, volumes=VOLUMES):
    """The MorphologyMap at ``bond`` as stored, nothing computed: the current row of each
    contact angle and curve (stored_rows).

    Parameters
    ----------
    store : str or os.PathLike
        A sweep store with "map" rows (fits.morphology_map, ``fiberdrop map``).
    bond : float
        Bond number of the map [-].
    contact_angles : sequence of float, optional
        The angles to show [deg] (default: every angle stored at this Bo).
    volumes : (float, float)
        V_R range of the regimes [-].

    Raises
    ------
    ValueError
        As stored_rows.
    """
    frame = stored_rows(store, bond, contact_angles)
    angles = sorted(float(t) for t in frame["contact_angle"].unique())
    return map_from_frame(frame, bond, angles, volumes)  # wall_time 0: nothing computed


def map_from_frame(frame, bond, contact_angles, volumes, wall_time=0.0):
    """A MorphologyMap from the "map" rows of a fits.load frame."""
    crossings, windows, failures, effort, preferences = [], {}, [], {}, {}
    for _, row in frame.iterrows():
        theta = float(row["contact_angle"])
        for lo, hi, shape in _listed(row.get("preferred")):
            preferences.setdefault(theta, []).append((float(lo), float(hi), shape))
        solves = row.get("solves")
        effort[(row["curve"], theta)] = (
            float(solves) if solves is not None and solves == solves else math.nan,
            float(row.get("wall_time", math.nan)))
        for c in _listed(row.get("crossings")):
            fields = dict(c)
            for k in ("volume", "uncertainty"):  # a failed crossing's NaN is stored as null
                if fields.get(k) is None:
                    fields[k] = math.nan
            crossings.append(Crossing(**fields))
        if row["curve"] != "equal energy":
            shape = row["curve"].split()[0]
            windows[(shape, theta)] = [tuple(w) for w in _listed(row.get("windows"))]
        if row["status"] != "ok":
            failures.append(f"{row['curve']} at {theta:g} deg: {row['reason']}")
    crossings.sort(key=lambda c: (c.curve, c.contact_angle, c.volume))
    return MorphologyMap(float(bond), tuple(float(t) for t in contact_angles),
                         tuple(float(v) for v in volumes), tuple(crossings), windows,
                         tuple(failures), wall_time, effort, preferences)
