"""Harmonic band fields of N-D (N >= 4) axis-aligned boxes and ellipsoids, tabulated (private).

Geometry as in 3-D (:mod:`~vpf_sym.control._spatial`): ``Gamma`` = the level ``q_n = 0`` of
the exact signed distance (boxes inflated by ``rho``), ``Gamma_delta_d``, ``Gamma_delta`` its
parallel surfaces. Each level is a cube-facet patch boundary on an exact normal-coordinate map
of :mod:`vpf_sym.bem._levelmaps`; ``V1n`` (``C`` on Gamma, 0 on Gamma_delta) and ``V2n`` (1
on Gamma_delta_d, 0 on Gamma_delta) are solved by ``bem.solve`` (two solves).

Table. The obstacle is axis-aligned and the Dirichlet data constant, so the fields are even
under the ``2^N`` reflections about the centre ``c``: a point is folded to ``z = c + |x - c|``
and only the positive orthant is tabulated (``grad`` unfolds by ``sgn(x - c)``). Chart of the
orthant (N faces ``i``, N - 1 coordinates ``u_j``, ``j != i``, and the level ``q``):

* box: ``y = clip(z, lo, hi)``, ``w = z - y``, ``q = |w| - rho``, ``i = argmax w``,
  ``u_j = y_j + L atan2(w_j, w_i)`` (the N-D :class:`~vpf_sym.control._band_chart.BoxChart`);
  pieces per axis ``[c_j, hi_j]`` (flat) and ``[hi_j, hi_j + L pi/4]`` (arc).
* ellipsoid: ``v = (z - c)/S``, ``i = argmax v``, ``u_j = v_j / v_i`` in ``[0, 1]`` (rays from
  the centre), two pieces ``[0, 1/2], [1/2, 1]``; nodes at level ``q`` by bisection on rays.

``F(i, u, s(q))`` is the tensor 4-point Lagrange interpolant (stencils inside one piece) with
the graded level coordinate ``s`` of :func:`~vpf_sym.control._spatial._qmap`. The end levels
carry the Dirichlet values exactly, so ``F`` is constant on Gamma and Gamma_delta and
``grad V1n = F_s s'(q) e_n`` there: ``Q_n = e_n`` (Hopf) to rounding, which the PPC stopping
argument needs. Inside, ``grad V1n = F_s s' e_n + sum_j F_j grad u_j`` (analytic chart
gradients). Table size ``N * n^(N-1) * levels`` (n = nodes per orthant axis).

N = 5, 6. The tensor table would need ``N n^(N-1)`` BEM evaluations per level (84,035 at
N = 6, each a near-singular representation sum of ~20 ms there), so the tables are filled
from a sparse grid (``SPARSE[N]``, combination technique of :mod:`._sparse_table`) on the
same nodes: N = 5 level 4 (481 of 2401 nodes per face and level), N = 6 level 3 (311 of
16,807). The end levels stay exact, so ``Q_n = e_n`` on Gamma and Gamma_delta as at N = 4.
The combination technique can overshoot where the field depends on all axes at once (6-D
box corners: -0.04 C where the BEM gives +0.015 C); columns that break the maximum principle
(a non-negative step along ``q``, a value outside the end values) or Hopf's lemma (a
non-negative level-stencil slope at an end level) get the BEM values themselves
(:func:`._nd_table._repair`; ur5 6-D box: 216 of 100,842 V1n columns by the first two
rules). A table that passed the checks before is unchanged. ``build_nd_field`` then checks
the final table: every step along ``q`` and both end slopes negative (``Q_n = e_n`` on Gamma
and Gamma_delta; the end-slope check is new in session 4 and passes the N = 4, 5 builds of
the test suite).
Meshes (:mod:`._nd_mesh`): ellipsoids 2 cells per facet axis (160 / 384 patches per surface);
boxes N = 5: mirror solve (:mod:`vpf_sym.bem._mirror`, ``MIRROR_H[5] = 0.5``: 513 orthant
patches per surface for the benchmark box, patches across the edges). Until session 4 they had
3 cells per facet axis with the edges on cell boundaries (810 patches): that P0 solution
carried 0.8x the rigorous capacity lower bound (flux 1.35 C < 1.66 C, :mod:`._capacity`), so
its V1n was ~25 % weak across the band; the mirror solve gives 1.96-2.00 (P1 mirror: 2.06).
Every box build now checks the table's flux against those bounds (:func:`_check_capacity`).
6-D boxes (harmonic by default since session 7, ``_nd_mesh.MIRROR_DEFAULT[6]``, once Q_n was
continuous across the level nodes and centre planes too): mirror solve of :mod:`vpf_sym.bem._mirror`
(192 orthant patches per surface for the ur5 box, patches across the edges), uniform V1n
levels from 0.2 delta (``NQ_MIRROR``: the P0 near field is not trusted closer, the Gamma level
is the exact Dirichlet value), sparse level 4 (``SPARSE_MIRROR``), table values by the
compiled value-only mirror sums (:mod:`vpf_sym.bem._mirror_eval`, ~7x the generic path).
ur5 box (sides 0.4, band 0.3), session 5: 30,782 BEM points (552 V1n columns repaired),
163 s at load 2.2-4.6; worst step -1.5e-3 C, worst end slope -4.7e-4, flux 2.30 C in the
capacity bracket [2.04, 2.85] (the BEM solution's own flux there: 2.51 +- 0.02). Table vs
direct BEM at 0.15 <= q_n/delta <= 0.85: V1n mean 3.6e-3 C, max 2.6e-2 C, Q_n mean 3.0 deg,
max 11.7 deg (e_n: mean 15 deg); 0.05-0.15: V1n max 8.6e-2 C, Q_n mean 6.8, max 31 deg
(where the direct P0 evaluation is itself unreliable). ``Q_n = e_n`` on Gamma (1e-6 deg at
4000 random points); on Gamma_delta at 28 of 4000 points near corners with 4+ curved axes
``Q_n`` was ``-e_n`` (the tangential cubic weights mixing end slopes that differ 300x into a
positive one; V1n there is ~1e-4 C, a 6-D point-charge profile, and the tangential cubic dips
below 0, min -3.6e-4 C at 0.97 delta): the level-slope floor of :mod:`._slope_floor` (session
6) keeps ``Q_n . e_n > 0`` (0 of 20,000 points at each of q / delta = 1, 0.97, 0.9, 0.8, 0.6,
0.4); ``u_l`` vanishes on Gamma_delta (V2n = 0). History: session 4 (sparse level 3, the
generic evaluation at 36-100 ms per point, load 7-9): graded levels 687 s with ``Q_n = -e_n``
on Gamma (BEM V > C within 0.06 delta of Gamma), uniform levels 1351 s failing the end-slope
check (combination error), then with the end-slope repair rule (run in session 5): 666 s,
151,274 BEM points (46,080 columns repaired, 41,800 of them V2n), flux 2.62, Q_n max 26 deg:
hence level 4 and no V2n repair.
Accuracy against a direct evaluation of the same BEM solution at band points with
0.15 <= q_n/delta <= 0.85 (``benchmarks/bench_control.py --nd 5 6``):
5-D ellipsoid ``V1n`` mean 5.9e-4 C, max 2.6e-3 C, ``Q_n`` mean 0.4 deg, max 2.9 deg (the
distance field's ``e_n``: mean 2.3 deg); 5-D box (mirror solve, level 4, session 4) mean
6.4e-4 C, max 6.1e-3 C, ``Q_n`` mean 0.55 deg, max 6.2 deg (``e_n``: mean 13 deg; the aligned
mesh with the centred level stencil had max 41 deg); 6-D ellipsoid mean 2.4e-3 C, max
2.3e-2 C, ``Q_n`` mean 1.6 deg, max 11.9 deg (``e_n``: mean 2.5 deg; session 5); 6-D box
(ur5, mirror solve, level 4) mean 3.6e-3 C, max 2.6e-2 C, ``Q_n`` mean 3.0 deg, max 11.7 deg
(``e_n``: mean 15 deg). Closer to Gamma than
~0.15 delta the coarse patch BEM's own near-field evaluation is unreliable at these meshes
(the direct evaluation there is off by tens of degrees), so neither is checked there.
6-D closed loop (script, once): ur5 with an ellipsoid (semi-axes 0.3-0.35, band 0.3) in joint
space on the ur5-ball PD path: VPF reaches (error 1.9e-3 at 60 s, no penetration), SPF
stalls (error 1.52). ur5 box in joint space (``benchmarks/bench_control.py --nd6-loop``): VPF
reaches (error 1.6e-3, no penetration, 4 s); SPF stalls (error 1.49, clearance 0.27, no
penetration) on a chart-face seam, where the table's ``Q_n`` is not continuous (the faces'
tangential interpolants differ: jump median 3.3 deg, max 139 deg at 300 seam points; V1n is
continuous to 1e-14): at the default rtol 1e-8 DOP853 chatters there for > 15 min, at 1e-4
it ends in ~80 s (the distance field: 1 s). Those runs predate the face blend of the
gradient (session 5, issue #4, :mod:`._orthant_chart` docstring: a partition of unity over
the faces within ``w_k / w_max > 1 - BLEND``), which makes ``Q_n`` continuous across the face
seams, and the piece blend of session 6 (same docstring: the flat / arc pieces of each box
axis within ``|z_j - hi_j| < PIECE |w|``), which makes it continuous across the piece breaks
and the level-slope floor (:mod:`._slope_floor`). Re-run (session 6, load 1-3): VPF
reaches (error 1.55e-3, no penetration, clearance 0.309, 9-13 s); SPF stalls at rtol 1e-4
(error 1.49, clearance 0.272, no penetration, 144 s) but at the default rtol 1e-8 still runs
> 20 min: ``Q_n`` still jumped across the interior level nodes, where the level cubic's stencil
switches (median 0.56, 90 % 7.3, max 26 deg at 300 crossings), and across the centre planes of
the fold (median 3.1, max 17 deg). Session 7: both blended (:mod:`._orthant_blends`: ``LAM``,
``FOLD``; <= 1.7e-6 deg): at the default rtol 1e-8 SPF stalls (error 1.49, clearance 0.272, no
penetration, 6 s) and VPF reaches (error 1.48e-3, clearance 0.299, 14 s), load ~2 (with the
level blend alone SPF still ran > 25 min). Build times
(load 3-8 on 2 cores, compiled N-D BEM): 5-D ellipsoid ~0.5-2 min, 5-D box ~1-4 min
(mirror solve; 26 s for MIRROR_H[5] = 0.8), 6-D ellipsoid ~0.5-3 min (37 s at load ~1,
session 5), 6-D box ~2-3 min (114 s at load 1-2.7, 163 s at load 2.2-4.6).

The one-point Python path ``_sample1`` is :mod:`._nd_sample1` (a mixin of the field class), the
compiled one :mod:`._orthant_kernel`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from vpf_sym import bem
from vpf_sym.bem._mirror import MirrorSolution
from vpf_sym.control._capacity import box_capacity_bounds, box_level_flux
from vpf_sym.control._grid import _weights1
from vpf_sym.control._nd_mesh import (  # noqa: F401 (re-exported for bands.py and tests)
    MAX_PATCHES,
    MIRROR_MAX_PATCHES,
    box_surface,
    ellipsoid_surface,
    mirrored,
    patch_count,
    solve_band,
    within_budget,
)
from vpf_sym.control._nd_sample1 import _NdSample1Mixin
from vpf_sym.control._nd_table import _repair, _table  # noqa: F401 (tests use S._table)
from vpf_sym.control._orthant_blends import blend_weights, piece_weights
from vpf_sym.control._orthant_chart import OrthantChart, _interp, face_grad
from vpf_sym.control._orthant_kernel import sample1_compiled
from vpf_sym.control._spatial import GRADING, _qlevels, _qmap
from vpf_sym.control.fields import C_V1N, BandField, FieldSample, NdLac
from vpf_sym.control.obstacles import Box, Ellipsoid, Region
from vpf_sym.exceptions import BemError

MAX_DIM = 6  # largest N validated (tests); beyond, bands.py keeps the distance fallback
SPARSE = {4: None, 5: 4, 6: 3}  # table fill: None = every node, L = sparse grid of total
# level L (_sparse_table); N = 5: 481 of 2401 nodes per face and level, N = 6: 311 of 16807
SPARSE_MIRROR = {6: 4}  # 6-D boxes: level 4 (1031 of 16807 nodes): at level 3 the combination
# broke the decrease / Hopf rules at 4242 V1n columns (17,000 repair evaluations) and its
# flux was 2.62 C against 2.30 C at level 4 (552 columns repaired), ur5 box, session 5
TABLE_FLAT = 3  # table: cells on the flat half-axis (boxes) / per ray piece (ellipsoids)
TABLE_ARC = 3  # table: cells on the arc piece (boxes); >= 3 for a cubic stencil
NQ = 7  # table levels across [0, delta] (V1n), graded toward Gamma (_qlevels)
NQ_MIRROR = 6  # 6-D boxes: uniform V1n levels, the first interior one at 0.2 delta: the P0
# near field of Gamma's patches (diameter ~0.8 delta, adaptive depth 2 at N = 6: pieces of
# diam / 4 ~ 0.2 delta) is unreliable closer (ur5 box, face centre: V = 1.12 C at 0.02 delta,
# 1.00 C at 0.06 delta, ~0.1 C too high at the graded 0.088 delta, which gave a positive end
# slope, Q_n = -e_n on Gamma); the end level keeps the exact Dirichlet value
CAP_SAMPLES = 2000  # build check (boxes): area-uniform mid-level points for the flux of V1n
CAP_SLACK = 3e-2  # its relative allowance for the table's gradient error (~1e-2, tests)
NQ2 = 5  # table levels across [delta_d, delta] (V2n)


@dataclass(frozen=True)
class NdSpatialBandField(_NdSample1Mixin, BandField):
    """Harmonic BEM band field of an N-D box or ellipsoid (N >= 4); see the module docstring.

    Attributes (beyond :class:`BandField`): ``chart``; ``F1`` (N, n^(N-1), NQ) ``V1n`` on
    ``[0, delta]``, ``F2`` (N, n^(N-1), NQ2) ``V2n`` on ``[delta_d, delta]``;
    ``kappa1``/``kappa2`` grading lengths; ``sol_v1n``, ``sol_v2n`` the BEM solutions.
    """

    region: Region
    delta: float
    delta_d: float
    rho: float
    chart: OrthantChart
    F1: np.ndarray
    F2: np.ndarray
    kappa1: float
    kappa2: float
    sol_v1n: bem.Solution | MirrorSolution
    sol_v2n: bem.Solution | MirrorSolution
    lac: NdLac | None = None
    diagnostics: dict = field(default_factory=dict)
    key: tuple = ()

    @property
    def dim(self) -> int:  # type: ignore[override]
        return self.region.dim

    def __repr__(self) -> str:
        return (f"NdSpatialBandField({type(self.region).__name__} '{self.region.name}', "
                f"{self.dim}-D harmonic BEM, delta={self.delta:g}, rho={self.rho:g})")

    def with_lac(self, lac: NdLac) -> NdSpatialBandField:
        return replace(self, lac=lac)

    def _eval(self, x: np.ndarray):
        d, _, e = self.region.closest(x)
        q = d - self.rho
        c = self.chart.c
        sg = np.where(x >= c, 1.0, -1.0)
        z = c + np.abs(x - c)
        s, ds_dq = _qmap(q, 0.0, self.delta, self.kappa1)
        wz = self.chart.weights(z)
        # piece breaks: per slot, a blend of the two pieces' terms (_orthant_blends docstring)
        pw = piece_weights(z, self.chart.hi, wz) if self.chart.kind == "box" else None
        face, v1, u, cols, grad = face_grad(self.F1, self.chart, z, None, s, ds_dq, e, sg, pw)
        # face seams: partition of unity over the faces (_orthant_blends docstring)
        a = blend_weights(wz, face)
        if np.any(a.sum(axis=1) > 1.0):
            tot, asum = np.zeros_like(grad), np.zeros(len(x))
            for k in range(self.dim):
                on = np.flatnonzero(a[:, k] > 0)
                if len(on) == 0:
                    continue
                gk = grad[on]
                other = on[face[on] != k]
                if len(other):
                    gk[face[on] != k] = face_grad(
                        self.F1, self.chart, z[other], np.full(len(other), k), s[other],
                        ds_dq[other], e[other], sg[other],
                        None if pw is None else pw[other])[4]
                tot[on] += a[on, k][:, None] * gk
                asum[on] += a[on, k]
            blend = asum > 1.0
            grad = np.where(blend[:, None], tot / asum[:, None], grad)
        return q, e, face, u, cols, v1, grad

    def V1n(self, x) -> np.ndarray:
        return self._eval(self._pts(x))[5]

    def grad_V1n(self, x) -> np.ndarray:
        return self._eval(self._pts(x))[6]

    def outside(self, x: np.ndarray) -> bool:
        """Cheap test for one point ``x`` (N,): certainly outside the closed band (boxes)."""
        if self.chart.kind != "box":
            return False
        lo, hi = self.chart.lo.tolist(), self.chart.hi.tolist()
        w2 = sum((v - min(max(v, a), b)) ** 2 for v, a, b in zip(x.tolist(), lo, hi, strict=True))
        return w2 >= (self.rho + self.delta) ** 2

    def sample(self, x) -> FieldSample:
        x = self._pts(x)
        if len(x) == 1:  # compiled kernel (_jit_orthant) when available, else Python
            fast = sample1_compiled(self, x)
            return fast if fast is not None else self._sample1(x)
        q, e, face, u, cols, v1, grad = self._eval(x)
        g = np.linalg.norm(grad, axis=1)
        Qn = np.where((g > 1e-12)[:, None], -grad / np.maximum(g, 1e-300)[:, None], e)
        s2 = _qmap(q, self.delta_d, self.delta, self.kappa2)[0]
        v2 = _interp(self.F2, self.chart, face, u, cols, s2, deriv=False)[0]
        v2 = np.where(q <= self.delta_d, 1.0, np.where(q >= self.delta, 0.0,
                                                       np.clip(v2, 0.0, 1.0)))
        v2t = np.clip(2.0 * v1 / C_V1N, 0.0, 1.0)
        qt, chi, eta = self._lac_eval(x, Qn, q)
        return FieldSample(q, Qn, v2, v2t, qt, chi, eta)


def _chart_and_maps(region: Region, delta: float, rho: float):
    """Orthant chart, level-surface factory ``surf(q) -> Boundary`` and curvature radius."""
    n = region.dim
    if isinstance(region, Box):
        lo, hi = np.asarray(region.lower, float), np.asarray(region.upper, float)
        c = 0.5 * (lo + hi)
        L = rho + 0.5 * delta
        a = L * np.pi / 4
        breaks = np.stack([c, hi, hi + a], axis=1)
        ch = OrthantChart("box", c, lo, hi, rho, L, np.ones(n), region, breaks,
                          np.tile([TABLE_FLAT, TABLE_ARC], (n, 1)))

        def surf(q: float):
            return box_surface(lo, hi, rho + q, delta, rho)
        return ch, surf, rho
    if isinstance(region, Ellipsoid):
        c, ax = np.asarray(region.center, float), np.asarray(region.semi_axes, float)
        breaks = np.tile([0.0, 0.5, 1.0], (n, 1))
        ch = OrthantChart("ray", c, c - ax, c + ax, 0.0, 1.0, ax + rho + 0.5 * delta, region,
                          breaks, np.tile([TABLE_FLAT, TABLE_FLAT], (n, 1)))

        def surf(q: float):
            return ellipsoid_surface(c, ax, q)
        return ch, surf, float(np.min(ax) ** 2 / np.max(ax))
    raise TypeError(f"no N-D BEM chart for {type(region).__name__}")  # pragma: no cover


def build_nd_field(region: Region, delta: float, delta_d: float, rho: float,
                   key: tuple = ()) -> NdSpatialBandField:
    """Solve ``V1n``, ``V2n`` by BEM on the level surfaces and tabulate them (two solves).

    Args:
        region: an N-D (N >= 4) :class:`Box` or :class:`Ellipsoid` (axis-aligned).
        delta, delta_d: band and full-strength sub-band widths [field units].
        rho: inflation of the obstacle that defines Gamma (> 0 for boxes).

    Raises:
        BemError: the tabulated ``V1n`` does not decrease off Gamma at some node, or (boxes)
            its flux leaves the rigorous capacity bounds (:func:`_check_capacity`).
    """
    t0 = time.perf_counter()
    ch, surf, kappa = _chart_and_maps(region, delta, rho)
    kappa += GRADING * delta
    g0, gdd, gd = surf(0.0), surf(delta_d), surf(delta)
    sol1 = solve_band(region, g0, gd, C_V1N)
    sol2 = solve_band(region, gdd, gd, 1.0)
    t1 = time.perf_counter()
    nq = NQ
    if mirrored(region) and region.dim == 6:  # uniform levels, the first at delta / (NQ_MIRROR - 1)
        kappa, nq = math.inf, NQ_MIRROR
    kappa2 = kappa + delta_d
    sparse, stats = SPARSE.get(region.dim), {"bem_points": 0}
    if mirrored(region) and region.dim in SPARSE_MIRROR:
        sparse = SPARSE_MIRROR[region.dim]
    F1 = _table(sol1, ch, _qlevels(nq, 0.0, delta, kappa), C_V1N, sparse, stats)
    # V2n is not repaired: it sets only the magnitude (sampled clipped to [0, 1]), never the
    # direction, and no check reads it; at 6-D box corners it is ~1e-4 near Gamma_delta, below
    # the combination's error, so the rules would replace ~40 % of its columns (ur5 box:
    # 41,800 columns, 125,000 BEM points, 4/5 of the build)
    F2 = _table(sol2, ch, _qlevels(NQ2, delta_d, delta, kappa2), 1.0, sparse, stats,
                repair=False)
    steps = np.diff(F1, axis=-1)
    live = np.any(F1[..., 1:-1] != 0, axis=-1)  # padded entries are all zero
    worst = float(np.max(steps[live])) if np.any(live) else -1.0
    # dV1n/ds of the level stencils at Gamma and Gamma_delta: Q_n = e_n there needs < 0
    ends = np.maximum(F1[..., :4] @ np.array(_weights1(-1.0)[1]),
                      F1[..., -4:] @ np.array(_weights1(2.0)[1]))
    worst_end = float(np.max(ends[live])) if np.any(live) else -1.0
    if not (worst < 0 and worst_end < 0):
        what = f"step {worst:.3g}" if not worst < 0 else f"end slope {worst_end:.3g}"
        raise BemError(
            f"obstacle '{region.name}': the N-D BEM field V1n does not decrease across the "
            f"band at every table node ({what}): widen the band, or set [steering] "
            "fields = \"distance\"")
    diag = {
        "fields": f"harmonic (BEM, {region.dim}-D)",
        "unknowns": (sol1.diagnostics.unknowns, sol2.diagnostics.unknowns),
        "table": tuple(F1.shape), "table_values": int(F1.size + F2.size), "bem_solves": 2,
        "sparse_level": sparse, "bem_points": stats["bem_points"],
        "repaired_columns": stats.get("repaired", 0),
        "worst_step": worst, "worst_end_slope": worst_end, "solve_seconds": t1 - t0,
        "table_seconds": time.perf_counter() - t1,
    }
    field = NdSpatialBandField(region, delta, delta_d, rho, ch, F1, F2, kappa, kappa2, sol1,
                               sol2, diagnostics=diag, key=key)
    if isinstance(region, Box):
        diag["capacity"] = _check_capacity(field)
    return field


def _check_capacity(field: NdSpatialBandField) -> tuple[float, float, float]:
    """Gauss: the flux of the table's ``grad V1n`` through the mid level must be ``C cap``,
    inside the rigorous capacity bounds of the box band (:mod:`._capacity`). A weak or unstable
    BEM solution fails it (the aligned 5-D P0 mesh carried 0.8x the lower bound).

    Returns:
        ``(flux / C, lower bound, upper bound)``.
    Raises:
        BemError: the flux is outside the bounds by more than ``CAP_SLACK`` and 4 standard
            errors of its Monte Carlo estimate.
    """
    reg = field.region
    assert isinstance(reg, Box)
    lo_b, up_b = box_capacity_bounds(reg.lower, reg.upper, field.rho, field.delta)
    flux, se = box_level_flux(field.grad_V1n, reg.lower, reg.upper, field.rho,
                              0.5 * field.delta, CAP_SAMPLES, np.random.default_rng(0))
    flux, se = flux / C_V1N, se / C_V1N
    slack = 4.0 * se + CAP_SLACK * flux
    if not lo_b - slack < flux < up_b + slack:
        raise BemError(
            f"obstacle '{reg.name}': the N-D BEM field V1n carries the flux {flux:.4g} C, outside "
            f"the rigorous capacity bounds [{lo_b:.4g}, {up_b:.4g}] C (a BEM discretisation "
            "failure): set [steering] fields = \"distance\"")
    return flux, lo_b, up_b
