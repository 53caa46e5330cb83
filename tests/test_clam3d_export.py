"""Exported surfaces load back; the Evolver datafile evolves to the exact barrel."""

import math

import numpy as np
import pytest

import barrel
from clam3d.evolver import evolver_available, run_evolver, to_evolver
from clam3d.export import write_mesh
from clam3d.scene import Scene
from clam3d.start import barrel_start, clamshell_start, mesh_volume


def read_ply(path):
    lines = open(path).read().splitlines()
    nv = int(next(line for line in lines if line.startswith("element vertex")).split()[-1])
    nf = int(next(line for line in lines if line.startswith("element face")).split()[-1])
    body = lines[lines.index("end_header") + 1:]
    v = np.array([[float(t) for t in line.split()] for line in body[:nv]])
    f = np.array([[int(t) for t in line.split()[1:]] for line in body[nv:nv + nf]])
    assert all(line.split()[0] == "3" for line in body[nv:nv + nf])
    return v, f


def read_obj(path):
    v, f = [], []
    for line in open(path):
        tag, *rest = line.split() or [""]
        if tag == "v":
            v.append([float(t) for t in rest])
        elif tag == "f":
            f.append([int(t) - 1 for t in rest])
    return np.array(v), np.array(f)


def read_vtk(path):
    tokens = open(path).read().split()
    i = tokens.index("POINTS")
    nv = int(tokens[i + 1])
    v = np.array(tokens[i + 3:i + 3 + 3 * nv], dtype=float).reshape(nv, 3)
    j = tokens.index("POLYGONS")
    nf = int(tokens[j + 1])
    f = np.array(tokens[j + 3:j + 3 + 4 * nf], dtype=int).reshape(nf, 4)
    assert np.all(f[:, 0] == 3)
    return v, f[:, 1:]


@pytest.mark.parametrize("fmt, reader", [("ply", read_ply), ("obj", read_obj), ("vtk", read_vtk)])
def test_mesh_files_round_trip(tmp_path, fmt, reader):
    mesh = clamshell_start(37.8, 30.0, 0.6)
    path = tmp_path / f"drop.{fmt}"
    assert write_mesh(path, mesh.vertices, mesh.faces) == fmt
    v, f = reader(path)
    # %.17g keeps every bit of a double
    assert np.array_equal(v, mesh.vertices)
    assert np.array_equal(f, mesh.faces)


def test_write_mesh_rejects_bad_input(tmp_path):
    mesh = barrel_start(100.0, 20.0, 1.0)
    with pytest.raises(ValueError, match="format must be one of"):
        write_mesh(tmp_path / "x.stl", mesh.vertices, mesh.faces)
    with pytest.raises(ValueError, match="faces must index vertices"):
        write_mesh(tmp_path / "x.ply", mesh.vertices, mesh.faces + len(mesh.vertices))


@pytest.mark.parametrize("volume, theta, side", [(37.8, 30.0, (0, -1)), (400.0, 30.0, (1, 0)),
                                                  (5.0, 150.0, (0, -1))])
def test_clamshell_start_is_one_loop_on_the_fiber(volume, theta, side):
    mesh = clamshell_start(volume, theta, 0.4 * np.cbrt(volume) / 3, side=side)
    loops = mesh.contact_loops()
    assert len(loops) == 1
    r = np.hypot(mesh.vertices[:, 1], mesh.vertices[:, 2])
    assert np.allclose(r[mesh.on_fiber], 1.0, atol=1e-14)
    assert r.min() >= 1.0 - 1e-14
    # the loop does not wind round the fiber
    phi = np.arctan2(mesh.vertices[loops[0], 2], mesh.vertices[loops[0], 1])
    winding = np.sum(np.angle(np.exp(1j * np.diff(np.append(phi, phi[0]))))) / (2 * np.pi)
    assert abs(winding) < 1e-9
    # the sphere radius is solved for the volume to 1e-8 relative (brentq xtol)
    assert mesh_volume(mesh.vertices, mesh.faces) == pytest.approx(volume, rel=1e-7)
    # faces point out of the liquid: away from the fiber on average, towards the drop's side
    p = mesh.vertices[mesh.faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.sum(n[:, 1:] @ np.asarray(side, float)) > 0


@pytest.mark.slow  # about 30 s of Surface Evolver
@pytest.mark.evolver
@pytest.mark.skipif(not evolver_available(), reason="Surface Evolver (evolver-nox) not installed")
def test_evolver_datafile_evolves_to_the_exact_barrel(tmp_path):
    scene = Scene(100.0, 20.0)
    path = to_evolver(scene, tmp_path / "barrel.fe", edge_length=0.8, levels=1)
    rows = run_evolver(path, timeout=300)
    exact = barrel.from_volume(100.0, 20.0)
    last = rows[-1]
    assert last["volume"] == pytest.approx(100.0, rel=1e-6)
    # Evolver's own discretisation error after one refinement is a few 1e-3 in energy
    # (O(h^2), h ~ 0.4 here); 2 % would catch a wrong wetting sign or missing term (~50 %).
    assert last["energy"] == pytest.approx(exact.energy, rel=2e-2)
    assert last["pressure"] == pytest.approx(exact.pressure, rel=2e-2)
    assert abs(rows[-1]["energy"] - exact.energy) < abs(rows[0]["energy"] - exact.energy)


@pytest.mark.parametrize("scene, method", [(Scene(37.8, 30.0), "closed_form"),
                                           (Scene(100.0, 20.0), "mesh")])
def test_plot_draws_three_views(tmp_path, scene, method):
    import matplotlib

    matplotlib.use("Agg")
    import clam3d

    eq = clam3d.solve(scene, method=method, edge_length=0.5) if method == "mesh" \
        else clam3d.solve(scene)
    fig = clam3d.plot(eq)
    assert len(fig.axes) == 3
    titles = [ax.get_title() for ax in fig.axes[:2]]
    assert titles == ["axial view", "side view"]
    # the liquid is drawn (a polygon collection) and the fiber (a patch) in both 2D views
    for ax in fig.axes[:2]:
        assert ax.collections and ax.patches
    path = tmp_path / "drop.png"
    fig.savefig(path, dpi=50)
    assert path.stat().st_size > 5000


@pytest.mark.slow
@pytest.mark.evolver
@pytest.mark.skipif(not evolver_available(), reason="Surface Evolver (evolver-nox) not installed")
def test_validation_clamshell_against_evolver_live(tmp_path):
    """Evolver, refined three times on our datafile, against our Richardson estimate."""
    import clam3d

    scene = Scene(37.8, 30.0, shape="clamshell")
    rows = run_evolver(to_evolver(scene, tmp_path / "v.fe", edge_length=0.5, levels=3),
                       timeout=1500)
    se = rows[-1]["energy"] + (rows[-1]["energy"] - rows[-2]["energy"]) / 3.0
    a = clam3d.solve_mesh(scene, edge_length=0.125, stability=False)
    b = clam3d.solve_mesh(scene, edge_length=0.0625, stability=False)
    ours = b.energy + (b.energy - a.energy) / 3.0
    # the bounds: energy within 0.2 %, thickness and wetted length within 1 %
    assert abs(ours / se - 1) <= 2e-3
    assert abs(b.thickness / rows[-1]["thickness"] - 1) <= 1e-2
    assert abs(b.length / rows[-1]["length"] - 1) <= 1e-2


def test_evolver_numbers_of_a_diverged_run_parse_as_nan_and_inf():
    # Evolver prints "(NaN)" once a run has diverged (a drop past its fold): the record keeps
    # it as nan instead of the parse failing and the run's earlier records being lost
    from clam3d.evolver import _number

    assert math.isnan(_number("(NaN)"))
    assert _number("(-inf)") == -math.inf
    assert _number("-1.25e141") == -1.25e141
    with pytest.raises(ValueError):
        _number("energy")
