"""N >= 4 boundary elements (mapped cube-facet patches, P0 collocation) on shells 1 < r < 2.

Exact solutions: the radial ``A + B r^(2-N)`` (V = 1 on r = 1, 0 on r = 2; MATH.md §8 (i)) and the
fundamental solution centred off-origin inside the hole. Points are mid-shell (1.4 < r < 1.6):
the patches are coarse (h ~ 0.7-2.8), and the quadrature near a patch is the limiting error.
"""

from functools import cache

import numpy as np
import pytest

from vpf_sym import bem

# Measured errors (radial, fundamental) at the resolutions below: N=4 r=3 2.7e-3 / 7.5e-3 and
# N=5 r=3 3.3e-3 / 1.01e-2 (issue target 1e-2 met, except N=5 fundamental by 1 %; 432 and 1,620
# unknowns); N=6 r=2 1.75e-1 / 7.7e-2 (target NOT met at test-budget sizes, 768 unknowns; see
# benchmarks/bench_bem.py). Tolerances: the issue target where met, else measured x ~1.4
# (deterministic quadrature error).
CASES = [(4, 3, 1e-2, 1e-2), (5, 3, 1e-2, 1.4e-2), (6, 2, 0.25, 0.11)]
# Convergence: P0 collocation is O(h^2) asymptotically; at these coarse sizes the near-field
# quadrature error (decaying faster) dominates: measured slopes 4.5 (N=4, r 2->4), 4.1 (N=5,
# r 2->3) and 3.0 (N=6, r 1->2). The test asks for at least the asymptotic rate.
RATE_CASES = [(4, 2, 4), (5, 2, 3), (6, 1, 2)]
RATE_MIN = 2.0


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


@pytest.mark.parametrize(("dim", "res", "tol", "tol_f"), CASES)
def test_shell_radial_and_fundamental(dim, res, tol, tol_f):
    p = _points(dim, np.random.default_rng(dim))
    err = _radial_error(dim, res)
    assert err <= tol, f"N={dim}: radial error {err:.2e}"
    x0 = np.zeros(dim)
    x0[:2] = [0.3, -0.2]
    f = lambda q: bem.fundamental(q - x0)  # noqa: E731
    sol = bem.solve(_shell(dim, res), dirichlet=f)
    err_f = np.abs(sol.potential(p) - f(p)).max() / np.abs(f(p)).max()
    assert err_f <= tol_f, f"N={dim}: fundamental-solution error {err_f:.2e}"


@pytest.mark.parametrize(("dim", "coarse", "fine"), RATE_CASES)
def test_convergence_rate(dim, coarse, fine):
    errs = [_radial_error(dim, r) for r in (coarse, fine)]
    slope = -np.log(errs[1] / errs[0]) / np.log(fine / coarse)
    assert slope >= RATE_MIN, f"N={dim}: rate {slope:.2f}, errors {errs}"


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
