"""Vertical fiber with hysteresis: ODE shooting against the mesh solver, and the Bo -> 0 limit.

    python benchmarks/vertical_check.py

Advancing 40 deg, receding 20 deg, V_R = 100. Prints, for Bo in {0.001, 0.01}: the shooting's
energy, bottom pressure and contact angles; the mesh's at edge lengths h and h/2 with their
error estimates (energy and pressure O(h^2): |change| / 3; apparent contact angles read off
the mesh, O(h): extrapolated 2 theta_{h/2} - theta_h, error ~ |change|). Then the difference
from Carroll's barrel at the advancing angle as Bo -> 0 and its fitted slope.
"""

import numpy as np

import barrel
import clam3d
from clam3d import Scene
from clam3d.measure import apparent_contact_angles
from clam3d.mesh import boundary_edges

H = 0.4


def main():
    print(f"{'Bo':>6} {'route':<18} {'energy':>11} {'p_bottom':>9} {'bottom':>8} {'top':>8}"
          f" {'E err est':>9} {'time [s]':>8}")
    for bond in (0.001, 0.01):
        scene = Scene(100.0, 30.0, bond=bond, gravity=(-1.0, 0.0, 0.0), advancing_angle=40.0,
                      receding_angle=20.0)
        shot = clam3d.solve(scene)
        print(f"{bond:>6g} {'shooting':<18} {shot.energy:>11.6f} {shot.pressure:>9.6f} "
              f"{shot.contact_angles[0]:>8.3f} {shot.contact_angles[1]:>8.3f} {'':>9} "
              f"{shot.wall_time:>8.3f}")
        prev = None
        for h in (H, H / 2):
            eq = clam3d.solve(scene, method="mesh", edge_length=h, stability=False)
            xb = min(eq.vertices[loop, 0].mean() for loop in eq.contact_loops)
            pb = eq.pressure - bond * xb
            ang = apparent_contact_angles(eq.vertices, eq.faces, boundary_edges(eq.faces))
            est = "" if prev is None else f"{abs(eq.energy - prev[0]) / 3:.2e}"
            print(f"{'':>6} {f'mesh h={h:g}':<18} {eq.energy:>11.6f} {pb:>9.6f} {ang[0]:>8.3f} "
                  f"{ang[1]:>8.3f} {est:>9} {eq.wall_time:>8.3f}")
            if prev is not None:
                ext = [2 * a - b for a, b in zip(ang, prev[1])]
                print(f"{'':>6} {'angles extrap.':<18} {'':>11} {'':>9} {ext[0]:>8.3f} "
                      f"{ext[1]:>8.3f}")
            prev = (eq.energy, ang)
    exact = barrel.from_volume(100.0, 40.0)
    bonds = np.array([1e-4, 3e-4, 1e-3, 3e-3, 1e-2])
    diffs = []
    for bo in bonds:
        vb = barrel.vertical_barrel(100.0, 40.0, 20.0, bo)
        diffs.append(abs(vb.area_lv / exact.area_lv - 1.0))
    slope = np.polyfit(np.log(bonds), np.log(diffs), 1)[0]
    print("\nBo -> 0: |A_LV / A_LV(Carroll, 40 deg) - 1| = "
          + ", ".join(f"{d:.2e}" for d in diffs) + f" at Bo = {list(bonds)}; slope {slope:.3f}")
    held = barrel.sliding_volume(40.0, 20.0, np.array([0.001, 0.01]))
    print(f"sliding volume 2 pi (cos 20 - cos 40)/Bo: {held[0]:.6g} (Bo 0.001), "
          f"{held[1]:.6g} (Bo 0.01)")


if __name__ == "__main__":
    main()
