"""Fitted correlations, reports, the demo and the ``fiberdrop`` command line."""
