"""Vertex bounds of convex functions of affine forms (_vertex.py), the lifted error symbols of
affine arithmetic (_affine.py) and the coupling's spread bound (quadform.NormForm, tangent).

Exact values: the forms evaluated at random points of the noise cube (and at its vertices)
with errors drawn inside the error radii; ``numpy.linalg`` norms and eigenvalues; the 3-link
arm of ``conftest.py`` with ``numpy.linalg.solve`` for ``D^-1``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vpf_sym.certify import _vertex as vx
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.normform import NormForm
from vpf_sym.certify.sx_interval import SXIntervalEvaluator

N_FORMS = 40  # random forms per test
N_SAMPLES = 400  # points of the noise cube per form (vertices added)
K = 8  # noise symbols (> K_MAX: the triangle rule for the rest is exercised)
# The bounds are rigorous; the sampled values are float evaluations of the same sums (a few
# roundings of numbers <= 1e2): 1e-12 absolute covers their error.
EVAL_ATOL = 1e-12
# Tightness: without error radii and with K <= K_MAX the vertex bound is the exact max over
# the cube plus allowances of ~1e3 eps relative: 1e-11 relative.
TIGHT_RTOL = 1e-11
# Spread bound on a box of half-width 1e-6: the second-order remainder ||G||^2 beta^2 kappa
# (~1e2 x (1e-5)^2) and the first-order range (|d spread / dq| ~ 1e2 x 1e-6): 1e-3 relative
SPREAD_TIGHT_H, SPREAD_TIGHT_RTOL = 1e-6, 1e-3
# Lifting on boxes of half-width 0.2: the rotated norm's radius drops to a median 0.75 of the
# unlifted one (measured; the squares' second-order terms stay); 0.85 flags a regression
LIFT_GAIN = 0.85


def _random_forms(rng, m, k=K, err=0.05):
    c = rng.normal(size=(N_FORMS, m)) * 3.0
    a = rng.normal(size=(N_FORMS, m, k)) * rng.uniform(0.01, 1.0, (N_FORMS, 1, k))
    e = rng.uniform(0.0, err, (N_FORMS, m))
    return c, a, e


def _samples(rng, c, a, e, b):
    """Values (n, m) of the form ``b`` at random cube points and all vertices of the first
    few symbols, with errors drawn in ``[-e, e]``."""
    k = a.shape[2]
    eps = rng.uniform(-1, 1, (N_SAMPLES, k))
    j = min(k, 4)
    eps[: 2 ** j, :j] = vx._vertices(j)
    eps[: 2 ** j, j:] = np.sign(eps[: 2 ** j, j:])
    delta = rng.uniform(-1, 1, (N_SAMPLES, c.shape[1])) * e[b]
    return c[b] + eps @ a[b].T + delta


def _sym_forms(rng, n, k=K, err=0.05):
    c, a, e = _random_forms(rng, n * n, k, err)
    C = c.reshape(N_FORMS, n, n)
    A = a.reshape(N_FORMS, n, n, k)
    E = e.reshape(N_FORMS, n, n)
    C, A, E = C + np.swapaxes(C, 1, 2), A + np.swapaxes(A, 1, 2), E + np.swapaxes(E, 1, 2)
    return C.reshape(N_FORMS, -1), A.reshape(N_FORMS, n * n, k), E.reshape(N_FORMS, -1)


def test_norm_bound_contains_sampled_norms():
    rng = np.random.default_rng(0)
    c, a, e = _random_forms(rng, 5)
    up = vx.norm_up(c, a, e)
    for b in range(N_FORMS):
        vals = np.linalg.norm(_samples(rng, c, a, e, b), axis=1)
        assert vals.max() <= up[b] + EVAL_ATOL, (b, vals.max(), up[b])


def test_norm_bound_is_the_exact_max_without_errors():
    """Few symbols, no error radius: the bound is the max over the vertices (attained)."""
    rng = np.random.default_rng(1)
    c, a, _ = _random_forms(rng, 4, k=5)
    up = vx.norm_up(c, a, np.zeros_like(c))
    V = vx._vertices(5)
    exact = np.linalg.norm(c[:, None, :] + np.einsum("vk,bmk->bvm", V, a), axis=2).max(axis=1)
    np.testing.assert_allclose(up, exact, rtol=TIGHT_RTOL)
    assert np.all(up >= exact)


@pytest.mark.parametrize("which", ["spectral", "lambda_max"])
def test_matrix_bounds_contain_sampled_values(which):
    rng = np.random.default_rng(2)
    n = 4
    c, a, e = _sym_forms(rng, n)
    fn = vx.spectral_up if which == "spectral" else vx.lambda_max_up
    up = fn(c, a, e, n)
    for b in range(N_FORMS):
        X = _samples(rng, c, a, e, b).reshape(-1, n, n)
        X = 0.5 * (X + np.swapaxes(X, 1, 2))  # the sampled errors are not symmetric
        ev = np.linalg.eigvalsh(X)
        val = np.abs(ev).max() if which == "spectral" else ev[:, -1].max()
        assert val <= up[b] + EVAL_ATOL, (which, b, val, up[b])


def test_vertex_rule_needs_convexity():
    """The checker used above has power: applied to ``lambda_min`` (concave), the vertex
    maximum is *not* an upper bound of its sup, and the sampled interior points show it.
    ``X = eps_1 diag(1, -1)``: ``lambda_min = -|eps_1|``, 0 at the centre, -1 at vertices."""
    c = np.zeros((1, 4))
    a = np.array([1.0, 0.0, 0.0, -1.0]).reshape(1, 4, 1)
    ev = np.linalg.eigvalsh((c[:, None, :] + np.einsum("vk,bmk->bvm", vx._vertices(1), a))
                            .reshape(-1, 2, 2))
    vertex_max_of_lambda_min = ev[:, 0].max()
    interior = np.linalg.eigvalsh(np.zeros((2, 2)))[0]  # eps = 0
    assert interior > vertex_max_of_lambda_min  # the naive rule would fail the check
    # and the convex lambda_max passes it: its bound covers the centre value
    assert vx.lambda_max_up(c, a, np.zeros((1, 4)), 2)[0] >= np.linalg.eigvalsh(
        np.zeros((2, 2)))[-1]


def _spd_forms(rng, n):
    """Forms of SPD matrices D = B B^T + I around a centre, and G = chol(D_c)^-1."""
    B = rng.normal(size=(N_FORMS, n, n))
    Dc = B @ np.swapaxes(B, 1, 2) + np.eye(n)
    A = rng.normal(size=(N_FORMS, n, n, 3)) * 0.02
    A = A + np.swapaxes(A, 1, 2)
    E = np.full((N_FORMS, n, n), 1e-3)
    G = np.linalg.inv(np.linalg.cholesky(Dc))
    return Dc, A, E, G


def test_congruence_and_spread_contain_sampled_values():
    rng = np.random.default_rng(4)
    n = 4
    Dc, A, E, G = _spd_forms(rng, n)
    c, a, e = Dc.reshape(N_FORMS, -1), A.reshape(N_FORMS, n * n, 3), E.reshape(N_FORMS, -1)
    forms = vx.congruence_forms(G, c, a, e)
    beta = vx.congruence_up(G, forms)
    assert np.all(beta < 1.0)
    kappa = 1.0 / (1.0 - beta) * (1 + 1e-12)
    spread = vx.spread_up(G, forms, beta, kappa)
    for b in range(N_FORMS):
        X = _samples(rng, c, a, e, b).reshape(-1, n, n)
        X = 0.5 * (X + np.swapaxes(X, 1, 2))
        Et = G[b] @ X @ G[b].T - np.eye(n)
        assert np.abs(np.linalg.eigvalsh(Et)).max() <= beta[b] + EVAL_ATOL
        ev = np.linalg.eigvalsh(np.linalg.inv(X))
        half = 0.5 * (ev[:, -1] - ev[:, 0])
        assert half.max() <= spread[b] * (1 + 1e-12), (b, half.max(), spread[b])
        # the lemma behind the coupling bound: |P_u X^-1 u| <= half spread, any unit u
        u = rng.normal(size=(len(X), n))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        w = np.linalg.solve(X, u[:, :, None])[:, :, 0]
        pw = w - np.sum(u * w, axis=1, keepdims=True) * u
        assert np.all(np.linalg.norm(pw, axis=1) <= half * (1 + 1e-12) + EVAL_ATOL)


def test_tangent_norm_form_contains_and_tightens(arm3_model):
    """NormForm(tangent=True) on the 3-link arm (e unit): contains the sampled coupling and
    is no looser than without the spread bound; on a tiny box it is the half spread."""
    q, _dq, D, _c, _g = arm3_model
    e = ca.vertcat(ca.cos(q[0]), ca.sin(q[0]) * ca.cos(q[1]), ca.sin(q[0]) * ca.sin(q[1]))
    P = ca.SX.eye(3) - e @ e.T
    plain = NormForm(q, D, e, P, "n")
    tang = NormForm(q, D, e, P, "n", tangent=True)
    only = NormForm(q, D, e, P, "n", tangent=True)
    # on this arm the half spread is far above the coupling: both bounds are kept
    assert not tang.pick_mode(np.full((1, 3), -2.5), np.full((1, 3), 2.5))
    only.spread_only = True
    Df, ef = ca.Function("D", [q], [D]), ca.Function("e", [q], [e])
    rng = np.random.default_rng(5)
    mid = rng.uniform(-2.5, 2.5, (12, 3))
    for h in (0.2, 0.02):
        box = Interval(mid - h, mid + h)
        up_t, up_p = tang.enclose(box).hi[:, 0], plain.enclose(box).hi[:, 0]
        up_o = only.enclose(box).hi[:, 0]
        assert np.all(up_t <= up_p)
        assert np.all(up_t <= up_o)
        for k in range(12):
            pts = mid[k] + rng.uniform(-h, h, (200, 3))
            Ds = np.array(Df(pts.T)).reshape(3, -1, 3).transpose(1, 0, 2)
            es = np.array(ef(pts.T)).T
            w = np.linalg.solve(Ds, es[:, :, None])[:, :, 0]
            vals = np.sum((w - np.sum(es * w, axis=1, keepdims=True) * es) ** 2, axis=1)
            assert vals.max() <= up_t[k] * (1 + 1e-12), (h, k, vals.max(), up_t[k])
            assert vals.max() <= up_o[k] * (1 + 1e-12), (h, k, vals.max(), up_o[k])
    c0 = mid[:1]
    box = Interval(c0 - SPREAD_TIGHT_H, c0 + SPREAD_TIGHT_H)
    ev = np.linalg.eigvalsh(np.linalg.inv(np.array(Df(c0[0]))))
    half = 0.5 * (ev[-1] - ev[0])
    d = tang._data(box)
    assert d.eforms is not None and d.beta is not None and d.kappa is not None
    np.testing.assert_allclose(vx.spread_up(d.G, d.eforms, d.beta, d.kappa)[0], half,
                               rtol=SPREAD_TIGHT_RTOL)


def test_lifted_errors_keep_forms_sound_and_cancel():
    """``g = x y`` feeds ``sin`` and ``cos``: the lifted error symbol of ``g`` is shared. The
    output's form contains every sampled value (the lifted symbols' coefficients count as
    error: their symbols are unknown functions of the point), and the squared norm of a
    rotated vector minus ``x_0^2`` (= 1: a rotation by ``g`` keeps norms) gets a smaller
    radius than without lifting (the first-order terms in ``g``'s error cancel)."""
    import vpf_sym.certify._affine_eval as af

    x = ca.SX.sym("x", 2)
    g = x[0] * x[1] + 0.3 * x[0] ** 2
    rot = ca.vertcat(ca.cos(g) * x[0] - ca.sin(g), ca.sin(g) * x[0] + ca.cos(g))
    f = ca.Function("f", [x], [ca.vertcat(ca.sumsqr(rot) - x[0] ** 2,
                                          ca.sin(g) + x[1] * ca.cos(g))])
    rng = np.random.default_rng(6)
    mid = rng.uniform(-1.5, 1.5, (N_FORMS, 2))
    box = Interval(mid - 0.2, mid + 0.2)
    ev = SXIntervalEvaluator(f)
    forms, cols = ev._affine_forms(box)
    out = forms[0]
    assert ev._affine_evaluator().n_lifted >= 1
    nin = cols.size
    radius_lifted = np.abs(out.a[:, :, nin:]).sum(axis=2) + out.e
    for b in range(N_FORMS):
        pts = mid[b] + rng.uniform(-0.2, 0.2, (300, 2))
        vals = np.array(f(pts.T)).T
        eps = (pts - mid[b]) / 0.2
        lin = out.c[b] + eps @ out.a[b, :, :nin].T
        assert np.all(np.abs(vals - lin) <= radius_lifted[b] + EVAL_ATOL), b
    saved = af._LIFT
    try:
        af._LIFT = ()
        o2 = SXIntervalEvaluator(f)._affine_forms(box)[0][0]
    finally:
        af._LIFT = saved
    r_lift = np.abs(out.a[:, 0, :]).sum(axis=1) + out.e[:, 0]
    r_plain = np.abs(o2.a[:, 0, :]).sum(axis=1) + o2.e[:, 0]
    assert np.median(r_lift / r_plain) < LIFT_GAIN, np.median(r_lift / r_plain)
