"""Fundamental solution of the Laplacian in N dimensions and its derivatives (MATH.md §8).

All kernels take separation vectors ``d = x - y`` of shape ``(..., N)``.

.. math::
    \\Phi(r) = -\\tfrac{1}{2\\pi}\\ln r \\ (N=2), \\qquad
    \\Phi(r) = \\frac{r^{2-N}}{(N-2)|S^{N-1}|} \\ (N\\ge 3), \\qquad -\\Delta\\Phi = \\delta_0,

and :math:`\\Phi'(r) = -1/(|S^{N-1}| r^{N-1})` for every N.
"""

from __future__ import annotations

import math

import numpy as np

from vpf_sym.exceptions import InputError

__all__ = [
    "MAX_DIM",
    "MIN_DIM",
    "double_layer",
    "double_layer_gradient",
    "fundamental",
    "fundamental_gradient",
    "sphere_area",
]

MIN_DIM = 2
MAX_DIM = 8


def _check_dim(dim: int) -> int:
    if not (isinstance(dim, int | np.integer) and MIN_DIM <= dim <= MAX_DIM):
        raise InputError(f"dimension must be an integer in [{MIN_DIM}, {MAX_DIM}], got {dim!r}")
    return int(dim)


def sphere_area(dim: int) -> float:
    """Area :math:`|S^{N-1}| = 2\\pi^{N/2}/\\Gamma(N/2)` of the unit sphere in R^N."""
    dim = _check_dim(dim)
    return 2.0 * math.pi ** (dim / 2) / math.gamma(dim / 2)


def fundamental(d: np.ndarray, dim: int | None = None) -> np.ndarray:
    """Fundamental solution :math:`\\Phi(|d|)`, shape ``d.shape[:-1]`` (infinite at d = 0)."""
    d = np.asarray(d, dtype=float)
    n = _check_dim(d.shape[-1] if dim is None else dim)
    r2 = np.einsum("...i,...i->...", d, d)
    with np.errstate(divide="ignore"):
        if n == 2:
            return -np.log(r2) / (4.0 * np.pi)
        return r2 ** ((2 - n) / 2) / ((n - 2) * sphere_area(n))


def fundamental_gradient(d: np.ndarray) -> np.ndarray:
    """Gradient in x of :math:`\\Phi(|x-y|)`: :math:`-d/(|S^{N-1}| r^N)`, shape ``d.shape``."""
    d = np.asarray(d, dtype=float)
    n = _check_dim(d.shape[-1])
    r2 = np.einsum("...i,...i->...", d, d)
    with np.errstate(divide="ignore"):
        return -d * (r2 ** (-n / 2) / sphere_area(n))[..., None]


def double_layer(d: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Normal derivative in y, :math:`\\partial_{\\nu_y}\\Phi = \\nu_y^T d/(|S^{N-1}| r^N)` [15].

    Args:
        d: separations ``x - y``, shape ``(..., N)``.
        normal: unit normals ``nu_y`` at y, broadcastable to ``d``.
    """
    d = np.asarray(d, dtype=float)
    n = _check_dim(d.shape[-1])
    r2 = np.einsum("...i,...i->...", d, d)
    nd = np.einsum("...i,...i->...", np.broadcast_to(normal, d.shape), d)
    with np.errstate(divide="ignore", invalid="ignore"):
        return nd * r2 ** (-n / 2) / sphere_area(n)


def double_layer_gradient(d: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Gradient in x of the double-layer kernel.

    .. math:: \\nabla_x \\partial_{\\nu_y}\\Phi = (\\nu - N\\,\\nu^T d\\, d/r^2)/(|S^{N-1}|r^N)


    This is the kernel of the second term of [16] (with the sign of [15] applied by the caller).
    """
    d = np.asarray(d, dtype=float)
    n = _check_dim(d.shape[-1])
    nu = np.broadcast_to(normal, d.shape)
    r2 = np.einsum("...i,...i->...", d, d)
    nd = np.einsum("...i,...i->...", nu, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = r2 ** (-n / 2) / sphere_area(n)
        return (nu - (n * nd / r2)[..., None] * d) * inv[..., None]
