"""Exact box parametrisations of the sets a certificate ranges over.

Branch-and-bound works on boxes; a Euclidean ball given as a constraint ``|v|^2 <= R^2`` leaves
every box that straddles the sphere undecided, and the sup of a velocity-quadratic quantity sits
on the sphere. Parametrising the ball by boxes instead removes the constraint:

.. math::  v = \\rho\\, w / |w|,\\qquad \\rho \\in [0, R],\\quad w \\in \\partial[-1, 1]^N,

the cube surface being the union of its 2N faces (one coordinate fixed at +-1). Every ``v`` with
``|v| <= R`` is reached (``rho = |v|``, ``w = v / |v|_inf``), ``|w| >= 1`` on the faces so the map
is smooth, and functions increasing in ``rho`` collapse to the sphere by the monotonicity test.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from vpf_sym.exceptions import CertificationError

__all__ = ["BallParametrization", "ball_parametrization"]


@dataclass(frozen=True)
class BallParametrization:
    """``v(p) = rho w / |w|`` with ``p = (rho, w_1..w_N)``, over 2N root boxes.

    Attributes:
        p: the SX parameter vector (N + 1,).
        v: the SX point of the ball (N,) as a function of ``p``.
        lower, upper: root boxes (2N, N + 1): face k fixes ``w_{k//2} = -1`` (k even) or ``+1``.
        radius: R.
    """

    p: ca.SX
    v: ca.SX
    lower: np.ndarray
    upper: np.ndarray
    radius: float

    def point(self, p: np.ndarray) -> np.ndarray:
        """Numeric ``v`` at parameters (k, N + 1) -> (k, N)."""
        p = np.atleast_2d(p)
        w = p[:, 1:]
        return p[:, :1] * w / np.linalg.norm(w, axis=1, keepdims=True)


def ball_parametrization(dim: int, radius: float, name: str = "v") -> BallParametrization:
    """The ball ``|v| <= radius`` in R^dim as a union of 2 dim boxes (see the module docstring).

    Raises:
        CertificationError: ``dim < 1`` or a radius that is not finite and > 0 (the velocity set
            would be empty or unbounded).
    """
    if dim < 1:
        raise CertificationError(f"a ball needs dimension >= 1, got {dim}")
    if not (np.isfinite(radius) and radius > 0.0):
        raise CertificationError(
            f"the speed bound must be finite and > 0, got {radius}: an empty or unbounded "
            "velocity set cannot be certified"
        )
    p = ca.SX.sym(f"{name}_param", dim + 1)
    rho, w = p[0], p[1:]
    v = rho * w / ca.norm_2(w)
    lower = np.tile(np.r_[0.0, -np.ones(dim)], (2 * dim, 1))
    upper = np.tile(np.r_[radius, np.ones(dim)], (2 * dim, 1))
    for k in range(2 * dim):
        axis, s = k // 2, (-1.0 if k % 2 == 0 else 1.0)
        lower[k, 1 + axis] = upper[k, 1 + axis] = s
    return BallParametrization(p, v, lower, upper, float(radius))
