"""Rigorous N-D BLAC (``vpf_sym.certify._nd_blac``): no rest point with the built 6-D LAC.

ur5-ball (joint space, a ball in 6-D), with the certified gains of the session-2 certificate
(``alpha1`` cap 6003, ``eps`` 0.081, ``alpha2`` 13.1). Checked against independent answers:

- the SX functions (``psi``, ``h``, the switch-off constraint) equal the numeric controller's
  field (``fld.sample``) and PD at random band points (the exact rewrites are right);
- the inertia-free rest characterisation: an equilibrium of the actual closed loop (found by
  root finding on ``u(q, 0) - g(q)``, with the LAC gain set to 0 so that the SPF stall
  exists) has ``h = 0`` and ``psi = 0``; with the certified ``alpha2`` the same point has
  ``psi > 0`` (the LAC removes it);
- soundness: a rigorous bound over a sub-region holds at 10,000 fresh random points of it;
- not vacuous: without the LAC the sampled ``inf psi`` at the rest levels is negative (the
  condition would fail), with it positive.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from vpf_sym.certify import _nd_blac as nb
from vpf_sym.certify import blac
from vpf_sym.certify.bnb import minimize
from vpf_sym.certify.conditions import build_conditions
from vpf_sym.certify.estimate import sample_sup
from vpf_sym.certify.sx_interval import IntervalFunction
from vpf_sym.control.controller import Controller
from vpf_sym.control.steering import ObstacleSteering
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import load_robot

SCENARIO = "ur5-ball"
GAINS = {"alpha1": 6003.0, "c_qdot": 46.5, "alpha2": 13.1, "v_sat": 2.4, "d_c": 46.5,
         "alpha1_eps": 0.081}  # the certified ur5-ball gains (README, session 2)
N_POINTS = 2000
N_FRESH = 10_000
# Both sides are double-precision evaluations of the same formulas on O(1) quantities (the
# shells r^-4 with r >= 0.3 amplify rounding ~100x): observed <= 5e-13.
TWIN_ATOL = 1e-10
# The equilibrium is found to brentq's xtol 1e-14 in r; |dh/dr| <= ~30 there, and u(q, 0) - g(q)
# is O(1): residuals <= 1e-10 are rounding, an O(1e-3) one would mean a wrong rest formula.
REST_ATOL = 1e-9
CHI_ATOL = 1e-7  # avg0 is lowered by 1e-9 (a superset); smoothstep' <= 7.5 / 0.25 = 30 scales it
SUB_HALF = 0.08  # half-width of the soundness sub-region in the face coordinates
SUB_TIME = 30.0  # [s] limit of its branch-and-bound (converges in ~5 s alone on this machine)


@pytest.fixture(scope="module")
def setting():
    sc = load_scenario(SCENARIO)
    robot = load_robot(sc)
    o = sc.obstacles[0]
    fld, _, pd = blac.lac_setup(sc, robot, o, GAINS)
    oc = build_conditions(sc, robot, o, 1.2)
    prob = nb.nd_rest_problem(sc, robot, oc, fld, GAINS)
    assert prob is not None
    return sc, robot, fld, pd, oc, prob


def _random_y(prob, n, rng):
    k = rng.integers(0, prob.lower.shape[0], n)
    return prob.lower[k] + rng.random((n, prob.lower.shape[1])) * (prob.upper[k] - prob.lower[k])


def test_sx_rest_functions_equal_the_controllers_field(setting):
    sc, robot, fld, pd, _, prob = setting
    rng = np.random.default_rng(5)
    y = _random_y(prob, N_POINTS, rng)
    q = np.asarray(prob.q(y.T)).T
    smp = fld.sample(q)
    F0 = np.array([pd(qi, np.zeros(6)) - robot.g(qi) for qi in q])
    w = 1.0 - smp.chi_T
    psi = np.sum(smp.Qt * F0, axis=1) + GAINS["alpha2"] * smp.V2t * w * np.sum(smp.Qt**2, axis=1)
    P = -np.sum(smp.Qn * F0, axis=1)
    h = np.minimum(GAINS["alpha1"], np.maximum(P, 0) + GAINS["alpha1_eps"]) * smp.V2n - P
    np.testing.assert_allclose(np.asarray(prob.psi(y.T)).ravel(), psi, atol=TWIN_ATOL)
    np.testing.assert_allclose(np.asarray(prob.h(y.T)).ravel(), h, atol=TWIN_ATOL)
    np.testing.assert_allclose(np.asarray(prob.weight(y.T)).ravel(), w, atol=TWIN_ATOL)
    off = np.asarray(prob.off(y.T)).ravel()
    chi0 = 1.0 - nb.THETA  # [GT]'s region chi_T >= chi0 is off >= 0 (up to the 1e-9 widening)
    decided = np.abs(smp.chi_T - chi0) > CHI_ATOL
    assert np.array_equal((off >= 0)[decided], (smp.chi_T >= chi0)[decided])
    assert 0.9 * N_POINTS < decided.sum()


def test_a_real_equilibrium_has_h_and_psi_zero(setting):
    sc, robot, fld, pd, oc, _ = setting
    g0 = dict(GAINS, alpha2=0.0)
    steer = ObstacleSteering(sc.obstacles[0], fld, "vpf", g0, robot, "joint", 6)
    ctrl = Controller("vpf", pd, (steer,), robot, "joint", 6)
    c, R = np.asarray(sc.obstacles[0].center), sc.obstacles[0].radius
    e1 = np.eye(6)[0]  # c - q_d = e1 and K_p diagonal: the PD force on this ray is along e1

    def normal(r):
        q = c + r * e1
        return float(e1 @ (ctrl(q, np.zeros(6)) - robot.g(q)))

    r = brentq(normal, R + fld.delta_d, R + fld.delta - 1e-9, xtol=1e-14)
    q = c + r * e1
    resid = ctrl(q, np.zeros(6)) - robot.g(q)
    assert np.max(np.abs(resid)) < REST_ATOL  # an equilibrium of the closed loop
    y = np.concatenate([[r - R], e1])[:, None]  # face +x0 of the chart: w = e1
    p0 = nb.nd_rest_problem(sc, robot, oc, fld, g0)
    assert abs(float(p0.h(y))) < REST_ATOL and abs(float(p0.psi(y))) < REST_ATOL
    p1 = nb.nd_rest_problem(sc, robot, oc, fld, GAINS)
    assert float(p1.psi(y)) > 0.1  # the certified LAC pushes along Q_t there


def _cons(prob, region):
    cons = [(prob.h, -prob.tau, prob.tau), (prob.cap, -prob.cap_cos, prob.cap_cos)]
    if region == "off":
        cons.append((prob.off, 0.0, np.inf))
    return cons


def _feasible(prob, region, y):
    ok = np.abs(np.asarray(prob.h(y.T)).ravel()) <= prob.tau
    ok &= np.abs(np.asarray(prob.cap(y.T)).ravel()) <= prob.cap_cos
    if region == "off":
        ok &= np.asarray(prob.off(y.T)).ravel() >= 0
    return ok


@pytest.mark.parametrize("region", ["on", "off"])
def test_rigorous_bound_holds_at_fresh_points_of_a_sub_region(setting, region):
    *_, prob = setting
    f = prob.psi_on if region == "on" else prob.psi_off
    rng = np.random.default_rng(11)
    # the sub-region round the smallest sampled value at the rest levels
    y = _random_y(prob, 400_000, rng)
    ok = _feasible(prob, region, y)
    v = np.asarray(f(y[ok].T)).ravel()
    y0 = y[ok][int(np.argmin(v))]
    face = int(np.flatnonzero(np.abs(np.abs(y0[1:]) - 1.0) == 0)[0]) + 1
    lo, hi = y0 - SUB_HALF, y0 + SUB_HALF
    lo[0], hi[0] = prob.lower[0, 0], prob.upper[0, 0]
    lo[face] = hi[face] = y0[face]
    lo[1:], hi[1:] = np.maximum(lo[1:], -1.0), np.minimum(hi[1:], 1.0)
    r = minimize(IntervalFunction(f, continuous=True), lo, hi, _cons(prob, region),
                 rel_gap=0.5, max_time=SUB_TIME, progress=False)
    fresh = lo + rng.random((40 * N_FRESH, lo.size)) * (hi - lo)
    fresh = fresh[_feasible(prob, region, fresh)][:N_FRESH]
    assert len(fresh) == N_FRESH, len(fresh)
    vals = np.asarray(f(fresh.T)).ravel()
    assert np.all(vals >= r.bound), (vals.min(), r.bound)
    assert r.bound <= r.best_value
    assert r.converged and r.bound > 0, r  # not vacuous: the sub-region is certified


def _sampled_inf(prob, n_per_face=1 << 13):
    return min(sample_sup(prob.psi_on, prob.lower[k], prob.upper[k], _cons(prob, "on"),
                          n=n_per_face, seed=k, sense="min").value
               for k in range(prob.lower.shape[0]))


def test_condition_is_not_vacuous_without_the_lac(setting):
    sc, robot, fld, _, oc, prob = setting
    p0 = nb.nd_rest_problem(sc, robot, oc, fld, dict(GAINS, alpha2=0.0))
    s0, s1 = _sampled_inf(p0), _sampled_inf(prob)
    assert s0 < 0 < s1, (s0, s1)
