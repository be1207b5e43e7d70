"""Helpers of the residual forms (:mod:`~vpf_sym.certify.quadform`,
:mod:`~vpf_sym.certify.velocity_sup`): parametrised SX enclosures and rounded-up norms.

Every ``*_up`` function returns an upper bound of the exact value (outward rounding through
:mod:`~vpf_sym.certify.interval`); ``_pt`` makes point intervals of float arrays.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from vpf_sym.certify import interval as iv
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.solve_form import _matmul, _perron
from vpf_sym.certify.sx_interval import SXIntervalEvaluator

_EPS = np.finfo(float).eps


class _ParamSX:
    """``y = f(z, p)`` (k outputs) with the centred form in ``z`` only: ``p`` holds float
    parameters, one row per box, that enter as exact (degenerate) intervals. ``centred=False``:
    the natural extension only (no Jacobian). ``affine=True``: the natural extension
    intersected with the affine-arithmetic enclosure (noise symbols for ``z`` only), and the
    affine slopes (:meth:`IntervalFunction.affine_slopes`) instead of the Jacobian: no
    Jacobian pass (tighter on the ur5 forms)."""

    def __init__(self, z: ca.SX, p: ca.SX, expr: ca.SX, name: str, centred: bool = True,
                 affine: bool = False):
        self.nz, self.k = z.numel(), expr.numel()
        w = ca.vertcat(z, p)
        expr = ca.densify(ca.vec(expr))
        self._f = SXIntervalEvaluator(ca.Function(name, [w], [expr]))
        self.affine = bool(affine)
        self.centred = centred and not self._f.discontinuous and not self.affine
        self._jac = None
        if self.centred:
            jac = ca.jacobian(expr, z)
            rows, cols = jac.sparsity().get_triplet()
            self._rows, self._cols = np.asarray(rows, int), np.asarray(cols, int)
            self._jac = SXIntervalEvaluator(ca.Function(f"{name}_jz", [w], [jac]))
            self.centred = not self._jac.discontinuous

    def enclose(self, box: Interval, p: np.ndarray) -> tuple[Interval, Interval | None]:
        """Enclosure (nb, k) of ``f`` over each box with its row of ``p``, and of ``df/dz``
        (nb, k, nz) (None for the natural extension)."""
        enc, jac, _ = self.enclose_forms(box, p)
        return enc, jac

    def enclose_forms(self, box: Interval, p: np.ndarray):
        """As :meth:`enclose`, plus (affine only, else None) the output's affine forms
        ``(c (nb, k), a (nb, k, K), e (nb, k))`` in the noise symbols of ``z`` (the
        parameters have no width, so they have no noise symbol)."""
        nb = box.lo.shape[0]
        w = Interval(np.hstack([box.lo, p]), np.hstack([box.hi, p]))
        nat = self._f(w)[0]
        if self.affine:
            forms, cols = self._f._affine_forms(w)
            out = forms[0]
            slopes = np.zeros((nb, self.k, self.nz))
            K = out.a.shape[2]
            zc = np.ones(K, dtype=bool)  # noise columns kept: those of z and the lifted ones
            zc[: cols.size] = cols < self.nz
            zin = np.flatnonzero(cols < self.nz)
            rad = 0.5 * (box.hi - box.lo)[:, cols[zin]]
            err = out.e + np.abs(out.a[:, :, cols.size:]).sum(axis=2)
            slopes[:, :, cols[zin]] = _affine_slopes(out.a[:, :, zin], err, rad)
            # a parameter column (none: zero width) would be a constant: fold it into e
            e = out.e + np.abs(out.a[:, :, ~zc]).sum(axis=2) * (1.0 + 4 * _EPS)
            return (iv.intersect(nat, Interval(out.lo, out.hi)), Interval(-slopes, slopes),
                    (out.c, out.a[:, :, zc], e))
        if self._jac is None:
            return nat, None, None
        jn = self._jac(w)[0]
        jlo, jhi = np.zeros((nb, self.k, self.nz)), np.zeros((nb, self.k, self.nz))
        jlo[:, self._rows, self._cols], jhi[:, self._rows, self._cols] = jn.lo, jn.hi
        jac = Interval(jlo, jhi)
        if not self.centred:
            return nat, jac, None
        c = np.clip(box.mid, box.lo, box.hi)
        cw = np.hstack([c, p])
        acc = self._f(Interval(cw, cw))[0]
        dx = iv.sub(box, Interval(c, c))
        terms = iv.mul(jac, Interval(dx.lo[:, None, :], dx.hi[:, None, :]))
        for j in range(self.nz):
            acc = iv.add(acc, Interval(terms.lo[:, :, j], terms.hi[:, :, j]))
        return iv.intersect(nat, acc), jac, None


def _affine_slopes(a: np.ndarray, e: np.ndarray, rad: np.ndarray) -> np.ndarray:
    """Split heuristic (nb, k, j) from affine forms (coefficients ``a`` (nb, k, j), error
    radii ``e`` (nb, k)) over boxes of radii ``rad`` (nb, j): ``|a_i| / rad_i`` (the first-order
    sensitivity) plus ``e / sum(rad)`` (the nonlinear part, shared in proportion to the widths:
    without it, coordinates that enter only nonlinearly would never be split)."""
    with np.errstate(all="ignore"):
        r = np.where(rad > 0, rad, 1.0)[:, None, :]
        tot = np.maximum(rad.sum(axis=1), 1e-300)[:, None, None]
        sl = np.abs(a) / r + e[:, :, None] / tot
    return np.where(np.isfinite(sl), sl, np.inf)


def _sqrt_up(x: np.ndarray) -> np.ndarray:
    """Upper bound of ``sqrt(x)`` for ``x >= 0`` upper bounds (``sqrt`` is correctly rounded)."""
    x = np.maximum(x, 0.0)
    return iv.sqrt(Interval(x, x)).hi


def _product_up(*factors) -> np.ndarray:
    """Upper bound of the exact product of non-negative upper bounds (arrays or floats); an
    infinite factor makes the bound infinite, even times 0."""
    arrs = np.broadcast_arrays(*[np.asarray(f, float) for f in factors])
    acc = Interval(arrs[0], arrs[0])
    for f in arrs[1:]:
        acc = iv.mul(acc, Interval(f, f))
    bad = np.zeros(acc.hi.shape, dtype=bool)
    for f in arrs:
        bad |= ~np.isfinite(f)
    return np.where(bad, np.inf, acc.hi)


def _pt(a: np.ndarray) -> Interval:
    return Interval(a, a)


def _imv(A: Interval, x: Interval) -> Interval:
    """Interval matrix-vector products (nb, k, j) x (nb, j) -> (nb, k), outward rounded."""
    y = _matmul(A, Interval(x.lo[:, :, None], x.hi[:, :, None]))
    return Interval(y.lo[:, :, 0], y.hi[:, :, 0])


def _norm_up(x: Interval) -> np.ndarray:
    """Upper bound of ``|x|`` (Euclidean, last axis, or Frobenius of (nb, k, j)) over each box."""
    sq = iv.sq(x)
    lo, hi = sq.lo.reshape(sq.lo.shape[0], -1), sq.hi.reshape(sq.hi.shape[0], -1)
    acc = Interval(lo[:, 0], hi[:, 0])
    for j in range(1, lo.shape[1]):
        acc = iv.add(acc, Interval(lo[:, j], hi[:, j]))
    return _sqrt_up(acc.hi)


def _spectral_up(E: Interval) -> np.ndarray:
    """Upper bound of ``||A||_2`` over the **symmetric** matrices ``A`` in the interval
    matrices ``E`` (nb, n, n): ``||A||_2 = rho(A) <= rho(|E|) <= max_i (|E| s)_i / s_i`` for any
    ``s > 0`` (Collatz-Wielandt; ``s`` the approximate Perron vector), and ``<= ||E||_F``;
    the smaller one, rounded up (sums of non-negative terms)."""
    n = E.lo.shape[1]
    mag = np.maximum(np.abs(E.lo), np.abs(E.hi))
    slack = 1.0 + 4.0 * (n * n + 2) * _EPS
    fro = _sqrt_up((mag * mag).sum(axis=(1, 2)) * slack)
    with np.errstate(invalid="ignore", over="ignore"):
        sv = _perron(np.where(np.isfinite(mag), mag, 1e300))
        cw = (np.einsum("bij,bj->bi", mag, sv) / sv).max(axis=1) * slack
    cw = np.where(np.isfinite(cw), cw, np.inf)
    return np.minimum(fro, cw) * (1.0 + 4.0 * _EPS)


def _mv(Ms: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("bij,bj->bi", Ms, v)
