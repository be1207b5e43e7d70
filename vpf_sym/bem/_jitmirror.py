"""Compiled (numba) far rule of [15] for values only, vectorised over rule points (private).

:func:`far_values` sums ``V(x) = sum_s fa_s Phi~(x - y_s) - fb_s d_nu Phi~(x - y_s)`` over the
far rule points of P0 patches (the arrays of :func:`._fareval._element_args`: ``fa, fb`` carry
``w (flux, value) / |S^{N-1}|``), with the near elements of each target (CSR lists) left out,
exactly the far part of :func:`._jitrules.element_sums` without the gradient. The gradient and
the per-point branch of that kernel keep it scalar; here the rule points are streamed in
structure-of-arrays passes (one per coordinate) and, for even ``N``, ``r^-N = (1/r^2)^(N/2)``
needs no square root, so the loop vectorises (AVX2/AVX-512); :func:`far_values6` fuses the
six coordinates into one pass over row views. Measured (one thread, 6,144 rule points, load
~2.7): generic 3.1-3.5 ns, N = 6 fused 1.3 ns per (target, rule point). Used by the mirror
solve's table evaluation (:mod:`._mirror_eval`), where every target has ``2^N`` images.

Imported lazily (through :func:`._fareval.kernels`); nothing runs at import of ``vpf_sym.bem``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_FLAGS = {"reassoc", "contract", "nsz", "arcp"}
_jit = nb.njit(cache=True, fastmath=_FLAGS, boundscheck=False, error_model="numpy", nogil=True)


@_jit
def _sum_even(r2, nd, mask, fa, fb, tiny, half):
    """``sum mask (fa r^(2-N) / (N - 2) - fb nd r^-N)`` for even ``N = 2 half`` (fa over N-2
    is applied by the caller)."""
    acc = 0.0
    if half == 3:
        for s in range(r2.shape[0]):
            ok = mask[s] if r2[s] > tiny else 0.0
            inv = ok / max(r2[s], tiny)
            p = inv * inv
            acc += p * (fa[s] - fb[s] * nd[s] * inv)
    elif half == 2:
        for s in range(r2.shape[0]):
            ok = mask[s] if r2[s] > tiny else 0.0
            inv = ok / max(r2[s], tiny)
            acc += inv * (fa[s] - fb[s] * nd[s] * inv)
    else:
        for s in range(r2.shape[0]):
            ok = mask[s] if r2[s] > tiny else 0.0
            inv = ok / max(r2[s], tiny)
            p = inv ** (half - 1)
            acc += p * (fa[s] - fb[s] * nd[s] * inv)
    return acc


@_jit
def _sum_odd(r2, nd, mask, fa, fb, tiny, dim):
    """The same sum for odd ``N`` (one square root per point)."""
    acc = 0.0
    for s in range(r2.shape[0]):
        ok = mask[s] if r2[s] > tiny else 0.0
        inv = ok / max(r2[s], tiny)
        p = math.sqrt(inv) * inv ** ((dim - 3) // 2)  # r^(2-N)
        acc += p * (fa[s] - fb[s] * nd[s] * inv)
    return acc


@_jit
def far_values(x, q, fy, fn, fa, fb, tiny, ptr, cols, val):
    """Far rule values at targets ``x (m, N)``: ``val (m,)`` (overwritten).

    Args:
        q: far points per element (point ``s`` belongs to element ``s // q``).
        fy, fn: far rule points and signed normals ``(N, n q)``; fa, fb: ``w (flux, value)``
            over ``|S^{N-1}|`` ``(n q,)``; tiny: squared distances at or below it are skipped
            (a rule point on the target).
        ptr, cols: near lists (CSR): target ``i`` leaves out elements
            ``cols[ptr[i]:ptr[i + 1]]`` (the caller adds their accurate rule).
    """
    m, dim = x.shape
    ns = fy.shape[1]
    mask = np.ones(ns)
    r2, nd = np.empty(ns), np.empty(ns)
    fa2 = fa / (dim - 2)
    for i in range(m):
        for j in range(ptr[i], ptr[i + 1]):
            e = cols[j]
            for s in range(e * q, e * q + q):
                mask[s] = 0.0
        for s in range(ns):
            r2[s] = 0.0
            nd[s] = 0.0
        for c in range(dim):
            xc = x[i, c]
            for s in range(ns):
                t = xc - fy[c, s]
                r2[s] += t * t
                nd[s] += t * fn[c, s]
        if dim % 2 == 0:
            val[i] = _sum_even(r2, nd, mask, fa2, fb, tiny, dim // 2)
        else:
            val[i] = _sum_odd(r2, nd, mask, fa2, fb, tiny, dim)
        for j in range(ptr[i], ptr[i + 1]):
            e = cols[j]
            for s in range(e * q, e * q + q):
                mask[s] = 1.0


@_jit
def _sum6(x, y0, y1, y2, y3, y4, y5, n0, n1, n2, n3, n4, n5, mask, fa, fb, tiny):
    """The masked far sum at one target ``x (6,)`` in one fused pass (N = 6)."""
    x0, x1, x2, x3, x4, x5 = x[0], x[1], x[2], x[3], x[4], x[5]
    acc = 0.0
    for s in range(y0.shape[0]):
        d0 = x0 - y0[s]
        d1 = x1 - y1[s]
        d2 = x2 - y2[s]
        d3 = x3 - y3[s]
        d4 = x4 - y4[s]
        d5 = x5 - y5[s]
        r2 = d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3 + d4 * d4 + d5 * d5
        nd = d0 * n0[s] + d1 * n1[s] + d2 * n2[s] + d3 * n3[s] + d4 * n4[s] + d5 * n5[s]
        ok = mask[s] if r2 > tiny else 0.0
        inv = ok / max(r2, tiny)
        acc += inv * inv * (fa[s] - fb[s] * nd * inv)
    return acc


@_jit
def far_values6(x, q, fy, fn, fa, fb, tiny, ptr, cols, val):
    """:func:`far_values` for N = 6, one fused pass per target."""
    m = x.shape[0]
    ns = fy.shape[1]
    mask = np.ones(ns)
    fa2 = fa / 4.0
    y0, y1, y2, y3, y4, y5 = fy[0], fy[1], fy[2], fy[3], fy[4], fy[5]
    n0, n1, n2, n3, n4, n5 = fn[0], fn[1], fn[2], fn[3], fn[4], fn[5]
    for i in range(m):
        for j in range(ptr[i], ptr[i + 1]):
            e = cols[j]
            for s in range(e * q, e * q + q):
                mask[s] = 0.0
        val[i] = _sum6(x[i], y0, y1, y2, y3, y4, y5, n0, n1, n2, n3, n4, n5, mask, fa2, fb, tiny)
        for j in range(ptr[i], ptr[i + 1]):
            e = cols[j]
            for s in range(e * q, e * q + q):
                mask[s] = 1.0
