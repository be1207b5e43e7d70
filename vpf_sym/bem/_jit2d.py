"""Compiled (numba) 2-D sums of [15]-[16]: point rules (Nystrom nodes, Gauss panels) and panels.

Imported lazily by :mod:`._fareval`. Kernel ``Phi_L = -(ln r^2 - 2 ln L) / (4 pi)`` (see
:mod:`._kernels`); ``d_nu Phi = nu.(x - y) / (2 pi r^2)``. Per target one fused loop over the
sources, differences ``x - y`` formed directly (a few ``eps`` relative error per term);
``fastmath`` limited to reassociation and contraction so the sums vectorise.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_FLAGS = {"reassoc", "contract", "nsz", "arcp"}
_jit = nb.njit(cache=True, fastmath=_FLAGS, boundscheck=False, error_model="numpy", nogil=True)
_INV2PI = 1.0 / (2.0 * math.pi)


_LN2_HI = 6.93147180369123816490e-01  # ln 2 split so e * ln2 is exact to |e| < 2^20
_LN2_LO = 1.90821492927058770002e-10
_SQRT2 = math.sqrt(2.0)
# ln m = 2 atanh(u), u = (m - 1) / (m + 1), |u| <= 0.172 for m in [1/sqrt2, sqrt2]: the series
# 2 sum u^(2k+1) / (2k+1) to k = 10 leaves < 0.172^23 / 23 ~ 1e-19 (measured: <= 2 ulp)
_C = tuple(2.0 / (2 * k + 1) for k in range(11))


@_jit
def _wsum_log(r2, a, mask, ebuf):
    """``sum_s a_s mask_s ln r2_s`` for positive normal ``r2`` (overwritten: a vectorisable log).

    ``r2 = m 2^e`` is split by its bits (``m`` in [1, 2)), then ``ln r2 = e ln 2 + ln m``.
    """
    bits = r2.view(np.int64)
    for s in range(r2.shape[0]):
        ib = bits[s]
        ebuf[s] = float((ib >> 52) - 1023)
        bits[s] = (ib & 0x000FFFFFFFFFFFFF) | 0x3FF0000000000000
    t = 0.0
    for s in range(r2.shape[0]):
        m = r2[s]
        big = m > _SQRT2
        m = m * 0.5 if big else m
        e = ebuf[s] + 1.0 if big else ebuf[s]
        u = (m - 1.0) / (m + 1.0)
        z = u * u
        p = _C[10]
        p = p * z + _C[9]
        p = p * z + _C[8]
        p = p * z + _C[7]
        p = p * z + _C[6]
        p = p * z + _C[5]
        p = p * z + _C[4]
        p = p * z + _C[3]
        p = p * z + _C[2]
        p = p * z + _C[1]
        p = p * z + _C[0]
        t += a[s] * mask[s] * (e * _LN2_HI + (u * p + e * _LN2_LO))
    return t


@_jit
def _far2(x0, x1, y0, y1, n0, n1, a, b, wdl, vstar, mask, cl, out, buf, ebuf):
    """Masked point rule at one target: out += [V, grad V] with density ``b - vstar wdl``.

    ``buf, ebuf (n,)``: work arrays.
    """
    s0 = 0.0
    dl = 0.0
    g0 = 0.0
    g1 = 0.0
    for s in range(y0.shape[0]):
        d0 = x0 - y0[s]
        d1 = x1 - y1[s]
        r2 = max(d0 * d0 + d1 * d1, 1e-300)
        buf[s] = r2
        ri2 = 1.0 / r2
        nd = d0 * n0[s] + d1 * n1[s]
        aa = a[s] * mask[s]
        bb = (b[s] - vstar * wdl[s]) * mask[s] * ri2
        s0 += aa
        dl += bb * nd
        c = (2.0 * bb * nd - aa) * ri2
        g0 += c * d0 - bb * n0[s]
        g1 += c * d1 - bb * n1[s]
    v = cl * s0 - _wsum_log(buf, a, mask, ebuf)
    out[0] += v / (4.0 * math.pi) - dl * _INV2PI
    out[1] += g0 * _INV2PI
    out[2] += g1 * _INV2PI


@_jit
def point_sums(x, y0, y1, n0, n1, a, b, wdl, vstar, lo, cnt, cl, val, grad):
    """``sum_s a_s Phi_L - (b_s - vstar_i wdl_s) d_nu Phi`` and its gradient at ``x (m, 2)``.

    Sources ``lo_i .. lo_i + cnt_i - 1`` (cyclic) are left out for target i. ``a, b, wdl``:
    weights times flux, value, 1; ``cl = 2 ln L``. Outputs ``val (m,)``, ``grad (m, 2)``.
    """
    n = y0.shape[0]
    mask = np.ones(n)
    buf, ebuf = np.empty(n), np.empty(n)
    out = np.empty(3)
    for i in range(x.shape[0]):
        for k in range(cnt[i]):
            mask[(lo[i] + k) % n] = 0.0
        out[:] = 0.0
        _far2(x[i, 0], x[i, 1], y0, y1, n0, n1, a, b, wdl, vstar[i], mask, cl, out, buf, ebuf)
        for k in range(cnt[i]):
            mask[(lo[i] + k) % n] = 1.0
        val[i] = out[0]
        grad[i, 0] = out[1]
        grad[i, 1] = out[2]


@_jit
def _f(s, v):
    """``F(s) = [s ln(s^2 + v^2) - 2 s + 2 v atan(s / v)] / 2`` of :mod:`._panels2d`."""
    r2 = s * s + v * v
    slog = s * math.log(r2) if r2 > 0.0 else 0.0
    vat = v * math.atan(s / v) if v != 0.0 else 0.0
    return 0.5 * slog - s + vat


@_jit
def panel_sums(x, nodes_t, rad2, q, gy, gn, ga, gb, start, tang, nrm, h, ca, cb, cl, val, grad):
    """Flat P0 panels at targets ``x (m, 2)``: Gauss rule far, closed forms of :mod:`._panels2d`.

    Args:
        nodes_t: panel midpoints ``(2, n)``; rad2: squared near radius (panels whose midpoint
            is within it use the closed forms); q: Gauss points per panel.
        gy, gn: Gauss points and signed normals ``(2, n q)``; ga, gb: weights times flux, value.
        start, tang, nrm: panel start points, unit tangents, unsigned normals ``(n, 2)``;
            h: lengths ``(n,)``; ca, cb: ``flux``, ``sign value`` ``(n,)``; cl: ``2 ln L``.
    """
    n = nodes_t.shape[1]
    mask = np.ones(gy.shape[1])
    wdl = np.zeros(gy.shape[1])
    buf, ebuf = np.empty(gy.shape[1]), np.empty(gy.shape[1])
    near = np.empty(n, dtype=np.int64)
    d2 = np.empty(n)
    out = np.empty(3)
    half_cl = 0.5 * cl
    for i in range(x.shape[0]):
        x0, x1 = x[i, 0], x[i, 1]
        for e in range(n):
            t0 = x0 - nodes_t[0, e]
            t1 = x1 - nodes_t[1, e]
            d2[e] = t0 * t0 + t1 * t1
        k = 0
        for e in range(n):
            if d2[e] <= rad2:
                near[k] = e
                k += 1
                for s in range(e * q, e * q + q):
                    mask[s] = 0.0
        out[:] = 0.0
        _far2(x0, x1, gy[0], gy[1], gn[0], gn[1], ga, gb, wdl, 0.0, mask, cl, out, buf, ebuf)
        for j in range(k):
            e = near[j]
            for s in range(e * q, e * q + q):
                mask[s] = 1.0
            dx0 = x0 - start[e, 0]
            dx1 = x1 - start[e, 1]
            u = dx0 * tang[e, 0] + dx1 * tang[e, 1]
            v = dx0 * nrm[e, 0] + dx1 * nrm[e, 1]
            he = h[e]
            i_log = _f(u, v) - _f(u - he, v)
            theta = math.atan2(v * he, u * (u - he) + v * v)
            out[0] += (-(i_log - he * half_cl) * ca[e] - theta * cb[e]) * _INV2PI
            ra2 = u * u + v * v
            rb2 = (u - he) * (u - he) + v * v
            lr = 0.5 * math.log(ra2 / rb2)
            du = v / ra2 - v / rb2
            dv = (u - he) / rb2 - u / ra2
            for c in range(2):
                g_log = lr * tang[e, c] + theta * nrm[e, c]
                g_th = du * tang[e, c] + dv * nrm[e, c]
                out[1 + c] += (-g_log * ca[e] - g_th * cb[e]) * _INV2PI
        val[i] = out[0]
        grad[i, 0] = out[1]
        grad[i, 1] = out[2]


@_jit
def lagrange(fine, step, t, offs, den, out):
    """Local Lagrange interpolation of equispaced periodic samples (see ``_close2d``).

    ``fine (F, c)`` samples at spacing ``step``; ``t (p,)`` parameters; ``offs, den (k,)``
    stencil offsets and weight denominators; ``out (p, c)`` (overwritten). Same formula as
    :class:`._close2d._Interpolant`: ``w_j = prod_i x_i / (x_j den_j)``, ``x_j = frac - o_j``.
    """
    nf, nc = fine.shape
    k = offs.shape[0]
    x = np.empty(k)
    for i in range(t.shape[0]):
        u = t[i] / step
        base = math.floor(u)
        frac = u - base
        prod = 1.0
        hit = -1
        for j in range(k):
            x[j] = frac - offs[j]
            prod *= x[j]
            if abs(x[j]) < 1e-14:
                hit = j
        for c in range(nc):
            out[i, c] = 0.0
        for j in range(k):
            w = (1.0 if j == hit else 0.0) if hit >= 0 else prod / (x[j] * den[j])
            row = (int(base) + int(offs[j])) % nf
            for c in range(nc):
                out[i, c] += w * fine[row, c]
