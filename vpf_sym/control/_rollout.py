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

Pointwise ``alpha1'`` (gains with ``alpha1_eps``, :mod:`~vpf_sym.control._pointwise`): the
rollout uses its rest value ``min(alpha1, (-e_n^T f_x(q, 0))_+ / m_Q + eps)`` and the
inward-only brake. At ``dq = 0`` this is exactly the controller's law, so the equilibria the
partition classifies are the controller's; only the transients between them differ (the
velocity terms of the law would make the explicit step unstable for light links).
"""

from __future__ import annotations

import numpy as np

from vpf_sym.control._pointwise import EPS_KEY

DIVERGED = 3  # stop code: the explicit part of the step blew up (the row is frozen)
BLOWUP = 1e3  # [rad/s or m/s]: a joint speed this large is the integrator, not the arm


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
    vb = np.maximum(-vn, 0.0) if gains.get(EPS_KEY) is not None else np.abs(vn)
    a1 = gains["alpha1"] + gains["c_qdot"] * np.minimum(vb, gains["v_sat"])
    F = np.where(inside, a1 * smp.V2n, 0.0)[:, None] * Qn
    damp = np.where(inside & (vn < 0) & (-vn < gains["v_sat"]),
                    gains["c_qdot"] * smp.V2n, 0.0)
    dF = -damp[:, None, None] * Qn[:, :, None] * Qn[:, None, :]
    return F, dF


def _rest_alpha1(field, gains: dict, dyn: BatchDynamics, Q, X, J, U0, Qn) -> np.ndarray:
    """Pointwise ``alpha1'`` at rest (k,): ``min(alpha1, (-e_n^T f_x0)_+ / m_Q + eps)`` with
    ``f_x0 = J D^-1 (u_g(q, 0) - g)``, ``m_Q = e_n^T J D^-1 J^T Q_n`` (MATH.md [7], [18])."""
    Dinv_u = np.linalg.solve(dyn.mass(Q), (U0 - dyn.gravity(Q))[..., None])[..., 0]
    e = field.region.normal(X)
    if J is None:
        f0 = Dinv_u
        lq = np.linalg.solve(dyn.mass(Q), Qn[..., None])[..., 0]
    else:
        f0 = np.einsum("kij,kj->ki", J, Dinv_u)
        JtQ = np.einsum("kji,kj->ki", J, Qn)
        lq = np.einsum("kij,kj->ki", J, np.linalg.solve(dyn.mass(Q), JtQ[..., None])[..., 0])
    phi0 = np.sum(e * f0, axis=1)
    m_q = np.sum(e * lq, axis=1)
    cap = float(gains["alpha1"])
    with np.errstate(divide="ignore", invalid="ignore"):
        a1 = np.maximum(-phi0, 0.0) / m_q + float(gains[EPS_KEY])
    return np.where(m_q > 0, np.minimum(a1, cap), cap)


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
        (k,) final codes (0 where the horizon ended first, :data:`DIVERGED` where the step
        blew up), final ``Q``, ``dQ`` (k, nq).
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
        U0 = -kp * (Q - target)
        if pd.robot is not None:
            U0 = U0 + dyn.gravity(Q)
        g = gains
        if gains.get(EPS_KEY) is not None:
            g = dict(gains, alpha1=_rest_alpha1(field, gains, dyn, Q, X, J, U0, smp.Qn))
        F, dF = ppc_force(field, g, smp, V)
        U = U0 - kd * dQ
        if J is None:
            U, A = U + F, dF - kd * eye
        else:
            U = U + np.einsum("kij,ki->kj", J, F)
            A = np.einsum("kia,kij,kjb->kab", J, dF, J) - kd * eye
        M = dyn.mass(Q) - dt * A
        ddv = np.linalg.solve(M, dt * (U - dyn.bias(Q, dQ))[..., None])[..., 0]
        dQ1 = dQ + ddv
        Q1 = Q + dt * dQ1
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(Q1).all(axis=1) & (np.abs(dQ1).max(axis=1) < BLOWUP)
        code = np.where(act & ~ok, DIVERGED, code)  # frozen at the last finite state
        act &= ok
        dQ = np.where(act[:, None], dQ1, dQ)
        Q = np.where(act[:, None], Q1, Q)
    return code, Q, dQ
