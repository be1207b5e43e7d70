"""Mirror solves against exact answers, on the level-map surfaces of the N-D band fields.

Dirichlet data of an even harmonic function, ``u = 1 + sum_j a_j (x_j - c_j)^2`` with
``sum_j a_j = 0`` (even under every reflection about ``c``, so the mirror solve applies), on
both boundaries of a band; the BEM value at band points is compared with ``u`` itself (an
exact answer independent of the shape). Cases: a 4-D rounded box (the exact parallel surfaces
of :mod:`vpf_sym.bem._levelmaps`, rho = 0.1 delta as in the band fields, edges on cell
boundaries), P0 and P1; a 6-D sphere shell, P0 at two resolutions (convergence).
"""

import numpy as np
import pytest

from vpf_sym import bem
from vpf_sym.bem import _fareval, _patches, _regions
from vpf_sym.bem._levelmaps import RoundedBoxLevel, RoundedBoxMap, rounded_box_counts
from vpf_sym.bem._mirror import solve_mirror
from vpf_sym.bem.shapes import _patches_boundary

pytest.importorskip("numba")

# 4-D rounded box, 200 band points 0.1 <= q/delta <= 0.9, error / max|u| (O(h^2) discretisation
# of the coarse band mesh, 4 cells per facet axis): measured P0 1.2e-2, P1 5.7e-3; 1.5x margin
BOX4_TOL = {0: 1.8e-2, 1: 9e-3}
# 6-D sphere shell 1 < r < 2, 100 points 1.15 < r < 1.85: measured res 2 1.0e-1, res 4 1.8e-2
# (P0, error ~ h^2.5); res 4 must be below 2.5e-2 and below a third of res 2 (rate >= 1.6)
SPHERE6_TOL = 2.5e-2
RATE_FACTOR = 3.0
DELTA, RHO = 0.3, 0.03


@pytest.fixture(autouse=True)
def _kernels_on(monkeypatch):
    monkeypatch.delenv(_fareval.ENV_SWITCH, raising=False)


def _quadratic(c: np.ndarray):
    a = np.array([1.0, -0.5, 0.7, -1.2, 0.4, -0.4])[: len(c)]
    a[-1] -= a.sum()
    return lambda x: 1.0 + ((x - c) ** 2) @ a


def _band_points(level, c: np.ndarray, rng, m: int) -> np.ndarray:
    """Points on random rays from ``c`` at random levels 0.1 delta .. 0.9 delta (bisection)."""
    d = rng.normal(size=(m, len(c)))
    d /= np.linalg.norm(d, axis=1)[:, None]
    target = rng.uniform(0.1, 0.9, m) * DELTA
    t0, t1 = np.zeros(m), np.full(m, 5.0)
    for _ in range(60):
        tm = 0.5 * (t0 + t1)
        out = level(c + d * tm[:, None]) > target
        t1, t0 = np.where(out, tm, t1), np.where(out, t0, tm)
    return c + d * t0[:, None]


@pytest.mark.parametrize("order", [0, 1])
def test_rounded_box_4d_mirror_against_a_harmonic_quadratic(order):
    rng = np.random.default_rng(1)
    n = 4
    c = rng.uniform(-0.2, 0.2, n)
    half = np.array([0.3, 0.25, 0.35, 0.3])
    lo, hi = c - half, c + half

    def surf(r):
        counts, b = rounded_box_counts(lo, hi, r, 0.4, 1)  # 2 flat + 2 arc cells per axis
        return _patches_boundary(n, counts, RoundedBoxMap(lo, hi, r, b),
                                 RoundedBoxLevel(lo, hi, r), orthant=True)

    u = _quadratic(c)
    dom = bem.Domain(outer=surf(RHO + DELTA), holes=[surf(RHO)])
    sol = solve_mirror(dom, c, dirichlet=u, order=order)
    x = _band_points(RoundedBoxLevel(lo, hi, RHO).level, c, rng, 200)
    ex = u(x)
    err = np.abs(sol.potential(x) - ex).max() / np.abs(ex).max()
    assert err < BOX4_TOL[order]


def test_sphere_6d_mirror_converges_to_a_harmonic_quadratic():
    n = 6
    c = np.array([0.1, -0.2, 0.3, 0.05, 0.0, 0.1])
    u = _quadratic(c)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(100, n))
    d /= np.linalg.norm(d, axis=1)[:, None]
    x = c + d * rng.uniform(1.15, 1.85, 100)[:, None]
    ex = u(x)
    errs = {}
    for res in (2, 4):
        def shell(r, res=res):
            return _patches_boundary(n, np.full(n, res), _patches.sphere_map(c, np.full(n, r)),
                                     _regions.Ball(c, r), orthant=True)
        sol = solve_mirror(bem.Domain(outer=shell(2.0), holes=[shell(1.0)]), c, dirichlet=u)
        errs[res] = np.abs(sol.potential(x) - ex).max() / np.abs(ex).max()
    assert errs[4] < SPHERE6_TOL
    assert errs[4] * RATE_FACTOR < errs[2]
