"""ur5 joint-space band (scenario ur5-ball): the rigorous bounds are sound, and inf m is tight.

``m = e_n^T D(q)^-1 e_n`` (lower bound by the Rayleigh form, quadform.py) and
``sup (-phi_n)`` over the inner band times the declared velocity ball (velocity_sup.py) are
bounded by branch-and-bound (the LAC coupling bound: test_certify_ur5_coupling.py).
Independent check: 10,000 fresh states
drawn uniformly on the inner band (a random direction and a radius in ``[R, R + delta_d]``, not
the certifier's cube-face parametrisation) and in the velocity ball, with ``D`` and ``c`` from
Pinocchio (``robot.D``, ``robot.c``), not from the CasADi twin.
"""

from __future__ import annotations

import numpy as np
import pytest

from vpf_sym.certify.bnb import maximize, minimize
from vpf_sym.certify.estimate import optimize_sup

N_STATES = 10_000
M_GAP = 0.1  # the target gap for the bound of inf m (reached in ~15-25 s)
M_TIME = 90.0  # s: a limit only (the gap stops it first)
# Boxes, not seconds (deterministic on a loaded machine): the bound is finite after ~2e4 (boxes
# too wide for the residual bound are infinite first; ~15-20 s here). Soundness only: it is
# still loose then (the benchmark runs longer).
PHI_BOXES = 24_000
MODEL_RTOL = 1e-9  # CasADi twin vs Pinocchio: rounding only (~1e-15 over ~1e3 operations)


@pytest.fixture(scope="module")
def ur5(ur5_conditions, inner_band_states):
    sc, robot, o, oc, cell = ur5_conditions
    rng = np.random.default_rng(7)
    q, u = inner_band_states(o, rng, N_STATES)
    p = rng.normal(size=(N_STATES, 6))
    v = sc.certify.max_speed * rng.random((N_STATES, 1)) ** (1 / 6) * p / np.linalg.norm(
        p, axis=1, keepdims=True)  # uniform in the 6-ball
    return sc, robot, o, oc, cell, q, u, v


def _neg_phi(sc, robot, o, q, e, v):
    """-phi_n(q, v) with Pinocchio (MATH.md [7]; gravity compensated PD, ball: H = P_n/|q-c|)."""
    kp, kd = np.asarray(sc.pd.kp, float), np.asarray(sc.pd.kd, float)
    F = -kp * (q - np.asarray(sc.target, float)) - kd * v - robot.c(q, v)
    H = (np.eye(6) - np.outer(e, e)) / np.linalg.norm(q - np.asarray(o.center, float))
    return -(e @ np.linalg.solve(robot.D(q), F)) - v @ H @ v


def test_ur5_inf_m_bound_is_tight_and_below_every_state(ur5):
    sc, robot, o, oc, cell, q, u, _ = ur5
    lo, hi = cell.roots(oc.delta_d)
    r = minimize(cell.m, lo, hi, rel_gap=M_GAP, max_time=M_TIME, progress=False)
    assert r.converged and r.gap <= M_GAP, (r.bound, r.best_value, r.gap)
    assert r.bound <= r.best_value
    m = np.array([ui @ np.linalg.solve(robot.D(qi), ui) for qi, ui in zip(q, u, strict=True)])
    assert np.min(m) >= r.bound, (np.min(m), r.bound)
    # IPOPT's best (the "optimised" estimate) from the worst root box is above the bound too
    k = int(np.argmin([np.max(np.abs(r.best_point - lo[j]) - (hi[j] - lo[j]))
                       for j in range(len(lo))]))
    o_min = optimize_sup(cell.m.function, lo[k], hi[k], n_starts=2, sense="min",
                         starts=r.best_point[None, :])
    assert o_min.value >= r.bound
    # the CasADi twin agrees with Pinocchio at the certifier's worst point (same quantity)
    qb = np.asarray(cell.q(r.best_point)).ravel()
    eb = (qb - np.asarray(o.center, float)) / np.linalg.norm(qb - np.asarray(o.center, float))
    np.testing.assert_allclose(r.best_value, eb @ np.linalg.solve(robot.D(qb), eb),
                               rtol=MODEL_RTOL)


def test_ur5_sup_neg_phi_bound_is_above_every_state(ur5):
    sc, robot, o, oc, cell, q, u, v = ur5
    f = cell.neg_phi.velocity_sup
    lo, hi = cell.roots(oc.delta_d)
    r = maximize(f, lo, hi, rel_gap=0.1, max_boxes=PHI_BOXES, max_time=np.inf, progress=False)
    assert np.isfinite(r.bound) and r.bound >= r.best_value
    vals = np.array([_neg_phi(sc, robot, o, qi, ui, vi) for qi, ui, vi in zip(q, u, v,
                                                                                 strict=True)])
    assert vals.max() <= r.bound, (vals.max(), r.bound)
    # the state the certifier reports is a state of the set, and its value is -phi_n there
    st = f.state(r.best_point)
    qb, vb = np.array(st["q"]), np.array(st["v"])
    eb = (qb - np.asarray(o.center, float)) / np.linalg.norm(qb - np.asarray(o.center, float))
    assert np.linalg.norm(vb) <= sc.certify.max_speed * (1 + 1e-12)
    np.testing.assert_allclose(r.best_value, _neg_phi(sc, robot, o, qb, eb, vb),
                               rtol=MODEL_RTOL)
