"""The closed-form trust-region bound of velocity_sup.py (sup over the velocity ball).

``_trs_excess_up(b, Q, V)`` bounds ``sup_{|v| <= V} (b^T v + v^T Q v) - V |b|`` over interval
``b`` and ``Q``; ``_lambda_max_up`` bounds ``max(lambda_max(Q), 0)``. Exact reference: the
trust-region problem solved through its secular equation (eigendecomposition of ``Q``,
bisection on the multiplier), whose solution is a state of the ball, so its value is attained;
and random states on the sphere.
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.certify.interval import Interval
from vpf_sym.certify.velocity_sup import _lambda_max_up, _trs_excess_up

N_CASES = 40
N = 6
V = 1.2  # [rad/s]
N_SAMPLES = 30  # (b, Q) inside each interval case
N_SPHERE = 400  # random velocities per sample
# The bound is computed with outward rounding; the reference values are plain floats of sums
# of ~50 terms of size <= 1e2: 1e-11 absolute covers their rounding.
ROUND_ABS = 1e-11
# Secular-equation bisection to 1e-14 relative in the multiplier: the attained value is then
# within ~1e-12 of the sup; used only as a lower estimate (it is attained).
BISECT_STEPS = 200


def _sym(rng, scale):
    A = rng.normal(size=(N, N)) * scale
    return 0.5 * (A + A.T)


def _trs_attained(b, Q):
    """A maximiser of b^T v + v^T Q v over |v| <= V (secular equation) and its value."""
    lam, U = np.linalg.eigh(Q)
    bt = U.T @ b
    # v(mu) = (mu I - Q)^-1 b / 2, |v(mu)| decreasing in mu > lambda_max
    lo = max(lam[-1], 0.0) + 1e-15 * (1 + abs(lam[-1]))
    if np.linalg.norm(bt / (2 * (lo - lam + 1e-300))) <= V and lam[-1] <= 0:
        v = U @ (bt / (2 * (lo - lam)))  # interior (concave case)
    else:
        hi = lo + np.linalg.norm(b) / V + 2 * abs(lam).max() + 1.0
        for _ in range(BISECT_STEPS):
            mid = 0.5 * (lo + hi)
            if np.linalg.norm(bt / (2 * (mid - lam))) > V:
                lo = mid
            else:
                hi = mid
        v = U @ (bt / (2 * (hi - lam)))
        v *= min(1.0, V / np.linalg.norm(v))
    return v, b @ v + v @ Q @ v


def _cases(rng, radius):
    """Interval cases: |b| ~ 20-60 (the ur5 band's K_d^T D^-1 e_n), Q ~ 3 (Christoffel - H)."""
    out = []
    for _ in range(N_CASES):
        bc = rng.normal(size=N) * rng.uniform(3, 25)
        Qc = _sym(rng, rng.uniform(0.3, 3.0))
        rb = radius * rng.random(N) * np.abs(bc).max()
        rq = radius * rng.random((N, N)) * np.abs(Qc).max()
        rq = 0.5 * (rq + rq.T)
        out.append((bc, rb, Qc, rq))
    return out


@pytest.mark.parametrize("radius", [0.0, 0.01, 0.1])
def test_trs_bound_is_above_every_attained_value(radius):
    rng = np.random.default_rng(21)
    cases = _cases(rng, radius)
    b = Interval(np.array([c[0] - c[1] for c in cases]), np.array([c[0] + c[1] for c in cases]))
    Q = Interval(np.array([c[2] - c[3] for c in cases]), np.array([c[2] + c[3] for c in cases]))
    up = _trs_excess_up(b, Q, V)
    assert np.all(np.isfinite(up) | (up == np.inf))
    for k, (bc, rb, Qc, rq) in enumerate(cases):
        for _ in range(N_SAMPLES if radius > 0 else 1):
            bb = bc + rb * rng.uniform(-1, 1, N)
            E = rq * rng.uniform(-1, 1, (N, N))
            QQ = Qc + np.triu(E) + np.triu(E, 1).T  # symmetric, inside the interval matrix
            _, best = _trs_attained(bb, QQ)
            u = rng.normal(size=(N_SPHERE, N))
            v = V * rng.random((N_SPHERE, 1)) ** (1 / N) * u / np.linalg.norm(u, axis=1,
                                                                            keepdims=True)
            best = max(best, np.max(v @ bb + np.einsum("ij,jk,ik->i", v, QQ, v)))
            excess = best - V * np.linalg.norm(bb)
            assert up[k] >= excess - ROUND_ABS, (radius, k, up[k], excess)


def test_trs_bound_is_tight_for_point_data():
    """Point ``b``, diagonal ``Q`` (``lambda_+`` then exact up to rounding): the bound exceeds
    the exact excess by at most the relaxation ``V^2 |Q u|^2 / (|b| / (2V) - lambda_+)`` of
    the module docstring (``u = b / |b|``)."""
    rng = np.random.default_rng(4)
    for _ in range(N_CASES):
        b = rng.normal(size=N)
        b *= rng.uniform(20, 60) / np.linalg.norm(b)  # |b| of the ur5 band
        Q = np.diag(rng.uniform(-1, 1, N) * rng.uniform(0.3, 3.0))
        up = _trs_excess_up(Interval(b[None], b[None]), Interval(Q[None], Q[None]), V)[0]
        _, val = _trs_attained(b, Q)
        exact = val - V * np.linalg.norm(b)
        u = b / np.linalg.norm(b)
        lam = max(np.diag(Q).max(), 0.0)
        denom = np.linalg.norm(b) / (2 * V) - lam
        assert denom > 0
        relax = V**2 * np.sum((Q @ u) ** 2) / denom
        assert exact - ROUND_ABS <= up <= exact + relax + ROUND_ABS, (up, exact, relax)


def test_trs_bound_falls_back_to_lambda_max_for_small_b():
    """|b| / (2V) <= lambda_+: the bound is V^2 lambda_+ (exact for b = 0)."""
    Q = np.diag([2.0, -1.0, 0.5, 0.0, -3.0, 1.0])
    b = np.zeros(N)
    up = _trs_excess_up(Interval(b[None], b[None]), Interval(Q[None], Q[None]), V)[0]
    np.testing.assert_allclose(up, V**2 * 2.0, rtol=1e-12)


def test_lambda_max_bound_contains_every_matrix_and_is_exact_for_diagonals():
    rng = np.random.default_rng(8)
    nb = 60
    C = np.array([_sym(rng, rng.uniform(0.1, 5.0)) for _ in range(nb)])
    R = np.abs(np.array([_sym(rng, 0.05) for _ in range(nb)]))
    eps = rng.uniform(0, 0.1, nb)
    up = _lambda_max_up(Interval(C - R, C + R), eps)
    for k in range(nb):
        for _ in range(20):
            E = R[k] * rng.uniform(-1, 1, (N, N))
            A = C[k] + np.triu(E) + np.triu(E, 1).T
            F = _sym(rng, 1.0)
            A = A + eps[k] * F / np.linalg.norm(F, 2)  # within eps in the spectral norm
            assert up[k] >= max(np.linalg.eigvalsh(A).max(), 0.0) - ROUND_ABS
    D = np.array([np.diag(rng.normal(size=N)) for _ in range(nb)])
    up = _lambda_max_up(Interval(D, D), np.zeros(nb))
    exact = np.maximum(D.max(axis=(1, 2)), 0.0)
    np.testing.assert_allclose(up, exact, rtol=1e-12, atol=1e-12)
