"""Tables of the N-D band fields: BEM values at the folded orthant chart nodes (private).

:func:`_table` evaluates a BEM solution (or any object with ``represent``) at the chart nodes
of every level of :mod:`~vpf_sym.control._spatial_nd`, every node or a sparse grid filled by
the combination technique (:mod:`._sparse_table`); :func:`_repair` replaces the combined node
columns that break the maximum principle by the BEM values (V1n tables; V2n tables skip it,
see :func:`~vpf_sym.control._spatial_nd.build_nd_field`). Mirror solutions evaluate the
nodes through the compiled value-only sums (:mod:`vpf_sym.bem._mirror_eval`).
"""

from __future__ import annotations

import numpy as np

from vpf_sym.control._grid import _weights1
from vpf_sym.control._orthant_chart import OrthantChart
from vpf_sym.control._sparse_table import combine, sparse_mask


def _table(sol, ch: OrthantChart, levels: np.ndarray, v_first: float,
           sparse: int | None = None, stats: dict | None = None,
           repair: bool = True) -> np.ndarray:
    """``F`` (N, nmax^(N-1), nq): the BEM solution at the chart nodes (zero padded); the end
    levels get the Dirichlet values exactly. ``sparse = L``: evaluate only the sparse grid of
    total level ``L`` and fill the rest by the combination technique
    (:mod:`~vpf_sym.control._sparse_table`); ``None``: every node. ``stats["bem_points"]``
    is increased by the number of representation-formula evaluations. ``repair``: sparse
    tables get :func:`_repair` (V1n); False leaves the combination as it is (V2n, see
    :func:`~vpf_sym.control._spatial_nd.build_nd_field`)."""
    n = ch.dim
    nmax = int(ch.sizes.max())
    nq = len(levels)
    out = np.zeros((n, nmax ** (n - 1), nq))
    out[..., 0], out[..., -1] = v_first, 0.0
    pts, where = [], []
    for i in range(n):
        cols = [j for j in range(n) if j != i]
        grids = np.meshgrid(*[ch.nodes(j) for j in cols], indexing="ij")
        u = np.stack([g.ravel() for g in grids], axis=1)
        full = np.ravel_multi_index(
            tuple(np.stack(np.meshgrid(*[np.arange(ch.sizes[j]) for j in cols],
                                       indexing="ij"), axis=0).reshape(n - 1, -1)),
            (nmax,) * (n - 1))
        if sparse is not None:
            keep = sparse_mask([int(ch.sizes[j]) for j in cols],
                               [int(ch.cells[j][0]) for j in cols], sparse).ravel()
            u, full = u[keep], full[keep]
        for kq in range(1, nq - 1):
            pts.append(ch.points(i, u, float(levels[kq])))
            where.append((i, full, kq))
    x = np.concatenate(pts)
    scale = float(np.max(np.abs(x - ch.c))) + 1e-300
    keys = np.round((x - ch.c) / scale * 1e9).astype(np.int64)
    _, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    vals = sol.represent(x[first], gradient=False)[0][inv.ravel()]  # nodes inside the band
    if stats is not None:
        stats["bem_points"] = stats.get("bem_points", 0) + len(first)
    pos = 0
    for i, full, kq in where:
        out[i, full, kq] = vals[pos: pos + len(full)]
        pos += len(full)
    if sparse is not None:
        for i in range(n):
            cols = [j for j in range(n) if j != i]
            blk = out[i].reshape((nmax,) * (n - 1) + (nq,))
            sub = blk[tuple(slice(0, int(ch.sizes[j])) for j in cols)]
            blk[tuple(slice(0, int(ch.sizes[j])) for j in cols)] = combine(
                sub, [ch.nodes(j) for j in cols], [int(ch.cells[j][0]) for j in cols], sparse)
        out[..., 0], out[..., -1] = v_first, 0.0
        if repair:
            _repair(out, sol, ch, levels, v_first, stats)
    return out


def _repair(out: np.ndarray, sol, ch: OrthantChart, levels: np.ndarray, v_first: float,
            stats: dict | None) -> None:
    """Node columns of a sparse-filled table that break the maximum principle get the BEM
    values themselves (in place). The exact field lies strictly between its end values and
    (level sets convex: MATH.md §7, Lewis) decreases along ``q``, so a combined column with a
    non-negative step or a value outside ``(0, v_first)`` is a combination-technique error,
    not the field: at N = 6 box corners (every tangent coordinate on the arc piece, the field
    depends on all axes) it overshot by 0.06 C and gave -0.04 C at q = 0.73 delta where the
    BEM gives +0.015 C. Hopf's lemma makes the normal derivative strictly negative on both
    end levels, so a column whose level-stencil slope at an end is >= 0 is repaired too (6-D
    box corners: BEM values ~0.01 C near Gamma_delta, end slope -0.01, below the combination's
    error). ``stats["repaired"]``: columns replaced (each ``nq - 2`` BEM points)."""
    n, nq = ch.dim, len(levels)
    inner = out[..., 1:-1]
    live = np.any(inner != 0, axis=-1)  # padded entries are all zero
    ends = np.maximum(out[..., :4] @ np.array(_weights1(-1.0)[1]),
                      out[..., -4:] @ np.array(_weights1(2.0)[1]))  # dF/ds at both ends
    bad = live & (np.any(np.diff(out, axis=-1) >= 0, axis=-1) | (ends >= 0)
                  | np.any((inner <= 0) | (inner >= v_first), axis=-1))
    nmax = int(ch.sizes.max())
    faces, flat = np.nonzero(bad)
    if stats is not None:
        stats["repaired"] = stats.get("repaired", 0) + len(faces)
    if not len(faces):
        return
    pts = []
    for i, j in zip(faces.tolist(), flat.tolist(), strict=True):
        cols = [t for t in range(n) if t != i]
        idx = np.unravel_index(j, (nmax,) * (n - 1))
        u = np.array([[ch.nodes(t)[k] for t, k in zip(cols, idx, strict=True)]])
        pts += [ch.points(i, u, float(q)) for q in levels[1:-1]]
    vals = sol.represent(np.concatenate(pts), gradient=False)[0]
    out[faces, flat, 1:-1] = vals.reshape(len(faces), nq - 2)
    if stats is not None:
        stats["bem_points"] = stats.get("bem_points", 0) + len(vals)
