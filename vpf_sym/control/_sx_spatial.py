"""CasADi SX twin of the 3-D tabulated BEM band field of a box or ellipsoid (private).

Mirrors, operation for operation, ``SpatialBandField._sample1`` (the single-point path that
``ObstacleSteering.force`` takes in the control loop) for a :class:`BoxChart`: the clip and
the exact normal coordinates of ``BoxChart.coords1`` (face axis by the same ``>=`` ties,
``atan2`` chart coordinates and their analytic gradients; inside the box ``q_n, e_n`` of the
region). Ellipsoids (:class:`RayChart`): the nearest point by the unrolled safeguarded Newton
solve of ``_sx_ellipse.ellipsoid_closest`` (the same iteration and stopping rule as the scalar
``ellipsoid_nearest1``) and the cube-sphere ray coordinates. Both: the graded level coordinate
``_qmap1``, the piecewise 4-point Lagrange stencils ``stencil1`` (piece and node index chosen by
exact ``if_else`` selections of constants), the tensor interpolation ``_interp1`` of the tables
``F1`` (``V1n``) and ``F2`` (``V2n``), ``Q_n = -grad V1n / |grad V1n|`` and the N-D LAC terms of
``_with_lac_terms`` (foot point along the chart normal ``e``, as the numeric code does).

Also twinned: the seam blends of issue #4 (``_band_seams.piece_grad1`` for boxes: both slots'
other-piece lookups are always built, the piece and the layer chosen by ``if_else``; the
switching-node stencils of ``_grid.switch1``, here always 5 weights, the chosen 4 zero padded
outside the layers; the face-seam blend ``_band_faces.face_grad1`` for both charts: the two
other normal axes' faces are always evaluated, the layer chosen by ``if_else``).

Table entries are fetched by a CasADi ``linear`` interpolant over the flat node index
``(face, i_a, i_b)`` at integer arguments (weights exactly 0 and 1: the entry itself), with the
``NQ`` levels of that node as its vector output; the level stencil's weights are spread over
the ``NQ`` levels once (exact zeros off the stencil, :func:`_spread`), so each node is one
``NQ``-term dot product (equal to the picked-level one: the zero terms add exactly; per-node
``if_else`` picks made the box twin 2x larger).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np

from vpf_sym.control import _band_faces, _band_seams, _grid
from vpf_sym.control._band_chart import BoxChart, RayChart
from vpf_sym.control._sx_fields import (
    SymbolicUnsupportedError,
    _box_closest,
    _weights1,
    clip,
    nd_lac,
    select,
)
from vpf_sym.control.fields import C_V1N
from vpf_sym.control.obstacles import Ellipsoid


def _pick(i, cases):
    """``cases[i]`` for a symbolic ``i`` in 0..len-1 (exact ``if_else`` chain)."""
    out = cases[-1]
    for k in range(len(cases) - 2, -1, -1):
        out = ca.if_else(i == k, cases[k], out)
    return out


def _chart1(ch: BoxChart, x):
    """``BoxChart.coords1``: ``(dist, e, face, u_a, u_b, grad u_a, grad u_b, i)`` SX."""
    lo, hi = ch.lo_list
    L = float(ch.L)
    y = [clip(x[t], lo[t], hi[t]) for t in range(3)]
    w = [x[t] - y[t] for t in range(3)]
    aw = [ca.fabs(v) for v in w]
    i = ca.if_else(ca.logic_and(aw[0] >= aw[1], aw[0] >= aw[2]), 0.0,
                   ca.if_else(aw[1] >= aw[2], 1.0, 2.0))
    wi = _pick(i, w)
    sg = ca.if_else(wi < 0, -1.0, 1.0)
    awi = ca.fmax(_pick(i, aw), 1e-300)
    dist = ca.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    per_case = []  # for each normal axis ii: (u_a, u_b, grad u_a (3), grad u_b (3))
    for ii in range(3):
        out = []
        for t in (1, 2):
            j = (ii + t) % 3
            wj = w[j]
            nz = wj != 0
            den = wj**2 + awi**2
            g = [ca.SX(0.0)] * 3
            g[j] = ca.if_else(nz, L * awi / den, 1.0)
            g[ii] = ca.if_else(nz, -L * wj * sg / den, 0.0)
            out.append((y[j] + L * ca.atan2(wj, awi), g))
        per_case.append(out)
    ua = _pick(i, [c[0][0] for c in per_case])
    ub = _pick(i, [c[1][0] for c in per_case])
    ga = [_pick(i, [c[0][1][t] for c in per_case]) for t in range(3)]
    gb = [_pick(i, [c[1][1][t] for c in per_case]) for t in range(3)]
    face = 2.0 * i + ca.if_else(sg < 0, 1.0, 0.0)
    return dist, w, face, ua, ub, ga, gb, i, sg, awi


def _stencil1(axes, i, t: int, u):
    """``stencil1(axes[(i + t) % 3], u)`` for a symbolic face axis ``i``: first node index,
    weights, d/du weights (SX); piece constants are the numeric ones, selected exactly."""
    cases = []  # per normal axis ii, per piece k: (b_k, h, cells_k, offset_k), + (b0, b1, b2, b3)
    for ii in range(3):
        ax = axes[(ii + t) % 3]
        cases.append((ax.breaks.tolist(), ax.pieces))
    bsel = [select(i, [c[0][r] for c in cases]) for r in range(4)]
    u = ca.fmin(ca.fmax(u, bsel[0]), bsel[3])
    k = ca.if_else(u >= bsel[1], 1.0, 0.0) + ca.if_else(u >= bsel[2], 1.0, 0.0)
    ik = 3.0 * i + k  # (axis case, piece) -> constants
    flat = [c[1][kk] for c in cases for kk in range(3)]
    bk, h, c, off = (select(ik, [p[r] for p in flat]) for r in range(4))
    loc = (u - bk) / h
    j0 = ca.fmin(ca.fmax(ca.floor(loc) - 1, 0.0), c - 3)
    ws, dws = _weights1(loc - j0 - 1)
    j0, ws, dws = _switch(loc, j0, c, ws, dws)
    return (off + j0, ws, [d / h for d in dws]), k


def _switch(loc, j0, c, w: list, dw: list):
    """``_grid.switch1`` (SX): 5 weights always (the chosen 4 zero padded outside the
    switching-node layers; ``SWITCH = 0``: the 4 unchanged)."""
    lam = _grid.SWITCH
    if lam <= 0:
        return j0, w, dw
    lo = ca.floor(loc + 0.5)
    on = ca.logic_and(ca.logic_and(lo >= 2, lo <= c - 2), ca.fabs(loc - lo) < lam)
    wl, dwl = _weights1(loc - (lo - 2) - 1)
    wr, dwr = _weights1(loc - (lo - 1) - 1)
    t = clip((loc - lo + lam) / (2.0 * lam), 0.0, 1.0)
    b = t * t * (3.0 - 2.0 * t)
    left = loc < lo
    z = ca.SX(0.0)
    w5 = [ca.if_else(on, ca.if_else(left, x, y), v)
          for x, y, v in zip(wl + [z], [z] + wr, w + [z], strict=True)]
    dw5 = [ca.if_else(on, (1.0 - b) * x + b * y, v)
           for x, y, v in zip(dwl + [z], [z] + dwr, dw + [z], strict=True)]
    return ca.if_else(on, lo - 2, j0), w5, dw5


def _forced_stencil1(axes, i, t: int, u, k):
    """``stencil1(axes[(i + t) % 3], u, piece=k)`` for symbolic ``i`` and piece ``k``."""
    flat = []
    for ii in range(3):
        flat += axes[(ii + t) % 3].pieces
    ik = 3.0 * i + k
    bk, h, c, off = (select(ik, [p[r] for p in flat]) for r in range(4))
    loc = (u - bk) / h
    j0 = ca.fmin(ca.fmax(ca.floor(loc) - 1, 0.0), c - 3)
    ws, dws = _weights1(loc - j0 - 1)
    j0, ws, dws = _switch(loc, j0, c, ws, dws)
    return off + j0, ws, [d / h for d in dws]


def _piece_grad(fld, tbl, x, w, dist, e, face, i, sg, awi, us, sts, ks, gs, s, ds_dq, der, grad):
    """``_band_seams.piece_grad1``: ``grad V1n`` blended over the two pieces of each chart
    slot in a piece-break layer (one more ``F1`` lookup per slot, the piece by ``if_else``),
    the one-piece ``grad`` elsewhere (exactly)."""
    axes, L = fld.axes, float(fld.chart.L)
    piece, piece_end = _band_seams.PIECE, _band_seams.PIECE_END
    _, da, db, ds = der
    dts = (da, db)
    rs = ca.if_else(dist > 0, piece * dist, 1.0)
    terms = [[dts[t] * gs[t][c] for c in range(3)] for t in (0, 1)]
    dss, eb = ds, [e[c] for c in range(3)]
    tf = clip(ca.fmin(s, 1.0 - s) / piece_end, 0.0, 1.0)
    fade = tf * tf * (3.0 - 2.0 * tf)  # _band_seams.end_fade1
    anylay = ca.SX(0.0)
    for t in (0, 1):
        b1 = select(i, [axes[(ii + 1 + t) % 3].breaks[1] for ii in range(3)])
        b2 = select(i, [axes[(ii + 1 + t) % 3].breaks[2] for ii in range(3)])
        mid = select(i, [0.5 * (axes[(ii + 1 + t) % 3].breaks[1]
                                + axes[(ii + 1 + t) % 3].breaks[2]) for ii in range(3)])
        xj = _pick(i, [x[(ii + 1 + t) % 3] for ii in range(3)])
        hiside = xj >= mid
        bk = ca.if_else(hiside, b2, b1)
        d = xj - bk
        tt = 0.5 + 0.5 * ca.if_else(hiside, d, -d) / rs
        lay = ca.logic_and(dist > 0, ca.logic_and(tt > 0, tt < 1))
        anylay = ca.logic_or(anylay, lay)
        a = tt * tt * (3.0 - 2.0 * tt)
        arc = ks[t] != 1
        ko = ca.if_else(arc, 1.0, ca.if_else(hiside, 2.0, 0.0))
        uo = ca.if_else(arc, xj, bk + L * ca.atan2(d, awi))
        st = [sts[0], sts[1]]
        st[t] = _forced_stencil1(axes, i, 1 + t, uo, ko)
        _, dao, dbo, dso = tbl.interp1(face, st[0], st[1], s)
        other = dao if t == 0 else dbo
        bo = ca.if_else(arc, 1.0 - a, a)  # weight of the other piece
        dss = ca.if_else(lay, dss + bo * (dso - ds), dss)
        isj = [i == float((c - 1 - t) % 3) for c in range(3)]  # component c is axis j
        wo = [ca.if_else(isj[c], ca.if_else(arc, 0.0, d), w[c]) for c in range(3)]
        nw = ca.sqrt(wo[0] ** 2 + wo[1] ** 2 + wo[2] ** 2)
        eb = [ca.if_else(lay, eb[c] + bo * fade * (wo[c] / nw - e[c]), eb[c]) for c in range(3)]
        dA = ca.if_else(arc, dts[t], other)
        dF = ca.if_else(arc, other, dts[t])
        den = d * d + awi * awi
        gj = (1.0 - a) * dF + a * dA * (L * awi / den)
        gi = a * dA * (-L * d * sg / den)
        terms[t] = [ca.if_else(lay, ca.if_else(isj[c], gj, ca.if_else(i == float(c), gi, 0.0)),
                               terms[t][c]) for c in range(3)]
    kb = dss * ds_dq
    return [ca.if_else(anylay, kb * eb[c] + terms[0][c] + terms[1][c], grad[c])
            for c in range(3)]


def _face_seams(fld, tbl, x, v, q, e, s, ds_dq, i, grad):
    """``_band_faces.face_grad1``: ``grad V1n`` blended over the faces of the three normal
    axes in a face-seam layer (the chosen face's ``grad``; the two others' charts continued,
    their stencils forced onto the piece of the clipped coordinate, their own piece blend for
    boxes), ``grad`` elsewhere (exactly)."""
    wd = _band_faces.width(fld.chart)
    av = [ca.fabs(c) for c in v]
    r = ca.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    wr = wd * ca.if_else(r > 0, r, 1.0)
    a = []
    for k in range(3):
        p = ca.SX(1.0)
        for m in range(3):
            if m != k:
                tt = clip(0.5 + 0.5 * (av[k] - av[m]) / wr, 0.0, 1.0)
                p = p * (tt * tt * (3.0 - 2.0 * tt))
        a.append(p)
    tot = a[0] + a[1] + a[2]
    lay = ca.logic_and(r > 0, _pick(i, a) < 1.0)
    out = [(_pick(i, a) / tot) * grad[c] for c in range(3)]
    for t in (1, 2):
        k = ca.fmod(i + t, 3.0)  # the other normal axes (symbolic)
        gk = _one_face(fld, tbl, x, v, q, e, s, ds_dq, k)
        out = [out[c] + (_pick(k, a) / tot) * gk[c] for c in range(3)]
    return [ca.if_else(lay, out[c], grad[c]) for c in range(3)]


def _one_face(fld, tbl, x, v, q, e, s, ds_dq, k):
    """``_band_faces._one_face1``: ``grad V1n`` on the face of the symbolic normal axis ``k``."""
    ch, axes = fld.chart, fld.axes
    vk = _pick(k, v)
    sg = ca.if_else(vk < 0, -1.0, 1.0)
    face = 2.0 * k + ca.if_else(sg < 0, 1.0, 0.0)
    z = ca.SX(0.0)
    us, gs = [], []
    box = isinstance(ch, BoxChart)
    if box:
        lo, hi = ch.lo_list
        L = float(ch.L)
        awi = ca.fmax(ca.fabs(vk), 1e-300)
    else:
        sc = ch.lists[1]
        zi = ca.if_else(ca.fabs(vk) > 1e-300, vk, 1.0)
        sk = _pick(k, [ca.SX(c) for c in sc])
    for t in (1, 2):
        j = ca.fmod(k + t, 3.0)
        vj = _pick(j, v)
        if box:
            nz = vj != 0
            den = vj**2 + awi**2
            gj = ca.if_else(nz, L * awi / den, 1.0)
            gk = ca.if_else(nz, -L * vj * sg / den, 0.0)
            xj = _pick(j, [clip(x[c], lo[c], hi[c]) for c in range(3)])
            us.append(xj + L * ca.atan2(vj, awi))
        else:
            gj = 1.0 / ca.fabs(zi) / _pick(j, [ca.SX(c) for c in sc])
            gk = -vj * sg / zi**2 / sk
            us.append(vj / ca.fabs(zi))
        gs.append([ca.if_else(j == float(c), gj, ca.if_else(k == float(c), gk, z))
                   for c in range(3)])
    sts, ks = [], []
    for t in (1, 2):
        piece = _stencil1(axes, k, t, us[t - 1])[1]
        sts.append(_forced_stencil1(axes, k, t, us[t - 1], piece))
        ks.append(piece)
    der = tbl.interp1(face, sts[0], sts[1], s)
    _, da, db, ds = der
    kq = ds * ds_dq
    grad = [kq * e[c] + da * gs[0][c] + db * gs[1][c] for c in range(3)]
    if box and _band_seams.PIECE > 0:
        dist = ca.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
        grad = _piece_grad(fld, tbl, x, v, dist, e, face, k, sg, awi, tuple(us), tuple(sts),
                           tuple(ks), tuple(gs), s, ds_dq, der, grad)
    return grad


class _Table:
    """Exact SX lookups of one table ``F`` (6, n, n, nq) and ``_interp1``."""

    def __init__(self, F: np.ndarray, name: str):
        self.nf, self.n, self.nb, self.nq = F.shape
        vals = np.ascontiguousarray(F, dtype=float).reshape(-1)  # levels fastest
        grid = [np.arange(self.nf * self.n * self.nb, dtype=float)]
        self.col = ca.interpolant(name, "linear", grid, vals)

    def interp1(self, face, sa, sb, s, deriv: bool = True):
        nq = self.nq
        us = s * (nq - 1)
        iq = ca.fmin(ca.fmax(ca.floor(us) - 1, 0.0), nq - 4.0)
        wq, dwq = _weights1(us - iq - 1)
        if deriv:  # C1 across the switching levels (_band_seams.interp1)
            iq, wq, dwq = _switch(us, iq, float(nq - 1), wq, dwq)
        (ia, wa, dwa), (ib, wb, dwb) = sa, sb
        na, nb = len(wa), len(wb)
        # the level weights spread over the nq levels once (exact zeros off the stencil):
        # each node is then one nq-term dot product, equal to the 4- or 5-term one of the picked
        # levels up to exact zero terms (no per-node if_else chains)
        full = [_spread(iq, wq, nq)] + ([_spread(iq, dwq, nq)] if deriv else [])
        bq, bd = [], []  # bq[a][b] = sum_c F[face, ia + a, ib + b, iq + c] wq[c]; bd: dwq
        for a in range(na):
            rq, rd = [], []
            for b in range(nb):
                col = self.col(((face * self.n + ia + a) * self.nb) + ib + b)
                lv = [col[c] for c in range(nq)]
                rq.append(_dot(lv, full[0]))
                if deriv:
                    rd.append(_dot(lv, full[1]))
            bq.append(rq)
            bd.append(rd)
        val = _dot([_dot([wa[a] for a in range(na)], [bq[a][b] for a in range(na)])
                    for b in range(nb)], wb)
        if not deriv:
            return val, None, None, None
        da = _dot([_dot(dwa, [bq[a][b] for a in range(na)]) for b in range(nb)], wb)
        db = _dot([_dot(wa, [bq[a][b] for a in range(na)]) for b in range(nb)], dwb)
        ds = _dot([_dot(wa, [bd[a][b] for a in range(na)]) for b in range(nb)], wb) * (nq - 1)
        return val, da, db, ds


def _spread(iq, w: list, nq: int) -> list:
    """``full[b] = w[b - iq]`` for the levels ``b`` of the stencil ``iq .. iq + len(w) - 1``,
    exact zeros elsewhere (``iq`` symbolic, 0 .. nq - len(w))."""
    out = []
    for b in range(nq):
        v = ca.SX(0.0)
        for c in range(len(w)):
            if 0 <= b - c <= nq - 4:
                v = ca.if_else(iq == float(b - c), w[c], v)
        out.append(v)
    return out


def _dot(xs, ws):
    """``xs @ ws`` for equal-length lists (left to right, as the numeric 4-term dot products)."""
    out = xs[0] * ws[0]
    for a, b in zip(xs[1:], ws[1:], strict=True):
        out = out + a * b
    return out


def _qmap1(q, q0: float, q1: float, kappa: float):
    """``_spatial._qmap1``: graded level coordinate ``s`` and ``ds/dq`` (SX)."""
    q = ca.fmin(ca.fmax(q, q0), q1)
    if not math.isfinite(kappa):
        return (q - q0) / (q1 - q0), ca.SX(1.0 / (q1 - q0))
    lam = math.log1p((q1 - q0) / kappa)
    return ca.log1p((q - q0) / kappa) / lam, 1.0 / ((kappa + q - q0) * lam)


def _ray1(ch: RayChart, x):
    """``RayChart.coords1``: ``(face, u_a, u_b, grad u_a, grad u_b, i)`` SX (the nearest point
    ``q_n, e_n`` comes from :func:`~vpf_sym.control._sx_ellipse.ellipsoid_closest`, the
    unrolled twin of the same safeguarded Newton solve)."""
    c, sc = ch.lists
    zs = [(x[t] - c[t]) / sc[t] for t in range(3)]
    az = [ca.fabs(v) for v in zs]
    i = ca.if_else(ca.logic_and(az[0] >= az[1], az[0] >= az[2]), 0.0,
                   ca.if_else(az[1] >= az[2], 1.0, 2.0))
    zsi = _pick(i, zs)
    sg = ca.if_else(zsi < 0, -1.0, 1.0)
    zi = ca.if_else(ca.fabs(zsi) > 1e-300, zsi, 1.0)
    per_case = []
    for ii in range(3):
        out = []
        for t in (1, 2):
            j = (ii + t) % 3
            g = [ca.SX(0.0)] * 3
            g[j] = 1.0 / ca.fabs(zi) / sc[j]
            g[ii] = -zs[j] * sg / zi**2 / sc[ii]
            out.append((zs[j] / ca.fabs(zi), g))
        per_case.append(out)
    ua = _pick(i, [cc[0][0] for cc in per_case])
    ub = _pick(i, [cc[1][0] for cc in per_case])
    ga = [_pick(i, [cc[0][1][t] for cc in per_case]) for t in range(3)]
    gb = [_pick(i, [cc[1][1][t] for cc in per_case]) for t in range(3)]
    face = 2.0 * i + ca.if_else(sg < 0, 1.0, 0.0)
    return face, ua, ub, ga, gb, i


def spatial_sample(fld, x, tag: str) -> SimpleNamespace:
    """``SpatialBandField._sample1`` (3-D box or ellipsoid) at one point ``x`` (3,) SX.

    Raises:
        SymbolicUnsupportedError: a chart other than :class:`BoxChart` / :class:`RayChart`.
    """
    ch = fld.chart
    rho, delta, dd = float(fld.rho), float(fld.delta), float(fld.delta_d)
    if isinstance(ch, BoxChart):
        dist, w, face, ua, ub, ga, gb, i, sg, awi = _chart1(ch, x)
        d_in, e_in = _box_closest(fld.region, x)  # inside the box: q_n, e_n from the region
        out = dist > 0
        q = ca.if_else(out, dist, d_in) - rho
        e = ca.if_else(out, ca.vertcat(*w) / ca.if_else(out, dist, 1.0), e_in)
    elif isinstance(ch, RayChart) and isinstance(fld.region, Ellipsoid):
        from vpf_sym.control._sx_ellipse import ellipsoid_closest

        qe, e = ellipsoid_closest(fld.region, x)
        q = qe - rho
        face, ua, ub, ga, gb, i = _ray1(ch, x)
    else:
        raise SymbolicUnsupportedError(
            f"obstacle '{fld.region.name}': the 3-D harmonic (BEM) field on a "
            f"{type(ch).__name__} has no CasADi twin; set [steering] fields = \"distance\" "
            "to export this scenario")
    sa, ka = _stencil1(fld.axes, i, 1, ua)
    sb, kb = _stencil1(fld.axes, i, 2, ub)
    t1 = _Table(fld.F1, f"{tag}_v1n")
    t2 = _Table(fld.F2, f"{tag}_v2n")
    s, ds_dq = _qmap1(q, 0.0, delta, float(fld.kappa1))
    der = t1.interp1(face, sa, sb, s)
    v1, da, db, ds = der
    k = ds * ds_dq
    grad = [k * e[t] + da * ga[t] + db * gb[t] for t in range(3)]
    if isinstance(ch, BoxChart) and _band_seams.PIECE > 0:  # piece-break layers (_band_seams)
        grad = _piece_grad(fld, t1, x, w, dist, e, face, i, sg, awi, (ua, ub), (sa, sb),
                           (ka, kb), (ga, gb), s, ds_dq, der, grad)
    if _band_faces.width(ch) > 0:  # face-seam layers (_band_faces)
        v = w if isinstance(ch, BoxChart) else [(x[t] - ch.lists[0][t]) / ch.lists[1][t]
                                                for t in range(3)]
        grad = _face_seams(fld, t1, x, v, q, e, s, ds_dq, i, grad)
    g = ca.sqrt(grad[0] ** 2 + grad[1] ** 2 + grad[2] ** 2)
    big = g > 1e-12
    gsafe = ca.if_else(big, g, 1.0)
    Qn = ca.if_else(big, -ca.vertcat(*grad) / gsafe, e)
    s2 = _qmap1(q, dd, delta, float(fld.kappa2))[0]
    ramp = clip(t2.interp1(face, sa, sb, s2, deriv=False)[0], 0.0, 1.0)
    v2 = ca.if_else(q <= dd, 1.0, ca.if_else(q >= delta, 0.0, ramp))
    v2t = clip(2.0 * v1 / C_V1N, 0.0, 1.0)
    qt, chi, eta = nd_lac(fld, x, Qn, q, normal=e)
    return SimpleNamespace(q=q, Qn=Qn, V2n=v2, V2t=v2t, Qt=qt, chi_T=chi, eta=eta)
