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

Table entries are fetched by a CasADi ``linear`` interpolant over the flat node index
``(face, i_a, i_b)`` at integer arguments (weights exactly 0 and 1: the entry itself), with the
``NQ`` levels of that node as its vector output; the four levels of the stencil are then picked
by exact ``if_else`` chains.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np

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
    return dist, w, face, ua, ub, ga, gb, i


def _stencil1(axes, i, t: int, u):
    """``stencil1(axes[(i + t) % 3], u)`` for a symbolic face axis ``i``: first node index,
    weights, d/du weights (SX); piece constants are the numeric ones, selected exactly."""
    cases = []  # per normal axis ii, per piece k: (b_k, h, cells_k, offset_k), + (b0, b1, b2, b3)
    for ii in range(3):
        ax = axes[(ii + t) % 3]
        b, cells = ax.breaks.tolist(), ax.cells.tolist()
        pieces = [(b[k], (b[k + 1] - b[k]) / cells[k], cells[k], sum(cells[:k]))
                  for k in range(3)]
        cases.append((b, pieces))
    bsel = [select(i, [c[0][r] for c in cases]) for r in range(4)]
    u = ca.fmin(ca.fmax(u, bsel[0]), bsel[3])
    k = ca.if_else(u >= bsel[1], 1.0, 0.0) + ca.if_else(u >= bsel[2], 1.0, 0.0)
    ik = 3.0 * i + k  # (axis case, piece) -> constants
    flat = [c[1][kk] for c in cases for kk in range(3)]
    bk, h, c, off = (select(ik, [p[r] for p in flat]) for r in range(4))
    loc = (u - bk) / h
    j0 = ca.fmin(ca.fmax(ca.floor(loc) - 1, 0.0), c - 3)
    ws, dws = _weights1(loc - j0 - 1)
    return off + j0, ws, [d / h for d in dws]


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
        (ia, wa, dwa), (ib, wb, dwb) = sa, sb
        blk = []  # blk[a][b] = the 4 levels F[face, ia + a, ib + b, iq : iq + 4]
        for a in range(4):
            row = []
            for b in range(4):
                col = self.col(((face * self.n + ia + a) * self.nb) + ib + b)
                row.append([_pick(iq, [col[lv + c] for lv in range(nq - 3)]) for c in range(4)])
            blk.append(row)
        bq = [[_dot(blk[a][b], wq) for b in range(4)] for a in range(4)]
        val = _dot([_dot([wa[a] for a in range(4)], [bq[a][b] for a in range(4)])
                    for b in range(4)], wb)
        if not deriv:
            return val, None, None, None
        da = _dot([_dot(dwa, [bq[a][b] for a in range(4)]) for b in range(4)], wb)
        db = _dot([_dot(wa, [bq[a][b] for a in range(4)]) for b in range(4)], dwb)
        bd = [[_dot(blk[a][b], dwq) for b in range(4)] for a in range(4)]
        ds = _dot([_dot(wa, [bd[a][b] for a in range(4)]) for b in range(4)], wb) * (nq - 1)
        return val, da, db, ds


def _dot(xs, ws):
    """``xs @ ws`` for length-4 lists (left to right, as the numeric 4-term dot products)."""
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
        dist, w, face, ua, ub, ga, gb, i = _chart1(ch, x)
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
    sa = _stencil1(fld.axes, i, 1, ua)
    sb = _stencil1(fld.axes, i, 2, ub)
    t1 = _Table(fld.F1, f"{tag}_v1n")
    t2 = _Table(fld.F2, f"{tag}_v2n")
    s, ds_dq = _qmap1(q, 0.0, delta, float(fld.kappa1))
    v1, da, db, ds = t1.interp1(face, sa, sb, s)
    k = ds * ds_dq
    grad = [k * e[t] + da * ga[t] + db * gb[t] for t in range(3)]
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
