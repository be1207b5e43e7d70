"""Compiled evaluation of [15]-[16] (``_fareval``) against direct reference summations.

Each reference forms every (target, rule point) term explicitly in NumPy with the kernels of
``vpf_sym.bem.green`` (an independent implementation), splits near/far pairs by the documented
criteria, and sums. Random densities (seeded) so that no cancellation between data hides a bug.

Tolerance (rounding analysis): each term ``t_j`` is computed to a relative error ``c eps`` in
both codes (``c ~ 10``: a few flops, one sqrt/log; the closed forms are conditioned by
``(p+q)/(p+q-l) <= 1e3`` for targets >= 1e-3 h off the boundary, hence ``C_CLOSED``); a sum of
``n`` terms in any order adds at most ``n eps sum|t_j|`` (Higham's gamma_n). Hence
``|fast - ref| <= 2 (c + n) eps sum_j |t_j|``, with ``sum |t_j|`` computed by the reference: a
rigorous bound that a wrong or missing term (of size ~ ``|t_j|``) exceeds by orders.
"""

import numpy as np
import pytest

from vpf_sym import bem
from vpf_sym.bem import _collocation, _fareval, _panels2d
from vpf_sym.bem._triangle import triangle_terms
from vpf_sym.bem.green import (
    double_layer,
    double_layer_gradient,
    fundamental,
    fundamental_gradient,
)

pytest.importorskip("numba")

EPS = np.finfo(float).eps
C_TERM = 10.0  # relative rounding of one kernel term, in eps
C_CLOSED = 1e4  # closed-form terms: C_TERM times their conditioning (<= 1e3, see docstring)
LOG_ULPS = 4  # the vectorised log: measured <= 2 ulp; allow 4
SAME_TOL = 1e-9  # compiled vs NumPy path, relative (see test_solution_same_with_...)


@pytest.fixture(autouse=True)
def _kernels_on(monkeypatch):
    """These tests are about the compiled kernels: on even if the suite runs with VPF_SYM_JIT=0."""
    monkeypatch.delenv(_fareval.ENV_SWITCH, raising=False)


def _bound(n_terms: int, abs_sum: np.ndarray, c: float = C_TERM) -> np.ndarray:
    return 2 * (c + n_terms) * EPS * abs_sum


def _band_points(dom, rng, m, lo, span):
    """m points of the domain, uniform in a box, at least ``lo`` inside (level < -lo)."""
    out = []
    while sum(len(o) for o in out) < m:
        p = rng.uniform(-span, span, (20 * m, dom.dim))
        out.append(p[dom.level(p) < -lo])
    return np.concatenate(out)[:m]


def _rule_terms(x, pts, nrm, a, b):
    """Terms of ``a Phi - b d_nu Phi`` (and gradients) for x (m, N), pts/nrm (k, N), a/b (k,)."""
    d = x[:, None, :] - pts[None]
    tv = a * fundamental(d) - b * double_layer(d, nrm[None])
    tg = a[..., None] * fundamental_gradient(d) - b[..., None] * double_layer_gradient(d, nrm[None])
    return tv, tg


def _reference_elements(b, sign, x, flux, value, excess):
    """Direct sum of _collocation.evaluate's rules: V (m,), grad (m, N), sum|terms| of each."""
    m, dim = x.shape
    n, q = b.quad_weights.shape
    rows, cols = _collocation.near_pairs(b, x)
    near = np.zeros((m, n), dtype=bool)
    near[rows, cols] = True
    ex = excess if excess is not None else (np.zeros((n, q)), np.zeros((n, q)), None, None)
    fq, vq = flux[:, None] + ex[0], value[:, None] + ex[1]
    nrm = sign * b.point_normals()
    tv, tg = _rule_terms(x, b.quad_points.reshape(-1, dim), nrm.reshape(-1, dim),
                         (b.quad_weights * fq).ravel(), (b.quad_weights * vq).ravel())  # fmt: skip
    far = np.repeat(~near, q, axis=1)
    tv, tg = tv * far, tg * far[..., None]
    val, grad = tv.sum(1), tg.sum(1)
    av, ag = np.abs(tv).sum(1), np.abs(tg).sum(1)
    # near pairs, all at once: the element constants by the accurate rule ...
    if b.kind == "triangles":
        i_s, om, g_s, g_om = triangle_terms(x[rows], b.vertices[b.elements[cols]],
                                            b.normals[cols], True)  # fmt: skip
        c = 1 / (4 * np.pi)
        terms = [(c * i_s * flux[cols], c * g_s * flux[cols, None]),
                 (-c * sign * om * value[cols], -c * sign * g_om * value[cols, None])]  # fmt: skip
        weight = C_CLOSED / C_TERM
    elif getattr(b, "geometry", None) is not None:  # exact patches: _accurate's own rule
        s_, k_, gs, gk = _collocation._accurate(b, sign, x[rows], cols, True)
        terms = [(s_ * flux[cols], gs * flux[cols, None]),
                 (-k_ * value[cols], -gk * value[cols, None])]  # fmt: skip
        weight = 1.0
    else:
        terms, weight = [], 1.0
    # ... and the refined rule (the excess, or everything on plain patches)
    w = b.near_weights[cols]
    consts = b.kind == "triangles" or getattr(b, "geometry", None) is not None
    fa = (0.0 if consts else flux[cols, None]) + (0.0 if excess is None else ex[2][cols])
    fb = (0.0 if consts else value[cols, None]) + (0.0 if excess is None else ex[3][cols])
    d = x[rows][:, None, :] - b.near_points[cols]
    pn = sign * b.point_normals(True)[cols]
    rv = w * fa * fundamental(d) - w * fb * double_layer(d, pn)
    rg = (w * fa)[..., None] * fundamental_gradient(d) - (w * fb)[
        ..., None
    ] * double_layer_gradient(d, pn)
    for tv_, tg_ in terms:
        np.add.at(val, rows, tv_)
        np.add.at(grad, rows, tg_)
        np.add.at(av, rows, np.abs(tv_) * weight)
        np.add.at(ag, rows, np.abs(tg_) * weight)
    np.add.at(val, rows, rv.sum(1))
    np.add.at(grad, rows, rg.sum(1))
    np.add.at(av, rows, np.abs(rv).sum(1))
    np.add.at(ag, rows, np.abs(rg).sum(1))
    return val, grad, av, ag


def _random_data(rng, b, with_excess):
    n, q = b.quad_weights.shape
    p = b.near_weights.shape[1]
    flux, value = rng.normal(size=n), rng.normal(size=n)
    ex = (rng.normal(size=(n, q)), rng.normal(size=(n, q)), rng.normal(size=(n, p)),
          rng.normal(size=(n, p))) if with_excess else None  # fmt: skip
    return flux, value, ex


@pytest.mark.parametrize("with_excess", [False, True])
@pytest.mark.parametrize(("dim", "res"), [(3, 2), (4, 2)])
def test_element_kernels_match_direct_summation(dim, res, with_excess):
    """Triangles (3-D) and patches (4-D): fast sums = direct sums of the same rules.

    Patches with an exact geometry keep their near rule in NumPy (``_collocation._accurate``):
    there the compiled part is the far rule with the near pairs left out, and the reference
    adds ``_accurate`` for those pairs as ``_collocation.evaluate`` does.
    """
    z = np.zeros(dim)
    dom = bem.Domain(outer=bem.sphere(z, 2.0, res), holes=[bem.sphere(z, 1.0, res)])
    rng = np.random.default_rng(10 + dim)
    x = _band_points(dom, rng, 150, 1e-3, 2.0)
    for k, b in enumerate(dom.boundaries):
        sign = 1.0 if k == 0 else -1.0
        flux, value, ex = _random_data(rng, b, with_excess)
        origin = rng.normal(size=dim)  # the kernels work about an origin: result independent
        fast = _collocation.evaluate(b, sign, x, flux, value, True, origin, ex)
        val, grad, av, ag = _reference_elements(b, sign, x, flux, value, ex)
        n_terms = b.quad_weights.size + b.near_weights.shape[1]
        dv = np.abs(fast[0] - val)
        assert np.all(dv <= _bound(n_terms, av)), f"N={dim} boundary {k}: V {dv.max():.2e}"
        dg = np.abs(fast[1] - grad)
        assert np.all(dg <= _bound(n_terms, ag)), f"N={dim} boundary {k}: grad {dg.max():.2e}"


def test_element_kernels_see_near_pairs():
    """The near rule matters: the same sums with the far rule everywhere differ beyond rounding."""
    dom = bem.Domain(outer=bem.sphere([0, 0, 0], 2.0, 2), holes=[bem.sphere([0, 0, 0], 1.0, 2)])
    b = dom.outer
    rng = np.random.default_rng(5)
    x = _band_points(dom, rng, 50, 1e-3, 2.0)
    flux, value, _ = _random_data(rng, b, False)
    near = _fareval.element_sums(b, 1.0, x, flux, value, True, np.zeros(3), None, 2.0)
    none = _fareval.element_sums(b, 1.0, x, flux, value, True, np.zeros(3), None, 0.0)
    assert near is not None and none is not None
    assert np.abs(near[0] - none[0]).max() > 1e-6


@pytest.mark.parametrize("dense", [0, 10**12])
def test_near_pair_search_by_distances_and_by_trees_finds_every_pair(dense, monkeypatch):
    """Both near-pair searches (all distances / k-d trees, switched by ``DENSE_PAIRS``) return
    exactly the brute-force set ``|x - node_j| < factor size_j``, sorted by target then element,
    on a box whose triangles differ in size (per-element radii), with targets near and far."""
    b = bem.box([-0.5, -0.5, -0.5], [0.5, 0.2, 0.3], 4)
    rng = np.random.default_rng(8)
    x = np.concatenate([b.nodes[rng.integers(0, b.size, 300)] + 0.1 * rng.normal(size=(300, 3)),
                        rng.uniform(-2.0, 2.0, (200, 3))])
    factor = 1.75
    size = np.minimum(2.0 * b.weights ** (1.0 / (b.dim - 1)), b.h)
    assert size.max() / size.min() > 1.05  # radii differ by element: the per-element cut matters
    d2 = ((x[:, None, :] - b.nodes[None]) ** 2).sum(2)
    rows, cols = np.nonzero(d2 < (factor * size[None]) ** 2)  # row-major: by target, element
    monkeypatch.setattr(_collocation, "DENSE_PAIRS", dense)
    r, c = _collocation._near_pairs(b, x, factor)
    assert 0 < len(rows) < x.shape[0] * b.size
    assert np.array_equal(r, rows) and np.array_equal(c, cols)


def _reference_panels(b, sign, x, flux, value, log_scale):
    """Direct sum of _panels2d.evaluate: closed forms within NEAR_FACTOR h, Gauss beyond."""
    a, t = _panels2d._frames(b)
    gx, gw = _panels2d._GX, _panels2d._GW
    gy = a[:, None, :] + (b.weights[:, None] * gx)[:, :, None] * t[:, None, :]
    w = b.weights[:, None] * gw
    nu = sign * b.normals
    d = x[:, None, None, :] - gy[None]
    c_l = np.log(log_scale) / (2 * np.pi)
    tv = (w * flux[:, None]) * (fundamental(d) + c_l) - (w * value[:, None]) * double_layer(
        d, nu[None, :, None, :]
    )
    tg = (w * flux[:, None])[..., None] * fundamental_gradient(d) - (w * value[:, None])[
        ..., None
    ] * double_layer_gradient(d, nu[None, :, None, :])
    near = np.linalg.norm(x[:, None, :] - b.nodes[None], axis=2) <= _panels2d.NEAR_FACTOR * b.h
    i_log, theta, g_log, g_theta = _panels2d.segment_terms(x, b, True)
    cv = (-(i_log - b.weights * np.log(log_scale)) * flux - sign * theta * value) / (2 * np.pi)
    cg = (-g_log * flux[:, None] - sign * g_theta * value[:, None]) / (2 * np.pi)
    tv = np.where(near, cv, tv.sum(2))
    tg = np.where(near[..., None], cg, tg.sum(2))
    weight = np.where(near, C_CLOSED / C_TERM, 1.0)
    av, ag = (np.abs(tv) * weight).sum(1), (np.abs(tg) * weight[..., None]).sum(1)
    return tv.sum(1), tg.sum(1), av, ag


def test_panel_kernels_match_direct_summation():
    sq = [[-2, -2], [2, -2], [2, 2], [-2, 2]]
    hole = [[-1, -1], [-1, 1], [1, 1], [1, -1]][::-1]
    outer, inner = bem.polygon(sq, max_panel=0.25), bem.polygon(hole, max_panel=0.2)
    dom = bem.Domain(outer=outer, holes=[inner])
    rng = np.random.default_rng(7)
    x = _band_points(dom, rng, 300, 1e-3, 2.0)
    for k, b in enumerate(dom.boundaries):
        sign = 1.0 if k == 0 else -1.0
        flux, value = rng.normal(size=b.size), rng.normal(size=b.size)
        gauss = (_panels2d._GX, _panels2d._GW)
        radius = _panels2d.NEAR_FACTOR * b.h
        fast = _fareval.panel_sums_2d(b, sign, x, flux, value, 10.0, rng.normal(size=2), radius,
                                      gauss)  # fmt: skip
        assert fast is not None
        val, grad, av, ag = _reference_panels(b, sign, x, flux, value, 10.0)
        n_terms = b.size * len(_panels2d._GX)
        assert np.all(np.abs(fast[0] - val) <= _bound(n_terms, av)), f"boundary {k}: V"
        assert np.all(np.abs(fast[1] - grad) <= _bound(n_terms, ag)), f"boundary {k}: grad"


def test_point_sums_2d_with_skips_and_shift():
    """Nystrom-type sums with a cyclic left-out range and a subtracted density level."""
    rng = np.random.default_rng(8)
    n, m = 200, 120
    t = 2 * np.pi * np.arange(n) / n
    y = np.stack([np.cos(t), 0.5 * np.sin(t)], axis=1)
    nu = rng.normal(size=(n, 2))
    a, bb, wdl = rng.normal(size=n), rng.normal(size=n), rng.uniform(0.5, 1.5, n)
    x = rng.uniform(-3, 3, (m, 2))
    vstar = rng.normal(size=m)
    lo, cnt = rng.integers(0, n, m), rng.integers(0, 60, m)
    fast = _fareval.point_sums_2d(x, y, nu, a, bb, 7.0, wdl=wdl, vstar=vstar, skip=(lo, cnt))
    assert fast is not None
    keep = np.ones((m, n))
    for i in range(m):
        keep[i, (lo[i] + np.arange(cnt[i])) % n] = 0.0
    d = x[:, None, :] - y[None]
    dens = bb[None] - vstar[:, None] * wdl[None]
    tv = keep * (a * (fundamental(d) + np.log(7.0) / (2 * np.pi)) - dens * double_layer(d, nu))
    tg = keep[..., None] * (a[:, None] * fundamental_gradient(d)
                            - dens[..., None] * double_layer_gradient(d, nu))  # fmt: skip
    assert np.all(np.abs(fast[0] - tv.sum(1)) <= _bound(n, np.abs(tv).sum(1)))
    assert np.all(np.abs(fast[1] - tg.sum(1)) <= _bound(n, np.abs(tg).sum(1)))


def test_vectorised_log_to_a_few_ulp():
    from vpf_sym.bem import _jit2d

    rng = np.random.default_rng(9)
    edges = [1.0, 2.0, 0.5, np.sqrt(2.0), np.nextafter(np.sqrt(2.0), 2), 1e-300]
    r2 = np.concatenate([np.exp(rng.uniform(-690, 690, 20000)), edges])
    ref = np.log(r2)
    out = np.empty_like(r2)
    for i, v in enumerate(r2):  # one term at a time: the kernel's log, isolated
        a = np.array([1.0])
        out[i] = _jit2d._wsum_log(np.array([v]), a, a, np.empty(1))
    ulps = np.abs(out - ref) / np.spacing(np.maximum(np.abs(ref), np.finfo(float).tiny))
    assert ulps.max() <= LOG_ULPS, f"max {ulps.max():.1f} ulp"


@pytest.mark.parametrize("kind", ["nystrom", "triangles"])
def test_solution_same_with_and_without_kernels(kind, monkeypatch):
    """sol.evaluate through the compiled kernels agrees with the NumPy path (VPF_SYM_JIT=0).

    The NumPy path squares distances by BLAS (``|x|^2 + |y|^2 - 2 x.y``, relative error
    ~ eps (R / r)^2, R the domain size) and subtracts far-rule values on near pairs, so the
    comparison allows ``SAME_TOL`` relative for targets >= 1e-2 inside (far-rule terms near a
    target are then <= w / r^3 ~ 1e5, their subtraction costs ~1e5 eps ~ 1e-11).
    """
    if kind == "nystrom":
        dom = bem.Domain(outer=bem.sphere([0, 0], 2.0, 64), holes=[bem.sphere([0, 0], 1.0, 64)])
        f = lambda p: p[:, 0] ** 3 - 3 * p[:, 0] * p[:, 1] ** 2 + np.log(np.linalg.norm(p, axis=1))  # noqa: E731
    else:
        dom = bem.Domain(outer=bem.sphere([0, 0, 0], 2.0, 3), holes=[bem.sphere([0, 0, 0], 1.0, 3)])
        f = lambda p: 1 / np.linalg.norm(p - 0.2, axis=1) + p[:, 0] * p[:, 1]  # noqa: E731
    sol = bem.solve(dom, dirichlet=f)
    x = _band_points(dom, np.random.default_rng(11), 400, 1e-2, 2.0)
    v1, g1 = sol.evaluate(x)
    monkeypatch.setenv(_fareval.ENV_SWITCH, "0")
    assert _fareval.kernels("_jit2d") is None
    v0, g0 = sol.evaluate(x)
    assert np.abs(v1 - v0).max() <= SAME_TOL * np.abs(v0).max()
    assert np.abs(g1 - g0).max() <= SAME_TOL * np.abs(g0).max()
