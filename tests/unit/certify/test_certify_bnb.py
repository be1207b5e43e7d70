"""Interval branch-and-bound on functions with known optima; soundness; pruning; limits."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from vpf_sym.certify import maximize, minimize
from vpf_sym.exceptions import InputError

N_RANDOM = 10_000  # fresh random states for the soundness checks


def _fn(n, build, name="f"):
    x = ca.SX.sym("x", n)
    return ca.Function(name, [x], [build(x)])


def test_trig_2d_known_maximum_within_gap():
    """max of sin x cos y + x/3 on [-3, 3]^2: y = 0, cos x = -1/3, so the value is
    sqrt(8)/3 + acos(-1/3)/3."""
    f = _fn(2, lambda x: ca.sin(x[0]) * ca.cos(x[1]) + x[0] / 3)
    true = math.sqrt(8) / 3 + math.acos(-1 / 3) / 3
    r = maximize(f, [-3, -3], [3, 3], rel_gap=1e-4, progress=False)
    assert r.converged and r.gap <= 1e-4
    assert r.bound >= true >= r.best_value
    assert r.upper_bound == r.bound and r.lower_bound == r.best_value
    np.testing.assert_allclose(r.best_point, [math.acos(-1 / 3), 0.0], atol=2e-2)


def test_constrained_maximum_on_disc():
    """max x + y over the unit disc (box [-2, 2]^2): sqrt 2 at (1, 1)/sqrt 2."""
    f = _fn(2, lambda x: x[0] + x[1])
    g = _fn(2, lambda x: ca.sumsqr(x), "g")
    r = maximize(f, [-2, -2], [2, 2], [(g, -np.inf, 1.0)], rel_gap=1e-5, progress=False)
    assert r.converged
    assert r.bound >= math.sqrt(2) >= r.best_value
    assert r.bound - r.best_value <= 1e-5 * r.bound
    assert float(g(r.best_point)) <= 1.0


def test_annulus_band_minimum():
    """min of x over the annulus 0.25 <= |x|^2 <= 1 intersected with y >= 0.2: -sqrt(1 - 0.04)."""
    f = _fn(2, lambda x: x[0])
    g = _fn(2, lambda x: ca.sumsqr(x), "g")
    r = minimize(f, [-2, 0.2], [2, 2], [(g, 0.25, 1.0)], rel_gap=1e-6, progress=False)
    true = -math.sqrt(1 - 0.04)
    assert r.sense == "min" and r.converged
    assert r.bound <= true <= r.best_value
    assert r.lower_bound == r.bound


def test_styblinski_tang_5d_minimum():
    """5-D Styblinski-Tang on [-5, 5]^5 (2^5 local minima): min 5 * ST1(x*) at x_i* = -2.903534
    (a root of 4 x^3 - 32 x + 5 = 0); the interval method does not know it is separable."""
    f = _fn(5, lambda x: 0.5 * ca.sum1(x**4 - 16 * x**2 + 5 * x))
    xs = min(np.roots([4.0, 0.0, -32.0, 5.0]).real)
    true = 5 * 0.5 * (xs**4 - 16 * xs**2 + 5 * xs)
    r = minimize(f, -5 * np.ones(5), 5 * np.ones(5), rel_gap=0.02, progress=False, max_time=30)
    assert r.converged and r.gap <= 0.02
    assert r.bound <= true <= r.best_value


def test_arm_mass_matrix_maximum_is_the_extended_arm(arm3_model, arm3_max_d11):
    """D11 of the 3-link arm is largest with the arm straight (every cross term cos <= 1)."""
    q, _, D, _, _ = arm3_model
    f = ca.Function("D11", [q], [D[0, 0]])
    r = maximize(f, -np.pi * np.ones(3), np.pi * np.ones(3), rel_gap=1e-3, progress=False)
    assert r.converged
    assert r.bound >= arm3_max_d11 >= r.best_value
    assert (r.bound - arm3_max_d11) / arm3_max_d11 <= 1e-3


def _coriolis_problem(arm3_model, q_free=(0, 1, 2)):
    """c1(q, dq) over q_i in [-pi, pi] (i in q_free; others fixed at 0), |dq| <= 2."""
    q, dq, _, c, _ = arm3_model
    x = ca.vertcat(q, dq)
    f = ca.Function("c1", [x], [c[0]])
    ball = ca.Function("speed2", [x], [ca.sumsqr(dq)])
    qb = np.array([np.pi if i in q_free else 0.0 for i in range(3)])
    return f, ball, np.r_[-qb, -2 * np.ones(3)], np.r_[qb, 2 * np.ones(3)]


def _random_feasible(rng, lower, upper, ball, vbar2, n):
    pts = rng.uniform(lower, upper, (4 * n, lower.size))
    ok = np.asarray(ball(pts.T)).ravel() <= vbar2
    return pts[ok][:n]


def test_soundness_against_random_states_even_when_stopped_early(arm3_model):
    """sup c1 over joint box x velocity ball |dq| <= 2, stopped by a box limit: the bound still
    exceeds c1 at 10,000 fresh random feasible states and the best value found."""
    f, ball, lower, upper = _coriolis_problem(arm3_model)
    r = maximize(f, lower, upper, [(ball, 0.0, 4.0)], rel_gap=1e-9, max_boxes=20_000,
                 progress=False)
    assert not r.converged and r.boxes_pending > 0
    pts = _random_feasible(np.random.default_rng(11), lower, upper, ball, 4.0, N_RANDOM)
    assert pts.shape[0] == N_RANDOM
    vals = np.asarray(f(pts.T)).ravel()
    assert r.bound >= vals.max() and r.bound >= r.best_value
    assert r.best_value >= vals.max() * 0.9  # the search also found a near-worst state


def test_soundness_converged_with_velocity_ball(arm3_model):
    """Same with q1 (c does not depend on it) and q3 fixed: 4 effective dimensions, converges."""
    f, ball, lower, upper = _coriolis_problem(arm3_model, q_free=(1,))
    r = maximize(f, lower, upper, [(ball, 0.0, 4.0)], rel_gap=0.05, progress=False, max_time=60)
    assert r.converged and r.gap <= 0.05
    pts = _random_feasible(np.random.default_rng(12), lower, upper, ball, 4.0, N_RANDOM)
    assert r.bound >= np.asarray(f(pts.T)).max()
    assert float(ball(r.best_point)) <= 4.0


def test_constraints_prune_whole_set_and_cut_the_unconstrained_maximum():
    f = _fn(2, lambda x: x[0])
    g = _fn(2, lambda x: ca.sumsqr(x), "g")
    empty = maximize(f, [2, 2], [3, 3], [(g, 0.0, 1.0)], progress=False)
    assert empty.bound == -np.inf and empty.best_point is None and empty.boxes_pending == 0
    cut = maximize(f, [-2, -2], [2, 2], [(g, 0.0, 1.0)], rel_gap=1e-6, progress=False)
    assert cut.bound >= 1.0 >= cut.best_value and cut.bound < 1.0 + 1e-5  # not 2 (the box)


def test_minimize_mirrors_maximize():
    f = _fn(3, lambda x: ca.sin(x[0] * x[1]) + ca.cos(x[2]) * x[0])
    neg = _fn(3, lambda x: -(ca.sin(x[0] * x[1]) + ca.cos(x[2]) * x[0]))
    lo, hi = [-1, -2, 0], [2, 1, 3]
    a = minimize(f, lo, hi, rel_gap=1e-3, progress=False)
    b = maximize(neg, lo, hi, rel_gap=1e-3, progress=False)
    assert a.bound == -b.bound and a.best_value == -b.best_value
    assert a.boxes_explored == b.boxes_explored


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"lower": [1.0, 0.0], "upper": [0.0, 1.0]}, "lower must be <= upper"),
        ({"lower": [0.0], "upper": [1.0]}, r"lower must have shape \(2,\)"),
        ({"lower": [0.0, np.inf], "upper": [1.0, np.inf]}, "lower must be finite"),
        ({"constraints": [(None,)]}, "constraint 0 must be a tuple"),
        ({"constraints": [("g", 1.0, 0.0)]}, "constraint 0 needs lo <= hi"),
        ({"rel_gap": -1.0}, "rel_gap and abs_gap must be >= 0"),
    ],
)
def test_bad_input_raises_one_line_input_error(kwargs, match):
    f = _fn(2, lambda x: x[0] * x[1])
    g = _fn(2, lambda x: x[0], "g")
    args = {"lower": [0.0, 0.0], "upper": [1.0, 1.0], "constraints": (), "progress": False}
    args.update(kwargs)
    args["constraints"] = [tuple(g if c == "g" else c for c in item)
                           for item in args["constraints"]]
    with pytest.raises(InputError, match=match) as err:
        maximize(f, **args)
    assert "\n" not in str(err.value)


def test_vector_output_rejected():
    f = _fn(2, lambda x: x)
    with pytest.raises(InputError, match="scalar output"):
        maximize(f, [0, 0], [1, 1], progress=False)
