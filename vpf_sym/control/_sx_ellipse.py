"""CasADi SX twins of the ellipse/ellipsoid field samples (private; see ``symbolic``).

Mirrors ``_ellipsoid.ellipsoid_nearest`` (the safeguarded Newton solve, unrolled for its
``_MAX_ITER`` iterations with the same stopping test: after it holds, ``t`` is frozen, as the
numeric loop breaks), ``Ellipsoid._closest``, ``EllipseCurve.project_full``/``metric``,
``PeriodicGrid.__call__`` and the vector ``PlanarBandField.sample`` path with its LAC
(``_sigma`` and the periodic ``np.interp`` of ``chi_T``), for one point.
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np

from vpf_sym.control import _ellipsoid
from vpf_sym.control._grid import PeriodicGrid
from vpf_sym.control._sx_fields import (
    SymbolicUnsupportedError,
    _weights1,
    clip,
    lookup1,
    lookup2,
    pymod,
    smoothstep,
)
from vpf_sym.control.fields import C_V1N

_TWO_PI = 2.0 * np.pi


def ellipsoid_nearest(y, a: np.ndarray):
    """Nearest surface point ``p`` (N,) SX of ``y`` (N,) and the inside flag (SX 0/1)."""
    a = np.asarray(a, dtype=float)
    a2 = a**2
    n = len(a)
    k = int(np.argmin(a))
    yk = y[k]
    nudge = ca.if_else(yk < 0, -1e-12, 1e-12) * a[k]
    y = ca.vertcat(*[ca.if_else(ca.fabs(yk) < 1e-12 * a[k], nudge, yk) if j == k else y[j]
                     for j in range(n)])
    ya = y / a
    inside = ca.dot(ya, ya) < 1.0
    lo = ca.if_else(inside, -a2[k] + a[k] * ca.fabs(y[k]), 0.0)
    hi = ca.if_else(inside, 0.0, a.max() * ca.sqrt(ca.dot(y, y)))
    t, stopped = lo, ca.SX(0.0)
    for _ in range(_ellipsoid._MAX_ITER):
        den = a2 + t
        r = (a * y) / den
        f = ca.sum1(r**2) - 1.0
        fp = -2.0 * ca.sum1(r**2 / den)
        lo = ca.if_else(f > 0, t, lo)
        hi = ca.if_else(f <= 0, t, hi)
        tn = t - f / fp
        ok = ca.logic_and(tn >= lo, tn <= hi)  # False for nan/inf too
        tn = ca.if_else(ok, tn, 0.5 * (lo + hi))
        done = ca.fabs(tn - t) <= _ellipsoid._RTOL * (ca.fabs(t) + a2.min())
        t = ca.if_else(stopped, t, tn)
        stopped = ca.logic_or(stopped, done)
    return a2 * y / (a2 + t), inside


def ellipsoid_closest(region, x):
    """``Ellipsoid._closest`` at one point: ``(q_n, e_n)`` SX."""
    c = np.asarray(region.center, dtype=float)
    a = np.asarray(region.semi_axes, dtype=float)
    p, inside = ellipsoid_nearest(x - c, a)
    d = x - c - p
    dist = ca.sqrt(ca.dot(d, d))
    gf = p / a**2
    n_surf = gf / ca.fmax(ca.sqrt(ca.dot(gf, gf)), 1e-300)
    e = ca.if_else(dist > 1e-14, d / ca.fmax(dist, 1e-300), n_surf)
    e = ca.if_else(inside, n_surf, e)
    return ca.if_else(inside, -dist, dist), e


def np_interp(x, xp: np.ndarray, fp: np.ndarray, tag: str):
    """``np.interp(x, xp, fp)`` for one SX point (numpy's slope form; clamped ends)."""
    xp = np.asarray(xp, dtype=float)
    fp = np.asarray(fp, dtype=float)
    cnt = ca.SX(0.0)
    for v in xp[1:-1]:
        cnt = cnt + ca.if_else(v <= x, 1.0, 0.0)
    j = cnt  # in [0, len - 2]
    tx, tf = lookup1(f"{tag}_xp", xp), lookup1(f"{tag}_fp", fp)
    x0, x1, f0, f1 = tx(j), tx(j + 1), tf(j), tf(j + 1)
    slope = (f1 - f0) / (x1 - x0)
    mid = ca.if_else(x == x0, f0, slope * (x - x0) + f0)
    return ca.if_else(x < xp[0], fp[0], ca.if_else(x >= xp[-1], fp[-1], mid))


def np_interp_periodic(x, xp, fp, period: float, tag: str):
    """``np.interp(x, xp, fp, period=period)`` for one SX point (numpy's construction)."""
    xp = np.mod(np.asarray(xp, dtype=float), period)
    order = np.argsort(xp)
    xp, fp = xp[order], np.asarray(fp, dtype=float)[order]
    xp = np.concatenate((xp[-1:] - period, xp, xp[0:1] + period))
    fp = np.concatenate((fp[-1:], fp, fp[0:1]))
    return np_interp(pymod(x, period), xp, fp, tag)


class PeriodicTables:
    """Exact SX lookups of one :class:`PeriodicGrid` and its ``__call__`` for one point."""

    def __init__(self, grid, name: str):
        if not isinstance(grid, PeriodicGrid) or grid.F.shape[0] != 1:
            raise SymbolicUnsupportedError(
                f"field table of type {type(grid).__name__} has no CasADi twin here")
        self.grid = grid
        self.F = lookup2(name, grid.F[0])

    def __call__(self, s, q):
        g = self.grid
        _, ns, nq = g.F.shape
        us = pymod(s, g.period) / g.hs
        i = ca.floor(us)
        ws, dws = _weights1(us - i)
        top = g.q0 + (nq - 1) * g.hq
        uq = (clip(q, g.q0, top) - g.q0) / g.hq
        j0 = clip(ca.floor(uq) - 1, 0.0, nq - 4.0)
        wq, dwq = _weights1(uq - j0 - 1)
        block = [[self.F(ca.vertcat(pymod(i + a - 1, float(ns)), j0 + b)) for b in range(4)]
                 for a in range(4)]

        def contract(wa, wb):
            out = ca.SX(0.0)
            for a in range(4):
                for b in range(4):
                    out = out + block[a][b] * wa[a] * wb[b]
            return out

        return contract(ws, wq), contract(dws, wq) / g.hs, contract(ws, dwq) / g.hq


def ellipse_sample(fld, x, tag: str) -> SimpleNamespace:
    """``PlanarBandField.sample`` (vector path) of a 2-D ellipse field at one point ``x``."""
    crv = fld.curve
    a_ax, b_ax = (float(v) for v in crv.axes)
    c = np.asarray(crv.center, dtype=float)
    y = x - c
    p, inside = ellipsoid_nearest(y, np.array([a_ax, b_ax]))
    s = pymod(ca.atan2(p[1] / b_ax, p[0] / a_ax), _TWO_PI)
    dv = y - p
    dd = ca.sqrt(ca.dot(dv, dv))
    q = ca.if_else(inside, -dd, dd)
    nv = ca.vertcat(ca.cos(s) / a_ax, ca.sin(s) / b_ax)
    n = nv / ca.sqrt(ca.dot(nv, nv))
    delta = float(fld.delta)
    qc = clip(q, 0.0, delta)
    t1, t2 = PeriodicTables(fld.grid1, f"{tag}_v1n"), PeriodicTables(fld.grid2, f"{tag}_v2n")
    v1, vs, vq = t1(s, qc)
    speed = ca.sqrt((a_ax * ca.sin(s)) ** 2 + (b_ax * ca.cos(s)) ** 2)
    kap = a_ax * b_ax / speed**3
    metric = 1.0 / (speed * (1.0 + kap * qc))
    t = ca.vertcat(-n[1], n[0])
    grad = vq * n + (vs * metric) * t
    g = ca.sqrt(ca.dot(grad, grad))
    Qn = ca.if_else(g > 1e-12, -grad / ca.fmax(g, 1e-300), n)
    ramp = t2(s, ca.fmin(q, delta))[0]
    v2 = ca.if_else(q > float(fld.delta_d), ramp, 1.0)
    v2 = ca.if_else(q >= delta, 0.0, clip(v2, 0.0, 1.0))
    v2t = clip(2.0 * v1 / C_V1N, 0.0, 1.0)
    out = SimpleNamespace(q=q, Qn=Qn, V2n=v2, V2t=v2t, Qt=None, chi_T=ca.SX(0.0),
                          eta=ca.SX(0.0))
    lac = fld.lac
    if lac is None:
        return out
    P = crv.period
    sr = pymod(np_interp(qc, lac.q_levels, lac.s_r, f"{tag}_sr"), P)
    sn = pymod(np_interp(qc, lac.q_levels, lac.s_n, f"{tag}_sn"), P)
    aa = pymod(s - sr, P)
    plus = aa < pymod(sn - sr, P)
    cc = pymod(s - sn, P)
    d_r, d_n = ca.fmin(aa, P - aa), ca.fmin(cc, P - cc)
    fade = smoothstep(ca.fmin(d_r, d_n) / float(lac.width))
    sig = ca.if_else(plus, -fade, fade)
    out.Qt = sig * ca.vertcat(-Qn[1], Qn[0])
    chi = np_interp_periodic(s, lac.chi_grid, lac.chi_s, P, f"{tag}_chi")
    out.chi_T, out.eta = chi, 1.0 - chi
    return out
