r"""Tight rigorous enclosures of inverse-inertia forms by residual (Rayleigh) bounds (MATH.md [7]).

The joint-space conditions are forms in ``D(q)^-1``: ``m = e^T D^-1 e``, ``e^T D^-1 b``,
``|P D^-1 e|``. Instead of enclosing ``D^-1`` (:mod:`~vpf_sym.certify.solve_form`), each box
``Z`` (centre ``c``) gets float vectors chosen at the centre, ``y* = M* a(c)``, ``x*``, with
``M* = D(c)^-1``, and exact identities, valid for **any** ``y*``, ``x*`` and ``M*`` (``D``
symmetric positive definite, ``r_a = a - D x*``, ``r_b = b - D y*``):

.. math::

    a^\top D^{-1} a &= 2 a^\top y^* - y^{*\top} D y^* + r^\top D^{-1} r
        \qquad (r = a - D y^*;\ r^\top D^{-1} r \ge 0:\ \text{the Rayleigh bound}) \
    a^\top D^{-1} b &= a^\top y^* + x^{*\top} r_b + r_a^\top D^{-1} r_b \
    D^{-1} a &= y^* + M^* r + D^{-1} s,\qquad s = (I - D M^*)\, r .

The first terms of each right-hand side are plain SX expressions of ``z`` (no inverse), bounded
in affine arithmetic (:mod:`~vpf_sym.certify._affine`; the centred form when ``USE_AFFINE`` is
off), as are ``D`` and the vectors over the box; the last term is second order in the box width
(``r``, ``s`` vanish at the centre). It is bounded in the metric of the centre: with a float
``G ~ chol(D(c))^-1`` (any invertible ``G``), ``D~ = G D G^T``, ``E = D~ - I`` and
``beta >= ||E||_2`` over the box
(interval matrix products with the enclosure of ``D(Z)``), ``D^-1 = G^T D~^-1 G`` and

.. math::

    |r_a^\top D^{-1} r_b| \le \kappa\, |G r_a|\, |G r_b|,\qquad
    |K D^{-1} s| \le \kappa\, \|K G^\top\|_F\, |G s|,\qquad
    \kappa = \frac{1}{1 - \beta}\quad (\beta < 1),

infinite where ``beta >= 1`` (the box is too wide: branch-and-bound splits it, along the
coordinate that moves ``G D G^T`` most). ``beta < 1`` also proves ``D`` invertible on the box.
So the lower bound of ``m`` needs no inverse at all, and every enclosure converges to the true
range as boxes shrink (overestimation ``O(width^2)``, with the constants of the
well-conditioned ``D~``, not those of ``||D^-1||``: for the ur5 band ``||D^-1||_2`` reaches 60).

``beta`` is the smaller of the interval bound above and (forms with ``vertex_beta``) the
vertex bound of :func:`~vpf_sym.certify._vertex.congruence_up` on the affine form of ``D``,
exact to first order. The LAC coupling (:class:`~vpf_sym.certify.normform.NormForm` with
``tangent=True``) also has a
bound that ignores the chart of ``e_n``: ``|P_n D^-1 e_n| <= (lambda_max - lambda_min)(D^-1)
/ 2`` (:func:`~vpf_sym.certify._vertex.spread_up`). ur5-ball, boxes of half-width 0.2 / 0.1
around the worst coupling state (squared norm, sampled max 864): 2119 / 1077 before, 983 /
883 with both.

The classes have the interface of :class:`~vpf_sym.certify.sx_interval.IntervalFunction`
(``enclose``, ``evaluate``, ``n``, ``m``, ``centred``, ``function``, ``negated``), so
:func:`~vpf_sym.certify.bnb.maximize` takes them as they are. ``centred`` is False: the
Jacobian they return is a split heuristic (the main part's Jacobian), not an enclosure of the
form's derivative, so branch-and-bound skips its monotonicity reduction.
:class:`~vpf_sym.certify.velocity_sup.VelocityBallSup` builds on them.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from vpf_sym.certify import interval as iv
from vpf_sym.certify._residual_ops import (  # noqa: F401 - re-exported for velocity_sup
    _imv,
    _mv,
    _norm_up,
    _ParamSX,
    _product_up,
    _pt,
    _spectral_up,
    _sqrt_up,
)
from vpf_sym.certify._vertex import congruence_forms, congruence_up
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.solve_form import _matmul
from vpf_sym.certify.sx_interval import IntervalFunction, _check_box
from vpf_sym.exceptions import InputError

__all__ = ["BilinearForm", "RayleighForm"]

_EPS = np.finfo(float).eps
# Affine arithmetic (:mod:`._affine`) for the enclosures of ``D``, the vectors and the main
# parts (instead of centred forms): much tighter on the CRBA chain of ``D(q)`` (ur5 band:
# sup(-phi_n) bound 167 instead of 484 after 6.1e4 boxes), ~15 % more CPU per box.
USE_AFFINE = True
# ``beta`` also from the affine form of ``D`` at the vertices of its noise cube
# (:func:`._vertex.congruence_up`), for the forms that ask for it (``vertex_beta``: the
# coupling's :class:`NormForm` with ``tangent=True``, which needs those forms anyway). ur5
# band, box of half-width 0.2 around the worst coupling state: 0.30 -> 0.21 (sampled true
# 0.11). For ``sup (-phi_n)`` it did not pay: at 45,044 boxes 182.4 -> 179.9 for 35 % more
# time (the wide boxes' beta is dominated by the chart's error symbols).
USE_VERTEX = True


@dataclass(frozen=True)
class _BoxData:
    """Per box: ``M* ~ D(c)^-1``, ``G ~ chol(D(c))^-1`` (nb, k, k), the centre values of the
    form's vectors (nb, nv); with the remainder: enclosures of ``D`` (nb, k, k) and of the
    vectors (nb, nv) over the box, ``kappa >= ||(G D G^T)^-1||_2`` (nb,) (``inf`` where
    ``beta >= 1``) and a split score (nb, nz) where ``kappa`` is infinite."""

    Ms: np.ndarray
    G: np.ndarray
    cv: np.ndarray
    D: Interval | None = None
    vecs: Interval | None = None
    kappa: np.ndarray | None = None
    split: np.ndarray | None = None
    beta: np.ndarray | None = None
    eforms: tuple | None = None  # affine forms of G D G^T - I (:func:`._vertex.congruence_forms`)
    E: Interval | None = None  # interval enclosure of G D G^T - I (nb, k, k)


class _InverseForm(IntervalFunction):
    """Shared machinery of the forms: centre data and the remainder factor ``kappa``."""

    vertex_beta = False  # beta (and the forms of G D G^T - I) at the vertices too

    # boxes per branch-and-bound step: interval passes over ~1e4 instructions cost ~20 us of
    # numpy overhead each, so larger batches are ~1.4x cheaper per box (bnb.maximize)
    bnb_batch = 4096

    def __init__(self, z: ca.SX, D: ca.SX, vecs: list[ca.SX], name: str, sign: float,
                 Dq: tuple | None):
        if not D.is_square():
            raise InputError(f"'{name}': D must be square, got {D.shape}")
        if sign not in (1.0, -1.0):
            raise InputError(f"'{name}': sign must be +1 or -1, got {sign}")
        self._z, self._D, self.sign, self._Dq = z, D, float(sign), Dq
        self.n, self.m, self.k = z.numel(), 1, D.shape[0]
        vec = ca.vertcat(*[ca.vec(v) for v in vecs])
        self.use_affine = USE_AFFINE
        self._centre = ca.Function(f"{name}_centre", [z], [ca.vertcat(ca.vec(D), vec)])
        self._Dfun = IntervalFunction(ca.Function(f"{name}_D", [z], [ca.vec(D)]),
                                      affine=self.use_affine)
        self._vfun = IntervalFunction(ca.Function(f"{name}_vecs", [z], [vec]),
                                      affine=self.use_affine)
        self._Gsym = ca.SX.sym("G", self.k, self.k)
        self._qfun = self._Dqfun = None
        if Dq is not None:  # D over the box of q(Z) too: tighter than through the chart
            qs, Dqs, q = Dq
            self._qfun = IntervalFunction(ca.Function(f"{name}_q", [z], [q]),
                                          affine=self.use_affine)
            self._Dqfun = IntervalFunction(ca.Function(f"{name}_Dq", [qs], [ca.vec(Dqs)]),
                                           affine=self.use_affine)
        self.centred = False

    def __call__(self, *args):
        """Float evaluation (as a ``casadi.Function``)."""
        return self.function(*args)

    def evaluate(self, points: np.ndarray) -> np.ndarray:
        """Float values at points (k, nz) -> (k, 1) (CasADi, no enclosure)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        return np.asarray(self.function(pts.T)).T.reshape(pts.shape[0], 1)

    def _data(self, box: Interval, remainder: bool = True, vecs: bool = True) -> _BoxData:
        c = np.clip(box.mid, box.lo, box.hi)
        nb, k = c.shape[0], self.k
        vals = np.asarray(self._centre(c.T)).T.reshape(nb, -1)
        Dc = vals[:, : k * k].reshape(nb, k, k, order="F")
        Dc = 0.5 * (Dc + np.swapaxes(Dc, 1, 2))
        Ms, G = np.zeros_like(Dc), np.zeros_like(Dc)
        fin = np.all(np.isfinite(Dc), axis=(1, 2))
        try:  # all at once; box by box if one is not positive definite
            G[fin] = np.linalg.inv(np.linalg.cholesky(Dc[fin]))
        except np.linalg.LinAlgError:
            for i in np.flatnonzero(fin):
                try:
                    G[i] = np.linalg.inv(np.linalg.cholesky(Dc[i]))
                except np.linalg.LinAlgError:
                    G[i] = 0.0  # any M*, G keep the identities exact; 0: the bound is infinite
        Ms = np.swapaxes(G, 1, 2) @ G
        bad = ~(np.all(np.isfinite(Ms), axis=(1, 2)) & np.all(np.isfinite(G), axis=(1, 2)))
        Ms[bad], G[bad] = 0.0, 0.0
        if not remainder:
            return _BoxData(Ms, G, vals[:, k * k:])
        forms = None
        if self.use_affine:
            if self.vertex_beta and USE_VERTEX:
                Dv, slopes, forms = self._Dfun.affine_slopes(box, return_forms=True)
            else:
                Dv, slopes = self._Dfun.affine_slopes(box)
            dD = Interval(-slopes, slopes)
        else:
            Dv, dD = self._Dfun.enclose(box, with_jacobian=True)
        if self._qfun is not None and self._Dqfun is not None:
            Dv = iv.intersect(Dv, self._Dqfun.enclose(self._qfun.enclose(box)))
        Dm = Interval(Dv.lo.reshape(nb, k, k, order="F"), Dv.hi.reshape(nb, k, k, order="F"))
        Gi, Gt = _pt(G), _pt(np.swapaxes(G, 1, 2))
        eye = np.broadcast_to(np.eye(k), (nb, k, k))
        E = iv.sub(_matmul(_matmul(Gi, Dm), Gt), _pt(eye))
        beta = _spectral_up(E)
        eforms = None
        if forms is not None:  # first-order exact (vertices of the noise cube)
            eforms = congruence_forms(G, forms.c, forms.a, forms.e)
            beta = np.minimum(beta, congruence_up(G, eforms))
        one_minus = iv.sub(_pt(np.ones(nb)), _pt(beta)).lo
        with np.errstate(divide="ignore", invalid="ignore"):
            kappa = np.where(one_minus > 0.0, iv.inv(_pt(np.where(one_minus > 0, one_minus, 1.0))
                                                     ).hi, np.inf)
        # where beta >= 1, split along the coordinate that moves G D G^T most
        mag = np.maximum(np.abs(dD.lo), np.abs(dD.hi)).reshape(nb, k, k, self.n, order="F")
        aG = np.abs(G)
        grow = np.einsum("bij,bjlz,bml->bz", aG, mag, aG)  # bnb multiplies by the width
        return _BoxData(Ms, G, vals[:, k * k:], Dm, self._vfun.enclose(box) if vecs else None,
                        kappa, grow, beta, eforms, E)

    def _split_hint(self, box: Interval, main: Interval, up: np.ndarray, jac: Interval,
                    d: _BoxData) -> Interval:
        """A split heuristic (nb, 1, ny) in the form of a Jacobian (bnb multiplies by the
        widths): the main part's slopes where the centred form dominates the overestimate,
        the growth of ``G D G^T`` (``_data``) where the remainders do (in proportion)."""
        assert d.split is not None
        width = box.hi - box.lo
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            a = width * np.maximum(np.abs(jac.lo[:, 0, :]), np.abs(jac.hi[:, 0, :]))
            b = width * np.where(d.split > 0, d.split, 0.0)
            a = a / a.sum(axis=1, keepdims=True)
            b = b / b.sum(axis=1, keepdims=True)
            rem = up - main.hi[:, 0]
            theta = rem / (rem + main.hi[:, 0] - main.lo[:, 0])
            mix = np.where(np.isfinite(b), b, 0.0) * np.where(np.isfinite(theta), theta, 1.0)[
                :, None] + np.where(np.isfinite(a), a, 0.0) * np.where(
                np.isfinite(theta), 1.0 - theta, 0.0)[:, None]
            g = np.where(width > 0, mix / np.where(width > 0, width, 1.0), 0.0)
        return Interval(-g[:, None, :], g[:, None, :])

    def _finish(self, lo: np.ndarray, hi: np.ndarray, jac: Interval, data: _BoxData | None,
                with_jacobian: bool):
        enc = Interval(lo[:, None], hi[:, None])
        if data is not None and data.kappa is not None and data.split is not None:
            blind = ~np.isfinite(data.kappa)  # the split heuristic: make beta < 1 first
            if np.any(blind):
                w = np.where(data.split > 0, data.split, 0.0)
                jl = np.where(blind[:, None], -w, jac.lo[:, 0, :])
                jh = np.where(blind[:, None], w, jac.hi[:, 0, :])
                jac = Interval(jl[:, None, :], jh[:, None, :])
        if self.sign < 0:
            enc, jac = iv.neg(enc), iv.neg(jac)
        return (enc, jac) if with_jacobian else enc


class RayleighForm(_InverseForm):
    """``f(z) = sign * a(z)^T D(z)^-1 a(z)`` (e.g. ``m``, MATH.md [7]; ``B``, [10]).

    Lower end of ``a^T D^-1 a``: the Rayleigh form ``2 a^T y* - y*^T D y*`` (no inverse, valid
    for any ``y*``); upper end: plus ``kappa |G (a - D y*)|^2`` (module docstring). The end a
    sign does not need is not computed: with ``sign = -1`` (an infimum of ``a^T D^-1 a``) the
    enclosure of ``f`` is ``[-inf, -lower end]``.

    Args:
        z: SX symbol (nz,). D: SX (k, k) symmetric positive definite expression of ``z``.
        a: SX (k,) expression of ``z``. name: function name. sign: +1 or -1.
        Dq: accepted for the interface of
            :class:`~vpf_sym.certify.solve_form.SolveFormFunction` (unused).
    """

    def __init__(self, z: ca.SX, D: ca.SX, a: ca.SX, name: str = "f", sign: float = 1.0,
                 Dq: tuple | None = None):
        super().__init__(z, D, [a], name, sign, Dq)
        self._args = (z, D, a, name)
        ys = ca.SX.sym("ys", self.k)
        self._main = _ParamSX(z, ys, 2 * ca.dot(a, ys) - ca.bilin(D, ys, ys), f"{name}_main",
                              affine=self.use_affine)
        self.function = ca.Function(name, [z], [sign * ca.dot(a, ca.solve(D, a))])

    def negated(self) -> RayleighForm:
        """``-f`` (for infima)."""
        z, D, a, name = self._args
        return RayleighForm(z, D, a, f"neg_{name}", -self.sign, self._Dq)

    def enclose(self, box: Interval, with_jacobian: bool = False):
        """Enclosure (nb, 1) of ``f`` over boxes (nb, nz) (and a split heuristic (nb, 1, nz):
        the main part's Jacobian)."""
        box = _check_box(box, self.n)
        d = self._data(box, remainder=self.sign > 0)
        ys = _mv(d.Ms, d.cv)
        main, jac = self._main.enclose(box, ys)
        assert jac is not None
        up = np.full(main.hi.shape[0], np.inf)
        if d.D is not None and d.vecs is not None and d.kappa is not None:
            r = iv.sub(d.vecs, _imv(d.D, _pt(ys)))
            gr = _norm_up(_imv(_pt(d.G), r))
            rad = _product_up(gr, gr, d.kappa)
            up = iv.add(main, Interval(np.zeros_like(rad)[:, None], rad[:, None])).hi[:, 0]
        return self._finish(main.lo[:, 0], up, jac, d, with_jacobian)


class BilinearForm(_InverseForm):
    """``f(z) = sign * (g0(z) + a(z)^T D(z)^-1 b(z))`` (e.g. ``e_n^T D^-1 F``, MATH.md [7]).

    Enclosure: ``g0 + a^T y* + x*^T (b - D y*) +- kappa |G (a - D x*)| |G (b - D y*)|``
    (module docstring). Arguments as :class:`RayleighForm`, plus ``b`` (k,) and ``g0``.
    """

    def __init__(self, z: ca.SX, D: ca.SX, a: ca.SX, b: ca.SX, name: str = "f",
                 sign: float = 1.0, Dq: tuple | None = None, g0: ca.SX | float = 0.0):
        super().__init__(z, D, [a, b], name, sign, Dq)
        self._args = (z, D, a, b, name, g0)
        k = self.k
        xs, ys = ca.SX.sym("xs", k), ca.SX.sym("ys", k)
        main = g0 + ca.dot(a, ys) + ca.dot(xs, b - D @ ys)
        self._main = _ParamSX(z, ca.vertcat(xs, ys), main, f"{name}_main",
                              affine=self.use_affine)
        self.function = ca.Function(name, [z], [sign * (g0 + ca.dot(a, ca.solve(D, b)))])

    def negated(self) -> BilinearForm:
        """``-f``."""
        z, D, a, b, name, g0 = self._args
        return BilinearForm(z, D, a, b, f"neg_{name}", -self.sign, self._Dq, g0)

    def enclose(self, box: Interval, with_jacobian: bool = False):
        """Enclosure (nb, 1) of ``f`` over boxes (nb, nz) (and a split heuristic)."""
        box = _check_box(box, self.n)
        d = self._data(box)
        assert d.D is not None and d.vecs is not None and d.kappa is not None
        k = self.k
        xs, ys = _mv(d.Ms, d.cv[:, :k]), _mv(d.Ms, d.cv[:, k:])
        main, jac = self._main.enclose(box, np.hstack([xs, ys]))
        assert jac is not None
        a, b = Interval(d.vecs.lo[:, :k], d.vecs.hi[:, :k]), Interval(d.vecs.lo[:, k:],
                                                                      d.vecs.hi[:, k:])
        Gi = _pt(d.G)
        ra = _norm_up(_imv(Gi, iv.sub(a, _imv(d.D, _pt(xs)))))
        rb = _norm_up(_imv(Gi, iv.sub(b, _imv(d.D, _pt(ys)))))
        rad = _product_up(ra, rb, d.kappa)
        enc = iv.add(main, Interval(-rad[:, None], rad[:, None]))
        return self._finish(enc.lo[:, 0], enc.hi[:, 0], jac, d, with_jacobian)


def _s_residual(d: _BoxData, r: Interval) -> Interval:
    """``s = (I - D M*) r`` over the box (second order: both factors vanish at the centre)."""
    nb, k = d.Ms.shape[0], d.Ms.shape[1]
    assert d.D is not None
    eye = np.broadcast_to(np.eye(k), (nb, k, k))
    S = iv.sub(_pt(eye), _matmul(d.D, _pt(d.Ms)))
    return _imv(S, r)


def __getattr__(name: str):
    """``NormForm`` moved to :mod:`~vpf_sym.certify.normform` (still importable from here)."""
    if name == "NormForm":
        from vpf_sym.certify.normform import NormForm

        return NormForm
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
