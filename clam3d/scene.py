"""What the user asks: a drop of given volume and contact angle on a fiber, in reduced units."""

import math
from dataclasses import dataclass, replace

SHAPES = ("barrel", "clamshell")


def _finite(name, value):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


@dataclass(frozen=True)
class Scene:
    """A liquid drop on a horizontal-axis cylindrical fiber, in reduced units.

    Lengths are in fiber radii r, energies in gamma r^2. The fiber axis is x.

    Parameters
    ----------
    volume : float
        Reduced volume V_R = V / r^3 [-], > 0.
    contact_angle : float
        Young contact angle theta [deg], in [0, 180).
    bond : float
        Bond number Bo = rho g r^2 / gamma [-], >= 0. The gravity term enters the energy only
        when bond > 0.
    gravity : tuple of 3 floats
        Direction of gravity [-] (normalised on construction; any non-zero length).
        Default (0, 0, -1): a horizontal fiber.
    shape : str
        Starting morphology: "barrel" (the liquid surrounds the fiber) or "clamshell".

    Raises
    ------
    ValueError
        Naming the parameter and its allowed range, for NaN or infinite values, volume <= 0,
        contact angle outside [0, 180), bond < 0, a zero or non-3-vector gravity, or an unknown
        shape.
    """

    volume: float
    contact_angle: float
    bond: float = 0.0
    gravity: tuple = (0.0, 0.0, -1.0)
    shape: str = "barrel"

    def __post_init__(self):
        volume = _finite("volume", self.volume)
        if volume <= 0.0:
            raise ValueError(f"volume must be > 0 (reduced volume V/r^3), got {volume}")
        theta = _finite("contact_angle", self.contact_angle)
        if not 0.0 <= theta < 180.0:
            raise ValueError(f"contact_angle must be in [0, 180) degrees, got {theta}")
        bond = _finite("bond", self.bond)
        if bond < 0.0:
            raise ValueError(f"bond must be >= 0 (Bond number rho g r^2 / gamma), got {bond}")
        try:
            g = tuple(_finite("gravity", c) for c in self.gravity)
        except TypeError:
            raise ValueError(f"gravity must be a 3-vector, got {self.gravity!r}") from None
        if len(g) != 3:
            raise ValueError(f"gravity must be a 3-vector, got {self.gravity!r}")
        norm = math.sqrt(sum(c * c for c in g))
        if norm == 0.0:
            raise ValueError("gravity must be a non-zero 3-vector (its direction is used)")
        if self.shape not in SHAPES:
            raise ValueError(f"shape must be one of {SHAPES}, got {self.shape!r}")
        object.__setattr__(self, "volume", volume)
        object.__setattr__(self, "contact_angle", theta)
        object.__setattr__(self, "bond", bond)
        object.__setattr__(self, "gravity", tuple(c / norm for c in g))

    def with_volume(self, volume):
        """Copy with another reduced volume [-]."""
        return replace(self, volume=volume)

    def with_contact_angle(self, contact_angle):
        """Copy with another contact angle [deg]."""
        return replace(self, contact_angle=contact_angle)

    def with_bond(self, bond):
        """Copy with another Bond number [-]."""
        return replace(self, bond=bond)

    def with_gravity(self, gravity):
        """Copy with another gravity direction [-]."""
        return replace(self, gravity=gravity)

    def with_shape(self, shape):
        """Copy with another starting morphology."""
        return replace(self, shape=shape)
