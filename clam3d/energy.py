"""Energy terms of a drop on a fiber as integrals over its liquid-vapour mesh.

Reduced units (fiber radius 1, surface tension 1). With faces oriented out of the liquid:

- A_LV = sum of triangle areas;
- V = integral over LV of x n_x dA (divergence theorem with the field (x, 0, 0), which has no flux
  through the fiber wall);
- G = integral of the height h = -g.X over the liquid = integral over LV of H n_x dA with
  H = -(gx x^2 / 2 + gy x y + gz x z) (antiderivative of h in x, again no flux through the wall);
- A_SL = -sum over contact edges (i -> j) of (x_i + x_j)(phi_j - phi_i) / 2: Green's theorem in
  the unrolled (x, phi) plane; the faces induce the opposite orientation of the wetted patch's
  boundary, hence the sign. For a barrel the two loops' 2 pi windings cancel, so the result does
  not depend on where x = 0 is.

E = A_LV - sum over loops of cos(theta_loop) A_SL,loop + Bo G: one contact angle for all contact
lines, or one per contact loop (contact-angle hysteresis gives each contact line its own). Reference: DESIGN.md
section 3; the flat-triangle integrals are exact (Strang & Fix quadrature of linear functions).
"""

from dataclasses import dataclass

import numpy as np

from . import _kernels
from .mesh import contact_loops


@dataclass(frozen=True)
class Energy:
    """The energy functional of one scene.

    Attributes
    ----------
    wetting : float or tuple of float
        cos(theta) [-]: one value for every contact line, or one per contact loop, loops
        ordered by their mean axial position x (for a barrel: the left loop first).
    bond : float
        Bond number Bo = rho g r^2 / gamma [-]; the gravity term is skipped when it is 0.
    gravity : (3,) float64
        Unit vector along gravity [-].
    """

    wetting: object
    bond: float = 0.0
    gravity: tuple = (0.0, 0.0, -1.0)

    def _g(self):
        return tuple(float(c) for c in self.gravity)

    def edge_weights(self, mesh):
        """cos(theta) of every contact edge of mesh (k,), following the mesh as it changes."""
        edges = mesh.contact_edges
        if np.ndim(self.wetting) == 0:
            return np.full(len(edges), float(self.wetting))
        loops = contact_loops(edges)
        if len(loops) != len(self.wetting):
            raise ValueError(f"wetting has {len(self.wetting)} values for {len(loops)} contact "
                             "loops")
        order = np.argsort([mesh.vertices[loop, 0].mean() for loop in loops])
        label = np.empty(len(mesh.vertices), dtype=np.int64)
        for rank, k in enumerate(order):
            label[loops[k]] = rank
        return np.asarray(self.wetting, dtype=np.float64)[label[edges[:, 0]]]

    def terms(self, mesh):
        """Energy and its parts for a mesh.

        Returns
        -------
        dict
            ``energy, area_lv, area_sl, volume, gravity`` (the gravity integral G; 0 when Bo = 0)
            [reduced units].
        """
        gx, gy, gz = self._g()
        area, vol, grav = _kernels.face_terms(mesh.vertices, mesh.faces, gx, gy, gz)
        x = np.ascontiguousarray(mesh.vertices[:, 0])
        phi = mesh.phi
        ones = np.ones(len(mesh.contact_edges))
        area_sl = -_kernels.contact_integral(x, phi, mesh.contact_edges, ones)
        wet = _kernels.contact_integral(x, phi, mesh.contact_edges, self.edge_weights(mesh))
        if self.bond == 0.0:
            grav = 0.0
        energy = area + wet + self.bond * grav
        return {"energy": energy, "area_lv": area, "area_sl": area_sl, "volume": vol,
                "gravity": grav}

    def gradients(self, mesh, pressure):
        """Gradient of the Lagrangian L = E - p V.

        Parameters
        ----------
        mesh : Mesh
        pressure : float
            Lagrange multiplier p (Laplace pressure) [reduced].

        Returns
        -------
        grad3 : (n, 3) float64
            dL/dX of the surface terms (A_LV, V, G) with respect to vertex positions.
        grad_v : (n, 3) float64
            dV/dX.
        grad_x, grad_phi : (n,) float64
            dE/dx and dE/dphi of the wetting term (non-zero on contact vertices only).
        """
        gx, gy, gz = self._g()
        n = len(mesh.vertices)
        grad3 = np.empty((n, 3))
        grad_v = np.empty((n, 3))
        _kernels.face_gradient(mesh.vertices, mesh.faces, 1.0, -pressure, self.bond, gx, gy, gz,
                               grad3)
        _kernels.face_gradient(mesh.vertices, mesh.faces, 0.0, 1.0, 0.0, gx, gy, gz, grad_v)
        grad_x = np.empty(n)
        grad_phi = np.empty(n)
        x = np.ascontiguousarray(mesh.vertices[:, 0])
        _kernels.contact_gradient(x, mesh.phi, mesh.contact_edges, self.edge_weights(mesh),
                                  grad_x, grad_phi)
        return grad3, grad_v, grad_x, grad_phi
