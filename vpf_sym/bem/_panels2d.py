"""Flat 2-D panels with piecewise-constant densities: every integral in closed form.

For a segment from ``a`` to ``b`` (length h, tangent t, normal n = t rotated clockwise) and a
target x with local coordinates ``u = (x-a).t``, ``v = (x-a).n``:

.. math::
    \\int \\ln r = F(u) - F(u-h),\\quad
    F(s) = \\tfrac12\\big[s\\ln(s^2+v^2) - 2s + 2v\\arctan(s/v)\\big],

    \\int \\frac{n^T(x-y)}{r^2} = \\theta = \\operatorname{atan2}\\big(vh,\\ u(u-h)+v^2\\big),

    \\int \\frac{x-y}{r^2} = \\tfrac12\\ln\\frac{r_a^2}{r_b^2}\\,t + \\theta\\, n,\\qquad
    \\nabla_x\\theta = \\Big(\\frac{v}{r_a^2}-\\frac{v}{r_b^2}\\Big)t
    + \\Big(\\frac{u-h}{r_b^2}-\\frac{u}{r_a^2}\\Big)n.

Exact integration makes evaluation accurate arbitrarily close to the boundary (for the discrete
densities) and keeps corners harmless: collocation is at panel midpoints only.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from vpf_sym.bem import _fareval, _kernels
from vpf_sym.bem.boundary import Boundary

NEAR_FACTOR = 4.0  # closed forms for targets within this many (largest) panel lengths
FAR_GAUSS = 3  # Gauss-Legendre points per panel beyond (error ~ (1/8)^6 / 6! relative)
_GX, _GW = np.polynomial.legendre.leggauss(FAR_GAUSS)
_GX, _GW = (_GX + 1) / 2, _GW / 2


def _f(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    r2 = s * s + v * v
    with np.errstate(divide="ignore", invalid="ignore"):
        slog = np.where(r2 > 0, s * np.log(np.where(r2 > 0, r2, 1.0)), 0.0)
        vat = np.where(v != 0, v * np.arctan(s / np.where(v != 0, v, 1.0)), 0.0)
    return 0.5 * slog - s + vat


def _terms(dx: np.ndarray, h, t, nrm, gradient: bool):
    """Closed forms for separations ``dx = x - a`` of shape ``(..., 2)`` (h, t, nrm broadcast)."""
    u = np.sum(dx * t, axis=-1)
    v = np.sum(dx * nrm, axis=-1)
    i_log = _f(u, v) - _f(u - h, v)
    theta = np.arctan2(v * h, u * (u - h) + v * v)
    if not gradient:
        return i_log, theta, None, None
    ra2, rb2 = u * u + v * v, (u - h) ** 2 + v * v
    with np.errstate(divide="ignore", invalid="ignore"):
        lr = 0.5 * np.log(ra2 / rb2)
        du = v / ra2 - v / rb2
        dv = (u - h) / rb2 - u / ra2
    g_log = lr[..., None] * t + theta[..., None] * nrm
    g_theta = du[..., None] * t + dv[..., None] * nrm
    return i_log, theta, g_log, g_theta


def _frames(b: Boundary):
    a = b.vertices[b.elements[:, 0]]
    t = (b.vertices[b.elements[:, 1]] - a) / b.weights[:, None]
    return a, t


def segment_terms(x: np.ndarray, b: Boundary, gradient: bool):
    """``(I_log, theta, G_log, G_theta)`` for targets ``x (m, 2)`` and all panels of ``b``.

    ``I_log, theta``: ``(m, n)``; the gradients ``(m, n, 2)`` or None.
    """
    a, t = _frames(b)
    return _terms(x[:, None, :] - a[None], b.weights, t, b.normals, gradient)


def columns(
    b: Boundary, sign: float, x: np.ndarray, self_idx: np.ndarray, log_scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """Columns of S and K (sources: panels of ``b``; ``sign`` -1 on holes)."""
    i_log, theta, _, _ = segment_terms(x, b, False)
    s_mat = -(i_log - b.weights * np.log(log_scale)) / (2 * np.pi)
    k_mat = sign * theta / (2 * np.pi)
    rows = np.nonzero(self_idx >= 0)[0]
    k_mat[rows, self_idx[rows]] = 0.0  # flat panel: nu . (x - y) = 0 on it
    return s_mat, k_mat


def evaluate(
    b: Boundary,
    sign: float,
    x: np.ndarray,
    flux: np.ndarray,
    value: np.ndarray,
    log_scale: float,
    gradient: bool,
    origin: np.ndarray,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Contribution of the panels of ``b`` to [15] (and [16]) at targets ``x (m, 2)``.

    Far from a panel (beyond ``NEAR_FACTOR`` panel lengths) its integral uses ``FAR_GAUSS``
    Gauss points (relative error ~ (1/8)^6 / 6! there); nearer, the closed forms above.
    """
    fast = _fareval.panel_sums_2d(
        b, sign, x, flux, value, log_scale, origin, NEAR_FACTOR * b.h, (_GX, _GW)
    )
    if fast is not None:  # compiled kernels: the same sums fused per target
        return fast[0], (fast[1] if gradient else None)
    a, t = _frames(b)
    nu = sign * b.normals
    gy = a[:, None, :] + (b.weights[:, None] * _GX)[:, :, None] * t[:, None, :]
    gw = b.weights[:, None] * _GW
    val, grad = _kernels.point_sums(
        x - origin, gy.reshape(-1, 2) - origin, np.repeat(nu, FAR_GAUSS, 0),
        (gw * flux[:, None]).ravel(), (gw * value[:, None]).ravel(), log_scale, gradient,
    )  # fmt: skip
    lists = cKDTree(b.nodes).query_ball_point(x, r=NEAR_FACTOR * b.h)
    counts = np.fromiter((len(v) for v in lists), dtype=int, count=len(lists))
    if counts.sum() == 0:
        return val, grad
    rows = np.repeat(np.arange(len(x)), counts)
    cols = np.fromiter((j for v in lists for j in v), dtype=int, count=int(counts.sum()))
    i_log, theta, g_log, g_theta = _terms(
        x[rows] - a[cols], b.weights[cols], t[cols], b.normals[cols], gradient
    )
    exact = (-(i_log - b.weights[cols] * np.log(log_scale)) * flux[cols]
             - sign * theta * value[cols]) / (2 * np.pi)  # fmt: skip
    d = x[rows, None, :] - gy[cols]
    r2 = np.sum(d * d, axis=2)
    nd = np.sum(d * nu[cols, None, :], axis=2)
    phi = -(np.log(r2) - 2 * np.log(log_scale)) / (4 * np.pi)
    dl = nd / (2 * np.pi * r2)
    w = gw[cols]
    approx = np.sum(w * (phi * flux[cols, None] - dl * value[cols, None]), axis=1)
    np.add.at(val, rows, exact - approx)
    if grad is not None and g_log is not None and g_theta is not None:
        g_exact = (-g_log * flux[cols, None] - sign * g_theta * value[cols, None]) / (2 * np.pi)
        inv = 1 / (2 * np.pi * r2)
        wf, wv = w * flux[cols, None], w * value[cols, None]
        g_approx = -np.einsum("kq,kqi->ki", wf * inv, d)
        g_approx -= np.einsum("kq,ki->ki", wv * inv, nu[cols])
        g_approx += np.einsum("kq,kqi->ki", 2 * wv * dl / r2, d)
        np.add.at(grad, rows, g_exact - g_approx)
    return val, grad
