"""Accuracy on request: error estimates of mesh answers from their nested levels.

The mesh solver converges on nested levels: each level halves the edge length h of the one
before (clam3d.mesh.subdivide), so the levels are one family of meshes and the discrete
energy follows the expansion E_h = E + a h^2 + b h^4 + ... (flat triangles; measured on 20
exact barrels and on clamshells, benchmarks/accuracy_mesh.py: the differences between levels
fall by 3.9 to 4.0 per halving from the coarsest level on). From levels q_0 (coarsest) .. q_k:

- the finest level's error is |q_k - q_{k-1}| / (2^2 - 1);
- its Richardson extrapolation R_k = q_k + (q_k - q_{k-1}) / 3 removes the h^2 term; with a
  third level, the change of R between levels estimates what is left:
  |R_k - R_{k-1}| / RICHARDSON_DIVISOR;
- the observed order log2(|q_{k-2} - q_{k-1}| / |q_{k-1} - q_k|) checks that the levels are in
  the asymptotic range (ASYMPTOTIC_ORDER); with two levels only, the energy's difference is
  checked against the a-priori error model (energy_model) instead. Where the check fails the
  estimate is the conservative bound |q_k - q_{k-1}| (what a sequence converging at least
  linearly can still move; for a monotone one converging more slowly, at an observed order
  0 < p < 1, the geometric tail |q_k - q_{k-1}| / (2^p - 1)), no extrapolation, and the
  record says so;
- except where four or more levels show first-order convergence (the differences halving:
  the last two observed orders within FIRST_ORDER, and the first-order extrapolations
  R1_k = q_k + (q_k - q_{k-1}) settling): then R1_k is the value and |R1_k - R1_{k-1}| its
  error, the same at-least-linear bound one order up. The energy of small contact angles on
  clamshells converges so (theta 5 deg, V_R 5: its differences fall by 2.42, 2.19, 2.02 per
  halving, the barrel of the same scene's by 4.0). One order in the band is not enough: that
  clamshell's wetted length falls by 1.70, 2.06, then 3.03, and its R1 from the first four
  levels (6.821 +- 0.004) misses the fifth's (6.800).

The a-priori model, relative energy error ~ C (h / s)^2 with s the drop's size, plans the
levels and judges two-level estimates; the a-posteriori estimates decide the answer.
"""

import math
from dataclasses import dataclass

import barrel

from .result import ESTIMATED, Estimates

#: Relative energy accuracy used when none is requested, and the loosest one accepted.
DEFAULT_ACCURACY = 1e-3
MAX_ACCURACY = 0.1
#: Order of the discretisation error (flat triangles, smooth surface).
ORDER = 2.0
#: Observed orders accepted as "in the asymptotic range".
ASYMPTOTIC_ORDER = (1.6, 2.4)
#: Observed orders taken as first-order convergence (on four levels or more), the same
#: +-20 % about the order as ASYMPTOTIC_ORDER.
FIRST_ORDER = (0.8, 1.2)
#: |R_k - R_{k-1}| / RICHARDSON_DIVISOR estimates the error of R_k. An h^4 remainder gives
#: exactly 15, an h^3 remainder 7; on 20 exact barrels |R_k - R_{k-1}| / 15 was 0.6 to 0.93
#: times the true error (a mix), so 10 sits between the two pure cases.
RICHARDSON_DIVISOR = 10.0
#: Error model: relative energy error C (h / s)^2, with h the edge length at the fiber and s
#: the drop's size (MODEL_SIZE). C per morphology, measured over theta 10..80 deg and
#: V_R 10..3000 (barrels) and on the validation and pendant clamshells
#: (benchmarks/accuracy_mesh.py --calibrate).
MODEL_CONSTANT = {"barrel": 0.16, "clamshell": 0.35}
#: The accuracy counts as met when MARGIN times the estimate is within it: on the calibration
#: barrels the finest-level estimate ran 1 to 3 % below the true error (an h^4 remainder).
MARGIN = 1.05
#: A two-level energy difference within this factor of the model's prediction counts as
#: asymptotic; outside it the two-level estimate is the conservative bound.
MODEL_BAND = 4.0


def check_accuracy(accuracy):
    """The accuracy as a float, or ValueError naming it and the allowed range (0, 0.1]."""
    try:
        value = float(accuracy)
    except (TypeError, ValueError):
        raise ValueError(f"accuracy must be a number in (0, {MAX_ACCURACY:g}], got "
                         f"{accuracy!r}") from None
    if not (math.isfinite(value) and 0.0 < value <= MAX_ACCURACY):
        raise ValueError(f"accuracy (relative energy error) must be in (0, {MAX_ACCURACY:g}], "
                         f"got {accuracy!r}")
    return value


def model_size(scene):
    """The drop's size s [r] of the error model: the apex radius n of the exact barrel for a
    barrel, the radius of the sphere of the drop's volume plus one for a clamshell."""
    if scene.shape == "barrel":
        return float(barrel.from_volume(scene.volume, scene.contact_angle).n)
    return (3.0 * scene.volume / (4.0 * math.pi)) ** (1.0 / 3.0) + 1.0


def energy_model(scene, edge_length):
    """A-priori relative energy error of a level at edge length h [r] (at the fiber): C (h/s)^2."""
    return MODEL_CONSTANT[scene.shape] * (edge_length / model_size(scene)) ** 2


@dataclass(frozen=True)
class LevelEstimate:
    """One quantity's best value from the levels and its estimated error.

    Attributes
    ----------
    value : float
        Finest level's value, or its Richardson extrapolation.
    error : float
        Estimated |value - exact| (NaN with a single level).
    extrapolated : bool
    order : float or None
        Observed order over the last three levels.
    asymptotic : bool or None
        Whether the order check (or the model check) passed; None with one level.
    """

    value: float
    error: float
    extrapolated: bool
    order: float = None
    asymptotic: bool = None


def richardson(values, model_difference=None, extrapolate=True):
    """Best value and error estimate of a quantity from its nested levels (coarsest first).

    Parameters
    ----------
    values : sequence of float
        The quantity on each level; each level halves the edge length of the one before.
    model_difference : float, optional
        The a-priori model's |q_k - q_{k-1}| for two levels (energy only): the two-level
        estimate counts as asymptotic when the measured difference is within MODEL_BAND of it.
    extrapolate : bool
        Allow the Richardson value as the answer; False keeps the finest level's own value
        (with its estimated error).

    Returns
    -------
    LevelEstimate
    """
    q = [float(v) for v in values]
    if len(q) < 2:
        return LevelEstimate(q[-1], math.nan, False)
    ratio = 2.0**ORDER - 1.0
    d = q[-1] - q[-2]
    raw_error = abs(d) / ratio
    if len(q) == 2:
        ok = bool(model_difference is not None and d != 0.0
                  and 1.0 / MODEL_BAND <= abs(d) / model_difference <= MODEL_BAND)
        return LevelEstimate(q[-1], raw_error if ok else abs(d), False, None, ok)
    d_prev = q[-2] - q[-3]
    order = math.log2(abs(d_prev / d)) if d != 0.0 and d_prev != 0.0 else math.nan
    asymptotic = bool(d * d_prev > 0.0 and ASYMPTOTIC_ORDER[0] <= order <= ASYMPTOTIC_ORDER[1])
    if not asymptotic:
        first = _first_order(q, order) if extrapolate else None
        return first or LevelEstimate(q[-1], _bound(d, d_prev, order), False, order, False)
    r = q[-1] + d / ratio
    r_prev = q[-2] + d_prev / ratio
    r_error = abs(r - r_prev) / RICHARDSON_DIVISOR
    if extrapolate and r_error < raw_error:
        return LevelEstimate(r, r_error, True, order, True)
    return LevelEstimate(q[-1], raw_error, False, order, True)


def _bound(d, d_prev, order):
    """Conservative error of the finest level where the levels are not in the h^2 range.

    |d| = |q_k - q_{k-1}| is what a sequence converging at least linearly can still move; a
    monotone sequence converging more slowly (observed order 0 < p < 1) can move the tail
    of a geometric series at its own ratio, |d| / (2^p - 1). (The V_R 5, theta 5 deg
    clamshell's thickness converges at p ~ 0.5: |d| alone would be half its remaining error.)
    """
    if d * d_prev > 0.0 and 0.0 < order < 1.0:
        return abs(d) / (2.0**order - 1.0)
    return abs(d)


def _first_order(q, order):
    """First-order Richardson estimate of levels q (coarsest first), or None where the levels
    do not show first-order convergence (see the module docstring)."""
    if len(q) < 4 or not _first_order_band(order):
        return None
    d = [b - a for a, b in zip(q[-4:-1], q[-3:])]
    if not (d[0] * d[1] > 0.0 and d[1] * d[2] > 0.0):
        return None
    if not _first_order_band(math.log2(abs(d[0] / d[1]))):
        return None
    r = [qk + dk for qk, dk in zip(q[-3:], d)]
    change, change_prev = abs(r[2] - r[1]), abs(r[1] - r[0])
    if not (change < change_prev and change < abs(d[2])):
        return None
    return LevelEstimate(r[2], change, True, order, True)


def _first_order_band(order):
    """Whether an observed order counts as first-order convergence (FIRST_ORDER)."""
    return order is not None and FIRST_ORDER[0] <= order <= FIRST_ORDER[1]


def estimate_levels(scene, levels, requested=None, extrapolate=True):
    """Best values and Estimates of energy, pressure, length and thickness from level records.

    Parameters
    ----------
    scene : clam3d.Scene
    levels : sequence of dict
        Level records (``edge_length``, ``energy``, ``pressure``, ``length``, ``thickness``),
        coarsest first, each level at half the edge length of the one before.
    requested : float, optional
        Relative energy accuracy asked for.
    extrapolate : bool
        Allow Richardson values as the answers (accuracy mode); False reports the finest
        level's values with their errors (a fixed edge length).

    Returns
    -------
    values : dict
        Best value of each ESTIMATED quantity.
    estimates : Estimates
    """
    h = [lev["edge_length"] for lev in levels]
    values, errors, extrapolated = {}, {}, []
    energy = None
    for name in ESTIMATED:
        model = None
        if name == "energy" and len(levels) == 2:
            model = abs(levels[-1]["energy"]) * (energy_model(scene, h[-2])
                                                 - energy_model(scene, h[-1]))
        est = richardson([lev[name] for lev in levels], model, extrapolate)
        values[name], errors[name] = est.value, est.error
        if est.extrapolated:
            extrapolated.append(name)
        if name == "energy":
            energy = est
    met = None
    if requested is not None:
        met = bool(math.isfinite(energy.error)
                   and MARGIN * energy.error <= requested * abs(energy.value))
    return values, Estimates(
        energy_error=errors["energy"], pressure_error=errors["pressure"],
        length_error=errors["length"], thickness_error=errors["thickness"],
        extrapolated=tuple(extrapolated), order=energy.order, asymptotic=energy.asymptotic,
        requested=requested, met=met, method=_describe(h, energy, extrapolated))


def _describe(h, energy, extrapolated):
    levels = ", ".join(f"{x:.4g}" for x in h)
    if len(h) < 2:
        return f"one level (h = {levels}): no a-posteriori estimate"
    how = ("Richardson extrapolation" if energy.extrapolated else "finest level")
    # an extrapolated value at an order in the first-order band is _first_order's (the h^2
    # Richardson needs ASYMPTOTIC_ORDER)
    if energy.extrapolated and _first_order_band(energy.order):
        how = (f"first-order Richardson extrapolation (observed order {energy.order:.2f}; "
               "error |R1_k - R1_k-1|)")
    elif energy.asymptotic is False:
        seen = (f"observed order {energy.order:.2f}" if energy.order is not None else
                "two levels off the error model")
        how += (f"; levels not yet in the asymptotic range ({seen}): conservative bound "
                "|E_h - E_2h|")
    elif energy.order is not None:
        how += f" (observed order {energy.order:.2f})"
    else:
        how += " (two levels, consistent with the error model)"
    extra = f"; extrapolated: {', '.join(extrapolated)}" if extrapolated else ""
    return f"{how} from levels h = {levels}{extra}"


#: Energy intervals are widened by this factor when two states are compared: an estimate
#: can run low on coarse levels (measured: 7 % low on the validation clamshell at accuracy
#: 1e-2, two levels of observed ratio 3.85 instead of 4), and a verdict needs margin.
COMPARE_SAFETY = 2.0


def overlap(a, b, safety=COMPARE_SAFETY):
    """Whether two Equilibria's energies are equal within their errors: |E_a - E_b| <=
    safety (err_a + err_b). An unknown (NaN) error overlaps everything."""
    ea, eb = a.energy_error, b.energy_error
    if not (math.isfinite(ea) and math.isfinite(eb)):
        return True
    return abs(a.energy - b.energy) <= safety * (ea + eb)
