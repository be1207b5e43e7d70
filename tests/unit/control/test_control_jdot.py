"""Exact ``Jdot dq`` of the field point (MATH.md [18]: ``f_x = J f + Jdot dq``).

``Robot.jacobian_dot_dq`` (Pinocchio's second-order kinematics with ``ddq = 0``, the frame's
classical acceleration), used by ``gains._Dyn.terms`` and so by ``Controller.drift``, and its
SX twin ``symbolic.jacobian_dot_dq_sx`` (``ca.jtimes`` of ``J(q) dq`` along ``dq``) are checked
against central differences of the Jacobian, ``(J(q + h dq) - J(q - h dq)) dq / 2h``, whose
error is ``O(h^2)`` (observed order 2), and against each other (rounding only). The drift of
``_Dyn.terms`` against the SX ``drift_sx`` fails if either side still differences ``J``
(step 1e-6: a relative error ~1e-10, far above :data:`REL_TOL`).
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from vpf_sym.control._sx_drift import drift_sx, jacobian_dot_dq_sx
from vpf_sym.control.gains import _Dyn
from vpf_sym.control.pd import PDController
from vpf_sym.robots import load

# exact on both sides (Pinocchio's recursion vs the SX derivative of the SX Jacobian): ~1e-15
# measured relative to |Jdot dq| + |J| |dq|^2 scale; 1e-12 is the export bound
REL_TOL = 1e-12
STEPS = (4e-3, 2e-3, 1e-3)  # central-difference steps along dq (|dq| ~ 1)
ORDER_TOL = 0.15  # fitted order 2 +- this (scikit-fem's convergence-rate tests allow ~0.1)
# |central difference error| ~ h^2/6 |d^3 x/dt^3|, and |d^3 x/dt^3| <~ 10 |Jdot dq| for these
# arms at |dq| ~ 1: 1e-3^2 / 6 * 10 ~ 2e-6; 1e-5 bounds it with margin
FD_REL = 1e-5
ROBOTS = ("polar", "ur5", "kinova")  # kinova: continuous joints (natural angle coordinates)
N_STATES = 6


def _states(robot, rng):
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    if robot.name == "polar":
        lo, hi = np.array([-np.pi, 0.5]), np.array([np.pi, 3.0])
    for _ in range(N_STATES):
        yield rng.uniform(lo, hi), rng.normal(size=robot.nq)


def _central(robot, q, dq, h):
    return (robot.jacobian(q + h * dq) - robot.jacobian(q - h * dq)) @ dq / (2 * h)


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load(request.param)


def test_jdot_dq_matches_central_differences_at_second_order(robot):
    rng = np.random.default_rng(11)
    for q, dq in _states(robot, rng):
        exact = robot.jacobian_dot_dq(q, dq)
        scale = max(float(np.linalg.norm(exact)), 1e-3)
        err = [float(np.linalg.norm(_central(robot, q, dq, h) - exact)) for h in STEPS]
        order = np.polyfit(np.log(STEPS), np.log(err), 1)[0]
        assert abs(order - 2.0) < ORDER_TOL, f"{robot.name} q={q}: order {order:.2f}, {err}"
        assert err[-1] / scale < FD_REL, f"{robot.name} q={q}: relative error {err[-1]:.1e}"


def test_sx_jdot_dq_matches_pinocchio(robot):
    sym = robot.symbolic()
    q, dq = ca.SX.sym("q", robot.nq), ca.SX.sym("dq", robot.nq)
    f = ca.Function("jd", [q, dq], [jacobian_dot_dq_sx(sym, q, dq, 3)])
    rng = np.random.default_rng(12)
    for qv, dqv in _states(robot, rng):
        exact = robot.jacobian_dot_dq(qv, dqv)
        scale = max(float(np.linalg.norm(exact)),
                    float(np.linalg.norm(robot.jacobian(qv))) * float(dqv @ dqv))
        got = np.array(f(qv, dqv)).ravel()
        assert np.max(np.abs(got - exact)) <= REL_TOL * scale, f"{robot.name} q={qv}"


def test_dyn_terms_drift_matches_the_sx_drift(robot):
    """``_Dyn.terms`` (``Controller.drift``) and ``drift_sx`` (the export's): ``f_x``,
    ``Lambda^-1`` in task space, with gravity compensation in the PD."""
    dim = 2 if robot.name == "polar" else 3
    target = np.asarray(robot.neutral()) + 0.1
    pd = PDController(target, np.full(robot.nq, 2.0), np.full(robot.nq, 1.5), robot)
    dyn = _Dyn(robot, pd, "task", dim, None)
    sym = robot.symbolic()
    q, dq = ca.SX.sym("q", robot.nq), ca.SX.sym("dq", robot.nq)
    fx, li = drift_sx(SimpleNamespace(space="task", dim=dim, pd=pd), q, dq, sym)
    f = ca.Function("drift", [q, dq], [fx, li])
    rng = np.random.default_rng(13)
    for qv, dqv in _states(robot, rng):
        fx_n, li_n, J = dyn.terms(qv, dqv)
        fx_s, li_s = (np.array(a) for a in f(qv, dqv))
        scale = float(np.max(np.abs(fx_n))) + 1.0
        assert np.max(np.abs(fx_s.ravel() - fx_n)) <= REL_TOL * scale, f"{robot.name} {qv}"
        assert np.max(np.abs(li_s - li_n)) <= REL_TOL * max(1.0, float(np.max(np.abs(li_n))))
        fd = J @ robot.forward_dynamics(qv, dqv, pd(qv, dqv)) + _central(robot, qv, dqv,
                                                                        STEPS[-1])[:dim]
        assert np.max(np.abs(fd - fx_n)) <= FD_REL * scale, f"{robot.name} {qv}"
