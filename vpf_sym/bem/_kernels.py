"""Point-to-point kernel matrices and fast weighted sums of [15]-[16] (any dimension).

In 2-D the fundamental solution is used as ``Phi_L(r) = -ln(r / L) / (2 pi)`` with a length
``L`` larger than the domain: this only adds a multiple of ``int d_nu V = 0`` to [15]-[17], and it
keeps the 2-D single-layer operator invertible (its null space appears at log-capacity 1).
"""

from __future__ import annotations

import numpy as np

from vpf_sym.bem.green import sphere_area

CHUNK = 4_000_000  # entries of an (m x n) work block (~32 MB of float64)
COINCIDE = 1e-20  # squared distances below this (relative) mean "same point"


def phi_of_r2(r2: np.ndarray, dim: int, log_scale: float) -> np.ndarray:
    """Phi from squared distances (``log_scale`` = L, used in 2-D only)."""
    with np.errstate(divide="ignore"):
        if dim == 2:
            return -(np.log(r2) - 2 * np.log(log_scale)) / (4 * np.pi)
        return r2 ** ((2 - dim) / 2) / ((dim - 2) * sphere_area(dim))


def point_matrices(x: np.ndarray, y: np.ndarray, ny: np.ndarray, log_scale: float):
    """``Phi(x_i - y_j)`` and ``d_nu_y Phi(x_i - y_j)``, each ``(m, n)``.

    Squared distances by ``|x|^2 + |y|^2 - 2 x.y`` about the centroid of ``y`` (BLAS): relative
    error ~ eps (R/r)^2 for an object of size R, i.e. < 1e-12 for r > 1e-2 R; callers replace
    closer pairs by their own near-field rules.
    """
    dim = x.shape[1]
    c = y.mean(axis=0)
    xc, yc = x - c, y - c
    r2 = np.einsum("mi,mi->m", xc, xc)[:, None] + np.einsum("ni,ni->n", yc, yc) - 2 * xc @ yc.T
    np.maximum(r2, 1e-300, out=r2)
    nd = xc @ ny.T - np.einsum("ni,ni->n", yc, ny)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if dim == 2:
            return phi_of_r2(r2, dim, log_scale), nd / (2 * np.pi * r2)
        far, inv = _powers(r2, dim)
        area = sphere_area(dim)
        inv *= nd
        inv *= 1.0 / area
        far *= 1.0 / ((dim - 2) * area)
        return far, inv


def _powers(r2: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """``r^(2-N)`` and ``r^-N`` from ``r^2`` (N >= 3) by products, not the general power."""
    k = (dim - 2) // 2
    if dim % 2 == 0:
        far = 1.0 / r2
        base = far.copy() if k > 1 else far
    else:
        far = np.sqrt(r2)
        np.divide(1.0, far, out=far)  # 1/r
        base = far * far if k else far  # 1/r^2 when a power is still to come
    if dim % 2 == 0:
        for _ in range(k - 1):
            far *= base
    else:
        for _ in range(k):
            far *= base
    return far, far / r2


def point_sums(
    x: np.ndarray,
    y: np.ndarray,
    ny: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    log_scale: float,
    gradient: bool,
    skip_coincident: bool = False,
) -> tuple[np.ndarray, np.ndarray | None]:
    """``sum_j a_j Phi(x - y_j) - b_j d_nu Phi(x - y_j)`` and its x-gradient ([15], [16]).

    ``a`` = weight * flux, ``b`` = weight * value. Uses ``|x-y|^2 = |x|^2 + |y|^2 - 2 x.y`` (BLAS);
    callers centre coordinates and send only targets a few elements away from the sources, or
    set ``skip_coincident`` to drop sources that coincide with a target.
    """
    m, dim = x.shape
    area = sphere_area(dim)
    val = np.empty(m)
    grad = np.empty((m, dim)) if gradient else None
    yy = np.einsum("ni,ni->n", y, y)
    yn = np.einsum("ni,ni->n", y, ny)
    # right-hand sides stacked so each (m x n) kernel block is read by one BLAS product
    inv_rhs = np.column_stack([a, a[:, None] * y, b[:, None] * ny])  # (n, 1 + 2N)
    w_rhs = np.column_stack([b, b[:, None] * y])  # (n, 1 + N)
    step = max(1, CHUNK // max(1, y.shape[0]))
    for s in range(0, m, step):
        xc = x[s : s + step]
        r2 = xc @ (-2 * y.T)
        r2 += np.einsum("mi,mi->m", xc, xc)[:, None]
        r2 += yy
        hit = None
        if skip_coincident:
            hit = r2 <= COINCIDE * (yy.max() + 1.0)
            r2[hit] = 1.0
        else:
            np.maximum(r2, 1e-300, out=r2)
        if dim == 3:  # one sqrt and one division: phi = 1/(4 pi r), inv = phi / r^2
            phi = np.sqrt(r2)
            np.divide(1.0 / (4 * np.pi), phi, out=phi)
            inv = phi / r2
        elif dim == 2:
            inv = 1.0 / r2
            inv *= 1.0 / area  # 1 / (|S| r^N)
            phi = np.log(r2)
            phi -= 2 * np.log(log_scale)
            phi *= -1 / (4 * np.pi)
        else:
            phi, inv = _powers(r2, dim)
            inv *= 1.0 / area  # 1 / (|S| r^N)
            phi *= 1.0 / ((dim - 2) * area)  # r^(2-N) / ((N-2)|S|)
        if hit is not None:
            inv[hit] = 0.0
            phi[hit] = 0.0
        nd = xc @ ny.T
        nd -= yn  # nu_y . (x - y)
        dl = nd
        dl *= inv
        val[s : s + step] = phi @ a - dl @ b
        if grad is not None:
            # grad_x Phi = -(x - y) inv ;  grad_x d_nu Phi = (nu - N nd (x - y)/r^2) inv
            ia = inv @ inv_rhs  # [inv a, inv a y, inv b nu]
            dl *= dim
            dl /= r2
            wb = dl @ w_rhs  # [w b, w b y]
            g = ia[:, 1 : 1 + dim] - xc * ia[:, :1]
            g -= ia[:, 1 + dim :] - (xc * wb[:, :1] - wb[:, 1:])
            grad[s : s + step] = g
    return val, grad
