"""3D surface-energy minimiser for drops on fibers (clamshells, gravity, stability).

Reduced units: fiber radius 1, surface tension 1, contact angles in degrees.

    >>> import clam3d
    >>> eq = clam3d.solve(clam3d.Scene(volume=100.0, contact_angle=20.0), method="mesh")
    >>> eq.converged, eq.morphology
    (True, 'barrel')

``clam3d.choose(scene)`` says which method answers a scene and why; ``clam3d.solve`` follows
it (method="auto") or runs the one forced. ``clam3d.follow`` follows a branch of equilibria in
volume, contact angle or Bond number; ``clam3d.limit`` locates where it ends (a stability
limit, a fold, a topological change); ``clam3d.detachment_volume`` is the fold of the pendant
branch. Importing clam3d compiles nothing: the numba
kernels (clam3d._kernels) compile, or load from the on-disk cache, on first use.
"""

from .branch import Branch, follow
from .evolver import run_evolver, to_evolver
from .export import write_mesh
from .front import Choice, choose, solve
from .detachment import detachment_volume, detachment_volume_si
from .limits import Limit, limit
from .meshsolve import solve_mesh
from .plot import plot
from .result import Equilibrium
from .scene import Scene, SIScales

__all__ = ["Branch", "Choice", "Equilibrium", "Limit", "SIScales", "Scene", "choose",
           "detachment_volume", "detachment_volume_si", "follow", "limit", "plot",
           "run_evolver", "solve", "solve_mesh", "to_evolver", "write_mesh"]
