"""Sparse-grid (combination technique) tables of the N-D band fields (no BEM; fast).

The combination technique of :mod:`vpf_sym.control._sparse_table` against its defining
properties (coefficients of a downward-closed set sum to 1, the full set is the tensor table,
exactness on the functions of its sparse space, the node counts of the sparse grid), then the
filled chart tables against exact fields: at N = 4 against the existing tensor table filled
from the same field, at N = 5, 6 against the exact field at random band points.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from vpf_sym.control import _sparse_table as T
from vpf_sym.control import _spatial_nd as S
from vpf_sym.control.fields import C_V1N
from vpf_sym.control.obstacles import Box, Ellipsoid

EXACT_TOL = 1e-12  # combination of exactly reproduced pieces: rounding of ~100 terms only
HOPF_Q = 1e-6  # Q_n = e_n checked at q_n = HOPF_Q delta (at q_n ~ 1e-12 the ellipsoid's
# closest-point normal is itself rounding noise)
HOPF_ANGLE = 1e-4  # |Q_n - e_n| there: the tangential gradient grows like q_n/delta from 0
TENSOR_V = 5e-3  # N = 4 tensor table vs the exact field, |V error| / C: cubic Lagrange on
# 3 cells per piece and 7 graded levels (~1.1e-3 box, ~2.6e-3 ellipsoid seen)
SPARSE_VS_TENSOR = {3: 2.0, 4: 1.2}  # N = 4, sparse total level L: its error / the tensor
# table's (~1.4x / 1.1x and ~1.0x seen: L = 4 misses only 3-axis interactions)
IMAGE_AMP = 0.2  # image part / C at the face centre: the size of the tangential variation of
# the BEM V1n (its departure from the 1-D profile is ~0.1-0.3 C near edges and corners)
INTERP_V_ND = {5: 6e-3, 6: 6e-2}  # |V1n - exact| / C at random band points with the tables
# of SPARSE[N]: N = 5 (L = 4) ~8e-4 / 2.4e-3 seen (box / ellipsoid); N = 6 (L = 3) drops
# the 4- and 5-axis interactions of corner regions, ~1.6e-2 / 3.2e-2 seen


def test_coefficients_sum_to_one_and_the_full_set_is_the_tensor_table():
    for d in (2, 3, 5):
        for total in range(0, 2 * d + 1):
            c = T.coefficients(T.index_set(d, total))
            assert sum(c.values()) == 1, (d, total)
        assert T.coefficients(T.index_set(d, 2 * d)) == {(2,) * d: 1}
    # the classical formula: c_l = (-1)^k C(d-1, k) on |l| = L - k when no level is capped
    c = T.coefficients(T.index_set(3, 2))
    assert c[(1, 1, 0)] == 1 and c[(1, 0, 0)] == -2 and c[(0, 0, 0)] == 1


@pytest.mark.parametrize(("d", "total", "count"), [(3, 3, 87), (4, 4, 481), (5, 3, 311),
                                                   (5, 2, 71)])
def test_sparse_grid_node_counts(d, total, count):
    """Increments 1, 2, 4 nodes per level on a 7-node axis: sum over |l| <= L of products."""
    mask = T.sparse_mask([7] * d, [3] * d, total)
    inc = (1, 2, 4)
    expect = sum(math.prod(inc[k] for k in lv) for lv in T.index_set(d, total))
    assert mask.sum() == expect == count


def _axis():
    return np.concatenate([np.linspace(0.0, 1.0, 4)[:-1], np.linspace(1.0, 1.7, 4)])


def test_combination_is_exact_on_its_sparse_space_and_not_beyond():
    """``L = 2 k``: exact at every node on sums of terms in <= k axes (any node values)."""
    rng = np.random.default_rng(11)
    d, t = 4, _axis()
    nodes, brks = [t] * d, [3] * d
    g1 = rng.normal(size=(d, 7))
    g2 = rng.normal(size=(d, d, 7, 7))
    grid = np.meshgrid(*[np.arange(7)] * d, indexing="ij")
    add = sum(g1[j][grid[j]] for j in range(d))
    pair = add + sum(g2[j, k][grid[j], grid[k]]
                     for j, k in itertools.combinations(range(d), 2))
    assert np.max(np.abs(T.combine(add, nodes, brks, 2) - add)) < EXACT_TOL
    assert np.max(np.abs(T.combine(pair, nodes, brks, 4) - pair)) < EXACT_TOL
    assert np.max(np.abs(T.combine(pair, nodes, brks, 3) - pair)) > 1e-2  # can fail
    trailing = np.stack([pair, 2 * pair], axis=-1)  # trailing (level) axes ride along
    out = T.combine(trailing, nodes, brks, 4)
    assert np.max(np.abs(out[..., 1] - 2 * pair)) < EXACT_TOL
    # values off the sparse grid are never read
    junk = np.where(T.sparse_mask([7] * d, brks, 4), pair, np.nan)
    assert np.max(np.abs(T.combine(junk, nodes, brks, 4) - pair)) < EXACT_TOL


class _Exact:
    """Stand-in for a BEM solution: ``represent`` returns an exact field, counting points."""

    def __init__(self, fn):
        self.fn = fn
        self.points = 0

    def represent(self, x, gradient=False):
        self.points += len(x)
        return self.fn(x), None


def _image_field(region, rho, delta):
    """``C (1 - q/delta) + sin^2(pi q/delta) H``, ``H = sum`` of the Green's function at the
    ``2^N`` mirror images of a point inside the obstacle: even, C on Gamma and 0 on
    Gamma_delta, and ``H`` is not a sum of terms in few axes (it couples all of them)."""
    n = region.dim
    c = (np.asarray(region.center) if isinstance(region, Ellipsoid) else
         0.5 * (np.asarray(region.lower) + np.asarray(region.upper)))
    half = (np.asarray(region.semi_axes) if isinstance(region, Ellipsoid) else
            0.5 * (np.asarray(region.upper) - np.asarray(region.lower)))
    p0 = 0.3 * half / math.sqrt(n)  # inside both shapes
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))

    def images(x):
        r = np.linalg.norm((x - c)[:, None, :] - signs[None] * p0, axis=2)
        return np.sum(r ** (2.0 - n), axis=1)

    ref = c.copy()
    ref[0] += half[0] + rho  # face centre on Gamma: H = IMAGE_AMP C there
    scale = IMAGE_AMP * C_V1N / float(images(ref[None])[0])

    def fn(x):
        d, _, _ = region.closest(x)
        q = d - rho
        return C_V1N * (1 - q / delta) + np.sin(np.pi * q / delta) ** 2 * scale * images(x)

    return fn


def _table_field(region, delta, rho, fn, sparse):
    ch, _, kappa = S._chart_and_maps(region, delta, rho)
    kappa += S.GRADING * delta
    sol = _Exact(fn)
    F1 = S._table(sol, ch, S._qlevels(S.NQ, 0.0, delta, kappa), C_V1N, sparse)
    F2 = np.zeros(F1.shape[:-1] + (S.NQ2,))
    f = S.NdSpatialBandField(region, delta, 0.4 * delta, rho, ch, F1, F2, kappa, kappa, None,
                             None)
    return f, sol.points


def _shape(kind, n):
    if kind == "box":
        return Box(tuple([-0.15] * n), tuple([0.15, 0.2, 0.1, 0.15, 0.25, 0.15][:n])), 0.03
    return Ellipsoid((0.0,) * n, tuple([0.5, 0.4, 0.45, 0.35, 0.3, 0.4][:n])), 0.0


@pytest.mark.parametrize("total", [3, 4])
@pytest.mark.parametrize("kind", ["box", "ellipsoid"])
def test_sparse_table_at_n4_against_the_tensor_table_and_the_exact_field(kind, total, ray_points):
    delta = 0.3
    reg, rho = _shape(kind, 4)
    fn = _image_field(reg, rho, delta)
    tensor, n_full = _table_field(reg, delta, rho, fn, None)
    sparse, n_sparse = _table_field(reg, delta, rho, fn, total)
    assert n_sparse < 0.6 * n_full
    rng = np.random.default_rng(12)
    x = ray_points(reg, rng.uniform(0.02, 0.98, 200) * delta, rng, rho=rho)
    e_t = np.max(np.abs(tensor.V1n(x) - fn(x))) / C_V1N
    e_s = np.max(np.abs(sparse.V1n(x) - fn(x))) / C_V1N
    assert e_t < TENSOR_V
    assert e_s < SPARSE_VS_TENSOR[total] * e_t
    on = ray_points(reg, np.zeros(20), rng, rho=rho)  # Gamma: the exact end level
    assert np.max(np.abs(sparse.V1n(on) - C_V1N)) < EXACT_TOL
    near = ray_points(reg, np.full(20, HOPF_Q * delta), rng, rho=rho)
    assert np.max(np.linalg.norm(sparse.Qn(near) - reg.normal(near), axis=1)) < HOPF_ANGLE


@pytest.mark.parametrize("n", [5, 6])
@pytest.mark.parametrize("kind", ["box", "ellipsoid"])
def test_sparse_tables_at_n5_n6_against_the_exact_field(kind, n, ray_points):
    delta = 0.3
    reg, rho = _shape(kind, n)
    fn = _image_field(reg, rho, delta)
    f, points = _table_field(reg, delta, rho, fn, S.SPARSE[n])
    full = n * 7 ** (n - 1) * (S.NQ - 2)
    assert points < 0.25 * full  # the point of the sparse grid
    rng = np.random.default_rng(13)
    x = ray_points(reg, rng.uniform(0.02, 0.98, 200) * delta, rng, rho=rho)
    assert np.max(np.abs(f.V1n(x) - fn(x))) / C_V1N < INTERP_V_ND[n]
