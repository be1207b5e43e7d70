"""3-D band fields of boxes and ellipsoids from boundary elements, tabulated (private).

Geometry: ``Gamma`` = the obstacle inflated by ``rho`` (``q_n = 0``: a rounded box, or the
ellipsoid itself), ``Gamma_delta_d``, ``Gamma_delta`` = its parallel surfaces. Every surface is
the level ``q_n = q`` of the exact signed distance, meshed on a cube-sphere chart: a point
``x`` has chart coordinates ``(f, a, b)`` from ``z = (x - c) / s`` (``s`` = half-extents of
``Gamma_delta/2``), face ``f`` = the axis and sign of the largest ``|z_i|``, ``(a, b)`` = the
other two ``z_j / |z_i|`` in ``[-1, 1]``; the chart is constant along rays from the centre
``c``, so ``X(f, a, b, q)`` = the point of that ray at level ``q`` (bisection: ``q_n`` grows
along rays from the centre of a convex body).

``V1n`` (``C`` on Gamma, 0 on Gamma_delta) and ``V2n`` (1 on Gamma_delta_d, 0 on Gamma_delta)
are solved by :mod:`vpf_sym.bem` on flat P0 triangle meshes (``bem.trimesh``) of these levels
and tabulated at ``X(f, a_i, b_j, q_k)``; the fields are ``F(f, a(x), b(x), q_n(x))`` with
tensor 4-point Lagrange interpolation per face (stencils inside the face; the shared edge
nodes make it continuous across faces). Dirichlet data sit on the grid levels ``q = 0``,
``delta``, so the boundary values are exact and, ``F`` being constant along them,
``grad V1n = F_q e_n`` there: ``Q_n = e_n`` on Gamma and Gamma_delta (Hopf) to rounding.
Inside, ``grad V1n = F_q e_n + F_a grad a + F_b grad b`` (chart gradients analytic).

N >= 4 boxes/ellipsoids keep the distance-based :class:`~vpf_sym.control.fields.OffsetBandField`
(an N-D surface mesh is not built: a 4-D boundary of comparable resolution would need ~1e5
patches and a dense solve the machine cannot do).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from vpf_sym import bem
from vpf_sym.control._grid import _weights
from vpf_sym.control.fields import C_V1N, BandField, FieldSample, NdLac, _kernel_chi, projected_goal
from vpf_sym.control.obstacles import Region

CELLS = 8  # mesh cells per cube face edge (12 CELLS^2 triangles per surface)
NA = 13  # table nodes per face edge
NQ = 9  # table levels across the band (V1n); V2n: NQ2 levels over [delta_d, delta]
NQ2 = 7
SOLVES = [0]  # BEM solves done here (cache tests)

_FACES = [(0, 1, 2), (1, 2, 0), (2, 0, 1)]  # (normal axis i, chart axes j, k)


def _chart(x: np.ndarray, c: np.ndarray, s: np.ndarray):
    """Face index (m,) in 0..5, chart coordinates ``a, b`` (m,), and their gradients (m, 3)."""
    z = (x - c) / s
    i = np.argmax(np.abs(z), axis=1)
    sg = np.sign(z[np.arange(len(z)), i])
    j, k = (i + 1) % 3, (i + 2) % 3
    r = np.arange(len(z))
    zi, zj, zk = z[r, i], z[r, j], z[r, k]
    zi = np.where(np.abs(zi) > 1e-300, zi, 1.0)  # the centre itself (deep inside A): any face
    sg = np.where(sg == 0, 1.0, sg)
    a, b = zj / zi * sg, zk / zi * sg  # = z_j / |z_i|
    face = 2 * i + (sg < 0)
    # grad a = (e_j / |z_i| - z_j sg e_i / z_i^2) / s (chain rule through z)
    ga, gb = np.zeros_like(x), np.zeros_like(x)
    azi = np.abs(zi)
    ga[r, j] = 1.0 / azi
    ga[r, i] = -zj * sg / zi**2
    gb[r, k] = 1.0 / azi
    gb[r, i] = -zk * sg / zi**2
    return face, a, b, ga / s, gb / s


def _cube_points(face: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Points ``z`` on the unit cube for chart coordinates of one face (m, 3)."""
    i, j, k = _FACES[face // 2]
    sg = -1.0 if face % 2 else 1.0
    z = np.zeros((len(a), 3))
    z[:, i], z[:, j], z[:, k] = sg, a, b
    return z


def _level_points(region: Region, rho: float, c, s, z: np.ndarray, q: float) -> np.ndarray:
    """Points ``c + t s z`` with ``q_n = q`` (bisection in ``t``; 60 halvings)."""
    d = s * z
    lo = np.zeros(len(z))
    hi = np.full(len(z), 1.0)
    while True:  # grow until every ray is beyond the level
        out = region.signed_distance(c + hi[:, None] * d) - rho
        if np.all(out > q):
            break
        hi = np.where(out > q, hi, 2.0 * hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        above = region.signed_distance(c + mid[:, None] * d) - rho > q
        hi, lo = np.where(above, mid, hi), np.where(above, lo, mid)
    return c + (0.5 * (lo + hi))[:, None] * d


def _mesh(region, rho, c, s, q: float, cells: int):
    """Closed triangle mesh (vertices, faces) of the level ``q_n = q`` on the chart."""
    keys: dict = {}
    verts: list = []
    tris: list = []
    t = np.linspace(-1.0, 1.0, cells + 1)
    for f in range(6):
        A, B = np.meshgrid(t, t, indexing="ij")
        z = _cube_points(f, A.ravel(), B.ravel())
        flat = np.empty(len(z), dtype=int)
        for n, p in enumerate(z):
            key = tuple(np.round(p * cells).astype(int))
            if key not in keys:
                keys[key] = len(verts)
                verts.append(p)
            flat[n] = keys[key]
        idx = flat.reshape(cells + 1, cells + 1)
        for u in range(cells):
            for w in range(cells):
                v00, v10, v01, v11 = idx[u, w], idx[u + 1, w], idx[u, w + 1], idx[u + 1, w + 1]
                tris += [(v00, v10, v11), (v00, v11, v01)]
    Z = np.array(verts)
    V = _level_points(region, rho, c, s, Z, q)
    F = np.array(tris)
    # orient counter-clockwise seen from outside (the centre is inside a convex level)
    nrm = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    flip = np.sum(nrm * (V[F].mean(axis=1) - c), axis=1) < 0
    F[flip] = F[flip][:, [0, 2, 1]]
    return V, F


def _solve(region, rho, c, s, q_in: float, q_out: float, v_in: float):
    SOLVES[0] += 1
    hole = bem.trimesh(*_mesh(region, rho, c, s, q_in, CELLS))
    outer = bem.trimesh(*_mesh(region, rho, c, s, q_out, CELLS))
    return bem.solve(bem.Domain(outer=outer, holes=[hole]),
                     dirichlet={"outer": 0.0, "holes": v_in})


def _table(sol, region, rho, c, s, q_levels, v_first: float) -> np.ndarray:
    """``F`` (6, NA, NA, len(q_levels)): the BEM solution at ``X(f, a_i, b_j, q_k)``; the end
    levels get the Dirichlet values exactly."""
    t = np.linspace(-1.0, 1.0, NA)
    A, B = np.meshgrid(t, t, indexing="ij")
    nq = len(q_levels)
    out = np.empty((6, NA, NA, nq))
    out[..., 0], out[..., -1] = v_first, 0.0
    pts = []
    for f in range(6):
        z = _cube_points(f, A.ravel(), B.ravel())
        for q in q_levels[1:-1]:
            pts.append(_level_points(region, rho, c, s, z, float(q)))
    # table nodes are strictly inside the band: the unchecked representation formula is exact
    vals = sol.represent(np.concatenate(pts), gradient=False)[0]
    out[..., 1:-1] = vals.reshape(6, nq - 2, NA, NA).transpose(0, 2, 3, 1)
    return out


def _interp(F: np.ndarray, face, a, b, q, q0: float, hq: float):
    """Value and derivatives ``d/da, d/db, d/dq`` (m,) of the per-face tensor interpolant."""
    na, nq = F.shape[1], F.shape[3]
    h = 2.0 / (na - 1)

    def stencil(u, n):
        j0 = np.clip(np.floor(u).astype(int) - 1, 0, n - 4)
        w, dw = _weights(u - j0 - 1)
        return j0[:, None] + np.arange(4)[None], w, dw

    ia, wa, dwa = stencil((np.clip(a, -1, 1) + 1) / h, na)
    ib, wb, dwb = stencil((np.clip(b, -1, 1) + 1) / h, na)
    iq, wq, dwq = stencil((np.clip(q, q0, q0 + (nq - 1) * hq) - q0) / hq, nq)
    blk = F[face[:, None, None, None], ia[:, :, None, None], ib[:, None, :, None],
            iq[:, None, None, :]]  # (m, 4, 4, 4)
    val = np.einsum("mabc,ma,mb,mc->m", blk, wa, wb, wq)
    da = np.einsum("mabc,ma,mb,mc->m", blk, dwa, wb, wq) / h
    db = np.einsum("mabc,ma,mb,mc->m", blk, wa, dwb, wq) / h
    dq = np.einsum("mabc,ma,mb,mc->m", blk, wa, wb, dwq) / hq
    return val, da, db, dq


@dataclass(frozen=True)
class SpatialBandField(BandField):
    """BEM band field of a 3-D box or ellipsoid; see the module docstring."""

    region: Region
    delta: float
    delta_d: float
    rho: float
    center: np.ndarray
    scale: np.ndarray
    F1: np.ndarray  # (6, NA, NA, NQ) V1n on q in [0, delta]
    F2: np.ndarray  # (6, NA, NA, NQ2) V2n on q in [delta_d, delta]
    sol_v1n: bem.Solution
    lac: NdLac | None = None
    diagnostics: dict = field(default_factory=dict)
    key: tuple = ()

    @property
    def dim(self) -> int:  # type: ignore[override]
        return 3

    def with_lac(self, lac: NdLac) -> SpatialBandField:
        return replace(self, lac=lac)

    def _eval(self, x):
        d, _, e = self.region.closest(x)
        q = d - self.rho
        face, a, b, ga, gb = _chart(x, self.center, self.scale)
        qc = np.clip(q, 0.0, self.delta)
        v1, da, db, dq = _interp(self.F1, face, a, b, qc, 0.0, self.delta / (NQ - 1))
        grad = dq[:, None] * e + da[:, None] * ga + db[:, None] * gb
        return q, e, face, a, b, v1, grad

    def V1n(self, x) -> np.ndarray:
        return self._eval(self._pts(x))[5]

    def grad_V1n(self, x) -> np.ndarray:
        return self._eval(self._pts(x))[6]

    def sample(self, x) -> FieldSample:
        x = self._pts(x)
        q, e, face, a, b, v1, grad = self._eval(x)
        g = np.linalg.norm(grad, axis=1)
        Qn = np.where((g > 1e-12)[:, None], -grad / np.maximum(g, 1e-300)[:, None], e)
        hq2 = (self.delta - self.delta_d) / (NQ2 - 1)
        v2 = _interp(self.F2, face, a, b, np.clip(q, self.delta_d, self.delta), self.delta_d,
                     hq2)[0]
        v2 = np.where(q <= self.delta_d, 1.0, np.where(q >= self.delta, 0.0,
                                                       np.clip(v2, 0.0, 1.0)))
        v2t = np.clip(2.0 * v1 / C_V1N, 0.0, 1.0)
        m = len(x)
        if self.lac is None:
            return FieldSample(q, Qn, v2, v2t, None, np.zeros(m), np.zeros(m))
        lac = self.lac
        if lac.construction == "skew" and lac.skew is not None:
            wq = Qn @ lac.skew.T
            qt = wq / np.sqrt(np.sum(wq**2, axis=1, keepdims=True) + lac.eps**2)
        else:
            g = lac.g if lac.g is not None else np.zeros(3)
            qt = projected_goal(Qn, g, lac.eps)  # exactly orthogonal to Q_n
        chi = _kernel_chi(lac, x - np.maximum(q, 0.0)[:, None] * e)  # foot point on Gamma
        return FieldSample(q, Qn, v2, v2t, qt, chi, 1.0 - chi)


def build_spatial_field(region: Region, delta: float, delta_d: float, rho: float,
                        key: tuple = ()) -> SpatialBandField:
    """Solve ``V1n`` and ``V2n`` by BEM on the level meshes and tabulate them (two solves)."""
    lo, hi = region.bbox() if hasattr(region, "bbox") else _bbox(region)
    c = 0.5 * (lo + hi)
    s = 0.5 * (hi - lo) + rho + 0.5 * delta
    sol1 = _solve(region, rho, c, s, 0.0, delta, C_V1N)
    sol2 = _solve(region, rho, c, s, delta_d, delta, 1.0)
    F1 = _table(sol1, region, rho, c, s, np.linspace(0.0, delta, NQ), C_V1N)
    F2 = _table(sol2, region, rho, c, s, np.linspace(delta_d, delta, NQ2), 1.0)
    diag = {"triangles": 2 * 12 * CELLS**2, "grid": (6, NA, NA, NQ), "bem_solves": 2}
    return SpatialBandField(region, delta, delta_d, rho, c, s, F1, F2, sol1, diagnostics=diag,
                            key=key)


def _bbox(region) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(region, "lower"):
        return np.asarray(region.lower, float), np.asarray(region.upper, float)
    c = np.asarray(region.center, float)
    a = np.asarray(region.semi_axes, float)
    return c - a, c + a
