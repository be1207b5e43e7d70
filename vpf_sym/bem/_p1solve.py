"""Assembly and evaluation of the P1 patch discretisation (:mod:`._p1patch`), compiled kernels.

Collocation of the direct BIE [17] at the ``N`` nodes of every patch: row ``i`` is
``1/2 V_i + sum_j K_ij V_j - S_ij phi_j = 0`` with ``S_ij, K_ij`` the single and double layers of
basis function ``j`` at node ``i`` (MATH.md §8). Every (node, patch) pair uses the adaptive rule
of :mod:`._jitp1` (acceptance ratio :data:`ETA`, depth cap as P0); a node's own patch adds the
pyramid rule of its box and the slabs around it. As for P0, the double-layer diagonal is then
reset by the row-sum identity ``(1/2 + K) 1 = 0`` (the basis sums to 1 on every patch) and, on
spheres, the single-layer diagonal by ``S 1 = R / (N - 2)`` (measured N = 6 res 2 shell error
1.0e-2 -> 9.1e-3). Known data enter through their values at the nodes (their P1 interpolant,
as accurate as the density's).

Cost (N = 6, res 2 shell, 4,608 unknowns): assembly ~100 s of CPU (the adaptive near rule on
nodes ~0.14 cell from patch edges), solve 2 s, evaluation ~50 ms per point.
"""

from __future__ import annotations

import sys

import numpy as np
from tqdm import tqdm

from vpf_sym.bem import _fareval, _patch_quad, _patches
from vpf_sym.bem._assembly import node_index
from vpf_sym.bem._p1patch import P1Boundary, slabs
from vpf_sym.bem._regions import Ball
from vpf_sym.bem.domain import Domain
from vpf_sym.bem.green import sphere_area
from vpf_sym.exceptions import BemError

EXTRA_LEVELS = 0  # subdivision levels beyond P0's MAX_LEVEL (1 at N = 6: > 10 min assembly)
ETA = {4: 1.0}  # acceptance ratio of the assembly by N (else P0's eta_nodes): nodes lie ~0.1
# cell from patch edges, so neighbours split more than for P0. Measured N = 4 res 2, sphere
# S 1 against R/(N-2): 5.7e-3 at 0.5, 8.9e-6 at 1.5
ROW_BLOCK = 64  # rows per compiled call (progress granularity, thread balance)
ROWSUM = True  # reset the K diagonal by (1/2 + K) 1 = 0
SPHERE_SUMS = True  # reset the S diagonal of spheres by S 1 = R / (N - 2) (as P0). Measured
# shell errors with / without: N = 6 res 2 9.1e-3 / 1.0e-2; N = 5 res 2 1.8e-2 / 1.4e-2;
# N = 4 unchanged (its eta 1.0 rows are already exact to 1e-5)
_GAUSS_T = 8  # pyramid rule of the self box: points along the axis (as _patches)
GAUSS_SELF = {4: 6, 5: 5}  # per axis on the faces of the self box's pyramids (else 3): the box
# is ~1/4 of the cell, its share of a row of S is small (N = 6: 4^4 -> 3^4 face points, 3x
# faster, changes the shell error by < 1e-4)


def _kernels():
    jit = _fareval.kernels("_jitp1")
    if jit is None:
        raise BemError("order=1 needs the compiled kernels: install numba and unset VPF_SYM_JIT=0")
    return jit


def _geometry_args(b: P1Boundary) -> tuple:
    """The geometry arguments of :mod:`._jitp1` kernels (from :func:`._patch_quad._prepared`)."""
    prep = _patch_quad._prepared(b.geometry)  # type: ignore[arg-type]
    if prep is None:
        raise BemError("order=1: this patch map has no compiled twin")
    (kind, prm, c, h, k, node, diam0, r0y, r0w, r0n, child, pts, gw, gx, gidx, area) = prep[1]
    return (kind, prm, c, h, k, node, diam0, r0y, r0n, r0w, child, pts, gw, gx, gidx, area)


def _top(dim: int) -> int:
    return _patch_quad.MAX_LEVEL.get(dim, 2) + EXTRA_LEVELS


def _work(jit, b: P1Boundary, geo: tuple) -> tuple:
    dim = b.dim
    q = geo[11].shape[1]
    return np.empty((dim, 2 + 2 * dim)), jit._work(dim, dim, geo[10].shape[1], _top(dim) + 1, q,
                                                   geo[13].shape[0])  # fmt: skip


def self_terms(b: P1Boundary, sign: float) -> np.ndarray:
    """Pyramid moments of every node's box: ``(n_nodes, N, 2)`` (S, K per basis function)."""
    jit = _kernels()
    geo = _geometry_args(b)
    dim = b.dim
    npatch = len(b.geometry.axis)  # type: ignore[attr-defined]
    pe = np.repeat(np.arange(npatch), dim).astype(np.int64)
    pa = np.tile(np.arange(dim), npatch).astype(np.int64)
    tx, tw = np.polynomial.legendre.leggauss(_GAUSS_T)
    fp, fw = _patches.tensor_gauss(dim - 2, GAUSS_SELF.get(dim, 3))
    out = np.empty((len(pe), dim, 2))
    cuts = np.linspace(0, len(pe), min(len(pe), 4 * _fareval._threads()) + 1).astype(int)

    def run(i: int) -> None:
        sl = slice(cuts[i], cuts[i + 1])
        jit.self_moments(pe[sl], pa[sl], b.apex, 1.0 - np.abs(b.apex).max(), geo[0], geo[1],
                         geo[2], geo[3], geo[4], b.coef, sign, (tx + 1) / 2, tw / 2, fp, fw,
                         sphere_area(dim), out[sl])  # fmt: skip

    _fareval.run_parallel(len(cuts) - 1, run)
    return out


def columns(b: P1Boundary, sign: float, x: np.ndarray, self_idx: np.ndarray):
    """``S, K (m, n_nodes)`` of boundary ``b`` at targets ``x (m, N)``; ``self_idx (m,)``: the
    target's node index on ``b`` (-1: not on ``b``). Self boxes not included (see
    :func:`self_terms`)."""
    jit = _kernels()
    geo = _geometry_args(b)
    dim = b.dim
    m = len(x)
    delta = 1.0 - np.abs(b.apex).max()
    sc, sh, sn = slabs(b.apex, delta)
    geom = b.geometry
    tc = np.stack([np.insert(sc, k, 0.0, axis=-1) for k in range(dim)])  # (N, A, S, N)
    th = np.stack([np.insert(sh, k, 0.0, axis=-1) for k in range(dim)])
    self_e = np.where(self_idx >= 0, self_idx // dim, -1).astype(np.int64)
    self_a = np.where(self_idx >= 0, self_idx % dim, 0).astype(np.int64)
    s_mat, k_mat = np.empty((m, b.size)), np.empty((m, b.size))
    x = np.ascontiguousarray(x, dtype=float)
    eta2 = ETA.get(dim, _patch_quad.eta_nodes(dim)) ** 2
    # slabs depend on the facet axis of the patch: one call per axis group of own targets
    axis_of = np.where(self_e >= 0, geom.axis[np.maximum(self_e, 0)], 0)  # type: ignore[attr-defined]
    blocks = [(lo, min(m, lo + ROW_BLOCK)) for lo in range(0, m, ROW_BLOCK)]
    show = None if m * b.size >= 4_000_000 and sys.stderr.isatty() else True
    bar = tqdm(total=len(blocks), desc="BEM P1 assembly", unit="block", disable=show)

    def run(i: int) -> None:
        lo, hi = blocks[i]
        acc, wk = _work(jit, b, geo)
        for k in np.unique(axis_of[lo:hi]):
            rows = np.arange(lo, hi)[axis_of[lo:hi] == k]
            sm, km = np.empty((len(rows), b.size)), np.empty((len(rows), b.size))
            jit.assemble_rows(x[rows], self_e[rows], self_a[rows], np.ascontiguousarray(tc[k]),
                              np.ascontiguousarray(th[k]), sn, *geo, b.coef, sign, eta2,
                              _top(dim), sm, km, acc, wk)  # fmt: skip
            s_mat[rows], k_mat[rows] = sm, km
        bar.update(1)

    _fareval.run_parallel(len(blocks), run)
    bar.close()
    return s_mat, k_mat


def assemble(domain: Domain, dirichlet: np.ndarray, values: np.ndarray, fluxes: np.ndarray):
    """System ``A (n, n)`` and right side ``(n,)`` as :func:`._assembly.assemble`, P1 patches."""
    bounds, offsets, nodes, owner, local = node_index(domain)
    n = int(offsets[-1])
    s_all, k_all = np.empty((n, n)), np.empty((n, n))
    for k, b in enumerate(bounds):
        sign = 1.0 if k == 0 else -1.0
        self_idx = np.where(owner == k, local, -1)
        sk, kk = columns(b, sign, nodes, self_idx)  # type: ignore[arg-type]
        own = self_terms(b, sign)  # type: ignore[arg-type]
        per = b.dim
        rows = offsets[k] + np.arange(b.size)
        cols = (np.arange(b.size) // per)[:, None] * per + np.arange(per)
        sk[rows[:, None], cols] += own[:, :, 0]
        kk[rows[:, None], cols] += own[:, :, 1]
        s_all[:, offsets[k] : offsets[k + 1]] = sk
        k_all[:, offsets[k] : offsets[k + 1]] = kk
    diag = np.arange(n)
    for k, b in enumerate(bounds):  # S 1 = R / (N - 2) on spheres (see _assembly.assemble)
        if SPHERE_SUMS and isinstance(b.region, Ball):
            mine = diag[offsets[k] : offsets[k + 1]]
            own = s_all[mine, offsets[k] : offsets[k + 1]].sum(axis=1)
            s_all[mine, mine] += float(b.region.radius) / (b.dim - 2) - own
    k_all[diag, diag] += 0.5
    if ROWSUM:
        k_all[diag, diag] -= k_all.sum(axis=1)
    neu = ~dirichlet
    a_mat = np.where(dirichlet[None, :], -s_all, k_all)
    rhs = s_all[:, neu] @ fluxes[neu] - k_all[:, dirichlet] @ values[dirichlet]
    return a_mat, rhs


def evaluate(b: P1Boundary, sign: float, x: np.ndarray, flux: np.ndarray, value: np.ndarray,
             gradient: bool) -> tuple[np.ndarray, np.ndarray | None]:  # fmt: skip
    """Contribution of ``b`` to [15] (and [16]) at targets ``x (m, N)`` off the boundary."""
    jit = _kernels()
    geo = _geometry_args(b)
    m, dim = x.shape
    x = np.ascontiguousarray(x, dtype=float)
    val, grad = np.empty(m), np.empty((m, dim))
    blocks = [(lo, min(m, lo + ROW_BLOCK)) for lo in range(0, m, ROW_BLOCK)]
    eta2 = _patch_quad.ETA**2
    f = np.ascontiguousarray(flux, dtype=float)
    v = np.ascontiguousarray(value, dtype=float)

    def run(i: int) -> None:
        lo, hi = blocks[i]
        acc, wk = _work(jit, b, geo)
        jit.evaluate_points(x[lo:hi], f, v, *geo, b.coef, sign, eta2, _top(dim), gradient,
                            val[lo:hi], grad[lo:hi], acc, wk)  # fmt: skip

    _fareval.run_parallel(len(blocks), run)
    return val, (grad if gradient else None)
