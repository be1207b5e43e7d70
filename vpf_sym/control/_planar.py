"""2-D band fields from boundary elements, tabulated in normal coordinates (private).

``V1n`` (C on Gamma, 0 on Gamma_delta) and ``V2n`` (1 on Gamma_delta_d, 0 on Gamma_delta) are
solved with :mod:`vpf_sym.bem` (flat P0 panels on polygons sampling the curves: panel length
``delta / PANELS_PER_BAND``, arcs by <= 5 degrees) and tabulated at ``X(s_i, q_j)`` on a grid
in normal coordinates, so the band is a periodic rectangle and the Dirichlet data sit exactly
on grid lines. ``grad V1n = V_q n + V_s |grad s| t`` from the interpolant; on Gamma and Gamma_delta
``V_s = 0`` exactly, so ``Q_n = e_n`` there (Hopf) holds to rounding.

LAC (MATH.md §7, 2-D): flow lines ``rho_r``, ``rho_n`` of ``+Q_n`` from ``xi_r``, ``xi_n`` cut
the band into ``Omega_+`` (parameter from ``rho_r`` to ``rho_n``) and ``Omega_-``. The mixed
problem (``V1t = 0`` on ``rho_r``, ``C`` on ``rho_n``, ``dV/dnu = 0`` on Gamma, Gamma_delta)
is solved by BEM on both. MATH.md proves ``V1t = a W + b`` (W the harmonic conjugate of V1n),
i.e. ``Q_t = sigma R90 Q_n`` exactly; the control uses that form with the sign ``sigma`` of
each sub-domain (smoothed within ``w`` of the cuts), and the BEM solution checks it: the
measured ``max |Q_n . Q_t|`` and the orientation agreement are kept in ``diagnostics``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from vpf_sym import bem
from vpf_sym.control import _smooth
from vpf_sym.control._curve2d import ArcLineCurve, Curve
from vpf_sym.control._grid import PeriodicGrid, PiecewiseGrid
from vpf_sym.control.fields import C_V1N, BandField, FieldSample
from vpf_sym.control.obstacles import Region
from vpf_sym.exceptions import GeometryError

NQ = 17  # grid lines across the band for V1n
NQ2 = 9  # grid lines across the ramp zone for V2n
PANELS_PER_BAND = 16  # BEM panel length = delta / PANELS_PER_BAND (slab: Q_n within 1.2e-3 of 48)
SOLVES = [0]  # number of BEM solves done here (tests of the per-obstacle cache)


def _solve(domain, dirichlet, neumann=None):
    SOLVES[0] += 1
    return bem.solve(domain, dirichlet=dirichlet, neumann=neumann)


def _annulus(outer: np.ndarray, inner: np.ndarray, v_out: float, v_in: float):
    """Dirichlet problem between two counter-clockwise loops."""
    dom = bem.Domain(outer=bem.polygon(outer), holes=[bem.polygon(inner)])
    return _solve(dom, {"outer": v_out, "holes": v_in})


@dataclass(frozen=True)
class PlanarLac:
    """Cut lines and the smoothed partition of a 2-D LAC."""

    s_r: np.ndarray  # (NQ,) parameter of rho_r at the grid levels q_j
    s_n: np.ndarray  # (NQ,) parameter of rho_n
    q_levels: np.ndarray  # (NQ,)
    width: float  # smoothing width of the sign near the cuts [parameter units]
    chi_s: np.ndarray  # (k,) chi_T at the parameters chi_grid
    chi_grid: np.ndarray  # (k,)
    xi_r: np.ndarray
    xi_n: np.ndarray
    flow_r: np.ndarray  # points of rho_r (p, 2)
    flow_n: np.ndarray


@dataclass(frozen=True)
class PlanarBandField(BandField):
    """BEM band field of a 2-D obstacle; see the module docstring."""

    region: Region
    curve: Curve
    delta: float
    delta_d: float
    rho: float
    grid1: PeriodicGrid | PiecewiseGrid  # V1n on q in [0, delta]
    grid2: PeriodicGrid | PiecewiseGrid  # V2n on q in [delta_d, delta]
    sol_v1n: bem.Solution
    lac: PlanarLac | None = None
    diagnostics: dict = field(default_factory=dict)
    key: tuple = ()

    @property
    def dim(self) -> int:  # type: ignore[override]
        return 2

    def _v1(self, x):
        s, q, n = self.curve.project_full(x)
        qc = np.clip(q, 0.0, self.delta)
        val, vs, vq = self.grid1(s, qc)
        t = np.empty_like(n)
        t[:, 0], t[:, 1] = -n[:, 1], n[:, 0]
        grad = vq[0][:, None] * n + (vs[0] * self.curve.metric(s, qc))[:, None] * t
        return s, q, qc, val[0], grad, n

    def V1n(self, x) -> np.ndarray:
        return self._v1(self._pts(x))[3]

    def grad_V1n(self, x) -> np.ndarray:
        return self._v1(self._pts(x))[4]

    def _sample1(self, x0: float, x1: float) -> FieldSample:
        """Single-point fast path (line-arc curves): scalar projection and grid lookup."""
        crv = self.curve
        s, q, nx, ny, _ = crv.project1(x0, x1)  # type: ignore[union-attr]
        kap = crv.kappa1(s)  # type: ignore[union-attr]  # the grid's piece, not the nearest:
        # they differ where the two pieces tie at a break (the normal is the same there)
        d = self.delta
        qc = min(max(q, 0.0), d)
        val, vs, vq = self.grid1.eval1(s, qc)  # type: ignore[union-attr]
        fac = (1.0 + kap * crv.q_ref) / (1.0 + kap * qc)  # type: ignore[union-attr]
        gs = float(vs[0]) * fac
        gx, gy = float(vq[0]) * nx - gs * ny, float(vq[0]) * ny + gs * nx
        g = math.hypot(gx, gy)
        qnx, qny = (-gx / g, -gy / g) if g > 1e-12 else (nx, ny)
        if q >= d:
            v2 = 0.0
        elif q <= self.delta_d:
            v2 = 1.0
        else:
            v2 = min(max(float(self.grid2.eval1(s, q)[0][0]), 0.0), 1.0)  # type: ignore[union-attr]
        v1 = float(val[0])
        v2t = min(max(2.0 * v1 / C_V1N, 0.0), 1.0)
        Qn = np.array([[qnx, qny]])
        if self.lac is None:
            z = np.zeros(1)
            return FieldSample(np.array([q]), Qn, np.array([v2]), np.array([v2t]), None, z, z)
        lac = self.lac
        sig = self._sigma1(s, qc)
        P = crv.period
        nchi = len(lac.chi_s)
        u = s / P * nchi  # chi_grid is uniform on [0, P)
        i = int(u) % nchi
        w = u - int(u)
        chi = (1.0 - w) * float(lac.chi_s[i]) + w * float(lac.chi_s[(i + 1) % nchi])
        return FieldSample(np.array([q]), Qn, np.array([v2]), np.array([v2t]),
                           np.array([[-sig * qny, sig * qnx]]), np.array([chi]),
                           np.array([1.0 - chi]))

    def sample(self, x) -> FieldSample:
        if isinstance(self.grid1, PiecewiseGrid) and np.ndim(x) == 2 and len(x) == 1:
            return self._sample1(float(x[0][0]), float(x[0][1]))
        x = self._pts(x)
        s, q, qc, v1, grad, n = self._v1(x)
        g = np.linalg.norm(grad, axis=1)
        Qn = np.where((g > 1e-12)[:, None], -grad / np.maximum(g, 1e-300)[:, None], n)
        v2 = np.ones_like(q)
        ramp = q > self.delta_d
        if np.any(ramp):
            v2[ramp] = self.grid2(s[ramp], np.minimum(q[ramp], self.delta))[0][0]
        v2 = np.where(q >= self.delta, 0.0, np.clip(v2, 0.0, 1.0))
        v2t = np.clip(2.0 * v1 / C_V1N, 0.0, 1.0)
        m = len(x)
        if self.lac is None:
            return FieldSample(q, Qn, v2, v2t, None, np.zeros(m), np.zeros(m))
        sig = self._sigma(s, qc)
        Qt = sig[:, None] * np.stack([-Qn[:, 1], Qn[:, 0]], axis=1)
        lac = self.lac
        chi = np.interp(s, lac.chi_grid, lac.chi_s, period=self.curve.period)
        return FieldSample(q, Qn, v2, v2t, Qt, chi, 1.0 - chi)

    def _sigma1(self, s: float, q: float) -> float:
        """Scalar :meth:`_sigma` (uniform ``q_levels``)."""
        lac = self.lac
        assert lac is not None
        P = self.curve.period
        ql = lac.q_levels
        u = min(max(q / float(ql[-1]), 0.0), 1.0) * (len(ql) - 1)
        j = min(int(u), len(ql) - 2)
        w = u - j
        # cut parameters may wrap around the period between levels: interpolate unwrapped
        r0, r1 = float(lac.s_r[j]), float(lac.s_r[j + 1])
        n0, n1 = float(lac.s_n[j]), float(lac.s_n[j + 1])
        r1 = r0 + ((r1 - r0 + 0.5 * P) % P - 0.5 * P)
        n1 = n0 + ((n1 - n0 + 0.5 * P) % P - 0.5 * P)
        sr = ((1 - w) * r0 + w * r1) % P
        sn = ((1 - w) * n0 + w * n1) % P
        a = (s - sr) % P
        plus = a < (sn - sr) % P
        c = (s - sn) % P
        dmin = min(a, P - a, c, P - c)
        t = min(dmin / lac.width, 1.0)
        fade = t * t * t * (t * (6.0 * t - 15.0) + 10.0)
        return -fade if plus else fade

    def _sigma(self, s: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Smoothed sub-domain sign: -1 in Omega_+ (toward rho_r = decreasing s), +1 in
        Omega_-, fading to 0 within ``width`` of either cut."""
        lac = self.lac
        assert lac is not None
        P = self.curve.period
        sr = np.mod(np.interp(q, lac.q_levels, lac.s_r), P)
        sn = np.mod(np.interp(q, lac.q_levels, lac.s_n), P)
        a = np.mod(s - sr, P)
        b = np.mod(sn - sr, P)
        plus = a < b
        d_r = np.minimum(a, P - a)
        c = np.mod(s - sn, P)
        d_n = np.minimum(c, P - c)
        fade = _smooth.smoothstep(np.minimum(d_r, d_n) / lac.width)
        return np.where(plus, -1.0, 1.0) * fade

    def with_lac(self, xi_r, xi_n, chi_grid, chi_s, width=None,
                 check: bool = False) -> PlanarBandField:
        """Field with the 2-D LAC for cut points ``xi_r``, ``xi_n`` (on or near Gamma) and a
        partition ``chi_T`` sampled at parameters ``chi_grid``.

        The control uses the exact form ``Q_t = sigma R90 Q_n`` (MATH.md §7), so no mixed
        problem is needed to run it; with ``check=True`` the mixed problem for ``V1t`` is also
        solved by BEM on both sub-domains and the comparison is stored in ``diagnostics``
        (see :meth:`lac_check`; two more BEM solves, ~2 s for the paper's slab)."""
        xi_r = np.asarray(xi_r, dtype=float)
        xi_n = np.asarray(xi_n, dtype=float)
        q_levels = np.linspace(0.0, self.delta, NQ)
        flow_r, sr = self._flow_line(xi_r, q_levels)
        flow_n, sn = self._flow_line(xi_n, q_levels)
        w = 0.5 * self.delta if width is None else width
        lac = PlanarLac(sr, sn, q_levels, w, np.asarray(chi_s, float), np.asarray(chi_grid, float),
                        self.curve.point([sr[0]], [0.0])[0], self.curve.point([sn[0]], [0.0])[0],
                        flow_r, flow_n)
        out = replace(self, lac=lac)
        return out.lac_check() if check else out

    def lac_check(self) -> PlanarBandField:
        """This field with the mixed-BEM check of its LAC in ``diagnostics``: keys
        ``lac_orthogonality`` (max ``|Q_n . Q_t|`` of the BEM ``V1t``), ``lac_orientation``
        (min agreement with ``sigma R90 Q_n``, ~1) and ``lac_points``."""
        if self.lac is None:
            raise ValueError("no LAC configured for this field: call with_lac(...) first")
        diag = dict(self.diagnostics)
        diag.update(_check_lac(self))
        return replace(self, diagnostics=diag)

    def _flow_line(self, x0, q_levels) -> tuple[np.ndarray, np.ndarray]:
        """RK4 flow line of ``+Q_n`` from the foot of ``x0`` on Gamma to Gamma_delta."""
        s0, _ = self.curve.project(x0[None])
        x = self.curve.point(s0, [0.0])[0]
        h = self.delta / 64
        pts, qs, ss = [x.copy()], [0.0], [float(s0[0])]
        f = self.Qn
        for _ in range(4000):
            k1 = f(x)[0]
            k2 = f(x + 0.5 * h * k1)[0]
            k3 = f(x + 0.5 * h * k2)[0]
            k4 = f(x + h * k3)[0]
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            s, q = self.curve.project(x[None])
            pts.append(x.copy())
            qs.append(float(q[0]))
            ss.append(float(s[0]))
            if q[0] >= self.delta:
                break
        else:  # pragma: no cover - Q_n has no zeros in a doubly connected band
            raise GeometryError("flow line of Q_n did not reach Gamma_delta")
        sarr = np.unwrap(np.array(ss), period=self.curve.period)
        s_at = np.interp(q_levels, np.array(qs), sarr)
        pts[-1] = self.curve.point([s_at[-1]], [self.delta])[0]
        return np.array(pts), s_at  # unwrapped (continuous across the period)


def _check_lac(fld: PlanarBandField) -> dict:
    """Solve the mixed problem for V1t on Omega_+ and Omega_- and compare with sigma R90 Q_n.

    Returns diagnostics: ``lac_orthogonality`` = max |Q_n . Q_t| (both from BEM, at grid nodes at
    least two panel lengths from every boundary piece), ``lac_orientation`` = min of
    ``Q_t_bem . (sign R90 Q_n)`` (should be ~ 1), ``lac_points`` = number of nodes checked.
    """
    lac = fld.lac
    assert lac is not None
    crv = fld.curve
    P = crv.period
    d = fld.delta
    hp = d / PANELS_PER_BAND
    nodes_in = crv.parameter_nodes(0.0, hp)
    nodes_out = crv.parameter_nodes(d, hp)
    worst, orient, count = 0.0, np.inf, 0
    for sign, (sa, sb), (fa, fb) in (
        (-1.0, (lac.s_r, lac.s_n), (lac.flow_r, lac.flow_n)),
        (+1.0, (lac.s_n, lac.s_r), (lac.flow_n, lac.flow_r)),
    ):
        # loop with the domain on the left: Gamma_delta (s up), cut b down, Gamma (s down), cut a up
        top = _range(nodes_out, sa[-1], sb[-1], P)
        bot = _range(nodes_in, sa[0], sb[0], P)[::-1]
        p_top = crv.point(top, np.full(top.shape, d))
        p_down = fb[::-1][:-1]
        p_bot = crv.point(bot, np.zeros(bot.shape))
        p_up = fa[:-1]
        pieces = [p_top[:-1], p_down, p_bot[:-1], p_up]
        loop = np.concatenate(pieces)
        boundary = bem.polygon(loop)
        # panels on the cuts: midpoints on the flow-line polylines
        d_r = _dist_to_polyline(boundary.nodes, lac.flow_r, closed=False)
        d_n = _dist_to_polyline(boundary.nodes, lac.flow_n, closed=False)
        tol = 1e-9 * d
        mask = np.minimum(d_r, d_n) < tol
        value = np.where(d_n < tol, C_V1N, 0.0)

        def dirichlet_value(points, _nodes=boundary.nodes, _v=value):
            idx = np.argmin(np.sum((points[:, None] - _nodes[None]) ** 2, axis=2), axis=1)
            return _v[idx]

        sol = _solve(bem.Domain(outer=boundary), {"outer": (dirichlet_value, mask)},
                     {"outer": (0.0, ~mask)})
        # interior check points: grid nodes strictly inside this sub-domain
        sg = np.linspace(0.0, P, max(16, fld.grid1.F.shape[1] // 3), endpoint=False)
        qg = np.linspace(2 * hp, d - 2 * hp, 6)
        S2, Q2 = np.meshgrid(sg, qg, indexing="ij")
        S, Q = S2.ravel(), Q2.ravel()
        sig = fld._sigma(S, Q)
        keep = (np.sign(sig) == sign) & (np.abs(sig) >= 1.0)
        Xk = crv.point(S[keep], Q[keep])
        Xk = Xk[_dist_to_polyline(Xk, loop) > 2 * hp]
        if len(Xk) == 0:
            continue
        gt = sol.gradient(Xk)
        gn = fld.sol_v1n.gradient(Xk)
        qt = -gt / np.linalg.norm(gt, axis=1)[:, None]
        qn = -gn / np.linalg.norm(gn, axis=1)[:, None]
        worst = max(worst, float(np.max(np.abs(np.sum(qt * qn, axis=1)))))
        rot = sign * np.stack([-qn[:, 1], qn[:, 0]], axis=1)
        orient = min(orient, float(np.min(np.sum(qt * rot, axis=1))))
        count += len(Xk)
    return {"lac_orthogonality": worst, "lac_orientation": orient, "lac_points": count}


def _range(nodes: np.ndarray, a: float, b: float, P: float) -> np.ndarray:
    """Parameters from ``a`` to ``b`` (increasing, periodic) with the grid nodes in between."""
    b_ = a + np.mod(b - a, P)
    inner = np.mod(nodes - a, P) + a
    inner = np.sort(inner[(inner > a + 1e-9) & (inner < b_ - 1e-9)])
    return np.concatenate([[a], inner, [b_]])


def _dist_to_polyline(x: np.ndarray, loop: np.ndarray, closed: bool = True) -> np.ndarray:
    a, b = (loop, np.roll(loop, -1, axis=0)) if closed else (loop[:-1], loop[1:])
    ab = b - a
    t = np.clip(
        np.einsum("mnk,nk->mn", x[:, None] - a[None], ab) / np.maximum(np.sum(ab * ab, 1), 1e-300),
        0, 1,
    )
    p = a[None] + t[..., None] * ab[None]
    return np.min(np.linalg.norm(x[:, None] - p, axis=2), axis=1)


def build_planar_field(
    region: Region, curve: Curve, delta: float, delta_d: float, rho: float, key: tuple = ()
) -> PlanarBandField:
    """Solve ``V1n`` and ``V2n`` by BEM and tabulate them (two solves)."""
    hp = delta / PANELS_PER_BAND
    P = curve.period
    loops = {}
    for q in (0.0, delta_d, delta):
        nodes = curve.parameter_nodes(q, hp)
        loops[q] = curve.point(nodes, np.full(nodes.shape, q))
    inner, outer = loops[0.0], loops[delta]
    k_in, k_out = len(inner), len(outer)
    sol1 = _annulus(outer, inner, 0.0, C_V1N)
    sol2 = _annulus(outer, loops[delta_d], 0.0, 1.0)
    hq = delta / (NQ - 1)
    if isinstance(curve, ArcLineCurve):  # nodes on every piece break, >= 3 cells per piece
        br = curve.breaks
        cells = np.maximum(3, np.ceil(np.diff(br) / hq)).astype(int)
        sg = PiecewiseGrid.nodes(br, cells)
    else:
        ns = int(np.ceil(P / hq))
        sg = np.arange(ns) * (P / ns)
    ns = len(sg)
    q1 = np.linspace(0.0, delta, NQ)
    q2 = np.linspace(delta_d, delta, NQ2)
    F1 = np.empty((1, ns, NQ))
    F1[0, :, 0], F1[0, :, -1] = C_V1N, 0.0
    S, Q = np.meshgrid(sg, q1[1:-1], indexing="ij")
    # grid nodes strictly inside the band by construction: the unchecked representation
    # formula (no inside-domain test, no gradient) is exact here and ~5x cheaper
    F1[0, :, 1:-1] = sol1.represent(curve.point(S.ravel(), Q.ravel()), gradient=False)[0].reshape(
        S.shape)
    F2 = np.empty((1, ns, NQ2))
    F2[0, :, 0], F2[0, :, -1] = 1.0, 0.0
    S, Q = np.meshgrid(sg, q2[1:-1], indexing="ij")
    F2[0, :, 1:-1] = sol2.represent(curve.point(S.ravel(), Q.ravel()), gradient=False)[0].reshape(
        S.shape)
    diagnostics = {"panels": k_in + k_out, "grid": (ns, NQ), "bem_solves": 2}
    hq2 = (delta - delta_d) / (NQ2 - 1)
    g1: PeriodicGrid | PiecewiseGrid
    g2: PeriodicGrid | PiecewiseGrid
    if isinstance(curve, ArcLineCurve):
        g1 = PiecewiseGrid(F1, br, cells, 0.0, hq)
        g2 = PiecewiseGrid(F2, br, cells, delta_d, hq2)
    else:
        g1 = PeriodicGrid(F1, P / ns, 0.0, hq)
        g2 = PeriodicGrid(F2, P / ns, delta_d, hq2)
    return PlanarBandField(
        region, curve, delta, delta_d, rho, g1, g2, sol1, diagnostics=diagnostics, key=key,
    )
