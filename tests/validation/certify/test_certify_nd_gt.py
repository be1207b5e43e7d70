"""Rigorous N-D [GT] (``vpf_sym.certify._nd_gt``, ``_kernel_enclosure``) on ur5-ball.

[GT]: ``a = Q_t . F0 > 0`` at the rest levels where the LAC is off (``K >= 0``: ``chi_T >=
1/2``), off the caps, in the polar chart about ``g``. Checked against independent answers:

- the polar-chart functions equal the face-chart ones of ``_nd_blac`` (themselves tested
  against the numeric controller in ``test_certify_nd_blac.py``) at the same joint states;
- the structure the search relies on (``t_monotone``): along every ray ``P`` increases, ``h``
  decreases and ``a`` is affine in ``t``, by finite differences;
- the kernel enclosure contains the kernel sum at fresh random points of random boxes in both
  charts (soundness) and is first-order tight (width within a small factor of the sampled
  range on small boxes: not vacuous);
- the search's bound holds at fresh random feasible points of a sub-region it certifies
  (converged, bound > 0), and with the region complemented (``K <= 0``, where the PD drifts
  away from ``xi_r``) it does not certify: its bound stays below the sampled inf there (< 0).
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.certify import _nd_blac as nb
from vpf_sym.certify import _nd_gt as gt
from vpf_sym.certify import blac
from vpf_sym.certify._kernel_enclosure import ANGLE_PAD, FaceChart, SphereKernelSum, cap_radius
from vpf_sym.certify.conditions import build_conditions
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.sx_interval import IntervalFunction
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import load_robot

SCENARIO = "ur5-ball"
GAINS = {"alpha1": 6003.0, "c_qdot": 46.5, "alpha2": 13.1, "v_sat": 2.4, "d_c": 46.5,
         "alpha1_eps": 0.081}  # the certified ur5-ball gains (README, session 2)
N_POINTS = 3000
N_FRESH = 10_000
# Both charts evaluate the same O(1) formulas in double precision (shells r^-4, r >= 0.3, amplify
# rounding ~100x): observed <= 4e-15.
TWIN_ATOL = 1e-10
# Finite differences of affine functions in t: exact up to rounding of O(1) values / step 1e-3.
AFFINE_ATOL = 1e-9
# First-order tightness: on boxes of half-width 0.01 the enclosure's width is 2 r |grad K| plus
# O(r^2); the cap radius r exceeds the box's extent along the gradient by <= sqrt(5) (5 free
# coordinates): observed ratio to the sampled range ~1.7 (median).
TIGHT_RATIO = 4.0
# 500 uniform samples of a 4-D box image come within ~10 % of the farthest vertex's angle
CAP_SAMPLED = 0.8
SUB_TIME = 30.0  # [s] limit of the sub-region searches
NEG_TIME = 5.0  # [s] limit of the search that must not certify (a limit keeps it sound)
SUB_HALF = 0.05  # half-width of the sub-boxes in theta [rad] and v (face coordinates)


@pytest.fixture(scope="module")
def setting():
    sc = load_scenario(SCENARIO)
    robot = load_robot(sc)
    o = sc.obstacles[0]
    fld, _, _ = blac.lac_setup(sc, robot, o, GAINS)
    oc = build_conditions(sc, robot, o, 1.2)
    prob = nb.nd_rest_problem(sc, robot, oc, fld, GAINS)
    assert prob is not None
    return sc, robot, fld, prob, prob.polar


def _random(lower, upper, n, rng):
    k = rng.integers(0, lower.shape[0], n)
    return lower[k] + rng.random((n, lower.shape[1])) * (upper[k] - lower[k])


def _face_y(fld, q):
    """Face-chart coordinates ``(t, w)`` of joint states ``q`` (n, N)."""
    d = q - np.asarray(fld.region.center)
    r = np.linalg.norm(d, axis=1)
    u = d / r[:, None]
    return np.column_stack([r - fld.region.radius, u / np.max(np.abs(u), axis=1)[:, None]])


def test_polar_functions_equal_the_face_chart_ones(setting):
    _, _, fld, prob, pp = setting
    rng = np.random.default_rng(21)
    y = _random(pp.lower, pp.upper, N_POINTS, rng)
    q = np.asarray(pp.q(y.T)).T
    yf = _face_y(fld, q)
    for name, fp, ff in (("a", pp.a, prob.psi_off), ("h", pp.h, prob.h), ("P", pp.P, prob.P)):
        np.testing.assert_allclose(np.asarray(fp(y.T)).ravel(), np.asarray(ff(yf.T)).ravel(),
                                   atol=TWIN_ATOL, err_msg=name)
    np.testing.assert_allclose(pp.kernel.evaluate(y)[:, 0], np.asarray(prob.off(yf.T)).ravel(),
                               atol=TWIN_ATOL, err_msg="kernel sum")
    # the caps are the theta bounds: every root-box point is off the caps
    assert np.all(np.abs(np.asarray(prob.cap(yf.T)).ravel()) <= prob.cap_cos + 1e-9)


def test_rays_are_monotone_as_the_search_assumes(setting):
    *_, pp = setting
    assert pp.t_monotone  # gravity-compensated PD: F0 affine in q
    rng = np.random.default_rng(22)
    y = _random(pp.lower, pp.upper, 500, rng)
    ts = np.linspace(pp.lower[0, 0], pp.upper[0, 0], 61)
    vals = {k: [] for k in ("a", "h", "P")}
    for t in ts:
        yt = y.copy()
        yt[:, 0] = t
        for k in vals:
            vals[k].append(np.asarray(getattr(pp, k)(yt.T)).ravel())
    a, h, P = (np.array(vals[k]) for k in ("a", "h", "P"))
    assert np.all(np.diff(P, axis=0) > 0)
    assert np.all(np.diff(h, axis=0) <= 1e-12)
    np.testing.assert_allclose(np.diff(a, 2, axis=0), 0.0, atol=AFFINE_ATOL)


@pytest.mark.parametrize("chart", ["face", "polar"])
def test_kernel_enclosure_contains_fresh_samples_and_is_tight(setting, chart):
    _, _, fld, prob, pp = setting
    lac = fld.lac
    if chart == "face":
        K = SphereKernelSum(fld.region.center, fld.region.radius, lac.samples,
                            np.asarray(lac.labels) - nb._avg_threshold(1 - nb.THETA), lac.width,
                            FaceChart(fld.dim))
        lower, upper = prob.lower, prob.upper
    else:
        K, lower, upper = pp.kernel, pp.lower, pp.upper
    rng = np.random.default_rng(23)
    ratios = []
    for hw in (0.01, 0.05, 0.3):
        c = _random(lower, upper, 150, rng)
        k = rng.integers(0, lower.shape[0], 150)
        face = lower[k] == upper[k]  # keep the fixed face coordinate of each root box
        lo = np.where(face, c, np.maximum(c - hw, lower.min(axis=0)))
        hi = np.where(face, c, np.minimum(c + hw, upper.max(axis=0)))
        enc = K.enclose(Interval(lo, hi))
        pts = lo[:, None, :] + rng.random((150, 400, lo.shape[1])) * (hi - lo)[:, None, :]
        v = K.evaluate(pts.reshape(-1, lo.shape[1])).reshape(150, 400)
        assert np.all(v >= enc.lo) and np.all(v <= enc.hi), (chart, hw)
        if hw == 0.01:
            ratios = (enc.hi[:, 0] - enc.lo[:, 0]) / np.maximum(np.ptp(v, axis=1), 1e-12)
    assert np.median(ratios) < TIGHT_RATIO, np.median(ratios)


def test_cap_radius_contains_the_box_image():
    rng = np.random.default_rng(24)
    lo = rng.uniform(-1, 0.8, (200, 5))
    hi = lo + rng.uniform(0, 0.4, (200, 5))
    lo[:, 0] = hi[:, 0] = 1.0  # a face of the cube
    u0, r = cap_radius(lo, hi)
    pts = lo[:, None] + rng.random((200, 500, 5)) * (hi - lo)[:, None]
    pts /= np.linalg.norm(pts, axis=2, keepdims=True)
    ang = 2 * np.arcsin(np.minimum(np.linalg.norm(pts - u0[:, None], axis=2) / 2, 1))
    assert np.all(ang.max(axis=1) <= r)
    # exact up to the pad (a vertex attains it): the vertices themselves reach r - ANGLE_PAD
    bits = ((np.arange(32)[:, None] >> np.arange(5)[None]) & 1).astype(bool)
    verts = np.where(bits[None], hi[:, None], lo[:, None])
    verts /= np.linalg.norm(verts, axis=2, keepdims=True)
    vang = 2 * np.arcsin(np.minimum(np.linalg.norm(verts - u0[:, None], axis=2) / 2, 1))
    np.testing.assert_allclose(vang.max(axis=1), r - ANGLE_PAD, rtol=1e-12, atol=1e-15)
    assert np.median(ang.max(axis=1) / r) > CAP_SAMPLED  # dense samples come close


def _sub_box(pp, y0, half):
    """The box ``y0 +- half`` in ``theta`` and ``v`` (full ``t``, ``y0``'s face of the cube)
    inside ``y0``'s root box."""
    k = int(np.flatnonzero(np.all((pp.lower <= y0) & (y0 <= pp.upper), axis=1))[0])
    lo = np.maximum(pp.lower[k], y0 - half)
    hi = np.minimum(pp.upper[k], y0 + half)
    lo[0], hi[0] = pp.lower[k, 0], pp.upper[k, 0]
    fixed = pp.lower[k] == pp.upper[k]
    lo[fixed], hi[fixed] = pp.lower[k, fixed], pp.upper[k, fixed]
    return lo[None], hi[None]


def _sampled_min(pp, rng, sign):
    y = _random(pp.lower, pp.upper, 200_000, rng)
    y = y[_feasible(pp, y, sign)]
    v = np.asarray(pp.a(y.T)).ravel()
    return y, v


def _feasible(pp, y, sign=1.0):
    ok = sign * pp.kernel.evaluate(y)[:, 0] >= 0
    ok &= np.asarray(pp.P(y.T)).ravel() >= 0
    ok &= np.abs(np.asarray(pp.h(y.T)).ravel()) <= pp.tau
    return ok


def _search(pp, lo, hi, kernel, target, max_time):
    fa, fh, fP = (IntervalFunction(f, continuous=True) for f in (pp.a, pp.h, pp.P))
    return gt.gt_search(fa, fh, fP, None, kernel, lo, hi, pp.tau, 1.0, target, max_time,
                        progress=False, t_monotone=pp.t_monotone)


def _rest_points(pp, lo, hi, n, rng):
    """``n`` random directions of the box at their rest level ``h = 0`` (bisection: ``h``
    decreases along rays), with a random offset inside the shell ``|h| <= tau``."""
    y = lo + rng.random((n, lo.shape[1])) * (hi - lo)
    a, b = np.full(n, lo[0, 0]), np.full(n, hi[0, 0])
    for _ in range(60):
        y[:, 0] = 0.5 * (a + b)
        pos = np.asarray(pp.h(y.T)).ravel() > 0
        a, b = np.where(pos, y[:, 0], a), np.where(pos, b, y[:, 0])
    y[:, 0] = np.clip(y[:, 0] + rng.uniform(-1e-4, 1e-4, n), lo[0, 0], hi[0, 0])
    return y


def test_search_bound_holds_at_fresh_points_and_certifies(setting):
    *_, pp = setting
    rng = np.random.default_rng(25)
    y, v = _sampled_min(pp, rng, 1.0)
    lo, hi = _sub_box(pp, y[int(np.argmin(v))], SUB_HALF)  # round the smallest sampled a
    r = _search(pp, lo, hi, pp.kernel, 1e-3, SUB_TIME)
    assert r.converged and r.bound > 0, r  # not vacuous: the sub-region is certified
    fresh = _rest_points(pp, lo, hi, 4 * N_FRESH, rng)
    fresh = fresh[_feasible(pp, fresh)][:N_FRESH]
    assert len(fresh) == N_FRESH, len(fresh)
    vals = np.asarray(pp.a(fresh.T)).ravel()
    assert np.all(vals >= r.bound), (vals.min(), r.bound)
    assert r.bound <= r.best_value


def test_search_does_not_certify_where_the_lac_is_on(setting):
    """Complemented region ``K <= 0`` (the LAC on): rest levels with ``a < 0`` exist there (the
    PD alone drifts away from ``xi_r``); the search must not certify, and its bound must stay
    below the smallest sampled value of the sub-box."""
    *_, pp = setting
    rng = np.random.default_rng(26)
    y, v = _sampled_min(pp, rng, -1.0)
    assert v.min() < 0  # the condition is false there
    lo, hi = _sub_box(pp, y[int(np.argmin(v))], SUB_HALF)
    r = _search(pp, lo, hi, pp.kernel.negated(), 1e-3, NEG_TIME)
    assert not (r.converged and r.bound > 0), r
    assert r.bound <= v.min()


@pytest.mark.parametrize("rigorous", [0.0037, -0.2])
def test_condition_labels_match_what_was_proven(setting, monkeypatch, rigorous):
    """The certificate's method column: a positive rigorous bound is labelled by the method
    that produced it; a bound that does not prove the condition reports the best value found
    and says "sampled"."""
    from vpf_sym.certify.certificate import Bound

    *_, prob, _ = setting

    def fake(_, opts):
        return {k: Bound(k, "min", rigorous, 0.37, 0.46, 0.99, None, True, 10, 1.0)
                for k in ("rest_on", "rest_off")}

    monkeypatch.setattr(nb, "nd_rest_bounds", fake)
    conds, notes = nb.nd_conditions(prob, "ball", {}, {"max_time": 1.0, "rel_gap": 0.1})
    by = {c.name.split()[0]: c for c in conds}
    assert set(by) == {"[11rF]", "[GT]"}
    for key, c in zip(("rest_on", "rest_off"), (by["[11rF]"], by["[GT]"]), strict=True):
        if rigorous > 0:
            assert c.method == nb.METHODS[key] and c.value == rigorous and c.passed
            assert "rigorous" in c.detail and not notes
        else:
            assert c.method.startswith("sampled") and c.value == 0.37
            assert "NOT certified" in c.detail and len(notes) == 2
