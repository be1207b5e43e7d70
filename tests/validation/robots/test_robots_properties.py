"""Structural properties of the manipulator model (MATH.md [1]) on random states.

- ``D(q)`` is symmetric positive definite;
- passivity: ``dq^T (Ddot - 2 C) dq = dq^T Ddot dq - 2 dq^T c = 0`` with ``Ddot = sum_k dD/dq_k
  dq_k`` (the skew-symmetry the paper's blind-LAC proof uses), both from the CasADi twin (exact
  derivative) and from central differences of Pinocchio's D along dq (independent);
- ``forward_dynamics`` solves ``D ddq + c + g = u`` (numeric ABA and symbolic LDL^T).
"""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from vpf_sym.robots import available_robots, load, random_states

# Passivity from the exact derivative: both terms are sums of O(nq^2) float64 products, rounding
# ~nq^2 eps relative to |dq^T Ddot dq| + 2 |dq^T c| (measured ~1e-15).
PASSIVITY_TOL = 1e-12
# From central differences, step H: the error of Ddot is h^2 |D'''| |dq|^3 / 6 + eps |D| / h, so
# relative to |Ddot| |dq|^2 + 2 |dq^T c| it is ~1e-10 + 2e-11 at H = 1e-5 (measured <= 1.2e-10).
H = 1e-5
PASSIVITY_FD_TOL = 1e-8
# Residual of a backward-stable solve: ~nq eps (|D| |ddq| + |u - c - g|) (measured ~1e-15).
SOLVE_TOL = 1e-12
N_STATES = 100

TREE = Path(__file__).parent / "data" / "tree_unaligned.urdf"
NAMES = [info.name for info in available_robots()] + [str(TREE)]


@pytest.fixture(scope="module", params=NAMES, ids=lambda n: Path(n).stem)
def case(request):
    robot = load(request.param)
    q, dq = random_states(robot, N_STATES, rng=21)
    u = 5.0 * np.random.default_rng(22).standard_normal(q.shape)
    return robot, q, dq, u


def test_inertia_is_symmetric_positive_definite(case):
    robot, Q, *_ = case
    Dsym = np.asarray(robot.symbolic().D.map(len(Q))(Q.T)).reshape(robot.nq, len(Q), robot.nq)
    for k, q in enumerate(Q):
        D = robot.D(q)
        assert np.array_equal(D, D.T), robot.name
        assert np.array_equal(Dsym[:, k, :], Dsym[:, k, :].T), robot.name
        assert np.linalg.eigvalsh(D).min() > 0, (robot.name, q)


def test_passivity_exact_derivative(case):
    robot, Q, dQ, _ = case
    sym = robot.symbolic()
    q, dq = ca.SX.sym("q", robot.nq), ca.SX.sym("dq", robot.nq)
    D = sym.D(q)
    Ddot = ca.reshape(ca.jtimes(ca.vec(D), q, dq), robot.nq, robot.nq)
    quad = ca.bilin(Ddot, dq, dq)
    work = 2 * ca.dot(dq, sym.c(q, dq))
    f = ca.Function("passivity", [q, dq], [quad - work, ca.fabs(quad) + ca.fabs(work)])
    residual, scale = (np.asarray(x).ravel() for x in f.map(len(Q))(Q.T, dQ.T))
    assert np.max(np.abs(residual) / scale) <= PASSIVITY_TOL, robot.name


def test_passivity_pinocchio_finite_differences(case):
    robot, Q, dQ, _ = case
    worst = 0.0
    for q, dq in zip(Q, dQ, strict=True):
        qp = np.clip(q + H * dq, robot.lower, robot.upper)
        qm = np.clip(q - H * dq, robot.lower, robot.upper)
        if not (np.array_equal(qp, q + H * dq) and np.array_equal(qm, q - H * dq)):
            continue  # at a limit: the model is still smooth there, but stay inside
        Ddot = (robot.D(qp) - robot.D(qm)) / (2 * H)
        quad, work = dq @ Ddot @ dq, 2 * dq @ robot.c(q, dq)
        worst = max(worst, abs(quad - work) / (np.linalg.norm(Ddot) * (dq @ dq) + abs(work)))
    assert worst <= PASSIVITY_FD_TOL, robot.name


@pytest.mark.parametrize("side", ["numeric", "symbolic"])
def test_forward_dynamics_solves_the_equation_of_motion(case, side):
    robot, Q, dQ, U = case
    fd = robot.forward_dynamics if side == "numeric" else robot.symbolic().forward_dynamics
    for q, dq, u in zip(Q, dQ, U, strict=True):
        ddq = np.asarray(fd(q, dq, u), dtype=float).ravel()
        D, rhs = robot.D(q), u - robot.c(q, dq) - robot.g(q)
        scale = np.linalg.norm(D) * np.linalg.norm(ddq) + np.linalg.norm(rhs)
        assert np.linalg.norm(D @ ddq - rhs) <= SOLVE_TOL * scale, (robot.name, side, q)
