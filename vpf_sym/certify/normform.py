r"""``|P D^-1 a|^2`` by residual bounds; the LAC coupling by the spread of ``D^-1`` (MATH.md [7]).

:class:`NormForm` is a residual form of :mod:`~vpf_sym.certify.quadform` (same identities,
same ``beta``/``kappa``). For the coupling ``|P_n D^-1 e_n|`` (``tangent=True``: ``P = I - a
a^T``, ``|a| = 1``) it also uses, for every float ``sigma``,

.. math::

    |P_u D^{-1} u| = |P_u (D^{-1} - \sigma I) u| \le \|D^{-1} - \sigma I\|_2
        \qquad (P_u u = 0,\ \|P_u\|_2 = 1),

the half spread of ``D^-1`` at the best ``sigma``, bounded over a box by
:func:`~vpf_sym.certify._vertex.spread_up` (first-order exact). It depends on ``D(q)`` only,
not on the chart of ``e_n`` (whose curvature, times ``||D^-1|| ~ 60``, makes ``|P w_m|`` loose
on wide boxes). ur5-ball: the sampled half spread reaches 29.68 where the coupling reaches
29.40, so the spread bound alone is used there (:meth:`NormForm.pick_mode`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from vpf_sym.certify import interval as iv
from vpf_sym.certify._residual_ops import _imv, _mv, _norm_up, _ParamSX, _product_up, _pt
from vpf_sym.certify._vertex import norm_up, spread_up
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.quadform import _InverseForm, _s_residual
from vpf_sym.certify.solve_form import _matmul
from vpf_sym.certify.sx_interval import _check_box

__all__ = ["NormForm"]

# A tangent NormForm bounds its sup by the spread bound alone (no |P w_m| part, ~40 % cheaper
# per box) when, on samples of the root boxes, the largest half spread of D^-1 is within
# this factor of the largest coupling (:meth:`NormForm.pick_mode`; ur5 band: 1.0095).
SPREAD_ONLY_RATIO = 1.05


class NormForm(_InverseForm):
    """``f(z) = sign * |P(z) D(z)^-1 a(z)|^2`` (e.g. the LAC coupling ``|P_n D^-1 e_n|^2``, [7]).

    With ``w = D^-1 a = w_m + D^-1 s``, ``w_m = y* + M* r``, ``s = (I - D M*) r``,
    ``r = a - D y*`` (module docstring): ``|P w| in |P w_m| +- kappa ||P G^T||_F |G s|``,
    squared. Arguments as :class:`RayleighForm`, plus ``P`` (j, k).

    ``tangent=True`` declares ``P = I - a a^T`` with ``|a| = 1`` (the LAC coupling): then also
    ``|P D^-1 a| <= ||D^-1 - sigma I||_2`` for every float ``sigma`` (``P a = 0``), bounded
    over the box by :func:`._vertex.spread_up`. That bound depends on ``D(q)`` only, not on
    the chart of ``a`` (whose curvature makes the first one loose on wide boxes): for the
    ur5 band it is tight (sampled: half the spread of ``D^-1`` reaches 29.68 where the
    coupling's sup is 29.40).
    """

    def __init__(self, z: ca.SX, D: ca.SX, a: ca.SX, P: ca.SX, name: str = "f",
                 sign: float = 1.0, Dq: tuple | None = None, tangent: bool = False):
        super().__init__(z, D, [a, P], name, sign, Dq)
        self.tangent = self.vertex_beta = bool(tangent)
        self.spread_only = False
        self._Df = ca.Function(f"{name}_Dval", [z], [ca.vec(D)])
        self._args = (z, D, a, P, name)
        self._pshape = P.shape
        k = self.k
        ys, Ms = ca.SX.sym("ys", k), ca.SX.sym("Ms", k, k)
        wm = ys + Ms @ (a - D @ ys)
        # |P w_m|^2 and the vector P w_m: the norm of the vector's affine form is bounded at
        # the vertices of the noise cube (first-order exact, :mod:`._vertex`)
        self._main = _ParamSX(z, ca.vertcat(ys, ca.vec(Ms)),
                              ca.vertcat(ca.sumsqr(P @ wm), P @ wm), f"{name}_main",
                              affine=self.use_affine)
        self.function = ca.Function(name, [z], [sign * ca.sumsqr(P @ ca.solve(D, a))])

    def negated(self) -> NormForm:
        """``-f``."""
        z, D, a, P, name = self._args
        return NormForm(z, D, a, P, f"neg_{name}", -self.sign, self._Dq, self.tangent)

    def enclose(self, box: Interval, with_jacobian: bool = False):
        """Enclosure (nb, 1) of ``f`` over boxes (nb, nz) (and a split heuristic)."""
        box = _check_box(box, self.n)
        if self.tangent and self.sign > 0 and self.spread_only:
            return self._enclose_spread(box, with_jacobian)
        d = self._data(box)
        assert d.D is not None and d.vecs is not None and d.kappa is not None
        k, nb = self.k, box.lo.shape[0]
        ys = _mv(d.Ms, d.cv[:, :k])
        mv, jac, forms = self._main.enclose_forms(box, np.hstack([ys, d.Ms.reshape(nb, -1,
                                                                             order="F")]))
        assert jac is not None
        main, jac = Interval(mv.lo[:, :1], mv.hi[:, :1]), Interval(jac.lo[:, :1], jac.hi[:, :1])
        j = self._pshape[0]
        a = Interval(d.vecs.lo[:, :k], d.vecs.hi[:, :k])
        P = Interval(d.vecs.lo[:, k:].reshape(nb, j, k, order="F"),
                     d.vecs.hi[:, k:].reshape(nb, j, k, order="F"))
        s = _s_residual(d, iv.sub(a, _imv(d.D, _pt(ys))))
        pg = _norm_up(_matmul(P, _pt(np.swapaxes(d.G, 1, 2))))
        rad = _product_up(_norm_up(_imv(_pt(d.G), s)), pg, d.kappa)
        nrm = iv.sqrt(Interval(np.maximum(main.lo[:, 0], 0.0), main.hi[:, 0]))
        pw = Interval(mv.lo[:, 1:], mv.hi[:, 1:])  # P w_m, hull (nb, j)
        top = np.minimum(nrm.hi, _norm_up(pw))
        if forms is not None:
            top = np.minimum(top, norm_up(forms[0][:, 1:], forms[1][:, 1:], forms[2][:, 1:]))
        nrm = Interval(nrm.lo, top)
        hi = iv.sq(iv.add(nrm, _pt(rad))).hi
        low = iv.sub(nrm, _pt(rad)).lo
        pos = np.where(low > 0.0, low, 0.0)
        lo = np.where(low > 0.0, iv.sq(_pt(pos)).lo, 0.0)
        spread = None
        if self.tangent and d.eforms is not None and d.beta is not None:
            sp = spread_up(d.G, d.eforms, d.beta, d.kappa)
            spread = iv.sq(_pt(np.where(np.isfinite(sp), sp, np.inf))).hi
            spread = np.where(np.isfinite(sp), spread, np.inf)
            hi = np.minimum(hi, spread)
        if with_jacobian:  # steer the splits toward the remainder where it dominates
            jac = self._split_hint(box, Interval(main.lo[:, :1], main.hi[:, :1]), hi, jac, d)
            if spread is not None and d.split is not None:  # D's growth where spread is used
                use = (spread <= hi) & np.isfinite(spread)
                w = np.where(d.split > 0, d.split, 0.0)
                jac = Interval(np.where(use[:, None, None], -w[:, None, :], jac.lo),
                               np.where(use[:, None, None], w[:, None, :], jac.hi))
        return self._finish(lo, hi, jac, d, with_jacobian)

    def pick_mode(self, lower: np.ndarray, upper: np.ndarray, n: int = 256,
                  seed: int = 0) -> bool:
        """Choose (for ``tangent``, sign +1) whether the spread bound alone is used: sample
        ``n`` points per root box (k, nz) and compare the largest half spread of ``D^-1``
        with the largest ``|P D^-1 a|``. Either choice is sound; this one is about speed.

        Returns:
            the new :attr:`spread_only`.
        """
        if not (self.tangent and self.sign > 0):
            return False
        rng = np.random.default_rng(seed)
        lo, hi = np.atleast_2d(lower), np.atleast_2d(upper)
        pts = np.vstack([lo[j] + (hi[j] - lo[j]) * rng.random((n, lo.shape[1]))
                         for j in range(lo.shape[0])])
        Ds = np.asarray(self._Df(pts.T)).T.reshape(-1, self.k, self.k, order="F")
        with np.errstate(all="ignore"):
            ev = np.linalg.eigvalsh(np.linalg.inv(0.5 * (Ds + np.swapaxes(Ds, 1, 2))))
        half = 0.5 * (ev[:, -1] - ev[:, 0])
        coup = np.sqrt(np.maximum(self.evaluate(pts)[:, 0], 0.0))
        ok = np.isfinite(half) & np.isfinite(coup)
        self.spread_only = bool(ok.any() and half[ok].max() <= SPREAD_ONLY_RATIO
                                * coup[ok].max())
        return self.spread_only

    def _enclose_spread(self, box: Interval, with_jacobian: bool):
        """``[0, (half spread of D^-1)^2]`` over the boxes (``tangent``, upper end only: the
        sup needs no lower end); split heuristic: the growth of ``G D G^T``."""
        d = self._data(box, vecs=False)
        assert d.eforms is not None and d.beta is not None and d.kappa is not None
        assert d.split is not None
        sp = spread_up(d.G, d.eforms, d.beta, d.kappa)
        hi = np.where(np.isfinite(sp), iv.sq(_pt(np.where(np.isfinite(sp), sp, 0.0))).hi,
                      np.inf)
        w = np.where(d.split > 0, d.split, 0.0)[:, None, :]
        return self._finish(np.zeros_like(hi), hi, Interval(-w, w), d, with_jacobian)
