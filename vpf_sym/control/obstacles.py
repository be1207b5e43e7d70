"""Obstacle regions ``A``: signed distance ``q_n``, outward normal ``e_n``, nearest point, Hessian.

MATH.md §3: ``q_n(x) = dist(x, A)`` outside, ``-dist(x, boundary)`` inside (negative in ``A``),
``e_n = grad q_n`` (unit, pointing out of ``A``), and ``grad^2 q_n`` (the curvature term of
MATH.md [7]; positive semi-definite outside a convex ``A``). Regions are immutable and pickle.

Shapes: :class:`Box` (N-D, axis-aligned), :class:`Ball` (N-D), :class:`Ellipsoid` (N-D,
axis-aligned, distance by a safeguarded Newton solve of the Lagrange condition), and
:class:`Polygon` (2-D, convex or not, counter-clockwise or clockwise vertices).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpf_sym._validate import as_points
from vpf_sym.control._ellipsoid import ellipsoid_nearest
from vpf_sym.exceptions import GeometryError

__all__ = ["Ball", "Box", "Ellipsoid", "Polygon", "Region", "region_from_obstacle"]

_TINY = 1e-300


class Region:
    """Base class: a closed region ``A`` in ``R^dim`` with a name (used in messages).

    Subclasses implement :meth:`_closest` returning ``(q_n, nearest point, e_n)``.
    """

    dim: int
    name: str

    def _closest(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def signed_distance(self, x) -> np.ndarray:
        """Signed distance ``q_n`` of points ``x`` (m, dim) [units of x]; negative inside. (m,)"""
        return self._closest(as_points("x", x, self.dim))[0]

    def normal(self, x) -> np.ndarray:
        """Outward unit normal ``e_n = grad q_n`` at points ``x`` (m, dim). Returns (m, dim)."""
        return self._closest(as_points("x", x, self.dim))[2]

    def nearest(self, x) -> np.ndarray:
        """Nearest point of the boundary ``Gamma`` (m, dim) (for outside points: of ``A``)."""
        return self._closest(as_points("x", x, self.dim))[1]

    def closest(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_n (m,), nearest point (m, dim), e_n (m, dim))`` in one pass."""
        return self._closest(as_points("x", x, self.dim))

    def hessian(self, x) -> np.ndarray:
        """``grad^2 q_n`` (m, dim, dim), MATH.md [7]; default: finite differences of ``e_n``."""
        x = as_points("x", x, self.dim)
        h = 1e-6 * max(1.0, float(np.max(np.abs(x))))
        out = np.empty((x.shape[0], self.dim, self.dim))
        for j in range(self.dim):
            dx = np.zeros(self.dim)
            dx[j] = h
            out[:, :, j] = (self._closest(x + dx)[2] - self._closest(x - dx)[2]) / (2 * h)
        return 0.5 * (out + out.transpose(0, 2, 1))

    def contains(self, x) -> np.ndarray:
        """Boolean (m,): point in the closed region ``A``."""
        return self.signed_distance(x) <= 0.0

    @property
    def is_convex(self) -> bool:
        return True


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, _TINY)


@dataclass(frozen=True)
class Ball(Region):
    """Ball ``|x - center| <= radius`` in ``R^dim``."""

    center: tuple[float, ...]
    radius: float
    name: str = "ball"

    def __post_init__(self):
        if not self.radius > 0:
            raise GeometryError(f"obstacle '{self.name}': radius must be > 0, got {self.radius}")

    @property
    def dim(self) -> int:  # type: ignore[override]
        return len(self.center)

    def _closest(self, x):
        c = np.asarray(self.center)
        d = x - c
        r = np.linalg.norm(d, axis=1)
        e = np.where(r[:, None] > 0, d / np.maximum(r, _TINY)[:, None], np.eye(self.dim)[0])
        return r - self.radius, c + self.radius * e, e

    def hessian(self, x) -> np.ndarray:
        """``(I - e e^T) / |x - center|`` (exact)."""
        x = as_points("x", x, self.dim)
        d = x - np.asarray(self.center)
        r = np.maximum(np.linalg.norm(d, axis=1), _TINY)
        e = d / r[:, None]
        return (np.eye(self.dim)[None] - e[:, :, None] * e[:, None, :]) / r[:, None, None]


@dataclass(frozen=True)
class Box(Region):
    """Axis-aligned box ``lower <= x <= upper`` in ``R^dim`` (corners are sharp: ``q_n`` is
    C^1 outside except on the corner normal cones' boundaries, where ``e_n`` is continuous)."""

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    name: str = "box"

    def __post_init__(self):
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        if lo.shape != hi.shape or not np.all(hi > lo):
            raise GeometryError(
                f"obstacle '{self.name}': need lower < upper componentwise with equal lengths, "
                f"got lower={list(self.lower)}, upper={list(self.upper)}"
            )

    @property
    def dim(self) -> int:  # type: ignore[override]
        return len(self.lower)

    def _closest(self, x):
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        p = np.clip(x, lo, hi)
        d = x - p
        dist = np.linalg.norm(d, axis=1)
        outside = dist > 0
        # inside: nearest face
        gaps = np.concatenate([x - lo, hi - x], axis=1)  # (m, 2 dim)
        k = np.argmin(gaps, axis=1)
        depth = gaps[np.arange(len(x)), k]
        axis = k % self.dim
        sign = np.where(k < self.dim, -1.0, 1.0)
        e_in = np.zeros_like(x)
        e_in[np.arange(len(x)), axis] = sign
        p_in = x.copy()
        p_in[np.arange(len(x)), axis] = np.where(k < self.dim, lo[axis], hi[axis])
        e = np.where(outside[:, None], d / np.maximum(dist, _TINY)[:, None], e_in)
        q = np.where(outside, dist, -depth)
        return q, np.where(outside[:, None], p, p_in), e

    def hessian(self, x) -> np.ndarray:
        """Outside: ``(I_a - e e^T)/q_n`` on the clipped (active) axes, else 0; inside: 0."""
        x = as_points("x", x, self.dim)
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        d = x - np.clip(x, lo, hi)
        dist = np.linalg.norm(d, axis=1)
        act = (d != 0).astype(float)
        e = d / np.maximum(dist, _TINY)[:, None]
        eye = act[:, :, None] * np.eye(self.dim)[None]
        h = (eye - e[:, :, None] * e[:, None, :]) / np.maximum(dist, _TINY)[:, None, None]
        return np.where((dist > 0)[:, None, None], h, 0.0)


@dataclass(frozen=True)
class Ellipsoid(Region):
    """Axis-aligned ellipsoid ``sum ((x_i - c_i)/a_i)^2 <= 1`` in ``R^dim``.

    Nearest point from the Lagrange condition ``p_i = a_i^2 y_i/(a_i^2 + t)`` with the unique
    root ``t > -min a_i^2`` of ``sum (a_i y_i/(a_i^2+t))^2 = 1`` (convex, decreasing: Newton
    from the left converges monotonically), see :mod:`vpf_sym.control._ellipsoid`.
    """

    center: tuple[float, ...]
    semi_axes: tuple[float, ...]
    name: str = "ellipsoid"

    def __post_init__(self):
        if len(self.center) != len(self.semi_axes) or not all(a > 0 for a in self.semi_axes):
            raise GeometryError(
                f"obstacle '{self.name}': semi_axes must be > 0 and match center's length, "
                f"got center={list(self.center)}, semi_axes={list(self.semi_axes)}"
            )

    @property
    def dim(self) -> int:  # type: ignore[override]
        return len(self.center)

    def _closest(self, x):
        c = np.asarray(self.center)
        a = np.asarray(self.semi_axes)
        p, inside = ellipsoid_nearest(x - c, a)
        d = x - c - p
        dist = np.linalg.norm(d, axis=1)
        grad_f = p / a**2  # outward normal direction of the surface at p
        n_surf = _unit(grad_f)
        e = np.where((dist > 1e-14)[:, None], d / np.maximum(dist, _TINY)[:, None], n_surf)
        e = np.where(inside[:, None], n_surf, e)
        return np.where(inside, -dist, dist), c + p, e


@dataclass(frozen=True)
class Polygon(Region):
    """Simple 2-D polygon (convex or not) given by its vertices (either orientation)."""

    vertices: tuple[tuple[float, ...], ...]
    name: str = "polygon"

    def __post_init__(self):
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise GeometryError(
                f"obstacle '{self.name}': polygon needs >= 3 vertices of 2 coordinates, "
                f"got shape {v.shape}"
            )
        if abs(_signed_area(v)) <= 1e-14:
            raise GeometryError(f"obstacle '{self.name}': polygon has zero area")
        if _self_intersects(v):
            raise GeometryError(f"obstacle '{self.name}': polygon edges intersect each other")

    @property
    def dim(self) -> int:  # type: ignore[override]
        return 2

    @property
    def ccw_vertices(self) -> np.ndarray:
        """Vertices (n, 2) in counter-clockwise order."""
        v = np.asarray(self.vertices, dtype=float)
        return v if _signed_area(v) > 0 else v[::-1].copy()

    @property
    def is_convex(self) -> bool:
        v = self.ccw_vertices
        e = np.roll(v, -1, axis=0) - v
        cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
        return bool(np.all(cross >= -1e-14))

    def _closest(self, x):
        v = self.ccw_vertices
        a, b = v, np.roll(v, -1, axis=0)
        ab = b - a  # (n, 2)
        t = np.einsum("mnk,nk->mn", x[:, None, :] - a[None], ab) / np.einsum("nk,nk->n", ab, ab)
        t = np.clip(t, 0.0, 1.0)
        p = a[None] + t[:, :, None] * ab[None]  # (m, n, 2)
        d2 = np.sum((x[:, None, :] - p) ** 2, axis=2)
        k = np.argmin(d2, axis=1)
        idx = np.arange(len(x))
        pk = p[idx, k]
        dist = np.sqrt(d2[idx, k])
        inside = _winding_inside(x, v)
        d = x - pk
        edge_n = np.stack([ab[k, 1], -ab[k, 0]], axis=1)  # outward for ccw
        edge_n = _unit(edge_n)
        e = np.where((dist > 1e-14)[:, None], d / np.maximum(dist, _TINY)[:, None], edge_n)
        e = np.where(inside[:, None] & (dist > 1e-14)[:, None], -e, e)
        return np.where(inside, -dist, dist), pk, e


def _signed_area(v: np.ndarray) -> float:
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _winding_inside(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Even-odd ray-casting test, vectorized over points (m,) and edges."""
    a, b = v[None], np.roll(v, -1, axis=0)[None]
    px, py = x[:, None, 0], x[:, None, 1]
    cond = (a[..., 1] > py) != (b[..., 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = a[..., 0] + (py - a[..., 1]) * (b[..., 0] - a[..., 0]) / (b[..., 1] - a[..., 1])
    cross = cond & (px < xint)
    return (np.sum(cross, axis=1) % 2) == 1


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _self_intersects(v: np.ndarray) -> bool:
    n = len(v)
    for i in range(n):
        p1, p2 = v[i], v[(i + 1) % n]
        for j in range(i + 1, n):
            if j == i or (j + 1) % n == i or j == (i + 1) % n:
                continue
            q1, q2 = v[j], v[(j + 1) % n]
            d1 = _cross(p2 - p1, q1 - p1)
            d2 = _cross(p2 - p1, q2 - p1)
            d3 = _cross(q2 - q1, p1 - q1)
            d4 = _cross(q2 - q1, p2 - q1)
            if d1 * d2 < 0 and d3 * d4 < 0:
                return True
    return False


def region_from_obstacle(obstacle, dim: int | None = None) -> Region:
    """The :class:`Region` of a scenario :class:`~vpf_sym.scenario.Obstacle`.

    Args:
        obstacle: scenario obstacle (shape and its parameters).
        dim: expected dimension of the field space, checked when given.

    Raises:
        GeometryError: missing parameters, wrong lengths, or a dimension mismatch.
    """
    name = obstacle.name or obstacle.shape
    shape = obstacle.shape

    def need(attr):
        val = getattr(obstacle, attr)
        if val is None:
            raise GeometryError(f"obstacle '{name}': shape '{shape}' needs '{attr}'")
        return val

    region: Region
    if shape == "box":
        region = Box(tuple(need("lower")), tuple(need("upper")), name=name)
    elif shape == "ball":
        region = Ball(tuple(need("center")), float(need("radius")), name=name)
    elif shape == "ellipsoid":
        region = Ellipsoid(tuple(need("center")), tuple(need("semi_axes")), name=name)
    elif shape == "polygon":
        region = Polygon(tuple(tuple(p) for p in need("vertices")), name=name)
    else:
        raise GeometryError(
            f"obstacle '{name}': unknown shape '{shape}' (use box, ball, ellipsoid, polygon)"
        )
    if dim is not None and region.dim != dim:
        raise GeometryError(
            f"obstacle '{name}' is {region.dim}-D but the field space is {dim}-D: give "
            f"{dim} coordinates"
        )
    return region
