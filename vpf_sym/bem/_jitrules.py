"""Compiled (numba) evaluation of [15]-[16] for P0 elements with rules (triangles, patches).

Imported lazily by :mod:`._fareval` (importing numba takes ~0.3 s; nothing here runs at import
of ``vpf_sym.bem``). One pass per target ``x``:

1. distance from ``x`` to every element node; elements with ``|x - c_e| < rho_e`` (the near
   radius of :func:`._collocation.near_pairs`) are *near*;
2. the far rule over all rule points of the other elements (a masked, vectorised loop):
   ``sum_q a_q Phi(x - y_q) - b_q d_nu Phi(x - y_q)`` with ``a = w (flux + excess)``,
   ``b = w (value + excess)`` and its gradient [16];
3. each near element in full accuracy: the closed forms of :mod:`._triangle` for the constants
   (triangles) and the refined rule (``near_points``) for the rest.

Differences ``x - y`` are formed directly (no ``|x|^2 + |y|^2 - 2 x.y`` cancellation): each term
carries a relative rounding error of a few ``eps``. ``fastmath`` is limited to reassociation and
contraction (so the sums vectorise); no NaN/inf assumptions are made.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_FLAGS = {"reassoc", "contract", "nsz", "arcp"}
_jit = nb.njit(cache=True, fastmath=_FLAGS, boundscheck=False, error_model="numpy", nogil=True)


@_jit
def _far3(xi, y0, y1, y2, n0, n1, n2, a, b, mask, tiny, out):
    """Masked far rule at one target (N = 3; a, b carry the 1 / (4 pi)); out = [V, grad]."""
    v = 0.0
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    x0, x1, x2 = xi[0], xi[1], xi[2]
    for s in range(y0.shape[0]):
        d0 = x0 - y0[s]
        d1 = x1 - y1[s]
        d2 = x2 - y2[s]
        r2 = d0 * d0 + d1 * d1 + d2 * d2
        ok = mask[s] if r2 > tiny else 0.0
        ri = 1.0 / math.sqrt(max(r2, tiny))
        ri2 = ri * ri
        ri3 = ri2 * ri
        nd = d0 * n0[s] + d1 * n1[s] + d2 * n2[s]
        aa = a[s] * ok
        bb = b[s] * ok * ri3
        v += aa * ri - bb * nd
        c = 3.0 * bb * nd * ri2 - aa * ri3
        g0 += c * d0 - bb * n0[s]
        g1 += c * d1 - bb * n1[s]
        g2 += c * d2 - bb * n2[s]
    out[0] += v
    out[1] += g0
    out[2] += g1
    out[3] += g2


@_jit
def _far_nd(xi, yt, nt, a, b, mask, tiny, out, d):
    """Masked far rule at one target, any N >= 3 (a, b carry 1 / |S^{N-1}|)."""
    dim = xi.shape[0]
    for s in range(yt.shape[1]):
        r2 = 0.0
        nd = 0.0
        for c in range(dim):
            d[c] = xi[c] - yt[c, s]
            r2 += d[c] * d[c]
            nd += d[c] * nt[c, s]
        if r2 <= tiny or mask[s] == 0.0:
            continue
        ri = 1.0 / math.sqrt(r2)
        rn = ri
        for _ in range(dim - 1):
            rn *= ri  # r^-N
        aa = a[s]
        bb = b[s] * rn
        out[0] += aa * rn * r2 / (dim - 2) - bb * nd
        c0 = dim * bb * nd / r2 - aa * rn
        for c in range(dim):
            out[1 + c] += c0 * d[c] - bb * nt[c, s]


@_jit
def _rule(xi, pts, nrm, a, b, out, d):
    """Refined rule of one element at one target: pts, nrm (N, p); a, b (p,) carry 1/|S|."""
    dim = xi.shape[0]
    for s in range(pts.shape[1]):
        r2 = 0.0
        nd = 0.0
        for c in range(dim):
            d[c] = xi[c] - pts[c, s]
            r2 += d[c] * d[c]
            nd += d[c] * nrm[c, s]
        if r2 == 0.0:  # a rule point on the target contributes nothing (as _collocation)
            continue
        ri = 1.0 / math.sqrt(r2)
        rn = ri
        for _ in range(dim - 1):
            rn *= ri
        bb = b[s] * rn
        out[0] += a[s] * rn * r2 / (dim - 2) - bb * nd
        c0 = dim * bb * nd / r2 - a[s] * rn
        for c in range(dim):
            out[1 + c] += c0 * d[c] - bb * nrm[c, s]


@_jit
def _rule3(xi, p0, p1, p2, n0, n1, n2, a, b, out):
    """:func:`_rule` for N = 3 on coordinate rows ``(p,)`` (vectorised; a, b carry 1 / 4 pi)."""
    v = 0.0
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    for s in range(p0.shape[0]):
        d0 = xi[0] - p0[s]
        d1 = xi[1] - p1[s]
        d2 = xi[2] - p2[s]
        r2 = d0 * d0 + d1 * d1 + d2 * d2
        ok = 1.0 if r2 > 0.0 else 0.0
        ri = 1.0 / math.sqrt(max(r2, 1e-300))
        ri2 = ri * ri
        ri3 = ri2 * ri
        nd = d0 * n0[s] + d1 * n1[s] + d2 * n2[s]
        aa = a[s] * ok
        bb = b[s] * ok * ri3
        v += aa * ri - bb * nd
        c = 3.0 * bb * nd * ri2 - aa * ri3
        g0 += c * d0 - bb * n0[s]
        g1 += c * d1 - bb * n1[s]
        g2 += c * d2 - bb * n2[s]
    out[0] += v
    out[1] += g0
    out[2] += g1
    out[3] += g2


@_jit
def _triangle(xi, tri, nrm, edge, ca, cb, out, p, pn, dots, gi):
    """Closed forms of :mod:`._triangle` for one pair: out += ca (I, grad I) - cb (Omega, ...).

    ``edge (3, 4)``: per edge i (from vertex i to i+1) its outward in-plane unit normal
    ``m_i = t_i x n`` and its length. ``p (3, 3)``, ``pn, dots, gi (3,)``: work arrays.
    """
    for k in range(3):
        s = 0.0
        for c in range(3):
            p[k, c] = xi[c] - tri[k, c]
            s += p[k, c] * p[k, c]
        pn[k] = math.sqrt(s)
    z = p[0, 0] * nrm[0] + p[0, 1] * nrm[1] + p[0, 2] * nrm[2]
    det = (p[0, 0] * (p[1, 1] * p[2, 2] - p[1, 2] * p[2, 1])
           - p[0, 1] * (p[1, 0] * p[2, 2] - p[1, 2] * p[2, 0])
           + p[0, 2] * (p[1, 0] * p[2, 1] - p[1, 1] * p[2, 0]))  # fmt: skip
    lmax = 0.0
    i_s = 0.0
    gi[:] = 0.0
    for k in range(3):
        k1 = (k + 1) % 3
        dots[k] = p[k, 0] * p[k1, 0] + p[k, 1] * p[k1, 1] + p[k, 2] * p[k1, 2]
        m0, m1, m2, ln = edge[k, 0], edge[k, 1], edge[k, 2], edge[k, 3]
        lmax = max(lmax, ln)
        num = pn[k] + pn[k1] + ln
        den = max(pn[k] + pn[k1] - ln, 1e-300 * num)
        f = math.log(num / den)
        if not math.isfinite(f):
            f = 0.0
        i_s += -(p[k, 0] * m0 + p[k, 1] * m1 + p[k, 2] * m2) * f
        gi[0] -= f * m0
        gi[1] -= f * m1
        gi[2] -= f * m2
    den3 = pn[0] * pn[1] * pn[2] + dots[0] * pn[2] + dots[1] * pn[0] + dots[2] * pn[1]
    omega = 0.0 if abs(z) <= 1e-12 * lmax else 2.0 * math.atan2(det, den3)
    i_s -= z * omega
    out[0] += ca * i_s - cb * omega
    for c in range(3):
        out[1 + c] += ca * (gi[c] - omega * nrm[c])
    for k in range(3):  # grad Omega: Biot-Savart field of the edge loop
        k1 = (k + 1) % 3
        pq = pn[k] * pn[k1]
        den = pq * (pq + dots[k])
        coef = (pn[k] + pn[k1]) / den if den != 0.0 else 0.0
        if not math.isfinite(coef):
            coef = 0.0
        c0 = p[k, 1] * p[k1, 2] - p[k, 2] * p[k1, 1]
        c1 = p[k, 2] * p[k1, 0] - p[k, 0] * p[k1, 2]
        c2 = p[k, 0] * p[k1, 1] - p[k, 1] * p[k1, 0]
        out[1] += cb * coef * c0
        out[2] += cb * coef * c1
        out[3] += cb * coef * c2


@_jit
def element_sums(x, nodes_t, rad2, q, fy, fn, fa, fb, tiny, npts, nnrm, na, nb_,
                 tri, tnrm, tedge, ca, cb, ptr, cols, val, grad):  # fmt: skip
    """[15]-[16] at targets ``x (m, N)`` from P0 elements (see the module docstring).

    Args:
        nodes_t: element nodes ``(N, n)``; rad2: squared near radii ``(n,)``; q: far points
            per element (far point ``s`` belongs to element ``s // q``).
        fy, fn: far rule points and signed normals ``(N, n q)``; fa, fb: ``w (flux, value)``
            at them over ``|S^{N-1}|``; tiny: squared distances at or below it are skipped.
        npts, nnrm: refined rule points and signed normals ``(n, N, p)``; na, nb_: its
            ``(flux, value)`` weights over ``|S|`` ``(n, p)`` (p may be 0).
        tri, tnrm, tedge: triangle vertices ``(n, 3, 3)``, unsigned normals ``(n, 3)`` and
            edge data ``(n, 3, 4)`` (see :func:`_triangle`) for the closed forms, or empty
            ``(0, ...)``; ca, cb: ``flux / 4 pi``, ``sign value / 4 pi``.
        ptr, cols: given near lists (CSR: target i's near elements are
            ``cols[ptr[i]:ptr[i + 1]]``), or empty ``ptr``: then the near elements are found
            from ``rad2`` and integrated here; with given lists only the far rule is summed
            (with the near elements left out) and the caller adds their near rule.
        val, grad: outputs ``(m,)``, ``(m, N)`` (overwritten).
    """
    m, dim = x.shape
    n = nodes_t.shape[1]
    mask = np.ones(fy.shape[1])
    near = np.empty(n, dtype=np.int64)
    d2 = np.empty(n)
    out = np.empty(1 + dim)
    d = np.empty(dim)
    wp, wpn, wdots, wgi = np.empty((3, 3)), np.empty(3), np.empty(3), np.empty(3)
    closed = tri.shape[0] > 0
    given = ptr.shape[0] > 0
    for i in range(m):
        xi = x[i]
        k = 0
        if given:
            for j in range(ptr[i], ptr[i + 1]):
                near[k] = cols[j]
                k += 1
        else:
            for e in range(n):
                d2[e] = 0.0
            for c in range(dim):
                xc = xi[c]
                for e in range(n):
                    t = xc - nodes_t[c, e]
                    d2[e] += t * t
            for e in range(n):
                if d2[e] < rad2[e]:
                    near[k] = e
                    k += 1
        for j in range(k):
            for s in range(near[j] * q, near[j] * q + q):
                mask[s] = 0.0
        out[:] = 0.0
        if dim == 3:
            _far3(xi, fy[0], fy[1], fy[2], fn[0], fn[1], fn[2], fa, fb, mask, tiny, out)
        else:
            _far_nd(xi, fy, fn, fa, fb, mask, tiny, out, d)
        for j in range(k):
            e = near[j]
            if given:
                pass
            elif npts.shape[2] and dim == 3:
                pe, ne = npts[e], nnrm[e]
                _rule3(xi, pe[0], pe[1], pe[2], ne[0], ne[1], ne[2], na[e], nb_[e], out)
            elif npts.shape[2]:
                _rule(xi, npts[e], nnrm[e], na[e], nb_[e], out, d)
            if closed and not given:
                _triangle(xi, tri[e], tnrm[e], tedge[e], ca[e], cb[e], out, wp, wpn, wdots, wgi)
            for s in range(e * q, e * q + q):
                mask[s] = 1.0
        val[i] = out[0]
        for c in range(dim):
            grad[i, c] = out[1 + c]
