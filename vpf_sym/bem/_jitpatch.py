"""Compiled (numba) adaptive near-field rule on mapped N-D patches (N >= 4).

The same subdivision and the same rules as the NumPy path of :mod:`._patch_quad` (split a piece
into its ``2^(N-1)`` children while ``|x - F(centre)| < eta * diam``, down to ``top`` levels;
tensor Gauss rule on each accepted piece), with the facet maps compiled (:mod:`._jitmaps`).
:func:`patch_sums` subdivides each patch once for all the targets near it (explicit stack of
pieces with the list of targets still splitting them): a piece is mapped once and its rule is
summed for each target that accepts it, vectorised over those targets (:func:`_soa_t`) or, for
one or two targets, in one fused pass per point (:func:`_fused`). Level 0 (the patch itself)
uses the rule cached at preparation (points, weights over ``|S^{N-1}|``, normals), so a target
more than a patch diameter away maps nothing. :func:`far_columns` is the far rule of the
collocation matrices (vectorised over patches).

Imported lazily (through :func:`._fareval.kernels`); nothing runs at import of ``vpf_sym.bem``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from vpf_sym.bem._jitmaps import _cell_centre_diam2, _map_rule, _surface_at

_FLAGS = {"reassoc", "contract", "nsz", "arcp"}
_jit = nb.njit(cache=True, fastmath=_FLAGS, boundscheck=False, error_model="numpy", nogil=True)
FUSED_MAX = 2  # pieces accepted by at most this many targets: one fused pass per target
# (measured N = 5, 16 points: 18 ns/point fused vs 43 ns vectorised over 1 target, 22 over 2)


@_jit
def _fused(xi, Y, NU, A, B, sign, grad, out, d):
    """:func:`_soa` in one fused pass per point (faster for one target on a small rule)."""
    dim = xi.shape[0]
    s0 = 0.0
    k0 = 0.0
    for s in range(A.shape[0]):
        r2 = 0.0
        nd = 0.0
        for c in range(dim):
            t = xi[c] - Y[c, s]
            d[c] = t
            r2 += t * t
            nd += t * NU[c, s]
        if r2 == 0.0:
            continue
        ri = 1.0 / math.sqrt(r2)
        rn = ri
        for _ in range(dim - 1):
            rn *= ri
        a = A[s] * rn
        b = B[s] * rn
        s0 += a * r2
        k0 += b * nd
        if grad:
            g = dim * b * nd / r2
            for c in range(dim):
                out[2 + c] -= a * d[c]
                out[2 + dim + c] += sign * (b * NU[c, s] - g * d[c])
    out[0] += s0 / (dim - 2)
    out[1] += sign * k0


@_jit
def _sk_targets(xl, j0, accepted, na, Y, NU, W, sign, out):
    """Values only: ``out[j, 0] += S``, ``out[j, 1] += K`` of one piece (points ``Y``,
    normals ``NU (N, q)``, weights ``W (q,)`` over ``|S^{N-1}|``) for the targets
    ``xl[t]``, ``j = j0 + t``, ``t`` in ``accepted[:na]``: the sums of :func:`_fused` with
    ``A = B = W``.
    At N = 6 a branch-free pass per target over row views (vectorises; ``Y[c, s]`` indexing
    and a call per target were 4x slower) and no square root (``r^-6 = (1/r^2)^3``)."""
    dim = xl.shape[1]
    if dim == 6:
        y0, y1, y2, y3, y4, y5 = Y[0], Y[1], Y[2], Y[3], Y[4], Y[5]
        n0, n1, n2, n3, n4, n5 = NU[0], NU[1], NU[2], NU[3], NU[4], NU[5]
        for i in range(na):
            j = j0 + accepted[i]
            xi = xl[accepted[i]]
            x0, x1, x2, x3, x4, x5 = xi[0], xi[1], xi[2], xi[3], xi[4], xi[5]
            s0 = 0.0
            k0 = 0.0
            for s in range(W.shape[0]):
                d0 = x0 - y0[s]
                d1 = x1 - y1[s]
                d2 = x2 - y2[s]
                d3 = x3 - y3[s]
                d4 = x4 - y4[s]
                d5 = x5 - y5[s]
                r2 = d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3 + d4 * d4 + d5 * d5
                nd = d0 * n0[s] + d1 * n1[s] + d2 * n2[s] + d3 * n3[s] + d4 * n4[s] + d5 * n5[s]
                ok = 1.0 if r2 > 0.0 else 0.0
                inv = ok / max(r2, 1e-300)
                a = W[s] * inv * inv
                s0 += a
                k0 += a * inv * nd
            out[j, 0] += s0 / 4.0
            out[j, 1] += sign * k0
        return
    for i in range(na):
        j = j0 + accepted[i]
        xi = xl[accepted[i]]
        s0 = 0.0
        k0 = 0.0
        for s in range(W.shape[0]):
            r2 = 0.0
            nd = 0.0
            for c in range(dim):
                t = xi[c] - Y[c, s]
                r2 += t * t
                nd += t * NU[c, s]
            if r2 == 0.0:
                continue
            ri = 1.0 / math.sqrt(r2)
            rn = ri
            for _ in range(dim - 1):
                rn *= ri
            s0 += W[s] * rn * r2
            k0 += W[s] * rn * nd
        out[j, 0] += s0 / (dim - 2)
        out[j, 1] += sign * k0


@_jit
def _soa_t(XT, na, Y, NU, A, B, sign, grad, ACC, wk):
    """:func:`_soa` for many targets at once, vectorised over the targets: targets ``XT[:, i]``,
    ``i < na`` (``XT (N, >= na)``), ``ACC[:, i] = [S, K, grad S, grad K]`` (overwritten)."""
    r2, nd, ri, rn, nx = wk
    dim = XT.shape[0]
    for c in range(ACC.shape[0]):
        for i in range(na):
            ACC[c, i] = 0.0
    for s in range(A.shape[0]):
        a, b = A[s], B[s]
        for i in range(na):
            r2[i] = 0.0
            nd[i] = 0.0
        for c in range(dim):
            yc, nc = Y[c, s], NU[c, s]
            for i in range(na):
                t = XT[c, i] - yc
                r2[i] += t * t
                nd[i] += t * nc
        for i in range(na):
            ok = 1.0 if r2[i] > 0.0 else 0.0
            v = ok / math.sqrt(max(r2[i], 1e-300))
            ri[i] = v
            rn[i] = v
        for _ in range(dim - 1):
            for i in range(na):
                rn[i] *= ri[i]  # r^-N
        for i in range(na):
            ACC[0, i] += a * rn[i] * r2[i]
            ACC[1, i] += b * rn[i] * nd[i]
        if grad:
            for i in range(na):
                nx[i] = dim * b * nd[i] * rn[i] * ri[i] * ri[i]  # N b nd r^-(N+2)
            for c in range(dim):
                yc, nc = Y[c, s], NU[c, s]
                for i in range(na):
                    t = XT[c, i] - yc
                    ACC[2 + c, i] -= a * rn[i] * t
                    ACC[2 + dim + c, i] += b * rn[i] * nc - nx[i] * t
    for i in range(na):
        ACC[0, i] /= dim - 2
        ACC[1, i] *= sign
    if grad:
        for c in range(dim, 2 * dim):
            for i in range(na):
                ACC[2 + c, i] *= sign


@_jit
def far_columns(x, fy, fn, fw, ef, ev, sign, s_mat, k_mat, corr):
    """Far rule of every (target, patch) pair: ``s_mat, k_mat (m, n)`` (overwritten) and, with
    excess data (``ef, ev (q, n)``; ``q`` rows or none), ``corr (m,) = sum w (ef Phi - ev
    d_nu Phi)``. Rule point ``j`` of patch ``e``: ``fy, fn [j, :, e]``, weight ``fw[j, e]``
    (over ``|S^{N-1}|``); vectorised over the patches; points on the target are skipped."""
    m, dim = x.shape
    q, _, n = fy.shape
    r2, nd, rn = np.empty(n), np.empty(n), np.empty(n)
    ex = ef.shape[0] > 0
    for i in range(m):
        for e in range(n):
            s_mat[i, e] = 0.0
            k_mat[i, e] = 0.0
        cv = 0.0
        for j in range(q):
            for e in range(n):
                r2[e] = 0.0
                nd[e] = 0.0
            for c in range(dim):
                xc = x[i, c]
                for e in range(n):
                    t = xc - fy[j, c, e]
                    r2[e] += t * t
                    nd[e] += t * fn[j, c, e]
            for e in range(n):
                ok = 1.0 if r2[e] > 0.0 else 0.0
                ri = ok / math.sqrt(max(r2[e], 1e-300))
                v = ri
                for _ in range(dim - 1):
                    v *= ri
                rn[e] = v * fw[j, e]
            for e in range(n):
                a = rn[e] * r2[e] / (dim - 2)
                b = sign * rn[e] * nd[e]
                s_mat[i, e] += a
                k_mat[i, e] += b
                if ex:
                    cv += ef[j, e] * a - ev[j, e] * b
        if ex:
            corr[i] = cv


@_jit
def patch_sums(plo, phi, pptr, prow, adapt, x, sign, eta2, top, kind, prm, centre, half, axis, node,
               diam0, r0y, r0w, r0n, child, gpts, gw, gx, gidx, area, grad, ey, ew, en, ef, ev,
               out, xout):  # fmt: skip
    """Adaptive S, K (and gradients) for the pairs of patches ``plo .. phi - 1``.

    Patch ``e``'s pairs are ``j = pptr[e] .. pptr[e+1] - 1`` with targets ``x[prow[j]]``;
    ``out[j] = [S, K, grad S, grad K]`` ``(P, 2 + 2N)`` (overwritten; 0 where ``adapt[j]`` is
    False: pairs that only want the excess rule, e.g. self pairs). The subdivision is done
    once per patch for all its targets: a piece is mapped when some target accepts it, and its
    rule is summed for each such target (the same pieces and rules as one target at a time).
    Level 0 uses the cached rule ``r0y, r0n (n, N, q)``, ``r0w (n, q)``. With an excess rule
    (``ew (n, p)``, ``p > 0``): ``xout[j] = [int ef Phi - ev d_nu Phi, its gradient]``
    ``(P, 1 + N)`` on the points ``ey, en (n, N, p)`` with weights ``ew`` (over ``|S|``).
    """
    dim = x.shape[1]
    nc = child.shape[1]
    q = gw.shape[0]
    size = top * nc + 1
    cs, hs = np.empty((size, dim)), np.empty((size, dim))
    lv, off, cnt = np.empty(size, np.int64), np.empty(size, np.int64), np.empty(size, np.int64)
    cc, hh, xc, ya, yb, dd = (
        np.empty(dim),
        np.empty(dim),
        np.empty(dim),
        np.empty(dim),
        np.empty(dim),
        np.empty(dim),
    )
    ws = (np.empty(dim), np.empty(dim), np.empty(dim), np.empty(dim), np.empty((dim, gx.shape[0])),
          np.empty((dim - 1, dim)), np.empty((dim - 1, dim - 1)), np.empty((3, q)))  # fmt: skip
    u, nu, T, J, G = ws[0], ws[2], ws[3], ws[5], ws[6]
    RY, RN, RW = np.empty((dim, q)), np.empty((dim, q)), np.empty(q)
    cap = 1
    for e in range(plo, phi):
        cap = max(cap, pptr[e + 1] - pptr[e])
    wk = (np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap))
    XT, ACC = np.empty((dim, cap)), np.empty((2 + 2 * dim, cap))
    XL = np.empty((cap, dim))  # the patch's targets, contiguous (x[prow] is a random gather)
    ea, eb = np.empty(ew.shape[1]), np.empty(ew.shape[1])
    for e in range(plo, phi):
        j0 = pptr[e]
        npair = pptr[e + 1] - j0
        if npair == 0:
            continue
        k = axis[e]
        for j in range(j0, j0 + npair):
            out[j, :] = 0.0
            XL[j - j0, :] = x[prow[j]]
        buf = np.empty((top + 2) * npair, np.int64)
        accepted = np.empty(npair, np.int64)
        nroot = 0
        for t in range(npair):
            if adapt[j0 + t]:
                buf[nroot] = t
                nroot += 1
        cs[0, :] = centre[e]
        hs[0, :] = half[e]
        lv[0], off[0], cnt[0] = 0, 0, nroot
        sp = 1 if nroot else 0
        while sp > 0:
            sp -= 1
            level, o, m = lv[sp], off[sp], cnt[sp]
            cc[:] = cs[sp]
            hh[:] = hs[sp]
            free = o + m  # the lists above this one are consumed (LIFO)
            if level == 0:
                xc[:] = node[e]
                dm = diam0[e] ** 2
            elif level < top:
                dm = _cell_centre_diam2(kind, prm, cc, hh, k, T, u, ya, yb, xc, nu, J, G)
            na = 0
            ns = 0
            for i in range(o, o + m):
                t = buf[i]
                split = False
                if level < top:
                    r = 0.0
                    xt = XL[t]
                    for c in range(dim):
                        r += (xt[c] - xc[c]) ** 2
                    split = r < eta2 * dm
                if split:
                    buf[free + ns] = t
                    ns += 1
                else:
                    accepted[na] = t
                    na += 1
            if na:
                if level == 0:
                    Y, NU, W = r0y[e], r0n[e], r0w[e]
                else:
                    _map_rule(kind, prm, cc, hh, k, gpts, gw, gx, gidx, area, RY, RN, RW, ws)
                    Y, NU, W = RY, RN, RW
                if not grad:  # values only: one vectorised pass over the points per target
                    _sk_targets(XL, j0, accepted, na, Y, NU, W, sign, out)
                elif na <= FUSED_MAX:
                    for i in range(na):
                        j = j0 + accepted[i]
                        _fused(XL[accepted[i]], Y, NU, W, W, sign, grad, out[j], dd)
                else:
                    for i in range(na):
                        xt = XL[accepted[i]]
                        for c in range(dim):
                            XT[c, i] = xt[c]
                    _soa_t(XT, na, Y, NU, W, W, sign, grad, ACC, wk)
                    for i in range(na):
                        j = j0 + accepted[i]
                        for c in range(2 + 2 * dim):
                            out[j, c] += ACC[c, i]
            if ns:
                for ch in range(nc):
                    for c in range(dim):
                        cs[sp, c] = cc[c] + child[k, ch, c] * hh[c] / 2
                        hs[sp, c] = hh[c] / 2
                    lv[sp], off[sp], cnt[sp] = level + 1, free, ns
                    sp += 1
        if ew.shape[1]:
            for s in range(ew.shape[1]):
                ea[s] = ew[e, s] * ef[e, s]
                eb[s] = ew[e, s] * ev[e, s]
            for i in range(npair):
                xt = XL[i]
                for c in range(dim):
                    XT[c, i] = xt[c]
            _soa_t(XT, npair, ey[e], en[e], ea, eb, sign, grad, ACC, wk)
            for i in range(npair):
                j = j0 + i
                xout[j, 0] = ACC[0, i] - ACC[1, i]
                if grad:
                    for c in range(dim):
                        xout[j, 1 + c] = ACC[2 + c, i] - ACC[2 + dim + c, i]


@_jit
def self_single(kind, prm, centre, half, axis, fp, fw, tx, tw, area):
    """Compiled twin of :func:`._patches.self_single` (the same pyramid rule, term by term):
    ``int Phi`` over each cell ``centre +- half`` of facet ``axis`` seen from its node,
    ``(m,)``. Face rule ``fp (f, N-2)``, ``fw (f,)``; axis rule ``tx, tw`` on [0, 1]."""
    m, dim = centre.shape
    d1 = dim - 1
    out = np.empty(m)
    T, y, nrm, xc, u, pv = (np.empty(dim), np.empty(dim), np.empty(dim), np.empty(dim),
                            np.empty(dim), np.empty(dim))  # fmt: skip
    J, G = np.empty((dim - 1, dim)), np.empty((dim - 1, dim - 1))
    q = np.empty(d1)
    for i in range(m):
        k = axis[i]
        _surface_at(kind, prm, centre[i], k, T, xc, nrm, J, G)
        vol = 1.0
        for c in range(dim):
            if half[i, c] > 0.0:
                vol *= half[i, c]
        tot = 0.0
        for j in range(d1):
            for side in (-1.0, 1.0):
                for f in range(fw.shape[0]):
                    b = 0
                    for a in range(d1):  # the face point: coordinate j fixed at the side
                        if a == j:
                            q[a] = side
                        else:
                            q[a] = fp[f, b]
                            b += 1
                    b = 0
                    for c in range(dim):  # ... and 0 along the facet axis
                        if c == k:
                            pv[c] = 0.0
                        else:
                            pv[c] = q[b]
                            b += 1
                    for t in range(tx.shape[0]):
                        for c in range(dim):
                            u[c] = centre[i, c] + tx[t] * pv[c] * half[i, c]
                        ds = _surface_at(kind, prm, u, k, T, y, nrm, J, G)
                        r2 = 0.0
                        for c in range(dim):
                            r2 += (y[c] - xc[c]) ** 2
                        tot += tw[t] * fw[f] * tx[t] ** (dim - 2.0) * r2 ** (1.0 - dim / 2) * ds
        out[i] = tot * vol / ((dim - 2) * area)
    return out
