"""Sparse-grid (combination technique) fill of the folded orthant chart tables (private).

The tensor tables of :mod:`~vpf_sym.control._spatial_nd` hold ``F(i, u, s)`` at ``n^(N-1)``
chart nodes per face and level (``n = 7``: two pieces of three cells per axis). In N = 5, 6
that is 10^4 - 10^5 nodes per face and level, each a near-singular BEM representation sum.
Here the table is filled from a sparse subset of those nodes.

Per chart axis three nested node sets of the ``n`` table nodes (the break between the two
pieces at index ``b = cells[0]``):

* level 0: ``{0}`` (the face centre line: constant in ``u_j``);
* level 1: ``{0, b, n-1}`` (piecewise linear on the two pieces);
* level 2: all ``n`` nodes (the table's own piecewise cubic, stencils inside a piece).

``P_l`` (n, |G_l|) interpolates level-``l`` node values to all ``n`` nodes (``P_2 = I``). For a
downward-closed set ``I`` of level vectors ``l`` (here ``{l in {0,1,2}^(N-1): |l|_1 <= L}``)
the combination technique ([Griebel, Schneider, Zenger 1992]; the inclusion-exclusion form
for any downward-closed set) is

.. math:: F = \\sum_{l \\in I} c_l \\bigotimes_j P_{l_j} f|_{G_l},\\qquad
          c_l = \\sum_{z \\in \\{0,1\\}^{N-1},\\ l + z \\in I} (-1)^{|z|}.

It is exact for functions that are sums of terms depending on at most ``L / 2`` axes at
full resolution (``L = 2 (N-1)`` is the full tensor table), and it needs ``f`` only on the
union of the grids ``G_l`` (the sparse grid, nested sets). The level coordinate ``s`` stays
fully resolved (the fields vary most across the band); the end levels carry the Dirichlet
values exactly, so ``F`` is constant on Gamma and Gamma_delta as before (``Q_n = e_n`` there).
"""

from __future__ import annotations

import itertools

import numpy as np


def level_nodes(n: int, brk: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Node indices (into the ``n`` table nodes of one axis) of levels 0, 1, 2."""
    return np.array([0]), np.array([0, brk, n - 1]), np.arange(n)


def prolongations(t: np.ndarray, brk: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``P_0, P_1, P_2`` (n, |G_l|) for one axis with node coordinates ``t`` (n,)."""
    n = len(t)
    p0 = np.ones((n, 1))
    p1 = np.zeros((n, 3))
    for k in range(n):
        if k <= brk:
            a, b, c0 = t[0], t[brk], 0
        else:
            a, b, c0 = t[brk], t[n - 1], 1
        w = (t[k] - a) / (b - a)
        p1[k, c0], p1[k, c0 + 1] = 1.0 - w, w
    return p0, p1, np.eye(n)


def index_set(d: int, total: int) -> list[tuple[int, ...]]:
    """``{l in {0,1,2}^d : |l|_1 <= total}`` (downward closed)."""
    return [lv for lv in itertools.product(range(3), repeat=d) if sum(lv) <= total]


def coefficients(levels: list[tuple[int, ...]]) -> dict[tuple[int, ...], int]:
    """Combination coefficients ``c_l != 0`` of a downward-closed index set."""
    have = set(levels)
    d = len(levels[0])
    out = {}
    for lv in levels:
        c = 0
        for z in itertools.product((0, 1), repeat=d):
            if tuple(a + b for a, b in zip(lv, z, strict=True)) in have:
                c += (-1) ** sum(z)
        if c:
            out[lv] = c
    return out


def sparse_mask(sizes: list[int], brks: list[int], total: int) -> np.ndarray:
    """Boolean (n_1, ..., n_d): the tensor nodes in the union of the grids ``G_l``."""
    mask = np.zeros(sizes, dtype=bool)
    for lv in coefficients(index_set(len(sizes), total)):
        sets = [level_nodes(n, b)[k] for n, b, k in zip(sizes, brks, lv, strict=True)]
        mask[np.ix_(*sets)] = True
    return mask


def combine(vals: np.ndarray, nodes: list[np.ndarray], brks: list[int],
            total: int) -> np.ndarray:
    """The combination-technique table (n_1, ..., n_d, ...) from node values ``vals`` of the
    same shape that are valid on :func:`sparse_mask` (other entries are ignored)."""
    d = len(nodes)
    sizes = [len(t) for t in nodes]
    P = [prolongations(t, b) for t, b in zip(nodes, brks, strict=True)]
    S = [level_nodes(n, b) for n, b in zip(sizes, brks, strict=True)]
    out = np.zeros(vals.shape)
    for lv, c in coefficients(index_set(d, total)).items():
        blk = vals[np.ix_(*[S[j][k] for j, k in enumerate(lv)])]
        for j, k in enumerate(lv):  # apply P_{l_j} along axis j
            if k < 2:
                blk = np.moveaxis(np.tensordot(P[j][k], blk, axes=([1], [j])), 0, j)
        out += c * blk
    return out

