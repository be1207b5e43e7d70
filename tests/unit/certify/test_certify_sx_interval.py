"""The SX interval evaluator: exact on degenerate boxes, enclosing on random boxes, and the centred
form's quadratic overestimation rate.

Models: a planar 3-link arm built directly in CasADi (fixture ``arm3_model`` of conftest.py:
D, c, g, D^-1;
trig-heavy), and an expression that exercises every supported SX operation.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vpf_sym.certify.interval import Interval
from vpf_sym.certify.sx_interval import (
    IntervalFunction,
    SXIntervalEvaluator,
    UnsupportedOperationError,
)
from vpf_sym.exceptions import InputError

# Degenerate boxes: each of the ~500 instructions widens by <= 9 ulp (8-ulp libm widening + one
# outward step) relative to intermediate magnitudes ~10; 1e-11 absolute covers 500 x 9 x 2.2e-16
# x 10 with cancellation headroom.
DEGENERATE_WIDTH = 1e-11
# Centred form: overestimation O(h^2) vs natural O(h); fitted log-log slopes within +-0.3.
SLOPE_TOL = 0.3
N_BOXES = 300
N_SAMPLES = 400


def _arm_function(model) -> ca.Function:
    q, dq, D, c, g = model
    x = ca.vertcat(q, dq)
    return ca.Function("arm", [x], [ca.vertcat(ca.vec(D), c, g, ca.vec(ca.inv(D)))])


def _mixed_function(model=None) -> ca.Function:
    """Every supported op at least once (x in [0.2, 0.8]^3 keeps all of them defined)."""
    x = ca.SX.sym("x", 3)
    a, b, c = x[0], x[1], x[2]
    terms = [
        a + b, a - b, a * b, a / b, -a, ca.exp(a), ca.log(b), a**b, a**3, ca.sqrt(a), a**2,
        2 * a, ca.sin(a), ca.cos(b), ca.tan(a), ca.asin(a), ca.acos(b), ca.atan(c), a < b,
        a <= b, a == b, a != b, ca.logic_not(a < b), ca.logic_and(a < b, b < c),
        ca.logic_or(a < b, b < c), ca.floor(3 * a), ca.ceil(3 * b), ca.fmod(a, b), ca.fabs(a - b),
        ca.sign(a - b), ca.copysign(a, b - c), ca.if_else(a < b, c, a), ca.erf(a), ca.fmin(a, b),
        ca.fmax(b, c), 1 / a, ca.sinh(a), ca.cosh(b), ca.tanh(c), ca.asinh(a), ca.acosh(1 + b),
        ca.atanh(c), ca.atan2(a - 0.5, b - 0.5), ca.constpow(a, 2.5), ca.erfinv(a - 0.5),
        ca.log1p(a), ca.expm1(b), ca.hypot(a, b - c),
    ]
    return ca.Function("mixed", [x], [ca.vertcat(*terms)])


def _random_boxes(rng, n, dim, lo, hi, max_half_width):
    c = rng.uniform(lo, hi, (n, dim))
    w = rng.uniform(0, max_half_width, (n, dim))
    return Interval(np.maximum(c - w, lo), np.minimum(c + w, hi))


def _sample_in(box: Interval, rng, m):
    t = rng.random((box.lo.shape[0], m, box.lo.shape[1]))
    t[:, 0, :], t[:, 1, :] = 0.0, 1.0  # the corners lo and hi
    pts = box.lo[:, None, :] + t * (box.hi - box.lo)[:, None, :]
    return np.clip(pts, box.lo[:, None, :], box.hi[:, None, :])


def _numeric(f: ca.Function, pts: np.ndarray) -> np.ndarray:
    flat = pts.reshape(-1, pts.shape[-1])
    return np.asarray(f(flat.T)).T.reshape(*pts.shape[:-1], -1)


@pytest.mark.parametrize("make, lo, hi", [(_arm_function, -3.0, 3.0), (_mixed_function, 0.2, 0.8)])
def test_degenerate_boxes_match_numeric_evaluation(make, lo, hi, arm3_model):
    f = make(arm3_model)
    ev = SXIntervalEvaluator(f)
    rng = np.random.default_rng(1)
    x = rng.uniform(lo, hi, (200, f.size1_in(0)))
    enc = ev(Interval(x, x))[0]
    ref = _numeric(f, x[:, None, :])[:, 0, :]
    assert np.all((enc.lo <= ref) & (ref <= enc.hi)), f.name()
    assert np.max(enc.hi - enc.lo) <= DEGENERATE_WIDTH * max(1.0, np.abs(ref).max()), f.name()


@pytest.mark.parametrize("make, lo, hi, half", [
    (_arm_function, -3.0, 3.0, 0.5), (_arm_function, -3.0, 3.0, 0.01),
    (_mixed_function, 0.2, 0.8, 0.1), (_mixed_function, 0.2, 0.8, 0.002),
])
def test_natural_extension_encloses_sampled_values(make, lo, hi, half, arm3_model):
    f = make(arm3_model)
    ev = SXIntervalEvaluator(f)
    rng = np.random.default_rng(2)
    box = _random_boxes(rng, N_BOXES, f.size1_in(0), lo, hi, half)
    enc = ev(box)[0]
    vals = _numeric(f, _sample_in(box, rng, N_SAMPLES))
    ok = (enc.lo[:, None, :] <= vals) & (vals <= enc.hi[:, None, :])
    assert np.all(ok), f"{f.name()}: outputs {np.flatnonzero(~np.all(ok, axis=(0, 1)))} escape"


@pytest.mark.parametrize("output", [0, 4, 9, 12, 15, 20])
def test_centred_form_encloses_and_tightens_arm_entries(output, arm3_model):
    """Scalar arm entries (D11, D22, c1, g1, ...): the centred form encloses sampled values and is
    never wider than the natural extension."""
    full = _arm_function(arm3_model)
    x = ca.SX.sym("x", 6)
    F = IntervalFunction(ca.Function("entry", [x], [full(x)[output]]))
    assert F.centred
    rng = np.random.default_rng(3 + output)
    box = _random_boxes(rng, N_BOXES, 6, -3.0, 3.0, 0.05)
    enc, nat = F.enclose(box), F.natural(box)
    vals = F.evaluate(_sample_in(box, rng, N_SAMPLES).reshape(-1, 6)).reshape(N_BOXES, -1)
    assert np.all((enc.lo <= vals) & (vals <= enc.hi))
    assert np.all(enc.hi - enc.lo <= nat.hi - nat.lo)


def _overestimation_slopes(F: IntervalFunction, centre: np.ndarray):
    """Fit log(excess width) vs log(h) for natural and centred forms on cubes of half-width h.

    The true range width on a small cube is 2 h sum_i |df/dx_i(c)| + O(h^2), so the excess of the
    centred form is O(h^2) and that of the natural extension O(h) (dependency effect).
    """
    grad = np.asarray(F.jacobian(centre)).ravel()
    hs = 2.0 ** -np.arange(4, 11)
    ex_nat, ex_cen = [], []
    for h in hs:
        box = Interval(centre[None, :] - h, centre[None, :] + h)
        true_w = 2 * h * np.abs(grad).sum()
        nat, cen = F.natural(box), F.enclose(box)
        ex_nat.append((nat.hi - nat.lo)[0, 0] - true_w)
        ex_cen.append((cen.hi - cen.lo)[0, 0] - true_w)
    s_nat = np.polyfit(np.log(hs), np.log(np.abs(ex_nat)), 1)[0]
    s_cen = np.polyfit(np.log(hs), np.log(np.abs(ex_cen)), 1)[0]
    return s_nat, s_cen


def test_centred_form_overestimation_is_quadratic(arm3_model):
    q, dq, D, c, g = arm3_model
    x = ca.vertcat(q, dq)
    F = IntervalFunction(ca.Function("c1", [x], [c[0]]))
    s_nat, s_cen = _overestimation_slopes(F, np.array([0.3, -0.7, 1.1, 0.5, -0.4, 0.9]))
    assert abs(s_nat - 1.0) < SLOPE_TOL, s_nat
    assert abs(s_cen - 2.0) < SLOPE_TOL, s_cen


def test_discontinuous_functions_use_natural_extension_unless_declared():
    x = ca.SX.sym("x", 1)
    step = ca.Function("step", [x], [ca.if_else(x[0] < 0.5, x[0], x[0] + 10.0)])
    F = IntervalFunction(step)
    assert not F.centred
    enc = F.enclose(Interval(np.array([[0.4]]), np.array([[0.6]])))
    assert enc.lo[0, 0] <= 0.4 and enc.hi[0, 0] >= 10.6  # the jump is inside
    assert IntervalFunction(step, continuous=True).centred


def test_mx_function_is_expanded_and_multiple_inputs_work():
    a, b = ca.MX.sym("a", 2), ca.MX.sym("b")
    f = ca.Function("mx", [a, b], [ca.sin(a[0]) * b + a[1]])
    ev = SXIntervalEvaluator(f)
    A = Interval(np.array([[0.0, 1.0]]), np.array([[np.pi / 2, 2.0]]))
    B = Interval(np.array([[2.0]]), np.array([[3.0]]))
    out = ev(A, B)[0]
    assert out.lo[0, 0] <= 1.0 and abs(out.lo[0, 0] - 1.0) < 1e-14
    assert out.hi[0, 0] >= 5.0 and abs(out.hi[0, 0] - 5.0) < 1e-14


def test_unsupported_operation_is_named():
    x = ca.SX.sym("x")
    f = ca.Function("rem", [x], [ca.remainder(x, 2.0)])
    with pytest.raises(UnsupportedOperationError, match="OP_REMAINDER"):
        SXIntervalEvaluator(f)


def test_bad_shapes_raise_input_error():
    x = ca.SX.sym("x", 2)
    F = IntervalFunction(ca.Function("f", [x], [x[0] * x[1]]))
    with pytest.raises(InputError, match=r"shape \(nboxes, 2\)"):
        F.enclose(Interval(np.zeros((3, 3)), np.ones((3, 3))))
    y = ca.SX.sym("y", 2, 2)
    with pytest.raises(InputError, match="dense vector"):
        IntervalFunction(ca.Function("g", [y], [y[0, 0]]))
