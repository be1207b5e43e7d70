r"""Vertex bounds of convex functions of affine forms: enclosures exact to first order.

An affine form (:mod:`~vpf_sym.certify._affine`) of a vector or a symmetric matrix ``X`` over
a box is ``X = C + sum_j eps_j A_j + Delta``, ``eps`` in ``[-1, 1]^K``, ``|Delta| <= R``
entrywise. For a **convex** function ``phi`` (a Euclidean norm, a spectral norm, a largest
eigenvalue), ``eps -> phi(C + sum_j eps_j A_j)`` is convex, so its maximum over the cube is
attained at one of its ``2^K`` vertices:

.. math::

    \sup_{\text{box}} \varphi(X) \le \max_{\varepsilon \in \{-1, 1\}^k}
        \varphi\Bigl(C + \sum_{j \le k} \varepsilon_j A_j\Bigr) + \varphi^*(R')
        \qquad (\varphi \text{ convex, 1-Lipschitz in the norm } \varphi^*),

where the ``k`` largest coefficients (per box) are enumerated and the others go to ``R' = R +
sum_{j > k} |A_j|`` (triangle inequality). The excess is the nonlinear remainder ``R`` of the
form (second order in the box width): unlike the interval hull of ``X``, the first-order part
keeps the correlations between the entries (``beta >= ||G D G^T - I||_2`` over a ur5 band
box of half-width 0.2 around the worst coupling state: 0.21 against 0.30 from the interval
hull; sampled true value 0.11, the rest is the error radius of the form).

Rounding: the vertex values and the float norms or eigenvalues carry rounding errors; they are
covered by the allowances named below (relative ``2 (k + 2) eps`` of the sum of the magnitudes
of the terms per entry; ``8 (n + 2) eps`` relative for a norm of ``n`` terms; ``64 n eps
||M||_F`` for the eigenvalues of a symmetric ``n x n`` float matrix, far above LAPACK's
backward error).
"""

from __future__ import annotations

import numpy as np

from vpf_sym.certify import interval as iv
from vpf_sym.certify._residual_ops import _product_up
from vpf_sym.certify.interval import Interval

__all__ = ["congruence_forms", "congruence_up", "lambda_max_up", "norm_up", "spectral_up",
           "spread_up"]

_EPS = np.finfo(float).eps
_TINY = np.finfo(float).tiny
K_MAX = 5  # noise symbols enumerated per box (2^5 = 32 vertices); the rest by the triangle rule


def _vertices(k: int) -> np.ndarray:
    """The ``2^k`` vertices (2^k, k) of ``[-1, 1]^k``."""
    if k == 0:
        return np.zeros((1, 0))
    grid = np.indices((2,) * k).reshape(k, -1).T
    return 2.0 * grid - 1.0


def _reduce(a: np.ndarray, k_max: int) -> tuple[np.ndarray, np.ndarray]:
    """Keep, per box, the ``k_max`` noise columns of ``a`` (nb, m, K) with the largest
    Euclidean norm (nb, m, k); the others' ``sum |a_j|`` (nb, m), rounded up, goes to the
    remainder."""
    nb, m, K = a.shape
    if K <= k_max:
        return a, np.zeros((nb, m))
    score = np.einsum("bmk,bmk->bk", a, a)
    order = np.argsort(-score, axis=1)
    keep, drop = order[:, :k_max], order[:, k_max:]
    top = np.take_along_axis(a, keep[:, None, :], axis=2)
    rest = np.abs(np.take_along_axis(a, drop[:, None, :], axis=2)).sum(axis=2)
    return top, rest * (1.0 + 2.0 * K * _EPS) + _TINY


def _vertex_values(c: np.ndarray, a: np.ndarray, e: np.ndarray, k_max: int):
    """Float values (nb, 2^k, m) of ``c + a eps`` at the vertices, and a rounded-up entrywise
    bound (nb, m) of the rest: the form's ``e``, the dropped coefficients and the rounding of
    the vertex sums."""
    top, rest = _reduce(a, k_max)
    k = top.shape[2]
    vals = c[:, None, :] + np.swapaxes(top @ _vertices(k).T, 1, 2)
    mag = np.abs(c) + np.abs(top).sum(axis=2)
    R = (e + rest) * (1.0 + 4 * _EPS) + 2.0 * (k + 2) * _EPS * mag + _TINY
    return vals, R * (1.0 + 4 * _EPS)


def _fro_up(x: np.ndarray) -> np.ndarray:
    """Upper bound of the Euclidean norm of non-negative float rows (nb, m)."""
    s = (x * x).sum(axis=1) * (1.0 + 4.0 * (x.shape[1] + 2) * _EPS)
    return iv.sqrt(Interval(s, s)).hi


def norm_up(c: np.ndarray, a: np.ndarray, e: np.ndarray, k_max: int = K_MAX) -> np.ndarray:
    """Upper bound (nb,) of ``sup |x|`` (Euclidean) over the vectors ``x`` of affine forms.

    Args:
        c: (nb, m) centres. a: (nb, m, K) noise coefficients. e: (nb, m) error radii >= 0.
        k_max: noise symbols enumerated per box (the others bounded by the triangle rule).

    Returns:
        (nb,): ``inf`` where a part is not finite.
    """
    vals, R = _vertex_values(c, a, e, k_max)
    m = c.shape[1]
    top = np.sqrt((vals * vals).sum(axis=2)).max(axis=1) * (1.0 + 8.0 * (m + 2) * _EPS)
    out = iv.add(Interval(top, top), Interval(_fro_up(R), _fro_up(R))).hi
    return np.where(np.isfinite(out), out, np.inf)


def _symmetric(c: np.ndarray, a: np.ndarray, e: np.ndarray, n: int):
    """Symmetrised matrix forms: ``(X + X^T) / 2`` is a form of a symmetric ``X`` too (linear);
    the halving's rounding (<= eps of each entry) goes to the error radius."""
    nb = c.shape[0]
    C = c.reshape(nb, n, n, order="F")
    A = a.reshape(nb, n, n, -1, order="F")
    E = e.reshape(nb, n, n, order="F")
    Cs = 0.5 * (C + np.swapaxes(C, 1, 2))
    As = 0.5 * (A + np.swapaxes(A, 1, 2))
    Es = 0.5 * (E + np.swapaxes(E, 1, 2)) * (1.0 + 4 * _EPS) + _EPS * (
        np.abs(Cs) + np.abs(As).sum(axis=3)) + _TINY
    return Cs.reshape(nb, n * n), As.reshape(nb, n * n, -1), Es.reshape(nb, n * n)


def _eig_bounds(c, a, e, n: int, k_max: int):
    """Vertex eigenvalues (nb, 2^k, n) and an upper bound (nb,) of ``||Delta||_2`` plus the
    eigenvalue allowance."""
    nb = c.shape[0]
    cs, as_, es = _symmetric(c, a, e, n)
    vals, R = _vertex_values(cs, as_, es, k_max)  # symmetric: the same sums for (i,j), (j,i)
    nv = vals.shape[1]
    ok = np.isfinite(vals).all(axis=(1, 2))
    vals[~ok] = 0.0
    ev = np.linalg.eigvalsh(vals.reshape(nb * nv, n, n)).reshape(nb, nv, n)
    fro = np.sqrt(np.einsum("bvm,bvm->bv", vals, vals).max(axis=1))
    allow = 64.0 * (n + 2) * _EPS * fro + _fro_up(R) * (1.0 + 4 * _EPS) + _TINY
    return ev, np.where(ok, allow, np.inf)


def spectral_up(c: np.ndarray, a: np.ndarray, e: np.ndarray, n: int,
                k_max: int = K_MAX) -> np.ndarray:
    """Upper bound (nb,) of ``sup ||X||_2`` over the symmetric ``n x n`` matrices ``X`` of
    affine forms (column-major entries: ``c`` (nb, n^2), ``a`` (nb, n^2, K), ``e`` (nb, n^2))."""
    ev, allow = _eig_bounds(c, a, e, n, k_max)
    top = np.abs(ev).max(axis=(1, 2))
    out = iv.add(Interval(top, top), Interval(allow, allow)).hi
    return np.where(np.isfinite(out), out, np.inf)


def lambda_max_up(c: np.ndarray, a: np.ndarray, e: np.ndarray, n: int,
                  k_max: int = K_MAX) -> np.ndarray:
    """Upper bound (nb,) of ``sup lambda_max(X)`` over the symmetric matrices of affine forms
    (arguments as :func:`spectral_up`; ``lambda_max`` is convex)."""
    ev, allow = _eig_bounds(c, a, e, n, k_max)
    top = ev[:, :, -1].max(axis=1)
    out = iv.add(Interval(top, top), Interval(allow, allow)).hi
    return np.where(np.isnan(out), np.inf, out)



def congruence_forms(G: np.ndarray, c: np.ndarray, a: np.ndarray, e: np.ndarray):
    """Forms of ``E = G X G^T - I`` (centre (nb, n, n), coefficients (nb, n, n, K), error
    radii (nb, n, n)) from forms of a symmetric ``X`` (``c`` (nb, n^2), ``a`` (nb, n^2, K),
    ``e`` (nb, n^2), column-major) and float ``G`` (nb, n, n), computed in floats: the
    rounding of the products (``4 (n + 1) eps |G| |Y| |G|^T`` entrywise for each coefficient
    matrix ``Y``, twice the classical ``gamma_{2n}``) and ``|G| [e] |G|^T`` are in the error
    radii."""
    nb, n = G.shape[0], G.shape[1]
    K = a.shape[2]
    C = c.reshape(nb, n, n, order="F")
    A = a.reshape(nb, n, n, K, order="F")
    Ec = np.einsum("bij,bjk,blk->bil", G, C, G) - np.eye(n)
    Ea = np.einsum("bij,bjkz,blk->bilz", G, A, G)
    aG = np.abs(G)
    mags = np.abs(C) + np.abs(A).sum(axis=3)
    err = np.einsum("bij,bjk,blk->bil", aG, e.reshape(nb, n, n, order="F")
                    + 4.0 * (n + 1) * _EPS * mags, aG)
    err = err * (1.0 + 4.0 * (2 * n + 2) * _EPS) + 8.0 * _EPS + _TINY  # the -I and the sums
    return Ec, Ea, err


def congruence_up(G: np.ndarray, forms) -> np.ndarray:
    """Upper bound (nb,) of ``sup ||G X G^T - I||_2`` from :func:`congruence_forms`: ``beta``
    of :mod:`~vpf_sym.certify.quadform` (``X = D``), exact to first order."""
    Ec, Ea, err = forms
    nb, n = G.shape[0], G.shape[1]
    out = spectral_up(Ec.reshape(nb, n * n, order="F"),
                      Ea.reshape(nb, n * n, Ea.shape[3], order="F"),
                      err.reshape(nb, n * n, order="F"), n)
    return np.where(np.all(np.isfinite(G), axis=(1, 2)), out, np.inf)


def spread_up(G: np.ndarray, forms, beta: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    r"""Upper bound (nb,) of ``sup min_sigma ||D^-1 - sigma I||_2`` over the box, i.e. of half
    the spread ``(lambda_max - lambda_min) / 2`` of ``D^-1``, from the forms of ``E = G D
    G^T - I`` (:func:`congruence_forms`), ``beta >= ||E||_2`` and ``kappa >= 1 / (1 - beta)``.

    Exact identity ``D^-1 = G^T (I + E)^-1 G = L + P``, ``L = G^T G - G^T E G`` affine in
    the noise symbols, ``P = (E G)^T (I + E)^-1 (E G)`` positive semi-definite with
    ``||P||_2 <= kappa ||E G||_2^2``. So the spectrum of ``D^-1`` lies in ``[min_v
    lambda_min(L_v), max_v lambda_max(L_v) + kappa ||E G||_2^2]`` (``lambda_min`` concave,
    ``lambda_max`` convex: extremes at the vertices ``v``; plus the form's error
    ``||G^T Delta_E G||_F``), with ``||E G||_2 <= max_v ||E_v G||_F + || |Delta_E| |G| ||_F``
    (convex again), and ``sigma`` at the centre of that interval gives half its width.
    First-order exact; the remainder is second order, and small even where ``||G||`` is large
    (the light wrists): ``E`` nearly vanishes in those directions (ur5 band, pending boxes
    at 8.6e4 boxes: ``kappa ||E G||^2 ~ 0.9`` where ``beta^2 kappa ||G||^2 ~ 16``).

    It bounds the LAC coupling: ``|P_u D^-1 u| = |P_u (D^-1 - sigma I) u| <= ||D^-1 - sigma
    I||_2`` for every unit ``u`` and every ``sigma`` (``P_u = I - u u^T``, ``P_u u = 0``)."""
    Ec, Ea, err = forms
    nb, n = G.shape[0], G.shape[1]
    aG = np.abs(G)
    Gt = np.swapaxes(G, 1, 2)
    M0 = Gt @ G
    Yc = Gt @ Ec @ G
    Ya = np.moveaxis(Gt[:, None] @ np.moveaxis(Ea, 3, 1) @ G[:, None], 1, 3)
    gg = np.swapaxes(aG, 1, 2) @ aG  # |G|^T |G|
    mags = np.abs(Ec) + np.abs(Ea).sum(axis=3)
    # the linear part's error: |G|^T err |G|, and the rounding of M0, of Yc, Ya, of the sum
    rnd = 4.0 * (n + 1) * _EPS * (gg + np.swapaxes(aG, 1, 2) @ mags @ aG)
    Nc = M0 - Yc
    Ne = (np.swapaxes(aG, 1, 2) @ err @ aG + rnd) * (1.0 + 4.0 * (2 * n + 4) * _EPS)
    Ne = Ne + 4 * _EPS * (np.abs(M0) + np.abs(Yc)) + _TINY
    ev, allow = _eig_bounds(Nc.reshape(nb, n * n, order="F"),
                            -Ya.reshape(nb, n * n, -1, order="F"),
                            Ne.reshape(nb, n * n, order="F"), n, K_MAX)
    lam_hi = iv.add(_pt(ev[:, :, -1].max(axis=1)), _pt(allow)).hi
    lam_lo = iv.sub(_pt(ev[:, :, 0].min(axis=1)), _pt(allow)).lo
    # the rest P = (E G)^T (I + E)^-1 (E G), 0 <= P <= kappa ||E G||_2^2; ||E G||_2 <=
    # max_v ||E_v G||_F + || |R| |G| ||_F (E = E_v + R over the box; Frobenius: convex)
    cs, as_, es = _symmetric(Ec.reshape(nb, n * n, order="F"),
                             Ea.reshape(nb, n * n, -1, order="F"),
                             err.reshape(nb, n * n, order="F"), n)
    vals, R = _vertex_values(cs, as_, es, K_MAX)
    Ev = vals.reshape(nb, -1, n, n, order="F")
    eg = np.sqrt(((Ev @ G[:, None]) ** 2).sum(axis=(2, 3))).max(axis=1)
    efro = np.sqrt((vals * vals).sum(axis=2)).max(axis=1)
    gfro = np.sqrt((G * G).sum(axis=(1, 2)))
    rg = _fro_up((np.abs(R.reshape(nb, n, n, order="F")) @ aG).reshape(nb, -1))
    # rounding: of E_v G (gamma_n ||E_v||_F ||G||_F), of the norms (8 (n^2 + 2) eps)
    egu = (eg * (1.0 + 8.0 * (n * n + 2) * _EPS) + 2.0 * (n + 2) * _EPS * efro * gfro
           + rg) * (1.0 + 4 * _EPS) + _TINY
    rem = _product_up(kappa, egu, egu)
    # spectrum of D^-1 in [lam_lo, lam_hi + rem]; sigma at its centre: half its width
    width = iv.sub(iv.add(_pt(lam_hi), _pt(rem)), _pt(lam_lo)).hi
    out = iv.mul(_pt(width), _pt(np.full(nb, 0.5))).hi
    ok = np.all(np.isfinite(G), axis=(1, 2)) & np.isfinite(kappa)
    return np.where(ok & ~np.isnan(out), out, np.inf)


def _pt(x: np.ndarray) -> Interval:
    return Interval(x, x)
