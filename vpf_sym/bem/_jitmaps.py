"""Compiled (numba) facet maps of N-D patches (N >= 4), twins of the NumPy maps.

:func:`_surface` reproduces ``surface(u, k)`` of :class:`._patches.SphereMap` (kind 0,
``prm = (center, axes)``), :class:`._patches.BoxMap` (1, ``(mid, half)``),
:class:`._levelmaps.RoundedBoxMap` (2, ``(mid, half, b, r)``) and
:class:`._levelmaps.ParallelEllipsoidMap` (3, ``(center, axes, s)``) term by term, for one facet
point; :func:`_map_rule` maps a whole tensor Gauss rule of a piece, evaluating each 1-D factor
(``tan``) once per axis and node. Used by :mod:`._jitpatch`; imported lazily with it.
"""

from __future__ import annotations

import math

import numba as nb

_FLAGS = {"reassoc", "contract", "nsz", "arcp"}
_jit = nb.njit(cache=True, fastmath=_FLAGS, boundscheck=False, error_model="numpy", nogil=True)
_QPI = math.pi / 4


@_jit
def _sgn(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@_jit
def _gram_sqrt_det(J, G):
    """``sqrt(max(det(J J^T), 0))`` of the tangent rows ``J (N-1, N)``; ``G`` is work space."""
    m, n = J.shape
    for a in range(m):
        for b in range(a + 1):
            s = 0.0
            for i in range(n):
                s += J[a, i] * J[b, i]
            G[a, b] = s
            G[b, a] = s
    det = 1.0
    for p in range(m):  # Gaussian elimination (G is SPD: no pivoting needed)
        piv = G[p, p]
        det *= piv
        if piv == 0.0:
            return 0.0
        for a in range(p + 1, m):
            f = G[a, p] / piv
            for b in range(p + 1, m):
                G[a, b] -= f * G[p, b]
    return math.sqrt(max(det, 0.0))


@_jit
def _axis_value(kind, prm, uj, j):
    """The one-axis factor of the maps at coordinate ``uj`` of axis ``j``: ``tan(pi uj / 4)``
    (ellipsoids), ``tan theta_j`` or 0 (rounded box), 0 (box). Tensor rules share it."""
    if kind == 0 or kind == 3:
        return math.tan(_QPI * uj)
    if kind == 2:
        n = (prm.shape[0] - 1) // 3
        bj = prm[2 * n + j]
        if abs(uj) > bj:
            return math.tan((abs(uj) - bj) / (1.0 - bj) * _QPI)
    return 0.0


@_jit
def _surface_at(kind, prm, u, k, T, y, nrm, J, G):
    """:func:`_surface` with the axis factors ``T (N,)`` computed here."""
    for j in range(u.shape[0]):
        T[j] = _axis_value(kind, prm, u[j], j)
    return _surface(kind, prm, u, k, T, y, nrm, J, G)


@_jit
def _cell_centre_diam2(kind, prm, cc, hh, k, T, u, ya, yb, xc, nu, J, G):
    """Map the centre of the cube cell ``cc +- hh`` of facet ``k`` into ``xc (N,)`` and return
    the squared distance between the images of its corners ``cc + hh`` and ``cc - hh`` (the
    diameter the adaptive rules compare with); ``u, ya, yb, nu, T, J, G`` are work arrays."""
    n = ya.shape[0]
    for c in range(n):
        u[c] = cc[c] + hh[c]
    _surface_at(kind, prm, u, k, T, ya, nu, J, G)
    for c in range(n):
        u[c] = cc[c] - hh[c]
    _surface_at(kind, prm, u, k, T, yb, nu, J, G)
    dm = 0.0
    for c in range(n):
        dm += (ya[c] - yb[c]) ** 2
    _surface_at(kind, prm, cc, k, T, xc, nu, J, G)
    return dm


@_jit
def _surface(kind, prm, u, k, T, y, nrm, J, G):
    """Point ``y (N,)`` and unit normal ``nrm (N,)`` of facet point ``u`` on facet ``k``; returns
    the area density ``dS/du``. ``T (N,)``: :func:`_axis_value` of each coordinate (given, so
    that tensor rules evaluate each 1-D factor once); ``J (N-1, N)``, ``G (N-1, N-1)``: work."""
    n = u.shape[0]
    if kind == 1:  # box: affine
        ds = 1.0
        for j in range(n):
            y[j] = prm[j] + prm[n + j] * u[j]
            nrm[j] = 0.0
            if j != k:
                ds *= prm[n + j]
        nrm[k] = _sgn(u[k])
        return ds
    if kind == 2:  # rounded box: y = box point + r e, e = E / |E|
        r = prm[3 * n]
        ne = 0.0
        for j in range(n):
            if j == k:
                e = _sgn(u[j])
            elif abs(u[j]) > prm[2 * n + j]:
                e = _sgn(u[j]) * T[j]
            else:
                e = 0.0
            nrm[j] = e
            ne += e * e
        ne = math.sqrt(ne)
        for j in range(n):
            nrm[j] /= ne
            if j == k:
                yb = _sgn(u[j])
            else:
                yb = min(max(u[j] / prm[2 * n + j], -1.0), 1.0)
            y[j] = prm[j] + prm[n + j] * yb + r * nrm[j]
        a = 0
        for j in range(n):
            if j == k:
                continue
            bj = prm[2 * n + j]
            if abs(u[j]) > bj:
                tt = T[j]
                darc = r * (1.0 + tt * tt) * _QPI / (1.0 - bj) / ne
                for i in range(n):
                    J[a, i] = -darc * nrm[j] * nrm[i]
                J[a, j] += darc
            else:
                for i in range(n):
                    J[a, i] = 0.0
                J[a, j] = prm[n + j] / bj
            a += 1
        return _gram_sqrt_det(J, G)
    # equiangular maps (kinds 0, 3): w = tan(pi u / 4), omega = w / |w|
    rho = 0.0
    for j in range(n):
        w = T[j]
        y[j] = w  # y holds w for now
        rho += w * w
    rho = math.sqrt(rho)
    qn = 0.0
    for j in range(n):
        om = y[j] / rho
        nrm[j] = om / prm[n + j]  # q = omega / a
        qn += nrm[j] * nrm[j]
    qn = math.sqrt(qn)
    if kind == 0:
        stretch = 1.0
        pa = 1.0
        for j in range(n):
            stretch *= _QPI * (1.0 + y[j] * y[j])
            pa *= prm[n + j]
        rn = 1.0
        for _ in range(n):
            rn *= rho
        ds = pa * qn * (stretch / (math.pi / 2)) / rn
        for j in range(n):
            y[j] = prm[j] + prm[n + j] * (y[j] / rho)
            nrm[j] /= qn
        return ds
    s = prm[2 * n]  # parallel ellipsoid: x = c + a omega + s nrm
    for j in range(n):
        nrm[j] /= qn
    a = 0
    for j in range(n):
        if j == k:
            continue
        dw = _QPI * (1.0 + y[j] * y[j]) / rho
        omj = y[j] / rho
        nj = 0.0
        for i in range(n):
            dom = ((1.0 if i == j else 0.0) - omj * y[i] / rho) * dw
            J[a, i] = dom  # d omega / du_j for now
            nj += dom / prm[n + i] * nrm[i]
        for i in range(n):
            dg = J[a, i] / prm[n + i]
            J[a, i] = prm[n + i] * J[a, i] + s * (dg - nj * nrm[i]) / qn
        a += 1
    for j in range(n):
        y[j] = prm[j] + prm[n + j] * (y[j] / rho) + s * nrm[j]
    return _gram_sqrt_det(J, G)


@_jit
def _map_rule(kind, prm, cc, hh, k, gpts, gw, gx, gidx, area, RY, RN, RW, ws):
    """The tensor Gauss rule of piece ``(cc, hh)`` of facet ``k``: ``RY, RN (N, q)``, ``RW (q,)``
    (weights ``dS/du * w * vol / |S|``); 1-D factors tabulated once per axis and node.
    Ellipsoids and boxes in passes over the points (vectorised), the other maps per point."""
    u, y, nu, T, tab, J, G, acc = ws
    dim = cc.shape[0]
    nq = gw.shape[0]
    for c in range(dim):
        if c == k:
            tab[c, 0] = _axis_value(kind, prm, cc[c], c)
        else:
            for a in range(gx.shape[0]):
                tab[c, a] = _axis_value(kind, prm, cc[c] + gx[a] * hh[c], c)
    vol = 1.0
    for c in range(dim):
        if hh[c] > 0:
            vol *= hh[c]
    if kind == 0:  # equiangular ellipsoid, as _surface
        rho2, g2, st = acc[0], acc[1], acc[2]
        pa = 1.0
        for c in range(dim):
            pa *= prm[dim + c]
        for s in range(nq):
            rho2[s] = 0.0
            g2[s] = 0.0
            st[s] = 1.0
        for c in range(dim):
            ia = 1.0 / prm[dim + c]
            for s in range(nq):
                w = tab[c, 0] if c == k else tab[c, gidx[k, s, c]]
                RY[c, s] = w
                rho2[s] += w * w
                g2[s] += (w * ia) ** 2
                st[s] *= _QPI * (1.0 + w * w)
        for s in range(nq):
            ir = 1.0 / math.sqrt(rho2[s])
            rho2[s] = ir
            gn = math.sqrt(g2[s])
            g2[s] = 1.0 / gn
            irn = ir
            for _ in range(dim - 1):
                irn *= ir
            RW[s] = pa * (gn * ir) * (st[s] / (math.pi / 2)) * irn * gw[s] * vol / area
        for c in range(dim):
            ia = 1.0 / prm[dim + c]
            for s in range(nq):
                w = RY[c, s]
                RN[c, s] = w * ia * g2[s]
                RY[c, s] = prm[c] + prm[dim + c] * (w * rho2[s])
        return
    if kind == 1:  # box: affine
        ds = 1.0
        for c in range(dim):
            if c != k:
                ds *= prm[dim + c]
        sg = _sgn(cc[k])
        for c in range(dim):
            for s in range(nq):
                RY[c, s] = prm[c] + prm[dim + c] * (cc[c] + gpts[k, s, c] * hh[c])
                RN[c, s] = sg if c == k else 0.0
        for s in range(nq):
            RW[s] = ds * gw[s] * vol / area
        return
    for s in range(nq):
        for c in range(dim):
            u[c] = cc[c] + gpts[k, s, c] * hh[c]
            T[c] = tab[c, 0] if c == k else tab[c, gidx[k, s, c]]
        ds = _surface(kind, prm, u, k, T, y, nu, J, G)
        RW[s] = ds * gw[s] * vol / area
        for c in range(dim):
            RY[c, s] = y[c]
            RN[c, s] = nu[c]
