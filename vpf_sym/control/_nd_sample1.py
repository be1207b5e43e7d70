"""One-point sample path of the N-D orthant table fields (private): ``_sample1``.

The control loop's single-point ``sample`` of
:class:`~vpf_sym.control._spatial_nd.NdSpatialBandField` in plain-float chart and stencil
arithmetic (issue #4; ``Q_n`` of MATH.md [13]): the same interpolant, blends and floor as the
batch path (:mod:`._orthant_chart`, :mod:`._orthant_blends`) with one tensor contraction per
face and piece, used where the compiled kernel (:mod:`._orthant_kernel`) is off or absent and
as its reference. A mixin of the field class (its attributes are the field's).
"""

from __future__ import annotations

import math

import numpy as np

from vpf_sym.control._ellipsoid import ellipsoid_nearest1
from vpf_sym.control._grid import _weights1
from vpf_sym.control._orthant_blends import (
    blend_weight1,
    end_fade1,
    fold_weight1,
    level_rows1,
    level_start1,
    piece_variant1,
    piece_weight1,
)
from vpf_sym.control._orthant_chart import OrthantChart, slot_stencil1
from vpf_sym.control._slope_floor import floor_slope1, hat_row1
from vpf_sym.control._spatial import _qmap1
from vpf_sym.control.fields import C_V1N, FieldSample, _NdLacMixin
from vpf_sym.control.obstacles import Region


class _NdSample1Mixin(_NdLacMixin):
    """``_sample1`` and its per-face helpers for ``NdSpatialBandField`` (module docstring).

    The annotations below declare the field's dataclass fields these methods read (for the
    type checker; the values are the field's)."""

    region: Region
    delta: float
    delta_d: float
    rho: float
    chart: OrthantChart
    F1: np.ndarray
    F2: np.ndarray
    kappa1: float
    kappa2: float
    dim: int

    def _lists(self):
        """Plain-float copies of the chart and the tables as (N, n, ..., n, nq) arrays."""
        got = self.__dict__.get("_fast")
        if got is None:
            ch, n = self.chart, self.dim
            nmax = int(ch.sizes.max())
            got = (ch.c.tolist(), ch.hi.tolist(), ch.S.tolist(), ch.breaks.tolist(),
                   ch.cells.tolist(), self.F1.reshape((n,) + (nmax,) * (n - 1) + (-1,)),
                   self.F2.reshape((n,) + (nmax,) * (n - 1) + (-1,)),
                   "".join(chr(97 + t) for t in range(n)))
            object.__setattr__(self, "_fast", got)
        return got

    def _axes_list(self) -> list[float]:
        return list(self.region.semi_axes)  # type: ignore[attr-defined]

    def _face_slots(self, i: int, w: list, y: list):
        """Face ``i``'s slot slices, slot weight rows (value, d/du) and chart gradients
        ``G`` (N - 1 lists of N, times the slot's fold weight) at one point with face weights
        ``w`` (boxes: ``y``)."""
        c, hi, S, br, cells = self._lists()[:5]
        n, box, L = self.dim, self.chart.kind == "box", self.chart.L
        wi = max(w[i], 1e-300)
        sl: list = [i]
        W2, G = [], []
        for j in range(n):
            if j == i:
                continue
            g = [0.0] * n
            if not box:
                u = w[j] / wi
                g[j], g[i] = 1.0 / wi / S[j], -w[j] / wi**2 / S[i]
            elif w[j] > 0:
                den = w[j] ** 2 + wi**2
                u = y[j] + L * math.atan2(w[j], wi)
                g[j], g[i] = L * wi / den, -L * w[j] / den
            else:
                u, g[j] = y[j], 1.0
            start, wt, dwt = slot_stencil1(br[j], cells[j], u)
            sl.append(slice(start, start + 4))
            W2.append(np.array([wt, dwt]))
            fw = fold_weight1(u, br[j][0], (br[j][1] - br[j][0]) / cells[j][0])
            G.append(g if fw == 1.0 else [v * fw for v in g])  # fold: the slope fades to 0
        return sl, W2, G

    def _face_eval(self, i: int, w: list, y: list, z: list, pw: list | None, iq: int,
                   Wq: np.ndarray, ds_dq: float, e: np.ndarray, sg: list, s: float):
        """Face ``i``'s ``V1n``, ``grad V1n`` (N,), slot slices and weight rows at one point;
        slots whose axis is in a piece-break layer (``pw``: arc weights, boxes) get the
        blend of the two pieces' terms (:func:`~._orthant_chart.face_grad`)."""
        F1, n = self._lists()[5], self.dim
        sl, W2, G = self._face_slots(i, w, y)
        R = _floored(F1[tuple(sl) + (slice(iq, iq + Wq.shape[1]),)], W2, Wq)
        grad = self._face_grad(R, ds_dq, e, G, sg)
        lay = [] if pw is None else [t for t in range(n - 1)
                                     if 0.0 < pw[t if t < i else t + 1] < 1.0]
        if lay and pw is not None:
            hi, br, cells = self._lists()[1], self._lists()[3], self._lists()[4]
            L, wi = self.chart.L, w[i]
            terms = [float(R[1 << (n - 1 - t)]) * np.asarray(G[t]) for t in range(n - 1)]
            dss, eb = float(R[1]), e.copy()  # plus each blended slot's (other - chosen) share
            for t in lay:
                j = t if t < i else t + 1
                arc = z[j] >= hi[j]
                uo = piece_variant1(z[j], hi[j], wi, L, not arc)[0]
                start, wt, dwt = slot_stencil1(br[j], cells[j], uo, 0 if arc else 1)
                slo, W2o = list(sl), list(W2)
                slo[t + 1], W2o[t] = slice(start, start + 4), np.array([wt, dwt])
                Ro = _floored(F1[tuple(slo) + (slice(iq, iq + Wq.shape[1]),)], W2o, Wq)
                other, prim = float(Ro[1 << (n - 1 - t)]), float(R[1 << (n - 1 - t)])
                dA, dF = (prim, other) if arc else (other, prim)
                _, gj, gi = piece_variant1(z[j], hi[j], wi, L, True)
                aA = pw[j]
                bo = 1.0 - aA if arc else aA  # weight of the other piece
                dss += bo * (float(Ro[1]) - float(R[1]))
                wo = list(w)
                wo[j] = 0.0 if arc else z[j] - hi[j]
                nw = math.sqrt(sum(v * v for v in wo))
                eb = eb + (bo * end_fade1(s)) * (np.array([sg[k] * wo[k] / nw
                                                            for k in range(n)]) - e)
                g = [0.0] * n
                g[j] = (1.0 - aA) * dF + aA * dA * gj
                g[i] = aA * dA * gi
                fw = fold_weight1(z[j], br[j][0], (br[j][1] - br[j][0]) / cells[j][0])
                terms[t] = np.asarray(g) * fw
            grad = (dss * ds_dq) * eb + sum(terms) * np.asarray(sg)
        return float(R[0]), grad, sl, W2

    def _face_grad(self, R: np.ndarray, ds_dq: float, e: np.ndarray, G: list,
                   sg: list) -> np.ndarray:
        """``grad V1n = F_s s' e + sum_t F_t (g_t sg)`` from one face's contraction ``R``."""
        n = self.dim
        der = [float(R[1 << (n - 1 - t)]) for t in range(n)]  # one derivative per axis
        grad = (der[-1] * ds_dq) * e
        for t in range(n - 1):
            grad += der[t] * np.asarray(G[t]) * np.asarray(sg)
        return grad

    def _sample1(self, x: np.ndarray) -> FieldSample:
        """One point (1, N), the control loop's case: :meth:`sample` with scalar chart and
        stencil arithmetic and one ``einsum`` for the value and all derivatives."""
        c, hi, S, br, cells, F1, F2, abc = self._lists()
        n, box = self.dim, self.chart.kind == "box"
        xl = x[0].tolist()
        sg = [1.0 if xl[t] >= c[t] else -1.0 for t in range(n)]
        z = [c[t] + abs(xl[t] - c[t]) for t in range(n)]
        y = [min(z[t], hi[t]) for t in range(n)]
        w = [z[t] - y[t] for t in range(n)] if box else [(z[t] - c[t]) / S[t] for t in range(n)]
        if box and any(v > 0 for v in w):  # outside the box: q_n, e_n from w = z - clip(z)
            dist = math.sqrt(sum(v * v for v in w))
            q, e = dist - self.rho, np.array([sg[t] * w[t] / dist for t in range(n)])
        elif box:
            d, _, en = self.region.closest(x)
            q, e = float(d[0]) - self.rho, en[0]
        else:
            q, el = ellipsoid_nearest1([xl[t] - c[t] for t in range(n)], self._axes_list())
            e = np.asarray(el)
        i = max(range(n), key=w.__getitem__)
        s, ds_dq = _qmap1(q, 0.0, self.delta, self.kappa1)
        nq = F1.shape[-1]
        us = s * (nq - 1)
        iq, Wq = level_rows1(us, nq)  # (3, 5) on levels iq .. iq + 4 in a level-blend layer
        pw = None
        if box:  # piece breaks: arc weights per axis (_orthant_blends.piece_weights)
            r = math.sqrt(sum(v * v for v in w))
            pw = [piece_weight1(z[t] - hi[t], r) for t in range(n)]
        v1, grad, sl, W2 = self._face_eval(i, w, y, z, pw, iq, Wq, ds_dq, e, sg, s)
        # face seams: partition of unity over the faces (_orthant_blends docstring)
        ak = [0.0 if k == i else blend_weight1(w[k], w[i]) for k in range(n)]
        if any(a > 0 for a in ak):
            tot, asum = np.zeros(n), 0.0
            for k in range(n):
                if k == i:
                    tot += grad
                    asum += 1.0
                elif ak[k] > 0:
                    tot += ak[k] * self._face_eval(k, w, y, z, pw, iq, Wq, ds_dq, e, sg, s)[1]
                    asum += ak[k]
            grad = tot / asum
        gn = float(np.sqrt(grad @ grad))
        Qn = (-grad / gn if gn > 1e-12 else e)[None]
        if q <= self.delta_d:
            v2 = 1.0
        elif q >= self.delta:
            v2 = 0.0
        else:
            s2 = _qmap1(q, self.delta_d, self.delta, self.kappa2)[0]
            nq2 = F2.shape[-1]
            us2 = s2 * (nq2 - 1)
            iq2 = level_start1(us2, nq2)
            ws = [m[0] for m in W2] + [np.array(_weights1(us2 - iq2 - 1)[0])]
            blk2 = F2[tuple(sl) + (slice(iq2, iq2 + 4),)]
            v2 = float(_contract(blk2, [w[None] for w in ws]).ravel()[0])
            v2 = min(max(v2, 0.0), 1.0)
        qa = np.array([q])
        qt, chi, eta = self._lac_eval(x, Qn, qa)
        return FieldSample(qa, Qn, np.array([v2]), np.array([min(max(2.0 * v1 / C_V1N, 0.0),
                                                                 1.0)]), qt, chi, eta)


def _floored(blk: np.ndarray, W2: list, Wq: np.ndarray) -> np.ndarray:
    """One face's (or piece's) contraction ``R`` (2^N,) of the stencil block ``blk`` with the
    slot rows ``W2`` (value, d/du) and the level rows ``Wq[:2]``, its level slope ``R[1]``
    floored by the reference of ``Wq[2]`` and the slots' hat rows (:mod:`._slope_floor`)."""
    R = _contract(blk, W2 + [Wq[:2]]).ravel()
    ref = _contract(blk, [np.array([hat_row1(w[0])]) for w in W2] + [Wq[2:]]).ravel()[0]
    R[1] = floor_slope1(float(R[1]), float(ref))
    return R


def _contract(blk: np.ndarray, W: list) -> np.ndarray:
    """``R[a, b, ...] = sum blk[i, j, ...] W[0][a, i] W[1][b, j] ...`` for a (4,)^k block and
    (r, 4) weight rows, one axis at a time (a single k-operand einsum is ~100x slower at
    k = 6)."""
    R = blk
    for w in W:
        R = np.tensordot(R, w, axes=([0], [1]))  # contracted axis leaves, new axis at the end
    return R
