"""The angle of the controller's ``Q_n`` to ``e_n`` over the whole band ``0 <= q_n <= delta``
(``field_angle(..., q_max=delta)``, issue #5: the bound a [GT] with ``k_Q`` needs, since the
switch-off condition is over the whole band, not only ``A_delta_d``).

- The planar enclosure stays finite up to ``Gamma_delta``: ``sup V_q < 0`` in every box, so
  ``tan(theta)`` is bounded in each.
- The rigorous whole-band ``theta_max`` is >= the angle between ``field.Qn(x)`` and the box
  normal at 10,000 fresh points of the whole band (not only ``A_delta_d``), within
  ``VACUITY_FACTOR`` of their maximum, and >= the inner-band bound (a superset).
- Radial fields: ``theta = 0`` over the whole band too; the level-set depth (an ``A_delta_d``
  quantity) is not reported for ``q_max != delta_d``.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from vpf_sym.certify import _field_angle as fa
from vpf_sym.control.bands import band_field
from vpf_sym.control.fields import RadialBandField
from vpf_sym.control.obstacles import Ball, Box
from vpf_sym.scenario import load_scenario

N_POINTS = 10_000
# Bernstein coefficients over boxes of a third of a grid cell overestimate the range of a
# cubic by O((h/3)^2) of its second derivative; the inner band measured 22.3 deg bound against
# 21.1 deg at 2e5 points: 1.25 leaves room for 10,000 fresh points seeing less of the peak.
VACUITY_FACTOR = 1.25


@pytest.fixture(scope="module")
def slab():
    sc = load_scenario("paper-fig7")
    o = sc.obstacles[0]
    fld = band_field(o, 2)
    box = Box(tuple(o.lower), tuple(o.upper), name=o.name)
    return fld, box


def _fresh_whole_band(fld, box, rng, n):
    """Uniform points of the whole band ``0 < q_n < delta`` round the slab (rejection from the
    bounding box, distances from the control layer's Box, not the curve's chart)."""
    lo, hi = np.asarray(box.lower), np.asarray(box.upper)
    pad = fld.rho + fld.delta
    out = np.empty((0, 2))
    while len(out) < n:
        x = rng.uniform(lo - pad, hi + pad, (4 * n, 2))
        d = box.signed_distance(x) - fld.rho
        out = np.vstack([out, x[(d > 0) & (d < fld.delta)]])
    return out[:n]


def test_whole_band_enclosure_finite_up_to_gamma_delta(slab):
    fld, _ = slab
    enc = fa.planar_tan_enclosure(fld, fld.delta)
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
    x = _fresh_whole_band(fld, box, np.random.default_rng(11), N_POINTS)
    d = box.signed_distance(x) - fld.rho
    assert np.any(d > fld.delta_d), "no sample outside A_delta_d"
    c = np.clip(np.sum(fld.Qn(x) * box.normal(x), axis=1), -1.0, 1.0)
    seen = float(np.max(np.arccos(c)))
    assert seen <= band.theta_max, f"angle {np.degrees(seen):.4f} deg above the bound " \
                                   f"{np.degrees(band.theta_max):.4f} deg"
    assert band.theta_max <= VACUITY_FACTOR * seen, (np.degrees(band.theta_max),
                                                     np.degrees(seen))
    assert np.sin(seen) <= band.sin_hi


def test_radial_field_whole_band_is_exact():
    ball = Ball((0.0, 0.0), 0.5, name="b")
    fld = RadialBandField(ball, 0.3, 0.12, key=("b",))
    angle = fa.field_angle(fld, SimpleNamespace(delta_d=0.12, delta=0.3, cells=()), q_max=0.3)
    assert angle.zero and angle.theta_max == 0.0 and angle.depth is None
    assert fa.lac_coupling_bound(2.0, 0.2, angle) == 0.2
