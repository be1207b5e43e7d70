"""The pointwise ``alpha1'`` the certified gains select (MATH.md §4 alternative, [7], (13a)).

- ``pointwise_alpha1`` and ``rest_v2n`` against their defining identities;
- the controller's drift ``f_x``, ``Lambda^-1`` for the polar arm against MATH.md [5]
  (``Lambda^-1 = I / M``);
- the whole chain: polar arm in the slab's inner band with pointwise gains, the true normal
  acceleration ``q_n'' = e_n^T x'' + v^T grad^2 q_n v`` (Pinocchio forward dynamics of
  ``ctrl(q, dq)``) equals ``(eps + C_qdot (-v_n)_+) m_Q`` wherever the PD pulls inward and the
  cap does not bind, i.e. (13a) holds with the margin ``eps m_Q`` exactly.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from vpf_sym.control import build_controller
from vpf_sym.control._pointwise import EPS_KEY, normal_hessian, pointwise_alpha1, rest_v2n
from vpf_sym.control.obstacles import Ball, Box
from vpf_sym.scenario import load_scenario
from vpf_sym.scenario.check import load_robot

RTOL = 1e-12  # closed-form identities: rounding only
# drift: ABA vs MATH.md [5] (rounding) plus the central difference of J along dq for Jdot dq,
# step 1e-6 |dq|: truncation ~1e-12, rounding ~1e-16 / 1e-6 = 1e-10 relative
DRIFT_ATOL = 1e-8
# normal acceleration through Pinocchio, the BEM-tabulated Q_n and the same drift: the law
# cancels phi_n up to the drift's error times C_qdot/m-scale factors ~10
ACC_ATOL = 1e-7
N_STATES = 200
GAINS = {"alpha1": 50.0, "c_qdot": 3.0, "alpha2": 0.0, "v_sat": 10.0, "d_c": 3.0,
         EPS_KEY: 0.07}


def test_pointwise_alpha1_cancels_the_inward_pull_up_to_eps():
    rng = np.random.default_rng(3)
    for _ in range(50):
        e = rng.normal(size=2)
        e /= np.linalg.norm(e)
        Qn = e + 0.05 * rng.normal(size=2)
        Qn /= np.linalg.norm(Qn)
        A = rng.normal(size=(2, 2))
        Li = A @ A.T + np.eye(2)
        H = np.diag(rng.uniform(0, 2, 2))
        f, v, Ft = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        a1 = pointwise_alpha1(e, Qn, H, f, Li, v, Ft, 0.1, np.inf)
        phi = e @ f + v @ H @ v + e @ Li @ Ft
        m_q = e @ Li @ Qn
        assert a1 == pytest.approx(max(-phi, 0.0) / m_q + 0.1, rel=RTOL)
        assert phi + a1 * m_q >= 0.1 * m_q * (1 - RTOL)  # (13a), strict by eps m_Q
        assert pointwise_alpha1(e, Qn, H, f, Li, v, Ft, 0.1, 0.5) <= 0.5  # the cap
    # a PPC direction with no normal component: the law falls back to the cap
    assert pointwise_alpha1(np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.zeros((2, 2)),
                            np.array([-1.0, 0.0]), np.eye(2), np.zeros(2), None, 0.1, 7.0) == 7.0


def test_rest_level_balances_the_normal_law():
    """At ``V2n*`` the law's own rest force equals the pull: ``alpha1'(q, 0) V2n* m = -phi0``."""
    for phi0, m, cap, eps in [(-0.3, 1.0, 14.0, 0.07), (-0.01, 2.0, 14.0, 0.07),
                              (-5.0, 1.0, 2.0, 0.07)]:
        v2 = rest_v2n(phi0, m, cap, eps)
        a1 = min(cap, -phi0 / m + eps)
        assert a1 * v2 * m == pytest.approx(min(-phi0, a1 * m), rel=RTOL)
        assert rest_v2n(phi0, m, cap, None) == pytest.approx(min(1.0, -phi0 / (cap * m)))
    assert rest_v2n(-5.0, 1.0, 2.0, 0.07) == 1.0  # the cap binds: the pull wins, V2n* = 1


def test_normal_hessian_closed_forms_match_the_regions():
    rng = np.random.default_rng(4)
    box = Box((0.6, 0.8), (3.0, 1.2))
    ball = Ball((0.0, 0.0, 1.0), 0.5)
    for reg, lo, hi in [(box, (-1, -1), (4, 3)), (ball, (-2, -2, -1), (2, 2, 3))]:
        x = rng.uniform(lo, hi, (200, len(lo)))
        x = x[reg.signed_distance(x) > 1e-3]
        for xi in x:
            e, H = normal_hessian(reg, xi)
            np.testing.assert_allclose(e, reg.normal(xi[None])[0], rtol=RTOL, atol=RTOL)
            np.testing.assert_allclose(H, reg.hessian(xi[None])[0], rtol=1e-9, atol=1e-9)


@pytest.fixture(scope="module")
def polar_pointwise():
    sc = load_scenario("paper-fig7")
    robot = load_robot(sc)
    case = dc.replace(sc, steering=dc.replace(sc.steering, mode="spf",
                                              gains=tuple(sorted(GAINS.items()))))
    return sc, robot, build_controller(case, robot)


def _fx_polar(q, dq, kp=0.5, kd=5.0, M=1.0, qd=(0.0, 2.0)):
    """MATH.md [5]: the polar arm's Cartesian acceleration under the PD alone."""
    th, r = q
    er, et = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
    v = dq[1] * er + r * dq[0] * et
    pos = (th - qd[0]) / r * et + (r - qd[1]) * er
    damp = (et @ v) / r**2 * et + (er @ v) * er
    return -kp / M * pos - kd / M * damp


def test_controller_drift_matches_the_polar_formula(polar_pointwise):
    _, _, ctrl = polar_pointwise
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = np.array([rng.uniform(-1, 1.5), rng.uniform(0.5, 3.5)])
        dq = rng.normal(size=2)
        f, Li = ctrl.drift(q, dq)()
        np.testing.assert_allclose(f, _fx_polar(q, dq), atol=DRIFT_ATOL)
        np.testing.assert_allclose(Li, np.eye(2), atol=1e-12)


def test_normal_acceleration_in_the_inner_band_is_eps_plus_brake(polar_pointwise):
    sc, robot, ctrl = polar_pointwise
    steer = ctrl.steering[0]
    fld = steer.field
    box = fld.region
    rng = np.random.default_rng(6)
    lo, hi = np.asarray(box.lower) - 0.5, np.asarray(box.upper) + 0.5
    x = rng.uniform(lo, hi, (20 * N_STATES, 2))
    qn = fld.signed_distance(x)
    x = x[(qn > 0.05 * fld.delta_d) & (qn < 0.95 * fld.delta_d)][:N_STATES]
    checked = 0
    for xi in x:
        q = np.array([np.arctan2(xi[1], xi[0]), np.linalg.norm(xi)])
        J = robot.jacobian(q)[:2]
        v = rng.normal(size=2) * 0.5
        dq = np.linalg.solve(J, v)
        f, Li = ctrl.drift(q, dq)()
        e, H = normal_hessian(box, xi)
        phi = e @ f + v @ H @ v
        Qn = fld.sample(xi[None]).Qn[0]
        m_q = e @ Li @ Qn
        if not phi < 0:
            continue  # no inward pull: the law adds eps only, nothing to cancel
        ddq = robot.forward_dynamics(q, dq, ctrl(q, dq))
        eps_ = 1e-6
        Jd = (robot.jacobian(q + eps_ * dq)[:2] - robot.jacobian(q - eps_ * dq)[:2]) / (2 * eps_)
        acc = e @ (J @ ddq + Jd @ dq) + v @ H @ v
        brake = GAINS["c_qdot"] * min(max(-(Qn @ v), 0.0), GAINS["v_sat"])
        assert acc == pytest.approx((GAINS[EPS_KEY] + brake) * m_q, abs=ACC_ATOL), xi
        checked += 1
    assert checked >= N_STATES // 4
