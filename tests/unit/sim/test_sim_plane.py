"""The picture plane of N-D scenarios: orthonormal, through start and target, through the
obstacle's centre; 2-D fields use the identity plane."""

from __future__ import annotations

import types

import numpy as np

from vpf_sym.sim.plane import slice_plane

EXACT = 1e-12  # a few roundings of O(1) numbers


def ball(center):
    return types.SimpleNamespace(center=tuple(center), lower=None, vertices=None)


def test_two_d_plane_is_the_identity():
    p = slice_plane([2.0, 2.0], [2.0, 0.0], [ball([1.0, 1.0])])
    assert p.identity
    x = np.random.default_rng(0).normal(size=(5, 2))
    np.testing.assert_array_equal(p.to_plane(x), x)


def test_nd_plane_contains_start_target_and_obstacle_centre():
    rng = np.random.default_rng(1)
    x0, xd, c = rng.normal(size=(3, 6))
    p = slice_plane(x0, xd, [ball(c)])
    basis = np.stack([p.e1, p.e2])
    np.testing.assert_allclose(basis @ basis.T, np.eye(2), atol=EXACT)
    for point in (x0, xd, c):  # each lies in the plane: projection round-trips
        np.testing.assert_allclose(p.to_field(p.to_plane(point)), point[None], atol=EXACT)
    np.testing.assert_allclose(p.to_plane(x0), [[0.0, 0.0]], atol=EXACT)
    st = p.to_plane(xd)[0]
    assert st[0] > 0 and abs(st[1]) < EXACT  # target along +s


def test_obstacle_on_the_line_uses_the_path_deviation():
    x0, xd = np.zeros(6), np.r_[2.0, np.zeros(5)]
    path = np.zeros((20, 6))
    path[:, 0] = np.linspace(0, 2, 20)
    path[:, 3] = np.sin(np.linspace(0, np.pi, 20)) * 0.4  # detour along joint 4
    p = slice_plane(x0, xd, [ball([1.0, 0, 0, 0, 0, 0])], [path])
    np.testing.assert_allclose(np.abs(p.e2), np.eye(6)[3], atol=EXACT)
