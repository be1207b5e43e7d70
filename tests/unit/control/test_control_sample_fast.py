"""The compiled one-point sample of the N-D orthant table fields (``_jit_orthant.sample1``)
against the Python path it replaces (``NdSpatialBandField._sample1``) and the batch path.

Fields: 5-D box and ellipsoid, 6-D box and ellipsoid on the production charts
(``_spatial_nd._chart_and_maps``, ``NQ`` / ``NQ2`` graded levels), tables filled from a
function of the chart coordinates and the level that no cubic reproduces, plus noise (``C`` / 1
on the first level, 0 on the last): every stencil choice, slot derivative and table entry
matters. The two paths read the same table, so where the values come from does not matter. Each
field with no LAC, a projected-goal LAC and a skew LAC. Points: random band points, points on
orthant folds (coordinates exactly on the centre planes, both signs), box corners (every
tangent coordinate on the arc piece, face ties), face-seam layers (the face blend of ``Q_n``:
points with one tangent coordinate at or near its chart end, others on the second piece, so
several faces blend), level ends (Gamma, Gamma_delta_d, Gamma_delta
exactly, beyond the band), box coordinates exactly on the break between the flat and the arc
piece, points in a face-seam layer and piece-break layers at once (boxes: one tangent
coordinate near its chart end, one or two others within the layer ``|z_j - hi_j| < PIECE |w|``
of their flat/arc break, either side: the piece blend of ``_orthant_chart.face_grad`` inside
the face blend; there the batch path is compared too), points within the fold layer of a
centre plane (``_orthant_blends.fold_weights``), points in a level-blend layer, a
face-seam layer and (boxes) a piece-break layer at once (``|us - l| < LAM`` of an interior level
node ``l`` where the level stencil switches: the level blend of ``_orthant_blends.level_blend``
in every face and piece contraction; the batch path is compared too), and points inside the
obstacle.
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.control import _orthant_blends as OB
from vpf_sym.control import _orthant_kernel as KN
from vpf_sym.control import _spatial_nd as S
from vpf_sym.control._ellipsoid import ellipsoid_nearest1
from vpf_sym.control.fields import C_V1N, NdLac
from vpf_sym.control.obstacles import Box, Ellipsoid

# Same formulas in the same order except the summation order of the tensor contraction
# (4^N <= 4096 products of table entries ~C with Lagrange weights <= ~1.3, derivative rows
# <= ~(nq - 1) / h ~ 30): a few 1e-16 relative to the sum of |terms|, which the noisy tables
# here make ~10^3 |grad V1n| at some fold points (2.2e-13 seen on Q_n, Q_t there; 3e-14 on
# smooth tables)
FAST_TOL = 5e-13
# The batch path (_interp: np.einsum per axis) is a separate implementation of the same
# interpolant: same bound with its own summation order.
BATCH_TOL = 1e-12
DELTA, INNER = 0.3, 0.12
FIELDS = {
    "box5": Box((-0.15,) * 5, (0.15, 0.2, 0.1, 0.15, 0.25), name="box5"),
    "ellipsoid5": Ellipsoid((0.1, 0.0, -0.1, 0.2, 0.0), (0.5, 0.4, 0.45, 0.35, 0.3), name="e5"),
    "box6": Box((0.8, -1.2, 0.8, -1.7, -1.7, -0.2), (1.2, -0.8, 1.2, -1.3, -1.3, 0.2),
                name="box6"),
    "ellipsoid6": Ellipsoid((0.0,) * 6, (0.5, 0.4, 0.45, 0.35, 0.3, 0.4), name="e6"),
}


def _table(ch, levels, top: float, rng) -> np.ndarray:
    """(N, nmax^(N-1), nq): ``top (1 - t) + 0.1 sin(pi t) sum_j p_j cos(3 u_j)`` at the chart
    nodes ``u`` of each face and level ``t = k / (nq - 1)``, plus 1 % noise on the interior
    levels (not a cubic in any coordinate: a wrong stencil or entry shows; ends exact, zero
    padding)."""
    n, nq = ch.dim, len(levels)
    nmax = int(ch.sizes.max())
    t = np.linspace(0.0, 1.0, nq)
    out = np.zeros((n, nmax ** (n - 1), nq))
    p = np.array([1.0, 2.0, -1.0, 0.5, 1.5, 0.7])
    for i in range(n):
        cols = [j for j in range(n) if j != i]
        blk = out[i].reshape((nmax,) * (n - 1) + (nq,))
        grids = np.meshgrid(*[ch.nodes(j) - ch.nodes(j)[0] for j in cols], indexing="ij")
        bump = sum(p[k] * np.cos(3.0 * g) for k, g in enumerate(grids))
        sub = tuple(slice(0, int(ch.sizes[j])) for j in cols)
        noise = 0.01 * top * rng.uniform(-1.0, 1.0, bump.shape + (nq,))
        noise[..., [0, -1]] = 0.0
        blk[sub] = top * (1.0 - t) + 0.1 * top * np.sin(np.pi * t) * bump[..., None] + noise
    return out


def _field(name: str) -> S.NdSpatialBandField:
    reg = FIELDS[name]
    rho = 0.1 * DELTA if isinstance(reg, Box) else 0.0
    ch, _, kappa = S._chart_and_maps(reg, DELTA, rho)
    kappa += S.GRADING * DELTA
    rng = np.random.default_rng(3)
    F1 = _table(ch, S._qlevels(S.NQ, 0.0, DELTA, kappa), C_V1N, rng)
    F2 = _table(ch, S._qlevels(S.NQ2, INNER, DELTA, kappa + INNER), 1.0, rng)
    return S.NdSpatialBandField(reg, DELTA, INNER, rho, ch, F1, F2, kappa, kappa + INNER,
                                None, None)


def _lac(fld, kind: str, rng) -> NdLac | None:
    if kind == "none":
        return None
    n, c = fld.dim, fld.chart.c
    d = rng.normal(size=(48, n))
    pts = c + d / np.linalg.norm(d, axis=1)[:, None] * 0.6
    labels = (rng.uniform(size=48) < 0.5).astype(float)
    if kind == "skew":
        a = rng.normal(size=(n, n))
        return NdLac(pts[0], None, "skew", pts, labels, 0.2, 0.05, skew=a - a.T)
    return NdLac(pts[0], None, "projected", pts, labels, 0.2, 0.05, g=d[0] / np.linalg.norm(d[0]))


def _levels(fld, qs: np.ndarray, rng) -> np.ndarray:
    """Points at band coordinates ``qs`` on random rays from the centre (bisection)."""
    c = fld.chart.c
    d = rng.normal(size=(len(qs), fld.dim))
    d /= np.linalg.norm(d, axis=1)[:, None]
    lo, hi = np.zeros(len(qs)), np.full(len(qs), 4.0)
    for _ in range(70):
        mid = 0.5 * (lo + hi)
        up = fld.region.signed_distance(c + mid[:, None] * d) - fld.rho > qs
        hi, lo = np.where(up, mid, hi), np.where(up, lo, mid)
    return c + (0.5 * (lo + hi))[:, None] * d


def _points(fld, rng) -> dict[str, np.ndarray]:
    n, c = fld.dim, fld.chart.c
    band = _levels(fld, rng.uniform(0.0, DELTA, 120), rng)
    folds = _levels(fld, rng.uniform(0.05, 0.95, 40) * DELTA, rng)
    for k, p in enumerate(folds):  # some coordinates exactly on the centre planes
        idx = rng.permutation(n)[: 1 + k % (n - 1)]
        p[idx] = c[idx]
    ends = _levels(fld, np.repeat([0.0, INNER, DELTA, 1.2 * DELTA], 10), rng)
    inside = _levels(fld, rng.uniform(-0.4, -0.01, 20) * DELTA, rng)
    pts = {"band": band, "folds": folds, "ends": ends, "inside": inside,
           "centre": c[None] + np.concatenate([1e-9 * np.eye(n), -1e-7 * np.eye(n)])}
    seams = []  # face-seam layers (face blend of Q_n): one tangent coordinate near / at b2
    ch = fld.chart
    for k in range(30):
        i = int(rng.integers(n))
        cols = [j for j in range(n) if j != i]
        u = np.array([rng.uniform(ch.breaks[j, 1], ch.breaks[j, 2]) for j in cols])
        t = k % (n - 1)
        u[t] = ch.breaks[cols[t], 2] * (1.0 - 0.1 * rng.uniform() * (k % 3 != 0))
        seams.append(ch.points(i, u[None], float(rng.uniform(0.02, 0.98)) * DELTA)[0])
    pts["seams"] = c + rng.choice([-1.0, 1.0], size=(30, n)) * (np.array(seams) - c)
    if fld.chart.kind == "box":  # corners: every tangent coordinate on the arc piece
        sgn = rng.choice([-1.0, 1.0], size=(30, n))
        r = fld.rho + rng.uniform(0.0, 1.1, 30)[:, None] * DELTA
        half = fld.chart.hi - c
        diag = (1.0 + 0.2 * rng.uniform(size=(30, n)) * (np.arange(30) % 2)[:, None])
        diag /= np.linalg.norm(diag, axis=1)[:, None]  # even rows: exact face ties
        pts["corners"] = c + sgn * (half + r * diag)
        brk = _levels(fld, rng.uniform(0.05, 0.95, 40) * DELTA, rng)
        for k, p in enumerate(brk):  # coordinates exactly on the flat/arc piece break
            idx = rng.permutation(n)[: 1 + k % 2]
            p[idx] = np.where(p[idx] > c[idx], fld.chart.hi[idx], fld.chart.lo[idx])
        pts["piece breaks"] = brk
        both = []  # face-seam layer + piece-break layers of one or two other tangent axes
        for k in range(24):
            i = int(rng.integers(n))
            cols = [j for j in range(n) if j != i]
            u = np.array([rng.uniform(ch.breaks[j, 0], ch.breaks[j, 2]) for j in cols])
            t, others = k % (n - 1), rng.permutation(n - 1)
            u[t] = ch.breaks[cols[t], 2] * (1.0 - 0.05 * rng.uniform())
            for r in [v for v in others if v != t][: 1 + k % 2]:  # |d_j| <= 0.8 PIECE rho
                u[r] = ch.breaks[cols[r], 1] + rng.uniform(-0.8, 0.8) * OB.PIECE * fld.rho
            both.append(ch.points(i, u[None], float(rng.uniform(0.02, 0.98)) * DELTA)[0])
        pts["both layers"] = c + rng.choice([-1.0, 1.0], size=(24, n)) * (np.array(both) - c)
    nq = fld.F1.shape[-1]
    sw = [lv for lv in range(1, nq - 1)
          if OB.level_start1(lv - 0.5, nq) != OB.level_start1(lv + 0.5, nq)]
    lev = []  # level-blend layer + face-seam layer (+ a piece-break layer, boxes)
    for k in range(24):
        i = int(rng.integers(n))
        cols = [j for j in range(n) if j != i]
        u = np.array([rng.uniform(ch.breaks[j, 0], ch.breaks[j, 2]) for j in cols])
        t = k % (n - 1)
        b = ch.breaks[cols[t]]
        u[t] = b[2] - 0.002 * rng.uniform() * (b[2] - b[1])
        if fld.chart.kind == "box":
            r = (t + 1 + k % (n - 2)) % (n - 1)
            u[r] = ch.breaks[cols[r], 1] + rng.uniform(-0.8, 0.8) * OB.PIECE * fld.rho
        us = sw[k % len(sw)] + rng.uniform(-0.9, 0.9) * OB.LAM
        q = fld.kappa1 * np.expm1(us / (nq - 1) * np.log1p(DELTA / fld.kappa1))
        lev.append(ch.points(i, u[None], float(q))[0])
    pts["level layers"] = c + rng.choice([-1.0, 1.0], size=(24, n)) * (np.array(lev) - c)
    fold = _levels(fld, rng.uniform(0.05, 0.95, 30) * DELTA, rng)  # fold layers: within FOLD
    for k, p in enumerate(fold):  # first-piece cells of a centre plane (one or two axes)
        for j in rng.permutation(n)[: 1 + k % 2]:
            h0 = (ch.breaks[j, 1] - ch.breaks[j, 0]) / ch.cells[j, 0]
            p[j] = c[j] + rng.choice([-1.0, 1.0]) * rng.uniform(0.0, OB.FOLD * h0)
    pts["fold layers"] = fold
    return pts


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


@pytest.fixture(scope="module", params=sorted(FIELDS))
def field(request):
    return _field(request.param)


@pytest.mark.parametrize("lac", ["none", "projected", "skew"])
def test_compiled_sample_equals_python_path(field, lac):
    rng = np.random.default_rng(11)
    fld = field.with_lac(_lac(field, lac, rng)) if lac != "none" else field
    names = ("q", "Qn", "V2n", "V2t", "Qt", "chi_T", "eta")
    c0 = fld.chart.c
    for kind, xs in _points(fld, rng).items():
        for x in xs:
            fast = KN.sample1_compiled(fld, x[None])
            assert fast is not None, "numba kernel unavailable"
            ref = fld._sample1(x[None])
            for nm, a, b in zip(names, fast, ref, strict=True):
                if b is None:
                    assert a is None, f"{nm} at {kind} {x}"
                    continue
                assert np.shape(a) == np.shape(b), f"{nm} shape at {kind}"
                err = _rel(a, b)
                assert err <= FAST_TOL, f"{nm} at {kind} point {x}: {a} vs {b} ({err:.2e})"
        if kind in ("both layers", "level layers"):  # the batch path's blends
            z = c0 + np.abs(xs - c0)
            w = fld.chart.weights(z)
            if fld.chart.kind == "box":
                a = OB.piece_weights(z, fld.chart.hi, w)
                assert np.all(np.any((a > 0) & (a < 1), axis=1)), "points off the piece layers"
            if kind == "level layers":
                assert np.all(OB.blend_weights(w, np.argmax(w, axis=1)).sum(axis=1) > 1.0)
                nq = fld.F1.shape[-1]
                q = fld.region.closest(xs)[0] - fld.rho
                us = S._qmap(q, 0.0, DELTA, fld.kappa1)[0] * (nq - 1)
                assert len(OB.level_blend(us, nq)[0]) == len(xs), "points off the level layers"
            batch = fld.sample(xs).Qn
            for x, b in zip(xs, batch, strict=True):
                assert _rel(b, fld._sample1(x[None]).Qn[0]) <= BATCH_TOL, f"batch at {x}"


def test_sample_uses_the_kernel_and_the_switch_restores_python(field, monkeypatch):
    """``sample`` of one point is the kernel's result; ``VPF_SYM_JIT=0`` gives the Python
    path bit for bit; the batch path agrees with both."""
    rng = np.random.default_rng(5)
    xs = _levels(field, rng.uniform(0.02, 0.98, 30) * DELTA, rng)
    fast = [field.sample(x[None]) for x in xs]
    for x, f in zip(xs, fast, strict=True):
        k = KN.sample1_compiled(field, x[None])
        assert np.array_equal(f.Qn, k.Qn) and np.array_equal(f.q, k.q)
    monkeypatch.setenv(KN.JIT_ENV, "0")
    assert KN.sample1_compiled(field, xs[:1]) is None
    for x, f in zip(xs, fast, strict=True):
        py, ref = field.sample(x[None]), field._sample1(x[None])
        assert np.array_equal(py.Qn, ref.Qn) and np.array_equal(py.V2n, ref.V2n)
        assert _rel(f.Qn, py.Qn) <= FAST_TOL
    batch = field.sample(xs)
    for k, f in enumerate(fast):
        for nm in ("q", "Qn", "V2n", "V2t"):
            assert _rel(getattr(f, nm)[0], getattr(batch, nm)[k]) <= BATCH_TOL, nm


@pytest.mark.parametrize("name", ["ellipsoid5", "ellipsoid6"])
def test_exact_centre_is_finite(name):
    """At an ellipsoid's exact centre the chart gradient underflows (the Python path divides
    by ``w_i^2 = 0``); the kernel returns ``Q_n = +-e_n`` of the nearest-point solve (the
    sign of the level slope of the table there), finite."""
    fld = _field(name)
    c = fld.chart.c
    with pytest.raises(ZeroDivisionError):
        fld._sample1(c[None])
    smp = KN.sample1_compiled(fld, c[None])
    q, e = ellipsoid_nearest1([0.0] * fld.dim, list(fld.region.semi_axes))
    assert np.all(np.isfinite(smp.Qn))
    assert abs(abs(float(smp.Qn[0] @ np.asarray(e))) - 1.0) <= FAST_TOL  # Q_n = +-e_n
    assert abs(smp.q[0] - q) <= FAST_TOL
