"""Exact barrels: Carroll's closed form and Young-Laplace shooting for drops on fibers.

Reduced units (fiber radius = surface tension = 1), contact angles in degrees. This package
imports nothing else of fiberdrop and loads neither numba nor matplotlib.
"""

from .elliptic import Barrel, from_apex, from_thickness, from_volume, inflection_limit
from .inverse import (Sensitivity, from_dimensions, from_length_and_volume,
                      from_thickness_and_volume, sensitivity)
from .outline import ProfileFit, fit_profile, polynomial_contact_angle
from .shooting import ShotBarrel, shoot
from .stability import BarrelStability, rollup_volume, stability
from .vertical import DropSlides, VerticalBarrel, sliding_volume, vertical_barrel

__all__ = [
    "Barrel", "from_apex", "from_thickness", "from_volume", "inflection_limit",
    "Sensitivity", "from_dimensions", "from_length_and_volume", "from_thickness_and_volume",
    "sensitivity",
    "ProfileFit", "fit_profile", "polynomial_contact_angle",
    "ShotBarrel", "shoot",
    "BarrelStability", "rollup_volume", "stability",
    "DropSlides", "VerticalBarrel", "sliding_volume", "vertical_barrel",
]
