"""``Q_n . e_n > 0`` near Gamma_delta of the N-D orthant table fields (issue #4).

``Q_n``'s normal component is ``-F_s s' / |grad|`` with ``F_s`` the interpolant's level slope;
the tangential cubic weights' negative lobes mix very unequal node slopes into a positive
``F_s`` (6-D ur5 box: ``Q_n`` pointed inward at 256 of 20,000 points on Gamma_delta). Each
face's and piece's level slope is now floored by a nonnegative-weight reference
(:mod:`vpf_sym.control._slope_floor`). Checked on 5-D and 6-D boxes and a 5-D ellipsoid on the
production charts (``_spatial_nd._chart_and_maps``) with a table whose every column decreases
(``C (1 - t) (a + (1 - a) (1 - t)^2)``, exact in the level cubic) but whose node end slopes
``-C a`` spread over three decades (log-uniform ``a``, as at the ur5 box's corners):

* the raw cubic (the old code: the floor replaced by the identity) has ``Q_n . e_n <= 0`` at
  many points near Gamma_delta; with the floor, none, in all three numeric paths (batch,
  ``_sample1``, compiled kernel) and the SX twin;
* on a smooth table (tangential variation 20 %, linear in the level) the floor never acts:
  the gradient is the raw one bit for bit;
* the floor function: bit for bit above 3/4 of the reference, at most ``-FLOOR |r|`` below,
  moves the slope by no more than ``|F_s - r|``, C1 (one-sided difference quotients agree);
* ``Q_n`` is continuous across level nodes and slot nodes where the floor acts.
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.control import _orthant_chart as O
from vpf_sym.control import _orthant_kernel as KN
from vpf_sym.control import _slope_floor as F
from vpf_sym.control import _spatial_nd as S
from vpf_sym.control.fields import C_V1N
from vpf_sym.control.obstacles import Box, Ellipsoid

DELTA, INNER = 0.3, 0.12
# Same formulas in the same order, summation order aside (test_control_sample_fast): 5e-13.
PATH_TOL = 5e-13
# The raw cubic must point inward at >= this many of the sampled points (the test can fail).
OLD_BAD_MIN = 10
# Step across a node: the floored gradient is Lipschitz (cubic stencils, the C1 max, chart
# gradients ~1 / delta), so one-sided values 1e-9 apart differ by ~1e-6 relative; a wrong
# stencil switch of the reference would jump by ~|F_s - r| / |grad| ~ 1e-1.
NODE_H = 1e-9
NODE_TOL_DEG = 1e-3
# C1 max: difference quotients with step 1e-7 of a C1 piecewise quadratic (curvature
# 1 / (2 eps), eps >= 0.05 here) differ from the derivative by <= 1e-7 / eps ~ 2e-6.
DIFF_TOL = 1e-5
FIELDS = {
    "box5": Box((-0.15,) * 5, (0.15, 0.2, 0.1, 0.15, 0.25), name="box5"),
    "box6": Box((-0.2,) * 6, (0.2, 0.2, 0.15, 0.2, 0.2, 0.25), name="box6"),
    "ellipsoid5": Ellipsoid((0.1, 0.0, -0.1, 0.2, 0.0), (0.5, 0.4, 0.45, 0.35, 0.3), name="e5"),
}


def _columns(ch, nq: int, top: float, a_of) -> np.ndarray:
    """(N, nmax^(N-1), nq): ``top (1 - t) (a + (1 - a) (1 - t)^2)`` at the chart nodes, ``a``
    from ``a_of(face, node grids)`` (zero padding)."""
    n = ch.dim
    nmax = int(ch.sizes.max())
    t = np.linspace(0.0, 1.0, nq)
    out = np.zeros((n, nmax ** (n - 1), nq))
    for i in range(n):
        cols = [j for j in range(n) if j != i]
        blk = out[i].reshape((nmax,) * (n - 1) + (nq,))
        grids = np.meshgrid(*[ch.nodes(j) for j in cols], indexing="ij")
        a = a_of(i, grids)[..., None]
        sub = tuple(slice(0, int(ch.sizes[j])) for j in cols)
        blk[sub] = top * (1.0 - t) * (a + (1.0 - a) * (1.0 - t) ** 2)
    return out


def _build(name: str, smooth: bool = False) -> S.NdSpatialBandField:
    reg = FIELDS[name]
    rho = 0.1 * DELTA if isinstance(reg, Box) else 0.0
    ch, _, kappa = S._chart_and_maps(reg, DELTA, rho)
    nq = S.NQ
    if reg.dim == 6:  # the 6-D mirror boxes' uniform levels
        kappa, nq = np.inf, S.NQ_MIRROR
    else:
        kappa += S.GRADING * DELTA
    rng = np.random.default_rng(17)
    if smooth:  # linear in the level, 20 % tangential variation
        p = rng.uniform(-1.0, 1.0, reg.dim)

        def a_of(i, grids):
            return 1.0 + 0.2 * sum(p[k] * np.cos(3.0 * g) for k, g in enumerate(grids)) / reg.dim
    else:
        def a_of(i, grids):
            return 10.0 ** rng.uniform(-3.0, 0.0, grids[0].shape)
    F1 = _columns(ch, nq, C_V1N, a_of)
    F2 = _columns(ch, S.NQ2, 1.0, lambda i, g: np.ones(g[0].shape))
    return S.NdSpatialBandField(reg, DELTA, INNER, rho, ch, F1, F2, kappa,
                                kappa + INNER if np.isfinite(kappa) else np.inf, None, None)


@pytest.fixture(scope="module", params=sorted(FIELDS))
def field(request) -> S.NdSpatialBandField:
    return _build(request.param)


def _near_end(fld, m: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """``m`` points at q / delta in {1, 0.97, 0.9, 0.8} (boxes: corner-heavy directions, as
    the ur5 measurement; ellipsoids: on Gamma_delta, the ray chart's tangential terms are not
    orthogonal to ``e_n`` and this table's tangential slopes are huge inside the band) and
    their outward normals ``e_n``."""
    ch, n = fld.chart, fld.dim
    levels = [1.0, 0.97, 0.9, 0.8] if ch.kind == "box" else [1.0]
    q = rng.choice(levels, m) * DELTA
    if ch.kind == "box":
        wdir = np.abs(rng.normal(size=(m, n))) * (rng.random((m, n)) < 0.7)
        wdir[wdir.sum(axis=1) == 0, 0] = 1.0
        wdir /= np.linalg.norm(wdir, axis=1)[:, None]
        y = np.where(wdir > 0, ch.hi, ch.c + rng.uniform(0, 1, (m, n)) * (ch.hi - ch.c))
        x = y + (fld.rho + q)[:, None] * wdir
    else:
        d = rng.normal(size=(m, n))
        d /= np.linalg.norm(d, axis=1)[:, None]
        lo, hi = np.zeros(m), np.full(m, 4.0)
        for _ in range(70):
            mid = 0.5 * (lo + hi)
            up = fld.region.signed_distance(ch.c + mid[:, None] * d) > q
            hi, lo = np.where(up, mid, hi), np.where(up, lo, mid)
        x = ch.c + (0.5 * (lo + hi))[:, None] * d
    x = np.where(rng.random((m, n)) < 0.5, 2 * ch.c - x, x)
    return x, fld.region.closest(x)[2]


def _dot(fld, x, e) -> np.ndarray:
    return np.sum(fld.sample(x).Qn * e, axis=1)


def test_floor_keeps_qn_outward_where_the_raw_cubic_turns_inward(field, monkeypatch):
    rng = np.random.default_rng(3)
    x, e = _near_end(field, 1500, rng)
    new = _dot(field, x, e)
    with monkeypatch.context() as mp:  # the old code: no floor
        mp.setattr(O, "floor_slope", lambda ds, ref: ds)
        old = _dot(field, x, e)
    assert np.sum(old <= 0) >= OLD_BAD_MIN, f"table too mild: {np.sum(old <= 0)} inward"
    assert np.all(new > 0), f"{np.sum(new <= 0)} inward, min {new.min():.3g}"
    # the single-point paths at the points the old code got wrong, and some others
    pick = np.concatenate([np.flatnonzero(old <= 0)[:40], np.arange(20)])
    for p, en in zip(x[pick], e[pick], strict=True):
        ref = field._sample1(p[None]).Qn
        fast = KN.sample1_compiled(field, p[None])
        assert fast is not None, "numba kernel unavailable"
        assert float(ref[0] @ en) > 0
        assert np.max(np.abs(fast.Qn - ref)) <= PATH_TOL, f"kernel vs Python at {p}"
        assert np.max(np.abs(field.sample(p[None]).Qn - ref)) <= PATH_TOL


def test_floor_is_inactive_on_a_smooth_table(monkeypatch):
    fld = _build("box5", smooth=True)
    rng = np.random.default_rng(4)
    x, _ = _near_end(fld, 600, rng)
    x = np.concatenate([x, fld.chart.c + (x - fld.chart.c) * rng.uniform(0.9, 1.0, (600, 1))])
    new = fld.grad_V1n(x)
    with monkeypatch.context() as mp:
        mp.setattr(O, "floor_slope", lambda ds, ref: ds)
        old = fld.grad_V1n(x)
    assert np.array_equal(new, old)


def test_floor_function_bounds_and_c1():
    rng = np.random.default_rng(5)
    ref = -10.0 ** rng.uniform(-4, 1, 20000)
    ds = ref * rng.uniform(-2.0, 3.0, 20000)
    out = F.floor_slope(ds, ref)
    keep = -ds >= (1.0 + F.FLOOR_EPS) * F.FLOOR * np.abs(ref)
    assert np.array_equal(out[keep], ds[keep])
    assert np.all(out <= -F.FLOOR * np.abs(ref) * (1 - 1e-15))
    assert np.all(np.abs(out - ds) <= np.abs(ds - ref) * (1 + 1e-12))
    assert all(F.floor_slope1(a, b) == o for a, b, o in zip(ds[:300], ref[:300], out[:300],
                                                            strict=True))
    # C1 across both ends of the quadratic blend (ref = -1: c = FLOOR, eps = FLOOR_EPS FLOOR)
    c, eps, h = F.FLOOR, F.FLOOR_EPS * F.FLOOR, 1e-7
    for a in (c - eps, c + eps, c):
        left = (F.floor_slope1(-a, -1.0) - F.floor_slope1(-(a - h), -1.0)) / h
        right = (F.floor_slope1(-(a + h), -1.0) - F.floor_slope1(-a, -1.0)) / h
        assert abs(left - right) <= DIFF_TOL, f"kink at a = {a}: {left} vs {right}"


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.sum(a * b, axis=1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


@pytest.mark.parametrize("name", ["box6", "ellipsoid5"])
def test_qn_continuous_across_level_and_slot_nodes(name, monkeypatch):
    fld = _build(name)
    ch, n = fld.chart, fld.dim
    rng = np.random.default_rng(6)
    x, _ = _near_end(fld, 800, rng)
    with monkeypatch.context() as mp:
        mp.setattr(O, "floor_slope", lambda ds, ref: ds)
        old = fld.grad_V1n(x)
    act = np.flatnonzero(_angle_deg(old, fld.grad_V1n(x)) > 1e-3)[:30]
    assert len(act) >= OLD_BAD_MIN
    nq = fld.F1.shape[-1]
    pairs = []
    for p in x[act]:
        z = ch.c + np.abs(p - ch.c)
        i, u, _, cols = ch.coords(z[None])
        q = float(fld.region.closest(p[None])[0][0]) - fld.rho
        # across the nearest interior level node (levels nq - 3, nq - 2: where the floor acts)
        lev = int(rng.integers(nq - 3, nq - 1))
        s = lev / (nq - 1)
        ql = DELTA * s if not np.isfinite(fld.kappa1) else (
            fld.kappa1 * np.expm1(s * np.log1p(DELTA / fld.kappa1)))
        for dq in (-NODE_H, NODE_H):
            pairs.append(ch.points(int(i[0]), u, ql + dq * DELTA)[0])
        # across the nearest node of a random slot
        t = int(rng.integers(n - 1))
        nodes = ch.nodes(int(cols[0, t]))
        k = int(np.argmin(np.abs(nodes - u[0, t])))
        if 0 < k < len(nodes) - 1:
            span = nodes[-1] - nodes[0]
            for du in (-NODE_H, NODE_H):
                uu = u.copy()
                uu[0, t] = nodes[k] + du * span
                pairs.append(ch.points(int(i[0]), uu, q)[0])
    P = np.array(pairs).reshape(-1, 2, n)
    for path in ("batch", "kernel"):
        if path == "batch":
            g = -fld.grad_V1n(P.reshape(-1, n)).reshape(-1, 2, n)
        else:
            g = np.array([[KN.sample1_compiled(fld, p[None]).Qn[0] for p in pr] for pr in P])
        jump = _angle_deg(g[:, 0], g[:, 1])
        assert jump.max() <= NODE_TOL_DEG, f"{path}: jump {jump.max():.3g} deg"


def test_sx_twin_floors_like_the_numeric_paths():
    import casadi as ca

    from vpf_sym.control._sx_spatial_nd import nd_spatial_sample

    fld = _build("ellipsoid5")
    rng = np.random.default_rng(8)
    x, e = _near_end(fld, 400, rng)
    xs = ca.SX.sym("x", fld.dim)
    f = ca.Function("qn", [xs], [nd_spatial_sample(fld, xs, "t").Qn])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(O, "floor_slope", lambda ds, ref: ds)
        old = _dot(fld, x, e)
    pick = np.concatenate([np.flatnonzero(old <= 0)[:15], np.arange(5)])
    assert np.sum(old <= 0) >= 5
    for p in x[pick]:
        got = np.asarray(f(p)).ravel()
        ref = fld._sample1(p[None]).Qn[0]
        assert np.max(np.abs(got - ref)) <= PATH_TOL, f"SX vs Python at {p}"
