"""The box parametrisation of a Euclidean ball: onto, inside, and equivalent for bounds."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vpf_sym.certify import maximize
from vpf_sym.certify.sets import ball_parametrization
from vpf_sym.exceptions import CertificationError


@pytest.mark.parametrize("dim", [1, 2, 3, 6])
def test_ball_parametrization_is_onto_and_inside(dim):
    R = 1.7
    bp = ball_parametrization(dim, R)
    assert bp.lower.shape == (2 * dim, dim + 1)
    rng = np.random.default_rng(dim)
    # inside: random parameters of random root boxes map into the ball
    k = rng.integers(0, 2 * dim, 5000)
    p = bp.lower[k] + rng.random((5000, dim + 1)) * (bp.upper[k] - bp.lower[k])
    v = bp.point(p)
    assert np.all(np.linalg.norm(v, axis=1) <= R * (1 + 1e-15))
    # onto: every v in the ball has the preimage rho = |v|, w = v / |v|_inf on a face
    v = rng.normal(size=(2000, dim))
    v *= (R * rng.random(2000) ** (1 / dim) / np.linalg.norm(v, axis=1))[:, None]
    w = v / np.abs(v).max(axis=1, keepdims=True)
    p = np.hstack([np.linalg.norm(v, axis=1, keepdims=True), w])
    np.testing.assert_allclose(bp.point(p), v, atol=1e-12)
    f = ca.Function("v", [bp.p], [bp.v])
    np.testing.assert_allclose(np.asarray(f(p.T)).T, v, atol=1e-12)


def test_bound_over_parametrised_ball_matches_constrained_ball():
    """max of x.Ax + b.x over |x| <= 1.5 (3-D): same bracket with the parametrisation and with
    the constraint; both contain the exact trust-region value (numpy: secular equation)."""
    A = np.array([[1.0, 0.4, 0.0], [0.4, -0.5, 0.2], [0.0, 0.2, 0.3]])
    b = np.array([0.3, -0.2, 0.5])
    R = 1.5
    bp = ball_parametrization(3, R)
    quad = ca.Function("q", [bp.p], [ca.bilin(A, bp.v, bp.v) + ca.dot(b, bp.v)])
    r1 = maximize(quad, bp.lower, bp.upper, rel_gap=1e-3, progress=False)
    x = ca.SX.sym("x", 3)
    r2 = maximize(ca.Function("q2", [x], [ca.bilin(A, x, x) + ca.dot(b, x)]), -R * np.ones(3),
                  R * np.ones(3), [(ca.Function("n", [x], [ca.sumsqr(x)]), 0.0, R**2)],
                  rel_gap=1e-3, progress=False, max_time=30)
    # exact: x = (lam I - A)^-1 b / 2 on the sphere with lam > lambda_max(A)
    lam_max = np.linalg.eigvalsh(A).max()
    lo, hi = lam_max + 1e-12, lam_max + 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        xs = np.linalg.solve(mid * np.eye(3) - A, b / 2)
        lo, hi = (mid, hi) if np.linalg.norm(xs) > R else (lo, mid)
    exact = xs @ A @ xs + b @ xs
    for r in (r1, r2):
        assert r.converged and r.bound >= exact - 1e-9 and r.best_value <= exact + 1e-9


@pytest.mark.parametrize("radius", [0.0, -1.0, np.inf, np.nan])
def test_empty_or_unbounded_ball_is_rejected(radius):
    with pytest.raises(CertificationError, match="finite and > 0"):
        ball_parametrization(2, radius)
