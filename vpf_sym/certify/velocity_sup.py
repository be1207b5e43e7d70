"""``sup`` over the declared velocity ball of ``-phi_n``, in closed form in the velocity.

MATH.md [7], [8a], joint space: with ``F_0(q) = u_g(q, 0) - g(q)``, the force is
``F = F_0 - K_d v - c(q, v)`` and ``c(q, v)_k = v^T Gamma_k(q) v`` (Christoffel symbols), so

.. math::

    -\\phi_n(q, v) = \\underbrace{-e_n^\\top D^{-1} F_0}_{A(q)} + b^\\top v
        + v^\\top \\Bigl(\\sum_k w_k \\Gamma_k - H\\Bigr) v,\\qquad
    w = D^{-1} e_n,\\quad b = K_d^\\top w,\\quad H = \\nabla^2 q_n \\succeq 0,

and, over the ball ``|v| <= V`` (``H`` is positive semidefinite outside a convex obstacle, §3),

.. math::

    \\sup_{|v|\\le V} -\\phi_n \\le A + V |b|
        + V^2 \\Bigl\\|\\sum_k w_k\\Gamma_k\\Bigr\\|_F .

This removes the ``N + 1`` velocity parameters and their ``2N`` root boxes from
branch-and-bound (for the ur5: 7 dimensions and 12 root boxes instead of 14 and 144). The value
reported at a point is ``-phi_n(q, v*)`` at the state ``v* = V b / |b|``, a state of the set, so
the best value found is attained; the bound exceeds it by at most
``V^2 (lambda_max(sum_k w_k Gamma_k)_+ + ||sum_k w_k Gamma_k||_F - b^T (...) b / |b|^2 + |H|)``,
small next to ``V |b|`` at the speeds of a band (ur5-ball: ~1 % of the sup). The ``D^-1`` terms
use the residual identities of :mod:`~vpf_sym.certify.quadform`.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from vpf_sym.certify import interval as iv
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.quadform import (
    _imv,
    _InverseForm,
    _mv,
    _norm_up,
    _ParamSX,
    _product_up,
    _pt,
    _s_residual,
    _sqrt_up,
)
from vpf_sym.certify.solve_form import _matmul
from vpf_sym.certify.sx_interval import IntervalFunction, _check_box
from vpf_sym.exceptions import InputError

__all__ = ["VelocityBallSup"]


class VelocityBallSup(_InverseForm):
    """Upper bounds of ``f(y) = sup_{|v| <= V} -phi_n(q(y), v)`` over boxes of ``y``.

    Args:
        y: SX symbol (ny,), the band parameters. q: SX (n,) joints ``q(y)``.
        e_n: SX (n,) unit outward normal. D: SX (n, n) inertia ``D(q(y))``.
        F0: SX (n,) ``u_g(q, 0) - g(q)`` [N m]. kd: (n,) diagonal or (n, n) damping [N m s].
        coriolis: ``(q, v) -> c(q, v)`` SX (the robot's symbolic twin, quadratic in ``v``).
        H: SX (n, n) ``nabla^2 q_n``, positive semidefinite (convex obstacle).
        radius: ``V`` [rad/s], finite and > 0.
        Dq: ``(qs, D(qs), q)`` as for :class:`~vpf_sym.certify.quadform.RayleighForm`.
        name: function name.

    Attributes:
        function: ``y -> -phi_n(q(y), v*(y))``, the value attained at the state of
            :meth:`state` (floats). n, m: ``ny``, 1.
    """

    def __init__(self, y: ca.SX, q: ca.SX, e_n: ca.SX, D: ca.SX, F0: ca.SX, kd,
                 coriolis: Callable, H: ca.SX, radius: float, Dq: tuple | None = None,
                 name: str = "sup_v_neg_phi"):
        if not (np.isfinite(radius) and radius > 0):
            raise InputError(f"'{name}': the velocity radius must be finite and > 0, got {radius}")
        n = D.shape[0]
        K = np.asarray(kd, dtype=float)
        if K.ndim == 0 or K.shape == (n,):
            K = np.diag(np.broadcast_to(K, (n,)))
        if K.shape != (n, n):
            raise InputError(f"'{name}': kd must be (n,) or (n, n) with n = {n}, got {K.shape}")
        super().__init__(y, D, [e_n, F0], name, 1.0, Dq)
        self.radius = V = float(radius)
        self._K = K
        vs = ca.SX.sym("v", n)
        xs, y0, Ms = ca.SX.sym("xs", n), ca.SX.sym("y0", n), ca.SX.sym("Ms", n, n)
        p = ca.vertcat(xs, y0, ca.vec(Ms))
        wm = xs + Ms @ (e_n - D @ xs)
        main = -(ca.dot(e_n, y0) + ca.dot(xs, F0 - D @ y0)) + V * ca.norm_2(K.T @ wm)
        self._main = _ParamSX(y, p, main, f"{name}_main")
        # sum_k w_k Gamma_k = 1/2 d^2 (w^T c(q, v)) / dv^2: one Hessian of a scalar
        gw = ca.substitute(ca.hessian(ca.dot(wm, coriolis(q, vs)), vs)[0] / 2, vs,
                           ca.DM.zeros(n))
        self._aux = _ParamSX(y, p, ca.sumsqr(gw), f"{name}_aux")
        # sqrt(sum_k ||Gamma_k||_F^2) enters a fourth-order term only: one bound over the hull
        # of the q seen (cached)
        ws = ca.SX.sym("w", n)
        gq = ca.substitute(ca.hessian(ca.dot(ws, coriolis(q, vs)), vs)[0] / 2, vs,
                           ca.DM.zeros(n))
        self._gam = IntervalFunction(ca.Function(f"{name}_gamma", [y], [ca.vertcat(*[
            ca.sumsqr(ca.substitute(gq, ws, ca.DM(np.eye(n)[:, k]))) for k in range(n)])]))
        # the attained value: -phi_n at v* = V b / |b|
        w = ca.solve(D, e_n)
        b = K.T @ w
        vstar = V * b / ca.norm_2(b)
        neg_phi = -ca.dot(w, F0 - K @ vstar - coriolis(q, vstar)) - ca.bilin(H, vstar, vstar)
        self.function = ca.Function(name, [y], [neg_phi])
        self._state = ca.Function(f"{name}_state", [y], [q, vstar])

    def state(self, y: np.ndarray) -> dict:
        """The state ``{"q": q(y), "v": v*(y)}`` whose ``-phi_n`` is :attr:`function` at ``y``."""
        q, v = self._state(np.asarray(y, float))
        return {"q": np.asarray(q).ravel().tolist(), "v": np.asarray(v).ravel().tolist()}

    def negated(self):
        """Not available: this form gives upper bounds of a sup only.

        Raises:
            InputError: always.
        """
        raise InputError("VelocityBallSup bounds a sup from above only: it has no negation")

    def enclose(self, box: Interval, with_jacobian: bool = False):
        """``[-inf, upper bound of f]`` (nb, 1) over boxes (nb, ny) (and the main part's
        Jacobian (nb, 1, ny), a split heuristic)."""
        box = _check_box(box, self.n)
        d = self._data(box)
        assert d.D is not None and d.vecs is not None and d.kappa is not None
        n, V, nb = self.k, self.radius, box.lo.shape[0]
        xs, y0 = _mv(d.Ms, d.cv[:, :n]), _mv(d.Ms, d.cv[:, n:])
        p = np.hstack([xs, y0, d.Ms.reshape(nb, -1, order="F")])
        main, jac = self._main.enclose(box, p)
        aux, _ = self._aux.enclose(box, p)
        assert jac is not None
        e = Interval(d.vecs.lo[:, :n], d.vecs.hi[:, :n])
        f0 = Interval(d.vecs.lo[:, n:], d.vecs.hi[:, n:])
        Gi = _pt(d.G)
        r_e = iv.sub(e, _imv(d.D, _pt(xs)))
        re = _norm_up(_imv(Gi, r_e))
        rf = _norm_up(_imv(Gi, iv.sub(f0, _imv(d.D, _pt(y0)))))
        s = _norm_up(_imv(Gi, _s_residual(d, r_e)))
        Gt = np.swapaxes(d.G, 1, 2)
        kg = _norm_up(_matmul(_pt(np.broadcast_to(self._K.T, (nb, n, n)).copy()), _pt(Gt)))
        gf = _norm_up(Gi)
        gw = _sqrt_up(aux.hi[:, 0])
        gk = self._gam.natural(box)  # ||Gamma_k||_F^2, k = 1..n
        g2 = _sqrt_up(gk.hi.sum(axis=1) * (1.0 + 4.0 * (n + 1) * np.finfo(float).eps))
        with np.errstate(invalid="ignore", over="ignore"):
            terms = [
                _product_up(re, rf, d.kappa),  # -e^T D^-1 F0 beyond its main part
                _product_up(V, kg, d.kappa, s),  # |K_d^T w| beyond |K_d^T w_m|
                _product_up(V, V, gw),  # ||sum w_m Gamma||_F
                _product_up(V, V, gf, d.kappa, s, g2),  # ||sum (w - w_m) Gamma||_F
            ]
            self.last_terms = terms
            up = main.hi[:, 0]
            for t in terms:
                up = iv.add(_pt(up), _pt(t)).hi
        return self._finish(np.full_like(up, -np.inf), up, jac, d, with_jacobian)
