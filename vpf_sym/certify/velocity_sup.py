"""``sup`` over the declared velocity ball of ``-phi_n``, in closed form in the velocity.

MATH.md [7], [8a], joint space: with ``F_0(q) = u_g(q, 0) - g(q)``, the force is
``F = F_0 - K_d v - c(q, v)`` and ``c(q, v)_k = v^T Gamma_k(q) v`` (Christoffel symbols), so

.. math::

    -\\phi_n(q, v) = \\underbrace{-e_n^\\top D^{-1} F_0}_{A(q)} + b^\\top v + v^\\top Q\\, v,\\qquad
    w = D^{-1} e_n,\\quad b = K_d^\\top w,\\quad Q = \\sum_k w_k \\Gamma_k - H,

``H = nabla^2 q_n``. The sup over the ball ``|v| <= V`` of ``b^T v + v^T Q v`` (a trust-region
problem) is bounded in closed form. For any unit ``u`` with ``beta = u^T b > 0``, ``b_perp =
(I - u u^T) b`` and ``lambda_+ >= max(lambda_max(Q), 0)``, every ``|v| <= V`` has
``V - u^T v >= |d|^2 / (2V)`` with ``d = v - V u``, hence

.. math::

    b^\\top v + v^\\top Q v \\le \\beta V + V^2 u^\\top Q u + (2V |Q u| + |b_\\perp|)\\,|d|
        - \\Bigl(\\frac{\\beta}{2V} - \\lambda_+\\Bigr) |d|^2
    \\le V|b| + V^2 u^\\top Q u + \\frac{(2V |Q u| + |b_\\perp|)^2}
        {4 (\\beta / (2V) - \\lambda_+)}\\qquad (\\beta / (2V) > \\lambda_+),

and always ``<= V|b| + V^2 lambda_+`` (:func:`_trs_excess_up`; ``u`` = the direction of the
midpoint of ``b`` over the box). With ``u = b / |b|`` the value attained at ``v = V u`` is
``V|b| + V^2 u^T Q u``, so the relaxation is only ``V^2 |Q u|^2 / (|b| / (2V) - lambda_+)``
(ur5 band: < 0.2 % of the sup on small boxes; the earlier bound ``V^2 ||sum_k w_k
Gamma_k||_F`` cost ~5 % and did not shrink with the box). This removes the ``N + 1``
velocity parameters and their ``2N`` root boxes from branch-and-bound (for the ur5: 7
dimensions and 12 root boxes instead of 14 and 144).

Over a box of ``y`` the ``D^-1`` terms use the residual identities of
:mod:`~vpf_sym.certify.quadform`: ``w = D^-1 e_n = w_m + delta``, ``w_m = x* + M*(e - D x*)``,
``|delta_k| <= rho_k = |G e_k| kappa |G s|`` (per component: the column norms of ``G``; the
light wrists make ``||G^T||`` large in a few directions only), and also ``|delta_k| <=
|(G^T G s)_k| + |E G e_k| kappa |G s|`` from ``D^-1 = G^T G - (E G)^T (I + E)^-1 G`` (``E =
G D G^T - I`` nearly vanishes along those columns of ``G``); the same for ``|b - b_m|``
(ur5-ball, wide pending boxes: that term 118 -> 66; the ``sup (-phi_n)`` bound at 45,044
boxes 188.8 -> 175.9 with the lifted errors of ``_affine_eval``; the CLI's 60 s reach 7.1 %
at 77,812 boxes, load 3-4). ``A + V |K_d^T w_m|`` and
``w_m`` are one enclosure (affine arithmetic, :mod:`~vpf_sym.certify._affine`: first-order
variations cancel), ``|b - K_d^T w_m| <= ||K_d^T G^T|| kappa |G s|``; ``Q`` is enclosed as
``sum_k [w_k] [Gamma_k(q)] - [H]`` with ``[w] = [w_m] +- rho``, the Christoffel matrices
over the box of ``q`` (natural extensions: ``Q`` is multiplied by ``V^2``),
``lambda_+`` by the spectral norm of ``[Q] - sigma I`` about the centre ``sigma`` of the
midpoint's spectrum (:func:`_lambda_max_up`).

The value reported at a point is ``-phi_n(q, v*)`` at a state of the set: ``v*`` is
``V b / |b|`` improved by three fixed-point steps ``v <- V (b + 2 Q v) / |b + 2 Q v|`` (the
stationarity condition of the trust-region problem), so the best value found is attained.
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
    _spectral_up,
    _sqrt_up,
)
from vpf_sym.certify.solve_form import _matmul
from vpf_sym.certify.sx_interval import IntervalFunction, SXIntervalEvaluator, _check_box
from vpf_sym.exceptions import InputError

__all__ = ["VelocityBallSup"]

# fixed-point steps toward the maximiser of the trust-region problem (the attained value only)
_TRS_STEPS = 3
# relative slack for the float unit vector u of the trust-region bound (|u| = 1 and its
# projector hold to ~10 eps = 2e-15)
_SAFE = 1e-12
_EPS = np.finfo(float).eps


def _up(x) -> np.ndarray:
    """``x`` rounded up (a value computed with a few roundings to nearest, relative error
    below ``16 eps``)."""
    x = np.asarray(x, float)
    return x + np.abs(x) * 16 * _EPS + 5e-324


def _down(x) -> np.ndarray:
    """``x`` rounded down (mirror of :func:`_up`)."""
    x = np.asarray(x, float)
    return x - np.abs(x) * 16 * _EPS - 5e-324


def _lambda_max_up(Q: Interval, eps: np.ndarray) -> np.ndarray:
    """Upper bound of ``max(lambda_max(A), 0)`` over the symmetric ``A`` within ``eps``
    (spectral norm) of the interval matrices ``Q`` (nb, n, n): ``lambda_max(A) <= sigma +
    ||A - sigma I||_2`` for any ``sigma``, ``||.||_2 <= rho(|[Q] - sigma I|)``; ``sigma`` is
    the centre of the spectrum of the midpoint matrix, so the bound is ``lambda_max`` plus
    the widths. (A midpoint-radius variant, ``lambda_max(mid) + rho(rad)``, was no tighter
    on the ur5 band: the widths dominate.)"""
    n = Q.lo.shape[1]
    mid = 0.5 * Q.lo + 0.5 * Q.hi
    ok = np.all(np.isfinite(mid), axis=(1, 2))
    mid = np.where(ok[:, None, None], 0.5 * (mid + np.swapaxes(mid, 1, 2)), 0.0)
    ev = np.linalg.eigvalsh(mid)
    sigma = 0.5 * ev[:, 0] + 0.5 * ev[:, -1]
    shift = _pt(sigma[:, None, None] * np.eye(n))  # exact: sigma times 0 or 1
    up = iv.add(_pt(sigma), _pt(_spectral_up(iv.sub(Q, shift)))).hi
    up = iv.add(_pt(up), _pt(eps)).hi
    return np.where(ok & ~np.isnan(up), np.maximum(up, 0.0), np.inf)


def _col_norms_up(G: np.ndarray) -> np.ndarray:
    """Upper bounds (nb, n) of the Euclidean norms of the columns of float matrices (nb, n, n)."""
    sq = iv.sq(_pt(G))
    acc = Interval(sq.lo[:, 0, :], sq.hi[:, 0, :])
    for i in range(1, G.shape[1]):
        acc = iv.add(acc, Interval(sq.lo[:, i, :], sq.hi[:, i, :]))
    return _sqrt_up(acc.hi)


def _col_norms_iv(A: Interval) -> np.ndarray:
    """Upper bounds (nb, n) of the Euclidean norms of the columns of interval matrices."""
    sq = iv.sq(A)
    acc = Interval(sq.lo[:, 0, :], sq.hi[:, 0, :])
    for i in range(1, A.lo.shape[1]):
        acc = iv.add(acc, Interval(sq.lo[:, i, :], sq.hi[:, i, :]))
    return _sqrt_up(acc.hi)


def _dot_iv(a: Interval, u: np.ndarray) -> Interval:
    """``a^T u`` (nb,) for interval vectors ``a`` (nb, n) and float vectors ``u``."""
    t = iv.mul(a, _pt(u))
    acc = Interval(t.lo[:, 0], t.hi[:, 0])
    for i in range(1, a.lo.shape[1]):
        acc = iv.add(acc, Interval(t.lo[:, i], t.hi[:, i]))
    return acc


def _trs_excess_up(b: Interval, Q: Interval, V: float) -> np.ndarray:
    """Upper bound (nb,) of ``sup_{|v| <= V} (b^T v + v^T Q v) - V |b|`` over every ``b`` in
    the interval vectors (nb, n) and symmetric ``Q`` in the interval matrices (nb, n, n).

    The smaller of ``V^2 lambda_+`` and, with the float unit vector ``u = mid(b) / |mid(b)|``,
    ``beta = u^T b``, ``lambda_+ >= max(lambda_max(Q), 0)`` and ``beta / (2V) > lambda_+``,
    ``V^2 u^T Q u + (2V |Q u| + |P_u b|)^2 / (4 (beta / (2V) - lambda_+))`` (module
    docstring; ``V beta <= V |b|``). ``inf`` where neither applies.
    """
    n = b.lo.shape[1]
    lam = _lambda_max_up(Q, np.zeros(b.lo.shape[0]))
    bc = 0.5 * b.lo + 0.5 * b.hi
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        u = bc / np.linalg.norm(bc, axis=1, keepdims=True)  # any unit vector is valid
        u = np.where(np.isfinite(u), u, 0.0)
        P = _pt(np.eye(n)[None] - u[:, :, None] * u[:, None, :])
        # u is unit and P its projector up to ~10 eps: _SAFE covers that
        bperp = _up(_norm_up(_imv(P, b)) + _SAFE * _norm_up(b))  # >= |P_u b|
        Qu = _imv(Q, _pt(u))
        qu = _up(_norm_up(Qu) * (1.0 + _SAFE))  # >= |Q u|
        uqu = _dot_iv(Qu, u).hi
        uqu = _up(uqu + _SAFE * np.abs(uqu))  # >= u^T Q u
        blo = _dot_iv(b, u).lo
        blo = _down(blo - _SAFE * np.abs(blo))  # <= u^T b
        gapd = _down(_down(blo / (2.0 * V)) - lam)  # u^T b / (2V) - lambda_+
        num = _up(_up(2.0 * V * qu) + bperp)
        form = _up(_up(V * V * uqu) + _up(num * num / _down(4.0 * np.where(gapd > 0, gapd,
                                                                           1.0))))
        form = np.where((gapd > 0) & ~np.isnan(form), form, np.inf)
        out = np.minimum(_up(V * V * lam), form)
    return np.where(np.isnan(out), np.inf, out)


class VelocityBallSup(_InverseForm):
    """Upper bounds of ``f(y) = sup_{|v| <= V} -phi_n(q(y), v)`` over boxes of ``y``.

    Args:
        y: SX symbol (ny,), the band parameters. q: SX (n,) joints ``q(y)``.
        e_n: SX (n,) unit outward normal. D: SX (n, n) inertia ``D(q(y))``.
        F0: SX (n,) ``u_g(q, 0) - g(q)`` [N m]. kd: (n,) diagonal or (n, n) damping [N m s].
        coriolis: ``(q, v) -> c(q, v)`` SX (the robot's symbolic twin, quadratic in ``v``).
        H: SX (n, n) ``nabla^2 q_n`` (symmetric; it enters ``Q`` exactly, no sign assumed).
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
        # main and w_m in one enclosure (the split heuristic uses the first row). (Q(w_m) as
        # a third part, to intersect Q with Q(w_m) + sum_k (w - w_m)_k Gamma_k, did not move
        # the ur5 bound at 2e4 boxes and cost 45 % more per box; with lambda_max of its affine
        # form at the vertices of the noise cube (session 5): no tighter than the interval
        # bound on a box of half-width 0.2 (13.4 against 13.1), 2.5x the cost per box.)
        self._main = _ParamSX(y, p, ca.vertcat(main, wm), f"{name}_main",
                              affine=self.use_affine)
        # the Christoffel matrices Gamma_k(q) (symmetric, column-major (n, n, n)) over the
        # box of q, and H over the box of y: natural extensions (they enter Q linearly)
        qs = ca.SX.sym("qs", n)
        ws = ca.SX.sym("w", n)
        gq = ca.substitute(ca.hessian(ca.dot(ws, coriolis(qs, vs)), vs)[0] / 2, vs,
                           ca.DM.zeros(n))
        gam = ca.vertcat(*[ca.vec(ca.substitute(gq, ws, ca.DM(np.eye(n)[:, k])))
                           for k in range(n)])
        self._gam = SXIntervalEvaluator(ca.Function(f"{name}_gamma", [qs], [ca.densify(gam)]))
        self._qy = IntervalFunction(ca.Function(f"{name}_q", [y], [q]), affine=self.use_affine)
        self._H = IntervalFunction(ca.Function(f"{name}_H", [y], [ca.vec(H)]),
                                   affine=self.use_affine)

        def quad(w):  # Q(w) = sum_k w_k Gamma_k - H = 1/2 d^2 (w^T c(q, v)) / dv^2 - H
            return ca.substitute(ca.hessian(ca.dot(w, coriolis(q, vs)), vs)[0] / 2, vs,
                                 ca.DM.zeros(n)) - H

        # the attained value: -phi_n at v* (V b / |b| and fixed-point steps)
        w = ca.solve(D, e_n)
        b = K.T @ w
        Q = quad(w)
        vstar = V * b / ca.norm_2(b)
        for _ in range(_TRS_STEPS):
            g = b + 2 * Q @ vstar
            vstar = V * g / ca.norm_2(g)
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
        mw, jac = self._main.enclose(box, p)
        assert jac is not None
        main = Interval(mw.lo[:, :1], mw.hi[:, :1])
        jac = Interval(jac.lo[:, :1, :], jac.hi[:, :1, :])
        e = Interval(d.vecs.lo[:, :n], d.vecs.hi[:, :n])
        f0 = Interval(d.vecs.lo[:, n:], d.vecs.hi[:, n:])
        Gi = _pt(d.G)
        r_e = iv.sub(e, _imv(d.D, _pt(xs)))
        re = _norm_up(_imv(Gi, r_e))
        rf = _norm_up(_imv(Gi, iv.sub(f0, _imv(d.D, _pt(y0)))))
        s = _norm_up(_imv(Gi, _s_residual(d, r_e)))
        Gt = np.swapaxes(d.G, 1, 2)
        Kt = _pt(np.broadcast_to(self._K.T, (nb, n, n)).copy())
        kg = _norm_up(_matmul(Kt, _pt(Gt)))
        gs = _spectral_up(_matmul(_pt(Gt), Gi))  # ||G^T||_2^2 (G^T G symmetric)
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            eps_b = _product_up(kg, d.kappa, s)  # |b - b_m|
            # |(w - w_m)_k| = |(G e_k)^T D~^-1 G s| <= |G e_k| kappa |G s| (D~ = G D G^T): per
            # component, with the column norms of G, not ||G^T||_2 (the light wrists make
            # ||D^-1|| large in a few directions only); and <= ||G^T||_2 kappa |G s|
            gcol = _col_norms_up(d.G)  # (nb, n): |G e_k|
            rho = np.minimum(_product_up(gcol, d.kappa[:, None], s[:, None]),
                             _product_up(_sqrt_up(gs), d.kappa, s)[:, None])  # (nb, n)
            # and D^-1 s = G^T G s - (E G)^T (I + E)^-1 G s (E = G D G^T - I, symmetric):
            # |(w - w_m)_k| <= |(G^T G s)_k| + |E G e_k| kappa |G s|; E is small along the
            # columns of G that make |G e_k| large (the light wrists)
            if d.E is not None:
                Gs = _imv(Gi, _s_residual(d, r_e))
                Ms_s = _imv(_pt(Gt), Gs)  # G^T G s
                mm = iv.abs_(Ms_s).hi  # (nb, n)
                EG = _matmul(d.E, Gi)
                egc = _col_norms_iv(EG)  # |E G e_k| (nb, n)
                alt = iv.add(_pt(mm), _pt(_product_up(egc, d.kappa[:, None], s[:, None]))).hi
                rho = np.minimum(rho, np.where(np.isnan(alt), np.inf, alt))
                # the same for b - b_m = K_d^T D^-1 s: |K_d^T G^T G s| + ||E G K_d|| kappa |G s|
                egk = _norm_up(_matmul(EG, _pt(np.broadcast_to(self._K, (nb, n, n)).copy())))
                alt_b = iv.add(_pt(_norm_up(_imv(Kt, Ms_s))),
                               _pt(_product_up(egk, d.kappa, s))).hi
                eps_b = np.minimum(eps_b, np.where(np.isnan(alt_b), np.inf, alt_b))
            rho = np.where(np.isnan(rho), np.inf, rho)
            w = iv.add(Interval(mw.lo[:, 1:], mw.hi[:, 1:]),
                       Interval(-rho, rho))  # contains D^-1 e_n
            quad = self._quad_bound(box, w, Kt)
            terms = [
                _product_up(re, rf, d.kappa),  # -e^T D^-1 F0 beyond its main part
                _product_up(V, eps_b),  # |K_d^T w| beyond |K_d^T w_m|
                quad,  # the trust-region bound beyond V |b|
            ]
            self.last_terms = terms
            up = main.hi[:, 0]
            for t in terms:
                up = iv.add(_pt(up), _pt(t)).hi
        if with_jacobian:
            jac = self._split_hint(box, main, up, jac, d)
        return self._finish(np.full_like(up, -np.inf), up, jac, d, with_jacobian)

    def _quad_bound(self, box: Interval, w: Interval, Kt: Interval) -> np.ndarray:
        """Upper bound (nb,) of ``sup_{|v| <= V} (b^T v + v^T Q v) - V |b|`` over the boxes,
        given an enclosure ``w`` (nb, n) of ``D^-1 e_n`` (module docstring)."""
        n, V, nb = self.k, self.radius, box.lo.shape[0]
        # (nb, n^3): Gamma_k, column-major; affine hulls of q and H when enabled
        gam = self._gam(self._qy.enclose(box) if self.use_affine else self._qy.natural(box))[0]
        Hm = self._H.enclose(box) if self.use_affine else self._H.natural(box)
        acc = iv.neg(Interval(Hm.lo.reshape(nb, n, n), Hm.hi.reshape(nb, n, n)))
        for k in range(n):
            g = Interval(gam.lo[:, k * n * n:(k + 1) * n * n].reshape(nb, n, n),
                         gam.hi[:, k * n * n:(k + 1) * n * n].reshape(nb, n, n))
            acc = iv.add(acc, iv.mul(Interval(w.lo[:, k, None, None], w.hi[:, k, None, None]),
                                     g))
        # acc contains Q = sum_k w_k Gamma_k - H; K_d^T w contains b
        return _trs_excess_up(_imv(Kt, w), acc, V)
