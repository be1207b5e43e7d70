"""N >= 4 boundary elements (mapped cube-facet patches, P0 and P1 collocation) on shells.

Exact solutions: the radial ``A + B r^(2-N)`` (V = 1 on r = 1, 0 on r = 2; MATH.md §8 (i)) and the
fundamental solution ``Phi(x - x0)``, ``x0 = (0.3, -0.2, 0, ...)`` inside the hole (§8 (ii)).
Points are mid-shell (1.4 < r < 1.6), 0.4 from both spheres; errors are max |V - u| / max |u|.

The radial density is constant per sphere, so P0 represents it exactly: its error measures the
quadrature alone (adaptive near field, ``_patch_quad``). The fundamental solution adds the P0
error, O(h^2) at interior points (midpoint collocation); the P1 density (``order=1``, N
unknowns per patch at Stroud's degree-2 points) errs O(h^3) there.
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
# falls at the P0 rate (test_convergence_rate). N=6 meets TOL with the P1 density (below).
POINTS = {6: 50}  # evaluation points by N (else 200)
RADIAL_CASES = [(4, 3), (5, 3), (6, 2)]
# N=5 needs res 4 (5,120 unknowns, compiled assembly ~20 s on a loaded 2-core machine)
FUNDAMENTAL_CASES = [(4, 3), (5, 4)]
P1_CASE_6D = (6, 2)  # N = 6 with the P1 density (order=1), see test_shell_fundamental_6d_p1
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
def _fundamental_errors(dim, res, order=0):
    """Max relative errors of V and (order 1 only, else NaN) grad V at mid-shell points."""
    p = _points(dim, np.random.default_rng(dim))
    x0 = np.zeros(dim)
    x0[:2] = [0.3, -0.2]
    f = lambda q: bem.fundamental(q - x0)  # noqa: E731
    sol = bem.solve(_shell(dim, res), dirichlet=f, order=order)
    if order == 0:
        v, g = sol.potential(p), None
    else:
        v, g = sol.evaluate(p)
    err = np.abs(v - f(p)).max() / np.abs(f(p)).max()
    if g is None:
        return err, np.nan
    ge = bem.fundamental_gradient(p - x0)
    return err, np.abs(g - ge).max() / np.abs(ge).max()


def _fundamental_error(dim, res, order=0):
    return _fundamental_errors(dim, res, order)[0]


@pytest.mark.parametrize(("dim", "res"), RADIAL_CASES)
def test_shell_radial(dim, res):
    err = _radial_error(dim, res)
    assert err <= TOL, f"N={dim} res={res}: radial error {err:.2e}"


@pytest.mark.parametrize(("dim", "res"), FUNDAMENTAL_CASES)
def test_shell_fundamental(dim, res):
    err = _fundamental_error(dim, res)
    assert err <= TOL, f"N={dim} res={res}: fundamental-solution error {err:.2e}"


@pytest.mark.slow
def test_shell_fundamental_6d_p1(_compiled):
    """N = 6 meets TOL with the P1 density (order=1): res 2, 4,608 unknowns, measured 9.1e-3
    (P0: 1.9e-2 at 768 and 5,832 unknowns; see the TOL note). ~2 min on a loaded 2-core machine
    (compiled assembly ~100 s of CPU)."""
    dim, res = P1_CASE_6D
    err = _fundamental_error(dim, res, 1)
    assert err <= TOL, f"N={dim} res={res} P1: fundamental-solution error {err:.2e}"


@pytest.mark.parametrize(("dim", "coarse", "fine"), RATE_CASES)
def test_convergence_rate(dim, coarse, fine):
    errs = [_fundamental_error(dim, r) for r in (coarse, fine)]
    slope = -np.log(errs[1] / errs[0]) / np.log(fine / coarse)
    assert slope >= RATE_MIN, f"N={dim}: rate {slope:.2f}, errors {errs}"


@cache
def _box_error(outer_res, box_res, order=0):
    x0 = np.array([0.1, 0.0, -0.1, 0.05])
    f = lambda q: bem.fundamental(q - x0)  # noqa: E731
    dom = bem.Domain(outer=bem.sphere(np.zeros(4), 2.0, outer_res),
                     holes=[bem.box([-0.5] * 4, [0.5] * 4, box_res)])  # fmt: skip
    sol = bem.solve(dom, dirichlet=f, order=order)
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


# P1 (order=1: discontinuous linear density, N unknowns per patch, Stroud degree-2 collocation
# points; see vpf_sym.bem._p1patch). Expected O(h^3) at interior points (the interpolant's
# patch moments are exact to degree 2); measured N=4 res 2 -> 3: 5.8e-3 -> 1.37e-3, slope 3.6.
# RATE_MIN_P1 allows 0.3 below the asymptotic 3 (as RATE_MIN for P0).
RATE_MIN_P1 = 2.7
P1_GRAD_TOL = 2.5e-2  # N = 4 res 2 gradient: measured 1.7e-2, 1.5x margin (P0: 7.2e-2)
P1_RATE_CASE = (4, 2, 3)


@pytest.fixture
def _compiled(monkeypatch):
    """order=1 runs in compiled kernels only: on even if the suite runs with VPF_SYM_JIT=0."""
    pytest.importorskip("numba")
    monkeypatch.delenv("VPF_SYM_JIT", raising=False)


def test_p1_at_least_as_accurate_as_p0_on_equal_patches(_compiled):
    """N = 4, res 2 (64 + 64 patches): P1 (512 unknowns) against P0 (128); measured V 5.8e-3 vs
    3.1e-2 (P0 at res 3, 432 unknowns: 7.9e-3), P1 grad V 1.7e-2 (P0: 7.2e-2)."""
    p1, p0 = _fundamental_error(4, 2, 1), _fundamental_error(4, 2, 0)
    assert p1 <= p0, f"P1 {p1:.2e} worse than P0 {p0:.2e}"
    assert p1 <= TOL
    assert _fundamental_errors(4, 2, 1)[1] <= P1_GRAD_TOL


def test_p1_box_hole(_compiled):
    """N = 4 box hole (affine map, flat patches, edges), res 2 both: P1 against P0 on the same
    patches; measured 7.3e-3 (512 unknowns) vs 3.6e-2 (128)."""
    errs = [_box_error(2, 2, order) for order in (0, 1)]
    assert errs[1] <= min(errs[0], BOX_TOL), f"box hole P0, P1 errors {errs}"


def test_p1_convergence_rate(_compiled):
    dim, coarse, fine = P1_RATE_CASE
    errs = [_fundamental_error(dim, r, 1) for r in (coarse, fine)]
    slope = -np.log(errs[1] / errs[0]) / np.log(fine / coarse)
    assert slope >= RATE_MIN_P1, f"P1 N={dim}: rate {slope:.2f}, errors {errs}"


P1_RADIAL_TOL = 1e-3  # N = 4 res 2: quadrature only (constant densities are exact in P1);
# measured 2.8e-4 (P0: 2.5e-4), so a 3.5x margin


def test_p1_radial_with_boundary_keys(_compiled):
    """Conditions keyed by the user's (P0) Boundary objects reach their P1 refinements."""
    dim = 4
    z = np.zeros(dim)
    outer, hole = bem.sphere(z, 2.0, 2), bem.sphere(z, 1.0, 2)
    dom = bem.Domain(outer=outer, holes=[hole])
    sol = bem.solve(dom, dirichlet={outer: 0.0, hole: 1.0}, order=1)
    assert sol.diagnostics.unknowns == dim * dom.size
    p = _points(dim, np.random.default_rng(dim))
    b = 1.0 / (1.0 - 2.0 ** (2 - dim))
    exact = -b * 2.0 ** (2 - dim) + b * np.linalg.norm(p, axis=1) ** (2 - dim)
    err = np.abs(sol.potential(p) - exact).max() / np.abs(exact).max()
    assert err <= P1_RADIAL_TOL, f"P1 radial error {err:.2e}"
