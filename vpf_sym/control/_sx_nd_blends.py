"""SX blend weights of the N-D orthant twin (private).

The CasADi twins of :mod:`~vpf_sym.control._orthant_blends` that
:mod:`~vpf_sym.control._sx_spatial_nd` uses (issue #4; ``Q_n`` of MATH.md [13]): the face
weight of the face-seam blend (:func:`_blend`), the centre-plane fold weight (:func:`_fold`),
the piece-break arc weights (:func:`piece_weights`) and a box axis's stencil on the piece it is
not on (:func:`_other_piece`). The layer widths are read when the twin is built.
"""

from __future__ import annotations

import casadi as ca

from vpf_sym.control._orthant_blends import BLEND, FOLD, PIECE
from vpf_sym.control._sx_fields import _weights1, clip


def _blend(wk, wmax):
    """SX :func:`~vpf_sym.control._orthant_blends.blend_weight1`."""
    t = clip((wk / ca.fmax(wmax, 1e-300) - (1.0 - BLEND)) / BLEND, 0.0, 1.0)
    return ca.if_else(wk > 0, t * t * (3.0 - 2.0 * t), 0.0)


def _fold(u, b: list, cl: list):
    """SX :func:`~vpf_sym.control._orthant_blends.fold_weight1` on an axis with breaks ``b``
    and cells ``cl``."""
    tf = clip((u - b[0]) / (FOLD * (b[1] - b[0]) / cl[0]), 0.0, 1.0)
    return tf * tf * (3.0 - 2.0 * tf)


def piece_weights(z: list, hi: list, w: list) -> list:
    """SX :func:`~vpf_sym.control._orthant_blends.piece_weights` of one point (N list)."""
    ss = w[0] * w[0]
    for t in range(1, len(w)):
        ss = ss + w[t] * w[t]
    r = ca.sqrt(ss)
    rs = ca.if_else(r > 0, PIECE * r, 1.0)
    out = []
    for t in range(len(w)):
        d = z[t] - hi[t]
        tt = clip(0.5 + 0.5 * d / rs, 0.0, 1.0)
        out.append(ca.if_else(r > 0, tt * tt * (3.0 - 2.0 * tt), ca.if_else(d >= 0, 1.0, 0.0)))
    return out


def _other_piece(b: list, cl: list, z, hi: float, wi, L: float):
    """Slot stencil (first node, weights, d/du weights) of a box axis on the piece it is not
    on (``z >= hi``: flat, ``u = z``; else arc, ``u = hi + L atan2(z - hi, w_i)``), that
    piece's end cubic continued past the break (``_orthant_chart.slot_stencil1`` forced)."""
    arc = z >= hi
    h0, h1 = (b[1] - b[0]) / cl[0], (b[2] - b[1]) / cl[1]
    loc0 = (ca.fmax(z, b[0]) - b[0]) / h0
    loc1 = (ca.fmin(hi + L * ca.atan2(z - hi, wi), b[2]) - b[1]) / h1
    j00 = ca.fmin(ca.fmax(ca.floor(loc0) - 1, 0.0), cl[0] - 3.0)
    j01 = ca.fmin(ca.fmax(ca.floor(loc1) - 1, 0.0), cl[1] - 3.0)
    w0, dw0 = _weights1(loc0 - j00 - 1)
    w1, dw1 = _weights1(loc1 - j01 - 1)
    start = ca.if_else(arc, j00, j01 + cl[0])
    ws = [ca.if_else(arc, w0[r], w1[r]) for r in range(4)]
    dws = [ca.if_else(arc, dw0[r] / h0, dw1[r] / h1) for r in range(4)]
    return start, ws, dws
