"""The :class:`Boundary`: one closed curve or surface, discretised into nodes with weights.

A boundary carries one unknown per *node* (its elements are its nodes): Nystrom nodes on smooth
2-D curves, panel midpoints on 2-D polylines, triangle centroids in 3-D, patch centres for N >= 4.
Normals point **out of the region the boundary encloses**; :class:`~vpf_sym.bem.Domain` flips them
on holes so that the BIE uses the outward normal of the domain (MATH.md §8).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

__all__ = ["Boundary", "Kind"]

Kind = Literal["nystrom", "panel2d", "triangles", "patches"]


@dataclass(frozen=True, eq=False)
class Boundary:
    """A closed boundary discretised for the boundary-element solver.

    Attributes:
        kind: ``"nystrom"`` (smooth 2-D curve, equispaced parameter, Kress quadrature),
            ``"panel2d"`` (2-D polyline, flat P0 panels), ``"triangles"`` (3-D flat P0
            triangles), ``"patches"`` (N-D surface patches, P0 collocation).
        nodes: collocation nodes, shape ``(n, N)``.
        normals: unit normals out of the enclosed region, shape ``(n, N)``.
        weights: quadrature weight / measure of each node's element, shape ``(n,)`` [length^(N-1)].
        region: exact enclosed shape (``level`` < 0 inside), used for inside tests.
        h: largest element size (diameter or node spacing) [length].
        vertices: panel/triangle vertices ``(nv, N)`` (flat kinds), else empty.
        elements: vertex indices per element ``(n, 2)`` or ``(n, 3)`` (flat kinds), else empty.
        speed: ``|x'(t)|`` at the nodes (nystrom), shape ``(n,)``.
        accel: ``x''(t)`` at the nodes (nystrom), shape ``(n, 2)``.
        quad_points: far-field quadrature points per element ``(n, q, N)`` (triangles, patches).
        quad_weights: their weights ``(n, q)``.
        near_points: refined quadrature points per element ``(n, p, N)`` (patches).
        near_weights: their weights ``(n, p)``.
        quad_normals: unit normals at the far-field points ``(n, q, N)`` (curved patches; empty
            for flat elements, whose normal is ``normals``).
        near_normals: unit normals at the refined points ``(n, p, N)`` (curved patches).
        self_single: integral of the fundamental solution over each element seen from its own
            node, shape ``(n,)`` (patches; triangles and panels use closed forms).
        geometry: the exact cells behind the patches (``_patches.PatchGeometry``: facet map,
            cell centres and sizes), used to subdivide near-field integrals; None otherwise.
    """

    kind: Kind
    nodes: np.ndarray
    normals: np.ndarray
    weights: np.ndarray
    region: object
    h: float
    vertices: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    elements: np.ndarray = field(default_factory=lambda: np.empty((0, 0), dtype=int))
    speed: np.ndarray = field(default_factory=lambda: np.empty(0))
    accel: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    quad_points: np.ndarray = field(default_factory=lambda: np.empty((0, 0, 0)))
    quad_weights: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    near_points: np.ndarray = field(default_factory=lambda: np.empty((0, 0, 0)))
    near_weights: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    self_single: np.ndarray = field(default_factory=lambda: np.empty(0))
    quad_normals: np.ndarray = field(default_factory=lambda: np.empty((0, 0, 0)))
    near_normals: np.ndarray = field(default_factory=lambda: np.empty((0, 0, 0)))
    geometry: object = None

    def point_normals(self, near: bool = False) -> np.ndarray:
        """Unit normals at the far (or ``near``) rule points, ``(n, q, N)``: exact on curved
        patches, the element normal repeated on flat elements."""
        pts, nrm = (self.near_points, self.near_normals) if near else (
            self.quad_points, self.quad_normals)  # fmt: skip
        if nrm.size:
            return nrm
        return np.broadcast_to(self.normals[:, None, :], pts.shape)

    @property
    def dim(self) -> int:
        """Space dimension N."""
        return int(self.nodes.shape[1])

    @property
    def size(self) -> int:
        """Number of nodes (= elements = unknowns of this boundary)."""
        return int(self.nodes.shape[0])

    @property
    def measure(self) -> float:
        """Total length / area of the boundary (sum of weights)."""
        return float(np.sum(self.weights))

    def level(self, points: np.ndarray) -> np.ndarray:
        """Signed level of the enclosed shape at ``points (m, N)``: < 0 inside, > 0 outside."""
        return self.region.level(np.asarray(points, dtype=float))  # type: ignore[attr-defined]

    def __repr__(self) -> str:
        return f"Boundary(kind={self.kind!r}, dim={self.dim}, size={self.size}, h={self.h:.3g})"
