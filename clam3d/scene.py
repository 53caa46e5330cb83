"""What the user asks: a drop of given volume and contact angle on a fiber, in reduced units."""

import math
from dataclasses import asdict, dataclass, replace

SHAPES = ("barrel", "clamshell", "auto")

#: Water at 20 C [N/m], [kg/m^3], and standard gravity [m/s^2]: the SI defaults.
WATER_SURFACE_TENSION = 0.072
WATER_DENSITY = 998.0
STANDARD_GRAVITY = 9.81


def _finite(name, value):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


def _angle(name, value):
    value = _finite(name, value)
    if not 0.0 <= value < 180.0:
        raise ValueError(f"{name} must be in [0, 180) degrees, got {value}")
    return value


@dataclass(frozen=True)
class SIScales:
    """The SI scales a scene was built from (``Scene.from_si``).

    Attributes
    ----------
    fiber_radius : float [m]
    surface_tension : float [N/m]
    density : float [kg/m^3]
    gravity : float, acceleration [m/s^2]
    tilt : float, fiber angle from horizontal [deg]
    """

    fiber_radius: float
    surface_tension: float
    density: float
    gravity: float
    tilt: float


@dataclass(frozen=True)
class Scene:
    """A liquid drop on a cylindrical fiber, in reduced units.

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
        Default (0, 0, -1): a horizontal fiber. (-1, 0, 0) is a vertical fiber.
    shape : str
        Morphology asked for: "barrel" (the liquid surrounds the fiber), "clamshell" (one
        side), or "auto" (the stable state of lowest energy among those the scene admits).
    advancing_angle, receding_angle : float or None
        Contact-angle hysteresis [deg]: receding <= contact_angle <= advancing. Both or neither.
    si : SIScales or None
        The SI scales, when built by :meth:`from_si`; results then carry SI values too.

    Raises
    ------
    ValueError
        Naming the parameter and its allowed range, for NaN or infinite values, volume <= 0,
        contact angles outside [0, 180), bond < 0, a zero or non-3-vector gravity, an unknown
        shape, or inconsistent hysteresis angles.
    """

    volume: float
    contact_angle: float
    bond: float = 0.0
    gravity: tuple = (0.0, 0.0, -1.0)
    shape: str = "barrel"
    advancing_angle: float = None
    receding_angle: float = None
    si: SIScales = None

    def __post_init__(self):
        volume = _finite("volume", self.volume)
        if volume <= 0.0:
            raise ValueError(f"volume must be > 0 (reduced volume V/r^3), got {volume}")
        theta = _angle("contact_angle", self.contact_angle)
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
        adv, rec = self.advancing_angle, self.receding_angle
        if (adv is None) != (rec is None):
            raise ValueError("advancing_angle and receding_angle must be given together")
        if adv is not None:
            adv = _angle("advancing_angle", adv)
            rec = _angle("receding_angle", rec)
            if not rec <= theta <= adv:
                raise ValueError(
                    f"contact angles must satisfy receding_angle <= contact_angle <= "
                    f"advancing_angle, got {rec} <= {theta} <= {adv}")
        object.__setattr__(self, "volume", volume)
        object.__setattr__(self, "contact_angle", theta)
        object.__setattr__(self, "bond", bond)
        object.__setattr__(self, "gravity", tuple(c / norm for c in g))
        object.__setattr__(self, "advancing_angle", adv)
        object.__setattr__(self, "receding_angle", rec)

    @classmethod
    def from_si(cls, fiber_radius, volume, contact_angle, surface_tension=WATER_SURFACE_TENSION,
                density=WATER_DENSITY, gravity=STANDARD_GRAVITY, tilt=0.0, shape="auto",
                advancing_angle=None, receding_angle=None):
        """A scene from SI values, converted once to reduced units.

        Parameters
        ----------
        fiber_radius : float [m], > 0
        volume : float, drop volume [m^3], > 0
        contact_angle : float [deg]
        surface_tension : float [N/m], > 0 (default water, 0.072)
        density : float [kg/m^3], >= 0 (default water, 998)
        gravity : float, acceleration [m/s^2], >= 0 (default 9.81)
        tilt : float, fiber angle from horizontal [deg], in [0, 90]; 90 is a vertical fiber
        shape, advancing_angle, receding_angle : as for Scene

        Returns
        -------
        Scene
            V_R = V / r^3, Bo = rho g r^2 / gamma, the gravity direction
            (-sin tilt, 0, -cos tilt) in the fiber frame (axis x, pointing up the fiber), and
            ``si`` holding the scales.
        """
        r = _finite("fiber_radius", fiber_radius)
        if r <= 0.0:
            raise ValueError(f"fiber_radius must be > 0 [m], got {r}")
        v = _finite("volume", volume)
        if v <= 0.0:
            raise ValueError(f"volume must be > 0 [m^3], got {v}")
        gamma = _finite("surface_tension", surface_tension)
        if gamma <= 0.0:
            raise ValueError(f"surface_tension must be > 0 [N/m], got {gamma}")
        rho = _finite("density", density)
        if rho < 0.0:
            raise ValueError(f"density must be >= 0 [kg/m^3], got {rho}")
        g = _finite("gravity", gravity)
        if g < 0.0:
            raise ValueError(f"gravity must be >= 0 [m/s^2], got {g}")
        tilt = _finite("tilt", tilt)
        if not 0.0 <= tilt <= 90.0:
            raise ValueError(f"tilt must be in [0, 90] degrees from horizontal, got {tilt}")
        t = math.radians(tilt)
        axial = 0.0 if tilt == 0.0 else -math.sin(t)
        across = 0.0 if tilt == 90.0 else -math.cos(t)
        return cls(volume=v / r**3, contact_angle=contact_angle, bond=rho * g * r * r / gamma,
                   gravity=(axial, 0.0, across), shape=shape, advancing_angle=advancing_angle,
                   receding_angle=receding_angle,
                   si=SIScales(fiber_radius=r, surface_tension=gamma, density=rho, gravity=g,
                               tilt=tilt))

    @property
    def has_hysteresis(self):
        """Whether advancing and receding angles were given."""
        return self.advancing_angle is not None

    @property
    def axial_gravity(self):
        """Component of the gravity direction along the fiber axis [-] (0 when bond is 0)."""
        return self.gravity[0] if self.bond > 0.0 else 0.0

    def to_dict(self):
        """JSON-ready dict of the scene."""
        out = asdict(self)
        out["gravity"] = list(self.gravity)
        return out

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
        """Copy with another morphology ("barrel", "clamshell" or "auto")."""
        return replace(self, shape=shape)
