"""The Q_n angle bounds of ``vpf_sym.certify._field_angle`` (issue #5).

- The interval Bernstein enclosures of the slab field's interpolant (``V1n``, ``V_s``, ``V_q``
  and the chart factor ``|grad s|``) contain the values of the controller's own interpolant
  (``PiecewiseGrid.__call__``, ``ArcLineCurve.metric``) at random points of random boxes.
- The rigorous ``theta_max`` is >= the angle between ``field.Qn(x)`` and the box normal at
  10,000 fresh inner-band points, and within ``VACUITY_FACTOR`` of their maximum.
- The level-set depth ``D`` of ``A_delta_d`` (the [8b] stopping argument with the brake on
  ``(-Q_n . v)_+``) is <= its sampled estimate, and not far below it.
- Fields with ``Q_n = e_n`` (radial): ``theta = 0`` exactly, ``inf m_Q = inf m``, ``D = delta_d``.
- Over the whole band ``0 <= q_n <= delta`` (``field_angle(..., q_max=delta)``, what a [GT]
  with ``k_Q`` needs): the planar enclosure stays finite up to ``Gamma_delta`` (``sup V_q < 0``
  in every box), ``theta_max`` holds at 10,000 fresh whole-band points, within
  ``VACUITY_FACTOR``, and is >= the inner-band bound; radial fields give 0 there too, with no
  level-set depth (an ``A_delta_d`` quantity).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from vpf_sym.certify import _field_angle as fa
from vpf_sym.certify import _planar_enclosure as pe
from vpf_sym.control.bands import band_field
from vpf_sym.control.fields import C_V1N, RadialBandField
from vpf_sym.control.obstacles import Ball, Box
from vpf_sym.scenario import load_scenario

N_POINTS = 10_000
N_BOXES = 400  # random boxes of the enclosure test
PER_BOX = 8  # random points in each
# The enclosures hold for the exact interpolant; the controller evaluates it in floats
# (~20 operations on values <= 30): 1e-12 absolute covers that rounding.
FLOAT_SLACK = 1e-12
# Bernstein coefficients over boxes of a third of a grid cell overestimate the range of a
# cubic by O((h/3)^2) of its second derivative; measured 22.3 deg against 21.1 deg at 2e5
# points: a factor 1.25 leaves room for fewer samples (the fresh 10,000 see less of the peak).
VACUITY_FACTOR = 1.25
# Depth: sampled sup |grad V1n| per level bin is <= the true sup, so the sampled depth is an
# over-estimate; the rigorous one must lie below it, and above 0.8 of it (boxes of h/3).
DEPTH_FACTOR = 0.8


@pytest.fixture(scope="module")
def slab():
    sc = load_scenario("paper-fig7")
    o = sc.obstacles[0]
    fld = band_field(o, 2)
    box = Box(tuple(o.lower), tuple(o.upper), name=o.name)
    return fld, box


def _interior(rng, lo, hi, n):
    """Points strictly inside [lo, hi] (away from cell edges, where the float lookup may pick
    the neighbouring cell's cubic)."""
    pad = 1e-9 * np.maximum(hi - lo, 1e-300)
    return lo + pad + rng.random(n) * (hi - lo - 2 * pad)


def test_cell_enclosure_contains_interpolant(slab):
    fld, _ = slab
    grid = fld.grid1
    u_top = fld.delta_d / grid.hq
    bx = pe._planar_boxes(fld, 0.0, u_top, pe.SUBDIVISIONS)
    rng = np.random.default_rng(0)
    idx = rng.choice(len(bx["s_lo"]), N_BOXES, replace=False)
    k = np.repeat(idx, PER_BOX)
    s = _interior(rng, bx["s_lo"][k], bx["s_hi"][k], len(k))
    q = _interior(rng, bx["q"].lo[k], bx["q"].hi[k], len(k))
    val, vs, vq = grid(s, q)
    metric = fld.curve.metric(s, q)
    for name, x, enc in (("V", val[0], bx["V"]), ("V_s", vs[0], bx["Vs"]),
                         ("V_q", vq[0], bx["Vq"]), ("|grad s|", metric, bx["metric"])):
        lo, hi = enc.lo[k] - FLOAT_SLACK, enc.hi[k] + FLOAT_SLACK
        bad = (x < lo) | (x > hi)
        assert not np.any(bad), f"{name}: {bad.sum()} values outside their box enclosure"
    # and the enclosures are not trivially wide: V_s spans at most ~its sampled spread x 3
    span = (bx["Vs"].hi - bx["Vs"].lo)[idx]
    assert np.median(span) < 0.05 * np.max(np.abs(bx["Vs"].hi)), "V_s enclosures too wide"


def _fresh_band(fld, box, rng, n, q_max=None):
    """Uniform points of the band 0 < q_n < q_max (default delta_d: the inner band) round the
    slab (rejection from the bounding box, distances from the control layer's Box, not the
    curve's chart)."""
    q_max = fld.delta_d if q_max is None else q_max
    lo, hi = np.asarray(box.lower), np.asarray(box.upper)
    pad = fld.rho + q_max
    out = np.empty((0, 2))
    while len(out) < n:
        x = rng.uniform(lo - pad, hi + pad, (4 * n, 2))
        d = box.signed_distance(x) - fld.rho
        out = np.vstack([out, x[(d > 0) & (d < q_max)]])
    return out[:n]


def test_theta_bound_holds_and_is_not_vacuous(slab):
    fld, box = slab
    oc = SimpleNamespace(delta_d=fld.delta_d, cells=())
    angle = fa.field_angle(fld, oc)
    assert angle.rigorous and not angle.zero
    x = _fresh_band(fld, box, np.random.default_rng(1), N_POINTS)
    c = np.clip(np.sum(fld.Qn(x) * box.normal(x), axis=1), -1.0, 1.0)
    seen = float(np.max(np.arccos(c)))
    assert seen <= angle.theta_max, f"angle {np.degrees(seen):.4f} deg above the bound " \
                                    f"{np.degrees(angle.theta_max):.4f} deg"
    assert angle.theta_max <= VACUITY_FACTOR * seen, (np.degrees(angle.theta_max),
                                                      np.degrees(seen))
    assert np.cos(seen) >= angle.cos_lo and np.sin(seen) <= angle.sin_hi


def test_level_depth_below_sampled_estimate(slab):
    fld, box = slab
    enc = pe.planar_tan_enclosure(fld, fld.delta_d)
    D = pe.level_depth(fld, fld.delta_d, enc=enc)
    assert 0 < D < fld.delta_d
    # sampled: V1n and |grad V1n| at fresh points, sup |grad| per level bin, V_d+ sampled on
    # the level q_n = delta_d
    rng = np.random.default_rng(2)
    x = _fresh_band(fld, box, rng, 50_000)
    v, g = fld.V1n(x), np.linalg.norm(fld.grad_V1n(x), axis=1)
    s = rng.uniform(0, fld.curve.period, 20_000)
    v_d = float(np.max(fld.V1n(fld.curve.point(s, np.full(s.shape, fld.delta_d)))))
    edges = np.linspace(v_d, C_V1N, 101)
    b = np.clip(np.searchsorted(edges, v) - 1, 0, 99)
    gmax = np.zeros(100)
    np.maximum.at(gmax, b[(v >= v_d)], g[v >= v_d])
    assert np.all(gmax > 0), "a level bin got no sample"
    d_sampled = float(np.sum(np.diff(edges) / gmax))
    assert DEPTH_FACTOR * d_sampled <= D <= d_sampled, (D, d_sampled)


def test_radial_field_is_exact():
    ball = Ball((0.0, 0.0), 0.5, name="b")
    fld = RadialBandField(ball, 0.3, 0.12, key=("b",))
    angle = fa.field_angle(fld, SimpleNamespace(delta_d=0.12, cells=()))
    assert angle.zero and angle.theta_max == 0.0 and angle.depth == 0.12
    assert fa.mq_lower_bound(0.75, 0.2, angle) == 0.75
    assert fa.lac_coupling_bound(2.0, 0.2, angle) == 0.2
    whole = fa.field_angle(fld, SimpleNamespace(delta_d=0.12, delta=0.3, cells=()), q_max=0.3)
    assert whole.zero and whole.theta_max == 0.0 and whole.depth is None
    assert fa.lac_coupling_bound(2.0, 0.2, whole) == 0.2


def test_whole_band_enclosure_finite_up_to_gamma_delta(slab):
    fld, _ = slab
    enc = pe.planar_tan_enclosure(fld, fld.delta)
    assert np.all(np.isfinite(enc["tan_box"])), "a box with sup V_q >= 0: tan unbounded"
    assert float(np.max(enc["q_hi"])) >= fld.delta, "the boxes stop short of Gamma_delta"


def test_whole_band_theta_bound_holds_and_is_not_vacuous(slab):
    fld, box = slab
    oc = SimpleNamespace(delta_d=fld.delta_d, delta=fld.delta, cells=())
    band = fa.field_angle(fld, oc, q_max=fld.delta)
    inner = fa.field_angle(fld, oc)
    assert band.rigorous and not band.zero and band.depth is None
    assert inner.depth is not None and inner.depth > 0  # default path unchanged
    assert band.theta_max >= inner.theta_max
    x = _fresh_band(fld, box, np.random.default_rng(11), N_POINTS, fld.delta)
    d = box.signed_distance(x) - fld.rho
    assert np.any(d > fld.delta_d), "no sample outside A_delta_d"
    c = np.clip(np.sum(fld.Qn(x) * box.normal(x), axis=1), -1.0, 1.0)
    seen = float(np.max(np.arccos(c)))
    assert seen <= band.theta_max, f"angle {np.degrees(seen):.4f} deg above the bound " \
                                   f"{np.degrees(band.theta_max):.4f} deg"
    assert band.theta_max <= VACUITY_FACTOR * seen, (np.degrees(band.theta_max),
                                                     np.degrees(seen))
    assert np.sin(seen) <= band.sin_hi


def test_mq_and_coupling_bounds_algebra():
    """``e_n^T L Q_n >= cos m - sin k`` and ``|e_n^T L Q_t| <= sin sup m + k`` on random SPD
    ``L`` and directions within the angle (the algebra of the module docstring)."""
    rng = np.random.default_rng(3)
    angle = fa.FieldAngle(*((0.4,) + fa._from_tan(np.tan(0.4))[1:]), True, "test", 0.4, 0, 0.0)
    for _ in range(2000):
        A = rng.normal(size=(2, 2))
        L = A @ A.T + 0.1 * np.eye(2)
        e = rng.normal(size=2)
        e /= np.linalg.norm(e)
        t = np.array([-e[1], e[0]])
        th = rng.uniform(-0.4, 0.4)
        Qn = np.cos(th) * e + np.sin(th) * t
        Qt = rng.uniform(-1, 1) * np.array([-Qn[1], Qn[0]])
        m, k = e @ L @ e, np.linalg.norm(L @ e - (e @ L @ e) * e)
        assert e @ L @ Qn >= fa.mq_lower_bound(m, k, angle) - 1e-12
        assert abs(e @ L @ Qt) <= fa.lac_coupling_bound(m, k, angle) + 1e-12
