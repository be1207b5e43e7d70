"""Tensor-product 4-point Lagrange interpolation on a (periodic s) x (bounded q) grid (private).

Values are reproduced exactly at the nodes (so Dirichlet data on the grid lines ``q = 0`` and
``q = delta`` is exact), the interpolant is continuous, and its error is ``O(h^4)`` for values
and ``O(h^3)`` for first derivatives. All fields of one grid are evaluated in one pass.

:func:`switch1` / :func:`switch` (used by the 3-D band tables only, not by these 2-D grids):
the stencil of a uniform piece with slope weights blended across the nodes where the 4-point
start switches, which makes the interpolant's gradient continuous there.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np


def _weights1(u: float) -> tuple[list[float], list[float]]:
    """Scalar version of :func:`_weights` (single-point fast path)."""
    u2, u3 = u * u, u * u * u
    return (
        [(-u3 + 3 * u2 - 2 * u) / 6, (u3 - 2 * u2 - u + 2) / 2, (-u3 + u2 + 2 * u) / 2,
         (u3 - u) / 6],
        [(-3 * u2 + 6 * u - 2) / 6, (3 * u2 - 4 * u - 1) / 2, (-3 * u2 + 2 * u + 2) / 2,
         (3 * u2 - 1) / 6],
    )


def _weights(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lagrange weights (m, 4) and their derivatives for nodes at -1, 0, 1, 2."""
    u2, u3 = u * u, u * u * u
    w = np.stack(
        [(-u3 + 3 * u2 - 2 * u) / 6, (u3 - 2 * u2 - u + 2) / 2, (-u3 + u2 + 2 * u) / 2,
         (u3 - u) / 6],
        axis=1,
    )
    dw = np.stack(
        [(-3 * u2 + 6 * u - 2) / 6, (3 * u2 - 4 * u - 1) / 2, (-3 * u2 + 2 * u + 2) / 2,
         (3 * u2 - 1) / 6],
        axis=1,
    )
    return w, dw


@dataclass(frozen=True)
class PeriodicGrid:
    """Fields ``F`` (nf, ns, nq) at ``s_i = i hs`` (period ``ns hs``), ``q_j = q0 + j hq``."""

    F: np.ndarray
    hs: float
    q0: float
    hq: float

    @property
    def period(self) -> float:
        return self.hs * self.F.shape[1]

    def __call__(self, s, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Values, d/ds and d/dq (each (nf, m)) at parameters ``s`` (m,), ``q`` (m,)."""
        _, ns, nq = self.F.shape
        us = np.mod(np.asarray(s, dtype=float), self.period) / self.hs
        i = np.floor(us).astype(int)
        ws, dws = _weights(us - i)
        uq = (np.clip(np.asarray(q, dtype=float), self.q0, self.q0 + (nq - 1) * self.hq)
              - self.q0) / self.hq
        j0 = np.clip(np.floor(uq).astype(int) - 1, 0, nq - 4)
        wq, dwq = _weights(uq - j0 - 1)
        ii = np.mod(i[:, None] + np.arange(-1, 3)[None], ns)  # (m, 4)
        jj = j0[:, None] + np.arange(4)[None]
        block = self.F[:, ii[:, :, None], jj[:, None, :]]  # (nf, m, 4, 4)
        val = np.einsum("fmab,ma,mb->fm", block, ws, wq)
        ds = np.einsum("fmab,ma,mb->fm", block, dws, wq) / self.hs
        dq = np.einsum("fmab,ma,mb->fm", block, ws, dwq) / self.hq
        return val, ds, dq


@dataclass(frozen=True)
class PiecewiseGrid:
    """Like :class:`PeriodicGrid` but the periodic ``s`` axis is split at ``breaks`` (k+1,)
    into pieces with ``cells`` (k,) uniform cells each; stencils never cross a break (the map
    ``(s, q) -> x`` of a line-arc curve has a kink in ``s`` there). Nodes (n,) are the piece
    starts and interior nodes, in order; the node after the last is node 0 (periodic)."""

    F: np.ndarray  # (nf, n, nq)
    breaks: np.ndarray
    cells: np.ndarray
    q0: float
    hq: float

    @property
    def offsets(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.cells)]).astype(int)

    @staticmethod
    def nodes(breaks: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """Parameters (n,) of the nodes."""
        return np.concatenate([
            breaks[k] + (breaks[k + 1] - breaks[k]) * np.arange(c) / c
            for k, c in enumerate(cells)
        ])

    def __call__(self, s, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        _, n, nq = self.F.shape
        br = self.breaks
        s = np.mod(np.asarray(s, dtype=float), br[-1])
        k = np.clip(np.searchsorted(br, s, side="right") - 1, 0, len(self.cells) - 1)
        c = self.cells[k]
        h = (br[k + 1] - br[k]) / c
        u = (s - br[k]) / h
        j0 = np.clip(np.floor(u).astype(int) - 1, 0, c - 3)
        ws, dws = _weights(u - j0 - 1)
        ii = np.mod(self.offsets[k][:, None] + j0[:, None] + np.arange(4)[None], n)
        uq = (np.clip(np.asarray(q, dtype=float), self.q0, self.q0 + (nq - 1) * self.hq)
              - self.q0) / self.hq
        jq = np.clip(np.floor(uq).astype(int) - 1, 0, nq - 4)
        wq, dwq = _weights(uq - jq - 1)
        jj = jq[:, None] + np.arange(4)[None]
        block = self.F[:, ii[:, :, None], jj[:, None, :]]  # (nf, m, 4, 4)
        bw = np.einsum("fmab,mb->fma", block, wq)
        val = np.einsum("fma,ma->fm", bw, ws)
        ds = np.einsum("fma,ma->fm", bw, dws) / h
        dq = np.einsum("fmab,ma,mb->fm", block, ws, dwq) / self.hq
        return val, ds, dq

    def eval1(self, s: float, q: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Single point: values, d/ds, d/dq, each (nf,)."""
        _, n, nq = self.F.shape
        cache = self.__dict__.get("_lists")
        if cache is None:
            cache = (self.breaks.tolist(), self.cells.tolist(), self.offsets.tolist())
            object.__setattr__(self, "_lists", cache)
        br, cells, offs = cache
        s = s % br[-1]
        k = min(max(bisect.bisect_right(br, s) - 1, 0), len(cells) - 1)
        c = cells[k]
        h = (br[k + 1] - br[k]) / c
        u = (s - br[k]) / h
        j0 = min(max(math.floor(u) - 1, 0), c - 3)
        ws, dws = _weights1(u - j0 - 1)
        i0 = offs[k] + j0
        uq = (min(max(q, self.q0), self.q0 + (nq - 1) * self.hq) - self.q0) / self.hq
        jq = min(max(math.floor(uq) - 1, 0), nq - 4)
        wq, dwq = _weights1(uq - jq - 1)
        if i0 + 4 <= n:
            block = self.F[:, i0 : i0 + 4, jq : jq + 4]
        else:
            block = self.F[:, np.arange(i0, i0 + 4) % n, jq : jq + 4]
        vals, dss, dqs = [], [], []
        for rows in block.tolist():  # nf blocks of 4 x 4, plain floats: faster than numpy here
            r = [sum(a * b for a, b in zip(row, wq, strict=True)) for row in rows]
            rd = [sum(a * b for a, b in zip(row, dwq, strict=True)) for row in rows]
            vals.append(sum(a * b for a, b in zip(r, ws, strict=True)))
            dss.append(sum(a * b for a, b in zip(r, dws, strict=True)) / h)
            dqs.append(sum(a * b for a, b in zip(rd, ws, strict=True)) / self.hq)
        val, ds, dq = np.array(vals), np.array(dss), np.array(dqs)
        return val, ds, dq


SWITCH = 0.25  # half-width (node units) of the switching-node layer of :func:`switch1`; 0: off


def switch1(loc: float, j0: int, c: int, w: list, dw: list):
    """Stencil of a uniform piece of ``c`` cells at local coordinate ``loc`` (node units), C1
    across the nodes where the 4-point start ``j0 = clip(floor(loc) - 1, 0, c - 3)`` switches.

    At a switching node ``l`` (2 <= l <= c - 2) both stencils ``l - 2 ..`` and ``l - 1 ..``
    give the node's value but different slopes. In the layer ``|loc - l| < SWITCH`` the slope
    weights become the smoothstep blend (weight of the right stencil ``smoothstep((loc - l +
    SWITCH) / (2 SWITCH))``, 1/2 at the node) of both stencils' slope weights, on the five
    nodes ``l - 2 .. l + 2``; the value weights stay the chosen stencil's (zero padded).

    Args:
        loc, j0, c: local coordinate, chosen start and cell count of the piece.
        w, dw: the chosen stencil's value and d/dloc weights (4 lists).

    Returns:
        ``(start, w, dw)`` with 4 weights (outside the layers: the inputs) or 5 (inside).
    """
    if c < 4 or SWITCH <= 0:  # 3 cells: one cubic, no switch
        return j0, w, dw
    lo = math.floor(loc + 0.5)
    if lo < 2 or lo > c - 2 or not abs(loc - lo) < SWITCH:
        return j0, w, dw
    wl, dwl = _weights1(loc - (lo - 2) - 1)
    wr, dwr = _weights1(loc - (lo - 1) - 1)
    t = min(max((loc - lo + SWITCH) / (2.0 * SWITCH), 0.0), 1.0)
    b = t * t * (3.0 - 2.0 * t)
    w5 = wl + [0.0] if loc < lo else [0.0] + wr
    dl, dr = dwl + [0.0], [0.0] + dwr
    return lo - 2, w5, [(1.0 - b) * dl[k] + b * dr[k] for k in range(5)]


def switch(loc: np.ndarray, j0: np.ndarray, c, w: np.ndarray, dw: np.ndarray):
    """:func:`switch1` for arrays (m,): start (m,), weights and d/dloc weights (m, 5) (the
    chosen 4-point stencil zero padded outside the layers; ``SWITCH = 0``: (m, 4), unchanged)."""
    if SWITCH <= 0:
        return j0, w, dw
    m = len(loc)
    lo = np.floor(loc + 0.5)
    on = (lo >= 2) & (lo <= np.asarray(c) - 2) & (np.abs(loc - lo) < SWITCH)
    start = np.where(on, lo - 2, j0).astype(int)
    w5 = np.zeros((m, 5))
    dw5 = np.zeros((m, 5))
    w5[:, :4], dw5[:, :4] = w, dw
    k = np.flatnonzero(on)
    if len(k):
        lk, xk = lo[k], loc[k]
        wl, dwl = _weights(xk - (lk - 2) - 1)
        wr, dwr = _weights(xk - (lk - 1) - 1)
        t = np.clip((xk - lk + SWITCH) / (2.0 * SWITCH), 0.0, 1.0)
        b = (t * t * (3.0 - 2.0 * t))[:, None]
        left = (xk < lk)[:, None]
        z = np.zeros((len(k), 1))
        w5[k] = np.where(left, np.hstack([wl, z]), np.hstack([z, wr]))
        dw5[k] = (1.0 - b) * np.hstack([dwl, z]) + b * np.hstack([z, dwr])
    return start, w5, dw5
