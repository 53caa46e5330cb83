"""Sweeps, fitted correlations, reports and the ``fiberdrop`` command line."""
