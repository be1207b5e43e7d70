"""The 5-D box table near Gamma, where the PPC acts hardest (issue #4, part c).

A direct evaluation of the P0 BEM solution is no reference closer than ~0.15 delta to Gamma
(at the shipped mesh its near-field rule is unconverged there: depth-3 and depth-5 adaptive
quadrature differ by ~0.1 C at 0.02-0.04 delta), so the table is checked there against what
any correct ``V1n`` must satisfy, on normals from Gamma points of every corner type:

* maximum principle ``0 <= V1n <= C`` and strict decrease along every normal (the PPC's
  ``Q_n`` must push outward: a flat or rising stretch turns ``Q_n`` tangential or inward);
* ``Q_n . e_n > 0`` with a bounded angle, and ``Q_n -> e_n`` on Gamma (Hopf), growing
  linearly off it (the table is constant on its end level);
* harmonicity of the interpolant (finite-difference Laplacian / (C/delta^2)) from 0.15 delta
  on, against the distance field's, which is O(1) there (4 curved directions at the corners).

Measured with the shipped table (``SPARSE[5] = 4``) on 200 normals (``python`` script in the
helper-D report): worst step along a normal -6.6e-4 C per delta/120; angle(Q_n, e_n) <= 38 deg
(the harmonic field legitimately bends from e_n at corners: 17 deg mean in the band interior
for the BEM field itself); angle / (q_n/delta) <= 270 deg for q_n < 0.01 delta; Laplacian
mean 0.43 / max 2.0 at 0.15-0.3 delta, 0.07 / 0.66 at 0.3-0.95 delta (distance field
2.8 / 2.4). Before the one-sided level stencil (``_orthant_blends.level_start``) the angle
reached 87 deg at 0.1-0.2 delta and the Laplacian 3.6 at 0.15-0.3 delta.
Closer than ~0.1 delta the interpolant's Laplacian is O(10) C/delta^2 (the first level
interval carries the steep corner drop of the P0 field): not asserted.

Capacity (Gauss): the flux of ``grad V1n`` through a level surface is the condenser's capacity,
bracketed rigorously by Thomson's and Dirichlet's principles (``_capacity.box_capacity_bounds``,
exact for a ball). The aligned P0 mesh this module was first written against (needle cells on
the rounded edges) carried 1.35-1.36, below the lower bound 1.66: ~25 % weak everywhere. The
shipped build (mirror solve, patches across the edges) carries ~1.9-2.0 and passes every test
here; the figures quoted above were measured on the aligned mesh.
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.control import _spatial_nd as S
from vpf_sym.control._capacity import box_capacity_bounds, box_level_flux
from vpf_sym.control.fields import C_V1N, OffsetBandField
from vpf_sym.control.obstacles import Box

LOWER, UPPER = (-0.15,) * 5, (0.15, 0.2, 0.1, 0.15, 0.25)  # the benchmark's 5-D box
DELTA, DELTA_D, RHO = 0.3, 0.12, 0.03
RAYS, STEPS = 120, 121  # normals from Gamma, samples on each across [0, delta]
END_TOL = 1e-9  # the end levels are table constants: rounding only
ANGLE_MAX = 60.0  # [deg] angle(Q_n, e_n) anywhere on the normals: cos 60 = 0.5, at least
# half the PPC's push along e_n (38 deg seen; the BEM field's own bend at corners ~30 deg)
HOPF_ANGLE = 1e-2  # [deg] at q_n = 1e-6 delta: O(1e-6) times the slope below (2.8e-4 seen)
HOPF_SLOPE = 600.0  # [deg] angle / (q_n/delta) for q_n < 0.01 delta: the tangential
# gradient grows linearly from 0 on the constant end level (~270 seen, 2x margin)
LAP_BINS = ((0.15, 0.3, 0.05, 1.0, 4.0), (0.3, 0.95, 0.1, 0.15, 1.5))  # q_n/delta range,
# FD step / delta, mean and max |lap V1n| / (C/delta^2): O(h_table^2) second derivatives of
# the cubic interpolant + O(h^2) FD error (0.43 / 2.0 and 0.07 / 0.66 seen)
DIST_LAP_MIN = 2.0  # the distance field's mean |lap| there (2.8 / 2.4 exact): can fail
CAP_SAMPLES = 4000  # area-uniform samples of a level surface for its flux (Monte Carlo)
CAP_SIGMAS = 4.0  # the flux's Monte Carlo error allowance, in standard errors (~0.3% each)


@pytest.fixture(scope="module")
def box5():
    return S.build_nd_field(Box(LOWER, UPPER, name="box5"), DELTA, DELTA_D, RHO)


def _normals(f, rng, m):
    """Gamma points (closest points of random rays from the centre) and their normals."""
    d = rng.normal(size=(m, f.dim))
    d /= np.linalg.norm(d, axis=1)[:, None]
    lo, hi = np.zeros(m), np.full(m, 10.0)
    for _ in range(70):
        mid = 0.5 * (lo + hi)
        above = f.region.signed_distance(mid[:, None] * d) - f.rho > 0
        hi, lo = np.where(above, mid, hi), np.where(above, lo, mid)
    _, p, e = f.region.closest((0.5 * (lo + hi))[:, None] * d)
    return p, e


@pytest.mark.slow
def test_box_table_keeps_the_maximum_principle_and_decreases_along_every_normal(box5):
    f = box5
    p, e = _normals(f, np.random.default_rng(51), RAYS)
    t = np.linspace(0.0, 1.0, STEPS)
    x = p[:, None, :] + (f.rho + f.delta * t)[None, :, None] * e[:, None, :]
    v = f.V1n(x.reshape(-1, f.dim)).reshape(RAYS, STEPS)
    assert np.all(v >= -END_TOL) and np.all(v <= C_V1N + END_TOL)
    assert np.max(np.abs(v[:, 0] - C_V1N)) < END_TOL and np.max(np.abs(v[:, -1])) < END_TOL
    assert np.max(np.diff(v, axis=1)) < 0


@pytest.mark.slow
def test_box_qn_points_outward_and_tends_to_e_n_on_gamma(box5):
    f = box5
    p, e = _normals(f, np.random.default_rng(52), RAYS)
    t = np.concatenate([[0.0, 1e-6], np.geomspace(1e-4, 1e-2, 9), np.linspace(0.02, 1.0, 50)])
    x = p[:, None, :] + (f.rho + f.delta * t)[None, :, None] * e[:, None, :]
    q = f.Qn(x.reshape(-1, f.dim)).reshape(RAYS, len(t), f.dim)
    ang = np.degrees(np.arccos(np.clip(np.einsum("mtk,mk->mt", q, e), -1.0, 1.0)))
    assert np.max(ang) < ANGLE_MAX
    assert np.max(np.linalg.norm(q[:, 0] - e, axis=1)) < END_TOL  # on Gamma: e_n exactly
    assert np.max(ang[:, 1]) < HOPF_ANGLE
    small = (t > 0) & (t <= 1e-2)
    assert np.max(ang[:, small] / t[small]) < HOPF_SLOPE
    s = f.sample(x[:3, 20])  # the single-point path agrees
    np.testing.assert_allclose(f.sample(x[0, 20][None]).Qn[0], s.Qn[0], atol=1e-12)


@pytest.mark.slow
def test_box_table_is_harmonic_from_015_delta_and_the_distance_field_is_not(box5, ray_points,
                                                                            fd_laplacian):
    f = box5
    dist = OffsetBandField(f.region, f.delta, f.delta_d, rho=f.rho)
    rng = np.random.default_rng(53)
    for a, b, step, mean_tol, max_tol in LAP_BINS:
        x = ray_points(f.region, rng.uniform(a, b, 40) * f.delta, rng, rho=f.rho)
        h = step * f.delta

        def lap(fn, x=x, h=h):
            return np.abs(fd_laplacian(fn, x, h, C_V1N / f.delta**2))

        harm = lap(f.V1n)
        assert np.mean(harm) < mean_tol and np.max(harm) < max_tol, (a, b, harm.mean(),
                                                                     harm.max())
        assert np.mean(lap(dist.V1n)) > DIST_LAP_MIN


@pytest.mark.slow
def test_box_v1n_capacity_is_within_the_rigorous_bounds(box5):
    """Gauss: the flux of the table's ``grad V1n`` through the levels q_n = delta/4, delta/2,
    3 delta/4 (area-uniform samples, exact Steiner area) lies within the capacity bounds."""
    f = box5
    lo_b, up_b = box_capacity_bounds(LOWER, UPPER, RHO, DELTA)
    rng = np.random.default_rng(54)
    for t in (0.25, 0.5, 0.75):
        flux, se = box_level_flux(f.grad_V1n, LOWER, UPPER, RHO, t * DELTA, CAP_SAMPLES, rng)
        flux, err = flux / C_V1N, CAP_SIGMAS * se / C_V1N
        assert lo_b - err < flux < up_b + err, (t, flux, lo_b, up_b)


def test_capacity_bounds_are_exact_for_a_point_box():
    """A box of zero sides inflated by ``rho`` is a ball: both bounds equal the spherical
    condenser's capacity ``(N-2) |S^(N-1)| / (rho^(2-N) - (rho+delta)^(2-N))``."""
    n, rho, delta = 5, 0.2, 0.3
    exact = (n - 2) * (8.0 * np.pi**2 / 3.0) / (rho ** (2 - n) - (rho + delta) ** (2 - n))
    lo_b, up_b = box_capacity_bounds((0.0,) * n, (0.0,) * n, rho, delta)
    assert abs(lo_b / exact - 1) < 1e-12 and abs(up_b / exact - 1) < 1e-9  # quad: ~1e-14
    lo_b, up_b = box_capacity_bounds(LOWER, UPPER, RHO, DELTA)
    assert lo_b < up_b  # a real box: the two trial fields differ
