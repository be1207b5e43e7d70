"""SX table lookups of the N-D orthant twin, embedded or gathered for the lean export (private).

The exact table entries that :mod:`~vpf_sym.control._sx_spatial_nd` (the CasADi twin of
``NdSpatialBandField._sample1``; ``Q_n`` of MATH.md [13], issue #4) contracts: a stencil's
``4^(N-1)`` nodes, each level-contracted with the given weight rows (:meth:`_NdTable.level_rows`,
:meth:`_GatherTable.level_rows`; :func:`_table_of` picks one).

Table entries are data: one CasADi ``linear`` interpolant per table over the flat spatial node
index ``((i n + a_0) n + a_1) n + a_2`` evaluated at integers (weights exactly 0 and 1, so the
output is the entry itself), with the ``nq`` levels of that node as its vector output; the four
levels of the stencil are then picked by exact ``if_else`` chains. The ``4^N`` block is
contracted level axis first (64 + 64 four-term dot products for ``N = 4``), so the SX graph
stays small (~10^4 nodes) and the difference to the numeric ``einsum`` is the rounding of the
summation order only.

Lean export (:func:`gather_tables`, used by ``symbolic.export_controller`` for N >=
:data:`LEAN_DIM`): an interpolant's values are constants that CasADi's C code embeds (1.2M
entries at N = 6). Inside ``with gather_tables() as sink`` the lookups of those tables are
instead recorded: each stencil's ``4^N`` flat table indices ``(node n_q + iq + c)`` become SX
expressions of the state and the entries a fresh SX symbol ``vals``; the exporter evaluates
the indices, gathers ``table[index]`` from a table *input* (CasADi MX parametric indexing, the
data passed by pointer) and feeds ``vals``. The arithmetic after the lookup is unchanged, so
the exported values equal the embedded twin's (at N >= ``LEAN_DIM`` the embedded twin adds the
level blend's fifth term after the 4-level sum as the lean one does: bit for bit the same).
The node indices share their prefixes (:func:`_flat_nodes`; the last slot's ``nq`` and ``iq``
folded into its four offsets), which pays for the fifth entry: lean 5-D export of
``tests/validation/export/test_export_spatial_nd5.py``, C file 9.02 MB before the level
blend, 9.07 MB with it (one 5-D box field sample: law 225k -> 251k SX instructions,
indices 128k -> 80k; the embedded 4-D box twin 74k -> 68k).
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator
from dataclasses import dataclass

import casadi as ca
import numpy as np

from vpf_sym.control._sx_spatial import _dot

LEAN_DIM = 5  # N-D tables from this N on are gathered from run-time data in `vpf export`
_SINK: contextvars.ContextVar[list | None] = contextvars.ContextVar("vpf_gather", default=None)


@dataclass(frozen=True)
class Gathered:
    """One recorded table lookup: ``vals = data[idx]`` (both (4^N,)) with ``data`` the flat
    table (levels fastest) of the field array ``source`` (its ``id`` dedups inputs)."""

    name: str
    source: np.ndarray
    idx: ca.SX
    vals: ca.SX

    @property
    def data(self) -> np.ndarray:
        return np.ascontiguousarray(self.source, dtype=float).reshape(-1)


@contextlib.contextmanager
def gather_tables() -> Iterator[list[Gathered]]:
    """Record the lookups of N >= ``LEAN_DIM`` tables (module docstring) into the yielded
    list instead of embedding the tables."""
    sink: list[Gathered] = []
    token = _SINK.set(sink)
    try:
        yield sink
    finally:
        _SINK.reset(token)


class _NdTable:
    """Exact SX lookups of one table ``F`` (N, nmax^(N-1), nq) (levels fastest)."""

    def __init__(self, F: np.ndarray, nmax: int, name: str):
        self.nf, self.nnode, self.nq = F.shape
        self.nmax = nmax
        vals = np.ascontiguousarray(F, dtype=float).reshape(-1)
        grid = [np.arange(self.nf * self.nnode, dtype=float)]
        self.col = ca.interpolant(name, "linear", grid, vals)

    def level_rows(self, face, starts: list, iq, weights: list, extra=None) -> list:
        """``{node: [sum_c F[face, node, iq + c] w[c] for w in weights]}`` over the ``4^(N-1)``
        stencil nodes, in C order of the slot offsets (the level axis contracted first);
        ``extra = (ex, dx)`` (the level blend, :func:`_level_rows`): ``F[face, node, ex] dx``
        in the second row's entry, for N >= ``LEAN_DIM`` added after the 4-level sum as the
        lean export does (:class:`_GatherTable`; bit for bit the same there), below merged
        into that row's spread weights (the same to rounding, at no cost per node)."""
        nq = self.nq
        # the 4 stencil weights spread over the nq levels once (``full[b] = w[b - iq]``, exact
        # zeros elsewhere): each node is then one nq-term dot product, equal bit for bit to the
        # 4-term one of the picked levels (the zero terms add exactly), with no per-node
        # if_else chains (4x fewer instructions per node)
        full = [[_level_weight(iq, b, w, nq) for b in range(nq)] for w in weights]
        split = extra is not None and self.nf >= LEAN_DIM
        if extra is not None:  # dx spread onto level ex (exact zeros elsewhere)
            hot = [ca.if_else(extra[0] == float(b), extra[1], 0.0) for b in range(nq)]
            if not split:  # one nq-term dot with the five nonzero weights (no extra cost)
                full[1] = [full[1][b] + hot[b] for b in range(nq)]
        out = []
        for flat in _flat_nodes(face, starts, self.nmax):
            col = self.col(flat)
            cs = [col[b] for b in range(nq)]
            row = [_dot_n(cs, f) for f in full]
            if split:  # + F[.., ex] dx exactly (a dot with one nonzero): the lean export's
                row[1] = row[1] + _dot_n(cs, hot)  # sum, bit for bit (1/3 more per node)
            out.append(row)
        return out


def _flat_nodes(face, starts: list, nmax: int) -> list:
    """Flat spatial indices ``((face n + s_0 + a_0) n + s_1 + a_1) ...`` of the ``4^(N-1)``
    stencil nodes in C order of the offsets ``a`` (the last fastest), each prefix built once
    (the same operations as per node: the same exact integers, ~3x fewer instructions)."""
    flats = [face]
    for st in starts:
        sv = [st + float(a) for a in range(4)]
        flats = [f * nmax + v for f in flats for v in sv]
    return flats


def _level_weight(iq, b: int, w: list, nq: int):
    """Weight of level ``b`` in the stencil ``iq .. iq + 3`` with weights ``w`` (0 outside)."""
    out = ca.SX(0.0)
    for c in range(4):
        if 0 <= b - c <= nq - 4:
            out = ca.if_else(iq == float(b - c), w[c], out)
    return out


def _dot_n(xs: list, ws: list):
    """``xs @ ws`` left to right, skipping nothing (exact zeros in ``ws`` add exactly)."""
    out = xs[0] * ws[0]
    for a, b in zip(xs[1:], ws[1:], strict=True):
        out = out + a * b
    return out


class _GatherTable:
    """The lookups of one table recorded for the lean export (:func:`gather_tables`)."""

    def __init__(self, F: np.ndarray, nmax: int, name: str, sink: list):
        self.nf, self.nnode, self.nq = F.shape
        self.nmax, self.name, self.F, self.sink = nmax, name, F, sink

    def level_rows(self, face, starts: list, iq, weights: list, extra=None) -> list:
        d1 = len(starts)
        nl = 4 if extra is None else 5  # entries per node: the stencil's levels (+ level ex)
        vals = ca.SX.sym(f"{self.name}_{len(self.sink)}", nl * 4**d1)
        idx, out = [], []
        if extra is not None:
            dex = extra[0] - iq  # the extra level's offset from the stencil's first
        # flat table index of each node's first stencil level: the last slot's nq and iq
        # folded into its four offsets (exact integers: the same values, fewer instructions)
        tail = [(starts[-1] + float(a)) * self.nq + iq for a in range(4)]
        step = float(self.nmax * self.nq)
        heads = _flat_nodes(face, starts[:-1], self.nmax)
        for k, base in enumerate([h * step + v for h in heads for v in tail]):
            idx += [base + float(c) for c in range(4)]
            row = [_dot([vals[nl * k + c] for c in range(4)], w) for w in weights]
            if extra is not None:
                idx.append(base + dex)
                row[1] = row[1] + vals[nl * k + 4] * extra[1]
            out.append(row)
        self.sink.append(Gathered(self.name, self.F, ca.vertcat(*idx), vals))
        return out


def _table_of(F: np.ndarray, nmax: int, name: str, dim: int) -> _NdTable | _GatherTable:
    sink = _SINK.get()
    if sink is not None and dim >= LEAN_DIM:
        return _GatherTable(F, nmax, name, sink)
    return _NdTable(F, nmax, name)
