"""The pointwise BPPC gain ``alpha1'(q, dq)`` and the normal rest level of a gain policy (private).

MATH.md §4, *pointwise alternative*: instead of the uniform [8a] constant, cancel the actual
inward pull at the current state,

.. math::

    \\alpha_1'(q,\\dot q) = \\min\\Big(\\bar\\alpha_1,
        \\frac{(-\\phi_n)_+}{m_Q} + \\varepsilon\\Big),
    \\qquad \\phi_n = e_n^\\top f_x + v^\\top \\nabla^2 q_n\\, v + e_n^\\top \\Lambda^{-1} F_t,
    \\quad m_Q = e_n^\\top \\Lambda^{-1} Q_n \\qquad [7]

(``F_t``: the LAC force at the same point, ``Q_n``: the PPC direction actually applied). In
``A_delta_d`` (``V2n = 1``) ``phi_n + alpha1' m_Q >= eps m_Q > 0`` whenever the cap
``alpha1_bar`` does not bind, which is (13a) pointwise; the certifier proves the cap never
binds on the declared set (``alpha1_bar >= sup (-phi_n)_+ / inf m``, the [8a] number). At rest
in the ramp zone the normal balance ``phi_n + alpha1' V2n m = 0`` then sits at
``V2n* = (-phi_n)/((-phi_n) + eps m)``, next to ``Gamma_delta_d`` where ``V2t`` is large (the
uniform [8a] gain puts it at ``V2n* = -phi_n / (alpha1_bar m)``, near ``Gamma_delta``, where
the LAC has no authority: MATH.md §6, "the uniform [8a] instead pushes the motion to the outer
edge of the band").

A gains dict selects the pointwise law by carrying :data:`EPS_KEY` (``eps``, >= 0); its
``alpha1`` is then the cap.
"""

from __future__ import annotations

import numpy as np

EPS_KEY = "alpha1_eps"  # gains entry: eps of the pointwise law (absent: uniform alpha1')


def is_pointwise(gains: dict) -> bool:
    """The gains select the pointwise ``alpha1'`` law."""
    return gains.get(EPS_KEY) is not None


def pointwise_alpha1(e_n: np.ndarray, Qn: np.ndarray, hess: np.ndarray, f_x: np.ndarray,
                     lam_inv: np.ndarray, v: np.ndarray, F_t: np.ndarray | None, eps: float,
                     cap: float) -> float:
    """``alpha1' = min(cap, (-phi_n)_+ / m_Q + eps)`` at one state (module docstring, [7]).

    Args:
        e_n: (dim,) unit normal ``grad q_n``; Qn: (dim,) PPC direction; hess: (dim, dim)
            ``grad^2 q_n``.
        f_x: (dim,) field acceleration without steering ``J D^-1 (u_g - c - g) + Jdot dq``
            [field units/s^2]; lam_inv: (dim, dim) ``Lambda^-1 = J D^-1 J^T``.
        v: (dim,) field velocity; F_t: (dim,) LAC force at the point, or None.
        eps: floor of the law [1/s^2 per unit force]; cap: ``alpha1_bar``.

    Returns:
        ``alpha1'`` [field force units]; the cap when ``m_Q <= 0`` (degenerate direction).
    """
    li_e = lam_inv @ e_n
    phi = float(e_n @ f_x + v @ hess @ v)
    if F_t is not None:
        phi += float(li_e @ F_t)
    m_q = float(li_e @ Qn)
    if not m_q > 0:
        return float(cap)
    return float(min(cap, max(-phi, 0.0) / m_q + eps))


def normal_hessian(region, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``e_n`` (dim,) and ``grad^2 q_n`` (dim, dim) of ``region`` at one point ``x`` (dim,)
    outside it: closed forms for boxes and balls (the control loop's hot path), else the
    region's own ``normal`` / ``hessian``."""
    lo, hi = getattr(region, "lower", None), getattr(region, "upper", None)
    if lo is not None and hi is not None:
        d = x - np.clip(x, lo, hi)
        r = float(np.sqrt(d @ d))
        if r > 0:
            e = d / r
            return e, (np.diag((d != 0).astype(float)) - np.outer(e, e)) / r
    elif hasattr(region, "radius") and hasattr(region, "center") \
            and not hasattr(region, "semi_axes"):
        d = x - np.asarray(region.center, dtype=float)
        r = float(np.sqrt(d @ d))
        if r > 0:
            e = d / r
            return e, (np.eye(len(x)) - np.outer(e, e)) / r
    return region.normal(x[None])[0], region.hessian(x[None])[0]


def rest_v2n(phi0: float, m: float, alpha1: float, eps: float | None) -> float:
    """``V2n`` at the normal rest level over a point with rest drift ``phi0 = e_n^T f_x(q, 0)
    < 0`` and ``m = e_n^T Lambda^-1 e_n`` (MATH.md §6: ``phi0 + alpha1'(q, 0) V2n m = 0``).

    Uniform law (``eps`` None): ``min(1, -phi0 / (alpha1 m))``. Pointwise law:
    ``-phi0 / min(alpha1 m, -phi0 + eps m)`` (clipped to 1). ``phi0``, ``m`` are those of the
    foot of the normal ray (the level moves them little: the rest level is computed once).
    """
    if eps is None:
        return float(min(1.0, -phi0 / (alpha1 * m)))
    return float(min(1.0, -phi0 / min(alpha1 * m, -phi0 + eps * m)))
