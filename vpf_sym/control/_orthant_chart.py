"""Folded orthant chart of an N-D band and its tensor cubic interpolant (private).

See :mod:`~vpf_sym.control._spatial_nd` for the construction: points are folded to
``z = c + |x - c|``; the chart gives a face ``i`` (N of them), N - 1 coordinates ``u_j``
(boxes: the N-D normal coordinates of :class:`~vpf_sym.control._band_chart.BoxChart`; ellipsoids:
rays ``u_j = v_j / v_i``) with analytic gradients, and back the point ``X(i, u, q)``. Each
spatial axis has two pieces of uniform nodes; stencils stay inside a piece.

The weights that blend the gradient across its seams (face seams, piece breaks, level
switches, centre planes; issue #4, sessions 5-7) and the level stencils are in
:mod:`._orthant_blends`; :func:`face_grad` applies the piece blend, :func:`_interp` the level
blend; the compiled one-point sample's glue is :mod:`._orthant_kernel`.

Gamma_delta end (issue #4, session 6). Every level slope ``d/ds`` that :func:`_interp`
returns (each face's, each forced piece's, so both blends inherit it) is floored by
:mod:`._slope_floor`: ``F_s -> -smax(-F_s, -FLOOR r)``, ``r`` the stencil's level secants
under nonnegative C1 hat weights, negative wherever the table columns decrease, so ``Q_n .
e_n > 0`` on box charts (the tangential cubic weights' negative lobes had mixed very unequal
node slopes into a positive one: 6-D ur5 box, ``Q_n`` inward at 243 of 20,000 points on
Gamma_delta), and ``F_s`` bit for bit where it is at least 3/4 of ``r``. (The blend
of level stencils, :mod:`._orthant_blends`, feeds it the blended slope.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vpf_sym.control import _orthant_blends
from vpf_sym.control._grid import _weights, _weights1
from vpf_sym.control._orthant_blends import fold_weights, level_blend, level_start
from vpf_sym.control._slope_floor import floor_slope, hat_rows, secant_rows
from vpf_sym.control.obstacles import Region


@dataclass(frozen=True)
class OrthantChart:
    """Folded chart of one orthant; ``kind`` "box" (``lo, hi, rho, L``) or "ray" (``S``).

    ``breaks`` (N, 3) and ``cells`` (N, 2): the two pieces of each spatial axis."""

    kind: str
    c: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    rho: float
    L: float
    S: np.ndarray
    region: Region
    breaks: np.ndarray
    cells: np.ndarray

    @property
    def dim(self) -> int:
        return len(self.c)

    @property
    def sizes(self) -> np.ndarray:
        return self.cells.sum(axis=1) + 1

    def nodes(self, j: int) -> np.ndarray:
        b, c = self.breaks[j], self.cells[j]
        return np.concatenate([b[0] + (b[1] - b[0]) * np.arange(c[0]) / c[0],
                               b[1] + (b[2] - b[1]) * np.arange(c[1] + 1) / c[1]])

    def weights(self, z: np.ndarray) -> np.ndarray:
        """Face weights ``w`` (m, N) of folded points ``z`` (m, N): boxes ``z - min(z, hi)``,
        ellipsoids ``(z - c) / S``; the face is their first maximum."""
        return z - np.minimum(z, self.hi) if self.kind == "box" else (z - self.c) / self.S

    def coords(self, z: np.ndarray, face: np.ndarray | None = None):
        """Face (m,), chart coordinates ``u`` (m, N-1), ``grad_z u`` (m, N-1, N) and the
        tangent axes (m, N-1) of folded points ``z`` (m, N) (``z >= c``); ``face`` (m,)
        imposes the face (default: the first maximum of :meth:`weights`)."""
        m, n = z.shape
        r = np.arange(m)
        w = self.weights(z)
        y = np.minimum(z, self.hi)
        i = np.argmax(w, axis=1) if face is None else np.asarray(face)
        wi = np.maximum(w[r, i], 1e-300)
        base = np.arange(n - 1)
        cols = base[None] + (base[None] >= i[:, None])  # (m, N-1) tangent axes
        wj = np.take_along_axis(w, cols, axis=1)
        gu = np.zeros((m, n - 1, n))
        rr = r[:, None]
        tt = base[None]
        if self.kind == "box":
            yj = np.take_along_axis(y, cols, axis=1)
            clipped = wj > 0
            u = yj + self.L * np.arctan2(wj, wi[:, None])
            den = np.where(clipped, wj**2 + wi[:, None] ** 2, 1.0)
            gu[rr, tt, cols] = np.where(clipped, self.L * wi[:, None] / den, 1.0)
            gu[rr, tt, i[:, None]] = np.where(clipped, -self.L * wj / den, 0.0)
        else:
            u = wj / wi[:, None]
            gu[rr, tt, cols] = 1.0 / wi[:, None] / self.S[cols]
            gu[rr, tt, i[:, None]] = -wj / wi[:, None] ** 2 / self.S[i][:, None]
        return i, u, gu, cols

    def points(self, i: int, u: np.ndarray, q: float) -> np.ndarray:
        """``X(i, u, q)`` (m, N): the folded point with face ``i``, coordinates ``u`` (m, N-1)
        at level ``q``."""
        n = self.dim
        cols = [j for j in range(n) if j != i]
        if self.kind == "box":
            y = np.empty((len(u), n))
            E = np.empty((len(u), n))
            y[:, i], E[:, i] = self.hi[i], 1.0
            y[:, cols] = np.minimum(u, self.hi[cols])
            E[:, cols] = np.tan((u - y[:, cols]) / self.L)
            E /= np.linalg.norm(E, axis=1)[:, None]
            return y + (self.rho + q) * E
        d = np.empty((len(u), n))
        d[:, i] = 1.0
        d[:, cols] = u
        d *= self.S
        lo, hi = np.zeros(len(u)), np.ones(len(u))
        while True:  # q_n grows along rays from the centre of a convex body
            out = self.region.signed_distance(self.c + hi[:, None] * d) > q
            if np.all(out):
                break
            hi = np.where(out, hi, 2.0 * hi)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            above = self.region.signed_distance(self.c + mid[:, None] * d) > q
            hi, lo = np.where(above, mid, hi), np.where(above, lo, mid)
        return self.c + (0.5 * (lo + hi))[:, None] * d


def slot_stencil1(b: list, cl: list, u: float, piece: int = -1):
    """Scalar :func:`_stencils` on one axis (breaks ``b`` (3,), cells ``cl`` (2,)): first
    node, weights and d/du weights of ``u``; ``piece`` 0 / 1 forces the piece."""
    if piece < 0:
        u = min(max(u, b[0]), b[2])
        k = 1 if u >= b[1] else 0
    else:
        k = piece
        u = min(u, b[2]) if k else max(u, b[0])
    h = (b[k + 1] - b[k]) / cl[k]
    loc = (u - b[k]) / h
    j0 = min(max(math.floor(loc) - 1, 0), cl[k] - 3)
    wt, dwt = _weights1(loc - j0 - 1)
    return j0 + (cl[0] if k else 0), wt, [v / h for v in dwt]


def _stencils(ch: OrthantChart, ax: np.ndarray, u: np.ndarray, piece: np.ndarray | None = None):
    """Node indices, weights and d/du weights (each (m, 4)) of ``u`` (m,) on axes ``ax``;
    ``piece`` (m,) forces the piece (0 / 1; ``u`` then clipped only at that piece's outer
    end: the piece's end cubic continued past the break)."""
    br, cells = ch.breaks[ax], ch.cells[ax]
    if piece is None:
        u = np.clip(u, br[:, 0], br[:, 2])
        k = (u >= br[:, 1]).astype(int)
    else:
        k = np.asarray(piece, int)
        u = np.where(k == 1, np.minimum(u, br[:, 2]), np.maximum(u, br[:, 0]))
    r = np.arange(len(u))
    c = cells[r, k]
    h = (br[r, k + 1] - br[r, k]) / c
    loc = (u - br[r, k]) / h
    j0 = np.clip(np.floor(loc).astype(int) - 1, 0, c - 3)
    w, dw = _weights(loc - j0 - 1)
    off = np.where(k == 1, cells[:, 0], 0)
    return (off + j0)[:, None] + np.arange(4)[None], w, dw / h[:, None]


def _interp(F: np.ndarray, ch: OrthantChart, face, u, cols, s, deriv: bool = True,
            force: tuple[int, np.ndarray] | None = None):
    """Value (m,), chart derivatives (m, N-1) and ``d/ds`` (m,) of the table ``F``
    (N, n^(N-1) flattened, nq); ``force = (t, piece)``: slot ``t`` on that piece (m,)."""
    m, d1 = u.shape
    nmax = int(ch.sizes.max())
    nq = F.shape[-1]
    us = s * (nq - 1)
    iq0 = level_start(us, nq)
    wq, dwq = _weights(us - iq0 - 1)
    idx = (face * nmax**d1 * nq + iq0).reshape([m] + [1] * d1)
    W, DW = [], []
    for t in range(d1):
        forced = force[1] if force is not None and force[0] == t else None
        it, wt, dwt = _stencils(ch, cols[:, t], u[:, t], forced)
        sh = [m] + [1] * d1
        sh[t + 1] = 4
        idx = idx + (it * (nmax ** (d1 - 1 - t) * nq)).reshape(sh)
        W.append(wt)
        DW.append(dwt)
    base = idx
    idx = idx[..., None] + np.arange(4)  # level axis last
    blk = F.reshape(-1)[idx]  # (m, 4, ..., 4)
    W.append(wq)
    DW.append(dwq * (nq - 1))
    # one axis at a time with (value, derivative) weight rows: (m, 2, ..., 2) at the end
    # (a (d1 + 2)-operand einsum per derivative is ~10x slower at N = 6)
    R = blk
    for w, dw in zip(W, DW, strict=True):
        rows = np.stack([w, dw], axis=1) if deriv else w[:, None, :]
        R = np.einsum("ma...,mra->m...r", R, rows)
    R = R.reshape(m, -1)
    if not deriv:
        return R[:, 0], None, None
    ders = [R[:, 1 << (d1 - t)] for t in range(d1 + 1)]  # axis t set to its derivative row
    on, lo, D = level_blend(us, nq)
    if len(on):  # level-blend layers: d/ds from the blended row on five levels
        i5 = base[on][..., None] + (lo - iq0[on]).reshape([-1] + [1] * (d1 + 1)) + np.arange(5)
        Pb = np.einsum("m...a,ma->m...", F.reshape(-1)[i5], D)
        for w in W[:d1]:
            Pb = np.einsum("ma...,ma->m...", Pb, w[on])
        ders[d1] = ders[d1].copy()
        ders[d1][on] = Pb
    # Gamma_delta end: the level slope floored by the nonnegative-weight reference (_slope_floor)
    P = np.einsum("m...a,ma->m...", blk, secant_rows(us, iq0, nq))
    for w in W[:d1]:
        P = np.einsum("ma...,ma->m...", P, hat_rows(w))
    return R[:, 0], np.stack(ders[:d1], axis=1), floor_slope(ders[d1], P)


def face_grad(F: np.ndarray, ch: OrthantChart, z: np.ndarray, face, s, ds_dq, e, sg,
              pw: np.ndarray | None):
    """Face (m,), ``V1n`` (m,), chart coordinates, tangent axes and ``grad V1n`` (m, N) of
    the table ``F`` at folded points ``z`` (m, N) on face ``face`` (m,; None: the chosen
    face): ``F_s s' e + sum_t F_t g_t sg``, slot ``t``'s term blended over the two pieces of
    its axis in a piece-break layer (:mod:`._orthant_blends`; ``pw`` from its ``piece_weights``,
    None for rays) and the one-piece term bit for bit elsewhere."""
    face, u, gu, cols = ch.coords(z, face)
    v1, du, dsv = _interp(F, ch, face, u, cols, s)
    fw = fold_weights(ch, u, cols)  # the slot slopes fade to 0 on the centre planes
    duf = du * fw
    grad = (dsv * ds_dq)[:, None] * e + sg * np.einsum("mt,mtk->mk", duf, gu)
    if pw is None:
        return face, v1, u, cols, grad
    at = np.take_along_axis(pw, cols, axis=1)
    lay = (at > 0) & (at < 1)
    rows = np.flatnonzero(lay.any(axis=1))
    if len(rows) == 0:
        return face, v1, u, cols, grad
    terms = duf[rows][:, :, None] * gu[rows]  # (m', N-1, N) one-piece terms
    dss = dsv[rows].copy()  # d/ds: plus each blended slot's (other piece - chosen) share
    eb = e[rows].copy()  # e_n: likewise, the other piece's normal (its w_j: 0 or z_j - hi_j)
    for t in range(cols.shape[1]):
        on = np.flatnonzero(lay[rows, t])
        if len(on) == 0:
            continue
        ro = rows[on]
        i, j = face[ro], cols[ro, t]
        zj, hj = z[ro, j], ch.hi[j]
        wi = z[ro, i] - np.minimum(z[ro, i], ch.hi[i])
        arc = zj >= hj  # the chosen piece (u_j >= b_1)
        d = zj - hj
        den = d * d + wi * wi
        uo = u[ro].copy()
        uo[:, t] = np.where(arc, zj, hj + ch.L * np.arctan2(d, wi))  # the other piece
        _, dot, dso = _interp(F, ch, i, uo, cols[ro], s[ro], force=(t, (~arc).astype(int)))
        other = dot[:, t]
        aA = at[ro, t]
        bo = np.where(arc, 1.0 - aA, aA)  # weight of the other piece
        dss[on] += bo * (dso - dsv[ro])
        wo = z[ro] - np.minimum(z[ro], ch.hi)
        wo[np.arange(len(ro)), j] = np.where(arc, 0.0, d)
        eo = sg[ro] * wo / np.linalg.norm(wo, axis=1)[:, None]
        ts = np.clip(np.minimum(s[ro], 1.0 - s[ro]) / _orthant_blends.PIECE_END, 0.0, 1.0)
        eb[on] += (bo * (ts * ts * (3.0 - 2.0 * ts)))[:, None] * (eo - e[ro])
        dA, dF = np.where(arc, du[ro, t], other), np.where(arc, other, du[ro, t])
        term = np.zeros((len(ro), ch.dim))
        r = np.arange(len(ro))
        term[r, j] = (1.0 - aA) * dF + aA * dA * (ch.L * wi / den)
        term[r, i] = aA * dA * (-ch.L * d / den)
        terms[on, t] = term * fw[ro, t][:, None]
    grad[rows] = (dss * ds_dq[rows])[:, None] * eb + sg[rows] * terms.sum(axis=1)
    return face, v1, u, cols, grad
