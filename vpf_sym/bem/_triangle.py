"""Closed-form potentials of constant densities on flat triangles (3-D).

For a triangle T (vertices y_1..y_3 counter-clockwise about the unit normal n) and a point x:

.. math::
    I = \\int_T \\frac{dS}{|x-y|} = \\sum_i d_i f_i - z\\,\\Omega,\\qquad
    \\Omega = \\int_T \\frac{n^T(x-y)}{|x-y|^3}dS
    = 2\\operatorname{atan2}\\big(\\det[P_1,P_2,P_3],\\
    p_1p_2p_3 + (P_1^TP_2)p_3 + (P_1^TP_3)p_2 + (P_2^TP_3)p_1\\big),

with ``P_k = x - y_k``, ``p_k = |P_k|``, ``z = n^T(x - y_1)``, ``d_i`` the in-plane distance from
the projection of x to edge i (positive inside), ``f_i = ln((p_i + p_{i+1} + l_i)/(p_i + p_{i+1} -
l_i))`` (Van Oosterom & Strackee 1983; Wilton et al. 1984). Gradients:
``grad I = -sum_i m_i f_i - n Omega`` (``m_i`` outward edge normals) and
``grad Omega = -sum_i (P_i x P_{i+1})(p_i + p_{i+1}) / (p_i p_{i+1} (p_i p_{i+1} + P_i.P_{i+1}))``
(the Biot-Savart field of the triangle's edge loop).
"""

from __future__ import annotations

import numpy as np


def triangle_terms(x: np.ndarray, tri: np.ndarray, normal: np.ndarray, gradient: bool):
    """``I, Omega`` of shape ``(k,)`` for pairs ``x (k, 3)``, ``tri (k, 3, 3)``, ``normal (k, 3)``.

    With ``gradient``, also ``grad I, grad Omega`` of shape ``(k, 3)``. Points in the plane of the
    triangle and inside it give the principal value ``Omega = 0``.
    """
    p = x[:, None, :] - tri  # (k, 3, 3): P_k = x - y_k
    pn = np.linalg.norm(p, axis=2)
    q = np.roll(p, -1, axis=1)  # P_{i+1}
    qn = np.roll(pn, -1, axis=1)
    edge = np.roll(tri, -1, axis=1) - tri
    ln = np.linalg.norm(edge, axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.log((pn + qn + ln) / np.maximum(pn + qn - ln, 1e-300 * (pn + qn + ln)))
    m_out = np.cross(edge / ln[..., None], normal[:, None, :])
    d = np.einsum("kij,kij->ki", -p, m_out)  # (y_i - x) . m_i
    det = np.einsum("ki,ki->k", p[:, 0], np.cross(p[:, 1], p[:, 2]))
    dots = np.einsum("kij,kij->ki", p, q)  # P_i . P_{i+1}
    den = pn[:, 0] * pn[:, 1] * pn[:, 2] + (
        dots[:, 0] * pn[:, 2] + dots[:, 1] * pn[:, 0] + dots[:, 2] * pn[:, 1]
    )
    z = np.einsum("ki,ki->k", p[:, 0], normal)
    in_plane = np.abs(z) <= 1e-12 * ln.max(axis=1)
    omega = np.where(in_plane, 0.0, 2 * np.arctan2(det, den))
    f = np.where(np.isfinite(f), f, 0.0)
    i_single = np.sum(d * f, axis=1) - z * omega
    if not gradient:
        return i_single, omega, None, None
    g_single = -np.einsum("ki,kij->kj", f, m_out) - omega[:, None] * normal
    pq = pn * qn
    with np.errstate(divide="ignore", invalid="ignore"):
        coef = (pn + qn) / (pq * (pq + dots))
    coef = np.where(np.isfinite(coef), coef, 0.0)
    g_omega = -np.einsum("ki,kij->kj", coef, np.cross(p, q))
    return i_single, omega, g_single, g_omega
