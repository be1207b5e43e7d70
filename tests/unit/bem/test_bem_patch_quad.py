"""Adaptive near-field quadrature on N-D patches (``_patch_quad``) against sphere identities.

Exact sums over the sphere |y| = R (outward normal), for a target x with |x| = rho:
``int Phi dS = R/(N-2)`` inside, ``R^(N-1) / ((N-2) rho^(N-2))`` outside; ``int d_nu Phi dS = -1``
inside, 0 outside (Gauss); ``grad_x int Phi dS = 0`` inside, ``-R^(N-1) x / rho^N`` outside.
Targets are 0.3 from the sphere, patches ~1 across (res 2): every pair is near.
"""

import numpy as np
import pytest

from vpf_sym import bem
from vpf_sym.bem import _patch_quad

# Gauss error on a piece accepted at ratio eta: rho^(-2g), rho = 2 eta + sqrt(4 eta^2 + 1)
# (4.24 at eta = 1): 3.1e-3 at g = 2 (N = 5), 1.7e-4 at g = 3 (N = 4). S sums positive pieces, so
# its relative error is at most the worst piece's; K and grad S are held to the same bound.
# Measured at eta = 1: N=4 <= 2.2e-5, N=5 <= 5.9e-4.
TOL = {4: 1.7e-4, 5: 3.1e-3}
# eta 0.5 -> 1.0 divides the bound by (4.24 / 2.41)^(2g): 9.6 (g = 2), 30 (g = 3); measured
# 17-81. RATIO_MIN allows a factor 2.4 for the constants of the estimate.
RATIO_MIN = 4.0
RADIUS = 1.0


def _errors(dim, rho, eta):
    b = bem.sphere(np.zeros(dim), RADIUS, 2)
    u = np.random.default_rng(dim).normal(size=(3, dim))
    x = rho * u / np.linalg.norm(u, axis=1, keepdims=True)
    rows = np.repeat(np.arange(len(x)), b.size)
    cols = np.tile(np.arange(b.size), len(x))
    s, k, gs, _ = _patch_quad.near_sums(b.geometry, 1.0, x[rows], cols, True, eta)
    s_sum, k_sum = np.bincount(rows, s), np.bincount(rows, k)
    g_sum = np.stack([np.bincount(rows, gs[:, i]) for i in range(dim)], axis=1)
    if rho < RADIUS:
        s_ex, k_ex, g_ex = RADIUS / (dim - 2), -1.0, np.zeros_like(x)
    else:
        s_ex = RADIUS ** (dim - 1) / ((dim - 2) * rho ** (dim - 2))
        k_ex, g_ex = 0.0, -(RADIUS ** (dim - 1)) * x / rho**dim
    return (np.abs(s_sum / s_ex - 1).max(), np.abs(k_sum - k_ex).max(),
            np.abs(g_sum - g_ex).max() / np.abs(g_ex).max(initial=1.0))  # fmt: skip


@pytest.mark.parametrize("dim", [4, 5])
@pytest.mark.parametrize("rho", [0.7, 1.3])
def test_sphere_identities(dim, rho):
    es, ek, eg = _errors(dim, rho, 1.0)
    assert es <= TOL[dim], f"N={dim} rho={rho}: single layer {es:.1e}"
    assert ek <= TOL[dim], f"N={dim} rho={rho}: double layer {ek:.1e}"
    assert eg <= TOL[dim], f"N={dim} rho={rho}: gradient {eg:.1e}"


@pytest.mark.parametrize("dim", [4, 5])
def test_error_falls_with_eta(dim):
    coarse, fine = _errors(dim, 1.3, 0.5)[0], _errors(dim, 1.3, 1.0)[0]
    assert coarse / fine >= RATIO_MIN, f"N={dim}: {coarse:.1e} -> {fine:.1e}"
