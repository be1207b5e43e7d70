"""Compiled (numba) single-point sample of the N-D folded orthant table fields (private).

The same arithmetic as ``NdSpatialBandField._sample1`` of :mod:`~vpf_sym.control._spatial_nd`
(the control loop's one-point path), fused into one kernel with no Python objects per axis:

* fold ``z = c + |x - c|``, orthant chart (boxes: ``y = min(z, hi)``, ``w = z - y``;
  ellipsoids: ``w = (z - c) / S``), face ``i`` = first maximum of ``w``, chart coordinates
  ``u_j`` and their two nonzero gradient entries per tangent axis;
* ``q_n, e_n``: boxes outside from ``w``, inside from the nearest face of the unfolded point
  (``Box._closest``); ellipsoids by the safeguarded Newton solve of
  :func:`~vpf_sym.control._ellipsoid.ellipsoid_nearest1`;
* per-slot 4-point Lagrange stencils inside one piece, the graded level map ``_qmap1`` and
  the level stencil of :func:`~vpf_sym.control._orthant_blends.level_start1`; in a
  level-blend layer (:func:`~vpf_sym.control._orthant_blends.level_blend1`, ``_level_blend``)
  the ``d/ds`` row of every contraction is the blended one on five levels (``_gather``'s
  ``lsh``, ``d5``), then floored;
* the ``4^N`` block of ``F1`` contracted level axis first, then the slots last to first, into
  the value, the ``N - 1`` slot derivatives and ``d/ds`` (the numeric path contracts slot 0
  first: the two differ by the rounding of the summation order only, ~1e-16 relative);
  ``d/ds`` of every contraction floored as :mod:`~vpf_sym.control._slope_floor`
  (``_secant``: the level secant row; ``_reference``: the same stencil nodes under the slots'
  hat weights, their products in ``hw``; ``_floor``: the C1 max);
  ``F2`` (``V2n``) the same with value rows only;
* ``grad V1n = F_s s' e + sum_t F_t (g_t sg)``, blended over the faces near a face seam
  (``sum_k a_k grad_k / sum_k a_k``, :func:`~vpf_sym.control._orthant_blends.blend_weights`,
  faces in increasing order, the chosen one's stencils kept for ``V2n``), each face's slot
  terms, level slope and normal blended over the flat / arc pieces of the axes in a
  piece-break layer (:func:`~vpf_sym.control._orthant_chart.face_grad`: one more
  contraction per blended slot, that slot's stencil on the other piece),
  ``Q_n = -grad / |grad|`` (``e`` if
  ``|grad| <= 1e-12``), each slot's term scaled by its fold weight near a centre plane
  (:func:`~vpf_sym.control._orthant_blends.fold_weight1`, in ``_slots`` and for the
  piece-blended terms), ``V2n`` clipped to [0, 1] inside ``(delta_d, delta)``, ``V2t``;
* the N-D LAC of ``_NdLacMixin._lac_eval``: ``Q_t`` (projected goal or skew) and the
  kernel-smoothed partition ``chi_T`` at the foot point ``x - max(q, 0) Q_n``.

Inputs are packed once per field by :func:`~vpf_sym.control._orthant_kernel.packed_chart`:
``fgeo`` = ``[L, rho, delta, delta_d, kappa1, kappa2, width, eps, C_V1N]`` then ``c, lo, hi,
S, axes`` (N each) and ``breaks`` (3 N); ``igeo`` = ``[N, box, nmax, lac mode]`` then
``cells`` (2 N). Output (3 N + 5,): ``q, V1n, V2n, V2t, chi_T, e_n (N), Q_n (N), Q_t (N)``.
One deliberate difference: within ~1e-154 of an ellipsoid's centre (or of a box face inside
Gamma) the chart gradient underflows (``w_i^2 = 0``); the Python path raises
``ZeroDivisionError`` there, the kernel drops the chart gradient (``Q_n = e_n``), so the
control stays finite deep inside the obstacle. The kernel allocates only small buffers (the
contraction's four, ~34 KB at N = 6, ~0.4 us). Imported lazily (importing numba costs ~0.3 s;
the first call compiles, ~6 s, then numba's disk cache).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# compile-time constants: numba's disk cache keys on this file, so after changing any of
# them in _orthant_blends or _slope_floor, touch this file (or clear __pycache__) or the old
# kernels are reused
from vpf_sym.control._orthant_blends import BLEND, FOLD, LAM, PIECE, PIECE_END
from vpf_sym.control._slope_floor import floor_slope1

_NF = 9  # scalars at the head of fgeo



@nb.njit(cache=True)
def _weights(u, w, dw):
    """``_grid._weights1``: 4-point Lagrange weights at nodes -1, 0, 1, 2 (in place)."""
    u2 = u * u
    u3 = u * u * u
    w[0] = (-u3 + 3 * u2 - 2 * u) / 6
    w[1] = (u3 - 2 * u2 - u + 2) / 2
    w[2] = (-u3 + u2 + 2 * u) / 2
    w[3] = (u3 - u) / 6
    dw[0] = (-3 * u2 + 6 * u - 2) / 6
    dw[1] = (3 * u2 - 4 * u - 1) / 2
    dw[2] = (-3 * u2 + 2 * u + 2) / 2
    dw[3] = (3 * u2 - 1) / 6


@nb.njit(cache=True)
def _qmap(q, q0, q1, kappa):
    """``_spatial._qmap1``: graded level coordinate ``s`` and ``ds/dq``."""
    q = min(max(q, q0), q1)
    if not math.isfinite(kappa):
        return (q - q0) / (q1 - q0), 1.0 / (q1 - q0)
    lam = math.log1p((q1 - q0) / kappa)
    return math.log1p((q - q0) / kappa) / lam, 1.0 / ((kappa + q - q0) * lam)


@nb.njit(cache=True)
def _level_start(us, nq):
    """``_orthant_blends.level_start1`` (one-sided stencil on the second level interval)."""
    k = math.floor(us)
    return min(max(1 if k == 1 else k - 1, 0), nq - 4)


@nb.njit(cache=True)
def _level_blend(us, nq, d5):
    """``_orthant_blends.level_blend1``: ``lo`` (-1 off the layers) and the blended level-slope
    row on levels ``lo .. lo + 4`` (into ``d5``, d/ds units)."""
    if LAM <= 0 or nq < 5:
        return -1
    lv = math.floor(us + 0.5)
    if lv <= 0 or lv >= nq - 1 or abs(us - lv) >= LAM:
        return -1
    lo = _level_start(lv - 0.5, nq)
    if _level_start(lv + 0.5, nq) == lo:
        return -1
    t = (us - lv + LAM) / (2.0 * LAM)
    b = t * t * (3.0 - 2.0 * t)
    w, da, db = np.empty(4), np.empty(4), np.empty(4)
    _weights(us - lo - 1, w, da)
    _weights(us - lo - 2, w, db)
    for c in range(5):
        d5[c] = (((1.0 - b) * da[c] if c < 4 else 0.0) + (b * db[c - 1] if c > 0 else 0.0)) \
            * (nq - 1)
    return lo


@nb.njit(cache=True)
def _ellipsoid(y, a, e):
    """``_ellipsoid.ellipsoid_nearest1``: signed distance of ``c + y``; ``e_n`` into ``e``."""
    n = len(y)
    y = y.copy()
    k = 0
    for t in range(1, n):
        if a[t] < a[k]:
            k = t
    amax, a2min = a[0], a[0] * a[0]
    for t in range(1, n):
        amax = max(amax, a[t])
        a2min = min(a2min, a[t] * a[t])
    if abs(y[k]) < 1e-12 * a[k]:
        y[k] = (-1e-12 if y[k] < 0 else 1e-12) * a[k]
    r2 = 0.0
    for t in range(n):
        r2 += (y[t] / a[t]) ** 2
    inside = r2 < 1.0
    ny = 0.0
    for t in range(n):
        ny += y[t] * y[t]
    lo = -a[k] * a[k] + a[k] * abs(y[k]) if inside else 0.0
    hi = 0.0 if inside else amax * math.sqrt(ny)
    tt = lo
    for _ in range(200):
        f, fp = 0.0, 0.0
        for t in range(n):
            den = a[t] * a[t] + tt
            r = a[t] * y[t] / den
            f += r * r
            fp += r * r / den
        f -= 1.0
        fp *= -2.0
        if f > 0:
            lo = tt
        else:
            hi = tt
        tn = tt - f / fp if fp != 0 else math.nan
        if not (lo <= tn <= hi) or not math.isfinite(tn):
            tn = 0.5 * (lo + hi)
        done = abs(tn - tt) <= 1e-15 * (abs(tt) + a2min)
        tt = tn
        if done:
            break
    dist, ng = 0.0, 0.0
    for t in range(n):
        a2 = a[t] * a[t]
        p = a2 * y[t] / (a2 + tt)
        dist += (y[t] - p) ** 2
        ng += (p / a2) ** 2
    dist, ng = math.sqrt(dist), math.sqrt(ng)
    for t in range(n):
        a2 = a[t] * a[t]
        p = a2 * y[t] / (a2 + tt)
        e[t] = (y[t] - p) / dist if dist > 1e-14 and not inside else (p / a2) / ng
    return -dist if inside else dist


@nb.njit(cache=True)
def _offsets(face, start, nmax, nnode, nq, iq, offs):
    """Flat indices (into ``F.ravel()``, F (N, nnode, nq)) of level ``iq`` of the ``4^d``
    stencil nodes of ``F[face]``, C order of the slots (last fastest), into ``offs``."""
    d = len(start)
    offs[0] = face * nnode * nq + iq
    size = 1
    stride = nq * nmax ** (d - 1)
    for t in range(d):
        for g in range(size - 1, -1, -1):  # backwards: entry g expands into 4g .. 4g + 3
            o = offs[g] + start[t] * stride
            for a in range(4):
                offs[4 * g + a] = o + a * stride
        size *= 4
        stride //= nmax


@nb.njit(cache=True)
def _gather(Ff, offs, wl, wd, val, der, two, lsh, d5):
    """Level-contract the stencil nodes ``offs`` of the flat table ``Ff``: ``val[node]`` with
    the level weights ``wl``, ``der[node]`` with ``wd`` (only when ``two``); ``lsh`` 0 / -1:
    a level-blend layer, ``der`` with the 5-level row ``d5`` from level ``iq + lsh`` (1: off
    the layers)."""
    w0, w1, w2, w3 = wl[0], wl[1], wl[2], wl[3]
    d0, d1, d2, d3 = wd[0], wd[1], wd[2], wd[3]
    for node in range(len(offs)):
        o = offs[node]
        f0, f1, f2, f3 = Ff[o], Ff[o + 1], Ff[o + 2], Ff[o + 3]
        val[node] = f0 * w0 + f1 * w1 + f2 * w2 + f3 * w3
        if two and lsh <= 0:
            o += lsh
            der[node] = (Ff[o] * d5[0] + Ff[o + 1] * d5[1] + Ff[o + 2] * d5[2]
                         + Ff[o + 3] * d5[3] + Ff[o + 4] * d5[4])
        elif two:
            der[node] = f0 * d0 + f1 * d1 + f2 * d2 + f3 * d3


@nb.njit(cache=True)
def _blend(wk, wmax):
    """``_orthant_blends.blend_weight1``: weight of a face that is not the chosen one."""
    if wk <= 0:
        return 0.0
    t = min(max((wk / max(wmax, 1e-300) - (1.0 - BLEND)) / BLEND, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


@nb.njit(cache=True)
def _piece(d, r):
    """``_orthant_blends.piece_weight1``: arc-piece weight of a box axis."""
    if r <= 0 or PIECE <= 0:
        return 1.0 if d >= 0 else 0.0
    t = min(max(0.5 + 0.5 * d / (PIECE * r), 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


@nb.njit(cache=True)
def _fade(s):
    """``_orthant_blends.end_fade1``: share of the pieces' normals in the blended ``e_n``."""
    t = min(max(min(s, 1.0 - s) / PIECE_END, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


@nb.njit(cache=True)
def _stencil(b0, b1, b2, c0, c1, u, piece, W, dW):
    """``_orthant_chart.slot_stencil1``: first node (returned), weights and d/du weights of
    ``u`` on one axis (``piece`` 0 / 1 forces the piece, -1 chooses it)."""
    if piece < 0:
        u = min(max(u, b0), b2)
        k = 1 if u >= b1 else 0
    else:
        k = piece
        u = min(u, b2) if k else max(u, b0)
    bk = b1 if k else b0
    cl = c1 if k else c0
    h = ((b2 - b1) if k else (b1 - b0)) / cl
    loc = (u - bk) / h
    j0 = min(max(math.floor(loc) - 1, 0), cl - 3)
    _weights(loc - j0 - 1, W, dW)
    for r in range(4):
        dW[r] = dW[r] / h
    return j0 + (c0 if k else 0)


@nb.njit(cache=True)
def _slots(i, box, w, y, S, L, br, cells, start, W, dW, gj, gi, jax):
    """Face ``i``'s slot stencils (first node, weights, d/du weights) and chart gradients
    (times the slot's fold weight, ``_orthant_blends.fold_weight1``) into the given
    buffers."""
    n = len(w)
    wi = max(w[i], 1e-300)
    for t in range(n - 1):
        j = t if t < i else t + 1
        jax[t] = j
        if not box:
            u = w[j] / wi
            gj[t], gi[t] = 1.0 / wi / S[j], -w[j] / wi**2 / S[i]
            if wi**2 == 0.0:  # at the centre (|x - c| < ~1e-154): no chart gradient
                gj[t], gi[t] = 0.0, 0.0
        elif w[j] > 0:
            den = w[j] ** 2 + wi**2
            u = y[j] + L * math.atan2(w[j], wi)
            gj[t], gi[t] = (L * wi / den, -L * w[j] / den) if den > 0 else (0.0, 0.0)
        else:
            u, gj[t], gi[t] = y[j], 1.0, 0.0
        start[t] = _stencil(br[3 * j], br[3 * j + 1], br[3 * j + 2], cells[2 * j],
                            cells[2 * j + 1], u, -1, W[t], dW[t])
        if FOLD > 0:  # fold: the slot slope fades to 0 on the centre plane
            tf = min(max((u - br[3 * j]) / (FOLD * (br[3 * j + 1] - br[3 * j])
                                            / cells[2 * j]), 0.0), 1.0)
            fw = tf * tf * (3.0 - 2.0 * tf)
            if fw != 1.0:
                gj[t], gi[t] = gj[t] * fw, gi[t] * fw


@nb.njit(cache=True)
def _secant(us, iq, nq, r):
    """``_slope_floor.secant_row1``: level weights of the reference slope (into ``r``)."""
    k = min(max(math.floor(us), 0), nq - 2)
    t = min(max(us - k, 0.0), 1.0)
    S = t * t * (3.0 - 2.0 * t)
    off = k - iq
    o2 = off if k + 1 >= nq - 1 else off + 1
    for a in range(4):
        r[a] = 0.0
    r[off] -= 1.0 - S
    r[off + 1] += 1.0 - S
    r[o2] -= S
    r[o2 + 1] += S
    for a in range(4):
        r[a] = r[a] * (nq - 1)


_floor = nb.njit(cache=True)(floor_slope1)  # the floored level slope, compiled as it stands


@nb.njit(cache=True)
def _reference(Ff, offs, wr, W, hw):
    """Reference level slope of the stencil nodes ``offs``: level weights ``wr``, the slots'
    hat weights (``_slope_floor.hat_row1`` of ``W[t]``; products into ``hw``, C order)."""
    d1 = W.shape[0]
    hw[0] = 1.0
    size = 1
    h = np.empty(4)
    for t in range(d1):
        up = min(max(W[t, 2] + 2.0 * W[t, 3] - W[t, 0], -1.0), 2.0)
        for a in range(4):
            x = min(abs(up - (a - 1.0)), 1.0)
            h[a] = 1.0 - x * x * (3.0 - 2.0 * x)
        for g in range(size - 1, -1, -1):
            hg = hw[g]
            for a in range(4):
                hw[4 * g + a] = hg * h[a]
        size *= 4
    ref = 0.0
    w0, w1, w2, w3 = wr[0], wr[1], wr[2], wr[3]
    for node in range(len(offs)):
        if hw[node] != 0.0:
            o = offs[node]
            ref += hw[node] * (Ff[o] * w0 + Ff[o + 1] * w1 + Ff[o + 2] * w2 + Ff[o + 3] * w3)
    return ref


@nb.njit(cache=True)
def _contract(i, F1, start, W, dW, iq, wq, dwq, nmax, offs, val, sd, der, wr, hw, lsh, d5):
    """Face ``i``'s stencil block contracted level axis first, then the slots last to first:
    the value (returned), ``d/ds`` in ``sd[0]`` (level-blend row ``d5`` when ``lsh <= 0``),
    the slot derivatives in ``der[:, 0]``."""
    d1 = len(start)
    _offsets(i, start, nmax, F1.shape[1], F1.shape[2], iq, offs)
    _gather(F1.ravel(), offs, wq, dwq, val, sd, True, lsh, d5)
    ref = _reference(F1.ravel(), offs, wr, W, hw)
    size = 4**d1
    for t in range(d1 - 1, -1, -1):  # contract slot t (the last remaining axis), in place
        size //= 4
        for g in range(size):
            b = 4 * g
            a0, a1, a2, a3 = val[b], val[b + 1], val[b + 2], val[b + 3]
            der[t, g] = a0 * dW[t, 0] + a1 * dW[t, 1] + a2 * dW[t, 2] + a3 * dW[t, 3]
            val[g] = a0 * W[t, 0] + a1 * W[t, 1] + a2 * W[t, 2] + a3 * W[t, 3]
            sd[g] = (sd[b] * W[t, 0] + sd[b + 1] * W[t, 1] + sd[b + 2] * W[t, 2]
                     + sd[b + 3] * W[t, 3])
            for tt in range(t + 1, d1):
                der[tt, g] = (der[tt, b] * W[t, 0] + der[tt, b + 1] * W[t, 1]
                              + der[tt, b + 2] * W[t, 2] + der[tt, b + 3] * W[t, 3])
    sd[0] = _floor(sd[0], ref)  # the Gamma_delta end: positive floor (_slope_floor)
    return val[0]


@nb.njit(cache=True)
def _face_grad(i, F1, start, W, dW, gj, gi, jax, iq, wq, dwq, ds_dq, e, sg, nmax, offs, val,
               sd, der, grad, box, z, hi, w, L, br, cells, pw, s, wr, hw, lsh, d5):
    """Face ``i``'s ``V1n`` (returned) and ``grad V1n`` (into ``grad``) from its slot
    stencils; a slot whose axis is in a piece-break layer (``0 < pw_j < 1``, boxes) gets the
    blend of the two pieces' terms (``_orthant_chart.face_grad``): one more contraction with
    that slot on the other piece."""
    n = len(e)
    d1 = n - 1
    v1 = _contract(i, F1, start, W, dW, iq, wq, dwq, nmax, offs, val, sd, der, wr, hw, lsh,
                   d5)
    k0 = sd[0] * ds_dq
    dp = np.empty(d1)
    for t in range(d1):
        dp[t] = der[t, 0]
    for kk in range(n):
        grad[kk] = k0 * e[kk]
    for t in range(d1):
        grad[jax[t]] += dp[t] * gj[t] * sg[jax[t]]
        grad[i] += dp[t] * gi[t] * sg[i]
    if not box:
        return v1
    nlay = 0
    for t in range(d1):
        if 0.0 < pw[jax[t]] < 1.0:
            nlay += 1
    if nlay == 0:
        return v1
    sto, Wo, dWo = start.copy(), W.copy(), dW.copy()
    tj, ti = np.empty(d1), np.empty(d1)
    wi = w[i]
    dss = sd[0]  # d/ds and e_n: plus each blended slot's (other piece - chosen) share
    eb = e.copy()
    wo = np.empty(n)
    ds0 = sd[0]
    fade = _fade(s)
    for t in range(d1):
        j = jax[t]
        tj[t], ti[t] = dp[t] * gj[t], dp[t] * gi[t]
        if not 0.0 < pw[j] < 1.0:
            continue
        arc = z[j] >= hi[j]
        d = z[j] - hi[j]
        uo = z[j] if arc else hi[j] + L * math.atan2(d, wi)  # the other piece
        for tt in range(d1):
            sto[tt] = start[tt]
            for r in range(4):
                Wo[tt, r], dWo[tt, r] = W[tt, r], dW[tt, r]
        sto[t] = _stencil(br[3 * j], br[3 * j + 1], br[3 * j + 2], cells[2 * j],
                          cells[2 * j + 1], uo, 0 if arc else 1, Wo[t], dWo[t])
        _contract(i, F1, sto, Wo, dWo, iq, wq, dwq, nmax, offs, val, sd, der, wr, hw, lsh, d5)
        other = der[t, 0]
        dA, dF = (dp[t], other) if arc else (other, dp[t])
        den = d * d + wi * wi
        a = pw[j]
        bo = 1.0 - a if arc else a  # weight of the other piece
        dss += bo * (sd[0] - ds0)
        nw = 0.0
        for kk in range(n):
            wo[kk] = w[kk]
        wo[j] = 0.0 if arc else d
        for kk in range(n):
            nw += wo[kk] * wo[kk]
        nw = math.sqrt(nw)
        for kk in range(n):
            eb[kk] += (bo * fade) * (sg[kk] * wo[kk] / nw - e[kk])
        tj[t] = (1.0 - a) * dF + a * dA * (L * wi / den)
        ti[t] = a * dA * (-L * d / den)
        if FOLD > 0:  # fold weight of the slot (_orthant_blends.fold_weight1, u = z_j here)
            tf = min(max((z[j] - br[3 * j]) / (FOLD * (br[3 * j + 1] - br[3 * j])
                                               / cells[2 * j]), 0.0), 1.0)
            fw = tf * tf * (3.0 - 2.0 * tf)
            tj[t], ti[t] = tj[t] * fw, ti[t] * fw
    acc = np.zeros(n)
    for t in range(d1):
        acc[jax[t]] += tj[t]
        acc[i] += ti[t]
    k1 = dss * ds_dq
    for kk in range(n):
        grad[kk] = k1 * eb[kk] + acc[kk] * sg[kk]
    return v1


@nb.njit(cache=True, error_model="numpy")
def sample1(x, fgeo, igeo, F1, F2, lac_pts, lac_lab, lac_vec, lac_mat):
    """One point ``x`` (N,): ``[q, V1n, V2n, V2t, chi_T, e_n, Q_n, Q_t]`` (3 N + 5,); see the
    module docstring for the packed inputs."""
    n, box, nmax, lmode = igeo[0], igeo[1] == 1, igeo[2], igeo[3]
    L, rho, delta, dd = fgeo[0], fgeo[1], fgeo[2], fgeo[3]
    kappa1, kappa2, width, eps, cv = fgeo[4], fgeo[5], fgeo[6], fgeo[7], fgeo[8]
    c = fgeo[_NF:_NF + n]
    lo = fgeo[_NF + n:_NF + 2 * n]
    hi = fgeo[_NF + 2 * n:_NF + 3 * n]
    S = fgeo[_NF + 3 * n:_NF + 4 * n]
    ax = fgeo[_NF + 4 * n:_NF + 5 * n]
    br = fgeo[_NF + 5 * n:_NF + 8 * n]
    cells = igeo[4:4 + 2 * n]
    out = np.zeros(3 * n + 5)
    e = out[5:5 + n]
    sg, z, y, w = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    anyw = False
    for t in range(n):
        sg[t] = 1.0 if x[t] >= c[t] else -1.0
        z[t] = c[t] + abs(x[t] - c[t])
        y[t] = min(z[t], hi[t])
        w[t] = z[t] - y[t] if box else (z[t] - c[t]) / S[t]
        anyw = anyw or w[t] > 0
    if box and anyw:
        dist = 0.0
        for t in range(n):
            dist += w[t] * w[t]
        dist = math.sqrt(dist)
        q = dist - rho
        for t in range(n):
            e[t] = sg[t] * w[t] / dist
    elif box:  # inside the box: nearest face of the unfolded point (Box._closest)
        kbest, gbest = 0, x[0] - lo[0]
        for k in range(1, 2 * n):
            gap = x[k] - lo[k] if k < n else hi[k - n] - x[k - n]
            if gap < gbest:
                kbest, gbest = k, gap
        q = -gbest - rho
        for t in range(n):
            e[t] = 0.0
        e[kbest % n] = -1.0 if kbest < n else 1.0
    else:
        q = _ellipsoid(x - c, ax, e)
    i = 0
    for t in range(1, n):
        if w[t] > w[i]:
            i = t
    d1 = n - 1
    start = np.empty(d1, np.int64)
    W = np.empty((d1, 4))
    dW = np.empty((d1, 4))
    gj = np.empty(d1)  # d u_slot / d z_j (tangent axis j of the slot)
    gi = np.empty(d1)  # d u_slot / d z_i (face axis)
    jax = np.empty(d1, np.int64)
    _slots(i, box, w, y, S, L, br, cells, start, W, dW, gj, gi, jax)
    # V1n: value, slot derivatives and d/ds of the tensor cubic (level axis first)
    s, ds_dq = _qmap(q, 0.0, delta, kappa1)
    nq = F1.shape[2]
    us = s * (nq - 1)
    iq = _level_start(us, nq)
    wq, dwq = np.empty(4), np.empty(4)
    _weights(us - iq - 1, wq, dwq)
    wr = np.empty(4)  # the reference slope's level weights (_slope_floor)
    _secant(us, iq, nq, wr)
    for r in range(4):
        dwq[r] = dwq[r] * (nq - 1)
    d5 = np.zeros(5)  # level blend (_orthant_blends.level_blend1): d/ds row on 5 levels
    lo = _level_blend(us, nq, d5)
    lsh = lo - iq if lo >= 0 else 1
    m = 4**d1
    val, sd = np.empty(m), np.empty(m)
    der = np.empty((d1, max(m // 4, 1)))
    offs = np.empty(m, np.int64)
    hw = np.empty(m)  # the reference's slot hat-weight products
    grad = np.empty(n)
    pw = np.empty(n)  # piece breaks: arc weights per axis (_orthant_blends.piece_weights)
    if box:
        r = 0.0
        for t in range(n):
            r += w[t] * w[t]
        r = math.sqrt(r)
        for t in range(n):
            pw[t] = _piece(z[t] - hi[t], r)
    v1 = _face_grad(i, F1, start, W, dW, gj, gi, jax, iq, wq, dwq, ds_dq, e, sg, nmax,
                    offs, val, sd, der, grad, box, z, hi, w, L, br, cells, pw, s, wr, hw, lsh,
                    d5)
    # face seams: partition of unity over the faces (_orthant_blends.blend_weights)
    asum = 1.0
    for k in range(n):
        if k != i and _blend(w[k], w[i]) > 0:
            asum = -1.0
    if asum < 0:
        tot = np.zeros(n)
        gk = np.empty(n)
        asum = 0.0
        startk = np.empty(d1, np.int64)
        Wk, dWk = np.empty((d1, 4)), np.empty((d1, 4))
        gjk, gik, jaxk = np.empty(d1), np.empty(d1), np.empty(d1, np.int64)
        for k in range(n):
            if k == i:
                for kk in range(n):
                    tot[kk] += grad[kk]
                asum += 1.0
                continue
            ak = _blend(w[k], w[i])
            if ak > 0:
                _slots(k, box, w, y, S, L, br, cells, startk, Wk, dWk, gjk, gik, jaxk)
                _face_grad(k, F1, startk, Wk, dWk, gjk, gik, jaxk, iq, wq, dwq, ds_dq, e,
                           sg, nmax, offs, val, sd, der, gk, box, z, hi, w, L, br, cells, pw, s,
                           wr, hw, lsh, d5)
                for kk in range(n):
                    tot[kk] += ak * gk[kk]
                asum += ak
        for kk in range(n):
            grad[kk] = tot[kk] / asum
    gn = 0.0
    for kk in range(n):
        gn += grad[kk] * grad[kk]
    gn = math.sqrt(gn)
    Qn = out[5 + n:5 + 2 * n]
    for kk in range(n):
        Qn[kk] = -grad[kk] / gn if gn > 1e-12 else e[kk]
    # V2n: value only, same slot stencils
    if q <= dd:
        v2 = 1.0
    elif q >= delta:
        v2 = 0.0
    else:
        s2 = _qmap(q, dd, delta, kappa2)[0]
        nq2 = F2.shape[2]
        us2 = s2 * (nq2 - 1)
        iq2 = _level_start(us2, nq2)
        _weights(us2 - iq2 - 1, wq, dwq)
        _offsets(i, start, nmax, F2.shape[1], nq2, iq2, offs)
        _gather(F2.ravel(), offs, wq, dwq, val, sd, False, 1, d5)
        size = m
        for t in range(d1 - 1, -1, -1):
            size //= 4
            for g in range(size):
                b = 4 * g
                val[g] = (val[b] * W[t, 0] + val[b + 1] * W[t, 1] + val[b + 2] * W[t, 2]
                          + val[b + 3] * W[t, 3])
        v2 = min(max(val[0], 0.0), 1.0)
    out[0], out[1], out[2] = q, v1, v2
    out[3] = min(max(2.0 * v1 / cv, 0.0), 1.0)
    if lmode == 0:
        return out
    # N-D LAC (_NdLacMixin._lac_eval): Q_t, then chi_T at the foot point on Gamma
    Qt = out[5 + 2 * n:5 + 3 * n]
    if lmode == 2:  # skew: W Q_n / sqrt(|W Q_n|^2 + eps^2)
        for r in range(n):
            acc = 0.0
            for k in range(n):
                acc += Qn[k] * lac_mat[r, k]
            Qt[r] = acc
    else:  # projected goal: P_n g / sqrt(|P_n g|^2 + eps^2)
        dot = 0.0
        for k in range(n):
            dot += Qn[k] * lac_vec[k]
        for r in range(n):
            Qt[r] = lac_vec[r] - dot * Qn[r]
    nrm = 0.0
    for r in range(n):
        nrm += Qt[r] * Qt[r]
    nrm = math.sqrt(nrm + eps**2)
    for r in range(n):
        Qt[r] = Qt[r] / nrm
    qpos = max(q, 0.0)
    wsum, wlab = 0.0, 0.0
    w2 = width**2
    for k in range(lac_pts.shape[0]):
        d2 = 0.0
        for r in range(n):
            dx = (x[r] - qpos * Qn[r]) - lac_pts[k, r]
            d2 += dx * dx
        wk = math.exp(-d2 / w2)
        wsum += wk
        wlab += wk * lac_lab[k]
    avg = wlab / max(wsum, 1e-300)
    tt = min(max((avg - 0.75) / 0.25, 0.0), 1.0)
    out[4] = tt * tt * tt * (tt * (6.0 * tt - 15.0) + 10.0)
    return out
