"""Lower estimates of a sup: Sobol sampling and multi-start IPOPT, on known optima."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from vpf_sym.certify import maximize, optimize_sup, sample_sup
from vpf_sym.exceptions import InputError

# 2^16 Sobol points in 2-D: spacing ~ 4/256; a smooth max is missed by ~ |f''| spacing^2 ~ 1e-3.
SAMPLING_TOL = 5e-3
# IPOPT converges to its tolerance 1e-8; the feasibility repair can move the point by ~1e-7.
IPOPT_TOL = 1e-6


def _disc_problem():
    x = ca.SX.sym("x", 2)
    f = ca.Function("f", [x], [x[0] + x[1]])
    g = ca.Function("g", [x], [ca.sumsqr(x)])
    return f, g


def test_sampling_is_a_lower_estimate_close_to_the_sup():
    f, g = _disc_problem()
    est = sample_sup(f, [-2, -2], [2, 2], [(g, 0.0, 1.0)], n=2**16, seed=3)
    assert est.method == "sampling" and est.evaluations == 2**16
    assert math.sqrt(2) - SAMPLING_TOL <= est.value <= math.sqrt(2)
    assert float(g(est.point)) <= 1.0
    assert est.feasible == pytest.approx(2**16 * math.pi / 16, rel=0.02)  # disc / box area


def test_ipopt_finds_the_constrained_maximum_at_a_feasible_point():
    f, g = _disc_problem()
    est = optimize_sup(f, [-2, -2], [2, 2], [(g, 0.0, 1.0)], n_starts=4)
    assert math.sqrt(2) - IPOPT_TOL <= est.value <= math.sqrt(2)
    assert float(g(est.point)) <= 1.0  # strictly feasible (repaired if IPOPT overshot)
    np.testing.assert_allclose(est.point, [math.sqrt(0.5)] * 2, atol=1e-6)
    low = optimize_sup(f, [-2, -2], [2, 2], [(g, 0.0, 1.0)], sense="min", n_starts=4)
    assert -math.sqrt(2) <= low.value <= -math.sqrt(2) + IPOPT_TOL


def test_three_methods_bracket_a_multimodal_sup():
    """sampling <= ipopt <= sup <= branch-and-bound bound, on a function with many local maxima."""
    x = ca.SX.sym("x", 3)
    f = ca.Function("f", [x], [ca.sin(3 * x[0]) * ca.cos(2 * x[1]) + 0.3 * ca.sin(5 * x[2]) * x[0]])
    lo, hi = -2 * np.ones(3), 2 * np.ones(3)
    s = sample_sup(f, lo, hi, n=4096, seed=0)
    o = optimize_sup(f, lo, hi, n_starts=8, seed=0)
    b = maximize(f, lo, hi, rel_gap=1e-3, progress=False, initial_points=o.point)
    assert s.value <= o.value + 1e-12 <= b.bound + 1e-12
    assert b.best_value >= o.value  # seeded with the IPOPT point
    assert b.converged


def test_infeasible_set_gives_minus_infinity():
    f, g = _disc_problem()
    est = sample_sup(f, [2, 2], [3, 3], [(g, 0.0, 1.0)], n=256)
    assert est.value == -np.inf and est.point is None and est.feasible == 0


def test_bad_sense_is_rejected():
    f, _ = _disc_problem()
    with pytest.raises(InputError, match="sense must be 'max' or 'min'"):
        sample_sup(f, [0, 0], [1, 1], sense="sup")
