"""CasADi SX twins of the PD, the drift and the normal geometry of the pointwise ``alpha1'``
(private; see :mod:`vpf_sym.control.symbolic`).

``drift_sx`` is ``Controller.drift`` (``gains._Dyn.terms``): the field acceleration without
steering, ``f_x = J D^-1 (u_g - c - g) + Jdot dq`` (MATH.md [3], [18]) with ``Jdot dq`` exact
(``jacobian_dot_dq_sx``: ``ca.jtimes`` of ``J(q) dq`` along ``dq``, where the numeric code takes
Pinocchio's second-order kinematics), and ``Lambda^-1 = J D^-1 J^T``; ``normal_hessian_sx`` is
``_pointwise.normal_hessian`` (closed forms for boxes and balls).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from vpf_sym.control._pointwise import EPS_KEY
from vpf_sym.control._sx_fields import SymbolicUnsupportedError, _box_closest, clip
from vpf_sym.control.obstacles import Ball, Box


def normal_hessian_sx(region, x) -> tuple[ca.SX, ca.SX]:
    """``_pointwise.normal_hessian`` at one point ``x`` (dim,) SX: ``(e_n, grad^2 q_n)``.

    Boxes: ``(diag(d != 0) - e e^T)/r`` outside (``d = x - clip(x)``), inside ``Box.normal``
    (nearest face) and ``Box.hessian`` (0). Balls: ``(I - e e^T)/r``; at the centre
    ``Ball.normal`` / ``Ball.hessian`` (``e_1``, ``I / 1e-300``).

    Raises:
        SymbolicUnsupportedError: another region (its ``grad^2 q_n`` is a numeric difference).
    """
    n = region.dim
    if isinstance(region, Box):
        lo, hi = (np.asarray(b, dtype=float) for b in (region.lower, region.upper))
        d = x - clip(x, lo, hi)
        r = ca.sqrt(ca.dot(d, d))
        e = d / r
        act = ca.diag(ca.vertcat(*[ca.if_else(d[k] != 0, 1.0, 0.0) for k in range(n)]))
        h = (act - ca.mtimes(e, e.T)) / r
        _, e_in = _box_closest(region, x)
        out = r > 0
        return ca.if_else(out, e, e_in), ca.if_else(out, h, ca.SX.zeros(n, n))
    if isinstance(region, Ball):
        d = x - np.asarray(region.center, dtype=float)
        r = ca.sqrt(ca.dot(d, d))
        e = d / r
        h = (ca.SX.eye(n) - ca.mtimes(e, e.T)) / r
        out = r > 0
        e0 = ca.DM(np.eye(n)[0])
        return ca.if_else(out, e, e0), ca.if_else(out, h, ca.DM.eye(n) / 1e-300)
    raise SymbolicUnsupportedError(
        f"obstacle '{region.name}': pointwise alpha1' (gains with '{EPS_KEY}') needs "
        f"grad^2 q_n of a {type(region).__name__}, which has no CasADi twin (boxes and balls "
        "only)")


def drift_sx(ctrl, q, dq, sym, J=None) -> tuple[ca.SX, ca.SX]:
    """``Controller.drift`` (``_Dyn.terms``) in SX: ``(f_x (dim,), Lambda^-1 (dim, dim))``.

    ``f = D^-1 (u_g - c - g)`` with ``u_g`` the PD (plus gravity compensation), no steering;
    task space: ``f_x = J f + Jdot dq`` with ``Jdot dq = d/dq (J(q) dq) dq`` exact
    (``ca.jtimes``; ``q`` must be the SX symbol), ``Lambda^-1 = J D^-1 J^T``; joint space:
    ``f``, ``D^-1``."""
    Dm = sym.D(q)
    rhs = sym.forward_dynamics(q, dq, pd_sx(ctrl, q, dq, sym))
    if ctrl.space == "joint":
        return rhs, ca.solve(Dm, ca.SX.eye(q.shape[0]))
    if J is None:
        J = sym.jacobian(q)[: ctrl.dim, :]
    return (ca.mtimes(J, rhs) + jacobian_dot_dq_sx(sym, q, dq, ctrl.dim),
            ca.mtimes(J, ca.solve(Dm, J.T)))


def jacobian_dot_dq_sx(sym, q, dq, dim: int) -> ca.SX:
    """``Jdot(q, dq) dq`` (dim,) SX of the field point, exact: the directional derivative
    ``ca.jtimes(J(q) dq, q, dq)`` of the SX Jacobian (``q``, ``dq``: SX symbols)."""
    return ca.jtimes(ca.mtimes(sym.jacobian(q)[:dim, :], dq), q, dq)


def pd_sx(ctrl, q, dq, sym) -> ca.SX:
    """``PDController.__call__`` (MATH.md [2]) in SX: ``-K_p (q - q_d) - K_d dq (+ g(q))``."""
    pd = ctrl.pd
    u = -np.asarray(pd.kp, dtype=float) * (q - np.asarray(pd.target, dtype=float)) \
        - np.asarray(pd.kd, dtype=float) * dq
    if pd.robot is not None:
        u = u + sym.g(q)
    return u
