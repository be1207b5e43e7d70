"""N >= 4 boundary elements (mapped cube-facet patches, P0 collocation) on shells 1 < r < 2.

Exact solutions: the radial ``A + B r^(2-N)`` (V = 1 on r = 1, 0 on r = 2; MATH.md §8 (i)) and the
fundamental solution ``Phi(x - x0)``, ``x0 = (0.3, -0.2, 0, ...)`` inside the hole (§8 (ii)).
Points are mid-shell (1.4 < r < 1.6), 0.4 from both spheres; errors are max |V - u| / max |u|.

The radial density is constant per sphere, so P0 represents it exactly: its error measures the
quadrature alone (adaptive near field, ``_patch_quad``). The fundamental solution adds the P0
error, O(h^2) at interior points (midpoint collocation).
"""

from functools import cache

import numpy as np
import pytest

from vpf_sym import bem

TOL = 1e-2  # issue 3 target for N = 4, 5, 6, both solutions
# Measured (radial, fundamental): N=4 res 3 (432 unknowns) 1.1e-4 / 7.9e-3; N=5 res 3 (1,620)
# 2.1e-3 / 1.07e-2, res 4 (5,120) - / 4.4e-3; N=6 res 2 (768, 50 points) 4.5e-3 / 1.9e-2
# (4.6e-2 on 100 points), res 3 (5,832 unknowns, 174 s) 1.9e-2 on 100 points. The N=6 miss is
# the P0 density, not quadrature: a reference run with every integral subdivided (eta 1.0, ~100x
# the cost) gives 4.7e-2 at N=6 res 2 on 100 points, and at N=4 finer assembly rules (more
# levels, more Gauss points, larger acceptance ratio) change no digit of the error. The nodal
# flux error at the density's peak stalls (N=4: 2.2e-2 at res 3 and 4) while the interior error
# falls at the P0 rate (test_convergence_rate). N=6 is recorded as a strict xfail.
POINTS = {6: 50}  # evaluation points by N (else 200)
RADIAL_CASES = [(4, 3), (5, 3), (6, 2)]
# N=5 needs res 4 (5,120 unknowns, compiled assembly ~20 s on a loaded 2-core machine)
FUNDAMENTAL_CASES = [(4, 3), (5, 4)]
FUNDAMENTAL_XFAIL = (6, 2)  # see the TOL note
# Convergence of the fundamental-solution error (P0 collocation: O(h^2) at interior points).
# Measured slopes: N=4 res 2->4 3.3, N=5 res 3->4 3.1, N=6 res 1->2 3.2 (pre-asymptotic: the
# near-field of big patches improves faster than h^2). RATE_MIN allows 0.3 below the asymptotic 2.
RATE_CASES = [(4, 2, 4), (5, 3, 4), (6, 1, 2)]
RATE_MIN = 1.7
BOX_TOL = 1e-2  # N = 4 box hole, outer res 4, box res 4 (1,024 unknowns): measured 4.9e-3


def _shell(dim, res):
    z = np.zeros(dim)
    return bem.Domain(outer=bem.sphere(z, 2.0, res), holes=[bem.sphere(z, 1.0, res)])


def _points(dim, rng, m=None):
    m = POINTS.get(dim, 200) if m is None else m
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


@cache
def _fundamental_error(dim, res):
    p = _points(dim, np.random.default_rng(dim))
    x0 = np.zeros(dim)
    x0[:2] = [0.3, -0.2]
    f = lambda q: bem.fundamental(q - x0)  # noqa: E731
    sol = bem.solve(_shell(dim, res), dirichlet=f)
    return np.abs(sol.potential(p) - f(p)).max() / np.abs(f(p)).max()


@pytest.mark.parametrize(("dim", "res"), RADIAL_CASES)
def test_shell_radial(dim, res):
    err = _radial_error(dim, res)
    assert err <= TOL, f"N={dim} res={res}: radial error {err:.2e}"


@pytest.mark.parametrize(("dim", "res"), FUNDAMENTAL_CASES)
def test_shell_fundamental(dim, res):
    err = _fundamental_error(dim, res)
    assert err <= TOL, f"N={dim} res={res}: fundamental-solution error {err:.2e}"


@pytest.mark.xfail(strict=True, reason="N=6 P0 error 1.9e-2 at 768 and 5,832 unknowns (TOL note)")
def test_shell_fundamental_6d():
    dim, res = FUNDAMENTAL_XFAIL
    err = _fundamental_error(dim, res)
    assert err <= TOL, f"N={dim} res={res}: fundamental-solution error {err:.2e}"


@pytest.mark.parametrize(("dim", "coarse", "fine"), RATE_CASES)
def test_convergence_rate(dim, coarse, fine):
    errs = [_fundamental_error(dim, r) for r in (coarse, fine)]
    slope = -np.log(errs[1] / errs[0]) / np.log(fine / coarse)
    assert slope >= RATE_MIN, f"N={dim}: rate {slope:.2f}, errors {errs}"


@cache
def _box_error(outer_res, box_res):
    x0 = np.array([0.1, 0.0, -0.1, 0.05])
    f = lambda q: bem.fundamental(q - x0)  # noqa: E731
    dom = bem.Domain(outer=bem.sphere(np.zeros(4), 2.0, outer_res),
                     holes=[bem.box([-0.5] * 4, [0.5] * 4, box_res)])  # fmt: skip
    sol = bem.solve(dom, dirichlet=f)
    p = _points(4, np.random.default_rng(41), 100)
    return np.abs(sol.potential(p) - f(p)).max() / np.abs(f(p)).max()


def test_box_hole_in_hypersphere():
    """N = 4: box hole, data from a fundamental solution centred inside the box."""
    err = _box_error(4, 4)
    assert err <= BOX_TOL, f"box-hole error {err:.2e}"


def test_box_hole_convergence():
    """Doubling both resolutions (2 -> 4): the box edges do not spoil the P0 rate (measured 2.9)."""
    errs = [_box_error(2, 2), _box_error(4, 4)]
    slope = -np.log(errs[1] / errs[0]) / np.log(2.0)
    assert slope >= RATE_MIN, f"box rate {slope:.2f}, errors {errs}"
