"""CasADi SX twin of the N-D (N >= 4) tabulated BEM band field of a box or ellipsoid (private).

Mirrors, operation for operation, ``NdSpatialBandField._sample1`` (the single-point path that
``ObstacleSteering.force`` takes in the control loop):

* fold: ``sg_t = +-1`` (``x_t >= c_t``), ``z = c + |x - c|``;
* chart of the orthant (:class:`~vpf_sym.control._orthant_chart.OrthantChart`): boxes
  ``y = min(z, hi)``, ``w = z - y``; ellipsoids ``w = (z - c) / S``; the face ``i`` = the
  first maximum of ``w`` (Python's ``max``: a chain of strict ``>``), the ``N - 1`` chart
  coordinates ``u_j`` (``j != i`` in increasing order; slot ``t`` holds axis ``t`` if
  ``t < i``, else ``t + 1``) and their analytic gradients ``g``;
* ``q_n, e_n``: boxes outside (some ``w_t > 0``) from ``w``, inside from the region
  (``_box_closest``); ellipsoids by the unrolled Newton solve
  (:func:`~vpf_sym.control._sx_ellipse.ellipsoid_closest`);
* piece selection and stencils per slot (``_weights1`` on the piece's uniform nodes; the piece
  constants of the two candidate axes selected by exact ``if_else``), the graded level
  coordinate ``_qmap1`` and the level stencil;
* the tensor cubic Lagrange interpolation of the table ``F1`` (``V1n``; value and the ``N``
  first derivatives) and ``F2`` (``V2n``, value), the unfold
  ``grad V1n = F_s s' e + sum_t F_t (g_t * sg)``, blended over the faces near a face seam
  (:func:`~vpf_sym.control._orthant_blends.blend_weights`: every face ``k`` is looked up as a
  constant, the chosen face's value and gradient picked from them, so ``N`` lookups of
  ``F1`` instead of one: the lean 6-D graph has 3.8x the instructions, 334k against 88k),
  each face's slot terms, level slope and normal blended over the flat / arc pieces of the
  box axes in a piece-break layer (:func:`~vpf_sym.control._orthant_chart.face_grad`; every
  slot of every face gets its other-piece lookup, the piece chosen by ``if_else``: ``N``
  lookups of ``F1`` per face, 4-D embedded graph 25k -> 95k instructions), the level slope
  of every face and piece contraction floored as :mod:`~vpf_sym.control._slope_floor` (the
  secant row a third level weight row of each lookup, the reference contracted with the hat
  rows of the slot weights, the C1 max by ``if_else`` on ``|d| >= eps`` with both branches
  finite; 4-D embedded graph 53k -> 74k instructions), the level blend of
  :func:`~vpf_sym.control._orthant_blends.level_blend1` (:func:`_level_rows`: the blended
  ``d/ds`` row split into the stencil's four levels and a fifth term ``F[ex] dx``, one more
  gathered entry per node in the lean export), the fold weight of each slot near a centre
  plane (:func:`_fold`), ``Q_n = -grad / |grad|`` and the N-D
  LAC
  (:func:`~vpf_sym.control._sx_fields.nd_lac`, foot point along ``Q_n`` as the numeric
  ``_lac_eval``).

The table lookups (embedded interpolants, or gathered for the lean export) are in
:mod:`._sx_nd_tables`.
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np

from vpf_sym.control._orthant_blends import FOLD, LAM, PIECE, PIECE_END
from vpf_sym.control._slope_floor import FLOOR, FLOOR_EPS
from vpf_sym.control._sx_fields import (
    SymbolicUnsupportedError,
    _box_closest,
    _weights1,
    clip,
    nd_lac,
    select,
)
from vpf_sym.control._sx_nd_blends import _blend, _fold, _other_piece, piece_weights
from vpf_sym.control._sx_nd_tables import _table_of
from vpf_sym.control._sx_spatial import _dot, _pick, _qmap1
from vpf_sym.control.fields import C_V1N
from vpf_sym.control.obstacles import Box, Ellipsoid


def _first_argmax(w: list) -> ca.SX:
    """Index of the first maximum of ``w`` (``max(range(n), key=w.__getitem__)``)."""
    best, i = w[0], ca.SX(0.0)
    for k in range(1, len(w)):
        take = w[k] > best
        best = ca.if_else(take, w[k], best)
        i = ca.if_else(take, float(k), i)
    return i


def _axis_terms(box: bool, w: list, y: list, wi, S: list, S_i, L: float, j: int):
    """Chart coordinate ``u_j`` and the two nonzero entries ``(g_j, g_i)`` of its gradient
    (the loop body of ``_sample1`` for one tangent axis ``j``)."""
    if not box:
        return w[j] / wi, 1.0 / wi / S[j], -w[j] / wi**2 / S_i
    pos = w[j] > 0
    den = w[j] ** 2 + wi**2
    u = ca.if_else(pos, y[j] + L * ca.atan2(w[j], wi), y[j])
    return u, ca.if_else(pos, L * wi / den, 1.0), ca.if_else(pos, -L * w[j] / den, 0.0)


def _level_start(us, nq: int):
    """SX :func:`~vpf_sym.control._orthant_blends.level_start` (one-sided second interval)."""
    k = ca.floor(us)
    return ca.fmin(ca.fmax(ca.if_else(k == 1, 1.0, k - 1), 0.0), nq - 4.0)


def _slot_stencil(br: list, cells: list, up, t: int, u):
    """Stencil of slot ``t`` (axis ``t``, or ``t + 1`` when ``up``): first node index in the
    padded table axis, weights and d/du weights (SX), as ``_sample1``'s per-axis block."""
    flat = []  # (axis choice, piece) -> (b_k, h, cells_k, offset_k)
    for j in (t, t + 1):
        b, cl = br[j], cells[j]
        for k in (0, 1):
            flat.append((b[k], (b[k + 1] - b[k]) / cl[k], cl[k], cl[0] if k else 0))
    b0 = ca.if_else(up, br[t + 1][0], br[t][0])
    b1 = ca.if_else(up, br[t + 1][1], br[t][1])
    b2 = ca.if_else(up, br[t + 1][2], br[t][2])
    u = ca.fmin(ca.fmax(u, b0), b2)
    k = ca.if_else(u >= b1, 1.0, 0.0)
    case = 2.0 * ca.if_else(up, 1.0, 0.0) + k
    bk, h, cl, off = (select(case, [f[r] for f in flat]) for r in range(4))
    loc = (u - bk) / h
    j0 = ca.fmin(ca.fmax(ca.floor(loc) - 1, 0.0), cl - 3)
    ws, dws = _weights1(loc - j0 - 1)
    return off + j0, ws, [d / h for d in dws]


def _contract(rows: list, W: list, dW: list | None):
    """Contract the slot axes of ``rows`` (4^(N-1) nodes, each ``[value, d/ds]`` or
    ``[value]``) with the slot weights ``W[t]`` (and d/du weights ``dW[t]``): the value, the
    slot derivatives and ``d/ds`` (the latter two only when ``dW`` is given)."""
    d1 = len(W)
    # each entry: (derivative label, values over the remaining leading slots)
    terms: list[tuple[str | int, list]] = [("v", [r[0] for r in rows])]
    if dW is not None:
        terms.append(("s", [r[1] for r in rows]))
    for t in range(d1 - 1, -1, -1):  # last slot first
        new: list[tuple[str | int, list]] = []
        for lab, vals in terms:
            groups = [vals[g * 4:(g + 1) * 4] for g in range(len(vals) // 4)]
            new.append((lab, [_dot(g, W[t]) for g in groups]))
            if dW is not None and lab == "v":
                new.append((t, [_dot(g, dW[t]) for g in groups]))
        terms = new
    got: dict[str | int, ca.SX] = {lab: vals[0] for lab, vals in terms}
    if dW is None:
        return got["v"], None, None
    return got["v"], [got[t] for t in range(d1)], got["s"]


def _secant_row(us, iq, nq: int) -> list:
    """SX :func:`~vpf_sym.control._slope_floor.secant_row1` (the reference's level weights)."""
    k = ca.fmin(ca.fmax(ca.floor(us), 0.0), nq - 2.0)
    t = clip(us - k, 0.0, 1.0)
    S = t * t * (3.0 - 2.0 * t)
    off = k - iq
    o2 = ca.if_else(k + 1 >= nq - 1.0, off, off + 1)
    out = []
    for a in range(4):
        r = ca.if_else(off + 1 == a, 1.0 - S, 0.0) - ca.if_else(off == a, 1.0 - S, 0.0)
        r = r + ca.if_else(o2 + 1 == a, S, 0.0) - ca.if_else(o2 == a, S, 0.0)
        out.append(r * (nq - 1))
    return out


def _level_rows(us, iq, nq: int) -> tuple:
    """The ``V1n`` level rows (value, ``d/ds``, secant) on the stencil ``iq .. iq + 3`` and the
    level blend's fifth term ``(ex, dx)`` (None when off: ``LAM = 0`` or ``nq < 5``): in a
    layer the ``d/ds`` row of ``_orthant_blends.level_rows1`` split into its four entries on
    the stencil's levels and ``dx`` at level ``ex`` (``iq + 4`` or ``iq - 1``, the other
    stencil's end); off the layers ``ex = iq``, ``dx = 0`` (adds an exact zero), so the rows
    and the lean export's gathered entries (:class:`_GatherTable`: one more per node) are the
    old ones there."""
    wq, dwq = _weights1(us - iq - 1)
    rows = [wq, [v * (nq - 1) for v in dwq], _secant_row(us, iq, nq)]
    if LAM <= 0 or nq < 5:
        return rows, None
    lv = ca.floor(us + 0.5)
    left = _level_start(lv - 0.5, nq)
    on = ca.logic_and(ca.logic_and(lv > 0, lv < nq - 1.0), ca.fabs(us - lv) < LAM)
    on = ca.logic_and(on, _level_start(lv + 0.5, nq) != left)
    right = iq - left > 0.5  # the chosen stencil is the right one: levels left + 1 .. left + 4
    t = clip((us - lv + LAM) / (2.0 * LAM), 0.0, 1.0)
    b = t * t * (3.0 - 2.0 * t)
    da, db = _weights1(us - left - 1)[1], _weights1(us - left - 2)[1]
    mix = [(((1.0 - b) * da[c] if c < 4 else 0.0) + (b * db[c - 1] if c > 0 else 0.0))
           * (nq - 1) for c in range(5)]  # on levels left .. left + 4
    rows[1] = [ca.if_else(on, ca.if_else(right, mix[c + 1], mix[c]), rows[1][c])
               for c in range(4)]
    ex = ca.if_else(on, ca.if_else(right, iq - 1.0, iq + 4.0), iq)
    return rows, (ex, ca.if_else(on, ca.if_else(right, mix[0], mix[4]), 0.0))


def _hat_row(ws: list) -> list:
    """SX :func:`~vpf_sym.control._slope_floor.hat_row1` of one slot's cubic weights."""
    up = clip(ws[2] + 2.0 * ws[3] - ws[0], -1.0, 2.0)
    out = []
    for node in (-1.0, 0.0, 1.0, 2.0):
        a = ca.fmin(ca.fabs(up - node), 1.0)
        out.append(1.0 - a * a * (3.0 - 2.0 * a))
    return out


def _floored(ds, rows: list, W: list, col: int):
    """The level slope ``ds`` floored (:func:`~vpf_sym.control._slope_floor.floor_slope1`)
    by the reference: entry ``col`` of the level rows ``rows`` (the secant row) contracted
    with the hat rows of the slot weights ``W``."""
    ref = _contract([[r[col]] for r in rows], [_hat_row(w) for w in W], None)[0]
    a, c = -ds, -FLOOR * ref
    eps = FLOOR_EPS * ca.fabs(c)
    d = a - c
    t = clip(d / ca.fmax(eps, 1e-300), -1.0, 1.0)
    mid = 0.5 * (a + c) + 0.25 * eps * (1.0 + t * t)
    return -ca.if_else(ca.fabs(d) >= eps, ca.fmax(a, c), mid)


def _face_slots(i, box, w, y, S, L, br, cells):
    """Face ``i``'s (SX, or a constant) slot starts, slot weights, d/du weights and chart
    gradients ``G`` (N - 1 lists of N), as ``_sample1``'s ``_face_slots``."""
    n = len(w)
    wi = ca.fmax(_pick(i, w), 1e-300)
    S_i = select(i, S)
    per_axis = [_axis_terms(box, w, y, wi, S, S_i, L, j) for j in range(n)]
    starts, W, dW, G = [], [], [], []
    for t in range(n - 1):
        up = i <= t  # slot t holds axis t + 1 from the face axis on
        u_t, gj, gi = (ca.if_else(up, per_axis[t + 1][r], per_axis[t][r]) for r in range(3))
        if FOLD > 0:  # fold: the slot slope fades to 0 on the centre plane
            fw = ca.if_else(up, _fold(u_t, br[t + 1], cells[t + 1]), _fold(u_t, br[t], cells[t]))
            gj, gi = gj * fw, gi * fw
        j_t = ca.if_else(up, float(t + 1), float(t))
        G.append([ca.if_else(j_t == k, gj, ca.if_else(i == k, gi, 0.0)) for k in range(n)])
        st, ws, dws = _slot_stencil(br, cells, up, t, u_t)
        starts.append(st)
        W.append(ws)
        dW.append(dws)
    return starts, W, dW, G


def _face_grad(k: int, box, w, y, S, L, br, cells, sg, e, ds_dq, table, iq, wrows, lext, z,
               hi, pw, s):
    """Face ``k``'s ``V1n`` and ``grad V1n`` (N list), as ``_sample1``'s ``_face_eval``
    (boxes: each slot's term blended over the two pieces in its axis's piece-break layer,
    one more lookup per slot)."""
    n = len(w)
    i = ca.SX(float(k))
    starts, W, dW, G = _face_slots(i, box, w, y, S, L, br, cells)
    rows = table.level_rows(i, starts, iq, wrows, lext)
    v1, der, dsv = _contract(rows, W, dW)
    dsv = _floored(dsv, rows, W, 2)  # the Gamma_delta end (_slope_floor)
    k0 = dsv * ds_dq
    grad = []
    for kk in range(n):
        g = k0 * e[kk]
        for t in range(n - 1):
            g = g + der[t] * G[t][kk] * sg[kk]
        grad.append(g)
    if not box or PIECE <= 0:  # no piece blend (PIECE = 0: switched off in every path)
        return v1, grad
    wi = w[k]
    terms = [[der[t] * G[t][kk] for kk in range(n)] for t in range(n - 1)]
    dss, eb = dsv, [e[kk] for kk in range(n)]  # plus each blended slot's (other - chosen)
    tf = clip(ca.fmin(s, 1.0 - s) / PIECE_END, 0.0, 1.0)
    fade = tf * tf * (3.0 - 2.0 * tf)  # _orthant_blends.end_fade1
    anylay = ca.SX(0.0)
    for t in range(n - 1):
        j = t if t < k else t + 1
        a = pw[j]
        lay = ca.logic_and(a > 0, a < 1)
        anylay = ca.logic_or(anylay, lay)
        st, ws, dws = _other_piece(br[j], cells[j], z[j], hi[j], wi, L)
        rows_o = table.level_rows(i, starts[:t] + [st] + starts[t + 1:], iq, wrows, lext)
        other = _contract(rows_o, W[:t] + [dws] + W[t + 1:], None)[0]
        ds_o = _contract([r[1:] for r in rows_o], W[:t] + [ws] + W[t + 1:], None)[0]
        ds_o = _floored(ds_o, rows_o, W[:t] + [ws] + W[t + 1:], 2)
        arc = z[j] >= hi[j]
        bo = ca.if_else(arc, 1.0 - a, a)  # weight of the other piece
        dss = dss + ca.if_else(lay, bo * (ds_o - dsv), 0.0)
        wo = [w[kk] if kk != j else ca.if_else(arc, 0.0, z[j] - hi[j]) for kk in range(n)]
        nw = wo[0] * wo[0]
        for kk in range(1, n):
            nw = nw + wo[kk] * wo[kk]
        nw = ca.sqrt(ca.fmax(nw, 1e-300))
        eb = [eb[kk] + ca.if_else(lay, bo * fade * (sg[kk] * wo[kk] / nw - e[kk]), 0.0)
              for kk in range(n)]
        dA, dF = ca.if_else(arc, der[t], other), ca.if_else(arc, other, der[t])
        d = z[j] - hi[j]
        den = d * d + wi * wi
        tj = (1.0 - a) * dF + a * dA * (L * wi / den)
        ti = a * dA * (-L * d / den)
        if FOLD > 0:  # the slot's fold weight (u = z_j on the flat side)
            fw = _fold(z[j], br[j], cells[j])
            tj, ti = tj * fw, ti * fw
        terms[t] = [ca.if_else(lay, tj if kk == j else ti if kk == k else 0.0, terms[t][kk])
                    for kk in range(n)]
    for kk in range(n):
        acc = terms[0][kk]
        for t in range(1, n - 1):
            acc = acc + terms[t][kk]
        grad[kk] = ca.if_else(anylay, dss * ds_dq * eb[kk] + acc * sg[kk], grad[kk])
    return v1, grad


def nd_spatial_sample(fld, x, tag: str) -> SimpleNamespace:
    """``NdSpatialBandField._sample1`` (N-D box or ellipsoid, dense table) at one point ``x``
    (N,) SX: ``q``, ``Qn``, ``V2n``, ``V2t``, ``Qt``, ``chi_T``, ``eta`` (module docstring).

    Raises:
        SymbolicUnsupportedError: a table other than the dense ``(N, nmax^(N-1), nq)`` one.
    """
    ch = fld.chart
    n = int(fld.dim)
    nmax = int(ch.sizes.max())
    box = ch.kind == "box"
    if (getattr(fld, "F1", None) is None or np.ndim(fld.F1) != 3
            or fld.F1.shape[:2] != (n, nmax ** (n - 1)) or ch.kind not in ("box", "ray")
            or not isinstance(fld.region, Box if box else Ellipsoid)):
        raise SymbolicUnsupportedError(
            f"obstacle '{fld.region.name}': the {n}-D harmonic (BEM) field "
            f"{type(fld).__name__} has no dense orthant table to twin; set [steering] "
            "fields = \"distance\" to export this scenario")
    c, hi, S = ch.c.tolist(), ch.hi.tolist(), ch.S.tolist()
    br, cells = ch.breaks.tolist(), ch.cells.tolist()
    L = float(ch.L)
    rho, delta, dd = float(fld.rho), float(fld.delta), float(fld.delta_d)
    sg = [ca.if_else(x[t] >= c[t], 1.0, -1.0) for t in range(n)]
    z = [c[t] + ca.fabs(x[t] - c[t]) for t in range(n)]
    y = [ca.fmin(z[t], hi[t]) for t in range(n)]
    w = [z[t] - y[t] for t in range(n)] if box else [(z[t] - c[t]) / S[t] for t in range(n)]
    if box:
        out = w[0] > 0
        for t in range(1, n):
            out = ca.logic_or(out, w[t] > 0)
        ss = w[0] * w[0]
        for t in range(1, n):
            ss = ss + w[t] * w[t]
        dist = ca.sqrt(ss)
        dsafe = ca.if_else(out, dist, 1.0)
        d_in, e_in = _box_closest(fld.region, x)  # type: ignore[arg-type]
        q = ca.if_else(out, dist, d_in) - rho
        e = ca.if_else(out, ca.vertcat(*[sg[t] * w[t] / dsafe for t in range(n)]), e_in)
    else:
        from vpf_sym.control._sx_ellipse import ellipsoid_closest

        q, e = ellipsoid_closest(fld.region, x)
    i = _first_argmax(w)
    wi = ca.fmax(_pick(i, w), 1e-300)
    s, ds_dq = _qmap1(q, 0.0, delta, float(fld.kappa1))
    t1 = _table_of(fld.F1, nmax, f"{tag}_v1n", n)
    nq = t1.nq
    us = s * (nq - 1)
    iq = _level_start(us, nq)
    wrows, lext = _level_rows(us, iq, nq)  # lext: the level blend's fifth term
    pw = piece_weights(z, hi, w) if box and PIECE > 0 else None
    geo = (box, w, y, S, L, br, cells, sg, e, ds_dq, t1, iq, wrows, lext, z, hi, pw, s)
    # face seams: partition of unity over the faces (_orthant_blends.blend_weights). Each face
    # k is a constant here (its slot axes known, one table lookup each); the chosen face's
    # value and gradient are picked from them (the same arithmetic as the numeric paths'
    # face-i evaluation); a_k = 0 (no face-k term) away from the layers.
    v1 = ca.SX(0.0)
    gi_, gk_ = [ca.SX(0.0)] * n, []
    for k in range(n):
        vk, gk = _face_grad(k, *geo)[:2]
        is_i = i == float(k)
        v1 = ca.if_else(is_i, vk, v1)
        gi_ = [ca.if_else(is_i, gk[r], gi_[r]) for r in range(n)]
        gk_.append(gk)
    tot, asum, anyk = [ca.SX(0.0)] * n, ca.SX(0.0), ca.SX(0.0)
    for k in range(n):
        is_i = i == float(k)
        ak = ca.if_else(is_i, 0.0, _blend(w[k], wi))
        anyk = ca.logic_or(anyk, ak > 0)
        tot = [tot[r] + ca.if_else(is_i, gi_[r], ca.if_else(ak > 0, ak * gk_[k][r], 0.0))
               for r in range(n)]
        asum = asum + ca.if_else(is_i, 1.0, ak)
    grad = [ca.if_else(anyk, tot[r] / asum, gi_[r]) for r in range(n)]
    starts, W = _face_slots(i, box, w, y, S, L, br, cells)[:2]
    gn2 = grad[0] * grad[0]
    for kk in range(1, n):
        gn2 = gn2 + grad[kk] * grad[kk]
    gn = ca.sqrt(gn2)
    big = gn > 1e-12
    gsafe = ca.if_else(big, gn, 1.0)
    Qn = ca.if_else(big, -ca.vertcat(*grad) / gsafe, e)
    t2 = _table_of(fld.F2, nmax, f"{tag}_v2n", n)
    s2 = _qmap1(q, dd, delta, float(fld.kappa2))[0]
    nq2 = t2.nq
    us2 = s2 * (nq2 - 1)
    iq2 = _level_start(us2, nq2)
    rows2 = t2.level_rows(i, starts, iq2, [_weights1(us2 - iq2 - 1)[0]])
    ramp = clip(_contract(rows2, W, None)[0], 0.0, 1.0)
    v2 = ca.if_else(q <= dd, 1.0, ca.if_else(q >= delta, 0.0, ramp))
    v2t = clip(2.0 * v1 / C_V1N, 0.0, 1.0)
    qt, chi, eta = nd_lac(fld, x, Qn, q)
    return SimpleNamespace(q=q, Qn=Qn, V2n=v2, V2t=v2t, Qt=qt, chi_T=chi, eta=eta)
