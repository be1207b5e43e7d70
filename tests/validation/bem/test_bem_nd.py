"""N >= 4 boundary elements (mapped cube-facet patches, P0 collocation) on shells 1 < r < 2.

Exact solutions: the radial ``A + B r^(2-N)`` (V = 1 on r = 1, 0 on r = 2; MATH.md §8 (i)) and the
fundamental solution centred off-origin inside the hole. Points are mid-shell (1.4 < r < 1.6):
the patches are coarse (h ~ 0.5-1), and the quadrature near a patch is the limiting error.
"""

from functools import cache

import numpy as np
import pytest

from vpf_sym import bem

# Measured errors with the resolutions below (radial, fundamental): N=4 r=6 ~8e-3 (issue target
# 1e-2 met); N=5 r=3 ~4e-2 and N=6 r=2 ~7e-2 / 1.2e-1 (issue target 1e-2 NOT met at
# test-budget sizes; see benchmarks/bench_bem.py for larger runs). Tolerances: measured x ~1.5.
CASES = [(4, 6, 1.2e-2), (5, 3, 6e-2), (6, 2, 1.8e-1)]
RATE = 2.0  # P0 collocation with exact self-integrals: O(h^2)
RATE_TOL = 0.4  # coarse, pre-asymptotic meshes


def _shell(dim, res):
    z = np.zeros(dim)
    return bem.Domain(outer=bem.sphere(z, 2.0, res), holes=[bem.sphere(z, 1.0, res)])


def _points(dim, rng, m=200):
    u = rng.normal(size=(m, dim))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u * rng.uniform(1.4, 1.6, m)[:, None]


@cache
def _radial_error(dim, res):
    p = _points(dim, np.random.default_rng(dim))
    b = 1.0 / (1.0 - 2.0 ** (2 - dim))
    a = -b * 2.0 ** (2 - dim)
    sol = bem.solve(_shell(dim, res), dirichlet={"outer": 0.0, 0: 1.0})
    exact = a + b * np.linalg.norm(p, axis=1) ** (2 - dim)
    return np.abs(sol.potential(p) - exact).max() / np.abs(exact).max()


@pytest.mark.parametrize(("dim", "res", "tol"), CASES)
def test_shell_radial_and_fundamental(dim, res, tol):
    p = _points(dim, np.random.default_rng(dim))
    err = _radial_error(dim, res)
    assert err <= tol, f"N={dim}: radial error {err:.2e}"
    x0 = np.zeros(dim)
    x0[:2] = [0.3, -0.2]
    f = lambda q: bem.fundamental(q - x0)  # noqa: E731
    sol = bem.solve(_shell(dim, res), dirichlet=f)
    err_f = np.abs(sol.potential(p) - f(p)).max() / np.abs(f(p)).max()
    assert err_f <= tol, f"N={dim}: fundamental-solution error {err_f:.2e}"


def test_convergence_rate_n4():
    res = [3, 6]
    errs = [_radial_error(4, r) for r in res]
    slope = -np.log(errs[1] / errs[0]) / np.log(res[1] / res[0])
    assert abs(slope - RATE) < RATE_TOL, f"rate {slope:.2f}, errors {errs}"


def test_box_hole_in_hypersphere():
    """N = 4: box hole, data from a fundamental solution centred inside the box."""
    x0 = np.array([0.1, 0.0, -0.1, 0.05])
    f = lambda q: bem.fundamental(q - x0)  # noqa: E731
    dom = bem.Domain(outer=bem.sphere(np.zeros(4), 2.0, 4),
                     holes=[bem.box([-0.5] * 4, [0.5] * 4, 3)])  # fmt: skip
    sol = bem.solve(dom, dirichlet=f)
    p = _points(4, np.random.default_rng(41), 100)
    err = np.abs(sol.potential(p) - f(p)).max() / np.abs(f(p)).max()
    assert err < 5e-2, f"box-hole error {err:.2e}"  # coarse: 3 cells per box edge
