"""Boundary-element Laplace solver in N dimensions (MATH.md §8; the paper's eq. 29).

Build boundaries with :func:`sphere`, :func:`ellipsoid`, :func:`box`, :func:`polygon`,
:func:`rounded_rectangle`, :func:`trimesh`; bound a :class:`Domain`; :func:`solve` it with
Dirichlet / Neumann / mixed data; evaluate the :class:`Solution` (``potential``, ``gradient``).

Discretisations, chosen by the boundary:

- smooth 2-D curves (circle, ellipse, rounded rectangle): Nystrom with Kress's logarithmic
  quadrature (spectral on analytic curves);
- 2-D polygons / polylines (corners allowed, e.g. LAC subdomains): flat P0 panels, exact
  integrals, midpoint collocation;
- 3-D triangle meshes: flat P0 triangles, centroid collocation, closed-form near field;
- N >= 4: cube-facet patches mapped onto spheres, ellipsoids, boxes; P0 collocation.

Example (the PPC field V_1n of MATH.md §7 around the paper's slab, then a mixed problem)::

    slab = bem.rounded_rectangle([-0.5, -0.1], [0.5, 0.1], 0.05, 256)
    band = bem.Domain(outer=bem.sphere([0.0, 0.0], 1.5, 256), holes=[slab])
    v1n = bem.solve(band, dirichlet={"holes": 1.0, "outer": 0.0})
    q_n = -v1n.gradient(points)                      # (m, 2), then normalise [13]

    piece = bem.polygon(vertices)                    # closed polyline, counter-clockwise
    cut = mask_of_flow_line_edges                    # bool (n_edges,)
    v1t = bem.solve(bem.Domain(outer=piece),
                    dirichlet={"outer": (values_on_cut, cut)},
                    neumann={"outer": (0.0, ~cut)})
"""

from vpf_sym.bem.boundary import Boundary
from vpf_sym.bem.domain import Domain
from vpf_sym.bem.green import (
    double_layer,
    double_layer_gradient,
    fundamental,
    fundamental_gradient,
    sphere_area,
)
from vpf_sym.bem.shapes import box, ellipsoid, polygon, rounded_rectangle, sphere, trimesh
from vpf_sym.bem.solution import Diagnostics, Solution
from vpf_sym.bem.solve import solve

__all__ = [
    "Boundary",
    "Diagnostics",
    "Domain",
    "Solution",
    "box",
    "double_layer",
    "double_layer_gradient",
    "ellipsoid",
    "fundamental",
    "fundamental_gradient",
    "polygon",
    "rounded_rectangle",
    "solve",
    "sphere",
    "sphere_area",
    "trimesh",
]
