"""Samples of Gamma are draws from its area measure (``_gamma_samples.area_samples``), the one
sampler behind ``gains.gamma_samples`` (default gains, rest states, the certifier's LAC sizing)
and ``partition.classify``.

Chi-square goodness of fit of the counts per cell against exact areas computed independently:
an inflated 3-D box (Gamma = box + rho ball: flat faces split in quadrants, rounded edges split
at their mid-angle, corners; areas ``L_a L_b / 4``, ``L pi rho / 4``, ``pi rho^2 / 2``), an
inflated 4-D box (faces by free-axis set and side, the N-D Steiner areas), and a 3-D ellipsoid
(bands of ``u_3`` times quadrants of the azimuth of the sphere preimage ``u = (x - c)/a``,
areas by Gauss-Legendre quadrature of ``prod(a) |u/a|`` in ``(u_3, phi)``, Archimedes' ``dA =
du_3 dphi`` on the unit sphere). The same statistic rejects the former samplers (feet of far
points; feet of a thin shell around Gamma), so the test can fail.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from vpf_sym.control import _gamma_samples, gains, partition
from vpf_sym.control.fields import OffsetBandField, RadialBandField
from vpf_sym.control.obstacles import Ball, Box, Ellipsoid

ALPHA = 1e-3  # chi-square level: a correct sampler fails with probability 1e-3 per seed
M = 20000  # samples per test (smallest expected cell count ~150)
GEOM_TOL = 1e-12  # samples on Gamma, normals = the region's: closed forms, rounding only
QUAD_NODES = 24  # Gauss-Legendre nodes per cell axis: integrand analytic, error << 1e-10


def _chi2_ok(counts: np.ndarray, expected_p: np.ndarray) -> tuple[bool, float, float]:
    assert abs(expected_p.sum() - 1.0) < 1e-12
    exp = expected_p * counts.sum()
    chi2 = float(np.sum((counts - exp) ** 2 / exp))
    crit = float(stats.chi2.ppf(1.0 - ALPHA, len(counts) - 1))
    return chi2 < crit, chi2, crit


def _box_cells(p, lo, hi):
    """Cell label per sample: the face (side of each fixed axis, as a tuple of -1/0/+1) and a
    sub-cell bit per free axis (flat faces: which half) or the edge mid-angle (one fixed pair:
    which normal component is larger)."""
    mid = 0.5 * (lo + hi)
    side = np.where(p < lo - 1e-12, -1, np.where(p > hi + 1e-12, 1, 0))
    labels = []
    for x, sd in zip(p, side, strict=True):
        fixed = np.flatnonzero(sd)
        if len(fixed) == 1:  # flat face: quadrant of the free coordinates
            sub = tuple(int(b) for b in (x > mid)[sd == 0])
        elif len(fixed) == 2:  # rounded edge: which half of the quarter arc
            d = np.abs(x - np.clip(x, lo, hi))[fixed]
            sub = (int(d[0] > d[1]),)
        else:
            sub = ()
        labels.append((tuple(int(v) for v in sd), sub))
    return labels


def _box3_areas(lo, hi, rho):
    """Exact area per cell label of ``_box_cells`` (3-D)."""
    L = hi - lo
    out = {}
    for sd in itertools.product((-1, 0, 1), repeat=3):
        fixed = [j for j in range(3) if sd[j]]
        free = [j for j in range(3) if not sd[j]]
        if len(fixed) == 1:
            for sub in itertools.product((0, 1), repeat=2):
                out[(sd, sub)] = L[free[0]] * L[free[1]] / 4
        elif len(fixed) == 2:
            for sub in ((0,), (1,)):
                out[(sd, sub)] = L[free[0]] * (math.pi / 2) * rho / 2
        elif len(fixed) == 3:
            out[(sd, ())] = 4 * math.pi * rho**2 / 8
    return out


def _test_counts(labels, areas):
    keys = sorted(areas)
    idx = {k: i for i, k in enumerate(keys)}
    counts = np.zeros(len(keys))
    for lab in labels:
        counts[idx[lab]] += 1
    p = np.array([areas[k] for k in keys])
    return counts, p / p.sum()


def _shell_feet(fld, k, rng):
    """The former partition sampler: feet of uniform points of ``rho < d_A < rho + delta/4``."""
    from vpf_sym.control.steering import band_bbox

    lo, hi = band_bbox(fld)
    x = np.zeros((0, fld.dim))
    while len(x) < k:
        y = lo + (hi - lo) * np.random.default_rng(rng.integers(1 << 30)).random((4096, fld.dim))
        d = fld.region.signed_distance(y) - fld.rho
        x = np.concatenate([x, y[(d > 0) & (d < 0.25 * fld.delta)]])
    return _gamma_samples.gamma_project(fld, x[:k])[0]


def _far_feet(fld, k, rng):
    """The former ``gains.gamma_samples``: feet of far points ``c + 1e3 u``."""
    u = rng.normal(size=(k, fld.dim))
    u /= np.linalg.norm(u, axis=1)[:, None]
    c = 0.5 * (np.asarray(fld.region.lower) + np.asarray(fld.region.upper))
    return _gamma_samples.gamma_project(fld, c + 1e3 * u)[0]


def test_box3_samples_are_area_uniform_and_the_former_samplers_are_not():
    lo, hi, rho = np.array([0.1, -0.2, 0.0]), np.array([0.6, 0.2, 0.3]), 0.1
    fld = OffsetBandField(Box(tuple(lo), tuple(hi)), 1.0, 0.4, rho=rho)
    p, n, s = gains.gamma_samples(fld, M, np.random.default_rng(0))
    assert s is None and p.shape == (M, 3) and n.shape == (M, 3)
    assert np.max(np.abs(fld.signed_distance(p))) < GEOM_TOL
    assert np.max(np.abs(n - fld.region.normal(p))) < GEOM_TOL
    areas = _box3_areas(lo, hi, rho)
    ok, chi2, crit = _chi2_ok(*_test_counts(_box_cells(p, lo, hi), areas))
    assert ok, f"chi2 {chi2:.1f} >= {crit:.1f} ({len(areas)} cells)"
    for old in (_shell_feet, _far_feet):
        q = old(fld, M, np.random.default_rng(1))
        ok, chi2, crit = _chi2_ok(*_test_counts(_box_cells(q, lo, hi), areas))
        assert not ok, f"{old.__name__}: chi2 {chi2:.1f} < {crit:.1f}: the test has no power"


def test_box4_samples_match_the_steiner_face_areas():
    """4-D: cells = faces (side of each fixed axis); area of a face with free axes ``K`` =
    ``prod L_K |S^(3-k)| rho^(3-k) / 2^(4-k)``, and the sum is the Steiner area of Gamma."""
    lo, hi, rho = np.array([0.0, 0.0, -0.1, 0.2]), np.array([0.5, 0.3, 0.3, 0.6]), 0.15
    fld = OffsetBandField(Box(tuple(lo), tuple(hi)), 1.0, 0.4, rho=rho)
    p, n, _ = gains.gamma_samples(fld, M, np.random.default_rng(2))
    assert np.max(np.abs(fld.signed_distance(p))) < GEOM_TOL
    assert np.max(np.abs(n - fld.region.normal(p))) < GEOM_TOL
    L = hi - lo

    def sphere(m):  # |S^m| in R^(m+1)
        return 2 * math.pi ** ((m + 1) / 2) / math.gamma((m + 1) / 2)

    areas = {}
    for sd in itertools.product((-1, 0, 1), repeat=4):
        free = [j for j in range(4) if not sd[j]]
        k = len(free)
        if k < 4:
            areas[(sd, ())] = np.prod(L[free]) * sphere(3 - k) * rho ** (3 - k) / 2 ** (4 - k)
    ball_vol = [math.pi ** (j / 2) / math.gamma(j / 2 + 1) for j in range(5)]
    esym = [sum(np.prod(L[list(c)]) for c in itertools.combinations(range(4), j))
            for j in range(5)]
    steiner = sum(j * ball_vol[j] * rho ** (j - 1) * esym[4 - j] for j in range(1, 5))
    assert sum(areas.values()) == pytest.approx(steiner, rel=1e-12)
    side = np.where(p < lo - 1e-12, -1, np.where(p > hi + 1e-12, 1, 0))
    labels = [(tuple(int(v) for v in sd), ()) for sd in side]
    ok, chi2, crit = _chi2_ok(*_test_counts(labels, areas))
    assert ok, f"chi2 {chi2:.1f} >= {crit:.1f} ({len(areas)} faces)"


def _ellipsoid_cell_areas(a, z_edges, n_phi):
    """Area of each (u_3 band, azimuth sector) cell of the ellipsoid ``x = a u``: the integral
    of ``prod(a) |u / a|`` over ``du_3 dphi`` (Gauss-Legendre in both)."""
    g, w = np.polynomial.legendre.leggauss(QUAD_NODES)
    out = np.zeros((len(z_edges) - 1, n_phi))
    for i in range(len(z_edges) - 1):
        z0, z1 = z_edges[i], z_edges[i + 1]
        z = 0.5 * (z1 - z0) * g + 0.5 * (z1 + z0)
        for j in range(n_phi):
            f0, f1 = 2 * math.pi * j / n_phi, 2 * math.pi * (j + 1) / n_phi
            ph = 0.5 * (f1 - f0) * g + 0.5 * (f1 + f0)
            Z, P = np.meshgrid(z, ph, indexing="ij")
            r = np.sqrt(1 - Z**2)
            u = np.stack([r * np.cos(P), r * np.sin(P), Z], axis=-1)
            dens = np.prod(a) * np.linalg.norm(u / a, axis=-1)
            out[i, j] = 0.25 * (z1 - z0) * (f1 - f0) * (w @ dens @ w)
    return out


def test_ellipsoid_samples_are_area_uniform():
    c, a = np.array([0.2, -0.1, 0.3]), np.array([0.9, 0.3, 0.5])
    fld = OffsetBandField(Ellipsoid(tuple(c), tuple(a)), 0.5, 0.2)
    p, n, _ = gains.gamma_samples(fld, M, np.random.default_rng(3))
    assert np.max(np.abs(fld.signed_distance(p))) < GEOM_TOL
    assert np.max(np.abs(n - fld.region.normal(p))) < 1e-9  # normal: Newton solve, ~1e-15
    z_edges = np.array([-1.0, -0.6, -0.2, 0.2, 0.6, 1.0])
    n_phi = 4
    areas = _ellipsoid_cell_areas(a, z_edges, n_phi)
    # independent check of the quadrature: 3-D ellipsoid area by Legendre-Carlson is not in
    # numpy; the prolate spheroid (a, b, b) has a closed form
    sph = np.array([0.9, 0.3, 0.3])
    e = math.sqrt(1 - (0.3 / 0.9) ** 2)
    exact = 2 * math.pi * 0.3**2 * (1 + 0.9 / (0.3 * e) * math.asin(e))
    assert _ellipsoid_cell_areas(sph[[1, 2, 0]], z_edges, n_phi).sum() == \
        pytest.approx(exact, rel=1e-10)
    u = (p - c) / a
    zi = np.clip(np.searchsorted(z_edges, u[:, 2]) - 1, 0, len(z_edges) - 2)
    phi = np.mod(np.arctan2(u[:, 1], u[:, 0]), 2 * math.pi)
    pj = np.minimum((phi / (2 * math.pi / n_phi)).astype(int), n_phi - 1)
    counts = np.bincount(zi * n_phi + pj, minlength=areas.size).astype(float)
    ok, chi2, crit = _chi2_ok(counts, areas.ravel() / areas.sum())
    assert ok, f"chi2 {chi2:.1f} >= {crit:.1f}"


def test_one_sampler_for_gains_partition_and_balls():
    """``partition`` re-exports the sampler ``gains.gamma_samples`` uses; balls keep their
    (already uniform) normalised-Gaussian draws; ``include`` feet come first."""
    assert partition.area_samples is _gamma_samples.area_samples
    box = OffsetBandField(Box((0.0,) * 3, (1.0, 0.5, 0.2)), 0.3, 0.1, rho=0.03)
    a = gains.gamma_samples(box, 50, np.random.default_rng(4), include=np.array([[2.0, 0.2, 0.1]]))
    b = partition.area_samples(box, 50, np.random.default_rng(4), np.array([[2.0, 0.2, 0.1]]))
    np.testing.assert_array_equal(a[0], b[0])
    assert a[0].shape == (51, 3)
    np.testing.assert_allclose(a[0][0], [1.03, 0.2, 0.1], atol=1e-15)
    ball = RadialBandField(Ball((0.0, 1.0, 0.0, 0.0), 0.4), 0.2, 0.08)
    p, n, _ = gains.gamma_samples(ball, 30, np.random.default_rng(5))
    u = np.random.default_rng(5).normal(size=(30, 4))
    u /= np.linalg.norm(u, axis=1)[:, None]
    np.testing.assert_array_equal(n, u)
    np.testing.assert_allclose(np.linalg.norm(p - ball.region.center, axis=1), 0.4, atol=1e-15)
