"""P1 (discontinuous linear) densities on N-D patches: collocation points, basis, integrals.

Closed forms on a sphere of radius R in R^N, at points x on it (MATH.md §8): the single layer of
the density 1 is ``R / (N - 2)``; of the density ``y_c`` (R times a degree-1 spherical harmonic)
it is ``R x_c / N`` (``S Y_l = R Y_l / (2l + N - 2)``); the double layer of 1 is ``-1/2`` (Gauss).
"""

from functools import cache

import numpy as np
import pytest

from vpf_sym import bem
from vpf_sym.bem import _fareval, _p1patch, _p1solve
from vpf_sym.exceptions import InputError

pytest.importorskip("numba")

EXACT_TOL = 1e-12  # algebraic identities (moments, Lagrange property): a few roundings
# Quadrature of the assembled P1 rows (N = 4, res 2, eta 1.0): measured 7.7e-6 for K 1 and
# 1.5e-5 for S 1 (relative); 20x margin for the summation order and the map's rounding
ROW_TOL = 3e-4
# S y_c: the P1 interpolant of y_c (not linear in the cube coordinates) errs O(h^2) per patch;
# measured 8.0e-3 (res 2) and 2.9e-3 (res 3), slope 2.5 in h; 1.5x margin (rounding is 1e-13)
INTERP_TOL = {2: 1.2e-2, 3: 4.5e-3}
RADIUS = 1.3


@pytest.fixture(autouse=True)
def _kernels_on(monkeypatch):
    monkeypatch.delenv(_fareval.ENV_SWITCH, raising=False)


@pytest.mark.parametrize("d1", [3, 4, 5])
def test_collocation_points_are_a_degree_two_rule(d1):
    """Equal weights at the points integrate 1, t_i and t_i t_j over [-1, 1]^d1 exactly."""
    t = _p1patch.collocation_points(d1)
    assert t.shape == (d1 + 1, d1)
    assert np.abs(t).max() < 0.75  # inside the cell, away from its edges
    np.testing.assert_allclose(t.mean(axis=0), 0.0, atol=EXACT_TOL)
    np.testing.assert_allclose(t.T @ t / (d1 + 1), np.eye(d1) / 3, atol=EXACT_TOL)


@pytest.mark.parametrize("d1", [3, 5])
def test_lagrange_basis(d1):
    """L_j(t_a) = delta_ja and sum_j L_j = 1 everywhere (constants are represented)."""
    t = _p1patch.collocation_points(d1)
    c = _p1patch.lagrange(t)
    np.testing.assert_allclose(_p1patch.basis_values(c, t), np.eye(d1 + 1), atol=EXACT_TOL)
    other = np.random.default_rng(d1).uniform(-1, 1, (20, d1))
    np.testing.assert_allclose(_p1patch.basis_values(c, other).sum(axis=1), 1.0, atol=EXACT_TOL)


def test_slabs_tile_the_cell():
    """Self box plus slabs cover [-1, 1]^3 without overlap: volumes add to 8, and random points
    lie in exactly one piece."""
    t = _p1patch.collocation_points(3)
    delta = 1 - np.abs(t).max()
    cen, hal, cnt = _p1patch.slabs(t, delta)
    pts = np.random.default_rng(3).uniform(-1, 1, (2000, 3))
    for a in range(len(t)):
        vol = (2 * delta) ** 3 + np.prod(2 * hal[a, : cnt[a]], axis=1).sum()
        assert abs(vol - 8.0) < EXACT_TOL
        inside = np.all(np.abs(pts[:, None] - cen[a, : cnt[a]]) <= hal[a, : cnt[a]], axis=2)
        in_box = np.all(np.abs(pts - t[a]) <= delta, axis=1)
        np.testing.assert_array_equal(inside.sum(axis=1) + in_box, 1)


@cache
def _rows(dim, res):
    b = _p1patch.p1_boundary(bem.sphere(np.zeros(dim), RADIUS, res))
    idx = np.arange(b.size)
    s, k = _p1solve.columns(b, 1.0, b.nodes, idx)
    own = _p1solve.self_terms(b, 1.0)
    cols = (idx // dim)[:, None] * dim + np.arange(dim)
    s[idx[:, None], cols] += own[:, :, 0]
    k[idx[:, None], cols] += own[:, :, 1]
    return b, s, k


def test_sphere_layers_of_constants():
    """Rows of S and K (self box + slabs + neighbours + far) against the closed forms."""
    dim = 4
    b, s, k = _rows(dim, 2)
    assert np.abs(k.sum(axis=1) + 0.5).max() < ROW_TOL
    assert np.abs(s.sum(axis=1) / (RADIUS / (dim - 2)) - 1).max() < ROW_TOL
    np.testing.assert_allclose(b.weights.sum(), bem.sphere(np.zeros(dim), RADIUS, 2).measure)


@pytest.mark.parametrize("res", [2, 3])
def test_sphere_single_layer_of_linear_density(res):
    """S applied to the nodal values of y_c: R x_c / N at every node (interpolation error)."""
    dim = 4
    b, s, _ = _rows(dim, res)
    for c in range(dim):
        err = np.abs(s @ b.nodes[:, c] - RADIUS * b.nodes[:, c] / dim).max()
        assert err / (RADIUS**2 / dim) < INTERP_TOL[res], f"axis {c}: {err:.2e}"


def test_order_is_validated():
    dom = bem.Domain(outer=bem.sphere(np.zeros(4), 2.0, 1), holes=[bem.sphere(np.zeros(4), 1.0, 1)])
    with pytest.raises(InputError, match="order must be 0"):
        bem.solve(dom, dirichlet=1.0, order=2)
    with pytest.raises(InputError, match="order=1 needs N >= 4 patch"):
        disc = bem.Domain(outer=bem.sphere(np.zeros(2), 2.0, 32))
        bem.solve(disc, dirichlet=lambda p: p[:, 0], order=1)
