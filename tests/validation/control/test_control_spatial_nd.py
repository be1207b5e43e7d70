"""Harmonic N-D (N = 4) band fields of boxes and ellipsoids: maps, table machinery, BEM fields.

Fast part (no BEM): the level-surface maps of :mod:`vpf_sym.bem._levelmaps` against the exact
Steiner measure of an inflated box, the exact sphere area, the divergence theorem and the exact
signed distance; the folded orthant chart and its interpolant against exact fields put into the
table (the exact radial shell solution of a ball, and an even test field with known gradient).
Slow part: the BEM fields of a 4-D box and ellipsoid built through ``bands.band_field``
(boundary values, ``Q_n = e_n`` on Gamma and Gamma_delta, finite-difference Laplacian,
``V1n``/``Q_n`` against a finer direct BEM solve).
"""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest

from vpf_sym import bem
from vpf_sym.bem import _patches
from vpf_sym.bem._levelmaps import (
    ParallelEllipsoidLevel,
    ParallelEllipsoidMap,
    RoundedBoxLevel,
    RoundedBoxMap,
    rounded_box_counts,
)
from vpf_sym.bem.shapes import _patches_boundary
from vpf_sym.control import _spatial_nd as S
from vpf_sym.control import bands
from vpf_sym.control._capacity import box_capacity_bounds, box_level_flux
from vpf_sym.control.fields import C_V1N, OffsetBandField
from vpf_sym.control.obstacles import Box, Ellipsoid
from vpf_sym.scenario import Obstacle

QUAD_TOL = 1e-5  # measure, int x.n dS / N: 3-pt Gauss on one 45-degree arc cell; ~2e-6 seen
GEOM_TOL = 1e-12  # points on the level / normals = grad q_n: exact formulas, rounding only
HOPF_TOL = 1e-9  # Q_n = e_n on the end levels: the table is constant there (rounding only)
INTERP_V = 2e-3  # V1n vs the exact field: cubic Lagrange, 3 cells/piece, ~6e-4 seen
INTERP_G = 3e-2  # |grad error| / (C/delta): derivative of the cubic interpolant, ~9e-3 seen
LAP_H = 0.1  # FD step / delta: about the table's level spacing, so the 5-point Laplacian
# averages over the stencil switches where the local cubic's first derivative jumps (O(h^3))
LAP_MAX = 0.3  # max |lap V1n| / (C/delta^2) in the band interior: O(h_table^2) second
# derivatives of the interpolant + O(LAP_H^2) FD error; ~0.21 (box), ~0.07 (ellipsoid) seen
LAP_MEAN = 0.1  # mean of the same; ~0.05 / 0.02 seen. The distance field: k C / (delta q_n)
# with k curved directions, mean ~1.7 (box) / 2.1 (ellipsoid) at these points
BEM_V = 2e-2  # V1n vs a finer direct BEM solve: coarse patch BEM (~1e-2 at 4-D), ~2e-3 seen
BEM_Q_DEG = 5.0  # Q_n vs the finer direct BEM solve [deg]; ~0.4 deg seen (box)


def _rule(dim, counts, fmap, g=3):
    geom = _patches.cells(dim, counts, fmap)
    x, w, n = _patches.cell_rule(geom, np.arange(len(geom.axis)), g)
    return x.reshape(-1, dim), w.ravel(), n.reshape(-1, dim)


def _ball_volume(k: int) -> float:
    return math.pi ** (k / 2) / math.gamma(k / 2 + 1)


@pytest.mark.parametrize("dim", [4, 5])
def test_rounded_box_map_measure_is_steiner_and_points_are_on_the_level(dim):
    rng = np.random.default_rng(0)
    lo = -rng.uniform(0.2, 1.0, dim)
    hi = rng.uniform(0.2, 1.0, dim)
    r = 0.3
    counts, b = rounded_box_counts(lo, hi, r, 2.0, 1)  # one flat cell, one arc cell
    x, w, n = _rule(dim, counts, RoundedBoxMap(lo, hi, r, b))
    L = hi - lo

    def esym(j):
        return sum(np.prod(L[list(c)]) for c in itertools.combinations(range(dim), j))

    area = sum(k * _ball_volume(k) * r ** (k - 1) * esym(dim - k) for k in range(1, dim + 1))
    vol = sum(_ball_volume(k) * r**k * esym(dim - k) for k in range(dim + 1))
    assert abs(w.sum() / area - 1) < QUAD_TOL
    assert abs(np.sum(w * np.sum(x * n, axis=1)) / dim / vol - 1) < QUAD_TOL  # divergence thm
    q, _, e = Box(tuple(lo), tuple(hi)).closest(x)
    assert np.max(np.abs(q - r)) < GEOM_TOL and np.max(np.abs(e - n)) < GEOM_TOL
    assert np.max(np.abs(RoundedBoxLevel(lo, hi, r).level(x))) < GEOM_TOL


def test_parallel_ellipsoid_map_is_on_the_level_and_exact_for_a_sphere():
    dim = 4
    c = np.array([0.1, -0.2, 0.3, 0.0])
    a = np.array([1.0, 0.6, 0.8, 0.5])
    s = 0.25
    x, w, n = _rule(dim, np.full(dim, 4), ParallelEllipsoidMap(c, a, s))
    q, _, e = Ellipsoid(tuple(c), tuple(a)).closest(x)
    assert np.max(np.abs(q - s)) < GEOM_TOL and np.max(np.abs(e - n)) < GEOM_TOL
    assert np.max(np.abs(ParallelEllipsoidLevel(c, a, s).level(x))) < GEOM_TOL
    # area = d Vol / ds (Steiner): central difference of divergence-theorem volumes, h = 1e-3
    vols = []
    for ss in (s - 1e-3, s + 1e-3):
        xx, ww, nn = _rule(dim, np.full(dim, 4), ParallelEllipsoidMap(c, a, ss))
        vols.append(np.sum(ww * np.sum((xx - c) * nn, axis=1)) / dim)
    assert abs((vols[1] - vols[0]) / 2e-3 / w.sum() - 1) < 1e-4  # O(h^2) difference error
    # sphere of radius 0.7 offset by 0.3: |S^3| * 1^3
    _, w1, _ = _rule(dim, np.full(dim, 3), ParallelEllipsoidMap(c, np.full(dim, 0.7), 0.3))
    assert abs(w1.sum() / (2 * math.pi**2) - 1) < 1e-4  # 3x3x3 Gauss on 27 cells/facet


class _Exact:
    """Stand-in for a BEM solution: ``represent`` returns an exact field."""

    def __init__(self, fn):
        self.fn = fn

    def represent(self, x, gradient=False):
        return self.fn(x), None


def _field_from(region, delta, dd, rho, fn1, fn2):
    ch, _, kappa = S._chart_and_maps(region, delta, rho)
    kappa += S.GRADING * delta
    F1 = S._table(_Exact(fn1), ch, S._qlevels(S.NQ, 0.0, delta, kappa), C_V1N)
    F2 = S._table(_Exact(fn2), ch, S._qlevels(S.NQ2, dd, delta, kappa + dd), 1.0)
    return S.NdSpatialBandField(region, delta, dd, rho, ch, F1, F2, kappa, kappa + dd, None,
                                None)


def test_table_of_the_exact_ball_shell_gives_the_radial_field(ray_points):
    """Ball = ellipsoid with equal axes on the ray chart: the exact shell solution
    ``A + B r^(2-N)`` in the table must come back, ``Q_n = e_n`` everywhere."""
    dim, a, delta, dd = 4, 0.6, 0.4, 0.16
    reg = Ellipsoid((0.0,) * dim, (a,) * dim)
    B1 = C_V1N / (a ** (2 - dim) - (a + delta) ** (2 - dim))
    B2 = 1.0 / ((a + dd) ** (2 - dim) - (a + delta) ** (2 - dim))

    def shell(B):
        return lambda x: B * (np.linalg.norm(x, axis=1) ** (2 - dim) - (a + delta) ** (2 - dim))

    f = _field_from(reg, delta, dd, 0.0, shell(B1), shell(B2))
    rng = np.random.default_rng(1)
    q = rng.uniform(0.0, delta, 60)
    x = ray_points(reg, q, rng)
    s = f.sample(x)
    e = x / np.linalg.norm(x, axis=1)[:, None]
    assert np.max(np.abs(f.V1n(x) - shell(B1)(x))) < INTERP_V * C_V1N
    assert np.max(np.linalg.norm(s.Qn - e, axis=1)) < HOPF_TOL  # levels are constants here
    inner = q > dd
    assert np.max(np.abs(s.V2n[inner] - shell(B2)(x[inner]))) < INTERP_V
    for k in range(5):  # the single-point path is the same interpolant
        one = f.sample(x[k : k + 1])
        assert np.allclose(one.Qn[0], s.Qn[k], atol=1e-12)
        assert abs(one.V2n[0] - s.V2n[k]) < 1e-12


def _even_field(region, rho, delta):
    """An even test field, ``C`` on Gamma and 0 on Gamma_delta, with its exact gradient."""

    def value_grad(x):
        d, _, e = region.closest(x)
        q = d - rho
        t = np.pi * q / delta
        p = np.array([1.0, 2.0, -1.0, 0.5])[: x.shape[1]]
        c = (np.asarray(region.lower) + np.asarray(region.upper)) / 2 \
            if isinstance(region, Box) else np.asarray(region.center)
        h = np.sum(p * (x - c) ** 2, axis=1)
        v = C_V1N * (1 - q / delta) + 0.1 * np.sin(t) * h
        g = (-C_V1N / delta + 0.1 * np.pi / delta * np.cos(t) * h)[:, None] * e \
            + 0.1 * np.sin(t)[:, None] * 2 * p * (x - c)
        return v, g
    return value_grad


@pytest.mark.parametrize("shape", ["box", "ellipsoid"])
def test_folded_chart_gradient_matches_an_exact_even_field(shape, ray_points):
    """Chart gradients, the fold and the level grading against a field with known gradient
    (not constant on chart lines: exercises every term of ``grad V1n``)."""
    delta, dd = 0.4, 0.16
    if shape == "box":
        reg, rho = Box((-0.5, -0.3, -0.4, -0.2), (0.5, 0.3, 0.4, 0.2)), 0.04
    else:
        reg, rho = Ellipsoid((0.1, 0.0, -0.1, 0.0), (0.6, 0.4, 0.5, 0.3)), 0.0
    vg = _even_field(reg, rho, delta)
    f = _field_from(reg, delta, dd, rho, lambda x: vg(x)[0], lambda x: np.zeros(len(x)))
    rng = np.random.default_rng(2)
    x = ray_points(reg, rng.uniform(0.05, 0.35, 80) * delta / 0.4, rng, rho=rho)
    v, g = vg(x)
    assert np.max(np.abs(f.V1n(x) - v)) < INTERP_V * C_V1N
    scale = C_V1N / delta
    assert np.max(np.linalg.norm(f.grad_V1n(x) - g, axis=1)) < INTERP_G * scale
    for k in range(5):  # the single-point path agrees with the vectorised one
        assert np.allclose(f.Qn(x[k : k + 1])[0], f.Qn(x)[k], atol=1e-12)


def _box4():
    return Obstacle("box", 0.5, lower=(-0.5, -0.3, -0.4, -0.2), upper=(0.5, 0.3, 0.4, 0.2),
                    name="box4", inner=0.2)


def _ell4():
    return Obstacle("ellipsoid", 0.5, center=(0.0,) * 4, semi_axes=(0.6, 0.4, 0.5, 0.3),
                    name="ell4", inner=0.2)


@pytest.fixture(scope="module", params=["box", "ellipsoid"])
def built(request):
    obs = _box4() if request.param == "box" else _ell4()
    bands.clear_cache()
    with warnings.catch_warnings():
        warnings.simplefilter("error", bands.FieldFallbackWarning)  # no fallback at N = 4
        f = bands.band_field(obs, 4)
    return obs, f


@pytest.mark.slow
def test_nd_harmonic_field_boundary_values_and_hopf(built, ray_points):
    _, f = built
    assert isinstance(f, S.NdSpatialBandField) and "harmonic" in repr(f)
    rng = np.random.default_rng(3)
    for q, v1, v2 in ((0.0, C_V1N, 1.0), (f.delta_d, None, 1.0), (f.delta, 0.0, 0.0)):
        x = ray_points(f.region, np.full(40, q), rng, rho=f.rho)
        s = f.sample(x)
        if v1 is not None:
            assert np.max(np.abs(f.V1n(x) - v1)) < HOPF_TOL
            assert np.max(np.linalg.norm(s.Qn - f.region.normal(x), axis=1)) < HOPF_TOL
        assert np.max(np.abs(s.V2n - v2)) < HOPF_TOL
    assert f.diagnostics["worst_step"] < 0
    far = ray_points(f.region, np.full(10, 1.01 * f.delta), rng, rho=f.rho)
    near = ray_points(f.region, np.full(10, 0.99 * f.delta), rng, rho=f.rho)
    assert all(f.outside(p) == isinstance(f.region, Box) for p in far)  # boxes only
    assert not any(f.outside(p) for p in near)


@pytest.mark.slow
def test_nd_harmonic_field_laplacian_is_small_and_the_distance_field_is_not(built, ray_points,
                                                                           fd_laplacian):
    obs, f = built
    rng = np.random.default_rng(4)
    x = ray_points(f.region, rng.uniform(0.3, 0.7, 30) * f.delta, rng, rho=f.rho)
    h = LAP_H * f.delta

    def lap(fn):
        return fd_laplacian(fn, x, h, C_V1N / f.delta**2)

    harm = np.abs(lap(f.V1n))
    assert np.max(harm) < LAP_MAX and np.mean(harm) < LAP_MEAN
    dist = OffsetBandField(f.region, f.delta, f.delta_d, rho=f.rho)
    assert np.mean(np.abs(lap(dist.V1n))) > 5 * LAP_MEAN  # the test can fail


@pytest.mark.slow
def test_nd_harmonic_field_matches_a_finer_direct_bem_solve(built, ray_points):
    _, f = built
    reg, delta, rho = f.region, f.delta, f.rho
    n = reg.dim
    if isinstance(reg, Box):
        lo, hi = np.asarray(reg.lower, float), np.asarray(reg.upper, float)

        def surf(q):
            counts, b = rounded_box_counts(lo, hi, rho + q, 0.6 * delta, 2)
            return _patches_boundary(n, counts, RoundedBoxMap(lo, hi, rho + q, b),
                                     RoundedBoxLevel(lo, hi, rho + q))
    else:
        c, a = np.asarray(reg.center, float), np.asarray(reg.semi_axes, float)

        def surf(q):
            return _patches_boundary(n, np.full(n, 4), ParallelEllipsoidMap(c, a, q),
                                     ParallelEllipsoidLevel(c, a, q))
    fine = bem.solve(bem.Domain(outer=surf(delta), holes=[surf(0.0)]),
                     dirichlet={"outer": 0.0, "holes": C_V1N})
    assert fine.diagnostics.unknowns > 1.5 * f.diagnostics["unknowns"][0]
    rng = np.random.default_rng(5)
    x = ray_points(reg, rng.uniform(0.3, 0.7, 24) * delta, rng, rho=rho)
    v, g = fine.evaluate(x, gradient=True)
    assert np.max(np.abs(f.V1n(x) - v)) < BEM_V * C_V1N
    qf = -g / np.linalg.norm(g, axis=1)[:, None]
    ang = np.degrees(np.arccos(np.clip(np.sum(f.Qn(x) * qf, axis=1), -1, 1)))
    assert np.max(ang) < BEM_Q_DEG


def test_what_is_not_built_keeps_the_distance_fallback_with_a_warning():
    """N = 7 (beyond MAX_DIM), an N = 4 box whose band is narrow for its size and a 6-D box
    with a narrow band (too many mirror-solve patches)."""
    box7 = Obstacle("box", 0.3, lower=(0.0,) * 7, upper=(0.5, 0.4, 0.3, 0.6, 0.2, 0.3, 0.4),
                    name="box7")
    wide = Obstacle("box", 0.05, lower=(0.0,) * 4, upper=(1.0, 1.0, 1.0, 1.0), name="wide4")
    reg = bands.band_region(wide, 4)
    assert S.patch_count(reg, 0.05, bands.ROUNDING * 0.05) > S.MAX_PATCHES
    box6 = Obstacle("box", 0.05, lower=(0.8, -1.2, 0.8, -1.7, -1.7, -0.2),
                    upper=(1.2, -0.8, 1.2, -1.3, -1.3, 0.2), name="box6")  # 6 x 7^5 patches
    assert S.patch_count(bands.band_region(box6, 6), 0.05, 0.005) > S.MIRROR_MAX_PATCHES[6]
    for obs, dim in ((box7, 7), (wide, 4), (box6, 6)):
        with pytest.warns(bands.FieldFallbackWarning, match=f"{obs.name}.*not built"):
            f = bands.band_field(obs, dim)
        assert isinstance(f, OffsetBandField) and f.note == bands.NO_HARMONIC_ND


# Capacity (Gauss): the flux of grad V1n through any level is C cap, inside the rigorous
# Thomson / Dirichlet bracket (vpf_sym.control._capacity; 4-D box4: see the test). The field's
# flux error follows its gradient error (BEM_V-sized, ~2 %); Monte Carlo adds CAP_SIGMAS
# standard errors (~0.3 % each). Measured on a 4-D box (band 0.3): 3.69-3.72 in [3.11, 4.02].
CAP_SAMPLES, CAP_SIGMAS, CAP_FIELD_REL = 4000, 4.0, 2e-2


@pytest.mark.slow
@pytest.mark.parametrize("built", ["box"], indirect=True)  # the bounds are for boxes
def test_nd_box_flux_is_level_independent_and_within_the_capacity_bounds(built):
    obs, f = built
    assert isinstance(f.region, Box)
    lo, up = f.region.lower, f.region.upper
    lo_b, up_b = box_capacity_bounds(lo, up, f.rho, f.delta)
    rng = np.random.default_rng(9)
    fluxes = []
    for t in (0.25, 0.5, 0.75):
        flux, se = box_level_flux(f.grad_V1n, lo, up, f.rho, t * f.delta, CAP_SAMPLES, rng)
        flux /= C_V1N
        slack = CAP_SIGMAS * se / C_V1N + CAP_FIELD_REL * flux
        assert lo_b - slack < flux < up_b + slack, (obs.name, t, flux, lo_b, up_b)
        fluxes.append(flux)
    assert np.ptp(fluxes) < 2 * CAP_FIELD_REL * np.mean(fluxes), fluxes
