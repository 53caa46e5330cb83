"""What a sweep runs at each point: named tasks, each an importable function point -> outputs.

A task function takes one point, a dict of JSON-able inputs (numbers, strings, bools, None,
lists), and returns a dict with

- ``status`` (str): "ok" for an answer; anything else ("failed", "not converged", ...) is a
  stated failure, stored with its reason and rerun only when asked (``retry_failed``);
- ``value`` (float or None) and ``uncertainty`` (float or None: not estimated) in the task's
  units;
- ``reason`` (str): how the answer was reached, or why there is none;
- any other JSON-able fields, stored as the row's outputs.

A function that raises is stored with status "error" and the exception as its reason. Task
functions live at module level so that they pickle by reference: a worker process or a Dask
worker imports them (so the cluster's workers must have fiberdrop installed).

Registered tasks (:data:`TASKS`):

- "barrel": Carroll's closed-form barrel at Bo = 0 (value: energy [gamma r^2]); cheap.
- "solve": :func:`clam3d.solve` on the Scene the point describes (value: energy [gamma r^2],
  uncertainty: the Richardson estimate of the finest level's energy error when the mesh solver
  ran two levels or more).
- "detach": :func:`clam3d.detachment_volume` (value: V_R,critical [-] and its uncertainty).
- "map": one curve of a morphology map at one contact angle (:func:`fits.maps.map_point`;
  value: the first crossing's V_R [-], all of them in ``crossings``).
- "sleep": waits, then returns its index; never physics. It exercises the machinery (resume
  after a kill, interrupts, the Dask path) at a controlled speed.

Morphology maps (:func:`fits.morphology_map`) are rows of the task "map": inputs ``bond``
[-], ``contact_angle`` [deg] and ``curve`` ("barrel limit", "clamshell limit", "equal
energy"), value the curve's first V_R [-] with its uncertainty, outputs ``kind`` (how it was
located), ``crossings`` (every crossing), ``windows`` (the stable windows of a limit) and
``solves``; an equal-energy point may have ``within``, the volume intervals where both shapes
are stable (from the limit points), to which its search is held.
"""

import math
import time
from dataclasses import dataclass, field
from typing import Callable


@dataclass(frozen=True)
class Task:
    """A named task: its function, its inputs and how to check them.

    Attributes
    ----------
    name : str
        The name points are stored under (part of each point's identity).
    function : callable
        point (dict) -> outputs (dict), at module level (pickled by reference).
    required : tuple of str or None
        Inputs a point must have; None for a task without a declared schema (any inputs).
    defaults : dict
        Optional inputs and the values a point takes when it does not give them.
    optional : tuple of str
        Optional inputs without a default: part of a point's identity only when it gives
        them (an input added to a task later, so that the points stored before keep their
        identity).
    unkeyed : tuple of str
        Inputs that change how long a point may take, not what it answers (time budgets):
        stored with the point, left out of its identity.
    check : callable or None
        check(point) raises ValueError naming a bad input; run in the sweeping process before
        anything is submitted.
    available : callable or None
        available() raises NotImplementedError when the task cannot run in this installation.
    """

    name: str
    function: Callable
    required: tuple = None
    defaults: dict = field(default_factory=dict)
    optional: tuple = ()
    unkeyed: tuple = ()
    check: Callable = None
    available: Callable = None

    def prepare(self, point):
        """The point with its defaults filled in and its values canonical; checked.

        Raises
        ------
        ValueError
            For a point that is not a dict, unknown or missing inputs, or values out of range.
        """
        from .store import canonical

        if not isinstance(point, dict):
            raise ValueError(f"a point must be a dict of inputs, got {type(point).__name__}")
        if self.required is not None:
            allowed = set(self.required) | set(self.defaults) | set(self.optional)
            unknown = sorted(set(point) - allowed)
            if unknown:
                raise ValueError(f"unknown input {unknown[0]!r} for task {self.name!r} "
                                 f"(inputs: {', '.join(sorted(allowed))})")
            missing = [k for k in self.required if k not in point]
            if missing:
                raise ValueError(f"task {self.name!r} needs input {missing[0]!r}")
        full = {**self.defaults, **point}
        out = {str(k): canonical(v, str(k)) for k, v in full.items()}
        if self.check is not None:
            self.check(out)
        return out


def _positive(point, name, allow_none=False):
    value = point[name]
    if allow_none and value is None:
        return
    if not isinstance(value, float) or not value > 0:
        raise ValueError(f"{name} must be a number > 0, got {value!r}")


def _angle(point, name="contact_angle", upper=180.0):
    value = point[name]
    if not isinstance(value, float) or not 0.0 <= value < upper:
        raise ValueError(f"{name} must be in [0, {upper:g}) deg, got {value!r}")


def _check_barrel(point):
    _positive(point, "volume")
    _angle(point)


def barrel_point(point):
    """The closed-form barrel (Bo = 0) of ``volume`` [-] and ``contact_angle`` [deg].

    Value: the energy [gamma r^2]; uncertainty None (the closed form is exact to ~1e-13,
    README). Outputs: apex radius n, wetted length, pressure, thickness, has_inflection.
    """
    import barrel

    b = barrel.from_volume(point["volume"], point["contact_angle"])
    return {"status": "ok", "value": float(b.energy), "uncertainty": None,
            "reason": "Carroll's closed form", "n": float(b.n), "length": float(b.length),
            "pressure": float(b.pressure), "thickness": float(b.thickness),
            "has_inflection": bool(b.has_inflection)}


def gravity_from_tilt(tilt):
    """Direction of gravity for a fiber ``tilt`` [deg] from horizontal (fiber axis x)."""
    t = math.radians(tilt)
    return (0.0 if tilt == 0.0 else -math.sin(t), 0.0, 0.0 if tilt == 90.0 else -math.cos(t))


_SCENE_INPUTS = ("volume", "contact_angle", "bond", "shape", "advancing_angle", "receding_angle")


def _scene(point):
    from clam3d import Scene

    if not isinstance(point["tilt"], float) or not 0.0 <= point["tilt"] <= 90.0:
        raise ValueError(f"tilt must be in [0, 90] deg from horizontal, got {point['tilt']!r}")
    return Scene(gravity=gravity_from_tilt(point["tilt"]),
                 **{k: point[k] for k in _SCENE_INPUTS})


def _check_solve(point):
    _scene(point)
    if point["method"] not in ("auto", "closed_form", "vertical_shooting", "mesh"):
        raise ValueError(f"method must be auto, closed_form, vertical_shooting or mesh, "
                         f"got {point['method']!r}")
    _positive(point, "edge_length", allow_none=True)
    _positive(point, "max_time", allow_none=True)


def solve_point(point):
    """:func:`clam3d.solve` on the point's Scene (reduced units).

    Value: the energy [gamma r^2]. Uncertainty: |E_h - E_2h| / 3 of the mesh solver's two
    finest levels (the h^2 Richardson estimate of the finest level's error), None for one
    level, 0 for the closed form. Status "ok" when converged, else "not converged". A scene
    with no static state (it slides) is an answer: status "ok", value None.
    """
    import clam3d

    options = {k: point[k] for k in ("edge_length", "max_time") if point[k] is not None}
    eq = clam3d.solve(_scene(point), method=point["method"], **options)
    uncertainty = None
    if eq.method == "closed_form":
        uncertainty = 0.0
    elif len(eq.levels) >= 2:
        uncertainty = abs(eq.levels[-1]["energy"] - eq.levels[-2]["energy"]) / 3.0
    value = None if eq.method == "slides" else float(eq.energy)
    return {"status": "ok" if eq.converged else "not converged", "value": value,
            "uncertainty": uncertainty, "reason": eq.reason, "method": eq.method,
            "morphology": eq.morphology, "pressure": eq.pressure, "length": eq.length,
            "thickness": eq.thickness, "stable": eq.stable, "residual": eq.residual,
            "events": list(eq.events), "solver_wall_time": eq.wall_time}


def _check_detach(point):
    _angle(point)
    _positive(point, "bond")
    _positive(point, "tolerance")
    _positive(point, "max_time", allow_none=True)


def _detach_available():
    import clam3d

    if not hasattr(clam3d, "detachment_volume"):
        raise NotImplementedError("the 'detach' task needs clam3d.detachment_volume, which "
                                  "this installation's clam3d does not have")


def detach_point(point):
    """:func:`clam3d.detachment_volume` at ``contact_angle`` [deg] and ``bond`` [-].

    Value: V_R,critical [-] and its uncertainty [-]. Status "failed" for the kind "failed",
    else "ok" for a converged limit and "not converged" for one that is not. Outputs: the limit's ``kind``
    ("fold", "topological change", "lost stability", ...), ``converged``, ``solves``,
    ``solver_wall_time`` [s] and a summary of the last equilibrium (``last``).
    """
    import clam3d

    options = {"tolerance": point["tolerance"]}
    if point["max_time"] is not None:
        options["max_time"] = point["max_time"]
    limit = clam3d.detachment_volume(point["contact_angle"], point["bond"], **options)
    if limit.kind == "failed":
        status = "failed"
    else:
        status = "ok" if limit.converged else "not converged"
    last = None
    if limit.last is not None:
        last = {name: getattr(limit.last, name) for name in
                ("morphology", "energy", "pressure", "volume", "thickness", "length", "stable",
                 "method", "converged")}
    return {"status": status, "value": limit.value, "uncertainty": limit.uncertainty,
            "reason": limit.reason, "kind": limit.kind, "converged": bool(limit.converged),
            "solves": int(limit.solves), "solver_wall_time": float(limit.wall_time),
            "last": last}


def _check_map(point):
    from .maps import map_points

    from .maps import check_within

    map_points(point["bond"], [point["contact_angle"]],
               (point["volume_min"], point["volume_max"]), tolerance=point["tolerance"],
               curves=(point["curve"],))
    _positive(point, "max_time", allow_none=True)
    if "within" in point:
        if point["curve"] != "equal energy":
            raise ValueError("within (the volumes where both shapes are stable) is an input "
                             f"of the equal-energy curve only, not of {point['curve']!r}")
        check_within(point["within"], (point["volume_min"], point["volume_max"]))


def map_point(point):
    """A morphology-map point (fits.maps.map_point): one curve at one contact angle."""
    from .maps import map_point as compute

    return compute(point)


def _check_sleep(point):
    if not isinstance(point["index"], float):
        raise ValueError(f"index must be a number, got {point['index']!r}")
    if not isinstance(point["seconds"], float) or not 0.0 <= point["seconds"] <= 3600.0:
        raise ValueError(f"seconds must be in [0, 3600], got {point['seconds']!r}")
    if not isinstance(point["fail"], bool):
        raise ValueError(f"fail must be true or false, got {point['fail']!r}")


def sleep_point(point):
    """Wait ``seconds`` [s], then return ``index`` as the value (status "failed" if ``fail``)."""
    time.sleep(point["seconds"])
    if point["fail"]:
        return {"status": "failed", "value": None, "uncertainty": None,
                "reason": "asked to fail"}
    return {"status": "ok", "value": point["index"], "uncertainty": 0.0, "reason": "slept"}


#: The registered tasks, by name.
TASKS = {
    "barrel": Task("barrel", barrel_point, required=("volume", "contact_angle"),
                   check=_check_barrel),
    "solve": Task("solve", solve_point, required=("volume", "contact_angle"),
                  defaults={"bond": 0.0, "shape": "barrel", "tilt": 0.0,
                            "advancing_angle": None, "receding_angle": None, "method": "auto",
                            "edge_length": None, "max_time": None},
                  unkeyed=("max_time",), check=_check_solve),
    "detach": Task("detach", detach_point, required=("contact_angle", "bond"),
                   defaults={"tolerance": 0.01, "max_time": None},
                   unkeyed=("max_time",), check=_check_detach, available=_detach_available),
    "map": Task("map", map_point, required=("bond", "contact_angle", "curve"),
                defaults={"volume_min": 2.0, "volume_max": 1000.0, "tolerance": 0.02,
                          "max_time": None},
                optional=("within",), unkeyed=("max_time",), check=_check_map),
    "sleep": Task("sleep", sleep_point, required=("index",),
                  defaults={"seconds": 0.1, "fail": False}, unkeyed=("seconds",),
                  check=_check_sleep),
}


def get_task(task):
    """The :class:`Task` for a registered name, a Task, or a module-level function.

    A plain function becomes a task named "module.qualname" that takes any inputs.

    Raises
    ------
    ValueError
        For an unknown name or something that is not a function.
    """
    if isinstance(task, Task):
        return task
    if isinstance(task, str):
        if task not in TASKS:
            raise ValueError(f"task must be one of {', '.join(sorted(TASKS))} or a function, "
                             f"got {task!r}")
        return TASKS[task]
    if callable(task) and hasattr(task, "__qualname__"):
        if "<locals>" in task.__qualname__ or task.__qualname__ == "<lambda>":
            raise ValueError("task must be a module-level function (workers import it by name)")
        return Task(f"{task.__module__}.{task.__qualname__}", task)
    raise ValueError(f"task must be a task name or a function, got {task!r}")
