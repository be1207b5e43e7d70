"""Batched partition rollouts: the CasADi-mapped robot terms agree with the Pinocchio ones, and
the semi-implicit Euler step converges to the exact motion at first order."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vpf_sym.control._rollout import BatchDynamics, rollout
from vpf_sym.control.fields import RadialBandField
from vpf_sym.control.obstacles import Ball
from vpf_sym.control.pd import PDController

TWIN_TOL = 1e-9  # CasADi twin vs Pinocchio: same model, rounding only (measured ~1e-14)
ORDER_LO, ORDER_HI = 0.8, 1.25  # observed order of a first-order method (halving the step)


@pytest.fixture(scope="module")
def ur5():
    import vpf_sym.robots as robots

    return robots.load("ur5")


def test_batch_terms_match_the_robot(ur5):
    rng = np.random.default_rng(0)
    k = 5
    Q, dQ = rng.uniform(-2, 2, (k, 6)), rng.normal(size=(k, 6))
    for space, dim in (("joint", 6), ("task", 3)):
        dyn = BatchDynamics(ur5, space, dim, None, k)
        D, b = dyn.mass(Q), dyn.bias(Q, dQ)
        X, J = dyn.point(Q)
        for i in range(k):
            np.testing.assert_allclose(D[i], ur5.D(Q[i]), atol=TWIN_TOL)
            np.testing.assert_allclose(b[i], ur5.c(Q[i], dQ[i]) + ur5.g(Q[i]), atol=TWIN_TOL)
            if space == "task":
                np.testing.assert_allclose(X[i], ur5.fk(Q[i]), atol=TWIN_TOL)
                np.testing.assert_allclose(J[i], ur5.jacobian(Q[i]), atol=TWIN_TOL)
            else:
                assert J is None and np.array_equal(X, Q)


def test_semi_implicit_step_is_first_order(ur5):
    """PD + PPC of a joint-space ball, released inside the band: end state at T = 1 s vs an
    accurate solve_ivp solution, steps h and h/2: the error halves."""
    target = np.array([0.0, -1.0, 1.0, -1.5, -1.5, 0.0])
    pd = PDController(target, np.full(6, 2.0), np.array([5.0, 5, 5, 1, 1, 1]), ur5)
    center = target + np.array([0.6, 0, 0, 0, 0, 0])
    field = RadialBandField(Ball(tuple(center), 0.3), 0.3, 0.12)
    gains = {"alpha1": 3.0, "c_qdot": 2.0, "alpha2": 0.0, "v_sat": 0.6}
    q0 = center + np.array([[-0.5, 0.1, 0.0, 0.0, 0.0, 0.0]])

    def rhs(_, y):
        q, dq = y[:6], y[6:]
        x = q[None]
        smp = field.sample(x)
        vn = smp.Qn[0] @ dq
        a1 = gains["alpha1"] + gains["c_qdot"] * min(abs(vn), gains["v_sat"])
        F = (a1 * smp.V2n[0] if smp.q[0] < field.delta else 0.0) * smp.Qn[0]
        return np.r_[dq, ur5.forward_dynamics(q, dq, pd(q, dq) + F)]

    ref = solve_ivp(rhs, (0, 1.0), np.r_[q0[0], np.zeros(6)], rtol=1e-10, atol=1e-12).y[:6, -1]

    def never(X, V, q, dt):
        return np.zeros(len(X), dtype=int)

    errs = []
    for h in (0.01, 0.005):
        _, Q, _ = rollout(ur5, q0, pd, field, gains, "joint", 6, None, 1.0, h, never)
        errs.append(np.linalg.norm(Q[0] - ref))
    order = np.log2(errs[0] / errs[1])
    assert ORDER_LO < order < ORDER_HI, (errs, order)
