"""A stand-in for clam3d.detachment_volume with the documented interface, for plumbing tests.

It returns the seed's correlation with 1 % log-normal noise (seeded by the point, so reruns
agree) and states a failure at theta = 80 deg, Bo = 0.0218. It is not physics: the tests that
use it check the sweep, table, fit and report machinery, not detachment volumes.
"""

import math
from dataclasses import dataclass

import numpy as np

from fits.fit import SEED_EXPONENTS, SEED_PREFACTOR

CALLS = []


@dataclass(frozen=True)
class Limit:
    value: float
    uncertainty: float
    kind: str
    converged: bool
    reason: str
    solves: int
    wall_time: float
    last: object = None


def fake_detachment_volume(contact_angle, bond, *, tolerance=0.01, max_time=None):
    CALLS.append((contact_angle, bond, tolerance, max_time))
    if contact_angle == 80.0 and bond == 0.0218:
        return Limit(math.nan, math.nan, "failed", False, "the fake fails here on purpose", 3,
                     0.01)
    seed = int(contact_angle * 1000 + bond * 1e6)
    noise = np.random.default_rng(seed).standard_normal()
    v = SEED_PREFACTOR * math.cos(math.radians(contact_angle)) ** SEED_EXPONENTS["a"] \
        * bond ** SEED_EXPONENTS["b"] * math.exp(0.01 * noise)
    return Limit(v, 0.01 * v, "fold", True, "fold of the pendant branch (fake)", 12, 0.02)
