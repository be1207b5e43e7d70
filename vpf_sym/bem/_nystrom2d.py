"""Nystrom discretisation of smooth closed 2-D curves (Kress's logarithmic quadrature).

On a curve ``y(tau)``, ``tau_j = 2 pi j / n``, the single layer is split as

.. math::
    \\Phi_L(x(t) - y(\\tau)) = -\\tfrac{1}{4\\pi}\\ln\\big(4\\sin^2\\tfrac{t-\\tau}{2}\\big)
    + M(t,\\tau),

with ``M`` smooth (``M(t,t) = -ln(|x'(t)|/L)/(2 pi)``); the log part is integrated exactly for
trigonometric polynomials (weights ``R_j``, Kress 1991), the rest by the trapezoidal rule. The
double-layer kernel is smooth, with diagonal limit ``nu . x'' / (4 pi |x'|^2)``. Both converge
spectrally on analytic curves.

Near-boundary evaluation (targets within ``NEAR_FACTOR`` node spacings): see :mod:`._close2d`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from vpf_sym.bem import _close2d as _close
from vpf_sym.bem import _fareval, _kernels
from vpf_sym.bem.boundary import Boundary

NEAR_FACTOR = 5.0  # trapezoid error ~ exp(-2 pi d / h): below 5 spacings use _close2d


def kress_weights(n: int) -> np.ndarray:
    """``R_j`` for node offsets ``j = 0..n-1``: exact integration of ``ln(4 sin^2(s/2)) f``."""
    s = 2 * np.pi * np.arange(n) / n
    m = np.arange(1, n // 2)
    r = -(4 * np.pi / n) * (np.cos(np.outer(s, m)) / m).sum(axis=1)
    return r - (4 * np.pi / n**2) * np.cos(n // 2 * s)


def columns(
    b: Boundary, sign: float, x: np.ndarray, self_idx: np.ndarray, log_scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """Columns of S and K for sources on curve ``b`` and targets ``x (m, 2)``.

    ``sign`` = +1 (outer) or -1 (hole) orients the domain normal; ``self_idx[i]`` is the node
    index of target i on ``b`` or -1.
    """
    n = b.size
    nu = sign * b.normals
    g, dl = _kernels.point_matrices(x, b.nodes, nu, log_scale)
    s_mat = g * b.weights
    k_mat = dl * b.weights
    rows = np.nonzero(self_idx >= 0)[0]
    if rows.size:
        i = self_idx[rows]
        offsets = (np.arange(n)[None, :] - i[:, None]) % n
        t_diff = 2 * np.pi * offsets / n
        with np.errstate(divide="ignore", invalid="ignore"):
            log_sin = np.log(4 * np.sin(t_diff / 2) ** 2)
            smooth = g[rows] + log_sin / (4 * np.pi)
        smooth[np.arange(rows.size), i] = -(np.log(b.speed[i]) - np.log(log_scale)) / (2 * np.pi)
        r = kress_weights(n)[offsets]
        s_mat[rows] = (-r / (4 * np.pi) + 2 * np.pi / n * smooth) * b.speed
        diag = np.einsum("ij,ij->i", nu[i], b.accel[i]) / (4 * np.pi * b.speed[i] ** 2)
        k_mat[rows, i] = diag * b.weights[i]
    return s_mat, k_mat


def evaluate(
    b: Boundary,
    sign: float,
    x: np.ndarray,
    flux: np.ndarray,
    value: np.ndarray,
    log_scale: float,
    gradient: bool,
    is_outer: bool,
    origin: np.ndarray,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Contribution of curve ``b`` to [15] (and [16]) at interior targets ``x (m, 2)``."""
    dist, nearest = cKDTree(b.nodes).query(x)
    near = dist < NEAR_FACTOR * b.h
    val = np.zeros(x.shape[0])
    grad = np.zeros(x.shape) if gradient else None
    far = ~near
    if np.any(far):
        args = (x[far] - origin, b.nodes - origin, sign * b.normals,
                b.weights * flux, b.weights * value, log_scale)  # fmt: skip
        fast = _fareval.point_sums_2d(*args)
        v, g = _kernels.point_sums(*args, gradient) if fast is None else fast
        val[far] = v
        if grad is not None and g is not None:
            grad[far] = g
    if not np.any(near):
        return val, grad
    idx = np.nonzero(near)[0]
    v, g = _close.close_sums(
        b, sign, x[idx], nearest[idx], flux, value, log_scale, gradient, is_outer
    )
    val[idx] = v
    if grad is not None and g is not None:
        grad[idx] = g
    return val, grad
