"""6-D joint-space box (ur5): the N-D band field with a sparse-grid table in the controller.

A 6-D harmonic BEM build is beyond the test budget (6-D ellipsoid: ~3 min on the loaded test
machine, two solves of 768 unknowns and ~10,000 BEM evaluations for the tables), and a 6-D box
is not built harmonic by default at all (its aligned mesh has 2916 patches per surface, over
``_spatial_nd.MAX_PATCHES``: the distance fallback). So the table here is filled on the 6-D
box chart, levels and sparse grid (``SPARSE[6]``) from an exact stand-in field with the right
end values (``C`` on Gamma, 0 on Gamma_delta, ``V2n`` 1 on Gamma_delta_d) and a tangential part
that couples all six axes, and put in the field cache under the obstacle's key. What is
checked is what the controller builds on such a table: ``u_l`` zero outside the band,
continuous across Gamma_delta, ``Q_n . Q_t = 0``, ``Q_n = e_n`` on Gamma, and the closed loop:
the ur5 pans 2 rad with the box on its PD path, VPF reaches without penetrating. The accuracy
of the harmonic BEM tables is in ``test_control_spatial_nd5_bem.py`` (N = 5) and in the
``_spatial_nd`` module docstring (N = 5, 6; ``benchmarks/bench_control.py --nd 5 6``).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from vpf_sym.control import _spatial_nd as S
from vpf_sym.control import bands, build_controller
from vpf_sym.control.fields import C_V1N
from vpf_sym.scenario.check import check_scenario
from vpf_sym.scenario.load import load_scenario
from vpf_sym.sim import simulate

ORTHO_TOL = 1e-12  # Q_t is P_n g / |P_n g|: orthogonal to Q_n to rounding
END_TOL = 1e-9  # Q_n = e_n on Gamma: the table is constant on its end level
EDGE_EPS = 1e-4  # Gamma_delta - EDGE_EPS delta: u_l must have faded to O(EDGE_EPS)
EDGE_TOL = 1e-2  # |u_l| there / max_force: V2n, V2t vanish linearly at Gamma_delta (slope
# O(1/delta)), so |u_l| ~ EDGE_EPS x O(1) x max_force; 1e-2 leaves a 100x margin
IMAGE_AMP = 0.1  # tangential part of the stand-in / C (keeps it monotone across the band)


class _Exact:
    def __init__(self, fn):
        self.fn = fn

    def represent(self, x, gradient=False):
        return self.fn(x), None


def _stand_in(region, rho, q0, q1, v0):
    """``v0 (q1 - q)/(q1 - q0) + sin^2(pi (q - q0)/(q1 - q0)) H`` with ``H`` the Green's
    function summed over the 64 mirror images of a point inside the box (even, all axes
    coupled)."""
    n = region.dim
    lo, hi = np.asarray(region.lower), np.asarray(region.upper)
    c, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    p0 = 0.3 * half / math.sqrt(n)
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))

    def images(x):
        r = np.linalg.norm((x - c)[:, None, :] - signs[None] * p0, axis=2)
        return np.sum(r ** (2.0 - n), axis=1)

    ref = c.copy()
    ref[0] += half[0] + rho
    scale = IMAGE_AMP * v0 / float(images(ref[None])[0])

    def fn(x):
        q = region.closest(x)[0] - rho
        t = (q - q0) / (q1 - q0)
        return v0 * (1 - t) + np.sin(np.pi * t) ** 2 * scale * images(x)

    return fn


def _no_build(*args, **kwargs):
    raise AssertionError("a 6-D box BEM build started in a test: use the stand-in field")


@pytest.fixture(scope="module")
def scene():
    sc = load_scenario("ur5-box", check=False)  # the ur5 pans 2 rad, the box on its PD path
    robot = check_scenario(sc)
    obs = sc.obstacles[0]
    region = bands.band_region(obs, 6)
    delta, dd = bands.band_params(obs)
    rho = bands.ROUNDING * delta
    ch, _, kappa = S._chart_and_maps(region, delta, rho)
    kappa += S.GRADING * delta
    level = S.SPARSE[6]
    F1 = S._table(_Exact(_stand_in(region, rho, 0.0, delta, C_V1N)), ch,
                  S._qlevels(S.NQ, 0.0, delta, kappa), C_V1N, level)
    F2 = S._table(_Exact(_stand_in(region, rho, dd, delta, 1.0)), ch,
                  S._qlevels(S.NQ2, dd, delta, kappa + dd), 1.0, level)
    assert np.all(np.diff(F1, axis=-1)[np.any(F1[..., 1:-1] != 0, axis=-1)] < 0)  # monotone
    key = bands._key(obs, 6, "harmonic")
    bands.clear_cache()
    bands.FIELD_CACHE[key] = S.NdSpatialBandField(region, delta, dd, rho, ch, F1, F2, kappa,
                                                  kappa + dd, None, None, key=key)
    try:
        with pytest.MonkeyPatch.context() as mp:  # the stand-in, never a (minutes) 6-D build
            mp.setattr(bands, "build_nd_field", _no_build)
            ctrl = build_controller(sc, robot)
    finally:
        bands.clear_cache()
    return sc, robot, ctrl


@pytest.mark.slow
def test_6d_steering_is_confined_continuous_and_orthogonal(scene, ray_points):
    _, _, ctrl = scene
    steer = ctrl.steering[0]
    f = steer.field
    assert isinstance(f, S.NdSpatialBandField) and f.dim == 6 and f.lac is not None
    rng = np.random.default_rng(31)
    dq = np.zeros(6)
    outside = ray_points(f.region, rng.uniform(1.0, 1.5, 20) * f.delta, rng, rho=f.rho)
    assert all(np.all(steer.u(q, dq) == 0.0) for q in outside)
    edge = ray_points(f.region, np.full(20, (1 - EDGE_EPS) * f.delta), rng, rho=f.rho)
    inside = ray_points(f.region, np.full(20, 0.5 * f.delta), rng, rho=f.rho)
    assert max(np.linalg.norm(steer.u(q, dq)) for q in edge) < EDGE_TOL * steer.max_force
    assert max(np.linalg.norm(steer.u(q, dq)) for q in inside) > 100 * EDGE_TOL * EDGE_EPS
    band = ray_points(f.region, rng.uniform(0.0, 1.0, 200) * f.delta, rng, rho=f.rho)
    s = f.sample(band)
    assert np.max(np.abs(np.sum(s.Qn * s.Qt, axis=1))) < ORTHO_TOL
    on = ray_points(f.region, np.zeros(20), rng, rho=f.rho)
    assert np.max(np.linalg.norm(f.Qn(on) - f.region.closest(on)[2], axis=1)) < END_TOL
    for k in range(3):  # single-point path (the control loop's) = vectorised path
        np.testing.assert_allclose(f.sample(band[k : k + 1]).Qn[0], s.Qn[k], atol=1e-12)


@pytest.mark.slow
def test_6d_ur5_box_vpf_reaches_without_penetration(scene):
    sc, robot, ctrl = scene
    res = simulate(sc, robot=robot, controller=ctrl)
    m = res.metrics
    assert m.reached and not m.penetrated and m.min_clearance[0] > 0, m
    assert (res.trajectory.clearance[:, 0] < ctrl.steering[0].field.delta).any()  # it steered
