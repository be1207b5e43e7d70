"""Blend weights and level stencils of the N-D orthant chart's interpolant (private).

The partitions of unity that make ``Q_n`` of :mod:`~vpf_sym.control._orthant_chart`'s tensor
cubic continuous across its seams (``Q_n`` of MATH.md [13]; issue #4, sessions 5-7): face
weights (:func:`blend_weights`), piece-break weights and the pieces' continued charts
(:func:`piece_weights`, :func:`piece_variant1`, :func:`end_fade1`), centre-plane fold
weights (:func:`fold_weights`) and the level stencil with its blend at the switching levels
(:func:`level_start`, :func:`level_blend`, :func:`level_rows1`), with their layer widths
``BLEND``, ``PIECE``, ``PIECE_END``, ``LAM``, ``FOLD`` (the Python paths read them from this
module at call time, so patch them here; the numba kernel and the SX twin import them when
compiled). The contractions that use them are :func:`~._orthant_chart._interp` and
:func:`~._orthant_chart.face_grad`.

Face seams (issue #4). Two faces' tangential interpolants meet at ``w_i = w_j`` with equal
values (~1e-14) but different slopes along ``e_i - e_j`` (6-D box: ``Q_n`` jumps up to ~100
deg). The gradient is therefore a partition of unity over the faces,
``grad = sum_k a_k grad_k / sum_k a_k`` with ``a_k = smoothstep((w_k / w_max - (1 - BLEND))
/ BLEND)`` (:func:`blend_weights`; ``a_i = 1`` for the chosen face, 0 for ``w_k <= 0``) and
``grad_k`` face ``k``'s table gradient at the point (coordinates beyond face ``k``'s chart
clipped to its end by the stencils). It is symmetric in the faces tied at a seam, so
continuous there; where ``w_k / w_max <= 1 - BLEND`` for every ``k != i`` only face ``i``
enters and the gradient is the one-face one bit for bit. ``V1n`` and ``V2n`` values stay the
chosen face's (already continuous at the seams to ~1e-14: blending them would change the
values the build checks and the export compares for no gain). Measured (``bench_control.py
--seams``, 300 seam points each, 4-D box / ellipsoid, 5-D box, 6-D ur5 box): jumps median /
max 0.69 / 1.7, 0.04 / 0.28, 0.76 / 9.9, 4.5 / 99 deg before, <= 3.3e-6 deg after (the
benchmark's 1e-9 step); ``Q_n`` against a direct BEM evaluation where the blend moves it:
median 0.36 -> 0.25 deg (4-D box), 1.03 -> 0.93 (5-D), 7.7 -> 6.6 (6-D) (helper E's
prototype, which this equals to rounding). Cost: one more face evaluation per blended face
(compiled 6-D sample 33 us, 48 us with two faces, ~100 us with all six).

Piece breaks (issue #4, session 6). On a box chart tangent axis ``j`` has a flat piece
(``u_j = z_j``, ``z_j <= hi_j``) and an arc piece (``u_j = hi_j + L atan2(z_j - hi_j, w_i)``);
at ``z_j = hi_j`` the interpolant is C0 (both stencils give the break node's entry) but its
slope and the chart gradient change (``Q_n`` jumps, median / 90 % / max at 300 break points:
4-D box 0.58 / 2.9 / 5.7 deg, 5-D 0.56 / 3.2 / 8.8, 6-D ur5 box 2.5 / 13 / 64). In the layer
``|d_j| < PIECE |w|`` (``d_j = z_j - hi_j``; ``|w| = q_n + rho`` is the same for every face,
so the layers compose with the face blend) the arc weight ``a_j = smoothstep(1/2 + d_j /
(2 PIECE |w|))`` (:func:`piece_weights`; 1/2 at the break from either side) blends the two
pieces, each on its own chart continued past the break (flat: ``u = z_j``, ``grad u = e_j``;
arc: the atan2 form at ``d_j < 0`` too) with its stencil forced onto its piece (the piece's
end cubic continued; :func:`~._orthant_chart.slot_stencil1`,
``_orthant_chart._stencils(piece=...)``), one more contraction of the table per blended slot
(:func:`~._orthant_chart.face_grad`):

* slot ``t``'s term ``F_t grad u_t`` -> ``(1 - a) D_F e_j + a D_A grad u_A``;
* the level slope ``F_s`` gets ``sum_t b_t (F_s^other - F_s)`` (``b_t`` the weight of the
  piece the point is not on), the normal ``e_n`` of the level term ``sum_t b_t f(s)
  (e_other - e_n)``, ``e`` of a piece the normal of ``w`` with ``w_j`` set to 0 (flat) or
  ``d_j`` (arc), ``f(s) = smoothstep(min(s, 1 - s) / PIECE_END)`` (:func:`end_fade1`): 0 on
  both end levels, so ``Q_n = e_n`` on Gamma and Gamma_delta stays exact (Hopf).

Why the level terms: the level surfaces are flat on one side of the break and round on the
other, so the table along a level is only C1 there, and a piece continued with the true
normal is off by ~ ``d_j / |w|`` rad (an analytic field on the 4-D chart: 4 deg at ``d_j =
0.1 |w|``; blending only the tangential terms made ``Q_n`` worse than the one-piece one, 0.07
-> 0.25 deg median at PIECE 0.1); with its own normal and slope the continued piece is
right to second order. Every term uses the chosen pieces' value rows for the other slots
(continuous across their breaks), so the sum is continuous with any number of axes in layers
at once, at a cost linear in that number (the full tensor partition over the ``2^m`` piece
combinations would need ``2^m`` contractions: 32 per face at 6-D in the SX twin). Outside the
layers the gradient is the one-piece one bit for bit. ``V1n``, ``V2n`` values stay the chosen
piece's (C0 already; blending them would change the values the build checks and the export
compares). Ellipsoid (ray) charts use one chart on both pieces and are not blended (jumps
0.015 / 0.05 / 0.25 deg, 4-D). Measured (``bench_control.py --seams``, same pickles): piece-
break jumps <= 3.8e-6 deg after (the 1e-9 step); ``Q_n`` against a direct BEM evaluation at
the band points (0.15-0.85 delta) the blend moves, median / mean / max before -> after: 4-D
box 0.23 / 0.38 / 3.9 -> 0.23 / 0.37 / 3.2 deg, 5-D 0.65 / 1.19 / 8.5 -> 0.69 / 1.15 / 6.3,
6-D 4.8 / 7.9 / 74 -> 4.6 / 7.6 / 74; ``PIECE`` 0.1 moves more (4-D median 0.27, 5-D 0.72)
and 0.02 makes the layers steep for the same gain.

Level switches (issue #4, session 7). Along the level axis (``us = s (nq - 1)``, uniform in
the graded ``s``) the stencil of :func:`level_start` switches at the interior level nodes ``l
= 1, 3, 4, .., nq - 3``; the two cubics agree on the node (C0) but not in slope, so ``F_s``
and ``Q_n`` jumped across those level surfaces (switching levels only, 300 crossings at a
1e-9 step, median / 90 % / max: 6-D ur5 box 2.3 / 12 / 26 deg, 5-D box 0.27 / 2.8 / 7.1, 4-D
box 0.11 / 0.50 / 1.7, 4-D ellipsoid 0.011 / 0.031 / 0.14; at the SPF stall of the 6-D ur5
loop DOP853 chattered on them at rtol 1e-8). In the layer ``|us - l| < LAM`` about such a
node the level slope is ``F_s = (1 - b) F_s^L + b F_s^R``, ``b = smoothstep((us - l + LAM) /
(2 LAM))`` (:func:`level_blend1`), ``F_s^L`` / ``F_s^R`` the slopes of the stencils left
(levels ``lo .. lo + 3``) and right (``lo + 1 .. lo + 4``) of the node, each its cubic
continued past it: one ``d/ds`` row on the five levels ``lo .. lo + 4`` (:func:`level_rows1`,
:func:`level_blend`) in every face and piece contraction, so the piece and face blends,
linear in the contractions' slopes, compose with it in any order. The value ``V1n``, the
tangential slopes and ``V2n`` stay the chosen stencil's (continuous already; blending them
would change the values the build checks and the export compares). The floor acts after the
blend, on the blended slope with the chosen stencil's reference (levels ``k .. k + 2`` only,
in both stencils and the same from either side): ``Q_n . e_n > 0`` holds as before, and where
the floor is inactive ``F_s`` is the blend. Off the layers everything is the one-stencil
arithmetic bit for bit; ``LAM = 0`` switches the blend off. Measured (``/tmp/D6/ndjump.py``
protocol, 300 crossings of the switching levels at a 1e-9 step, the same pickles): jumps
<= 1.2e-6 deg after in all four fields (the step's rounding; every level: the same).
``LAM = 0.25`` moves ``Q_n`` at 41-44 % of the band points (0.05-0.95 delta), median 6e-5 /
3e-4 / 1.4e-3 / 5.7e-3 deg, max 0.06 / 0.68 / 3.5 / 27 deg (4-D ellipsoid / box, 5-D, 6-D
box); against a direct BEM evaluation at 100 moved points, median / mean / max before ->
after: 4-D box 0.249 / 0.498 / 4.28 -> 0.244 / 0.497 / 4.06 deg, 4-D ellipsoid 0.035 /
0.068 / 1.03 -> 0.035 / 0.068 / 1.03, 5-D 0.65 / 1.19 / 6.6 -> 0.66 / 1.13 / 6.6, 6-D 3.9 /
6.7 / 76 -> 4.1 / 6.4 / 74 (closer at 27 / 40 / 36 / 43 of 100: a continuity fix, it moves
``Q_n`` by a share of the two stencils' disagreement, not toward the BEM). Tangential nodes do
not jump at N >= 4 (each piece is one cubic; <= 1.2e-6 deg, the step's rounding).

Centre planes (issue #4, session 7). The table is even about the centre (the fold ``z = c +
|x - c|``), so the unfolded gradient's ``j`` component is ``sg_j F_t g_j``: on the plane ``x_j
= c_j`` (the axis start ``u_j = b0``: boxes ``z_j = c_j`` on the flat piece, ellipsoid rays
``u_j = 0``) it flips sign unless the slot slope ``F_t`` vanishes there, which the slot cubic
does not ensure (the true field's does, by symmetry): ``Q_n`` jumped across the planes
(``/tmp/A/fold.py``, 100 crossings at a 1e-9 step, median / 90 % / max: 6-D ur5 box 3.1 /
10.5 / 17 deg, 5-D box 0.58 / 2.3 / 4.2, 4-D box 0.28 / 1.7 / 2.0, 4-D ellipsoid 0.05 / 0.15 /
0.30). Within ``FOLD`` first-piece cells of the plane each slot's term of the gradient (the
one-piece and the piece-blended one) is scaled by ``smoothstep((u_j - b0) / (FOLD h0))``
(:func:`fold_weights`, :func:`fold_weight1`): 0 on the plane, C1, and 1 (bit for bit the old
term) beyond; jumps after <= 1.5e-6 deg (the step's rounding). The level term and ``V1n``,
``V2n`` are unchanged (even, continuous across the planes).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from vpf_sym.control._grid import _weights, _weights1
from vpf_sym.control._slope_floor import secant_row1

if TYPE_CHECKING:
    from vpf_sym.control._orthant_chart import OrthantChart

BLEND = 0.1  # width of the face-blend layer in w_k / w_max (module docstring; helper E's
# prototype: face-seam jumps <= 2e-6 deg at 4-6-D, Q_n against the direct BEM unchanged or
# slightly better at the moved points)
PIECE = 0.05  # half-width of the piece-break layer (boxes) in d_j / |w|, d_j = z_j - hi_j;
# 0 switches the piece blend off in every path (module docstring: Q_n against the direct BEM
# where it moves: mean 1-4 % better at 4-6-D, median within +-7 %; 0.1 moves it 2-7 % further
# from the BEM at the median)
PIECE_END = 0.2  # the blended normal's correction fades out within this fraction of the
# level coordinate s at both ends: Q_n = e_n on Gamma and Gamma_delta stays exact
LAM = 0.25  # half-width of the level-blend layer in level cells (``us = s (nq - 1)``) about
# each interior level node where the level stencil switches; 0 switches it off in every path
# (module docstring; helper C's prototype value: switching-level jumps 33 -> 3.4e-6 deg)
FOLD = 0.25  # width of the fold layer in cells of the first flat piece: slot slopes fade to 0
# on the centre planes (module docstring); 0 switches it off in every path


def blend_weights(w: np.ndarray, face: np.ndarray) -> np.ndarray:
    """Partition-of-unity weights ``a`` (m, N) of the faces (module docstring) from the face
    weights ``w`` (m, N) and the chosen face (m,): ``a_face = 1``."""
    m = len(w)
    wmax = np.maximum(w[np.arange(m), face], 1e-300)
    t = np.clip((w / wmax[:, None] - (1.0 - BLEND)) / BLEND, 0.0, 1.0)
    a = np.where(w > 0, t * t * (3.0 - 2.0 * t), 0.0)
    a[np.arange(m), face] = 1.0
    return a


def blend_weight1(wk: float, wmax: float) -> float:
    """Scalar weight of one face with weight ``wk`` (not the chosen face)."""
    if wk <= 0:
        return 0.0
    t = min(max((wk / max(wmax, 1e-300) - (1.0 - BLEND)) / BLEND, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def piece_weight1(d: float, r: float) -> float:
    """Arc-piece weight of a box axis at ``d = z_j - hi_j`` with ``r = |w|`` (scalar
    :func:`piece_weights`): 0 on the flat side beyond the layer, 1 on the arc side."""
    if r <= 0 or PIECE <= 0:  # PIECE = 0: no piece blend (the one-piece gradient)
        return 1.0 if d >= 0 else 0.0
    t = min(max(0.5 + 0.5 * d / (PIECE * r), 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def end_fade1(s: float) -> float:
    """Share ``smoothstep(min(s, 1 - s) / PIECE_END)`` of the pieces' normals in the blended
    ``e_n`` (module docstring): 0 on Gamma and Gamma_delta."""
    t = min(max(min(s, 1.0 - s) / PIECE_END, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def piece_weights(z: np.ndarray, hi: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Arc-piece weights (m, N) of the box axes of folded points ``z`` (m, N) with face
    weights ``w``: ``smoothstep(1/2 + d_j / (2 PIECE |w|))``, ``d_j = z_j - hi_j`` (module
    docstring); the layer of axis ``j`` is ``0 < a_j < 1``."""
    r = np.linalg.norm(w, axis=1)[:, None] * (PIECE > 0)  # PIECE = 0: no blend
    d = z - hi
    t = np.clip(0.5 + 0.5 * d / np.where(r > 0, PIECE * r, 1.0), 0.0, 1.0)
    a = t * t * (3.0 - 2.0 * t)
    return np.where(r > 0, a, np.where(d >= 0, 1.0, 0.0))


def fold_weight1(u: float, b0: float, h0: float) -> float:
    """Fold weight of one slot: ``smoothstep((u - b0) / (FOLD h0))`` (``u`` its chart
    coordinate, ``b0`` the axis start on the centre plane, ``h0`` the first piece's cell):
    0 on the centre plane, 1 beyond the layer (module docstring)."""
    if FOLD <= 0:
        return 1.0
    t = min(max((u - b0) / (FOLD * h0), 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def fold_weights(ch: OrthantChart, u: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Batch :func:`fold_weight1` of the slots (m, N-1) with coordinates ``u`` on axes
    ``cols`` (both (m, N-1))."""
    if FOLD <= 0:
        return np.ones(u.shape)
    b0, b1 = ch.breaks[cols, 0], ch.breaks[cols, 1]
    t = np.clip((u - b0) / (FOLD * (b1 - b0) / ch.cells[cols, 0]), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def piece_variant1(z: float, hi: float, wi: float, L: float, arc: bool):
    """Chart coordinate ``u_j`` and gradient entries ``(g_j, g_i)`` of a box axis's flat
    (``u = z_j``) or arc (``u = hi_j + L atan2(z_j - hi_j, w_i)``) piece, each continued past
    the break (module docstring)."""
    if not arc:
        return z, 1.0, 0.0
    d = z - hi
    den = d * d + wi * wi
    return hi + L * math.atan2(d, wi), L * wi / den, -L * d / den


def level_start(us: np.ndarray, nq: int) -> np.ndarray:
    """First level (m,) of the 4-level cubic stencil at ``us = s (nq - 1)`` (m,).

    Centred stencils (levels ``k-1 .. k+2`` on ``[k, k+1]``) except on the second interval,
    ``k = 1``, which takes levels ``1 .. 4`` (one-sided) so that the level on Gamma (``k = 0``)
    does not enter it: next to a rounded k-axis corner (k >= 3) of a box the tabulated field
    drops from ``C`` to ~0.3 C within the first level (corner radius ``rho`` << the grading
    length; the coarse P0 solution steepens it), and the centred cubic through that drop goes
    flat on ``[s_1, s_2]`` (5-D box, issue #4: ``dV/dq`` 10x too small, ``Q_n`` 41 deg off;
    one-sided: slope within 20% of the BEM's along 200 normals).
    The first interval keeps levels ``0 .. 3``; the interpolant stays continuous.
    """
    k = np.floor(us).astype(int)
    return np.clip(np.where(k == 1, 1, k - 1), 0, nq - 4)


def level_start1(us: float, nq: int) -> int:
    """Scalar :func:`level_start`."""
    k = math.floor(us)
    return min(max(1 if k == 1 else k - 1, 0), nq - 4)


def level_blend1(us: float, nq: int) -> tuple[int, float] | None:
    """Level blend at ``us = s (nq - 1)`` (module docstring): None off the layers, else the
    first level ``lo`` of the stencil left of the switching node (the right one starts at
    ``lo + 1``) and the right stencil's weight ``smoothstep((us - l + LAM) / (2 LAM))``."""
    if LAM <= 0 or nq < 5:  # LAM = 0: no level blend; nq < 5: no stencil switch
        return None
    lv = math.floor(us + 0.5)
    if lv <= 0 or lv >= nq - 1 or abs(us - lv) >= LAM:
        return None
    lo = level_start1(lv - 0.5, nq)
    if level_start1(lv + 0.5, nq) == lo:
        return None
    t = (us - lv + LAM) / (2.0 * LAM)
    return lo, t * t * (3.0 - 2.0 * t)


def level_blend(us: np.ndarray, nq: int):
    """Batch :func:`level_blend1`: the rows ``on`` in a layer, their ``lo`` and the blended
    level-slope rows (len(on), 5) on levels ``lo .. lo + 4`` (d/ds units)."""
    if LAM <= 0 or nq < 5:
        return np.zeros(0, int), np.zeros(0, int), np.zeros((0, 5))
    lv = np.floor(us + 0.5)
    lo = level_start(lv - 0.5, nq)
    on = np.flatnonzero((lv > 0) & (lv < nq - 1) & (np.abs(us - lv) < LAM)
                        & (level_start(lv + 0.5, nq) != lo))
    lo, u = lo[on], us[on]
    t = (u - lv[on] + LAM) / (2.0 * LAM)
    b = (t * t * (3.0 - 2.0 * t))[:, None]
    D = np.zeros((len(on), 5))
    D[:, :4] += (1.0 - b) * _weights(u - lo - 1)[1]
    D[:, 1:] += b * _weights(u - lo - 2)[1]
    return on, lo, D * (nq - 1)


def level_rows1(us: float, nq: int) -> tuple[int, np.ndarray]:
    """First level and level rows (3, 4) of one point, value, ``d/ds`` and the floor's secant
    row (:func:`~._slope_floor.secant_row1`) on the stencil of :func:`level_start1`; in a
    level-blend layer (3, 5) on levels ``lo .. lo + 4``: the value and secant rows of that
    stencil, the ``d/ds`` row the blend of both stencils' (module docstring)."""
    iq = level_start1(us, nq)
    wq, dwq = _weights1(us - iq - 1)
    sec = secant_row1(us, iq, nq)
    lb = level_blend1(us, nq)
    if lb is None:
        return iq, np.array([wq, [v * (nq - 1) for v in dwq], sec])
    lo, b = lb
    R = np.zeros((3, 5))
    sh = iq - lo
    R[0, sh:sh + 4], R[2, sh:sh + 4] = wq, sec
    da, db = _weights1(us - lo - 1)[1], _weights1(us - lo - 2)[1]
    for c in range(5):
        R[1, c] = ((1.0 - b) * da[c] if c < 4 else 0.0) + (b * db[c - 1] if c > 0 else 0.0)
    R[1] *= nq - 1
    return lo, R
