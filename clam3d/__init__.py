"""3D surface-energy minimiser for drops on fibers (clamshells, gravity, stability).

Reduced units: fiber radius 1, surface tension 1, contact angles in degrees.

    >>> import clam3d
    >>> eq = clam3d.solve(clam3d.Scene(volume=100.0, contact_angle=20.0))
    >>> eq.converged, eq.morphology
    (True, 'barrel')

Importing clam3d compiles nothing: the numba kernels (clam3d._kernels) compile, or load from the
on-disk cache, on first use.
"""

from .scene import Scene
from .solve import Equilibrium, solve

__all__ = ["Equilibrium", "Scene", "solve"]
