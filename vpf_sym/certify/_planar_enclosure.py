"""Rigorous enclosure of the 2-D (planar) band table's ``Q_n`` tilt (private; issue #5).

:class:`~vpf_sym.control._planar.PlanarBandField` on a line-arc curve: in normal coordinates
``grad V1n = V_q n + V_s |grad s| t`` (``t = R90 n``), so ``tan(theta) = |V_s| |grad s| / (-V_q)``
where ``V_q < 0``. On every grid cell the controller's interpolant is one tensor-product cubic
(:mod:`~vpf_sym.control._grid`); each cell is split into ``sub x sub`` boxes, on which ``V``,
``V_s`` and ``V_q`` are enclosed by their tensor Bernstein coefficients (exact rational basis
matrices, products and sums in outward-rounded interval arithmetic,
:mod:`~vpf_sym.certify.interval`), and the chart factor
``|grad s| = (1 + kappa q_ref) / (1 + kappa q)`` (lines: 1) in interval arithmetic.
:func:`planar_tan_enclosure` gives the tilt bounds per box (unsigned and signed), and
:func:`level_depth` the level-set depth of ``A_delta_d`` in ``V1n`` ([8b] with the controller's
brake; :mod:`._field_angle`). What is enclosed is the interpolant as a function of exact normal
coordinates; the float rounding of the controller's own evaluation (~1e-16 relative) is not.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from vpf_sym.certify import interval as iv
from vpf_sym.certify.interval import Interval

__all__ = ["SUBDIVISIONS", "level_depth", "planar_tan_enclosure"]

SUBDIVISIONS = 3  # sub-boxes per grid cell and axis (Bernstein enclosure; 3: slab within 6 %)

# Lagrange weights of the nodes -1, 0, 1, 2 as polynomials in the local coordinate l
# (power coefficients of l^0..l^3; vpf_sym.control._grid._weights), and their derivatives.
_W: list[list] = [[0, Fraction(-1, 3), Fraction(1, 2), Fraction(-1, 6)],
      [1, Fraction(-1, 2), -1, Fraction(1, 2)],
      [0, 1, Fraction(1, 2), Fraction(-1, 2)],
      [0, Fraction(-1, 6), 0, Fraction(1, 6)]]
_DW: list[list] = [[Fraction(-1, 3), 1, Fraction(-1, 2), 0],
       [Fraction(-1, 2), -2, Fraction(3, 2), 0],
       [1, 1, Fraction(-3, 2), 0],
       [Fraction(-1, 6), 0, Fraction(1, 2), 0]]


def _bernstein(poly: list, lo: Fraction, hi: Fraction) -> list[Fraction]:
    """Degree-3 Bernstein coefficients over ``tau in [0, 1]`` of ``poly(lo + (hi - lo) tau)``
    (``poly``: power coefficients of degree <= 3), exact."""
    a, b = Fraction(lo), Fraction(hi) - Fraction(lo)
    p = [Fraction(0)] * 4  # power coefficients in tau
    for i, c in enumerate(poly):
        for j in range(i + 1):  # (a + b tau)^i
            p[j] += Fraction(c) * math.comb(i, j) * a ** (i - j) * b**j
    return [sum((Fraction(math.comb(j, i), math.comb(3, i)) * p[i] for i in range(j + 1)),
                Fraction(0)) for j in range(4)]


def _to_interval(fr: np.ndarray) -> Interval:
    """Object array of Fractions -> the tightest float interval containing each."""
    flat = [float(x) for x in fr.ravel()]
    lo = np.array([f if Fraction(f) <= x else np.nextafter(f, -np.inf)
                   for f, x in zip(flat, fr.ravel(), strict=True)]).reshape(fr.shape)
    hi = np.array([f if Fraction(f) >= x else np.nextafter(f, np.inf)
                   for f, x in zip(flat, fr.ravel(), strict=True)]).reshape(fr.shape)
    return Interval(lo, hi)


def _basis(offsets: list[Fraction], subs: list[tuple[Fraction, Fraction]]):
    """Bernstein matrices ``(len(offsets), len(subs), 4 weights, 4 coefficients)`` of the
    weights and of their derivatives, local coordinate ``l = offset + sigma``,
    ``sigma in sub``."""
    B = np.empty((len(offsets), len(subs), 4, 4), dtype=object)
    dB = np.empty_like(B)
    for i, a0 in enumerate(offsets):
        for j, (s0, s1) in enumerate(subs):
            for w in range(4):
                B[i, j, w] = _bernstein(_W[w], a0 + s0, a0 + s1)
                dB[i, j, w] = _bernstein(_DW[w], a0 + s0, a0 + s1)
    return _to_interval(B), _to_interval(dB)


def _isum(x: Interval, axis: int) -> Interval:
    """Outward-rounded sum of an interval array along ``axis``."""
    lo, hi = np.moveaxis(x.lo, axis, 0), np.moveaxis(x.hi, axis, 0)
    acc = Interval(lo[0], hi[0])
    for k in range(1, lo.shape[0]):
        acc = iv.add(acc, Interval(lo[k], hi[k]))
    return acc


def _bilinear(Bs: Interval, F: np.ndarray, Bq: Interval) -> Interval:
    """Interval ``Bs^T F Bq`` per box: ``Bs`` (m, 4, 4), ``F`` (m, 4, 4), ``Bq`` (m, 4, 4)."""
    Fi = Interval(F[:, :, :, None], F[:, :, :, None])
    T = _isum(iv.mul(Fi, Interval(Bq.lo[:, None], Bq.hi[:, None])), axis=2)  # (m, a, l)
    P = iv.mul(Interval(Bs.lo[:, :, :, None], Bs.hi[:, :, :, None]),
               Interval(T.lo[:, :, None, :], T.hi[:, :, None, :]))  # (m, a, j, l)
    return _isum(P, axis=1)


def _range(c: Interval) -> Interval:
    """Enclosure of a polynomial from its Bernstein coefficients (m, 4, 4): the hull."""
    m = c.lo.shape[0]
    return Interval(c.lo.reshape(m, -1).min(axis=1), c.hi.reshape(m, -1).max(axis=1))


def _q_rows(u_from: float, u_to: float, nq: int, sub: int) -> list:
    """q sub-intervals ``(j, jq, offset, lo, hi)`` covering local q coordinates
    ``[u_from, u_to]`` (a degenerate line when equal): cell ``j``, stencil start ``jq``,
    Lagrange offset, and the sub-interval of the cell (exact Fractions)."""
    rows = []
    lo_f, hi_f = Fraction(u_from), Fraction(u_to)
    for j in range(max(0, int(math.floor(u_from))), int(math.ceil(u_to)) + (u_to == u_from)):
        jq = min(max(j - 1, 0), nq - 4)
        for i in range(sub):
            s0 = max(Fraction(j) + Fraction(i, sub), lo_f)
            s1 = min(Fraction(j) + Fraction(i + 1, sub), hi_f)
            if s0 > s1 or (s0 == s1 and u_from != u_to):
                continue
            rows.append((j, jq, j - jq - 1, s0 - j, s1 - j))
            if u_from == u_to:
                return rows
    return rows


def _planar_boxes(field, u_from: float, u_to: float, sub: int,
                  s_ranges: list[tuple[float, float]] | None = None) -> dict:
    """Interval enclosures of ``V``, ``V_s``, ``V_q`` and ``|grad s|`` of the interpolant of
    ``V1n`` on boxes covering all ``s`` (or only the boxes meeting one of ``s_ranges``,
    ``(a, b)`` with ``0 <= a < P``, ``b`` may pass the period ``P``) and local q coordinates
    ``[u_from, u_to]`` (each grid cell split ``sub`` times per axis; module docstring)."""
    grid, crv = field.grid1, field.curve
    F = grid.F[0]
    n, nq = F.shape
    br, cells, offs = grid.breaks, grid.cells, grid.offsets
    hq, q0 = float(grid.hq), float(grid.q0)
    subs = [(Fraction(i, sub), Fraction(i + 1, sub)) for i in range(sub)]
    Bs, dBs = _basis([Fraction(-1), Fraction(0), Fraction(1)], subs)
    q_rows = _q_rows(u_from, u_to, nq, sub)
    bq_l, dbq_l = [], []
    for _, _, a0, s0, s1 in q_rows:
        bb, dd = _basis([Fraction(a0)], [(s0, s1)])
        bq_l.append((bb.lo[0, 0], bb.hi[0, 0]))
        dbq_l.append((dd.lo[0, 0], dd.hi[0, 0]))
    rows_s = []  # (stencil, offset index, s sub index, h, piece, s_lo, s_hi)
    for k, c in enumerate(cells):
        h = (br[k + 1] - br[k]) / c  # as the controller computes it
        for i in range(int(c)):
            j0 = min(max(i - 1, 0), int(c) - 3)
            ii = np.mod(offs[k] + j0 + np.arange(4), n)
            for si in range(sub):
                rows_s.append((ii, i - j0, si, float(h), k, br[k] + h * (i + si / sub),
                               br[k] + h * (i + (si + 1) / sub)))
    if s_ranges is not None:
        P = float(crv.period)
        rows_s = [r for r in rows_s if any(r[6] >= a + sh and r[5] <= b + sh
                                           for a, b in s_ranges for sh in (0.0, -P))]
    ns_, nq_ = len(rows_s), len(q_rows)
    S, Q = np.repeat(np.arange(ns_), nq_), np.tile(np.arange(nq_), ns_)
    ii = np.array([r[0] for r in rows_s])[S]
    jj = np.array([np.arange(4) + r[1] for r in q_rows])[Q]
    Fb = F[ii[:, :, None], jj[:, None, :]]  # (m, 4, 4) node values of each box's cubic
    oi, sj = np.array([r[1] for r in rows_s])[S], np.array([r[2] for r in rows_s])[S]
    bs, dbs = Interval(Bs.lo[oi, sj], Bs.hi[oi, sj]), Interval(dBs.lo[oi, sj], dBs.hi[oi, sj])
    bq = Interval(np.array([x[0] for x in bq_l])[Q], np.array([x[1] for x in bq_l])[Q])
    dbq = Interval(np.array([x[0] for x in dbq_l])[Q], np.array([x[1] for x in dbq_l])[Q])
    h = np.array([r[3] for r in rows_s])[S]

    def const(v):
        a = np.full(h.shape, float(v))
        return Interval(a, a)

    V = _range(_bilinear(bs, Fb, bq))
    Vs = iv.div(_range(_bilinear(dbs, Fb, bq)), Interval(h, h))
    Vq = iv.div(_range(_bilinear(bs, Fb, dbq)), const(hq))
    uq_lo = np.nextafter(np.array([float(r[0] + r[3]) for r in q_rows]), -np.inf)[Q]
    uq_hi = np.nextafter(np.array([float(r[0] + r[4]) for r in q_rows]), np.inf)[Q]
    qb = iv.add(iv.mul(const(hq), Interval(uq_lo, uq_hi)), const(q0))
    qb = Interval(np.maximum(qb.lo, q0), qb.hi)
    piece = np.array([r[4] for r in rows_s])[S]
    arc = crv.kinds[piece] == 1
    kap = np.where(arc, np.sign(crv.sweep[piece]) / np.maximum(crv.radius[piece], 1e-300), 0.0)
    K = Interval(kap, kap)
    metric = iv.div(iv.add(const(1.0), iv.mul(K, const(crv.q_ref))),
                    iv.add(const(1.0), iv.mul(K, qb)))
    metric = Interval(np.where(arc, metric.lo, 1.0), np.where(arc, metric.hi, 1.0))
    return {"V": V, "Vs": Vs, "Vq": Vq, "metric": metric, "q": qb,
            "s_lo": np.array([r[5] for r in rows_s])[S],
            "s_hi": np.array([r[6] for r in rows_s])[S]}


def planar_tan_enclosure(field, q_max: float, sub: int = SUBDIVISIONS,
                         s_ranges: list[tuple[float, float]] | None = None) -> dict:
    """Rigorous upper bound of ``tan(theta)`` over ``0 <= q <= q_max`` of a
    :class:`~vpf_sym.control._planar.PlanarBandField` on a line-arc curve (module docstring);
    with ``s_ranges`` (``(a, b)`` parameter ranges, ``0 <= a < P``, ``b`` may pass the period)
    only over the boxes that meet one of them (the [GT] pieces, :mod:`._gt_pull`).

    Returns:
        dict with ``tan`` (float, ``inf`` if some box has ``sup V_q >= 0``), per box (k,)
        arrays ``tan_box`` (upper bounds of ``|tan(theta)|``), ``tan_lo, tan_hi`` (bounds of
        the signed ``tan(theta) = (Q_n . tau) / (Q_n . e_n)``, ``tau = R90 e_n``: the
        sense of the tilt), ``s_lo, s_hi, q_lo, q_hi`` (the boxes in normal
        coordinates) and ``boxes`` (k); ``grad_hi`` (k,) upper bounds of ``|grad V1n|`` and
        ``V`` (the interval of ``V1n``) per box.
    """
    grid = field.grid1
    u_top = float(np.nextafter((q_max - grid.q0) / grid.hq, np.inf))
    bx = _planar_boxes(field, 0.0, u_top, sub, s_ranges)
    Vs, Vq, metric = bx["Vs"], bx["Vq"], bx["metric"]
    gs = iv.mul(Vs, metric)
    num = iv.abs_(gs)
    neg = Vq.hi < 0
    tan_box = np.where(neg, iv.div(num, iv.neg(Vq)).hi, np.inf)
    # signed: tan(theta) = (Q_n . tau) / (Q_n . e_n) = -V_s |grad s| / (-V_q), tau = R90 e_n
    sgn = iv.div(iv.neg(gs), iv.neg(Interval(np.where(neg, Vq.lo, -1.0),
                                             np.where(neg, Vq.hi, -1.0))))
    grad_hi = iv.sqrt(iv.add(iv.sq(Vq), iv.sq(gs))).hi
    return {"tan": float(np.max(tan_box)), "tan_box": tan_box,
            "tan_lo": np.where(neg, sgn.lo, -np.inf), "tan_hi": np.where(neg, sgn.hi, np.inf),
            "s_lo": bx["s_lo"],
            "s_hi": bx["s_hi"], "q_lo": bx["q"].lo, "q_hi": bx["q"].hi,
            "boxes": len(tan_box), "grad_hi": grad_hi, "V": bx["V"]}


def level_depth(field, q_max: float, sub: int = SUBDIVISIONS, bins: int = 400,
                enc: dict | None = None) -> float:
    """Rigorous lower bound of the "level-set depth" ``D = int_{V_d^+}^{C} dpsi / g(psi)``
    of ``A_delta_d`` in ``psi = V1n`` (the interpolant): ``V_d^+ = sup V1n`` on ``q = q_max``,
    ``C = V1n`` on Gamma, ``g(psi)`` = sup ``|grad V1n|`` over the part of ``A_delta_d`` where
    ``V1n = psi`` (bins of ``psi``, boxes of :func:`planar_tan_enclosure`).

    Meaning (the [8b] stopping argument with the brake ``alpha1'' = C_qdot (-Q_n . v)_+`` that
    the controller applies, MATH.md §4): ``-Q_n . v = (d psi/dt) / |grad psi|``, so
    ``q_n'' >= inf m_Q C_qdot (-Q_n . v)_+`` in ``A_delta_d`` integrates, over any path from
    ``Gamma_delta_d`` (``psi <= V_d^+``) to ``Gamma`` (``psi = C``), to at least
    ``inf m_Q C_qdot D``: the inward speed ``v_bar_n`` is gone before ``Gamma`` when
    ``C_qdot > v_bar_n / (inf m_Q D)``. For ``V1n`` linear in ``q_n``, ``D = delta_d``.
    """
    from vpf_sym.control.fields import C_V1N

    grid = field.grid1
    if enc is None:
        enc = planar_tan_enclosure(field, q_max, sub)
    u_d = (q_max - grid.q0) / grid.hq
    top = _planar_boxes(field, u_d, u_d, sub)  # the line q = q_max (u_d within an ulp)
    top2 = _planar_boxes(field, float(np.nextafter(u_d, -np.inf)),
                         float(np.nextafter(u_d, np.inf)), sub)
    v_d = float(max(np.max(top["V"].hi), np.max(top2["V"].hi)))
    if not v_d < C_V1N:
        return 0.0
    edges = np.linspace(v_d, C_V1N, bins + 1)
    edges[0], edges[-1] = v_d, C_V1N
    V, g = enc["V"], enc["grad_hi"]
    lo_i = np.searchsorted(edges, V.lo, side="right") - 1  # first bin touched
    hi_i = np.searchsorted(edges, V.hi, side="left")  # last edge index touched
    gbin = np.zeros(bins)
    for b0, b1, gv in zip(np.clip(lo_i, 0, bins - 1), np.clip(hi_i - 1, 0, bins - 1), g,
                          strict=True):
        if V.hi.size and b1 >= b0:
            gbin[b0:b1 + 1] = np.maximum(gbin[b0:b1 + 1], gv)
    if np.any(gbin <= 0) or not np.all(np.isfinite(gbin)):
        return 0.0
    width = iv.sub(Interval(edges[1:], edges[1:]), Interval(edges[:-1], edges[:-1]))
    parts = iv.div(Interval(width.lo, width.lo), Interval(gbin, gbin)).lo
    acc = Interval(parts[:1], parts[:1])
    for p in parts[1:]:
        acc = iv.add(acc, Interval(np.array([p]), np.array([p])))
    return float(max(acc.lo[0], 0.0))
