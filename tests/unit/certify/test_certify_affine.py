"""Affine arithmetic over SX programs (vpf_sym.certify._affine): sound for each operation and
for long chains, rigorous under rounding, second-order tight, and tighter than intervals on a
dependency-heavy chain (the 3-link arm's inertia, fixture ``arm3_model`` of conftest.py).

Soundness is checked against sampled values (a sampled value outside the enclosure is a bug,
whatever the sample size); tightness against a dense 1-D grid (the true range up to the grid
step's second-order error, far below the enclosure's excess).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vpf_sym.certify.interval import Interval
from vpf_sym.certify.sx_interval import IntervalFunction, SXIntervalEvaluator

N_BOXES = 200
N_SAMPLES = 300
# Excess over the true range of a smooth function: O(h^2) for affine forms (the nonlinear
# remainders are second order), fitted log-log slope within +-0.3 (as the centred form's test).
SLOPE_TOL = 0.3
# Float evaluation of sampled points may differ from the exact value by a few ulp of the
# intermediate magnitudes (<= 10 here, ~50 operations): 1e-12 absolute covers that.
EVAL_TOL = 1e-12
# The arm's D at half-width 0.05 rad, median width / sampled range over the entries that vary:
# affine 1.53 measured (first-order exact; 300 samples in 3-D see ~80-90 % of the range), the
# natural extension 5.8, the centred form 2.5. Allowed: affine <= 2, natural >= 2x affine.
ARM_AFFINE_RATIO = 2.0


def _unary_cases():
    """(name, expression of x (2,), box range) with the operation applied to a nonlinear inner
    expression (so correlations matter), inside the operation's domain."""
    x = ca.SX.sym("x", 2)
    a, b = x[0], x[1]
    inner = a * b + 0.3 * a - b  # in [-1.3, 1.3] on [-1, 1]^2
    pos = 2.0 + a * b + 0.5 * a  # in [0.5, 3.5]
    return x, [
        ("add", a + b * a, (-1, 1)), ("sub", inner - a * b, (-1, 1)),
        ("mul", inner * (a - b), (-1, 1)), ("div", inner / pos, (-1, 1)),
        ("neg", -inner, (-1, 1)), ("twice", 2 * inner, (-1, 1)),
        ("sq", inner**2, (-1, 1)), ("sqrt", ca.sqrt(pos), (-1, 1)), ("inv", 1 / pos, (-1, 1)),
        ("sin", ca.sin(3 * inner), (-1, 1)), ("cos", ca.cos(3 * inner), (-1, 1)),
        ("exp", ca.exp(inner), (-1, 1)),
        # operations without an affine rule: the interval result as a form without noise
        ("atan", ca.atan(inner) * a, (-1, 1)), ("fabs", ca.fabs(inner) - a, (-1, 1)),
        ("pow", ca.constpow(pos, 2.5) - b, (-1, 1)), ("fmin", ca.fmin(a, b) * a, (-1, 1)),
        ("if_else", ca.if_else(a < b, a * b, b) + a, (-1, 1)),
    ]


def _boxes(rng, n, dim, lo, hi, max_half):
    c = rng.uniform(lo, hi, (n, dim))
    h = rng.uniform(0, max_half, (n, dim)) * rng.random((n, 1))
    return Interval(np.maximum(c - h, lo), np.minimum(c + h, hi))


def _samples(rng, box, n):
    u = rng.random((box.lo.shape[0], n, box.lo.shape[1]))
    u[:, :2] = np.round(u[:, :2])  # two random corners per box
    return box.lo[:, None, :] + (box.hi - box.lo)[:, None, :] * u


@pytest.mark.parametrize("case", range(len(_unary_cases()[1])),
                         ids=[c[0] for c in _unary_cases()[1]])
def test_affine_encloses_every_operation(case):
    x, cases = _unary_cases()
    name, expr, (lo, hi) = cases[case]
    f = ca.Function(name, [x], [expr])
    ev = SXIntervalEvaluator(f)
    rng = np.random.default_rng(100 + case)
    box = _boxes(rng, N_BOXES, 2, lo, hi, 0.6)
    enc = ev.affine(box)[0]
    pts = _samples(rng, box, N_SAMPLES)
    vals = np.asarray(f(pts.reshape(-1, 2).T)).reshape(N_BOXES, N_SAMPLES)
    assert not np.any(np.isnan(enc.lo) | np.isnan(enc.hi)), name
    assert np.all(vals >= enc.lo - EVAL_TOL) and np.all(vals <= enc.hi + EVAL_TOL), name
    # never looser than the interval evaluation (intersected with it at every step)
    nat = ev(box)[0]
    assert np.all(enc.lo >= nat.lo) and np.all(enc.hi <= nat.hi), name


def test_affine_rounding_is_rigorous_under_cancellation():
    """(x + 1e16) - 1e16 at x = 1: floats give 0 or 2, the exact value 1 must be enclosed;
    and x * (1/3) * 3 - x is exactly 0 (its float value is not)."""
    x = ca.SX.sym("x")
    f = SXIntervalEvaluator(ca.Function("f", [x], [ca.vertcat((x + 1e16) - 1e16,
                                                              x * (1 / 3.0) * 3 - x)]))
    one = np.ones((1, 1))
    enc = f.affine(Interval(one, one))[0]
    assert enc.lo[0, 0] <= 1.0 <= enc.hi[0, 0]
    assert enc.lo[0, 1] <= 0.0 <= enc.hi[0, 1]
    assert enc.hi[0, 0] - enc.lo[0, 0] < 64.0  # a few ulp of 1e16 (2 each), not the whole line


def test_affine_outside_the_domain_gives_the_interval_convention():
    """sqrt across 0 and 1/x across 0: the affine rule does not apply; the result is the
    interval one (sqrt: its natural domain; 1/x: the whole line), never NaN."""
    x = ca.SX.sym("x")
    f = SXIntervalEvaluator(ca.Function("f", [x], [ca.vertcat(ca.sqrt(x), 1 / x)]))
    box = Interval(np.array([[-0.5], [0.0]]), np.array([[2.0], [1.0]]))
    enc = f.affine(box)[0]
    np.testing.assert_array_less(enc.lo[:, 0], 1e-300)
    assert np.all(enc.hi[:, 0] >= np.sqrt(box.hi[:, 0]))
    assert np.all(np.isinf(enc.lo[:, 1:])) and np.all(np.isinf(enc.hi[:, 1:]))
    assert not np.any(np.isnan(enc.lo) | np.isnan(enc.hi))


def test_affine_excess_is_second_order():
    """f(x) = sin(x) cos(x) - x / 2 + x^3 / 7 (heavy dependency: the natural extension's
    excess is first order): the affine excess over the grid range falls like h^2."""
    x = ca.SX.sym("x")
    expr = ca.sin(x) * ca.cos(x) - x / 2 + x**3 / 7
    f = ca.Function("f", [x], [expr])
    ev = SXIntervalEvaluator(f)
    c = 0.4
    hs = np.array([0.2, 0.1, 0.05, 0.025, 0.0125])
    ex_aff, ex_nat = [], []
    for h in hs:
        box = Interval(np.array([[c - h]]), np.array([[c + h]]))
        grid = np.asarray(f(np.linspace(c - h, c + h, 20001)[None, :])).ravel()
        true = grid.max() - grid.min()
        a = ev.affine(box)[0]
        n = ev(box)[0]
        ex_aff.append(a.hi[0, 0] - a.lo[0, 0] - true)
        ex_nat.append(n.hi[0, 0] - n.lo[0, 0] - true)
    slope_aff = np.polyfit(np.log(hs), np.log(ex_aff), 1)[0]
    slope_nat = np.polyfit(np.log(hs), np.log(ex_nat), 1)[0]
    assert abs(slope_aff - 2.0) <= SLOPE_TOL, (slope_aff, ex_aff)
    assert abs(slope_nat - 1.0) <= SLOPE_TOL, (slope_nat, ex_nat)


def test_affine_tightens_the_inertia_chain(arm3_model):
    """D(q) of the 3-link arm (a chain of products of sines and cosines): sound on random
    boxes, and close to the sampled range where the natural extension is not."""
    q, _, D, _, _ = arm3_model
    F = IntervalFunction(ca.Function("D", [q], [ca.vec(D)]), affine=True)
    plain = IntervalFunction(ca.Function("D", [q], [ca.vec(D)]))
    rng = np.random.default_rng(5)
    c = rng.uniform(-np.pi, np.pi, (N_BOXES, 3))
    box = Interval(c - 0.05, c + 0.05)
    enc = F.enclose(box)
    nat = plain.natural(box)
    pts = _samples(rng, box, N_SAMPLES)
    vals = F.evaluate(pts.reshape(-1, 3)).reshape(N_BOXES, N_SAMPLES, -1)
    assert np.all(vals >= enc.lo[:, None, :] - EVAL_TOL)
    assert np.all(vals <= enc.hi[:, None, :] + EVAL_TOL)
    rng_s = vals.max(axis=1) - vals.min(axis=1)
    live = rng_s > 1e-3 * rng_s.max()  # entries that vary (D33 is constant ...)
    ratio_aff = np.median(((enc.hi - enc.lo)[live]) / rng_s[live])
    ratio_nat = np.median(((nat.hi - nat.lo)[live]) / rng_s[live])
    assert ratio_aff <= ARM_AFFINE_RATIO, ratio_aff
    assert ratio_nat >= 2.0 * ratio_aff, (ratio_nat, ratio_aff)


def test_affine_slopes_find_the_coordinates_that_matter():
    """f = sin(x0) + 0 * x1 + x2^2: the split heuristic ranks x0 and x2 above the unused x1,
    and is >= 0 and finite."""
    x = ca.SX.sym("x", 3)
    F = IntervalFunction(ca.Function("f", [x], [ca.sin(x[0]) + x[2] ** 2 + 0 * x[1]]),
                         affine=True)
    box = Interval(np.array([[0.2, -0.5, 0.5]]), np.array([[0.6, 0.5, 1.5]]))
    enc, slopes = F.affine_slopes(box)
    assert np.all(np.isfinite(slopes)) and np.all(slopes >= 0)
    width = box.hi - box.lo
    score = (slopes[0, 0] * width[0])
    assert score[0] > score[1] and score[2] > score[1]
    assert enc.lo[0, 0] <= np.sin(0.2) + 0.25 and enc.hi[0, 0] >= np.sin(0.6) + 2.25
