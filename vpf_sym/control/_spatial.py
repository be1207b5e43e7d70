"""3-D band fields of boxes and ellipsoids from boundary elements, tabulated (private).

Geometry: ``Gamma`` = the obstacle inflated by ``rho`` (``q_n = 0``: a rounded box with
``rho = ROUNDING * delta``, the same surface as the distance-based field and the certifier, or
the ellipsoid itself), ``Gamma_delta_d`` and ``Gamma_delta`` = its parallel surfaces. Every
surface is a level ``q_n = q`` of the exact signed distance, meshed on a chart of
:mod:`~vpf_sym.control._band_chart` (boxes: exact normal coordinates whose pieces follow the
faces, rounded edges and corners, so the mesh is graded toward the edges by construction;
ellipsoids: rays from the centre).

``V1n`` (``C`` on Gamma, 0 on Gamma_delta, MATH.md (24)) and ``V2n`` (1 on Gamma_delta_d, 0 on
Gamma_delta, (25)) are solved by :mod:`vpf_sym.bem` on flat P0 triangle meshes (``bem.trimesh``)
and tabulated at the chart nodes ``X(f, u_a, u_b, q_k)``. The table is filled from one octant:
the obstacle is axis-aligned, the Dirichlet data are constants, so the exact fields are even
under the reflections about the centre, and the chart's node set is closed under them (8x
fewer representation-formula evaluations). The fields are ``F(f, u(x), s(q_n(x)))`` with
tensor 4-point Lagrange interpolation per face (stencils inside one chart piece; shared edge
nodes make it continuous across faces; C1 across piece breaks and switching nodes by the
blends below). The level coordinate is graded,
``s = ln(1 + q/kappa) / ln(1 + delta/kappa)`` with ``kappa`` = the smallest curvature radius of
Gamma (``rho`` for boxes) plus ``GRADING * delta``: across a rounded edge or corner the field
falls like ``ln r`` or ``1/r``, so levels crowd toward Gamma, but not so close that the P0
solution's near-boundary error decides the slope (uniform ``s = q/delta`` for ``kappa = inf``).
The meshes straddle the curved levels (vertex offset of
:func:`~vpf_sym.control._band_chart.level_mesh`), which cuts the BEM's geometric error 3-10x.
Dirichlet data sit on the grid levels ``q = 0``, ``delta``, so the boundary values are exact
and, ``F`` being constant along them, ``grad V1n = F_q e_n`` there: ``Q_n = e_n`` on Gamma and
Gamma_delta (Hopf) to rounding. Inside, ``grad V1n = F_q e_n + F_a grad u_a + F_b grad u_b``
(chart gradients analytic). The build refuses a table whose ``V1n`` does not decrease off Gamma
and onto Gamma_delta at every node (a mesh too coarse for the band would flip ``Q_n`` there).
One point, the control loop's case, takes a scalar path (same formulas, fewer NumPy calls).

Seams (issue #4, session 7). The tensor interpolant is C0 only, so ``grad V1n`` and ``Q_n``
jumped at the box chart's flat/arc piece breaks (default box table: median / 90 % / max 0.68
/ 4.2 / 5.9 deg), at the tangential nodes where the 4-point stencil start switches (0.16 /
0.68 / 0.96) and at the switching levels (0.0037 / 0.048 / 0.99); ellipsoid: 0.12 / 1.7 / 6.9
at the ray chart's breaks, 0.028 / 0.12 / 0.61 at switching nodes, 0.0005 / 0.004 / 0.06 at
levels; and at the face seams ``|w_i| = |w_j|`` (box edges, other coordinate anywhere: 0.58 /
1.65 / 2.5; corners, three faces: 1.4 / 1.6 / 1.9; ellipsoid rays 0.059 / 0.27 / 0.84 and
0.043 / 0.20 / 1.2; 300 seam points each). Three blends make ``Q_n`` continuous (jumps <=
3.3e-6 deg at a 1e-9 step, the rounding floor; face seams and corners <= 1.2e-6), the same
arithmetic in the batch path, the one-point path and the CasADi twin
(:mod:`~vpf_sym.control._sx_spatial`):

* piece breaks: in a layer ``|x_j - b| < PIECE (q_n + rho)`` the two pieces' slot terms,
  level slopes and normals, each on its chart continued past the break, are blended by a
  smoothstep (:mod:`~vpf_sym.control._band_seams`; boxes only: the ray chart of an ellipsoid
  is one smooth map). ``Q_n`` against the direct BEM at 600 layer points (0.15-0.85 delta),
  median / mean / max 0.240 / 0.515 / 3.99 -> 0.233 / 0.495 / 3.50 deg (``PIECE`` 0.1: the
  median gets worse, 0.192 -> 0.197 in its wider layer);
* switching nodes (tangential and levels): in a layer ``|loc - l| < SWITCH`` (node units,
  0.25) round a switching node ``l`` the slope weights are the smoothstep blend of both
  stencils' slopes on five nodes (:func:`~vpf_sym.control._grid.switch1`; the value weights
  stay the chosen stencil's). ``Q_n`` against the direct BEM in these layers: median 0.170 ->
  0.146 deg (levels), 0.161 -> 0.124 deg (tangential); the maxima stay within 1 %. The ray
  chart is one smooth map with the same node spacing on its three pieces (``Axis.smooth``),
  so its stencils now cross the breaks, which become ordinary switching nodes (ellipsoid
  ``Q_n`` against the BEM within 1.5 cells of a break: median 0.030 -> 0.023 deg);
* face seams: in a layer ``||v_i| - |v_j|| < W |v|`` (``v`` = ``w`` or the ray vector ``z``)
  the faces' gradients, each on its chart continued past the seam with its own piece blend,
  are blended by normalised smoothstep products, three faces at corners
  (:mod:`~vpf_sym.control._band_faces`; ``W`` = ``FACE`` 0.1 boxes, ``FACE_RAY`` 0.02
  ellipsoids). ``Q_n`` against the direct BEM at 500 layer points (0.15-0.85 delta), median /
  mean: box edges 0.262 / 0.319 -> 0.116 / 0.165 deg, corners 0.341 / 0.346 -> 0.122 / 0.127;
  ellipsoid edges 0.032 / 0.044 -> 0.029 / 0.040, corners 0.025 / 0.028 -> 0.023 / 0.025
  (ellipsoid ``W`` 0.05: corner median unchanged, 0.1: worse; box 0.2: only 56-68 % of the
  points closer).

Values ``V1n``, ``V2n`` stay the chosen faces', pieces' and stencils' (continuous already), so the
Dirichlet levels and ``Q_n = e_n`` there (the piece blend's normal correction fades out at
both end levels) are exact as before; outside all layers the one-point path is bit for bit
the unblended one. Cost (one point, default box, load ~2): median 33 -> 39 us over random band
points, 34 -> 65 us in piece-break layers; SX twin of the export test's box 6.1k -> 10.2k
instructions (C 0.58 -> 0.72 MB). The face blend (load ~3): random band points 42 -> 48 us
(box), 65 -> 66 us (ellipsoid); in face layers 43 -> 84 us at box edges, 43 -> 106 us at
corners, 66 -> 101 / 63 -> 116 us (ellipsoid); SX twin 10.2k -> 26.5k instructions (box; C
0.72 -> 1.14 MB, gcc -O2 5 -> 13 s), 15.1k -> 21.1k (ellipsoid; 0.70 -> 0.84 MB).

N >= 4 boxes and ellipsoids have their own tables, on a folded orthant chart with face and
piece-break blends (:mod:`~vpf_sym.control._spatial_nd`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from vpf_sym import bem
from vpf_sym.control._band_chart import (
    Axis,
    BoxChart,
    RayChart,
    level_mesh,
    stencil1,
    stencils,
)
from vpf_sym.control._band_faces import face_grad, face_grad1
from vpf_sym.control._band_seams import interp1, interp_st, piece_grad, piece_grad1
from vpf_sym.control._grid import _weights
from vpf_sym.control.fields import C_V1N, BandField, FieldSample, NdLac, _kernel_chi, projected_goal
from vpf_sym.control.obstacles import Box, Ellipsoid, Region
from vpf_sym.exceptions import BemError

MESH_H = 0.75  # BEM mesh: flat-piece cell size / delta (boxes)
MESH_ARC = 2  # BEM mesh: cells per rounded-edge piece (boxes)
TABLE_H = 0.35  # table: flat-piece node spacing / delta (boxes)
TABLE_ARC = 3  # table: cells per rounded-edge piece (boxes; >= 3 for a cubic stencil)
CELLS = 6  # ellipsoid BEM mesh: cells per cube-face edge (12 CELLS^2 triangles per surface)
NA = 13  # ellipsoid table: nodes per cube-face edge (3 pieces: NA - 1 divisible by 3)
NQ = 11  # table levels across the band (V1n); V2n: NQ2 levels over [delta_d, delta]
NQ2 = 7
GRADING = 0.25  # kappa = (smallest curvature radius of Gamma) + GRADING * delta (inf: uniform)


def _qmap(q, q0: float, q1: float, kappa: float):
    """Graded level coordinate ``s`` in [0, 1] of ``q`` in [q0, q1] and ``ds/dq``."""
    q = np.clip(q, q0, q1)
    if not np.isfinite(kappa):
        return (q - q0) / (q1 - q0), np.full(np.shape(q), 1.0 / (q1 - q0))
    lam = np.log1p((q1 - q0) / kappa)
    return np.log1p((q - q0) / kappa) / lam, 1.0 / ((kappa + q - q0) * lam)


def _qlevels(n: int, q0: float, q1: float, kappa: float) -> np.ndarray:
    """Levels ``q`` (n,) at uniform ``s`` (inverse of :func:`_qmap`)."""
    s = np.linspace(0.0, 1.0, n)
    if not np.isfinite(kappa):
        return q0 + s * (q1 - q0)
    return q0 + kappa * np.expm1(s * np.log1p((q1 - q0) / kappa))


def _solve(chart, axes: list[Axis], q_in: float, q_out: float, v_in: float):
    hole = bem.trimesh(*level_mesh(chart, axes, q_in))
    outer = bem.trimesh(*level_mesh(chart, axes, q_out))
    return bem.solve(bem.Domain(outer=outer, holes=[hole]),
                     dirichlet={"outer": 0.0, "holes": v_in})


def _table(sol, chart, axes: list[Axis], levels: np.ndarray, v_first: float) -> np.ndarray:
    """``F`` (6, n, n, len(levels)): the BEM solution at ``X(f, u_a, u_b, q_k)`` (zero padded
    where a face has fewer nodes); the end levels get the Dirichlet values exactly."""
    n = max(a.size for a in axes)
    nq = len(levels)
    out = np.zeros((6, n, n, nq))
    out[..., 0], out[..., -1] = v_first, 0.0
    pts, where = [], []
    for f in range(6):
        i = f // 2
        ua, ub = axes[(i + 1) % 3].nodes, axes[(i + 2) % 3].nodes
        A, B = np.meshgrid(ua, ub, indexing="ij")
        u = np.stack([A.ravel(), B.ravel()], axis=1)
        for kq in range(1, nq - 1):
            pts.append(chart.points(f, u, float(levels[kq])))
            where.append((f, len(ua), len(ub), kq))
    x = np.concatenate(pts)
    c = chart.center
    mirror = c + np.abs(x - c)  # the fields are even about the centre: one octant suffices
    scale = float(np.max(np.abs(mirror - c))) + 1e-300
    keys = np.round((mirror - c) / scale * 1e9).astype(np.int64)
    uniq, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    # table nodes are strictly inside the band: the unchecked representation formula is exact
    vals = sol.represent(mirror[first], gradient=False)[0][inv.ravel()]
    pos = 0
    for f, na, nb, kq in where:
        out[f, :na, :nb, kq] = vals[pos : pos + na * nb].reshape(na, nb)
        pos += na * nb
    return out


def _stencils(axes: list[Axis], face, u):
    """The chosen pieces' stencils of both chart slots of points on faces ``face`` (m,)."""
    i = face // 2
    return stencils(axes, (i + 1) % 3, u[:, 0]), stencils(axes, (i + 2) % 3, u[:, 1])


def _qmap1(q: float, q0: float, q1: float, kappa: float) -> tuple[float, float]:
    """Scalar :func:`_qmap`."""
    q = min(max(q, q0), q1)
    if not math.isfinite(kappa):
        return (q - q0) / (q1 - q0), 1.0 / (q1 - q0)
    lam = math.log1p((q1 - q0) / kappa)
    return math.log1p((q - q0) / kappa) / lam, 1.0 / ((kappa + q - q0) * lam)


_interp1 = interp1  # single-point _interp from the stencils of stencil1


@dataclass(frozen=True)
class SpatialBandField(BandField):
    """Harmonic BEM band field of a 3-D box or ellipsoid; see the module docstring.

    Attributes (beyond :class:`BandField`): ``chart`` and ``axes`` (table nodes per spatial
    axis), ``F1`` (6, n, n, NQ) ``V1n`` on ``[0, delta]``, ``F2`` (6, n, n, NQ2) ``V2n`` on
    ``[delta_d, delta]``, ``kappa1``/``kappa2`` the grading lengths of the level coordinate,
    ``sol_v1n`` the BEM solution of ``V1n`` (for checks).
    """

    region: Region
    delta: float
    delta_d: float
    rho: float
    chart: BoxChart | RayChart
    axes: list
    F1: np.ndarray
    F2: np.ndarray
    kappa1: float
    kappa2: float
    sol_v1n: bem.Solution
    lac: NdLac | None = None
    diagnostics: dict = field(default_factory=dict)
    key: tuple = ()

    @property
    def dim(self) -> int:  # type: ignore[override]
        return 3

    def __repr__(self) -> str:
        return (f"SpatialBandField({type(self.region).__name__} '{self.region.name}', "
                f"harmonic BEM, delta={self.delta:g}, rho={self.rho:g})")

    def with_lac(self, lac: NdLac) -> SpatialBandField:
        return replace(self, lac=lac)

    def _eval(self, x):
        d, _, e = self.region.closest(x)
        q = d - self.rho
        face, u, gu = self.chart.coords(x, q)
        s, ds_dq = _qmap(q, 0.0, self.delta, self.kappa1)
        sts = _stencils(self.axes, face, u)
        der = interp_st(self.F1, face, sts[0], sts[1], s)
        v1, da, db, ds = der
        grad = (ds * ds_dq)[:, None] * e + da[:, None] * gu[:, 0] + db[:, None] * gu[:, 1]
        ch = self.chart
        if isinstance(ch, BoxChart):  # piece-break layers (_band_seams)
            grad = piece_grad(self.F1, self.axes, ch.L, ch.lo, ch.hi, x, e, face, u, gu, sts,
                              s, ds_dq, der, grad)
        grad = face_grad(self, x, q, e, s, ds_dq, face, grad)  # face seams (_band_faces)
        return q, e, face, u, v1, grad, sts

    def V1n(self, x) -> np.ndarray:
        return self._eval(self._pts(x))[4]

    def grad_V1n(self, x) -> np.ndarray:
        return self._eval(self._pts(x))[5]

    def outside(self, x: np.ndarray) -> bool:
        """Cheap test for one point ``x`` (3,): certainly outside the closed band (boxes)."""
        if not isinstance(self.chart, BoxChart):
            return False
        lo, hi = self.chart.lo_list
        w2 = sum((v - min(max(v, a), b)) ** 2 for v, a, b in zip(x.tolist(), lo, hi, strict=True))
        return w2 >= (self.rho + self.delta) ** 2

    def _eval1(self, x: np.ndarray):
        """Single point (1, 3): the quantities of :meth:`_eval` with scalar arithmetic."""
        ch = self.chart
        xl = x[0].tolist()
        box = isinstance(ch, BoxChart)
        if box:
            dist, e, face, ua, ub, ga, gb = ch.coords1(xl)
            q = dist - self.rho
            if dist == 0:  # inside the box: q_n and e_n from the region
                d, _, en = self.region.closest(x)
                q, e = float(d[0]) - self.rho, en[0].tolist()
        else:  # ellipsoid (rho = 0): scalar nearest point and ray chart
            q, e, face, ua, ub, ga, gb = ch.coords1(xl)
            q -= self.rho
        i = face // 2
        sa = stencil1(self.axes[(i + 1) % 3], ua)
        sb = stencil1(self.axes[(i + 2) % 3], ub)
        s, ds_dq = _qmap1(q, 0.0, self.delta, self.kappa1)
        der = _interp1(self.F1, face, sa, sb, s)
        v1, da, db, ds = der
        k = ds * ds_dq
        grad = [k * e[t] + da * ga[t] + db * gb[t] for t in range(3)]
        if isinstance(ch, BoxChart):  # piece-break layers (_band_seams)
            lo, hi = ch.lo_list
            blended = piece_grad1(self.F1, self.axes, ch.L, lo, hi, xl, dist, e, face,
                                  (ua, ub), (sa, sb), (ga, gb), s, ds_dq, der)
            if blended is not None:
                grad = blended
        grad = face_grad1(self, xl, q, e, s, ds_dq, face, grad)  # face seams (_band_faces)
        return q, e, face, sa, sb, v1, grad

    def _sample1(self, x: np.ndarray) -> FieldSample:
        q, e, face, sa, sb, v1, grad = self._eval1(x)
        g = math.sqrt(grad[0] ** 2 + grad[1] ** 2 + grad[2] ** 2)
        qn = [-v / g for v in grad] if g > 1e-12 else e
        if q <= self.delta_d:
            v2 = 1.0
        elif q >= self.delta:
            v2 = 0.0
        else:
            s2 = _qmap1(q, self.delta_d, self.delta, self.kappa2)[0]
            v2 = min(max(_interp1(self.F2, face, sa, sb, s2, deriv=False)[0], 0.0), 1.0)
        v2t = min(max(2.0 * v1 / C_V1N, 0.0), 1.0)
        Qn = np.array([qn])
        qa, v2a, v2ta = np.array([q]), np.array([v2]), np.array([v2t])
        if self.lac is None:
            return FieldSample(qa, Qn, v2a, v2ta, None, np.zeros(1), np.zeros(1))
        return self._with_lac_terms(x, qa, Qn, v2a, v2ta, np.array([e]))

    def _with_lac_terms(self, x, q, Qn, v2, v2t, e) -> FieldSample:
        lac = self.lac
        assert lac is not None
        if lac.construction == "skew" and lac.skew is not None:
            wq = Qn @ lac.skew.T
            qt = wq / np.sqrt(np.sum(wq**2, axis=1, keepdims=True) + lac.eps**2)
        else:
            gdir = lac.g if lac.g is not None else np.zeros(3)
            qt = projected_goal(Qn, gdir, lac.eps)  # exactly orthogonal to Q_n
        chi = _kernel_chi(lac, x - np.maximum(q, 0.0)[:, None] * e)  # foot point on Gamma
        return FieldSample(q, Qn, v2, v2t, qt, chi, 1.0 - chi)

    def sample(self, x) -> FieldSample:
        x = self._pts(x)
        if len(x) == 1:
            return self._sample1(x)
        q, e, face, u, v1, grad, sts = self._eval(x)
        g = np.linalg.norm(grad, axis=1)
        Qn = np.where((g > 1e-12)[:, None], -grad / np.maximum(g, 1e-300)[:, None], e)
        s2 = _qmap(q, self.delta_d, self.delta, self.kappa2)[0]
        v2 = interp_st(self.F2, face, sts[0], sts[1], s2)[0]
        v2 = np.where(q <= self.delta_d, 1.0, np.where(q >= self.delta, 0.0,
                                                       np.clip(v2, 0.0, 1.0)))
        v2t = np.clip(2.0 * v1 / C_V1N, 0.0, 1.0)
        m = len(x)
        if self.lac is None:
            return FieldSample(q, Qn, v2, v2t, None, np.zeros(m), np.zeros(m))
        return self._with_lac_terms(x, q, Qn, v2, v2t, e)


def _gamma_slope(F: np.ndarray, axes: list[Axis]) -> float:
    """Largest ``dF/ds`` at ``s = 0`` and ``s = 1`` over the table's nodes. Must be < 0: then
    the table's ``Q_n = e_n`` on Gamma and Gamma_delta points out of the obstacle, not into it
    (a BEM mesh too coarse for the band can flip it near Gamma_delta, where its flat triangles
    cut inside the curved level)."""
    dw = _weights(np.array([-1.0, 2.0]))[1]  # d/du weights of the nodes -1..2 at -1 and 2
    worst = -np.inf
    for f in range(6):
        i = f // 2
        na, nb = axes[(i + 1) % 3].size, axes[(i + 2) % 3].size
        worst = max(worst, float(np.max(F[f, :na, :nb, :4] @ dw[0])),
                    float(np.max(F[f, :na, :nb, -4:] @ dw[1])))
    return worst * (F.shape[3] - 1)


def _chart_of(region: Region, delta: float, rho: float):
    """Chart, BEM-mesh axes, table axes and curvature radius ``kappa`` of Gamma."""
    if isinstance(region, Box):
        lo, hi = np.asarray(region.lower, float), np.asarray(region.upper, float)
        ch = BoxChart(lo, hi, rho, rho + 0.5 * delta)
        return (ch, ch.axes(MESH_H * delta, MESH_ARC), ch.axes(TABLE_H * delta, TABLE_ARC),
                rho)
    if isinstance(region, Ellipsoid):
        c, a = np.asarray(region.center, float), np.asarray(region.semi_axes, float)
        rc = RayChart(region, c, a + rho + 0.5 * delta)
        thirds = np.array([-1.0, -1.0 / 3.0, 1.0 / 3.0, 1.0])
        mesh = [Axis(thirds, np.full(3, max(1, CELLS // 3)))] * 3
        n3 = max(3, (NA - 1) // 3)
        table = [Axis(thirds, np.full(3, n3), smooth=True)] * 3  # rays: one smooth map
        kappa = float(np.min(a) ** 2 / np.max(a)) + rho  # smallest curvature radius of Gamma
        return rc, mesh, table, kappa
    raise TypeError(f"no 3-D BEM chart for {type(region).__name__}")  # pragma: no cover


def build_spatial_field(region: Region, delta: float, delta_d: float, rho: float,
                        key: tuple = ()) -> SpatialBandField:
    """Solve ``V1n`` and ``V2n`` by BEM on the level meshes and tabulate them (two solves).

    Args:
        region: a 3-D :class:`Box` or :class:`Ellipsoid` (axis-aligned).
        delta, delta_d: band and full-strength sub-band widths [field units].
        rho: inflation of the obstacle that defines Gamma (> 0 for boxes).
    """
    t0 = time.perf_counter()
    chart, mesh_axes, axes, kappa = _chart_of(region, delta, rho)
    kappa += GRADING * delta
    sol1 = _solve(chart, mesh_axes, 0.0, delta, C_V1N)
    sol2 = _solve(chart, mesh_axes, delta_d, delta, 1.0)
    t1 = time.perf_counter()
    kappa2 = kappa + delta_d
    F1 = _table(sol1, chart, axes, _qlevels(NQ, 0.0, delta, kappa), C_V1N)
    F2 = _table(sol2, chart, axes, _qlevels(NQ2, delta_d, delta, kappa2), 1.0)
    slope = _gamma_slope(F1, axes)
    if not slope < 0:
        raise BemError(
            f"obstacle '{region.name}': the BEM field V1n does not decrease across the band "
            f"everywhere (slope {slope:.3g} at the table's worst node: the mesh is too coarse "
            "for this band): widen the band, or set [steering] fields = \"distance\""
        )
    diag = {
        "fields": "harmonic (BEM, 3-D)",
        "unknowns": (sol1.diagnostics.unknowns, sol2.diagnostics.unknowns),
        "grid": tuple(F1.shape), "bem_solves": 2,
        "gamma_slope": slope, "solve_seconds": t1 - t0, "table_seconds": time.perf_counter() - t1,
    }
    return SpatialBandField(region, delta, delta_d, rho, chart, axes, F1, F2, kappa, kappa2,
                            sol1, diagnostics=diag, key=key)
