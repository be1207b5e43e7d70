"""Exact shapes enclosed by boundaries: inside tests and smooth-curve parametrisations.

Every region is a small picklable object with ``level(points) -> (m,)``: negative inside, positive
outside, and within a bounded factor of the distance to the shape's surface near it. Smooth 2-D
curves also give ``curve(t) -> (x, x', x'')`` for ``t`` in [0, 2 pi), counter-clockwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_CHUNK = 2_000_000  # entries per (points x elements) block: ~16 MB of float64


@dataclass(frozen=True, eq=False)
class Ball:
    """Ball ``|x - center| < radius`` in R^N."""

    center: np.ndarray
    radius: float

    def level(self, points: np.ndarray) -> np.ndarray:
        return np.linalg.norm(points - self.center, axis=1) - self.radius

    def curve(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c, s = np.cos(t), np.sin(t)
        r = self.radius
        x = self.center + r * np.stack([c, s], axis=1)
        return x, r * np.stack([-s, c], axis=1), -r * np.stack([c, s], axis=1)


@dataclass(frozen=True, eq=False)
class Ellipsoid:
    """Ellipsoid ``sum(((x - center) / semi_axes)^2) < 1`` in R^N."""

    center: np.ndarray
    semi_axes: np.ndarray

    def level(self, points: np.ndarray) -> np.ndarray:
        rho = np.linalg.norm((points - self.center) / self.semi_axes, axis=1)
        return (rho - 1.0) * float(np.min(self.semi_axes))

    def curve(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, b = self.semi_axes
        c, s = np.cos(t), np.sin(t)
        x = self.center + np.stack([a * c, b * s], axis=1)
        return x, np.stack([-a * s, b * c], axis=1), -np.stack([a * c, b * s], axis=1)


def _box_sdf(points: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    mid, half = (lower + upper) / 2, (upper - lower) / 2
    q = np.abs(points - mid) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return outside + np.minimum(np.max(q, axis=1), 0.0)


@dataclass(frozen=True, eq=False)
class Box:
    """Axis-aligned box ``lower < x < upper`` in R^N (exact signed distance)."""

    lower: np.ndarray
    upper: np.ndarray

    def level(self, points: np.ndarray) -> np.ndarray:
        return _box_sdf(points, self.lower, self.upper)


@dataclass(frozen=True, eq=False)
class RoundedRectangle:
    """The rectangle ``[lower, upper]`` inflated by ``radius`` (2-D, C^{1,1} boundary).

    The curve is parametrised proportionally to arc length, starting at the bottom edge's left
    end and running counter-clockwise.
    """

    lower: np.ndarray
    upper: np.ndarray
    radius: float

    def level(self, points: np.ndarray) -> np.ndarray:
        return _box_sdf(points, self.lower, self.upper) - self.radius

    @property
    def length(self) -> float:
        w, h = self.upper - self.lower
        return float(2 * (w + h) + 2 * np.pi * self.radius)

    def curve(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        (x0, y0), (x1, y1), rho = self.lower, self.upper, self.radius
        w, h = x1 - x0, y1 - y0
        q = np.pi * rho / 2
        # pieces: bottom, corner, right, corner, top, corner, left, corner
        lengths = np.array([w, q, h, q, w, q, h, q])
        starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
        scale = self.length / (2 * np.pi)
        s = np.mod(np.asarray(t, dtype=float), 2 * np.pi) * scale
        piece = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, 7)
        u = s - starts[piece]
        corners = np.array([[x1, y0], [x1, y1], [x0, y1], [x0, y0]])
        x = np.empty((s.size, 2))
        tan = np.empty((s.size, 2))
        acc = np.zeros((s.size, 2))
        edge_start = np.array([[x0, y0 - rho], [x1 + rho, y0], [x1, y1 + rho], [x0 - rho, y1]])
        edge_dir = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
        for k in range(4):
            m = piece == 2 * k
            x[m] = edge_start[k] + u[m, None] * edge_dir[k]
            tan[m] = edge_dir[k]
            m = piece == 2 * k + 1
            ang = -np.pi / 2 + k * np.pi / 2 + u[m] / rho
            radial = np.stack([np.cos(ang), np.sin(ang)], axis=1)
            x[m] = corners[k] + rho * radial
            tan[m] = np.stack([-np.sin(ang), np.cos(ang)], axis=1)
            acc[m] = -radial / rho
        return x, scale * tan, scale**2 * acc


@dataclass(frozen=True, eq=False)
class PolygonRegion:
    """Interior of a closed polygon (2-D), vertices ``(k, 2)``; exact signed distance."""

    vertices: np.ndarray

    def level(self, points: np.ndarray) -> np.ndarray:
        a = self.vertices
        b = np.roll(a, -1, axis=0)
        out = np.empty(points.shape[0])
        step = max(1, _CHUNK // a.shape[0])
        for s in range(0, points.shape[0], step):
            p = points[s : s + step, None, :]
            ab = b - a
            t = np.clip(np.einsum("mki,ki->mk", p - a, ab) / np.einsum("ki,ki->k", ab, ab), 0, 1)
            dist = np.linalg.norm(p - (a + t[..., None] * ab), axis=2).min(axis=1)
            # even-odd crossing rule along +x
            ya, yb = a[:, 1], b[:, 1]
            cross = (ya > p[..., 1]) != (yb > p[..., 1])
            with np.errstate(divide="ignore", invalid="ignore"):
                xc = a[:, 0] + (p[..., 1] - ya) * (b[:, 0] - a[:, 0]) / (yb - ya)
            inside = (np.sum(cross & (p[..., 0] < xc), axis=1) % 2) == 1
            out[s : s + step] = np.where(inside, -dist, dist)
        return out


@dataclass(frozen=True, eq=False)
class MeshRegion:
    """Interior of a closed, outward-oriented triangle mesh (3-D).

    The sign comes from the generalised winding number (sum of solid angles, exact for the mesh);
    the magnitude is the distance to the nearest vertex (an upper bound of the true distance).
    """

    vertices: np.ndarray
    faces: np.ndarray

    def winding(self, points: np.ndarray) -> np.ndarray:
        tri = self.vertices[self.faces]
        out = np.empty(points.shape[0])
        step = max(1, _CHUNK // tri.shape[0])
        for s in range(0, points.shape[0], step):
            r = tri[None, :, :, :] - points[s : s + step, None, None, :]
            ln = np.linalg.norm(r, axis=3)
            r1, r2, r3 = r[:, :, 0], r[:, :, 1], r[:, :, 2]
            l1, l2, l3 = ln[:, :, 0], ln[:, :, 1], ln[:, :, 2]
            num = np.einsum("mki,mki->mk", r1, np.cross(r2, r3))
            den = (
                l1 * l2 * l3
                + np.einsum("mki,mki->mk", r1, r2) * l3
                + np.einsum("mki,mki->mk", r1, r3) * l2
                + np.einsum("mki,mki->mk", r2, r3) * l1
            )
            out[s : s + step] = np.sum(2 * np.arctan2(num, den), axis=1) / (4 * np.pi)
        return out

    def level(self, points: np.ndarray) -> np.ndarray:
        from scipy.spatial import cKDTree

        dist, _ = cKDTree(self.vertices).query(points)
        return np.where(self.winding(points) > 0.5, -dist, dist)
