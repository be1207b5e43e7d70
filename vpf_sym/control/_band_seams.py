"""Per-face interpolation of the 3-D band tables and its piece-break blend (private).

The tables of :mod:`~vpf_sym.control._spatial` are interpolated per face by tensor 4-point
Lagrange stencils that stay inside one chart piece (:func:`interp_st`, :func:`interp1`). On a
:class:`~vpf_sym.control._band_chart.BoxChart` the tangent axis ``j`` of a face has the pieces
arc ``[lo_j - L pi/4, lo_j]``, flat ``[lo_j, hi_j]``, arc ``[hi_j, hi_j + L pi/4]``; at a
break ``x_j = b`` (``b = lo_j`` or ``hi_j``) the interpolant is C0 (both stencils give the
break node's entry) but its slope and the chart gradient change, so ``grad V1n`` and ``Q_n``
jump (default 3-D box table: median / 90 % / max 0.68 / 4.2 / 5.9 deg).

The blend (issue #4, the 3-D version of the N-D one in :mod:`~vpf_sym.control._orthant_chart`).
With ``d = x_j - b`` (``b`` the break nearer to ``x_j``), ``r = |w| = q_n + rho`` (the same for
every face and axis, so the layers compose) and ``d' = d`` at ``hi_j``, ``-d`` at ``lo_j``
(positive on the arc side), the arc weight is ``a = smoothstep(1/2 + d' / (2 PIECE r))``: 1/2
at the break from either side, 0 / 1 beyond the layer ``|d| < PIECE r``. In the layer each
piece is evaluated on its own chart continued past the break (flat: ``u = x_j``, ``grad u =
e_j``; arc: ``u = b + L atan2(d, |w_i|)`` for ``d`` of either sign) with its stencil forced
onto its piece (the piece's end cubic continued; ``stencil1(piece=...)``), one more table
contraction per blended slot:

* slot ``t``'s term ``F_t grad u_t`` -> ``(1 - a) D_F e_j + a D_A grad u_A``;
* the level slope ``F_s`` gets ``sum_t b_t (F_s^other - F_s)`` (``b_t`` the weight of the
  piece the point is not on) and the normal ``e_n`` of the level term ``sum_t b_t f(s)
  (e_other - e_n)``, ``e`` of a piece the normal of ``w`` with ``w_j`` set to 0 (flat) or
  ``d`` (arc), ``f(s) = smoothstep(min(s, 1 - s) / PIECE_END)``: 0 on both end levels, so
  ``Q_n = e_n`` on Gamma and Gamma_delta (Hopf) stays exact.

The level surfaces are flat on one side of a break and round on the other, so a continued piece
with the true normal is off by ~ ``d / r`` rad; with its own normal and slope it is right to
second order (the N-D measurements). Every term uses the chosen piece's value rows for the
other slot (continuous across its break), so the sum is continuous with both slots in layers
(near a corner). Outside the layers the gradient is the one-piece one bit for bit. ``V1n`` and
``V2n`` values stay the chosen piece's: they are C0 already, and blending them would change
the values the build checks (Dirichlet levels, the slope test) for no gain in ``Q_n``.
Ellipsoid (ray) charts are one smooth map on all pieces: not piece-blended, their stencils
cross the breaks instead (``Axis.smooth``), which are then switching nodes as below.

The stencil-switching nodes inside a piece (tangential and level) are smoothed in the stencils
themselves (:func:`~vpf_sym.control._grid.switch1`: 5 slope weights in a layer round each
switching node), so :func:`interp_st` / :func:`interp1` take stencils of 4 or 5 nodes; the
level stencil is blended there (not for the value-only ``V2n`` lookups of the one-point path).
"""

from __future__ import annotations

import math

import numpy as np

from vpf_sym.control._band_chart import Axis, axis_lists, piece1, pieces, stencil1, stencils
from vpf_sym.control._grid import _weights, _weights1, switch, switch1

PIECE = 0.05  # half-width of the piece-break layer in d / r (r = q_n + rho); 0: no blend
# (every path). Measured (_spatial module docstring): Q_n against the direct BEM at the moved
# points 3-4 % closer at the median and mean; 0.1 moves the median 3 % further from it.
PIECE_END = 0.2  # the blended normal's correction fades out within this fraction of the
# level coordinate s at both ends: Q_n = e_n on Gamma and Gamma_delta stays exact


def interp_st(F: np.ndarray, face: np.ndarray, sta, stb, s: np.ndarray):
    """Value and derivatives ``d/du_a, d/du_b, d/ds`` (m,) of the per-face interpolant of
    ``F`` (6, n, n, nq) from the stencils ``sta``, ``stb`` (each: indices, weights, d/du
    weights (m, 4), of :func:`~vpf_sym.control._band_chart.stencils`) at level coords ``s``."""
    ia, wa, dwa = sta
    ib, wb, dwb = stb
    nq = F.shape[3]
    us = s * (nq - 1)
    iq0 = np.clip(np.floor(us).astype(int) - 1, 0, nq - 4)
    wq, dwq = _weights(us - iq0 - 1)
    iq0, wq, dwq = switch(us, iq0, nq - 1, wq, dwq)  # C1 across the switching levels
    iq = np.minimum(iq0[:, None] + np.arange(wq.shape[1])[None], nq - 1)
    blk = F[face[:, None, None, None], ia[:, :, None, None], ib[:, None, :, None],
            iq[:, None, None, :]]  # (m, 4, 4, 4)
    bq = np.einsum("mabc,mc->mab", blk, wq)
    val = np.einsum("mab,ma,mb->m", bq, wa, wb)
    da = np.einsum("mab,ma,mb->m", bq, dwa, wb)
    db = np.einsum("mab,ma,mb->m", bq, wa, dwb)
    ds = np.einsum("mabc,ma,mb,mc->m", blk, wa, wb, dwq) * (nq - 1)
    return val, da, db, ds


def interp1(F: np.ndarray, face: int, sa, sb, s: float, deriv: bool = True):
    """Single-point :func:`interp_st` from the stencils ``sa, sb`` of :func:`stencil1`."""
    nq = F.shape[3]
    us = s * (nq - 1)
    iq = min(max(math.floor(us) - 1, 0), nq - 4)
    wq, dwq = _weights1(us - iq - 1)
    if deriv:  # C1 across the switching levels (5 weights there)
        iq, wq, dwq = switch1(us, iq, nq - 1, wq, dwq)
    (ia, wa, dwa), (ib, wb, dwb) = sa, sb
    blk = F[face, ia : ia + len(wa), ib : ib + len(wb), iq : iq + len(wq)]  # (4 or 5, ...)
    bq = blk @ np.array(wq)
    wa_, wb_ = np.array(wa), np.array(wb)
    val = float(wa_ @ bq @ wb_)
    if not deriv:
        return val, 0.0, 0.0, 0.0
    da = float(np.array(dwa) @ bq @ wb_)
    db = float(wa_ @ bq @ np.array(dwb))
    ds = float(wa_ @ (blk @ np.array(dwq)) @ wb_) * (nq - 1)
    return val, da, db, ds


def end_fade1(s: float) -> float:
    """``smoothstep(min(s, 1 - s) / PIECE_END)``: the pieces' share of the blended normal."""
    t = min(max(min(s, 1.0 - s) / PIECE_END, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def piece_grad1(F: np.ndarray, axes: list[Axis], L: float, lo: list, hi: list, x: list,
                dist: float, e: list, face: int, us: tuple, sts: tuple, gs: tuple, s: float,
                ds_dq: float, der: tuple) -> list | None:
    """Blended ``grad V1n`` (3 list) of one point in a piece-break layer, None outside all.

    Args:
        F: the ``V1n`` table; ``axes``, ``L``, ``lo``, ``hi``: the box chart.
        x: the point (3 list); ``dist`` = ``|w|`` (``q_n + rho``); ``e`` = ``w / |w|``.
        face, us, sts, gs: face, chart coordinates ``(u_a, u_b)``, their stencils and
            gradients (3 lists) of the chosen pieces; ``s``, ``ds_dq``: level coordinate.
        der: ``(v1, d/du_a, d/du_b, d/ds)`` of :func:`interp1` on the chosen stencils.
    """
    if dist <= 0 or PIECE <= 0:
        return None
    i = face // 2
    wr = PIECE * dist
    lay = []
    for t in (0, 1):
        j = (i + 1 + t) % 3
        b = axis_lists(axes[j])[0]
        hiside = x[j] >= 0.5 * (b[1] + b[2])
        bk = b[2] if hiside else b[1]
        d = x[j] - bk
        tt = 0.5 + 0.5 * (d if hiside else -d) / wr
        if 0.0 < tt < 1.0:
            lay.append((t, j, hiside, bk, d, tt))
    if not lay:
        return None
    _, da, db, ds = der
    dts = (da, db)
    w = [x[c] - min(max(x[c], lo[c]), hi[c]) for c in range(3)]
    sg = -1.0 if face % 2 else 1.0
    awi = max(abs(w[i]), 1e-300)
    terms = [[dts[t] * gs[t][c] for c in range(3)] for t in (0, 1)]
    dss, eb = ds, list(e)
    fade = end_fade1(s)
    for t, j, hiside, bk, d, tt in lay:
        a = tt * tt * (3.0 - 2.0 * tt)
        arc = piece1(axes[j], us[t]) != 1
        ko = 1 if arc else (2 if hiside else 0)
        uo = x[j] if arc else bk + L * math.atan2(d, awi)
        st = [sts[0], sts[1]]
        st[t] = stencil1(axes[j], uo, ko)
        _, dao, dbo, dso = interp1(F, face, st[0], st[1], s)
        other = dao if t == 0 else dbo
        bo = 1.0 - a if arc else a  # weight of the other piece
        dss = dss + bo * (dso - ds)
        wo = list(w)
        wo[j] = 0.0 if arc else d
        nw = math.sqrt(wo[0] ** 2 + wo[1] ** 2 + wo[2] ** 2)
        eb = [eb[c] + bo * fade * (wo[c] / nw - e[c]) for c in range(3)]
        dA, dF = (dts[t], other) if arc else (other, dts[t])
        den = d * d + awi * awi
        g = [0.0, 0.0, 0.0]
        g[j] = (1.0 - a) * dF + a * dA * (L * awi / den)
        g[i] = a * dA * (-L * d * sg / den)
        terms[t] = g
    k = dss * ds_dq
    return [k * eb[c] + terms[0][c] + terms[1][c] for c in range(3)]


def piece_grad(F: np.ndarray, axes: list[Axis], L: float, lo: np.ndarray, hi: np.ndarray,
               x: np.ndarray, e: np.ndarray, face: np.ndarray, u: np.ndarray, gu: np.ndarray,
               sts: tuple, s: np.ndarray, ds_dq: np.ndarray, der: tuple,
               grad: np.ndarray) -> np.ndarray:
    """:func:`piece_grad1` for points ``x`` (m, 3): ``grad`` (m, 3, the one-piece gradient)
    with its rows in piece-break layers replaced by the blend (same arithmetic)."""
    if PIECE <= 0 or len(x) == 0:
        return grad
    m = len(x)
    r = np.arange(m)
    w = x - np.clip(x, lo, hi)
    dist = np.sqrt(w[:, 0] ** 2 + w[:, 1] ** 2 + w[:, 2] ** 2)
    i = face // 2
    B = np.stack([a.breaks for a in axes])
    wr = np.where(dist > 0, PIECE * dist, 1.0)
    info = []
    for t in (0, 1):
        j = (i + 1 + t) % 3
        br = B[j]
        xj = x[r, j]
        hiside = xj >= 0.5 * (br[:, 1] + br[:, 2])
        bk = np.where(hiside, br[:, 2], br[:, 1])
        d = xj - bk
        tt = 0.5 + 0.5 * np.where(hiside, d, -d) / wr
        info.append((j, br, xj, hiside, bk, d, tt, (dist > 0) & (tt > 0) & (tt < 1)))
    rows = np.flatnonzero(info[0][7] | info[1][7])
    if len(rows) == 0:
        return grad
    _, da, db, ds = (v[rows] for v in der)
    dts = (da, db)
    sg = np.where(face[rows] % 2, -1.0, 1.0)
    ir = i[rows]
    awi = np.maximum(np.abs(w[rows, ir]), 1e-300)
    terms = [dts[t][:, None] * gu[rows, t] for t in (0, 1)]
    dss, eb = ds.copy(), e[rows].copy()
    sr = s[rows]
    tf = np.clip(np.minimum(sr, 1.0 - sr) / PIECE_END, 0.0, 1.0)
    fade = tf * tf * (3.0 - 2.0 * tf)
    sub = [tuple(v[rows] for v in st) for st in sts]
    for t in (0, 1):
        j, br, xj, hiside, bk, d, tt, lay = (v[rows] for v in info[t])
        on = np.flatnonzero(lay)
        if len(on) == 0:
            continue
        j, br, xj, hiside, bk, d, tt = j[on], br[on], xj[on], hiside[on], bk[on], d[on], tt[on]
        a = tt * tt * (3.0 - 2.0 * tt)
        arc = pieces(axes, j, u[rows[on], t]) != 1
        ko = np.where(arc, 1, np.where(hiside, 2, 0))
        aw = awi[on]
        uo = np.where(arc, xj, bk + L * np.arctan2(d, aw))
        st = [tuple(v[on] for v in sub[0]), tuple(v[on] for v in sub[1])]
        st[t] = stencils(axes, j, uo, ko)
        _, dao, dbo, dso = interp_st(F, face[rows[on]], st[0], st[1], sr[on])
        other = dao if t == 0 else dbo
        bo = np.where(arc, 1.0 - a, a)
        dss[on] = dss[on] + bo * (dso - ds[on])
        wo = w[rows[on]].copy()
        ro = np.arange(len(on))
        wo[ro, j] = np.where(arc, 0.0, d)
        nw = np.sqrt(wo[:, 0] ** 2 + wo[:, 1] ** 2 + wo[:, 2] ** 2)
        eb[on] = eb[on] + (bo * fade[on])[:, None] * (wo / nw[:, None] - e[rows[on]])
        dA = np.where(arc, dts[t][on], other)
        dF = np.where(arc, other, dts[t][on])
        den = d * d + aw * aw
        g = np.zeros((len(on), 3))
        g[ro, j] = (1.0 - a) * dF + a * dA * (L * aw / den)
        g[ro, ir[on]] = a * dA * (-L * d * sg[on] / den)
        terms[t][on] = g
    out = grad.copy()
    out[rows] = (dss * ds_dq[rows])[:, None] * eb + terms[0] + terms[1]
    return out
