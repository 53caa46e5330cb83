"""Vertical fiber with hysteresis: the ODE shooting against the mesh solver (independent routes).

The mesh gets one wetting coefficient per contact loop and gravity along -x; it knows nothing
of the meridian ODE. Agreement is judged against the mesh's own error estimate: the change
between edge lengths h and h/2 (energy converges like h^2, so the h/2 error is about a third
of that change; the apparent contact angles read off the mesh converge like h, so their h/2
error is about the change itself).
"""


import pytest

import clam3d
from clam3d import Scene
from clam3d.measure import apparent_contact_angles

VERTICAL = (-1.0, 0.0, 0.0)


def mesh_pair(scene, h):
    coarse = clam3d.solve(scene, method="mesh", edge_length=h, stability=False)
    fine = clam3d.solve(scene, method="mesh", edge_length=h / 2, stability=False)
    return coarse, fine


def angles(eq):
    from clam3d.mesh import boundary_edges
    return apparent_contact_angles(eq.vertices, eq.faces, boundary_edges(eq.faces))


@pytest.mark.parametrize("bond", [0.001, 0.01])
def test_vertical_barrel_shooting_and_mesh_agree(bond):
    scene = Scene(100.0, 30.0, bond=bond, gravity=VERTICAL, advancing_angle=40.0,
                  receding_angle=20.0)
    shot = clam3d.solve(scene)
    assert shot.method == "vertical_shooting" and shot.converged
    coarse, fine = mesh_pair(scene, 0.4)
    assert coarse.converged and fine.converged and fine.morphology == "barrel"
    est = abs(fine.energy - coarse.energy) / 3.0
    # within twice the estimate (the h^2 law is only asymptotic), and the estimate itself is
    # small: the comparison means something
    assert abs(fine.energy - shot.energy) <= 2.0 * est + 1e-6 * abs(shot.energy)
    assert est < 2e-3 * abs(shot.energy)
    # The pressure too, at the same height: the mesh's multiplier is the pressure at x = 0
    # (2H = p - Bo x), the shooting's at the bottom contact line.
    def bottom_pressure(eq):
        x_bottom = min(eq.vertices[loop, 0].mean() for loop in eq.contact_loops)
        return eq.pressure - bond * x_bottom

    p_c, p_f = bottom_pressure(coarse), bottom_pressure(fine)
    p_est = abs(p_f - p_c) / 3.0
    assert abs(p_f - shot.pressure) <= 2.0 * p_est + 1e-4 * abs(shot.pressure)
    # apparent contact angles, first order: extrapolate 2 theta_{h/2} - theta_h
    a_c, a_f = angles(coarse), angles(fine)
    for k, expected in enumerate(shot.contact_angles):
        extrapolated = 2.0 * a_f[k] - a_c[k]
        spread = abs(a_f[k] - a_c[k])
        assert abs(extrapolated - expected) <= max(spread, 0.3), (k, a_c, a_f, expected)
