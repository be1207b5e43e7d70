"""CasADi SX twins of the band-field samples (private; see :mod:`vpf_sym.control.symbolic`).

Each function mirrors, operation for operation, the numpy code path that
``ObstacleSteering.force`` takes for a single point: ``RadialBandField.sample`` (any N, with the
N-D LAC of ``_NdLacMixin``) and ``PlanarBandField._sample1`` (line-arc curves, the
``PiecewiseGrid.eval1`` table lookup and the 2-D LAC sign ``_sigma1``). Table entries are
fetched with CasADi ``linear`` interpolants evaluated at integer node indices, where the
interpolation weights are exactly 0 and 1, so the fetched value is the table entry itself.
:func:`rect_spline` evaluates a scipy ``RectBivariateSpline`` (FITPACK's recursion; CasADi's
own B-spline node cannot be called from SX), for tables stored as splines.
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np

from vpf_sym.control._curve2d import ArcLineCurve
from vpf_sym.control._grid import PiecewiseGrid
from vpf_sym.control.fields import C_V1N, OffsetBandField, RadialBandField
from vpf_sym.control.obstacles import Box, Ellipsoid
from vpf_sym.exceptions import VpfError

_TWO_PI = 2.0 * np.pi


class SymbolicUnsupportedError(VpfError):
    """A piece of the numeric controller has no CasADi twin (the message names it)."""


# ---- scalar helpers (same semantics as the numpy / Python builtins) ------------------------
def clip(x, lo, hi):
    """``np.clip``: ``minimum(maximum(x, lo), hi)``."""
    return ca.fmin(ca.fmax(x, lo), hi)


def pymod(x, p: float):
    """Python/numpy float ``x % p`` for ``p > 0`` (``fmod`` shifted into ``[0, p)``)."""
    m = ca.fmod(x, p)
    return ca.if_else(m < 0, m + p, m)


def smoothstep(t):
    """``_smooth.smoothstep``: quintic on [0, 1], clipped."""
    t = clip(t, 0.0, 1.0)
    return t * t * t * (t * (6.0 * t - 15.0) + 10.0)


def select(k, values) -> ca.SX:
    """``values[k]`` for a symbolic integer-valued ``k`` (a chain of exact ``if_else``)."""
    vals = [float(v) for v in values]
    out = ca.SX(vals[-1])
    for i in range(len(vals) - 2, -1, -1):
        out = ca.if_else(k == i, vals[i], out)
    return out


def lookup1(name: str, table: np.ndarray) -> ca.Function:
    """Exact lookup ``i -> table[i]`` (n,) as a linear interpolant over node indices."""
    t = np.asarray(table, dtype=float).ravel()
    return ca.interpolant(name, "linear", [np.arange(len(t), dtype=float)], t)


def lookup2(name: str, table: np.ndarray) -> ca.Function:
    """Exact lookup ``(i, j) -> table[i, j]`` (n, m) (values column-major: i fastest)."""
    t = np.asarray(table, dtype=float)
    grid = [np.arange(t.shape[0], dtype=float), np.arange(t.shape[1], dtype=float)]
    return ca.interpolant(name, "linear", grid, t.ravel(order="F"))


def _weights1(u):
    """``_grid._weights1``: 4-point Lagrange weights and derivatives (nodes -1, 0, 1, 2)."""
    u2, u3 = u * u, u * u * u
    return (
        [(-u3 + 3 * u2 - 2 * u) / 6, (u3 - 2 * u2 - u + 2) / 2, (-u3 + u2 + 2 * u) / 2,
         (u3 - u) / 6],
        [(-3 * u2 + 6 * u - 2) / 6, (3 * u2 - 4 * u - 1) / 2, (-3 * u2 + 2 * u + 2) / 2,
         (3 * u2 - 1) / 6],
    )


def _psum(xs, ws):
    """Python ``sum(a * b for a, b in zip(xs, ws))`` (left to right, from 0)."""
    out = xs[0] * ws[0]
    for a, b in zip(xs[1:], ws[1:], strict=True):
        out = out + a * b
    return out


# ---- radial fields (ball, any N) ---------------------------------------------------------
def _shell(n: int, r, a: float, b: float):
    if n == 2:
        B = 1.0 / np.log(a / b)
        return B * (ca.log(r) - float(np.log(b)))
    B = 1.0 / (a ** (2 - n) - b ** (2 - n))
    return B * (r ** (2 - n) - b ** (2 - n))


def _norm(v):
    return ca.sqrt(ca.dot(v, v))


def radial_sample(fld: RadialBandField, x) -> SimpleNamespace:
    """``RadialBandField.sample`` at one point ``x`` (dim,) SX."""
    n = fld.dim
    d = x - np.asarray(fld.region.center, dtype=float)
    r = _norm(d)
    e = d / ca.fmax(r, 1e-300)
    R = float(fld.region.radius)
    delta = float(fld.delta)
    q = r - R
    v1 = _shell(n, clip(r, R, R + delta), R, R + delta)
    a = R + float(fld.delta_d)
    v2 = ca.if_else(r <= a, 1.0, _shell(n, clip(r, a, R + delta), a, R + delta))
    qt, chi, eta = nd_lac(fld, x, e, q)
    return SimpleNamespace(q=q, Qn=e, V2n=v2, V2t=ca.fmin(1.0, 2.0 * v1), Qt=qt, chi_T=chi,
                           eta=eta)


def _box_closest(region: Box, x):
    """``Box._closest`` at one point: ``(q_n, e_n)`` SX (clip outside; nearest face inside,
    first minimum as ``np.argmin``)."""
    n = region.dim
    lo, hi = (np.asarray(b, dtype=float) for b in (region.lower, region.upper))
    d = x - clip(x, lo, hi)
    dist = _norm(d)
    gaps = [x[j] - lo[j] for j in range(n)] + [hi[j] - x[j] for j in range(n)]
    best, k = gaps[0], ca.SX(0.0)
    for i in range(1, 2 * n):
        take = gaps[i] < best
        best, k = ca.if_else(take, gaps[i], best), ca.if_else(take, float(i), k)
    axis = ca.if_else(k < n, k, k - n)
    sign = ca.if_else(k < n, -1.0, 1.0)
    e_in = ca.vertcat(*[ca.if_else(axis == j, sign, 0.0) for j in range(n)])
    outside = dist > 0
    e = ca.if_else(outside, d / ca.fmax(dist, 1e-300), e_in)
    return ca.if_else(outside, dist, -best), e


def offset_sample(fld: OffsetBandField, x) -> SimpleNamespace:
    """``OffsetBandField.sample`` (N-D box or ellipsoid) at one point ``x`` (dim,) SX."""
    if isinstance(fld.region, Box):
        d, e = _box_closest(fld.region, x)
    elif isinstance(fld.region, Ellipsoid):
        from vpf_sym.control._sx_ellipse import ellipsoid_closest

        d, e = ellipsoid_closest(fld.region, x)
    else:
        raise SymbolicUnsupportedError(
            f"obstacle '{fld.region.name}': {fld.dim}-D {type(fld.region).__name__} fields "
            "have no CasADi twin; supported: balls, boxes, ellipsoids")
    q = d - float(fld.rho)
    delta, dd = float(fld.delta), float(fld.delta_d)
    v1 = clip(1.0 - q / delta, 0.0, 1.0)
    v2 = 1.0 - clip((q - dd) / (delta - dd), 0.0, 1.0)
    qt, chi, eta = nd_lac(fld, x, e, q)
    return SimpleNamespace(q=q, Qn=e, V2n=v2, V2t=ca.fmin(1.0, 2.0 * v1), Qt=qt, chi_T=chi,
                           eta=eta)


def nd_lac(fld, x, Qn, q, normal=None):
    """``_NdLacMixin._lac_eval`` at one point: ``(Q_t or None, chi_T, eta)``.

    The ``chi_T`` kernel is evaluated at the foot point ``x - max(q, 0) n`` on Gamma, with
    ``n = normal`` if given (the chart normal of the tabulated 3-D fields,
    ``SpatialBandField._with_lac_terms``), else ``Q_n``."""
    lac = fld.lac
    if lac is None:
        return None, ca.SX(0.0), ca.SX(0.0)
    eps2 = float(lac.eps) ** 2
    if lac.construction == "skew" and lac.skew is not None:
        wq = ca.mtimes(np.asarray(lac.skew, dtype=float), Qn)
        qt = wq / ca.sqrt(ca.dot(wq, wq) + eps2)
    else:
        g = np.asarray(lac.g if lac.g is not None else np.zeros(Qn.numel()), dtype=float)
        pg = g - ca.dot(Qn, g) * Qn
        qt = pg / ca.sqrt(ca.dot(pg, pg) + eps2)
    foot = x - ca.fmax(q, 0.0) * (Qn if normal is None else normal)
    samples = np.asarray(lac.samples, dtype=float)
    labels = np.asarray(lac.labels, dtype=float)
    w2 = float(lac.width) ** 2
    ws = []
    for p in samples:
        dd = foot - p
        ws.append(ca.exp(-ca.dot(dd, dd) / w2))
    w = ca.vertcat(*ws)
    avg = ca.dot(w, labels) / ca.fmax(ca.sum1(w), 1e-300)
    chi = smoothstep((avg - 0.75) / 0.25)
    return qt, chi, 1.0 - chi


# ---- planar fields (line-arc curves, PiecewiseGrid tables) -------------------------------
def _project1(crv: ArcLineCurve, x0, x1):
    """``ArcLineCurve.project1``: nearest piece (first strict minimum), ``(s, q, nx, ny, kap)``."""
    best = None
    for kind, ax, ay, bx, by, ll, r, ph0, sw, b0, b1, nx, ny in crv._pieces:  # type: ignore[attr-defined]
        rx, ry = x0 - ax, x1 - ay
        if kind == 0:
            u = clip((rx * bx + ry * by) / ll, 0.0, 1.0)
            dx, dy = rx - u * bx, ry - u * by
            cand = [ca.sqrt(dx * dx + dy * dy), b0 + u * (b1 - b0), ca.SX(nx), ca.SX(ny),
                    ca.SX(0.0), dx * nx + dy * ny]
        else:
            sg = 1.0 if sw >= 0 else -1.0
            asw = abs(sw)
            dph = pymod(sg * (ca.atan2(ry, rx) - ph0), _TWO_PI)
            dph = ca.if_else(dph > asw,
                             ca.if_else(dph - asw > 0.5 * (_TWO_PI - asw), 0.0, asw), dph)
            ph = ph0 + sg * dph
            c, si = ca.cos(ph), ca.sin(ph)
            dx, dy = rx - r * c, ry - r * si
            cand = [ca.sqrt(dx * dx + dy * dy), b0 + dph / asw * (b1 - b0), sg * c, sg * si,
                    ca.SX(sg / r), dx * sg * c + dy * sg * si]
        if best is None:
            best = cand
        else:
            take = cand[0] < best[0]
            best = [ca.if_else(take, a, b) for a, b in zip(cand, best, strict=True)]
    assert best is not None
    d, s, nx, ny, kap, side = best
    return pymod(s, crv.period), ca.if_else(side >= 0, d, -d), nx, ny, kap


def _kappa1(crv: ArcLineCurve, s):
    """``ArcLineCurve.kappa1``: the curvature of the piece owning ``s`` (breaks to the right)."""
    kaps, br = crv.piece_curvatures().tolist(), crv.breaks.tolist()
    kap = ca.SX(kaps[-1])
    for k in range(len(kaps) - 2, -1, -1):
        kap = ca.if_else(s < br[k + 1], kaps[k], kap)
    return kap


class PlanarTables:
    """Exact SX lookups of one :class:`PiecewiseGrid` and its ``eval1`` (value, d/ds, d/dq)."""

    def __init__(self, grid: PiecewiseGrid, name: str):
        if not isinstance(grid, PiecewiseGrid) or grid.F.shape[0] != 1:
            raise SymbolicUnsupportedError(
                f"field table of type {type(grid).__name__} has no CasADi twin "
                "(supported: single-field PiecewiseGrid of line-arc curves)")
        self.grid = grid
        self.F = lookup2(name, grid.F[0])

    def eval1(self, s, q):
        g = self.grid
        n, nq = g.F.shape[1], g.F.shape[2]
        br, cells, offs = g.breaks.tolist(), g.cells.tolist(), g.offsets.tolist()
        s = pymod(s, br[-1])
        cnt = ca.SX(0.0)
        for b in br[1:]:
            cnt = cnt + ca.if_else(b <= s, 1.0, 0.0)
        k = clip(cnt, 0.0, len(cells) - 1.0)
        c = select(k, cells)
        b_lo, b_hi = select(k, br[:-1]), select(k, br[1:])
        h = (b_hi - b_lo) / c
        u = (s - b_lo) / h
        j0 = ca.fmin(ca.fmax(ca.floor(u) - 1, 0.0), c - 3)
        ws, dws = _weights1(u - j0 - 1)
        i0 = select(k, offs[:-1]) + j0
        top = g.q0 + (nq - 1) * g.hq
        uq = (ca.fmin(ca.fmax(q, g.q0), top) - g.q0) / g.hq
        jq = ca.fmin(ca.fmax(ca.floor(uq) - 1, 0.0), nq - 4.0)
        wq, dwq = _weights1(uq - jq - 1)
        rows = []
        for a in range(4):
            ia = pymod(i0 + a, float(n))
            rows.append([self.F(ca.vertcat(ia, jq + b)) for b in range(4)])
        r = [_psum(row, wq) for row in rows]
        rd = [_psum(row, dwq) for row in rows]
        return _psum(r, ws), _psum(r, dws) / h, _psum(rd, ws) / g.hq


def planar_sample(fld, x, tag: str) -> SimpleNamespace:
    """``PlanarBandField._sample1`` at one point ``x`` (2,) SX."""
    crv = fld.curve
    if not isinstance(crv, ArcLineCurve):
        from vpf_sym.control._sx_ellipse import ellipse_sample

        return ellipse_sample(fld, x, tag)
    t1 = PlanarTables(fld.grid1, f"{tag}_v1n")
    t2 = PlanarTables(fld.grid2, f"{tag}_v2n")
    s, q, nx, ny, _ = _project1(crv, x[0], x[1])
    kap = _kappa1(crv, s)
    d = float(fld.delta)
    qc = ca.fmin(ca.fmax(q, 0.0), d)
    val, vs, vq = t1.eval1(s, qc)
    fac = (1.0 + kap * crv.q_ref) / (1.0 + kap * qc)
    gs = vs * fac
    gx, gy = vq * nx - gs * ny, vq * ny + gs * nx
    g = ca.sqrt(gx * gx + gy * gy)
    big = g > 1e-12
    gsafe = ca.if_else(big, g, 1.0)
    qnx = ca.if_else(big, -gx / gsafe, nx)
    qny = ca.if_else(big, -gy / gsafe, ny)
    ramp = clip(t2.eval1(s, q)[0], 0.0, 1.0)
    v2 = ca.if_else(q >= d, 0.0, ca.if_else(q <= float(fld.delta_d), 1.0, ramp))
    v2t = clip(2.0 * val / C_V1N, 0.0, 1.0)
    out = SimpleNamespace(q=q, Qn=ca.vertcat(qnx, qny), V2n=v2, V2t=v2t, Qt=None,
                          chi_T=ca.SX(0.0), eta=ca.SX(0.0))
    lac = fld.lac
    if lac is None:
        return out
    sig = _sigma1(fld, s, qc, tag)
    P = crv.period
    nchi = len(lac.chi_s)
    chi_tab = lookup1(f"{tag}_chi", lac.chi_s)
    u = s / P * nchi
    fu = ca.floor(u)
    i = pymod(fu, float(nchi))
    w = u - fu
    chi = (1.0 - w) * chi_tab(i) + w * chi_tab(pymod(i + 1, float(nchi)))
    out.Qt = ca.vertcat(-sig * qny, sig * qnx)
    out.chi_T, out.eta = chi, 1.0 - chi
    return out


def _sigma1(fld, s, q, tag: str):
    """``PlanarBandField._sigma1``: smoothed sub-domain sign of the 2-D LAC."""
    lac = fld.lac
    P = fld.curve.period
    ql = np.asarray(lac.q_levels, dtype=float)
    u = clip(q / float(ql[-1]), 0.0, 1.0) * (len(ql) - 1)
    j = ca.fmin(ca.floor(u), len(ql) - 2.0)
    w = u - j
    tr, tn = lookup1(f"{tag}_sr", lac.s_r), lookup1(f"{tag}_sn", lac.s_n)
    r0, r1, n0, n1 = tr(j), tr(j + 1), tn(j), tn(j + 1)
    r1 = r0 + (pymod(r1 - r0 + 0.5 * P, P) - 0.5 * P)
    n1 = n0 + (pymod(n1 - n0 + 0.5 * P, P) - 0.5 * P)
    sr = pymod((1 - w) * r0 + w * r1, P)
    sn = pymod((1 - w) * n0 + w * n1, P)
    a = pymod(s - sr, P)
    plus = a < pymod(sn - sr, P)
    c = pymod(s - sn, P)
    dmin = ca.fmin(ca.fmin(a, P - a), ca.fmin(c, P - c))
    t = ca.fmin(dmin / float(lac.width), 1.0)
    fade = t * t * t * (t * (6.0 * t - 15.0) + 10.0)
    return ca.if_else(plus, -fade, fade)


# ---- scipy RectBivariateSpline (for tables stored as splines) -----------------------------
def _basis(t: np.ndarray, k: int, x, tag: str):
    """Span ``l`` (``t[l] <= x < t[l+1]``, ``k <= l <= n - k - 2``) and the ``k + 1`` nonzero
    B-splines at ``x`` by FITPACK's ``fpbspl`` recursion (same operations)."""
    n = len(t)
    tab = lookup1(f"{tag}_knots", t)
    cnt = ca.SX(0.0)
    for tv in t[k + 1 : n - k - 1]:
        cnt = cnt + ca.if_else(tv <= x, 1.0, 0.0)
    l = k + cnt  # noqa: E741 - FITPACK's name
    h = [ca.SX(1.0)]
    for j in range(1, k + 1):
        hh = list(h)
        h = [ca.SX(0.0)] * (j + 1)
        for i in range(1, j + 1):
            tli, tlj = tab(l + i), tab(l + i - j)
            same = tli == tlj
            f = hh[i - 1] / ca.if_else(same, 1.0, tli - tlj)
            h[i - 1] = h[i - 1] + ca.if_else(same, 0.0, f * (tli - x))
            h[i] = ca.if_else(same, 0.0, f * (x - tlj))
    return l, h


def rect_spline(spl, x, y, tag: str):
    """Value of a scipy ``RectBivariateSpline`` at SX ``(x, y)`` (FITPACK ``fpbisp``: the point
    is clamped to the knot box; coefficients ``c`` are row-major over (x, y))."""
    tx, ty, c = (np.asarray(a, dtype=float) for a in spl.tck)
    kx, ky = (int(d) for d in spl.degrees)
    nx, ny = len(tx) - kx - 1, len(ty) - ky - 1
    coef = lookup2(f"{tag}_coef", c.reshape(nx, ny))
    xc = clip(x, float(tx[kx]), float(tx[nx]))
    yc = clip(y, float(ty[ky]), float(ty[ny]))
    lx, hx = _basis(tx, kx, xc, f"{tag}_x")
    ly, hy = _basis(ty, ky, yc, f"{tag}_y")
    out = ca.SX(0.0)
    for i in range(kx + 1):
        row = ca.SX(0.0)
        for j in range(ky + 1):
            row = row + coef(ca.vertcat(lx - kx + i, ly - ky + j)) * hy[j]
        out = out + row * hx[i]
    return out
