"""Cube-facet maps onto parallel surfaces of boxes and ellipsoids in N-D (N >= 4, private).

Same interface as :class:`~vpf_sym.bem._patches.SphereMap` / ``BoxMap``: ``surface(u, k)``
takes cube-surface points ``u (..., N)`` (``|u_k| = 1`` on facet ``k``) to surface points
``x (..., N)``, the area density ``dS/du (...)`` and the unit outward normals ``(..., N)``.
Both maps are exact normal-coordinate parametrisations ``x = p(u) + r n(u)`` of a level
``q_n = r`` of the exact signed distance of a convex body, so the normal is ``n`` itself
and ``dS/du = sqrt(det(J^T J))``, ``J = dx/du`` (N, N-1) computed analytically.

* :class:`RoundedBoxMap`: the box ``[lower, upper]`` inflated by ``r > 0`` (flat facets,
  cylindrical and spherical rounded parts). On facet ``k`` each tangent coordinate ``u_j`` is
  split at ``+-b_j``: ``|u_j| <= b_j`` is the flat part, ``y_j = mid_j + half_j u_j / b_j``,
  and ``b_j < |u_j| <= 1`` the arc, angle ``theta_j = sgn(u_j) (pi/4)(|u_j| - b_j)/(1 - b_j)``
  (``y_j`` clipped to the box). Normal ``n = E/|E|``, ``E_k = u_k``, ``E_j = tan theta_j``: the
  N-D form of the equiangular cubed sphere on the corner pieces. Choose ``b_j`` on a cell
  boundary of the facet grid (:func:`rounded_box_counts`) so every patch is smooth.
* :class:`ParallelEllipsoidMap`: the parallel surface at distance ``s >= 0`` of the ellipsoid
  ``c + a * omega``: ``x = p + s n(p)``, ``p = c + a omega``, ``omega = w/|w|``,
  ``w = tan(pi u / 4)`` (the equiangular map of ``SphereMap``), ``n = (omega/a)/|omega/a|``.

Picklable (plain attributes, no closures). Regions with ``level(points)`` for the boundaries
(:class:`RoundedBoxLevel`, :class:`ParallelEllipsoidLevel`) are exact signed distances outside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ParallelEllipsoidLevel", "ParallelEllipsoidMap", "RoundedBoxLevel", "RoundedBoxMap",
           "rounded_box_counts"]


def _area(J: np.ndarray) -> np.ndarray:
    """``sqrt(det(J^T J))`` of Jacobians ``J (..., N, N-1)``."""
    G = np.einsum("...ia,...ib->...ab", J, J)
    return np.sqrt(np.maximum(np.linalg.det(G), 0.0))


def _tangent_columns(u: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Index array ``(..., N-1)`` of the tangent axes ``j != k`` in increasing order."""
    n = u.shape[-1]
    base = np.arange(n - 1)
    return base + (base >= np.asarray(k)[..., None])


class RoundedBoxMap:
    """Cube facets onto the box ``[lower, upper]`` inflated by ``r`` (see module docstring).

    Args:
        lower, upper: box corners (N,), ``lower < upper``.
        r: inflation radius > 0 [length].
        b: flat fraction (N,) of each cube axis, in (0, 1).
    """

    flat = False
    congruent = False

    def __init__(self, lower, upper, r: float, b):
        lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self.mid, self.half = (lo + hi) / 2, (hi - lo) / 2
        self.r = float(r)
        self.b = np.asarray(b, dtype=float)

    def surface(self, u: np.ndarray, k: np.ndarray | int) -> tuple[np.ndarray, ...]:
        """Points, area density ``dS/du`` and normals at cube points ``u (..., N)``."""
        u = np.asarray(u, dtype=float)
        n = u.shape[-1]
        kk = np.broadcast_to(np.asarray(k), u.shape[:-1])
        onk = np.arange(n) == kk[..., None]  # (..., N)
        au = np.abs(u)
        arc = (au > self.b) & ~onk
        t = np.clip((au - self.b) / (1.0 - self.b), 0.0, None) * (np.pi / 4)
        E = np.where(onk, np.sign(u), np.where(arc, np.sign(u) * np.tan(t), 0.0))
        nE = np.linalg.norm(E, axis=-1)
        e = E / nE[..., None]
        y = self.mid + self.half * np.where(onk, np.sign(u), np.clip(u / self.b, -1.0, 1.0))
        x = y + self.r * e
        # dx/du_j: flat: (half_j / b_j) e_j; arc: r (1 + tan^2) (pi/4)/(1 - b_j) (e_j - e e_j)/|E|
        cols = _tangent_columns(u, kk)  # (..., N-1)
        ej = np.take_along_axis(e, cols, axis=-1)
        arcj = np.take_along_axis(arc, cols, axis=-1)
        tj = np.take_along_axis(t, cols, axis=-1)
        bj, hj = self.b[cols], self.half[cols]
        eye = (np.arange(n)[None, :] == cols[..., :, None]).astype(float)  # (..., N-1, N)
        rot = eye - ej[..., :, None] * e[..., None, :]
        darc = self.r * (1 + np.tan(tj) ** 2) * (np.pi / 4) / (1 - bj) / nE[..., None]
        colsJ = np.where(arcj[..., None], darc[..., None] * rot, (hj / bj)[..., None] * eye)
        return x, _area(np.swapaxes(colsJ, -1, -2)), e


def rounded_box_counts(lower, upper, r: float, h: float, arc_cells: int):
    """Facet-grid ``counts`` (N,) and flat fractions ``b`` (N,) for :class:`RoundedBoxMap`.

    Axis ``j``: ``arc_cells`` cells per arc (length ``r pi/4``) at each end and
    ``ceil((upper_j - lower_j)/h)`` flat cells, so ``+-b_j`` are cell boundaries.
    """
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    nflat = np.maximum(1, np.ceil((hi - lo) / h - 1e-9)).astype(int)
    counts = nflat + 2 * int(arc_cells)
    return counts, nflat / counts


class ParallelEllipsoidMap:
    """Cube facets onto the parallel surface at distance ``s`` of an ellipsoid (see module doc).

    Args:
        center (N,), semi_axes (N,) > 0: the ellipsoid; s >= 0: the offset [length].
    """

    flat = False
    congruent = False

    def __init__(self, center, semi_axes, s: float):
        self.center = np.asarray(center, dtype=float)
        self.axes = np.asarray(semi_axes, dtype=float)
        self.s = float(s)

    def surface(self, u: np.ndarray, k: np.ndarray | int) -> tuple[np.ndarray, ...]:
        """Points, area density ``dS/du`` and normals at cube points ``u (..., N)``."""
        u = np.asarray(u, dtype=float)
        n = u.shape[-1]
        kk = np.broadcast_to(np.asarray(k), u.shape[:-1])
        a = self.axes
        w = np.tan(np.pi / 4 * u)
        nw = np.linalg.norm(w, axis=-1)
        om = w / nw[..., None]
        g = om / a
        ng = np.linalg.norm(g, axis=-1)
        nrm = g / ng[..., None]
        x = self.center + a * om + self.s * nrm
        cols = _tangent_columns(u, kk)
        eye = (np.arange(n)[None, :] == cols[..., :, None]).astype(float)  # (..., N-1, N)
        dw = np.take_along_axis((np.pi / 4) * (1 + w * w), cols, axis=-1)  # dw_j/du_j
        omj = np.take_along_axis(om, cols, axis=-1)
        dom = (eye - omj[..., :, None] * om[..., None, :]) * (dw / nw[..., None])[..., None]
        dg = dom / a
        nj = np.einsum("...ai,...i->...a", dg, nrm)
        dn = (dg - nj[..., None] * nrm[..., None, :]) / ng[..., None, None]
        J = a * dom + self.s * dn  # (..., N-1, N)
        return x, _area(np.swapaxes(J, -1, -2)), nrm


@dataclass(frozen=True, eq=False)
class RoundedBoxLevel:
    """Level function of the box ``[lower, upper]`` inflated by ``r`` (exact distance outside)."""

    lower: np.ndarray
    upper: np.ndarray
    r: float

    def level(self, points: np.ndarray) -> np.ndarray:
        mid, half = (self.lower + self.upper) / 2, (self.upper - self.lower) / 2
        q = np.abs(points - mid) - half
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return outside + np.minimum(np.max(q, axis=1), 0.0) - self.r


@dataclass(frozen=True, eq=False)
class ParallelEllipsoidLevel:
    """Level function ``q_n - s`` of the ellipsoid (exact signed distance ``q_n``)."""

    center: np.ndarray
    semi_axes: np.ndarray
    s: float

    def level(self, points: np.ndarray) -> np.ndarray:
        from vpf_sym.control._ellipsoid import ellipsoid_nearest  # lazy: bem must not need control

        y = points - self.center
        p, inside = ellipsoid_nearest(y, self.semi_axes)
        d = np.linalg.norm(y - p, axis=1)
        return np.where(inside, -d, d) - self.s
