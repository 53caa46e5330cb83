"""Surface meshes to PLY, OBJ and legacy VTK files (plain text, no extra dependency)."""

import numpy as np

FORMATS = ("ply", "obj", "vtk")


def write_mesh(path, vertices, faces, format=None):
    """Write a triangulated surface.

    Parameters
    ----------
    path : str or path-like
        Output file. The format is taken from its suffix unless ``format`` is given.
    vertices : (n, 3) float64
        Vertex positions [fiber radii, or whatever unit the caller uses].
    faces : (m, 3) int64
        Triangles (0-based vertex indices).
    format : {"ply", "obj", "vtk"}, optional

    Returns
    -------
    str
        The format written.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices must have shape (n, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (m, 3), got {faces.shape}")
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError("faces must index vertices (0 <= index < number of vertices)")
    fmt = (format or str(path).rsplit(".", 1)[-1]).lower()
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS} (or a path ending in one), got {fmt!r}")
    writer = {"ply": _ply, "obj": _obj, "vtk": _vtk}[fmt]
    with open(path, "w") as fh:
        fh.write(writer(vertices, faces))
    return fmt


def _vertex_lines(vertices, prefix=""):
    return "".join(f"{prefix}{x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in vertices)


def _ply(vertices, faces):
    head = (
        "ply\nformat ascii 1.0\ncomment fiberdrop liquid-vapour surface\n"
        f"element vertex {len(vertices)}\nproperty double x\nproperty double y\n"
        f"property double z\nelement face {len(faces)}\n"
        "property list uchar int vertex_indices\nend_header\n"
    )
    return head + _vertex_lines(vertices) + "".join(f"3 {a} {b} {c}\n" for a, b, c in faces)


def _obj(vertices, faces):
    return ("# fiberdrop liquid-vapour surface\n" + _vertex_lines(vertices, "v ")
            + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))


def _vtk(vertices, faces):
    head = (
        "# vtk DataFile Version 3.0\nfiberdrop liquid-vapour surface\nASCII\n"
        f"DATASET POLYDATA\nPOINTS {len(vertices)} double\n"
    )
    polys = f"POLYGONS {len(faces)} {4 * len(faces)}\n"
    return head + _vertex_lines(vertices) + polys + "".join(f"3 {a} {b} {c}\n" for a, b, c in faces)
