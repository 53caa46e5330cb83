"""Surface Evolver datafiles for a scene, and a driver that evolves them with evolver-nox.

The datafile poses exactly the problem clam3d solves, in Evolver's own terms:

- the liquid-vapour surface as facets (tension 1); the fiber is constraint 1, y^2 + z^2 = 1,
  holding the contact-line vertices and edges;
- the wetted area enters as constraint 1's edge energy -cos(theta) x (y dz - z dy), whose
  integral over the contact line is -cos(theta) A_SL (the same contact-line integral as
  clam3d's, on Evolver's straight edges);
- the volume as a fixed quantity, the flux of (x, 0, 0) through the facets (the fiber wall
  carries none), so its Lagrange multiplier is the Laplace pressure;
- gravity, only when bond > 0, as the flux of an axial field whose divergence is the height;
- constraint 2, one-sided, keeps every other vertex outside the fiber.

Its ``fd_run`` command relaxes (gradient steps, equiangulation, vertex averaging, Hessian
steps) at the starting resolution and after each of ``levels`` refinements, printing one
``FDROP`` line per level that :func:`run_evolver` parses.
"""

import math
import re
import shutil
import subprocess
import time

import numpy as np

from .mesh import boundary_edges
from .start import barrel_start, clamshell_start

EVOLVER = "evolver"

_SCRIPT = """
fd_lev := 0
fd_report := { printf "FDROP %d %d %.15g %.15g %.15g %.15g %.15g\\n", fd_lev, facet_count, total_energy, vol.pressure, vol.value, max(vertex, sqrt(y^2 + z^2)) - 1, max(vertex where on_constraint 1, x) - min(vertex where on_constraint 1, x) }
fd_relax := { g GSTEPS; u; V; g GSTEPS; u; V; g GSTEPS; hessian_seek; hessian; hessian }
fd_run := { fd_lev := 0; fd_relax; fd_report; for ( fd_lev := 1 ; fd_lev <= LEVELS ; fd_lev += 1 ) { r; u; fd_relax; fd_report } }
"""


def start_mesh(scene, edge_length):
    """The starting surface of a scene: the exact barrel revolved, or a clamshell cap.

    A clamshell is placed on the side gravity pulls it to (below the fiber by default);
    where gravity is along the fiber, or off, below it.
    """
    if scene.shape == "barrel":
        return barrel_start(scene.volume, scene.contact_angle, edge_length)
    g = np.asarray(scene.gravity, dtype=np.float64)
    side = g[1:] if np.hypot(g[1], g[2]) > 1e-12 else np.array([0.0, -1.0])
    return clamshell_start(scene.volume, scene.contact_angle, edge_length, side=side)


def to_evolver(scene, path, edge_length=None, mesh=None, levels=3, gradient_steps=50):
    """Write a Surface Evolver datafile for ``scene``.

    Parameters
    ----------
    scene : clam3d.Scene
    path : str or path-like
        Output ``.fe`` file.
    edge_length : float, optional
        Edge length of the starting mesh [r]; default a tenth of the drop's size.
    mesh : clam3d.mesh.Mesh, optional
        Starting surface (e.g. a clam3d result's mesh); default :func:`start_mesh`.
    levels : int
        Refinements performed by the datafile's ``fd_run`` command.
    gradient_steps : int
        Gradient steps per relaxation stage in ``fd_run``.

    Returns
    -------
    str
        The path written. Run it with ``evolver file.fe`` and type ``fd_run``, or use
        :func:`run_evolver`.
    """
    if mesh is None:
        h = edge_length if edge_length is not None else 0.1 * np.cbrt(scene.volume)
        mesh = start_mesh(scene, h)
    write_datafile(path, mesh.vertices, mesh.faces, mesh.on_fiber, scene.contact_angle,
                   scene.volume, bond=scene.bond, gravity=scene.gravity, levels=levels,
                   gradient_steps=gradient_steps)
    return str(path)


def write_datafile(path, vertices, faces, on_fiber, contact_angle, volume, bond=0.0,
                   gravity=(0.0, 0.0, -1.0), levels=3, gradient_steps=50):
    """Write the datafile for a surface given as arrays.

    Parameters
    ----------
    vertices : (n, 3) float64
        Liquid-vapour surface [r]; faces (m, 3) int64 oriented out of the liquid.
    on_fiber : (n,) bool
        Contact-line vertices.
    contact_angle : float [deg]; volume : float [r^3]; bond : float [-];
    gravity : (3,) float, direction (normalised here).
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    on_fiber = np.asarray(on_fiber, dtype=bool)
    edges, face_edges = _edges(faces)
    contact_dir = boundary_edges(faces)
    contact = np.zeros(len(edges), dtype=bool)
    key = {tuple(sorted(e)): i for i, e in enumerate(edges.tolist())}
    for e in contact_dir.tolist():
        contact[key[tuple(sorted(e))]] = True

    # Orientation of the contact-line integral of x dphi along the faces' boundary: the
    # sign that makes it +A_SL for this mesh (barrel loops and clamshell loops differ).
    e = edges[contact]
    phi = np.arctan2(vertices[:, 2], vertices[:, 1])
    dphi = np.angle(np.exp(1j * (phi[e[:, 1]] - phi[e[:, 0]])))
    xsum = np.sum(0.5 * (vertices[e[:, 0], 0] + vertices[e[:, 1], 0]) * dphi)
    sign = 1.0 if xsum > 0 else -1.0

    g = np.asarray(gravity, dtype=np.float64)
    g = g / np.linalg.norm(g)
    lines = [
        "// fiberdrop: liquid drop on a fiber of unit radius along x (reduced units)",
        f"PARAMETER angle = {float(contact_angle)!r}  // Young contact angle [deg]",
        f"#define WET ({sign:+.0f}*cos(angle*pi/180))",
        "",
        f"quantity vol fixed = {float(volume)!r} method facet_vector_integral global",
        "vector_integrand:", "q1: x", "q2: 0", "q3: 0", "",
    ]
    if bond > 0:
        f = f"-({float(g[0])!r}*x^2/2 + {float(g[1])!r}*x*y + {float(g[2])!r}*x*z)"
        lines += [f"quantity grav energy modulus {float(bond)!r} method facet_vector_integral"
                  " global", "vector_integrand:", f"q1: {f}", "q2: 0", "q3: 0", ""]
    lines += [
        "constraint 1  // the fiber wall; edge energy -cos(theta) x dphi on the contact line",
        "formula: y^2 + z^2 = 1",
        "energy:", "e1: 0", "e2: WET*x*z", "e3: -WET*x*y", "",
        "constraint 2 nonnegative  // liquid stays outside the fiber",
        "formula: y^2 + z^2 - 1", "",
        "vertices",
    ]
    for i, (x, y, z) in enumerate(vertices, start=1):
        tag = "constraint 1" if on_fiber[i - 1] else "constraint 2"
        lines.append(f"{i} {float(x)!r} {float(y)!r} {float(z)!r} {tag}")
    lines += ["", "edges"]
    for i, (a, b) in enumerate(edges, start=1):
        lines.append(f"{i} {a + 1} {b + 1}" + (" constraint 1" if contact[i - 1] else ""))
    lines += ["", "faces"]
    for i, fe in enumerate(face_edges, start=1):
        lines.append(f"{i} {fe[0]} {fe[1]} {fe[2]}")
    script = _SCRIPT.replace("GSTEPS", str(int(gradient_steps))).replace("LEVELS", str(int(levels)))
    lines += ["", "read", script]
    with open(path, "w") as fh:
        fh.write("\n".join(lines))
    return str(path)


def _edges(faces):
    """Unique edges (k, 2) and each face's edges as signed 1-based Evolver ids (m, 3).

    Every edge is stored in the direction of the first face that uses it, so a boundary
    (contact-line) edge runs the way its face's boundary does; Evolver integrates the
    constraint energy along the stored direction.
    """
    m = len(faces)
    half = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    order = np.arange(3 * m).reshape(3, m).T.ravel()  # half-edges face by face
    key = np.sort(half, axis=1)
    _, first, inverse = np.unique(key[order], axis=0, return_index=True, return_inverse=True)
    edges = half[order][first]
    ids = np.empty(3 * m, dtype=np.int64)
    ids[order] = inverse.ravel()
    signed = np.where(half[:, 0] == edges[ids, 0], ids + 1, -(ids + 1))
    return edges, np.stack([signed[:m], signed[m:2 * m], signed[2 * m:]], axis=1)


def evolver_available(executable=EVOLVER):
    """Whether Surface Evolver is on PATH."""
    return shutil.which(executable) is not None


def run_evolver(path, timeout=900.0, executable=EVOLVER, commands="fd_run"):
    """Evolve a datafile written by :func:`to_evolver`; one record per refinement level.

    ``commands`` are typed at Evolver's prompt (one per line; default the datafile's
    ``fd_run``); every ``FDROP`` line they print becomes a record.

    Returns
    -------
    list of dict
        ``level, facets, energy, pressure, volume, thickness, length`` per level (reduced
        units), and ``wall_time`` [s], the whole run's, on the last record.

    Raises
    ------
    FileNotFoundError
        If Evolver is not installed (Debian package evolver-nox).
    RuntimeError
        If it printed no result (its output's tail is in the message).
    """
    exe = shutil.which(executable)
    if exe is None:
        raise FileNotFoundError(f"{executable} not found on PATH (Debian package evolver-nox)")
    t0 = time.perf_counter()
    proc = subprocess.run([exe, "-x", str(path)], input=f"{commands}\nq\n",
                          capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - t0
    rows = []
    for match in re.finditer(r"^FDROP (.*)$", proc.stdout, re.M):
        f = match.group(1).split()
        rows.append({"level": int(f[0]), "facets": int(f[1]), "energy": _number(f[2]),
                     "pressure": _number(f[3]), "volume": _number(f[4]),
                     "thickness": _number(f[5]), "length": _number(f[6])})
    if not rows:
        raise RuntimeError(f"Evolver printed no result:\n{proc.stdout[-2000:]}{proc.stderr[-500:]}")
    rows[-1]["wall_time"] = wall
    return rows


def _number(text):
    """A number Evolver printed; its "(NaN)" and "(inf)" (a run that diverged) become nan, inf."""
    word = text.strip("()").lower()
    if word in ("nan", "-nan"):
        return math.nan
    return float(word)
