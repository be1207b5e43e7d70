"""Chunked assembly of the collocation system of the direct BIE [17].

Row ``i`` (node ``x_i``): ``sum_j (1/2 delta_ij + K_ij) V_j - S_ij phi_j = 0``. Unknown per node:
``phi_j`` where V is given (Dirichlet), ``V_j`` where phi is given (Neumann). Rows are built in
blocks of at most ``BLOCK_ENTRIES / n`` so only the final ``(n, n)`` matrix is held in full.
"""

from __future__ import annotations

import sys

import numpy as np
from tqdm import tqdm

from vpf_sym.bem import _collocation, _nystrom2d, _panels2d
from vpf_sym.bem._regions import Ball
from vpf_sym.bem.domain import Domain

BLOCK_ENTRIES = 3_000_000  # (rows x unknowns x quadrature points) per assembly block
PROGRESS_MIN = 4000  # show a progress bar (on a terminal) from this many unknowns


def node_index(domain: Domain):
    """Unknown numbering of ``domain``: ``(boundaries, offsets (B + 1,), nodes (n, N), owner (n,),
    local (n,))``: boundary ``k`` owns unknowns ``offsets[k]:offsets[k + 1]``, ``owner`` is the
    boundary of each unknown and ``local`` its index on that boundary."""
    bounds = domain.boundaries
    offsets = np.concatenate([[0], np.cumsum([b.size for b in bounds])]).astype(int)
    n = int(offsets[-1])
    nodes = np.concatenate([b.nodes for b in bounds])
    owner = np.repeat(np.arange(len(bounds)), [b.size for b in bounds])
    return bounds, offsets, nodes, owner, np.arange(n) - offsets[owner]


def log_scale(domain: Domain) -> float:
    """Length L of the 2-D kernel ``-ln(r/L)/(2 pi)``: twice the outer boundary's diameter."""
    return float(2 * np.linalg.norm(np.ptp(domain.outer.nodes, axis=0)))


def _block_columns(domain, k, x, self_idx, scale, pairs, excess):
    b = domain.boundaries[k]
    sign = 1.0 if k == 0 else -1.0
    if b.kind == "nystrom":
        return (*_nystrom2d.columns(b, sign, x, self_idx, scale), None)
    if b.kind == "panel2d":
        return (*_panels2d.columns(b, sign, x, self_idx, scale), None)
    return _collocation.columns(b, sign, x, self_idx, pairs, excess)


def assemble(
    domain: Domain,
    dirichlet: np.ndarray,
    values: np.ndarray,
    fluxes: np.ndarray,
    excess: tuple | None = None,
):
    """System matrix ``A (n, n)`` and right side ``(n,)`` for the unknowns described above.

    ``excess`` (see :class:`~vpf_sym.bem.bc.NodeData`) adds the known data's deviation from its
    element constants to the right side: ``int e_phi Phi - e_V d_nu Phi`` at every node.
    """
    bounds, offsets, nodes, owner, local = node_index(domain)
    n = int(offsets[-1])
    rowsum = np.isin(owner, [k for k, b in enumerate(bounds) if b.kind in ("triangles", "patches")])
    scale = log_scale(domain)
    q = max(max(b.quad_weights.shape[1] if b.quad_weights.size else 1 for b in bounds), 2)
    if all(_collocation.fast_columns(b) for b in bounds):
        q = 2  # compiled columns: no (rows x elements x rule points) work arrays
    step = max(1, BLOCK_ENTRIES // (n * q))
    all_pairs = {
        k: _collocation.near_pairs(b, nodes)
        for k, b in enumerate(bounds)
        if b.kind in ("triangles", "patches")
    }
    # single layer of a uniform density on an N-sphere (N >= 3), seen from the sphere:
    # int Phi dS = R / (N - 2); the S diagonal absorbs the quadrature error of S 1 (singularity
    # subtraction: S phi = S (phi - phi_i) + phi_i S 1). Measured: N=5 fundamental-solution
    # error 1.5e-2 -> 1.0e-2; neutral at N = 4, 6.
    sphere_sums = {
        k: float(b.region.radius) / (b.dim - 2)  # type: ignore[attr-defined]
        for k, b in enumerate(bounds)
        if b.kind == "patches" and isinstance(b.region, Ball)
    }
    a_mat = np.empty((n, n))
    rhs = np.empty(n)
    neu = ~dirichlet
    show = None if n >= PROGRESS_MIN and sys.stderr.isatty() else True
    for s in tqdm(range(0, n, step), desc="BEM assembly", unit="block", disable=show):
        rows = np.arange(s, min(n, s + step))
        x = nodes[rows]
        s_blk = np.empty((rows.size, n))
        extra = np.zeros(rows.size)
        k_blk = np.empty((rows.size, n))
        for k in range(len(bounds)):
            self_idx = np.where(owner[rows] == k, local[rows], -1)
            pairs = None
            if k in all_pairs:
                pr, pc = all_pairs[k]
                lo, hi = np.searchsorted(pr, [rows[0], rows[-1] + 1])
                pairs = (pr[lo:hi] - rows[0], pc[lo:hi])
            ex = excess[k] if excess else None
            sk, kk, corr = _block_columns(domain, k, x, self_idx, scale, pairs, ex)
            if corr is not None:  # known data's deviation from its element constants
                extra += corr
            s_blk[:, offsets[k] : offsets[k + 1]] = sk
            k_blk[:, offsets[k] : offsets[k + 1]] = kk
        diag = (np.arange(rows.size), rows)
        for k, exact in sphere_sums.items():
            mine = owner[rows] == k
            own = s_blk[mine, offsets[k] : offsets[k + 1]].sum(axis=1)
            s_blk[diag[0][mine], diag[1][mine]] += exact - own
        rs = rowsum[rows]
        k_blk[diag] += 0.5
        # row-sum identity (1/2 I + K) 1 = 0 fixes the collocation diagonals
        k_blk[diag[0][rs], diag[1][rs]] -= k_blk[rs].sum(axis=1)
        a_mat[rows] = np.where(dirichlet[None, :], -s_blk, k_blk)
        rhs[rows] = s_blk[:, neu] @ fluxes[neu] - k_blk[:, dirichlet] @ values[dirichlet] + extra
    for b in bounds:
        _collocation.release(b)
    return a_mat, rhs
