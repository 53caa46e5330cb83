"""The detachment table: V_R,critical over a grid of contact angles and Bond numbers.

A sweep of the "detach" task (:func:`clam3d.detachment_volume` at each point), stored,
resumable and parallel like any :func:`fits.sweep`; the table is read back from the store, so
it also holds the points earlier runs computed.
"""

import numpy as np
import pandas as pd

from .store import point_key
from .sweep import load, sweep
from .tasks import TASKS

#: Columns of a detachment table, in order.
COLUMNS = ("contact_angle", "bond", "volume", "uncertainty", "kind", "status", "reason",
           "solves", "wall_time", "tolerance")


def _grid(name, values, positive=False, upper=None):
    arr = np.unique(np.asarray(values, dtype=np.float64).ravel())
    if arr.size == 0:
        raise ValueError(f"{name} must hold at least one value")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0, got {arr[arr <= 0][0]:g}")
    if upper is not None and np.any((arr < 0) | (arr >= upper)):
        raise ValueError(f"{name} must be in [0, {upper:g}) deg")
    return arr


def detachment_points(contact_angles, bonds, *, tolerance=0.01, max_time=None):
    """The sweep points of a (contact angle x Bond number) grid, one dict each.

    Parameters
    ----------
    contact_angles : array_like
        Contact angles [deg], in [0, 180).
    bonds : array_like
        Bond numbers [-], > 0.
    tolerance : float
        Relative tolerance of each volume, passed to :func:`clam3d.detachment_volume` (part of
        each point's identity).
    max_time : float, optional
        Wall-time budget of each point [s] (not part of its identity).
    """
    theta = _grid("contact_angles", contact_angles, upper=180.0)
    bo = _grid("bonds", bonds, positive=True)
    return [{"contact_angle": float(t), "bond": float(b), "tolerance": tolerance,
             "max_time": max_time} for b in bo for t in theta]


def detachment_frame(frame):
    """The detachment table of the "detach" rows of a :func:`fits.load` frame.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`: volume is V_R,critical [-] (NaN where the point failed),
        uncertainty [-], kind (how the limit ends), status, reason, solves, wall_time [s];
        sorted by bond then contact angle.
    """
    rows = frame[frame["task"] == "detach"] if len(frame) else frame
    out = pd.DataFrame({c: rows[c] if c in rows else pd.Series(dtype=object) for c in
                        ("contact_angle", "bond", "value", "uncertainty", "kind", "status",
                         "reason", "solves", "wall_time", "tolerance")})
    out = out.rename(columns={"value": "volume"})
    for c in ("contact_angle", "bond", "volume", "uncertainty", "wall_time"):
        out[c] = pd.to_numeric(out[c], errors="coerce")
    return out.sort_values(["bond", "contact_angle"]).reset_index(drop=True)


def detachment_table(contact_angles, bonds, *, store, workers=None, executor=None,
                     tolerance=0.01, max_time=None, retry_failed=False,
                     progress=True):
    """Detachment volumes over a grid, swept into ``store``; the grid's table.

    Parameters
    ----------
    contact_angles : array_like
        Contact angles [deg], in [0, 180).
    bonds : array_like
        Bond numbers [-], > 0 (every combination with the angles is run).
    store : str or os.PathLike
        The sweep store (SQLite); points already in it are not run again.
    workers, executor, retry_failed, progress
        As :func:`fits.sweep`.
    tolerance, max_time
        As :func:`detachment_points`.

    Returns
    -------
    pandas.DataFrame
        :func:`detachment_frame` of the grid's points (those stored so far), with the sweep's
        :class:`fits.sweep.SweepSummary` in ``attrs["summary"]``.

    Raises
    ------
    ValueError
        Naming the parameter, for bad angles, Bond numbers, tolerance or max_time.
    NotImplementedError
        When clam3d has no detachment_volume.
    fits.sweep.SweepInterrupted
        On Ctrl-C (the store keeps what finished).
    """
    points = detachment_points(contact_angles, bonds, tolerance=tolerance, max_time=max_time)
    summary = sweep("detach", points, store=store, workers=workers, executor=executor,
                    progress=progress, retry_failed=retry_failed)
    task = TASKS["detach"]
    keys = {point_key(task.name, task.prepare(p), task.unkeyed) for p in points}
    frame = load(store, task="detach")
    table = detachment_frame(frame[frame["key"].isin(keys)])
    table.attrs["summary"] = summary
    return table


def _plain_digits(x, digits):
    """x to ``digits`` significant digits, written without an exponent when |x| >= 1."""
    if abs(x) >= 10.0 ** (digits - 1):
        return f"{x:.0f}"
    return f"{x:.{digits}g}"


def detachment_cell(volume, uncertainty, status, kind, digits=4):
    """One table cell: "V_R +- uncertainty", or the failure's status (and its kind); an end
    located at one resolution only (not converged, its uncertainty unknown) shows that value
    with the status, "21883 (fold at one resolution; not converged)", one whose bracket did
    not close shows its value and uncertainty with the status."""
    if status != "ok" and np.isfinite(volume) and isinstance(kind, str) and kind != status:
        if np.isfinite(uncertainty):
            return (f"{_plain_digits(volume, digits)} ± {_plain_digits(uncertainty, 2)} "
                    f"({status})")
        return f"{_plain_digits(volume, digits)} ({kind} at one resolution; {status})"
    if status != "ok" or not np.isfinite(volume):
        return status if not isinstance(kind, str) or kind == status else f"{status} ({kind})"
    if np.isfinite(uncertainty):
        return f"{_plain_digits(volume, digits)} ± {_plain_digits(uncertainty, 2)}"
    return _plain_digits(volume, digits)


def detachment_pivot(table, digits=4):
    """theta x Bo table of :func:`detachment_cell` strings, for reading.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`detachment_frame`.
    digits : int
        Significant digits of V_R,critical (uncertainties get two).
    """
    cells = table.assign(cell=[detachment_cell(r.volume, r.uncertainty, r.status, r.kind, digits)
                               for r in table.itertuples()])
    pivot = cells.pivot_table(index="contact_angle", columns="bond", values="cell",
                              aggfunc="first")
    pivot.index.name = "theta [deg]"
    pivot.columns = [f"Bo = {b:g}" for b in pivot.columns]
    return pivot.fillna("")
