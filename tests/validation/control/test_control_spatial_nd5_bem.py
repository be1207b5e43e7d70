"""Harmonic 5-D band field of an ellipsoid built by default (BEM + sparse-grid table).

``bands.band_field`` of a 5-D ellipsoid must build the harmonic field (no fallback warning),
with the end levels exact (``V1n = C``, ``Q_n = e_n`` on Gamma; ``V1n = V2n = 0`` on
Gamma_delta), ``V1n`` and ``Q_n`` close to a direct evaluation of the same BEM solution in the
band interior (closer than the distance field's ``e_n``), and a small finite-difference
Laplacian. For the test budget the table is filled at sparse level 3 (4,960 BEM evaluations;
the default, 4, uses 13,528): the tolerances below are stated for level 3.
The shipped 160-patch mesh (``MESH_CELLS[5] = 2``) is the one tested.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from vpf_sym.control import _spatial_nd as S
from vpf_sym.control import bands
from vpf_sym.control.fields import C_V1N, OffsetBandField
from vpf_sym.scenario import Obstacle

TEST_LEVEL = 3  # sparse level used here (default SPARSE[5] = 4)
END_TOL = 1e-9  # end levels are constants of the table: rounding only
BEM_V = 1.5e-2  # |V1n - direct BEM| / C at 0.3 <= q/delta <= 0.7: cubic chart interpolation
# + sparse truncation + the BEM's own near-field error at the table nodes; ~3e-3 seen
BEM_Q_MEAN = 0.5  # mean angle(Q_n, direct BEM) / mean angle(e_n, direct BEM): the harmonic
# table must be much closer to the BEM field than the distance field (~0.15 seen)
BEM_Q_MAX = 8.0  # max angle(Q_n, direct BEM) [deg]; ~2.5 seen
LAP_H = 0.1  # FD step / delta (as in the 4-D test)
LAP_MEAN = 0.15  # mean |lap V1n| / (C/delta^2) in the interior; the distance field's is
# ~2 here (4 curved directions), checked below so the test can fail


def _ell5():
    return Obstacle("ellipsoid", 0.3, center=(0.0,) * 5, semi_axes=(0.5, 0.4, 0.45, 0.35, 0.3),
                    name="ell5", inner=0.12)


@pytest.fixture(scope="module")
def built():
    mp = pytest.MonkeyPatch()
    mp.setitem(S.SPARSE, 5, TEST_LEVEL)
    bands.clear_cache()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", bands.FieldFallbackWarning)  # harmonic by default
            f = bands.band_field(_ell5(), 5)
    finally:
        mp.undo()
        bands.clear_cache()
    return f


@pytest.mark.slow
def test_5d_ellipsoid_is_harmonic_by_default_with_exact_end_levels(built, ray_points):
    f = built
    assert isinstance(f, S.NdSpatialBandField) and "5-D harmonic" in repr(f)
    assert f.diagnostics["sparse_level"] == TEST_LEVEL
    assert f.diagnostics["bem_points"] < 0.2 * 5 * 7**4 * (S.NQ - 2 + S.NQ2 - 2)
    assert f.diagnostics["worst_step"] < 0
    rng = np.random.default_rng(21)
    on = ray_points(f.region, np.zeros(30), rng)
    s = f.sample(on)
    assert np.max(np.abs(f.V1n(on) - C_V1N)) < END_TOL and np.max(np.abs(s.V2n - 1)) < END_TOL
    e = f.region.closest(on)[2]
    assert np.max(np.linalg.norm(s.Qn - e, axis=1)) < END_TOL
    out = ray_points(f.region, np.full(30, f.delta), rng)
    assert np.max(np.abs(f.V1n(out))) < END_TOL and np.max(np.abs(f.sample(out).V2n)) < END_TOL
    for _ in range(3):  # the single-point (control loop) path is the same interpolant
        x = ray_points(f.region, np.array([0.5 * f.delta]), rng)
        np.testing.assert_allclose(f.sample(x).Qn[0], f.Qn(np.repeat(x, 2, 0))[0], atol=1e-12)


@pytest.mark.slow
def test_5d_ellipsoid_field_matches_its_bem_solution_in_the_band(built, ray_points):
    f = built
    rng = np.random.default_rng(22)
    x = ray_points(f.region, rng.uniform(0.3, 0.7, 40) * f.delta, rng)
    v, g = f.sol_v1n.evaluate(x, gradient=True)
    assert np.max(np.abs(f.V1n(x) - v)) < BEM_V * C_V1N
    qb = -g / np.linalg.norm(g, axis=1)[:, None]

    def angle(a):
        return np.degrees(np.arccos(np.clip(np.sum(a * qb, axis=1), -1.0, 1.0)))

    a_table, a_dist = angle(f.Qn(x)), angle(f.region.closest(x)[2])
    assert np.max(a_table) < BEM_Q_MAX
    assert np.mean(a_table) < BEM_Q_MEAN * np.mean(a_dist)


@pytest.mark.slow
def test_5d_ellipsoid_laplacian_is_small_and_the_distance_fields_is_not(built, ray_points,
                                                                        fd_laplacian):
    f = built
    rng = np.random.default_rng(23)
    x = ray_points(f.region, rng.uniform(0.3, 0.7, 20) * f.delta, rng)
    h = LAP_H * f.delta

    def lap(fn):
        return np.abs(fd_laplacian(fn, x, h, C_V1N / f.delta**2))

    assert np.mean(lap(f.V1n)) < LAP_MEAN
    dist = OffsetBandField(f.region, f.delta, f.delta_d, rho=f.rho)
    assert np.mean(lap(dist.V1n)) > 5 * LAP_MEAN
