"""Sweeps, fitted correlations, reports, the demo and the ``fiberdrop`` command line.

    fits.sweep(task, points, store=...)      run a task over points, resumable (fits/sweep.py)
    fits.load(store)                         the stored points as a DataFrame
    fits.detachment_table(thetas, bonds, store=...)   V_R,critical over a grid
    fits.morphology_map(bond, thetas, store=...)      barrel / clamshell limits, equal energy
"""

from .sweep import load, sweep

__all__ = ["detachment_table", "load", "morphology_map", "sweep"]


def __getattr__(name):
    # lazily, so that a sweep's worker processes start without pandas
    if name == "detachment_table":
        from .detachment import detachment_table

        return detachment_table
    if name == "morphology_map":
        from .maps import morphology_map

        return morphology_map
    raise AttributeError(f"module 'fits' has no attribute {name!r}")
