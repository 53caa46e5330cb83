"""Equilibrium: what every solver returns, in reduced units, with SI values when the scene has them.

An Equilibrium keeps the quantities users read (energy, pressure, geometry, morphology,
converged, ...) flat, and groups the records behind them:

- ``estimates`` (:class:`Estimates`): the estimated errors of energy, pressure, wetted length
  and thickness, and how they were obtained (Richardson from the mesh levels, rounding of the
  closed form, the ODE tolerance of shooting);
- ``stability`` (:class:`StabilityRecord`): eigenvalues, verdict, symmetry modes;
- ``solver`` (:class:`SolverRecord`): the mesh solver's steps, resolution and levels.

The names of their fields read directly off the Equilibrium too (``eq.energy_error``,
``eq.eigenvalues``, ``eq.levels``, ...).
"""

import math
from dataclasses import dataclass, field, fields

import numpy as np

#: Reduced quantities, their reduced unit, and the SI conversion: the power of the fiber
#: radius r and of the surface tension gamma they carry.
UNITS = {
    "energy": ("gamma r^2", 2, 1, "J"),
    "pressure": ("gamma/r", -1, 1, "Pa"),
    "volume": ("r^3", 3, 0, "m^3"),
    "area_lv": ("r^2", 2, 0, "m^2"),
    "area_sl": ("r^2", 2, 0, "m^2"),
    "projected_area": ("r^2", 2, 0, "m^2"),
    "length": ("r", 1, 0, "m"),
    "thickness": ("r", 1, 0, "m"),
}

#: The quantities that carry an error estimate.
ESTIMATED = ("energy", "pressure", "length", "thickness")

#: What a result says about the drop, for callers and sweeps to count (Equilibrium.outcome).
OUTCOMES = ("converged", "no equilibrium", "became clamshell", "became barrel", "failed")


@dataclass(frozen=True)
class Estimates:
    """Estimated errors of the reported values, and how they were obtained.

    Attributes
    ----------
    energy_error : float
        Estimated |E - E_exact| [gamma r^2] of the reported energy (NaN: no estimate).
    pressure_error : float
        Estimated error of the reported pressure [gamma / r].
    length_error, thickness_error : float
        Estimated errors of the reported wetted length and thickness [r].
    extrapolated : tuple of str
        The quantities whose reported value is a Richardson extrapolation from the mesh
        levels rather than the finest level's own value (empty: none).
    order : float or None
        Observed order of the energy's convergence over the last three levels [-]
        (None with fewer than three).
    asymptotic : bool or None
        Whether the levels behave like h^2 (observed order within ASYMPTOTIC_ORDER, or two
        levels consistent with the error model); False means the estimates are conservative
        bounds. None where no levels exist (closed form, shooting).
    requested : float or None
        Relative energy accuracy asked for [-].
    met : bool or None
        Whether the estimate meets the request (clam3d.accuracy.MARGIN: with a 5 % margin);
        None when nothing was requested.
    method : str
        How the estimates were made, in words.
    """

    energy_error: float = math.nan
    pressure_error: float = math.nan
    length_error: float = math.nan
    thickness_error: float = math.nan
    extrapolated: tuple = ()
    order: float = None
    asymptotic: bool = None
    requested: float = None
    met: bool = None
    method: str = ""


@dataclass(frozen=True)
class StabilityRecord:
    """The stability verdict of an equilibrium.

    Attributes
    ----------
    eigenvalues : tuple of float
        Lowest eigenvalues of the volume-preserving normal-motion Hessian, symmetry modes
        removed [gamma / r^2] (empty when not computed).
    stable : bool or None
        No negative eigenvalue (None when not computed or not decidable).
    symmetry_modes : dict or None
        Eigenvalue of each exact symmetry mode the solver identified and removed
        ("translation x", "rotation x") [gamma / r^2]: zero in the continuum, O(h^2) on a
        mesh (clam3d.stability).
    edge_length : float or None
        Edge length of the mesh the eigenvalues came from [r] (None: exact, no mesh).
    grid_modes : tuple of (float, float, float)
        (eigenvalue, participation, area fraction) of each mode the mesh solver left out as
        the mesh's, not the liquid's (clam3d.stability, "Grid modes": fewer than
        GRID_MODE_VERTICES vertices over less than GRID_MODE_AREA of the surface)
        [gamma / r^2, vertices, -].
    """

    eigenvalues: tuple = ()
    stable: bool = None
    symmetry_modes: dict = None
    edge_length: float = None
    grid_modes: tuple = ()


@dataclass(frozen=True)
class SolverRecord:
    """What the mesh solver did.

    Attributes
    ----------
    gradient_steps, newton_steps : int
        Projected-gradient steps; Newton steps with a freshly factorised Hessian.
    chord_steps : int
        Steps with a reused factorisation (clam3d.newton: close to the solution).
    newton_residuals : tuple of float
        KKT residual after each Newton or chord step [gamma / r].
    edge_length : float or None
        Edge length at the fiber of the finest level [r].
    grade : float
        Growth of the edge length with the distance from the axis (clam3d.mesh.Sizing) [-].
    tol : float or None
        KKT residual the final level was converged to [gamma / r].
    levels : tuple of dict
        Per-resolution results of nested iteration, coarsest first.
    sizing : clam3d.mesh.Sizing or None
        The finest level's target edge lengths (to continue at the same resolution).
    """

    gradient_steps: int = 0
    newton_steps: int = 0
    newton_residuals: tuple = ()
    edge_length: float = None
    chord_steps: int = 0
    grade: float = 0.0
    tol: float = None
    levels: tuple = ()
    sizing: object = None


@dataclass(frozen=True)
class Equilibrium:
    """An equilibrium drop on a fiber (or the statement that there is none), reduced units.

    Lengths in fiber radii r, energies in gamma r^2, pressures in gamma / r, angles in degrees.

    Attributes
    ----------
    energy : float
        E = A_LV - cos(theta) A_SL + Bo G [gamma r^2] (G the height integral, only with
        gravity). For the mesh method the best estimate: the finest level's value, or its
        Richardson extrapolation when ``estimates.extrapolated`` says so.
    pressure : float
        Laplace pressure, the volume constraint's Lagrange multiplier [gamma / r]. With
        gravity it varies with height h as p - Bo h: the mesh method reports it at h = 0 (the
        fiber axis for gravity across the fiber, x = 0 along it), vertical_shooting at the
        bottom contact line.
    volume : float
        Liquid volume [r^3].
    area_lv, area_sl : float
        Liquid-vapour and wetted (solid-liquid) areas [r^2] (the finest mesh's).
    length : float
        Wetted length: extent of the contact line along the fiber axis [r].
    thickness : float
        Largest distance of the liquid surface from the fiber surface [r].
    morphology : str
        "barrel" (contact loops around the fiber), "clamshell" (one loop not around it),
        "rolled up", "other", or "none" when no static state exists (method "slides").
    converged : bool
        Whether the method reached its tolerance and, when an accuracy was requested, the
        accuracy.
    residual : float
        The residual it reached (KKT residual [gamma / r] for the mesh; contact-angle
        mismatch [rad] for shooting; relative volume mismatch for the closed form).
    iterations : int
    wall_time : float
        Seconds spent [s].
    method : str
        Which method produced it ("closed_form", "vertical_shooting", "mesh", "slides", ...).
    reason : str
        Why that method, and how it ended.
    effects : tuple of str
        The physical effects the method included (e.g. "surface tension", "wetting",
        "gravity", "hysteresis").
    outcome : str
        What the result says about the drop, one of OUTCOMES: "converged" (an equilibrium),
        "no equilibrium" (the drop slides or falls off), "became clamshell" / "became
        barrel" (the shape asked for turned into the other; the equilibrium returned is the
        other), "failed" (a numerical failure, said in ``reason``).
    vertices : (n, 3) float64 or None
        Mesh of the liquid-vapour surface [r] (None when no mesh was built).
    faces : (m, 3) int64 or None
        Triangles, oriented out of the liquid.
    contact_loops : tuple of (k,) int64 arrays
        Ordered vertex indices of each contact loop.
    centroid : (3,) float or None
        Centre of mass of the liquid [r].
    projected_area : float or None
        Shadow of the liquid (fiber excluded) on the plane holding the fiber and gravity [r^2].
    events : tuple of str
        What happened on the way (e.g. "rolled up: the barrel's surface reached the fiber").
    contact_angles : tuple of float
        Contact angle at each contact loop, ordered along x [deg] (differs between loops only
        with hysteresis).
    scene : clam3d.Scene or None
        The scene solved.
    sliding_volume : float or None
        Largest V_R that contact-angle hysteresis holds on a vertical fiber [r^3].
    estimates : Estimates
        Error estimates (``energy_error``, ``pressure_error``, ``length_error``,
        ``thickness_error``, ``energy_extrapolated`` read off the Equilibrium too).
    stability : StabilityRecord
        ``eigenvalues``, ``stable``, ``symmetry_modes``, ``grid_modes``.
    solver : SolverRecord
        ``gradient_steps``, ``newton_steps``, ``newton_residuals``, ``edge_length``, ``tol``,
        ``levels``.
    candidates : tuple of dict
        shape="auto": every candidate compared (morphology, energy, energy_error, stable,
        converged, method, outcome); empty otherwise.
    last_state : Equilibrium or None
        Outcome "no equilibrium" from a branch's end (clam3d.outcomes): the last equilibrium
        on the branch before its end, the drop on the verge (at the finer resolution of
        clam3d.limits); None otherwise.
    """

    energy: float
    pressure: float
    volume: float
    area_lv: float
    area_sl: float
    length: float
    thickness: float
    morphology: str
    converged: bool
    residual: float
    iterations: int
    wall_time: float
    method: str
    reason: str
    effects: tuple = ()
    outcome: str = None
    vertices: np.ndarray = None
    faces: np.ndarray = None
    contact_loops: tuple = ()
    centroid: tuple = None
    projected_area: float = None
    events: tuple = ()
    contact_angles: tuple = ()
    scene: object = None
    sliding_volume: float = None
    estimates: Estimates = field(default_factory=Estimates)
    stability: StabilityRecord = field(default_factory=StabilityRecord)
    solver: SolverRecord = field(default_factory=SolverRecord)
    candidates: tuple = ()
    last_state: object = field(default=None, repr=False)

    def __post_init__(self):
        if self.outcome is None:
            object.__setattr__(self, "outcome", "converged" if self.converged else "failed")
        if self.outcome not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES}, got {self.outcome!r}")

    # the grouped records' fields, read off the Equilibrium
    energy_error = property(lambda self: self.estimates.energy_error,
                            doc="Estimated |E - E_exact| [gamma r^2].")
    pressure_error = property(lambda self: self.estimates.pressure_error,
                              doc="Estimated error of the pressure [gamma / r].")
    length_error = property(lambda self: self.estimates.length_error,
                            doc="Estimated error of the wetted length [r].")
    thickness_error = property(lambda self: self.estimates.thickness_error,
                               doc="Estimated error of the thickness [r].")
    energy_extrapolated = property(lambda self: "energy" in self.estimates.extrapolated,
                                   doc="Whether the energy is a Richardson extrapolation.")
    eigenvalues = property(lambda self: self.stability.eigenvalues,
                           doc="Lowest eigenvalues, symmetry modes removed [gamma / r^2].")
    stable = property(lambda self: self.stability.stable, doc="Stability verdict or None.")
    symmetry_modes = property(lambda self: self.stability.symmetry_modes,
                              doc="Eigenvalue of each removed symmetry mode [gamma / r^2].")
    grid_modes = property(lambda self: self.stability.grid_modes,
                          doc="(eigenvalue, participation, area fraction) of each grid mode "
                              "left out of the eigenvalues.")
    gradient_steps = property(lambda self: self.solver.gradient_steps)
    newton_steps = property(lambda self: self.solver.newton_steps)
    chord_steps = property(lambda self: self.solver.chord_steps)
    newton_residuals = property(lambda self: self.solver.newton_residuals)
    edge_length = property(lambda self: self.solver.edge_length,
                           doc="Edge length at the fiber of the finest mesh level [r].")
    tol = property(lambda self: self.solver.tol, doc="KKT residual asked for [gamma / r].")
    levels = property(lambda self: self.solver.levels, doc="Per-level records, coarsest first.")

    def interval(self):
        """(low, high) of the energy [gamma r^2]: energy -+ energy_error (NaN error: unknown)."""
        err = self.energy_error
        return (self.energy - err, self.energy + err)

    def si(self):
        """SI values of the dimensional outputs, or {} when the scene has no SI scales.

        Returns
        -------
        dict
            ``{name_si: value}`` with energy [J], pressure [Pa], volume [m^3], areas [m^2],
            lengths [m] and ``centroid_si`` [m], from value * r^a * gamma^b; the error
            estimates likewise (``energy_error_si``, ...).
        """
        units = getattr(self.scene, "si", None)
        if units is None:
            return {}
        r, gamma = units.fiber_radius, units.surface_tension
        out = {}
        for name, (_, pr, pg, _) in UNITS.items():
            value = getattr(self, name)
            out[f"{name}_si"] = None if value is None else value * r**pr * gamma**pg
        for name in ESTIMATED:
            _, pr, pg, _ = UNITS[name]
            out[f"{name}_error_si"] = getattr(self, f"{name}_error") * r**pr * gamma**pg
        out["centroid_si"] = None if self.centroid is None else tuple(c * r for c in self.centroid)
        return out

    def to_dict(self):
        """JSON-ready dict: plain floats, ints, strings and lists; SI values included.

        The grouped records are nested dicts (``estimates``, ``stability``, ``solver``); the
        error estimates appear at the top level too. The mesh (vertices, faces, contact
        loops) is included as nested lists when present.
        """
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "scene":
                value = None if value is None else value.to_dict()
            elif f.name == "last_state" and value is not None:
                value = {k: v for k, v in value.to_dict().items()
                         if k not in ("vertices", "faces", "contact_loops")}
            elif f.name in ("estimates", "stability", "solver"):
                value = {g.name: getattr(value, g.name) for g in fields(value)}
            out[f.name] = _plain(value)
        for name in ESTIMATED:
            out[f"{name}_error"] = _plain(getattr(self, f"{name}_error"))
        out["energy_extrapolated"] = self.energy_extrapolated
        out.update({k: _plain(v) for k, v in self.si().items()})
        return out

    def to_frame(self):
        """One-row pandas DataFrame of the scalar results, units in the column names."""
        import pandas as pd

        row = {}
        for name in ("energy", "pressure", "volume", "area_lv", "area_sl", "length", "thickness",
                     "projected_area"):
            unit = UNITS[name][0]
            row[f"{name} [{unit}]"] = _nan_if_none(getattr(self, name))
            if name in ESTIMATED:
                row[f"{name}_error [{unit}]"] = getattr(self, f"{name}_error")
        if self.centroid is not None:
            for axis, c in zip("xyz", self.centroid):
                row[f"centroid_{axis} [r]"] = c
        for key, value in self.si().items():
            if key == "centroid_si":
                if value is not None:
                    for axis, c in zip("xyz", value):
                        row[f"centroid_{axis} [m]"] = c
                continue
            base = key[:-3].replace("_error", "")
            row[f"{key} [{UNITS[base][3]}]"] = _nan_if_none(value)
        row.update({"energy_extrapolated": self.energy_extrapolated,
                    "accuracy_requested": _nan_if_none(self.estimates.requested),
                    "morphology": self.morphology, "stable": self.stable,
                    "converged": self.converged, "outcome": self.outcome,
                    "residual": self.residual, "method": self.method,
                    "wall_time [s]": self.wall_time})
        return pd.DataFrame([row])


def _nan_if_none(value):
    return math.nan if value is None else value


def _plain(value):
    """Convert numpy scalars/arrays and tuples to JSON-ready Python values (NaN -> None)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
