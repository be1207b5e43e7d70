"""A 2-D plane of the field space, for pictures of N-D scenarios.

2-D fields use the identity plane (plane coordinates = field coordinates). For N-D (joint space,
or a 3-D task space) the plane passes through the start's field point ``x0`` and is spanned by
``e1 = (x_d - x0) / |x_d - x0|`` and ``e2``, the unit part orthogonal to ``e1`` of the first
obstacle's centre seen from ``x0``; if the obstacle sits on the start-target line, ``e2`` is the
direction in which the given paths deviate most from that line (else any unit vector
orthogonal to ``e1``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Plane", "obstacle_center", "slice_plane"]

_DEGENERATE = 1e-9


@dataclass(frozen=True, eq=False)
class Plane:
    """Affine plane ``x = origin + s e1 + t e2`` in ``R^dim`` (orthonormal ``e1``, ``e2``)."""

    origin: np.ndarray
    e1: np.ndarray
    e2: np.ndarray

    @property
    def identity(self) -> bool:
        """True for the 2-D identity plane."""
        return len(self.origin) == 2 and np.array_equal(self.e1, [1.0, 0.0]) and np.array_equal(
            self.e2, [0.0, 1.0]) and not np.any(self.origin)

    def to_plane(self, x) -> np.ndarray:
        """Plane coordinates (m, 2) of field points x (m, dim) (orthogonal projection)."""
        d = np.atleast_2d(x) - self.origin
        return np.stack([d @ self.e1, d @ self.e2], axis=1)

    def to_field(self, st) -> np.ndarray:
        """Field points (m, dim) of plane coordinates st (m, 2)."""
        st = np.atleast_2d(st)
        return self.origin + st[:, :1] * self.e1 + st[:, 1:2] * self.e2

    def project(self, v) -> np.ndarray:
        """Plane components (m, 2) of field-space vectors v (m, dim)."""
        v = np.atleast_2d(v)
        return np.stack([v @ self.e1, v @ self.e2], axis=1)


def obstacle_center(obstacle) -> np.ndarray:
    """A central point of a scenario obstacle (box centre, ball/ellipsoid centre, vertex mean)."""
    if obstacle.center is not None:
        return np.array(obstacle.center, dtype=float)
    if obstacle.lower is not None:
        return 0.5 * (np.array(obstacle.lower) + np.array(obstacle.upper))
    return np.mean(np.array(obstacle.vertices, dtype=float), axis=0)


def slice_plane(x_start, x_target, obstacles=(), paths=()) -> Plane:
    """The picture plane through ``x_start`` and ``x_target`` (see the module docstring).

    Args:
        x_start, x_target: (dim,) field points of the start and the target.
        obstacles: scenario obstacles (the first one orients ``e2``).
        paths: sequence of (K, dim) field-space paths (orient ``e2`` if the obstacle cannot).
    """
    x0 = np.asarray(x_start, dtype=float)
    dim = len(x0)
    if dim == 2:
        return Plane(np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    e1 = np.asarray(x_target, dtype=float) - x0
    e1 = e1 / np.linalg.norm(e1)
    candidates = [obstacle_center(o) - x0 for o in obstacles[:1]]
    for path in paths:
        d = np.asarray(path) - x0
        d = d - np.outer(d @ e1, e1)
        candidates.append(d[int(np.argmax(np.linalg.norm(d, axis=1)))])
    candidates += list(np.eye(dim))
    for c in candidates:
        e2 = c - (c @ e1) * e1
        n = np.linalg.norm(e2)
        if n > _DEGENERATE * max(1.0, float(np.linalg.norm(c))):
            return Plane(x0, e1, e2 / n)
    raise AssertionError("unreachable: some unit vector is not parallel to e1")
