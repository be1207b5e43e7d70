"""Damped least-squares inverse kinematics for a field point (private; partition and gains)."""

from __future__ import annotations

import numpy as np

from vpf_sym.exceptions import GeometryError


def inverse_kinematics(robot, x, q0, dim: int, frame=None, iters: int = 200, tol: float = 1e-16):
    """Joint vector ``q`` (nq,) with ``fk(q)[:dim] = x``, started from ``q0`` (nearest solution).

    Raises:
        GeometryError: the point is out of reach (residual stays above 1e-6).
    """
    q = np.array(q0, dtype=float)
    r = np.asarray(x) - robot.fk(q, frame)[:dim]
    lam = 1e-4
    for _ in range(iters):
        if float(r @ r) < tol:
            return q
        J = robot.jacobian(q, frame)[:dim]
        dq = J.T @ np.linalg.solve(J @ J.T + lam * np.eye(dim), r)
        step = float(np.linalg.norm(dq))
        if step > 0.5:  # trust region [rad or m]
            dq *= 0.5 / step
        qn = np.clip(q + dq, robot.lower, robot.upper)
        rn = np.asarray(x) - robot.fk(qn, frame)[:dim]
        if float(rn @ rn) < float(r @ r):  # accept, trust more
            q, r, lam = qn, rn, max(lam / 3, 1e-9)
        else:
            lam *= 10
            if lam > 1e6:
                break
    if np.linalg.norm(r) > 1e-6:
        raise GeometryError(f"point {np.round(x, 4).tolist()} of a band is out of the arm's reach")
    return q


def try_inverse_kinematics(robot, x, q0, dim: int, frame=None):
    """:func:`inverse_kinematics`, or None if the point is out of reach."""
    try:
        return inverse_kinematics(robot, x, q0, dim, frame)
    except GeometryError:
        return None
