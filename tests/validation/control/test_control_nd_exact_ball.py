"""Exact-answer check of the whole N-D table pipeline on a ball, everywhere in the band.

An ellipsoid with equal semi-axes ``R`` is a ball, whose band fields are known in closed form
(MATH.md [3]-[4] with Dirichlet data ``C`` on ``Gamma`` (``r = R``), 0 on ``Gamma_delta``
(``r = R_d = R + delta``); the N-D fundamental solution ``r^(2-N)``)::

    V1n = C (r^(2-N) - R_d^(2-N)) / (R^(2-N) - R_d^(2-N)),   Q_n = e_r,
    V2n = (r^(2-N) - R_d^(2-N)) / ((R + delta_d)^(2-N) - R_d^(2-N))   on [delta_d, delta].

:func:`~vpf_sym.control._spatial_nd.build_nd_field` is called directly on such an
:class:`~vpf_sym.control.obstacles.Ellipsoid` (``bands.band_field`` would take the radial
shortcut for a ball): BEM on the parallel-ellipsoid level maps, the folded ray chart, the
sparse-grid (combination technique) fill at the shipped ``SPARSE[5]`` and the cubic Lagrange
sampling, in 5-D. The 6-D ball (``SPARSE[6] = 3``) is measured in
``benchmarks/bench_control.py --exact 5 6`` (its 6-D BEM solve is over this file's budget).

Error model behind the tolerances. On a ball every level of the chart is a sphere, so the exact
field is constant on each table level: a table filled with exact values is exact in the chart
coordinates and errs only by the cubic interpolation across the 7 graded levels
(``E_level``, measured here with the exact field as input). The BEM table differs from it by
the interpolant of the node errors ``e = F_bem - F_exact`` (the table is linear in its node
values), whose size is ``E_node`` (the BEM at the sparse nodes) and, after the combination
technique fills the other nodes, ``E_table``; all three are measured in the test, not
hard-coded. ``Q_n``'s angle to ``e_r`` is ``atan(|grad_t V| / |dV/dr|)`` with ``grad_t`` the
tangential part, which only ``e`` produces (the exact table gives ``Q_n = e_r`` to 1e-6 deg).
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.control import _sparse_table as T
from vpf_sym.control import _spatial_nd as S
from vpf_sym.control.fields import C_V1N
from vpf_sym.control.obstacles import Ellipsoid

N = 5
R, DELTA, DELTA_D = 0.4, 0.3, 0.12
BINS = np.array([0.0, 0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])  # q/delta
POINTS_PER_BIN = 60
END_TOL = 1e-9  # the end levels are table constants: rounding only
EXACT_ANGLE = 1e-5  # [deg] Q_n of the exact-input table: its tangential part is rounding
K_V = 3.0  # |V1n - exact| / C <= E_level + K_V E_table_or_node: the cubic's Lebesgue factor
# (1.25 mid, 1.63 end interval per axis) applied to a node-error field that is smooth on the
# table scale is ~1; K_V = 3 covers that and the rest of the sparse fill (~1.8 E_node seen)
K_Q = 20.0 / 3.0  # tan(angle) |dV/dr| <= K_Q E_table C max_j |grad u_j| / du: Lebesgue
# constant of d/du of the 4-point stencil on its end interval (6.67; 2.33 in the middle) on
# the node errors, the value weights of the other axes summing to ~1 on a smooth error field
V_CAP = 1e-2  # absolute |V1n - exact| / C anywhere in the band (the model gives ~5e-3)
ANGLE_CAP = 10.0  # [deg] absolute Q_n angle anywhere (~7 deg seen near Gamma_delta)
NEAR_ANGLE = 2.0  # [deg] Q_n angle for q_n < 0.1 delta, where the PPC acts hardest: the
# tangential gradient vanishes on Gamma (constant end level) and |dV/dr| is largest there
HOPF_SLOPE = 20.0  # [deg] angle / (q_n/delta) for q_n < 0.01 delta: linear growth off Gamma
# (the tangential derivative of the table is O(s) from its constant end level; ~7 seen)
V2_CAP = 2e-2  # |V2n - exact| on [delta_d, delta]: 5 levels over a narrower band, same model
MONO_STEPS = 61  # samples per ray for the monotonicity check
CAPACITY_TOL = 1e-2  # relative error of the flux of grad V1n through a level sphere (the
# condenser's capacity, exact (N-2) |S^(N-1)| C / (R^(2-N) - R_d^(2-N))): the radial slope's
# error (<= 5e-2 pointwise up to 0.9 delta, ~2e-3 mean) averages over the sphere
CAPACITY_TOL_OUTER = 3e-2  # the same at 0.95 delta: the last level interval carries the BEM's
# node error next to Gamma_delta (pointwise radial slope error up to 0.17 there; 1.5e-2 seen)


def _vexact(r: np.ndarray, inner: float, value: float) -> np.ndarray:
    rd = R + DELTA
    return value * (r ** (2 - N) - rd ** (2 - N)) / (inner ** (2 - N) - rd ** (2 - N))


def _dvdr(r: np.ndarray) -> np.ndarray:
    rd = R + DELTA
    return -C_V1N * (N - 2) * r ** (1 - N) / (R ** (2 - N) - rd ** (2 - N))


class _Exact:
    """Stand-in for the BEM solution: the closed-form V1n (``represent`` as in bem)."""

    def represent(self, x, gradient=False):
        return _vexact(np.linalg.norm(x, axis=1), R, C_V1N), None


@pytest.fixture(scope="module")
def ball():
    region = Ellipsoid((0.0,) * N, (R,) * N, name="ball5")
    f = S.build_nd_field(region, DELTA, DELTA_D, 0.0)
    levels = S._qlevels(S.NQ, 0.0, DELTA, f.kappa1)
    f_exact = S.NdSpatialBandField(region, DELTA, DELTA_D, 0.0, f.chart,
                                   S._table(_Exact(), f.chart, levels, C_V1N, S.SPARSE[N]),
                                   f.F2, f.kappa1, f.kappa2, f.sol_v1n, f.sol_v2n)
    exact_nodes = _vexact(R + levels, R, C_V1N)  # every node of level k lies on r = R + q_k
    err = (f.F1 - exact_nodes) / C_V1N
    n1 = int(f.chart.sizes[0])
    mask = T.sparse_mask([n1] * (N - 1), [int(f.chart.cells[0][0])] * (N - 1),
                         S.SPARSE[N]).ravel()
    e_node = float(np.max(np.abs(err[:, mask])))
    e_table = float(np.max(np.abs(err)))
    rng = np.random.default_rng(41)
    qs = np.concatenate([rng.uniform(a, b, POINTS_PER_BIN)
                         for a, b in zip(BINS[:-1], BINS[1:], strict=True)])
    d = rng.normal(size=(len(qs), N))
    d /= np.linalg.norm(d, axis=1)[:, None]
    x = (R + qs * DELTA)[:, None] * d
    return f, f_exact, e_node, e_table, qs, d, x


@pytest.mark.slow
def test_ball_v1n_table_matches_the_closed_form_in_every_bin(ball):
    f, f_exact, e_node, e_table, qs, d, x = ball
    r = np.linalg.norm(x, axis=1)
    exact = _vexact(r, R, C_V1N)
    e_level = np.abs(f_exact.V1n(x) - exact) / C_V1N  # level interpolation only
    err = np.abs(f.V1n(x) - exact) / C_V1N
    assert e_node > 0 and e_table >= e_node  # the BEM is not exact: the test can fail
    assert np.max(err) < V_CAP
    bound = np.max(e_level) + K_V * e_node
    for a, b in zip(BINS[:-1], BINS[1:], strict=True):
        k = (qs >= a) & (qs < b)
        assert np.max(err[k]) < bound, (a, b, np.max(err[k]), bound)
    # the single-point (control loop) path is the same interpolant
    for k in (0, 5, 70, 400):
        np.testing.assert_allclose(f.sample(x[k : k + 1]).Qn[0],
                                   f.Qn(np.repeat(x[k : k + 1], 2, 0))[0], atol=1e-12)


@pytest.mark.slow
def test_ball_qn_angle_is_bounded_by_the_node_errors_and_vanishes_on_gamma(ball):
    f, f_exact, e_node, e_table, qs, d, x = ball
    r = np.linalg.norm(x, axis=1)
    ang = np.degrees(np.arccos(np.clip(np.sum(f.Qn(x) * d, axis=1), -1.0, 1.0)))
    ang0 = np.degrees(np.arccos(np.clip(np.sum(f_exact.Qn(x) * d, axis=1), -1.0, 1.0)))
    assert np.max(ang0) < EXACT_ANGLE
    ch = f.chart
    _, _, gu, _ = ch.coords(np.abs(x))
    du = float(np.min((ch.breaks[:, 1:] - ch.breaks[:, :-1]) / ch.cells))
    bound = K_Q * e_table * C_V1N * np.max(np.linalg.norm(gu, axis=2), axis=1) / du
    tan = np.tan(np.radians(ang))
    assert np.all(tan * np.abs(_dvdr(r)) < bound), np.max(tan * np.abs(_dvdr(r)) / bound)
    assert np.max(ang) < ANGLE_CAP
    assert np.max(ang[qs < 0.1]) < NEAR_ANGLE
    near = qs < 0.01
    assert np.max(ang[near] / qs[near]) < HOPF_SLOPE
    on = R * d[:20]  # Gamma: V1n = C, Q_n = e_r exactly
    s = f.sample(on)
    assert np.max(np.abs(f.V1n(on) - C_V1N)) < END_TOL
    assert np.max(np.linalg.norm(s.Qn - d[:20], axis=1)) < END_TOL
    out = (R + DELTA) * d[:20]
    assert np.max(np.abs(f.V1n(out))) < END_TOL


@pytest.mark.slow
def test_ball_table_keeps_the_maximum_principle_and_decreases_along_rays(ball):
    f, _, _, _, _, d, _ = ball
    t = np.linspace(0.0, 1.0, MONO_STEPS)
    x = (R + DELTA * t[None, :, None]) * d[:40, None, :]
    v = f.V1n(x.reshape(-1, N)).reshape(40, MONO_STEPS)
    assert np.all(v >= -END_TOL) and np.all(v <= C_V1N + END_TOL)
    assert np.all(np.diff(v, axis=1) < 0)


@pytest.mark.slow
def test_ball_v2n_table_matches_the_closed_form(ball):
    f, _, _, _, qs, d, x = ball
    r = np.linalg.norm(x, axis=1)
    k = qs * DELTA > DELTA_D
    exact = _vexact(r[k], R + DELTA_D, 1.0)
    assert np.max(np.abs(f.sample(x[k]).V2n - exact)) < V2_CAP


@pytest.mark.slow
def test_ball_table_carries_the_exact_capacity_through_every_level(ball):
    """Gauss: the flux of ``grad V1n`` through each level sphere is the same, the capacity."""
    f, _, _, _, _, _, _ = ball
    rng = np.random.default_rng(42)
    d = rng.normal(size=(2000, N))
    d /= np.linalg.norm(d, axis=1)[:, None]
    area = 8.0 * np.pi**2 / 3.0  # |S^4|
    exact = (N - 2) * area * C_V1N / (R ** (2 - N) - (R + DELTA) ** (2 - N))
    for t in (0.05, 0.25, 0.5, 0.75, 0.95):
        r = R + t * DELTA
        flux = area * r ** (N - 1) * np.mean(-np.sum(f.grad_V1n(r * d) * d, axis=1))
        tol = CAPACITY_TOL if t < 0.9 else CAPACITY_TOL_OUTER
        assert abs(flux / exact - 1) < tol, (t, flux / exact - 1)
