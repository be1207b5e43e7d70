"""Signed distance, normal, nearest point and Hessian of the obstacle regions vs exact answers."""

import numpy as np
import pytest

from vpf_sym.control.obstacles import Ball, Box, Ellipsoid, Polygon
from vpf_sym.exceptions import GeometryError

EXACT = 1e-12  # closed-form cases: rounding only
FD_STEP = 1e-6
FD_TOL = 1e-6  # central differences of a smooth function: O(h^2) ~ 1e-12 plus rounding / h
BRUTE_SAMPLES = 200_000


def test_ball_distance_normal_hessian():
    rng = np.random.default_rng(0)
    b = Ball((1.0, -2.0, 0.5), 0.7)
    x = rng.normal(size=(50, 3)) * 2
    d = np.linalg.norm(x - b.center, axis=1)
    np.testing.assert_allclose(b.signed_distance(x), d - 0.7, atol=EXACT)
    np.testing.assert_allclose(b.normal(x), (x - b.center) / d[:, None], atol=EXACT)
    h = b.hessian(x)
    for j in range(3):
        dx = np.zeros(3)
        dx[j] = FD_STEP
        fd = (b.normal(x + dx) - b.normal(x - dx)) / (2 * FD_STEP)
        np.testing.assert_allclose(h[:, :, j], fd, atol=FD_TOL, err_msg=f"column {j}")


@pytest.mark.parametrize(
    "x, q, p",
    [
        ((2.0, 3.0), np.sqrt(2.0), (1.0, 2.0)),  # corner region
        ((0.5, 2.5), 0.5, (0.5, 2.0)),  # face region
        ((0.5, 0.2), -0.2, (0.5, 0.0)),  # inside, nearest face y = 0
        ((0.9, 1.0), -0.1, (1.0, 1.0)),  # inside, nearest face x = 1
    ],
)
def test_box_cases(x, q, p):
    b = Box((0.0, 0.0), (1.0, 2.0))
    qq, pp, e = b.closest(np.array([x]))
    assert qq[0] == pytest.approx(q, abs=EXACT)
    np.testing.assert_allclose(pp[0], p, atol=EXACT)
    assert np.linalg.norm(e[0]) == pytest.approx(1.0)


def test_box_normal_is_gradient_nd():
    rng = np.random.default_rng(1)
    b = Box((0.0, 0.0, 0.0, 0.0), (1.0, 2.0, 0.5, 1.5))
    x = rng.uniform(-1.0, 3.0, size=(40, 4))
    e = b.normal(x)
    for j in range(4):
        dx = np.zeros(4)
        dx[j] = FD_STEP
        fd = (b.signed_distance(x + dx) - b.signed_distance(x - dx)) / (2 * FD_STEP)
        np.testing.assert_allclose(e[:, j], fd, atol=FD_TOL)


def test_ellipsoid_against_brute_force_and_optimality():
    rng = np.random.default_rng(2)
    axes = np.array([3.0, 1.0, 2.0])
    E = Ellipsoid((0.0, 0.0, 0.0), tuple(axes))
    x = rng.normal(size=(60, 3)) * 2.5
    q, p, e = E.closest(x)
    np.testing.assert_allclose(np.sum((p / axes) ** 2, axis=1), 1.0, atol=1e-12)
    # optimality: x - p is parallel to the surface normal at p
    n = p / axes**2
    n /= np.linalg.norm(n, axis=1)[:, None]
    r = x - p
    cross = r - np.sum(r * n, axis=1)[:, None] * n
    np.testing.assert_allclose(cross, 0.0, atol=1e-9)
    # brute force: dense boundary samples are never closer than the computed distance
    u = rng.normal(size=(BRUTE_SAMPLES, 3))
    S = u / np.linalg.norm(u, axis=1)[:, None] * axes
    brute = np.array([np.min(np.linalg.norm(S - xi, axis=1)) for xi in x])
    assert np.all(brute >= np.abs(q) - 1e-12)
    spacing = np.sqrt(4 * np.pi * 9.0 / BRUTE_SAMPLES)  # area bound / samples
    assert np.max(brute - np.abs(q)) < spacing
    assert np.all((q < 0) == (np.sum((x / axes) ** 2, axis=1) < 1))


def test_polygon_nonconvex():
    P = Polygon(((0, 0), (2, 0), (2, 2), (1, 1), (0, 2)))
    q = P.signed_distance(np.array([[1.0, 1.5], [1.0, 0.25], [3.0, 3.0], [-1.0, 1.0]]))
    np.testing.assert_allclose(q, [np.sqrt(2) / 4, -0.25, np.sqrt(2), 1.0], atol=EXACT)
    assert not P.is_convex
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 3, size=(200, 2))
    e = P.normal(x)
    for j in range(2):
        dx = np.zeros(2)
        dx[j] = FD_STEP
        fd = (P.signed_distance(x + dx) - P.signed_distance(x - dx)) / (2 * FD_STEP)
        ok = np.abs(fd - e[:, j]) < FD_TOL
        assert ok.mean() > 0.97  # medial-axis points (kinks of q_n) are a null set


@pytest.mark.parametrize(
    "make",
    [
        lambda: Ball((0.0, 0.0), -1.0),
        lambda: Box((0.0, 1.0), (1.0, 0.5)),
        lambda: Ellipsoid((0.0,), (1.0, 2.0)),
        lambda: Polygon(((0, 0), (1, 1), (1, 0), (0, 1))),
    ],
)
def test_bad_geometry_raises(make):
    with pytest.raises(GeometryError):
        make()
