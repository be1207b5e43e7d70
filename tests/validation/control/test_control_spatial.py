"""3-D BEM band fields (box inflated with rounded edges, ellipsoid): exact boundary values,
Q_n = e_n on Gamma and Gamma_delta (Hopf, by construction of the table), the table vs direct
BEM evaluation, Q_n . Q_t = 0 for the N-D LAC, and the per-obstacle cache.

Run at a coarse resolution (the properties checked are structural; the shipped resolution's
accuracy is in the report): CELLS = 6 (as shipped), NA = 7, NQ = 5.
"""

import numpy as np
import pytest

from vpf_sym.control import _spatial, bands
from vpf_sym.control.fields import NdLac
from vpf_sym.control.obstacles import Box, Ellipsoid
from vpf_sym.scenario import Obstacle

EXACT = 1e-12  # boundary values and Hopf: the table holds them at its end levels (rounding)
V_TOL = 8e-2  # table vs direct BEM, max |V1n| (coarse 7-node table; measured 4.8e-2 box at the
#               rounded edges, 1.9e-2 ellipsoid; shipped 11-node table: 3.1e-2, 7.7e-3)
QN_MEDIAN_TOL = 6e-2  # median |Q_n - Q_n^BEM| (measured 3.0e-2 box, 2.2e-3 ellipsoid)


@pytest.fixture(scope="module", params=["box", "ellipsoid"])
def spatial(request):
    mp = pytest.MonkeyPatch()
    mp.setattr(_spatial, "CELLS", 6)
    mp.setattr(_spatial, "NA", 7)
    mp.setattr(_spatial, "NQ", 5)
    mp.setattr(_spatial, "NQ2", 4)
    if request.param == "box":
        reg, rho = Box((0.3, -0.2, 0.1), (0.6, 0.2, 0.3)), 0.05
    else:
        reg, rho = Ellipsoid((0.4, 0.0, 0.3), (0.15, 0.1, 0.08)), 0.0
    f = _spatial.build_spatial_field(reg, 0.1, 0.04, rho)
    yield f, mp
    mp.undo()


def _levels(f, z, q):
    return _spatial._level_points(f.region, f.rho, f.center, f.scale, z, q)


def test_boundary_values_and_hopf(spatial):
    f, _ = spatial
    rng = np.random.default_rng(0)
    z = rng.normal(size=(300, 3))
    z /= np.abs(z).max(axis=1)[:, None]
    on, out = _levels(f, z, 0.0), _levels(f, z, f.delta)
    np.testing.assert_allclose(f.signed_distance(on), 0.0, atol=1e-9)
    np.testing.assert_allclose(f.V1n(on), 1.0, atol=EXACT)
    np.testing.assert_allclose(f.V1n(out), 0.0, atol=EXACT)
    np.testing.assert_allclose(f.V2n(out), 0.0, atol=EXACT)
    np.testing.assert_allclose(f.V2n(_levels(f, z, f.delta_d)), 1.0, atol=EXACT)
    for x in (on, out):
        e = f.region.closest(x)[2]
        np.testing.assert_allclose(f.Qn(x), e, atol=1e-9)  # Q_n = e_n (Hopf)


def test_table_vs_direct_bem_and_lac_orthogonal(spatial):
    f, _ = spatial
    rng = np.random.default_rng(1)
    z = rng.normal(size=(150, 3))
    z /= np.abs(z).max(axis=1)[:, None]
    x = np.concatenate([_levels(f, z[i : i + 1], q)
                        for i, q in enumerate(rng.uniform(0.15, 0.85, 150) * f.delta)])
    dom = f.sol_v1n.domain
    x = x[dom.level(x) < -1e-6]  # inside the discrete (meshed) band only
    assert len(x) > 100
    V, G = f.sol_v1n.evaluate(x)
    assert np.max(np.abs(f.V1n(x) - V)) < V_TOL
    qn = -G / np.linalg.norm(G, axis=1)[:, None]
    err = np.linalg.norm(f.Qn(x) - qn, axis=1)
    assert np.median(err) < QN_MEDIAN_TOL
    g = np.array([0.0, 0.0, 1.0])
    lac = NdLac(x[0], x[1], "projected", x[:20], np.zeros(20), 0.05, 0.05, g=g)
    smp = f.with_lac(lac).sample(x)
    assert np.max(np.abs(np.sum(smp.Qn * smp.Qt, axis=1))) < EXACT


def test_band_field_uses_bem_when_enabled_and_caches(spatial):
    """With HARMONIC_3D the 3-D ellipsoid gets the BEM field, built once (the build itself is
    replaced by the fixture's field to keep the test fast; the cache logic is what is tested)."""
    f, mp = spatial
    if not isinstance(f.region, Ellipsoid):
        pytest.skip("one shape is enough for the cache")
    calls = []

    def build(region, delta, dd, rho, key=()):
        calls.append((region, delta, dd, rho))
        return f

    mp.setattr(bands, "build_spatial_field", build)
    mp.setattr(bands, "HARMONIC_3D", True)
    bands.clear_cache()
    o = Obstacle(shape="ellipsoid", center=(0.4, 0.0, 0.3), semi_axes=(0.15, 0.1, 0.08),
                 band=0.1, name="e")
    assert bands.band_field(o, 3) is f and bands.band_field(o, 3) is f
    assert len(calls) == 1 and calls[0][1:] == (0.1, bands.INNER * 0.1, 0.0)
    mp.setattr(bands, "HARMONIC_3D", False)
    assert not isinstance(bands.band_field(o, 3), _spatial.SpatialBandField)
    assert len(calls) == 1
    bands.clear_cache()


def test_gamma_samples_lie_on_gamma(spatial):
    """Partition/gain samples of Gamma (random and projected key points) sit on q_n = 0, i.e.
    on the inflated surface for the box (rho > 0), with the outward normal."""
    from vpf_sym.control.gains import gamma_samples

    f, _ = spatial
    p, n, _ = gamma_samples(f, 40, np.random.default_rng(2), include=f.center[None] + 0.5)
    np.testing.assert_allclose(f.signed_distance(p), 0.0, atol=1e-9)
    np.testing.assert_allclose(f.region.closest(p)[2], n, atol=1e-9)
    assert len(p) == 41
