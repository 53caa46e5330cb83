"""Sweeps, fitted correlations, reports, the demo and the ``fiberdrop`` command line.

    fits.sweep(task, points, store=...)      run a task over points, resumable (fits/sweep.py)
    fits.load(store)                         the stored points as a DataFrame
    fits.detachment_table(thetas, bonds, store=...)   V_R,critical over a grid
"""

from .detachment import detachment_table
from .sweep import load, sweep

__all__ = ["detachment_table", "load", "sweep"]
