"""Band fields: boundary values, Hopf, BEM interpolation error, LAC orthogonality, N-D ball vs the
exact shell solution, cache rebuilds only the changed obstacle, u_l zero/continuous/bounded."""

import numpy as np
import pytest

from vpf_sym import bem
from vpf_sym.control import _planar
from vpf_sym.control.bands import band_field, clear_cache
from vpf_sym.control.fields import RadialBandField, projected_goal
from vpf_sym.control.obstacles import Ball
from vpf_sym.control.steering import ObstacleSteering
from vpf_sym.scenario import Obstacle

SLAB = Obstacle(shape="box", lower=(0.6, 0.8), upper=(3.0, 1.2), band=0.3, name="slab")
V_INTERP_TOL = 2e-3  # grid interpolation of V1n vs direct BEM (measured 5.7e-4, at the corners)
QN_TOL = 1.5e-2  # direction of Q_n vs direct BEM, >= 2 panel lengths from both boundaries
#                  (measured max 5.9e-3 next to the corner arcs; median 1.7e-6)
HOPF_TOL = 1e-9  # Q_n = e_n on Gamma holds on the grid to rounding (V_s = 0 on q = 0)
QT_ORTHO_TOL = 2e-2  # mixed BEM vs exact R90 relation (measured 5.2e-3)
EXACT = 1e-12


@pytest.fixture(scope="module")
def slab():
    return band_field(SLAB, 2)


def test_boundary_values_and_hopf(slab):
    crv = slab.curve
    s = np.linspace(0, crv.period, 300, endpoint=False)
    on = crv.point(s, np.zeros_like(s))
    out = crv.point(s, np.full_like(s, slab.delta))
    np.testing.assert_allclose(slab.V1n(on), 1.0, atol=EXACT)
    np.testing.assert_allclose(slab.V1n(out), 0.0, atol=EXACT)
    np.testing.assert_allclose(slab.V2n(out), 0.0, atol=EXACT)
    _, n = crv.frame(s)
    np.testing.assert_allclose(slab.Qn(on), n, atol=HOPF_TOL)
    # e_n of the region (the box) equals Q_n on Gamma (Gamma = box inflated by rho)
    np.testing.assert_allclose(slab.region.normal(on), n, atol=1e-9)


def test_interpolation_vs_direct_bem(slab):
    rng = np.random.default_rng(0)
    hp = slab.delta / _planar.PANELS_PER_BAND  # BEM panel length
    s = rng.uniform(0, slab.curve.period, 3000)
    q = rng.uniform(2 * hp, slab.delta - 2 * hp, 3000)
    x = slab.curve.point(s, q)
    V, G = slab.sol_v1n.evaluate(x)
    assert np.max(np.abs(slab.V1n(x) - V)) < V_INTERP_TOL
    qn = -G / np.linalg.norm(G, axis=1)[:, None]
    err = np.linalg.norm(slab.Qn(x) - qn, axis=1)
    assert np.max(err) < QN_TOL


def test_lac_orthogonality_measured(slab):
    s = np.linspace(0, slab.curve.period, 48, endpoint=False)
    fld = slab.with_lac([2.0, 0.77], [0.57, 0.8], s, np.zeros_like(s), check=True)
    assert "lac_orthogonality" not in slab.with_lac([2.0, 0.77], [0.57, 0.8], s,
                                                    np.zeros_like(s)).diagnostics
    d = fld.diagnostics
    assert d["lac_points"] > 300
    assert d["lac_orthogonality"] < QT_ORTHO_TOL
    assert d["lac_orientation"] > 1 - QT_ORTHO_TOL  # BEM Q_t points toward rho_r
    rng = np.random.default_rng(1)
    x = fld.curve.point(rng.uniform(0, fld.curve.period, 500), rng.uniform(0, 0.3, 500))
    smp = fld.sample(x)
    assert np.max(np.abs(np.sum(smp.Qn * smp.Qt, axis=1))) < EXACT  # used field: exact R90


@pytest.mark.parametrize("dim", [2, 3, 6])
def test_radial_field_matches_shell_and_lac_orthogonal(dim):
    ball = Ball(tuple(np.zeros(dim)), 1.0)
    f = RadialBandField(ball, 0.5, 0.2)
    rng = np.random.default_rng(dim)
    u = rng.normal(size=(200, dim))
    u /= np.linalg.norm(u, axis=1)[:, None]
    r = rng.uniform(1.0, 1.5, 200)
    x = u * r[:, None]
    if dim == 2:
        B = 1 / np.log(1 / 1.5)
        exact = B * (np.log(r) - np.log(1.5))
    else:
        B = 1 / (1 - 1.5 ** (2 - dim))
        exact = B * (r ** (2 - dim) - 1.5 ** (2 - dim))
    np.testing.assert_allclose(f.V1n(x), exact, atol=EXACT)
    np.testing.assert_allclose(f.Qn(x), u, atol=EXACT)
    g = u[0]
    qt = projected_goal(f.Qn(x), g, 0.05)
    assert np.max(np.abs(np.sum(qt * f.Qn(x), axis=1))) < EXACT


@pytest.mark.parametrize("dim, res, tol", [(2, 64, 1e-9), (3, 6, 3e-2)])
def test_bem_reproduces_radial_field(dim, res, tol):
    """vpf_sym.bem on the shell matches the exact field the controller uses for balls.

    Tolerances: 2-D Nystrom on a circle is spectral (measured 5e-12); 3-D flat P0 triangles at
    resolution 6 are O(h^2) (measured 1.8e-2, 6.4e-3 at resolution 10).
    """
    c = np.zeros(dim)
    dom = bem.Domain(outer=bem.sphere(c, 1.5, res), holes=[bem.sphere(c, 1.0, res)])
    sol = bem.solve(dom, dirichlet={"outer": 0.0, "holes": 1.0})
    f = RadialBandField(Ball(tuple(c), 1.0), 0.5, 0.2)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(100, dim))
    u /= np.linalg.norm(u, axis=1)[:, None]
    x = u * rng.uniform(1.1, 1.4, 100)[:, None]
    V, G = sol.evaluate(x)
    assert np.max(np.abs(V - f.V1n(x))) < tol
    assert np.max(np.linalg.norm(G - f.grad_V1n(x), axis=1)) < 2 * tol


def test_cache_rebuilds_only_changed_obstacle():
    clear_cache()
    # small shapes relative to the band keep the BEM cheap (panels ~ perimeter / band)
    a = Obstacle(shape="box", lower=(0.0, 0.0), upper=(0.5, 0.25), band=0.3, name="a")
    b = Obstacle(shape="polygon", vertices=((3, 0), (3.6, 0), (3.3, 0.6)), band=0.3, name="b")
    c = Obstacle(shape="ellipsoid", center=(0.0, 3.0), semi_axes=(0.5, 0.25), band=0.3, name="c")
    n0 = _planar.SOLVES[0]
    fa, _ = band_field(a, 2), band_field(b, 2)
    assert _planar.SOLVES[0] - n0 == 4  # V1n and V2n per obstacle
    n1 = _planar.SOLVES[0]
    assert band_field(a, 2) is fa  # unchanged obstacle: cached
    band_field(c, 2)  # scene [a, c]: b deleted, c added
    assert _planar.SOLVES[0] - n1 == 2


def test_force_zero_outside_continuous_bounded(slab):
    gains = {"alpha1": 2.0, "c_qdot": 5.0, "alpha2": 3.0, "v_sat": 1.0, "d_c": 5.0}
    s_grid = np.linspace(0, slab.curve.period, 48, endpoint=False)
    fld = slab.with_lac([2.0, 0.77], [0.57, 0.8], s_grid, np.zeros_like(s_grid))
    for mode in ("spf", "vpf", "blind"):
        st = ObstacleSteering(SLAB, fld, mode, gains, None, "task", 2)
        rng = np.random.default_rng(4)
        s = rng.uniform(0, fld.curve.period, 400)
        v = rng.normal(size=(400, 2)) * 2
        outside = fld.curve.point(s, rng.uniform(0.3 + 1e-9, 1.0, 400))
        assert np.all(st.force(outside, v) == 0.0)
        for eps in (1e-3, 1e-5, 1e-7):  # limit from inside -> 0 at Gamma_delta
            near = fld.curve.point(s, np.full(400, 0.3 - eps))
            assert np.max(np.linalg.norm(st.force(near, v), axis=1)) < 60 * eps + 1e-9
        inside = fld.curve.point(s, rng.uniform(-0.05, 0.3, 400))
        assert np.max(np.linalg.norm(st.force(inside, v), axis=1)) <= st.max_force + 1e-12


@pytest.mark.parametrize(
    "obstacle",
    [
        Obstacle(shape="ellipsoid", center=(0.0, 3.0), semi_axes=(0.5, 0.25), band=0.3, name="c"),
        Obstacle(shape="polygon", vertices=((0, 0), (2, 0), (2, 2), (1, 1.2), (0, 2)), band=0.2,
                 name="notch"),  # nonconvex: reentrant corner filleted
    ],
)
def test_other_shapes_vs_direct_bem(obstacle):
    """Ellipse (periodic grid) and a nonconvex polygon (fillet): boundary values, Hopf, and
    the interpolant vs direct BEM (measured 1.3e-4 and 4.6e-3 in direction)."""
    f = band_field(obstacle, 2)
    s = np.linspace(0, f.curve.period, 200, endpoint=False)
    np.testing.assert_allclose(f.V1n(f.curve.point(s, np.zeros_like(s))), 1.0, atol=EXACT)
    np.testing.assert_allclose(f.V1n(f.curve.point(s, np.full_like(s, f.delta))), 0.0, atol=EXACT)
    np.testing.assert_allclose(f.Qn(f.curve.point(s, np.zeros_like(s))), f.curve.frame(s)[1],
                               atol=HOPF_TOL)
    rng = np.random.default_rng(5)
    hp = f.delta / _planar.PANELS_PER_BAND
    x = f.curve.point(rng.uniform(0, f.curve.period, 600),
                      rng.uniform(2 * hp, f.delta - 2 * hp, 600))
    V, G = f.sol_v1n.evaluate(x)
    assert np.max(np.abs(f.V1n(x) - V)) < V_INTERP_TOL
    qn = -G / np.linalg.norm(G, axis=1)[:, None]
    assert np.max(np.linalg.norm(f.Qn(x) - qn, axis=1)) < QN_TOL
