"""Face-seam blend of the 3-D band tables (private; issue #4, the 3-D form of the N-D one in
:mod:`~vpf_sym.control._orthant_chart`).

Both 3-D charts give a band point the face of its largest component ``|v_k|`` of a
chart-independent vector ``v``: ``w = x - clip(x, lo, hi)`` (box), ``z = (x - c) / s``
(ellipsoid rays). Neighbouring faces meet at the seams ``|v_k| = |v_l|`` and share their
edge nodes, so ``V1n`` is continuous there but its gradient, hence ``Q_n``, jumps.

The blend: with ``r = |v|`` and ``sigma_kl = (|v_k| - |v_l|) / r`` (the same for every face,
antisymmetric), ``S(sigma) = smoothstep(1/2 + sigma / (2 W))`` (``S(sigma) + S(-sigma) = 1``;
``W`` = ``FACE`` for boxes, ``FACE_RAY`` for ellipsoids), each normal axis ``k`` gets
``a_k = prod_{l != k} S(sigma_kl)`` normalised to sum 1: 1/2 on a seam of two faces, 1/3
where three meet, and outside the layers ``|sigma| < W`` exactly 1 on the chosen face and 0
elsewhere (there the gradient is the one-face one bit for bit). In a layer
``grad V1n = sum_k a_k grad_k``, ``grad_k`` the face-``k`` gradient with that face's chart
continued past its seam (``atan2(w_j, |w_k|)`` and ``z_j / |z_k|`` are smooth there), its
stencils forced onto the piece of the clipped coordinate (the end cubic of its own table
continued) and, for boxes, its own piece-break blend (:mod:`_band_seams`). The charts are
exact normal / ray coordinates on both sides of a seam, so no normal correction is needed:
every ``grad_k`` is ``F_s e_n`` plus tangential terms that vanish on the end levels, where
the tables are constant, so ``Q_n = e_n`` on Gamma and Gamma_delta stays exact (Hopf).
Values ``V1n``, ``V2n`` stay the chosen face's: continuous already (shared edge nodes), and
blending them would add table lookups and move the values the build checks for no gain in
``Q_n``.
"""

from __future__ import annotations

import math

import numpy as np

from vpf_sym.control._band_chart import BoxChart, piece1, pieces, stencil1, stencils
from vpf_sym.control._band_seams import interp1, interp_st, piece_grad, piece_grad1

FACE = 0.1  # box charts: half-width of the face-seam layer in sigma = (|v_k| - |v_l|) / |v|;
# 0: no blend (every path, bit for bit the one-face gradient). Measured (_spatial docstring):
# Q_n against the direct BEM in the layer, median 0.26 -> 0.12 deg at edges, 0.34 -> 0.12 at
# corners (0.05: 0.31 -> 0.17, 0.54 -> 0.29; 0.2 improves only 56-68 % of the points).
FACE_RAY = 0.02  # the same for ray charts (ellipsoids): medians 0.032 -> 0.029 (edges), 0.025
# -> 0.023 deg (corners); 0.05 leaves the corners' median unchanged, 0.1 makes it worse.


def width(ch) -> float:
    """Half-width of the face-seam layer of chart ``ch`` (FACE or FACE_RAY)."""
    return FACE if isinstance(ch, BoxChart) else FACE_RAY


def _smooth(t: float) -> float:
    t = min(max(t, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def seam_vector1(ch, x: list[float]) -> list[float]:
    """The chart-independent vector ``v`` (3 list) whose largest ``|v_k|`` picks the face."""
    if isinstance(ch, BoxChart):
        lo, hi = ch.lo_list
        return [x[t] - min(max(x[t], lo[t]), hi[t]) for t in range(3)]
    c, s = ch.lists
    return [(x[t] - c[t]) / s[t] for t in range(3)]


def face_weights1(v: list[float], wd: float) -> list[float] | None:
    """Weights ``a_k`` (3 list, sum 1) of the three normal axes at ``v`` for the layer
    half-width ``wd``; None outside all face-seam layers (one face, weight 1)."""
    if wd <= 0:
        return None
    r = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    if r <= 0:
        return None
    av = [abs(c) for c in v]
    srt = sorted(av)
    if srt[2] - srt[1] >= wd * r:
        return None
    a = []
    for k in range(3):
        p = 1.0
        for m in range(3):
            if m != k:
                p *= _smooth(0.5 + 0.5 * (av[k] - av[m]) / (wd * r))
        a.append(p)
    tot = a[0] + a[1] + a[2]
    return [c / tot for c in a]


def face_grad1(fld, xl: list[float], q: float, e: list, s: float, ds_dq: float, face: int,
               grad: list) -> list:
    """Face-blended ``grad V1n`` (3 list) of one point; ``grad`` (the chosen face's, piece
    blended) unchanged outside the face-seam layers.

    Args:
        fld: the :class:`~vpf_sym.control._spatial.SpatialBandField`; ``xl`` the point (3
            list), ``q`` its ``q_n``, ``e`` its ``e_n``; ``s``, ``ds_dq`` the level coordinate.
        face: the chosen face (0..5); ``grad``: its gradient (3 list).
    """
    ch = fld.chart
    a = face_weights1(seam_vector1(ch, xl), width(ch))
    if a is None:
        return grad
    out = [0.0, 0.0, 0.0]
    for k in range(3):
        if a[k] == 0.0:
            continue
        g = grad if k == face // 2 else _one_face1(fld, xl, q, e, s, ds_dq, k)
        out = [out[c] + a[k] * g[c] for c in range(3)]
    return out


def _one_face1(fld, xl: list[float], q: float, e: list, s: float, ds_dq: float,
               k: int) -> list:
    """``grad V1n`` (3 list) on the face of normal axis ``k``, its chart continued."""
    ch, axes = fld.chart, fld.axes
    if isinstance(ch, BoxChart):
        dist, _, face, ua, ub, ga, gb = ch.coords1(xl, k)
    else:  # the ray chart alone (no second nearest-point solve)
        face, ua, ub, ga, gb = ch.rays1(xl, k)
    aa, ab = axes[(k + 1) % 3], axes[(k + 2) % 3]
    sa = stencil1(aa, ua, piece1(aa, ua))
    sb = stencil1(ab, ub, piece1(ab, ub))
    der = interp1(fld.F1, face, sa, sb, s)
    _, da, db, ds = der
    kk = ds * ds_dq
    grad = [kk * e[t] + da * ga[t] + db * gb[t] for t in range(3)]
    if isinstance(ch, BoxChart):
        lo, hi = ch.lo_list
        blended = piece_grad1(fld.F1, axes, ch.L, lo, hi, xl, dist, e, face, (ua, ub),
                              (sa, sb), (ga, gb), s, ds_dq, der)
        if blended is not None:
            grad = blended
    return grad


def face_weights(v: np.ndarray, wd: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`face_weights1` for ``v`` (m, 3): rows in a layer (r,) and their weights (r, 3)."""
    if wd <= 0 or len(v) == 0:
        return np.zeros(0, dtype=int), np.zeros((0, 3))
    av = np.abs(v)
    r = np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2 + v[:, 2] ** 2)
    srt = np.sort(av, axis=1)
    rows = np.flatnonzero((r > 0) & (srt[:, 2] - srt[:, 1] < wd * r))
    av, r = av[rows], r[rows]
    a = np.ones((len(rows), 3))
    for k in range(3):
        for m in range(3):
            if m != k:
                t = np.clip(0.5 + 0.5 * (av[:, k] - av[:, m]) / (wd * r), 0.0, 1.0)
                a[:, k] *= t * t * (3.0 - 2.0 * t)
    return rows, a / (a[:, 0] + a[:, 1] + a[:, 2])[:, None]


def face_grad(fld, x: np.ndarray, q: np.ndarray, e: np.ndarray, s: np.ndarray,
              ds_dq: np.ndarray, face: np.ndarray, grad: np.ndarray) -> np.ndarray:
    """:func:`face_grad1` for points ``x`` (m, 3): ``grad`` (m, 3) with its rows in face-seam
    layers replaced by the blend (same arithmetic)."""
    ch = fld.chart
    if isinstance(ch, BoxChart):
        v = x - np.clip(x, ch.lo, ch.hi)
    else:
        v = (x - ch.c) / ch.s
    rows, a = face_weights(v, width(ch))
    if len(rows) == 0:
        return grad
    out = np.zeros((len(rows), 3))
    mine = face[rows] // 2
    for k in range(3):
        on = np.flatnonzero(a[:, k] != 0.0)
        if len(on) == 0:
            continue
        g = grad[rows[on]].copy()
        other = on[mine[on] != k]
        if len(other):
            pos = np.searchsorted(on, other)
            g[pos] = _one_face(fld, x[rows[other]], q[rows[other]], e[rows[other]],
                               s[rows[other]], ds_dq[rows[other]], k)
        out[on] = out[on] + a[on, k][:, None] * g
    res = grad.copy()
    res[rows] = out
    return res


def _one_face(fld, x, q, e, s, ds_dq, k: int) -> np.ndarray:
    """:func:`_one_face1` for points ``x`` (m, 3) on the face of normal axis ``k``."""
    ch, axes = fld.chart, fld.axes
    face, u, gu = ch.coords(x, q, np.full(len(x), k))
    sts = []
    for t in (0, 1):
        ax = np.full(len(x), (k + 1 + t) % 3)
        sts.append(stencils(axes, ax, u[:, t], pieces(axes, ax, u[:, t])))
    der = interp_st(fld.F1, face, sts[0], sts[1], s)
    _, da, db, ds = der
    grad = (ds * ds_dq)[:, None] * e + da[:, None] * gu[:, 0] + db[:, None] * gu[:, 1]
    if isinstance(ch, BoxChart):
        grad = piece_grad(fld.F1, axes, ch.L, ch.lo, ch.hi, x, e, face, u, gu, tuple(sts), s, ds_dq,
                          der, grad)
    return grad
