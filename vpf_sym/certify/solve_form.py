"""Rigorous enclosures of functions that involve an inverse inertia ``D(q)^-1`` (interval solve).

Symbolic ``ca.solve(D, .)`` of a 6x6 inertia is a long chain of pivots; evaluated in intervals
the pivots soon contain 0 and the enclosure is the whole line. Here the inverse is a separate
interval object instead. A function of the form

.. math::  f(z) = s\\, G\\bigl(z, M(z)\\bigr),\\qquad M(z) = D(q(z))^{-1}\\quad (n \\times n),

(``G`` an SX expression of ``z`` and of a symbolic matrix ``M``, ``s = +-1``) is enclosed over a
box ``Z`` in three steps:

1. **Inverse by a preconditioned Krawczyk step.** With ``R = D(c)^-1`` (floats, ``c = mid Z``)
   and the interval matrix ``E = I - R D(Z)`` (interval products, outward rounded), if
   ``beta = ||E||_inf < 1`` then every ``D(z)`` is invertible, ``D^-1 = (I - E)^-1 R =
   R + sum_k E^k R``, and entrywise ``|D^-1 - R|_ij <= gamma max_l |R_lj|`` with
   ``gamma = beta / (1 - beta)``: a crude enclosure ``Y0``. From ``(I - E) D^-1 = R``,
   ``D^-1 in R + E Y0``; the result is ``Y = Y0 cap (R + E Y0)``, whose width is ``O(width Z)``
   (``E`` is). If ``beta >= 1`` the box is too wide: ``Y`` is the whole line (the bound stays
   valid, branch-and-bound splits the box). This is option (b) of the design note in issue 5
   (Krawczyk with the midpoint inverse as preconditioner); the Weyl eigenvalue bound (a) only
   gives norm bounds of ``e_n^T D^-1 w``, which lose the direction and never converge to the
   true sup.
2. **Natural form.** ``G`` is evaluated in intervals over ``(Z, Y)``.
3. **Centred form.** On a box where ``beta < 1``, ``f`` is ``C^1``; its Jacobian is
   ``df/dz_k = s (dG/dz_k - <M^T (dG/dM) M^T, dD/dz_k>)`` (from ``dM = -M dD M``), enclosed with
   ``Y`` and the interval Jacobians of ``G`` and ``D``. Then ``f(Z) in f(c) + J(Z) (Z - c)``,
   with ``f(c)`` itself enclosed over the degenerate box ``[c, c]`` (so rounding stays rigorous),
   intersected with the natural form. Its overestimation shrinks like ``width^2``.

:class:`SolveFormFunction` has the interface of
:class:`~vpf_sym.certify.sx_interval.IntervalFunction` (``enclose``, ``evaluate``, ``n``, ``m``,
``centred``, ``function``), so :func:`~vpf_sym.certify.bnb.maximize` takes it as it is.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from vpf_sym.certify import interval as iv
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.sx_interval import IntervalFunction, _check_box
from vpf_sym.exceptions import InputError

__all__ = ["SolveFormFunction", "inverse_enclosure"]

_EPS = np.finfo(float).eps


def _matmul(a: Interval, b: Interval) -> Interval:
    """Interval matrix product of batches ``(nb, n, k) x (nb, k, p)`` (outward rounded)."""
    prod = iv.mul(Interval(a.lo[:, :, :, None], a.hi[:, :, :, None]),
                  Interval(b.lo[:, None, :, :], b.hi[:, None, :, :]))
    return _sum(prod, axis=2)


def _sum(a: Interval, axis: int) -> Interval:
    """Interval sum along ``axis`` (left to right, each addition outward rounded)."""
    lo = np.take(a.lo, 0, axis=axis)
    hi = np.take(a.hi, 0, axis=axis)
    acc = Interval(lo, hi)
    for j in range(1, a.lo.shape[axis]):
        acc = iv.add(acc, Interval(np.take(a.lo, j, axis=axis), np.take(a.hi, j, axis=axis)))
    return acc


def _perron(mag: np.ndarray, iters: int = 30) -> np.ndarray:
    """Approximate Perron vectors (nb, n) of non-negative matrices (nb, n, n), entries > 0.

    Any positive vector gives a valid bound ``||E||_s = max_i (|E| s)_i / s_i``; the Perron
    vector makes it close to the spectral radius ``rho(|E|)``, the best diagonal scaling.
    """
    nb, n = mag.shape[0], mag.shape[1]
    s = np.ones((nb, n))
    A = mag + 1e-3 * mag.max(axis=(1, 2), keepdims=True) / n + 1e-300  # positive: unique vector
    for _ in range(iters):
        s = np.einsum("bij,bj->bi", A, s)
        s = s / s.max(axis=1, keepdims=True)
    return np.maximum(s, 1e-12)


def inverse_enclosure(D: Interval, centre: np.ndarray | None = None) -> Interval:
    """Enclosure of ``{D^-1 : D in D_box}`` for a batch of interval matrices (module docstring, 1).

    Args:
        D: interval matrices, ``lo``/``hi`` of shape (nb, n, n).
        centre: (nb, n, n) float matrices inside the boxes used for the preconditioner
            (default: the midpoints).

    Returns:
        Interval (nb, n, n); boxes whose preconditioned residual has ``||E||_inf >= 1`` (or a
        singular centre) get ``[-inf, inf]``.
    """
    nb, n = D.lo.shape[0], D.lo.shape[1]
    Dc = 0.5 * D.lo + 0.5 * D.hi if centre is None else centre
    with np.errstate(all="ignore"):
        finite = np.all(np.isfinite(Dc), axis=(1, 2)) & np.all(
            np.isfinite(D.lo) & np.isfinite(D.hi), axis=(1, 2))
        R = np.zeros_like(Dc)
        ok = finite.copy()
        for i in np.flatnonzero(finite):
            try:
                R[i] = np.linalg.inv(Dc[i])
            except np.linalg.LinAlgError:
                ok[i] = False
        ok &= np.all(np.isfinite(R), axis=(1, 2))
    Rint = Interval(R, R)
    A = _matmul(Rint, Interval(np.where(ok[:, None, None], D.lo, 0.0),
                               np.where(ok[:, None, None], D.hi, 0.0)))
    eye = np.broadcast_to(np.eye(n), (nb, n, n))
    E = iv.sub(Interval(eye, eye), A)
    mag = np.maximum(np.abs(E.lo), np.abs(E.hi))
    mag = np.where(np.isfinite(mag), mag, 1e300)
    s = _perron(mag)  # (nb, n) > 0: the diagonal scaling that makes the norm ~ rho(|E|)
    # scaled row sums max_i (|E| s)_i / s_i, rounded up: n products and additions of
    # non-negative terms and one division, relative error <= (n + 2) eps
    beta = (np.einsum("bij,bj->bi", mag, s) / s).max(axis=1) * (1.0 + 4.0 * (n + 2) * _EPS)
    beta = beta + np.finfo(float).tiny
    ok &= beta < 1.0
    with np.errstate(all="ignore"):
        gamma = np.where(ok, beta / (1.0 - beta), np.inf) * (1.0 + 4.0 * _EPS)
        # |D^-1 - R|_ij <= gamma s_i max_l |R_lj| / s_l
        colmax = np.max(np.abs(R) / s[:, :, None], axis=1, keepdims=True)  # (nb, 1, n)
        rad = gamma[:, None, None] * s[:, :, None] * colmax * (1.0 + 4.0 * _EPS)
    rad = np.where(ok[:, None, None], rad, 0.0)
    Y0 = Interval(iv.sub(Rint, Interval(rad, rad)).lo, iv.add(Rint, Interval(rad, rad)).hi)
    Y0 = Interval(np.where(ok[:, None, None], Y0.lo, 0.0), np.where(ok[:, None, None], Y0.hi, 0.0))
    Y1 = iv.add(Rint, _matmul(Interval(np.where(ok[:, None, None], E.lo, 0.0),
                                       np.where(ok[:, None, None], E.hi, 0.0)), Y0))
    Y = Interval(np.maximum(Y0.lo, Y1.lo), np.minimum(Y0.hi, Y1.hi))
    return Interval(np.where(ok[:, None, None], Y.lo, -np.inf),
                    np.where(ok[:, None, None], Y.hi, np.inf))


class SolveFormFunction(IntervalFunction):
    """``f(z) = sign * G(z, D(z)^-1)`` with rigorous enclosures (module docstring).

    Args:
        z: SX symbol vector (nz,), the input.
        D: SX (n, n) expression of ``z``: the matrix to invert (symmetric or not).
        M: SX symbol (n, n) standing for ``D^-1`` in ``G``.
        G: SX scalar expression of ``z`` and ``M``.
        name: function name.
        sign: +1 or -1.
        Dq: optional ``(qs, Dqs, q)``: ``D`` as an expression ``Dqs`` of its own symbol ``qs``
            and ``q = q(z)``; ``D(Z)`` is then also enclosed as ``Dqs(q(Z))`` and intersected
            (the composition through a sphere parametrisation overestimates more).

    Attributes:
        n, m: input size and 1. function: float ``Function`` (``M`` replaced by
            ``ca.solve(D, I)``: for sampling, IPOPT, and the centre values). centred: True
            unless ``G`` or ``D`` uses an operation with jumps.
    """

    # For -phi_n in joint space: its sup over the velocity ball as a function of the band
    # parameters alone (a VelocityBallSup), set by the conditions; None otherwise.
    velocity_sup: IntervalFunction | None = None

    def __init__(self, z: ca.SX, D: ca.SX, M: ca.SX, G: ca.SX, name: str = "f",
                 sign: float = 1.0, Dq: tuple | None = None):
        if not (D.is_square() and M.shape == D.shape and G.numel() == 1):
            raise InputError(f"'{name}': D and M must be square of one size and G a scalar")
        if sign not in (1.0, -1.0):
            raise InputError(f"'{name}': sign must be +1 or -1, got {sign}")
        self._z, self._D, self._M, self._G, self.sign = z, D, M, G, float(sign)
        self.n, self.m, self.k = z.numel(), 1, D.shape[0]
        minv = ca.densify(ca.solve(D, ca.SX.eye(self.k)))
        self.function = ca.Function(name, [z], [sign * ca.substitute(G, M, minv)])
        self.jacobian = ca.Function(f"{name}_jac", [z], [ca.jacobian(self.function(z), z)])
        self._Dfun = IntervalFunction(ca.Function(f"{name}_D", [z], [ca.vec(D)]))
        self._Dq_arg = Dq
        self._qfun = self._Dq = None
        if Dq is not None:
            qs, Dqs, q = Dq
            self._qfun = IntervalFunction(ca.Function(f"{name}_q", [z], [q]))
            self._Dq = IntervalFunction(ca.Function(f"{name}_Dq", [qs], [ca.vec(Dqs)]))
        w = ca.vertcat(z, ca.vec(M))
        self._Gfun = IntervalFunction(ca.Function(f"{name}_G", [w], [G]))
        self.centred = self._Dfun.centred and self._Gfun.centred

    def __call__(self, *args):
        """Float evaluation (as a ``casadi.Function``)."""
        return self.function(*args)

    def negated(self) -> SolveFormFunction:
        """``-f`` (for infima)."""
        return SolveFormFunction(self._z, self._D, self._M, self._G,
                                 f"neg_{self.function.name()}", -self.sign, self._Dq_arg)

    def split_weights(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Split heuristic for boxes where ``D^-1`` is not enclosed yet (nb, nz) -> (nb, nz):
        ``width_k x ||D(c)^-1 dD/dz_k||_inf`` (float Jacobian at the centre ``c``: the growth
        of the Krawczyk residual ``E`` along ``z_k``), normalised: split where ``D`` varies
        most, so that the Krawczyk test succeeds soonest. Only steers the search; soundness
        does not depend on it."""
        c = 0.5 * lo + 0.5 * hi
        nb, k = c.shape[0], self.k
        J = np.asarray(self._Dfun.jacobian(c.T))  # (k*k, nz * nb): casadi maps over columns
        if J.shape != (k * k, nb * self.n):  # pragma: no cover - casadi layout changed
            return hi - lo
        Dc = np.asarray(self._Dfun.evaluate(c)).reshape(nb, k, k, order="F")
        # column b nz + j holds dvec(D)/dz_j at box b; vec is column-major, so the (k, k)
        # C-order reshape of a column gives D^T: swap back
        dD = np.swapaxes(J.reshape(k * k, nb, self.n).transpose(1, 2, 0).reshape(
            nb, self.n, k, k), 2, 3)  # (nb, nz, k, k)
        with np.errstate(all="ignore"):
            RdD = np.linalg.solve(Dc[:, None], dD)  # how E = I - R D grows along z_k
            w = (hi - lo) * np.abs(RdD).sum(axis=3).max(axis=2)
        w = np.where(np.isfinite(w), w, 0.0)
        tot = w.sum(axis=1, keepdims=True)
        return np.where(tot > 0, w / np.where(tot > 0, tot, 1.0), 0.0)

    def _inverse(self, box: Interval) -> tuple[Interval, Interval]:
        """Enclosures of ``D`` (nb, k, k) and ``D^-1`` over each box."""
        nb, k = box.lo.shape[0], self.k
        Dv = self._Dfun.enclose(box)
        # casadi vec is column-major: entry (i, j) at i + k j -> reshape Fortran order
        if self._Dq is not None and self._qfun is not None:
            qb = self._qfun.enclose(box)
            Dv = iv.intersect(Dv, self._Dq.enclose(qb))
        Dm = Interval(Dv.lo.reshape(nb, k, k, order="F"), Dv.hi.reshape(nb, k, k, order="F"))
        c = np.clip(box.mid, box.lo, box.hi)
        Dc = np.asarray(self._Dfun.evaluate(c)).reshape(nb, k, k, order="F")
        Dc = np.clip(Dc, Dm.lo, Dm.hi)
        return Dm, inverse_enclosure(Dm, Dc)

    def _g_box(self, box: Interval, Y: Interval) -> Interval:
        nb = box.lo.shape[0]
        return Interval(np.hstack([box.lo, Y.lo.reshape(nb, -1, order="F")]),
                        np.hstack([box.hi, Y.hi.reshape(nb, -1, order="F")]))

    def _scale(self, a: Interval) -> Interval:
        return a if self.sign > 0 else iv.neg(a)

    def natural(self, box: Interval) -> Interval:
        """Natural enclosure over boxes (nb, nz) -> (nb, 1)."""
        box = _check_box(box, self.n)
        _, Y = self._inverse(box)
        return self._scale(self._Gfun.natural(self._g_box(box, Y)))

    def jacobian_enclosure(self, box: Interval) -> Interval:
        """Enclosure of ``df/dz`` over each box: (nb, 1, nz)."""
        box = _check_box(box, self.n)
        _, Y = self._inverse(box)
        return self._jac(box, Y)

    def _jac(self, box: Interval, Y: Interval) -> Interval:
        nb, k, nz = box.lo.shape[0], self.k, self.n
        gj = self._Gfun.jacobian_enclosure(self._g_box(box, Y))  # (nb, 1, nz + k*k)
        gz = Interval(gj.lo[:, 0, :nz], gj.hi[:, 0, :nz])
        gM = Interval(gj.lo[:, 0, nz:].reshape(nb, k, k, order="F"),
                      gj.hi[:, 0, nz:].reshape(nb, k, k, order="F"))
        Yt = Interval(np.swapaxes(Y.lo, 1, 2), np.swapaxes(Y.hi, 1, 2))
        W = _matmul(_matmul(Yt, gM), Yt)  # M^T (dG/dM) M^T  (nb, k, k)
        dD = self._Dfun.jacobian_enclosure(box)  # (nb, k*k, nz), column-major rows
        Wv = Interval(W.lo.reshape(nb, k * k, 1, order="F"), W.hi.reshape(nb, k * k, 1, order="F"))
        contr = _sum(iv.mul(Wv, dD), axis=1)  # (nb, nz)
        jac = iv.sub(gz, contr)
        jac = self._scale(jac)
        return Interval(jac.lo[:, None, :], jac.hi[:, None, :])

    def enclose(self, box: Interval, with_jacobian: bool = False):
        """Natural form intersected with the centred form (module docstring); see
        :meth:`IntervalFunction.enclose` for shapes."""
        box = _check_box(box, self.n)
        _, Y = self._inverse(box)
        nat = self._scale(self._Gfun.natural(self._g_box(box, Y)))
        jac = self._jac(box, Y)
        if not self.centred:
            return (nat, jac) if with_jacobian else nat
        c = np.clip(box.mid, box.lo, box.hi)
        cbox = Interval(c, c)
        _, Yc = self._inverse(cbox)
        fc = self._scale(self._Gfun.natural(self._g_box(cbox, Yc)))
        dx = iv.sub(box, cbox)
        terms = iv.mul(Interval(jac.lo[:, 0, :], jac.hi[:, 0, :]), dx)
        tot = _sum(terms, axis=1)  # (nb,)
        cen = iv.add(fc, Interval(tot.lo[:, None], tot.hi[:, None]))
        enc = iv.intersect(nat, cen)
        return (enc, jac) if with_jacobian else enc
