"""Batched fixed-step rollouts of ``D ddq + c + g = u_g + u_PPC`` (private; partition of Gamma).

All k motions advance together: the robot terms come from the CasADi twin mapped over the k
configurations (``robot.symbolic().D.map(k)`` etc., one call per term per step instead of k
Pinocchio calls), the steering quantities from one batched ``field.sample``.

Integrator: linearly implicit (semi-implicit) Euler in the velocity,

.. math::

    (D - h A)(\\dot q_{+} - \\dot q) = h (u - c - g),\\qquad q_{+} = q + h \\dot q_{+},

with ``A = du/d(dq)`` the damping part of the control: ``-K_d`` plus, for the PPC's
``C_qdot |Q_n' v|`` term on inward motion, ``-C_qdot V2n J^T Q_n Q_n^T J``. The stiff
damping of light links (closed-loop poles of 1e2-1e3 1/s) is then unconditionally stable, so
the step is set by the slow PD motion, not by the lightest link; equilibria of the discrete
map are exactly those of the ODE (``dq = 0``, ``u = c + g``), which is what the partition
classifies. Anti-damping (outward ``|v_n|``) is explicit: it saturates at ``v_sat``.
"""

from __future__ import annotations

import numpy as np


class BatchDynamics:
    """``D``, ``c + g``, field point and Jacobian of k configurations at once (MATH.md [18]).

    Args:
        robot: the :class:`~vpf_sym.robots.Robot`.
        space: "task" (field point = ``fk(q)[:dim]`` of ``frame``) or "joint".
        dim: field-space dimension; k: batch size.
    """

    def __init__(self, robot, space: str, dim: int, frame, k: int):
        sym = robot.symbolic(frame)  # type: ignore[attr-defined]
        self.k, self.n, self.space, self.dim = k, int(robot.nq), space, dim
        self._D = sym.D.map(k)
        self._c = sym.c.map(k)
        self._g = sym.g.map(k)
        if space != "joint":
            self._fk = sym.fk.map(k)
            self._J = sym.jacobian.map(k)

    def mass(self, Q: np.ndarray) -> np.ndarray:
        """``D(q)`` (k, n, n) at ``Q`` (k, n)."""
        n = self.n
        return np.asarray(self._D(Q.T)).reshape(n, self.k, n).transpose(1, 0, 2)

    def bias(self, Q: np.ndarray, dQ: np.ndarray) -> np.ndarray:
        """``c(q, dq) + g(q)`` (k, n)."""
        return (np.asarray(self._c(Q.T, dQ.T)) + np.asarray(self._g(Q.T))).T

    def gravity(self, Q: np.ndarray) -> np.ndarray:
        """``g(q)`` (k, n)."""
        return np.asarray(self._g(Q.T)).T

    def point(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Field points (k, dim) and Jacobians (k, dim, n) (None in joint space)."""
        if self.space == "joint":
            return Q, None
        X = np.asarray(self._fk(Q.T)).T[:, : self.dim]
        J = np.asarray(self._J(Q.T)).reshape(3, self.k, self.n).transpose(1, 0, 2)
        return X, J[:, : self.dim]


def ppc_force(field, gains: dict, smp, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SPF (PPC-only) force ``F`` (k, dim) of :class:`ObstacleSteering` from the field sample
    ``smp`` at the points, and its damping Jacobian ``dF/dv`` (k, dim, dim) (inward motion
    only, see the module docstring)."""
    Qn = smp.Qn
    vn = np.sum(Qn * V, axis=1)
    inside = smp.q < field.delta
    a1 = gains["alpha1"] + gains["c_qdot"] * np.minimum(np.abs(vn), gains["v_sat"])
    F = np.where(inside, a1 * smp.V2n, 0.0)[:, None] * Qn
    damp = np.where(inside & (vn < 0) & (-vn < gains["v_sat"]),
                    gains["c_qdot"] * smp.V2n, 0.0)
    dF = -damp[:, None, None] * Qn[:, :, None] * Qn[:, None, :]
    return F, dF


def rollout(robot, q0: np.ndarray, pd, field, gains: dict, space: str, dim: int, frame,
            horizon: float, dt: float, stop):
    """Integrate k motions from rest under ``u_g + PPC``; returns the stop code per motion.

    Args:
        q0: (k, nq) initial configurations (at rest).
        pd: the :class:`~vpf_sym.control.pd.PDController` (diagonal ``kp``, ``kd``).
        field, gains: the obstacle's band field and its steering gains (PPC only).
        stop: ``stop(X, V, q_n, dt) -> codes`` (k,) int on field points, velocities and band
            coordinates after each step: 0 = continue, else a final code (rows already
            stopped are ignored).
    Returns:
        (k,) final codes (0 where the horizon ended first), final ``Q``, ``dQ`` (k, nq).
    """
    Q = np.array(q0, dtype=float)
    k, n = Q.shape
    dQ = np.zeros_like(Q)
    code = np.zeros(k, dtype=int)
    dyn = BatchDynamics(robot, space, dim, frame, k)
    kp, kd, target = np.asarray(pd.kp), np.asarray(pd.kd), np.asarray(pd.target)
    eye = np.eye(n)
    n_steps = int(np.ceil(horizon / dt))
    for step in range(n_steps + 1):
        X, J = dyn.point(Q)
        V = dQ if J is None else np.einsum("kij,kj->ki", J, dQ)
        smp = field.sample(X)  # one sample per step: the stop test of the last step and the force
        if step:
            act = code == 0
            code = np.where(act, stop(X, V, smp.q, dt), code)
        act = code == 0
        if step == n_steps or not np.any(act):
            break
        F, dF = ppc_force(field, gains, smp, V)
        U = -kp * (Q - target) - kd * dQ
        if pd.robot is not None:
            U = U + dyn.gravity(Q)
        if J is None:
            U, A = U + F, dF - kd * eye
        else:
            U = U + np.einsum("kij,ki->kj", J, F)
            A = np.einsum("kia,kij,kjb->kab", J, dF, J) - kd * eye
        M = dyn.mass(Q) - dt * A
        ddv = np.linalg.solve(M, dt * (U - dyn.bias(Q, dQ))[..., None])[..., 0]
        dQ = np.where(act[:, None], dQ + ddv, dQ)
        Q = np.where(act[:, None], Q + dt * dQ, Q)
    return code, Q, dQ
