"""3-D harmonic BEM band fields (box inflated with rounded edges, ellipsoid), MATH.md §7-§8.

Checked against independent answers: the Dirichlet data (exact at the table's end levels),
Hopf's ``Q_n = e_n`` on Gamma, the direct BEM solution the table was filled from, a finer
direct BEM solve (the discretisation itself), a finite-difference Laplacian (the table is a
harmonic function up to its interpolation error, where the distance-based field is not), the
single-point fast path against the vectorised one, and ``Q_n . Q_t = 0`` for the N-D LAC.

Run at a coarse resolution (the shipped resolution's accuracy, measured against a
13,696-unknown solve, is in ``benchmarks/bench_control.py``'s notes and the report).
"""

import numpy as np
import pytest

from vpf_sym.control import _band_chart, _spatial
from vpf_sym.control._capacity import box_capacity_bounds, box_level_flux
from vpf_sym.control.fields import C_V1N, NdLac, OffsetBandField
from vpf_sym.control.obstacles import Box

DELTA, DELTA_D = 0.1, 0.04
EXACT = 1e-12  # boundary values and Hopf: the table holds them at its end levels (rounding)
FAST_PATH = 1e-12  # scalar vs vectorised evaluation: same formulas, operation order only
# Table vs the direct BEM it was filled from (interpolation error only; coarse test table:
# flat pieces DELTA/2, 3 cells per rounded edge, 11 graded levels): measured max |V1n| 1.8e-2
# (box), 8.5e-3 (ellipsoid); |Q_n| max 8.1e-2, median 8.6e-3 (box); ~2x margins.
V_TABLE_TOL = 4e-2
QN_TABLE_MAX, QN_TABLE_MEDIAN = 0.16, 2e-2
# Coarse field vs a finer direct BEM (rounded edges and flat cells 2x finer; > 2x unknowns):
# the coarse P0 mesh's own error dominates; measured max |V1n| 2.1e-2 (box), 1.1e-2
# (ellipsoid), median |Q_n| 1.5e-2 (box), 2.5e-3 (ellipsoid); ~2x margins. The shipped
# resolution is more accurate (benchmarks/bench_control.py notes).
V_FINE_TOL = 4e-2
QN_FINE_MEDIAN = 3e-2
# FD Laplacian of V1n (step DELTA/10) over rounded edges and corners, scaled by delta^2/C: the
# direct BEM (exactly harmonic) gives the FD truncation error, measured median 9e-3; the
# table adds its interpolation error in second derivatives, measured median 3.8e-2 (box),
# 5.1e-3 (ellipsoid); 3x margin. The distance-based field has delta/(rho+q) >= 1.35 there.
LAPLACE_MEDIAN = 0.1
DISTANCE_CURVATURE = 1.2  # lower bound of delta/(rho + q) at the test points (q <= 0.65 delta)


@pytest.fixture(scope="module", params=["box", "ellipsoid"])
def spatial(request, coarse_spatial_field):
    return coarse_spatial_field(request.param, DELTA, DELTA_D)


def _band_points(f, rng, m: int, q_lo: float, q_hi: float, edges: bool = False):
    """Points ``X(face, u, q)`` (m, 3) at random faces, chart coordinates and levels in
    ``[q_lo, q_hi] * delta``; ``edges``: only over rounded edges and corners (boxes)."""
    qs = rng.uniform(q_lo, q_hi, m) * f.delta
    faces = rng.integers(0, 6, m)
    u = np.empty((m, 2))
    for k in range(m):
        i = faces[k] // 2
        ax = [f.axes[(i + 1) % 3], f.axes[(i + 2) % 3]]
        u[k] = [rng.uniform(a.breaks[0], a.breaks[3]) for a in ax]
        if edges:  # move the first coordinate onto an arc piece
            a = ax[0]
            u[k, 0] = rng.uniform(a.breaks[2], a.breaks[3]) if rng.random() < 0.5 else \
                rng.uniform(a.breaks[0], a.breaks[1])
    x = np.empty((m, 3))
    for face in range(6):
        sel = faces == face
        x[sel] = f.chart.points(face, u[sel], qs[sel])
    return x


def _unit(g):
    return g / np.linalg.norm(g, axis=1)[:, None]


def test_boundary_values_and_hopf(spatial):
    f = spatial
    rng = np.random.default_rng(0)
    on, out = _band_points(f, rng, 200, 0.0, 0.0), _band_points(f, rng, 200, 1.0, 1.0)
    dd = _band_points(f, rng, 100, DELTA_D / DELTA, DELTA_D / DELTA)
    np.testing.assert_allclose(f.signed_distance(on), 0.0, atol=1e-9)
    np.testing.assert_allclose(f.V1n(on), 1.0, atol=EXACT)
    np.testing.assert_allclose(f.V1n(out), 0.0, atol=EXACT)
    np.testing.assert_allclose(f.V2n(out), 0.0, atol=EXACT)
    np.testing.assert_allclose(f.V2n(dd), 1.0, atol=EXACT)
    assert f.diagnostics["gamma_slope"] < 0  # V1n decreases at both ends of every column
    for x in (on, out):
        e = f.region.closest(x)[2]
        np.testing.assert_allclose(f.Qn(x), e, atol=1e-9, err_msg="Q_n = e_n (Hopf)")


def test_table_vs_direct_bem_and_fast_path(spatial):
    f = spatial
    rng = np.random.default_rng(1)
    x = _band_points(f, rng, 300, 0.1, 0.8)  # off the chords of the coarse outer mesh
    V, G = f.sol_v1n.evaluate(x)
    assert np.max(np.abs(f.V1n(x) - V)) < V_TABLE_TOL
    err = np.linalg.norm(f.Qn(x) - _unit(-G), axis=1)
    assert np.max(err) < QN_TABLE_MAX and np.median(err) < QN_TABLE_MEDIAN
    many = f.sample(x[:60])
    for k in range(60):
        one = f.sample(x[k : k + 1])
        for name in ("q", "Qn", "V2n", "V2t"):
            np.testing.assert_allclose(getattr(one, name)[0], getattr(many, name)[k],
                                       atol=FAST_PATH, err_msg=name)


def test_table_vs_finer_direct_bem(spatial):
    """The coarse field against a direct solve on a 2x finer mesh of the same surfaces."""
    f = spatial
    if isinstance(f.chart, _band_chart.BoxChart):
        axes = f.chart.axes(0.75 * DELTA, 2)
    else:
        axes = [_band_chart.Axis(np.array([-1.0, -1 / 3, 1 / 3, 1.0]), np.full(3, 3))] * 3
    fine = _spatial._solve(f.chart, axes, 0.0, DELTA, 1.0)
    assert fine.diagnostics.unknowns > 2 * f.sol_v1n.diagnostics.unknowns
    x = _band_points(f, np.random.default_rng(2), 300, 0.15, 0.8)
    V, G = fine.evaluate(x)
    assert np.max(np.abs(f.V1n(x) - V)) < V_FINE_TOL
    assert np.median(np.linalg.norm(f.Qn(x) - _unit(-G), axis=1)) < QN_FINE_MEDIAN


def test_laplacian_vanishes_where_the_distance_field_is_not_harmonic(spatial):
    f = spatial
    rng = np.random.default_rng(3)
    x = _band_points(f, rng, 80, 0.35, 0.65, edges=isinstance(f.region, Box))
    h = DELTA / 10
    lap = -6.0 * f.V1n(x)
    for j in range(3):
        dx = np.zeros(3)
        dx[j] = h
        lap = lap + f.V1n(x + dx) + f.V1n(x - dx)
    scaled = np.abs(lap) / h**2 * DELTA**2  # C = 1
    assert np.median(scaled) < LAPLACE_MEDIAN
    if isinstance(f.region, Box):  # the distance field's levels are curved here
        q = f.signed_distance(x)
        assert np.min(DELTA / (f.rho + q)) > DISTANCE_CURVATURE > 4 * LAPLACE_MEDIAN


def test_lac_is_orthogonal_to_qn(spatial):
    f = spatial
    x = _band_points(f, np.random.default_rng(4), 100, 0.05, 0.95)
    g = np.array([0.0, 0.0, 1.0])
    lac = NdLac(x[0], x[1], "projected", x[:20], np.zeros(20), 0.05, 0.05, g=g)
    for pts in (x, x[:1]):
        smp = f.with_lac(lac).sample(pts)
        assert np.max(np.abs(np.sum(smp.Qn * smp.Qt, axis=1))) < EXACT


def test_gamma_samples_lie_on_gamma(spatial):
    """Partition/gain samples of Gamma (random and projected key points) sit on q_n = 0, i.e.
    on the inflated surface for the box (rho > 0), with the outward normal."""
    from vpf_sym.control.gains import gamma_samples

    f = spatial
    p, n, _ = gamma_samples(f, 40, np.random.default_rng(2), include=f.chart.center[None] + 0.5)
    np.testing.assert_allclose(f.signed_distance(p), 0.0, atol=1e-9)
    np.testing.assert_allclose(f.region.closest(p)[2], n, atol=1e-9)
    assert len(p) == 41


def test_box_chart_round_trip():
    """``coords(X(f, u, q)) = (f, u)`` and ``q_n(X) = q`` on every piece of the box chart, and
    the analytic chart gradients match central differences."""
    ch = _band_chart.BoxChart(np.array([0.0, -0.2, 0.1]), np.array([0.3, 0.2, 0.3]), 0.01, 0.06)
    axes = ch.axes(0.05, 3)
    reg = Box((0.0, -0.2, 0.1), (0.3, 0.2, 0.3))
    rng = np.random.default_rng(5)
    for face in range(6):
        i = face // 2
        a, b = axes[(i + 1) % 3], axes[(i + 2) % 3]
        u = np.stack([rng.uniform(a.breaks[0], a.breaks[3], 50),
                      rng.uniform(b.breaks[0], b.breaks[3], 50)], axis=1)
        q = 0.07
        x = ch.points(face, u, q)
        np.testing.assert_allclose(reg.signed_distance(x) - ch.rho, q, atol=1e-12)
        fc, u2, gu = ch.coords(x, None)
        inner = np.all(np.abs(u2 - u) < 1e-9, axis=1)  # faces agree off the chart seams
        assert np.all(fc[inner] == face) and inner.mean() > 0.95
        h = 1e-7
        for j in range(3):
            dx = np.zeros(3)
            dx[j] = h
            fd = (ch.coords(x + dx, None)[1] - ch.coords(x - dx, None)[1]) / (2 * h)
            np.testing.assert_allclose(gu[inner, :, j], fd[inner], atol=1e-5)


# Capacity (Gauss): the flux of grad V1n through any level is C cap, and cap lies between the
# rigorous Thomson / Dirichlet bounds (vpf_sym.control._capacity; bracket 7.70-8.68 here). The
# flux of an approximate field deviates by its gradient error, which the coarse test table keeps
# within ~2 % (V_FINE_TOL above); Monte Carlo adds CAP_SIGMAS standard errors (~0.3 % each).
# Measured: 8.12-8.16 at the shipped resolution, level to level within 0.5 %.
CAP_SAMPLES, CAP_SIGMAS, CAP_FIELD_REL = 4000, 4.0, 2e-2


@pytest.mark.parametrize("spatial", ["box"], indirect=True)  # the bounds are for boxes
def test_box_flux_is_level_independent_and_within_the_capacity_bounds(spatial):
    """A check that needs no reference solve: it fails for a field that is not harmonic (the
    distance field's flux grows with the level's area) or whose BEM solution is weak."""
    f = spatial
    assert isinstance(f.region, Box)
    lo_b, up_b = box_capacity_bounds(f.region.lower, f.region.upper, f.rho, f.delta)
    rng = np.random.default_rng(8)
    fluxes = []
    for t in (0.25, 0.5, 0.75):
        flux, se = box_level_flux(f.grad_V1n, f.region.lower, f.region.upper, f.rho,
                                  t * f.delta, CAP_SAMPLES, rng)
        flux /= C_V1N
        slack = CAP_SIGMAS * se / C_V1N + CAP_FIELD_REL * flux
        assert lo_b - slack < flux < up_b + slack, (t, flux, lo_b, up_b)
        fluxes.append(flux)
    assert np.ptp(fluxes) < 2 * CAP_FIELD_REL * np.mean(fluxes), fluxes
    dist = OffsetBandField(f.region, f.delta, f.delta_d, rho=f.rho)  # V1n linear in q_n
    d_in, _ = box_level_flux(dist.grad_V1n, f.region.lower, f.region.upper, f.rho,
                             0.25 * f.delta, CAP_SAMPLES, rng)
    d_out, _ = box_level_flux(dist.grad_V1n, f.region.lower, f.region.upper, f.rho,
                              0.75 * f.delta, CAP_SAMPLES, rng)
    assert d_out > (1 + 4 * CAP_FIELD_REL) * d_in  # its flux grows with the area: the check bites
