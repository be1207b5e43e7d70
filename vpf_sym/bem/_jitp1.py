"""Compiled (numba) integrals of a linear (P1) density on mapped N-D patches (N >= 4).

Patch ``e`` is the image of a cube cell (centre ``centre[e]``, half sizes ``half[e]``, facet
axis ``axis[e]``); its local coordinates are ``t = (u - centre) / half`` in ``[-1, 1]^(N-1)``
(the tangential axes in increasing order). The density on patch ``e`` is
``sum_j c_ej L_j(t)`` with the Lagrange basis ``L_j(t) = C[j, 0] + sum_i C[j, 1 + i] t_i`` of the
patch's N collocation points (:mod:`._p1patch`). Integrals are the single and double layers of
MATH.md [15]-[17] with ``L_j`` as an extra weight at every rule point:

- :func:`_piece_moments`: the adaptive rule of :mod:`._jitpatch` (split a piece into its
  ``2^(N-1)`` children while ``|x - F(centre)| < eta diam``, down to ``top`` levels; tensor
  Gauss rule on accepted pieces) applied to any box of a patch;
- :func:`_pyramid_moments`: the singular self-integral over a box centred at the target (pyramids
  from the centre to each face; the Jacobian ``t^(N-2)`` cancels ``r^(2-N)``).

Drivers: :func:`assemble_rows` (collocation matrices ``S, K``) and :func:`evaluate_points`
(interior sums contracted with the densities). Imported lazily; nothing runs at import.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from vpf_sym.bem._jitmaps import _cell_centre_diam2, _map_rule, _surface_at

_FLAGS = {"reassoc", "contract", "nsz", "arcp"}
_jit = nb.njit(cache=True, fastmath=_FLAGS, boundscheck=False, error_model="numpy", nogil=True)


@_jit
def _accumulate(xi, Y, NU, W, cc, hh, gp, ec, eh, k, C, sign, grad, acc, d, L):
    """Adds the rule ``Y, NU (N, q)``, ``W (q,)`` (over ``|S|``) at local points of the piece
    ``cc + gp hh`` (``gp (q, N)``) to ``acc (N, 2 + 2N)``: per basis function ``j``,
    ``[S, K, grad S, grad K]`` of ``L_j`` times the kernels at target ``xi``."""
    dim = xi.shape[0]
    nb_ = C.shape[0]
    for s in range(W.shape[0]):
        r2 = 0.0
        nd = 0.0
        for c in range(dim):
            t = xi[c] - Y[c, s]
            d[c] = t
            r2 += t * t
            nd += t * NU[c, s]
        if r2 == 0.0:
            continue
        for j in range(nb_):
            L[j] = C[j, 0]
        i = 1
        for c in range(dim):
            if c == k:
                continue
            tc = (cc[c] + gp[s, c] * hh[c] - ec[c]) / eh[c]
            for j in range(nb_):
                L[j] += C[j, i] * tc
            i += 1
        ri = 1.0 / math.sqrt(r2)
        rn = ri
        for _ in range(dim - 1):
            rn *= ri
        a = W[s] * rn
        sv = a * r2 / (dim - 2)
        kv = sign * a * nd
        for j in range(nb_):
            acc[j, 0] += L[j] * sv
            acc[j, 1] += L[j] * kv
        if grad:
            g = dim * a * nd / r2
            for c in range(dim):
                gs = -a * d[c]
                gk = sign * (a * NU[c, s] - g * d[c])
                for j in range(nb_):
                    acc[j, 2 + c] += L[j] * gs
                    acc[j, 2 + dim + c] += L[j] * gk


@_jit
def _piece_moments(xi, e, c0, h0, full, kind, prm, centre, half, axis, node, diam0, r0y,
                   r0n, r0w, child, gpts, gw, gx, gidx, area, C, sign, eta2, top, grad, acc,
                   wk):  # fmt: skip
    """Adaptive moments of box ``(c0, h0)`` (cube coordinates) of patch ``e`` at target ``xi``,
    added to ``acc (N, 2 + 2N)``. ``full``: the box is the whole cell (level 0 then uses the
    cached rule ``r0y, r0n (n, N, q)``, ``r0w (n, q)`` and the cached node and diameter)."""
    cs, hs, lv, cc, hh, xc, ya, yb, d, L, RY, RN, RW, ws = wk
    u, nu, T, J, G = ws[0], ws[2], ws[3], ws[5], ws[6]
    dim = xi.shape[0]
    k = axis[e]
    ec, eh = centre[e], half[e]
    nc = child.shape[1]
    cs[0, :] = c0
    hs[0, :] = h0
    lv[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        level = lv[sp]
        cc[:] = cs[sp]
        hh[:] = hs[sp]
        if level == 0 and full:
            xc[:] = node[e]
            dm = diam0[e] ** 2
        else:
            dm = _cell_centre_diam2(kind, prm, cc, hh, k, T, u, ya, yb, xc, nu, J, G)
        r = 0.0
        for c in range(dim):
            r += (xi[c] - xc[c]) ** 2
        if level < top and r < eta2 * dm:
            for ch in range(nc):
                for c in range(dim):
                    cs[sp, c] = cc[c] + child[k, ch, c] * hh[c] / 2
                    hs[sp, c] = hh[c] / 2
                lv[sp] = level + 1
                sp += 1
            continue
        if level == 0 and full:
            _accumulate(xi, r0y[e], r0n[e], r0w[e], cc, hh, gpts[k], ec, eh, k, C, sign, grad,
                        acc, d, L)  # fmt: skip
        else:
            _map_rule(kind, prm, cc, hh, k, gpts, gw, gx, gidx, area, RY, RN, RW, ws)
            _accumulate(xi, RY, RN, RW, cc, hh, gpts[k], ec, eh, k, C, sign, grad, acc, d, L)


def _work(dim, nbasis, nc, top, q, ng):
    """Work arrays of :func:`_piece_moments` (one set per thread)."""
    size = top * nc + 2
    ws = (np.empty(dim), np.empty(dim), np.empty(dim), np.empty(dim), np.empty((dim, ng)),
          np.empty((dim - 1, dim)), np.empty((dim - 1, dim - 1)), np.empty((3, q)))  # fmt: skip
    return (np.empty((size, dim)), np.empty((size, dim)), np.empty(size, np.int64),
            np.empty(dim), np.empty(dim), np.empty(dim), np.empty(dim), np.empty(dim),
            np.empty(dim), np.empty(nbasis), np.empty((dim, q)), np.empty((dim, q)),
            np.empty(q), ws)  # fmt: skip


@_jit
def assemble_rows(x, self_e, self_a, slab_c, slab_h, slab_n, kind, prm, centre, half, axis,
                  node, diam0, r0y, r0n, r0w, child, gpts, gw, gx, gidx, area, C, sign, eta2, top,
                  s_mat, k_mat, acc, wk):  # fmt: skip
    """Collocation rows ``s_mat, k_mat (m, n N)`` (overwritten): column ``e N + j`` is the
    integral of ``L_j`` on patch ``e`` times ``Phi`` / ``d_nu Phi`` at target ``x[i]``.

    A target on its own patch (``self_e[i] = e >= 0``, collocation point ``self_a[i]``) gets
    there only the slabs ``slab_c, slab_h (A, 2(N-1), N)`` (cube-coordinate offsets and half
    sizes relative to the cell, ``slab_n[a]`` of them) around its pyramid box; the caller adds
    :func:`self_moments` (the box itself).
    """
    m, dim = x.shape
    n = centre.shape[0]
    nb_ = C.shape[0]
    c0, h0 = np.empty(dim), np.empty(dim)
    for i in range(m):
        xi = x[i]
        for e in range(n):
            acc[:, :] = 0.0
            if e == self_e[i]:
                a = self_a[i]
                for s in range(slab_n[a]):
                    for c in range(dim):
                        c0[c] = centre[e, c] + slab_c[a, s, c] * half[e, c]
                        h0[c] = slab_h[a, s, c] * half[e, c]
                    _piece_moments(xi, e, c0, h0, False, kind, prm, centre, half, axis, node,
                                   diam0, r0y, r0n, r0w, child, gpts, gw, gx, gidx, area, C,
                                   sign, eta2, top, False, acc, wk)  # fmt: skip
            else:
                _piece_moments(xi, e, centre[e], half[e], True, kind, prm, centre, half, axis,
                               node, diam0, r0y, r0n, r0w, child, gpts, gw, gx, gidx, area, C,
                               sign, eta2, top, False, acc, wk)  # fmt: skip
            for j in range(nb_):
                s_mat[i, e * nb_ + j] = acc[j, 0]
                k_mat[i, e * nb_ + j] = acc[j, 1]


@_jit
def evaluate_points(x, flux, value, kind, prm, centre, half, axis, node, diam0, r0y, r0n, r0w,
                    child, gpts, gw, gx, gidx, area, C, sign, eta2, top, grad, val, gval, acc,
                    wk):  # fmt: skip
    """Representation sums ``val (m,)``, ``gval (m, N)`` (overwritten) at targets ``x (m, N)``
    off the boundary: ``sum_(e, j) flux[eN+j] S - value[eN+j] K`` (and gradients)."""
    m, dim = x.shape
    n = centre.shape[0]
    nb_ = C.shape[0]
    for i in range(m):
        xi = x[i]
        v = 0.0
        for c in range(dim):
            gval[i, c] = 0.0
        for e in range(n):
            acc[:, :] = 0.0
            _piece_moments(xi, e, centre[e], half[e], True, kind, prm, centre, half, axis, node,
                           diam0, r0y, r0n, r0w, child, gpts, gw, gx, gidx, area, C, sign, eta2,
                           top, grad, acc, wk)  # fmt: skip
            for j in range(nb_):
                f, g = flux[e * nb_ + j], value[e * nb_ + j]
                v += f * acc[j, 0] - g * acc[j, 1]
                if grad:
                    for c in range(dim):
                        gval[i, c] += f * acc[j, 2 + c] - g * acc[j, 2 + dim + c]
        val[i] = v


@_jit
def self_moments(pe, pa, apex, delta, kind, prm, centre, half, axis, C, sign, tx, tw, fp, fw,
                 area, out):  # fmt: skip
    """Singular self-integrals: item ``i`` is patch ``pe[i]`` seen from its collocation point
    ``pa[i]`` (local coordinates ``apex[pa[i]] (N-1,)``): the box of local half size ``delta``
    centred there, by pyramids from the centre to each of its ``2(N-1)`` faces (``t`` rule
    ``tx, tw`` on ``[0, 1]``, face rule ``fp (f, N-2)``, ``fw``). ``out (P, N, 2)``: S and K
    moments of each basis function (overwritten)."""
    dim = centre.shape[1]
    d1 = dim - 1
    nb_ = C.shape[0]
    T, y, nu, xc = np.empty(dim), np.empty(dim), np.empty(dim), np.empty(dim)
    J, G = np.empty((d1, dim)), np.empty((d1, d1))
    u, cc, hh = np.empty(dim), np.empty(dim), np.empty(dim)
    p, tl, L = np.empty(d1), np.empty(d1), np.empty(nb_)
    tang = np.empty(d1, np.int64)
    for i in range(pe.shape[0]):
        e, a = pe[i], pa[i]
        k = axis[e]
        j = 0
        for c in range(dim):
            if c != k:
                tang[j] = c
                j += 1
        for c in range(dim):
            cc[c] = centre[e, c]
            hh[c] = 0.0
        for j in range(d1):
            c = tang[j]
            cc[c] += apex[a, j] * half[e, c]
            hh[c] = delta * half[e, c]
        _surface_at(kind, prm, cc, k, T, xc, nu, J, G)
        vol = 1.0
        for j in range(d1):
            vol *= hh[tang[j]]
        for b in range(nb_):
            out[i, b, 0] = 0.0
            out[i, b, 1] = 0.0
        for fj in range(d1):
            for side in (-1.0, 1.0):
                for f in range(fw.shape[0]):
                    jj = 0
                    for j in range(d1):
                        if j == fj:
                            p[j] = side
                        else:
                            p[j] = fp[f, jj]
                            jj += 1
                    for it in range(tx.shape[0]):
                        t = tx[it]
                        for c in range(dim):
                            u[c] = cc[c]
                        for j in range(d1):
                            u[tang[j]] += t * p[j] * hh[tang[j]]
                            tl[j] = apex[a, j] + t * p[j] * delta
                        ds = _surface_at(kind, prm, u, k, T, y, nu, J, G)
                        r2 = 0.0
                        nd = 0.0
                        for c in range(dim):
                            dd = xc[c] - y[c]
                            r2 += dd * dd
                            nd += dd * nu[c]
                        w = tw[it] * fw[f] * vol * ds * t ** (d1 - 1) / area
                        sv = w * r2 ** (1.0 - dim / 2.0) / (dim - 2)
                        kv = sign * w * nd * r2 ** (-dim / 2.0)
                        for b in range(nb_):
                            lb = C[b, 0]
                            for j in range(d1):
                                lb += C[b, 1 + j] * tl[j]
                            L[b] = lb
                            out[i, b, 0] += lb * sv
                            out[i, b, 1] += lb * kv
