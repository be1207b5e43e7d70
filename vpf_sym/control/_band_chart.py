"""Charts of a 3-D band for tabulated BEM fields (private): box normal coordinates, ellipsoid rays.

A chart gives every band point ``x`` a face ``f`` in 0..5 (axis ``i = f // 2``, sign ``+`` for
even ``f``), two chart coordinates ``u = (u_j, u_k)`` along the face's tangent axes
``j, k = (i + 1) % 3, (i + 2) % 3``, their gradients, and the band coordinate ``q``; and back,
the point ``X(f, u, q)``. Each chart axis is split into three pieces with uniform nodes
(:class:`Axis`) so that interpolation stencils never straddle a line where the map
``(u, q) -> x`` has a curvature jump.

* :class:`BoxChart` (``Gamma`` = box ``[lo, hi]`` inflated by ``rho > 0``): exact normal
  coordinates. With ``y = clip(x, lo, hi)``, ``w = x - y``, ``q = |w| - rho``, ``e = w/|w|``,
  face axis ``i = argmax |w_i|``, and per tangent axis ``u_j = y_j + L atan2(w_j, |w_i|)``: the
  pieces of axis ``j`` are the arc ``[lo_j - L pi/4, lo_j]``, the flat ``[lo_j, hi_j]`` and the
  arc ``[hi_j, hi_j + L pi/4]``; on the corner pieces this is the equiangular cubed sphere.
  ``L = rho + delta/2`` only scales the arc pieces (node spacing); breaks are nodes.
* :class:`RayChart` (ellipsoid): the cube-sphere chart of rays from the centre,
  ``u = z_j / |z_i|`` with ``z = (x - c)/s``; ``X(f, u, q)`` = the point of that ray at level
  ``q`` (bisection: ``q_n`` grows along rays from the centre of a convex body).

Both charts are mirror-symmetric about the centre of the (axis-aligned) obstacle: the node set
of every table maps onto itself under the 8 reflections, which the field builder exploits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vpf_sym.control._ellipsoid import ellipsoid_nearest1
from vpf_sym.control._grid import _weights, _weights1, switch, switch1
from vpf_sym.control.obstacles import Region

FACE_AXES = [(0, 1, 2), (1, 2, 0), (2, 0, 1)]  # (normal axis i, chart axes j, k)


@dataclass(frozen=True)
class Axis:
    """Three pieces ``[b0, b1], [b1, b2], [b2, b3]`` with ``cells`` (3,) uniform cells each
    (>= 3: one cubic stencil fits a piece). Nodes: ``sum(cells) + 1``, breaks included.
    ``smooth``: the chart map is smooth across the breaks and the node spacing the same in
    all pieces (ray charts), so stencils treat the axis as one uniform piece (its breaks are
    then ordinary nodes, blended where the stencil switches like any other)."""

    breaks: np.ndarray  # (4,)
    cells: np.ndarray  # (3,) int
    smooth: bool = False

    @property
    def pieces(self) -> list[tuple[float, float, int, int]]:
        """Per piece: start, node spacing, cells, first node index (cached; plain numbers).
        A ``smooth`` axis: the whole axis, the same for the three pieces."""
        p = self.__dict__.get("_pieces")
        if p is None:
            b, c = self.breaks.tolist(), self.cells.tolist()
            if self.smooth:
                n = sum(c)
                p = [(b[0], (b[3] - b[0]) / n, n, 0)] * 3
            else:
                p = [(b[k], (b[k + 1] - b[k]) / c[k], c[k], sum(c[:k])) for k in range(3)]
            object.__setattr__(self, "_pieces", p)
        return p

    @property
    def nodes(self) -> np.ndarray:
        b, c = self.breaks, self.cells
        return np.concatenate([b[k] + (b[k + 1] - b[k]) * np.arange(c[k]) / c[k]
                               for k in range(3)] + [b[3:]])

    @property
    def size(self) -> int:
        return int(self.cells.sum()) + 1


def stencils(axes: list[Axis], ax: np.ndarray, u: np.ndarray, piece: np.ndarray | None = None):
    """Node indices (m, 4), weights (m, 4) and d/du weights (m, 4) of ``u`` (m,) on axis
    ``axes[ax]`` (piecewise cubic Lagrange, stencils inside one piece). ``piece`` (m,) in
    0..2 forces the piece (``u`` unclipped: that piece's end cubic continued past its break,
    for the piece-break blend of :mod:`~vpf_sym.control._band_seams`)."""
    if piece is None:
        br = np.stack([a.breaks for a in axes])[ax]  # (m, 4)
        u = np.clip(u, br[:, 0], br[:, 3])
    k = pieces(axes, ax, u) if piece is None else np.asarray(piece, dtype=int)
    pc = np.array([a.pieces for a in axes])[ax, k]  # (m, 4): start, spacing, cells, offset
    c, off = pc[:, 2].astype(int), pc[:, 3].astype(int)
    h = pc[:, 1]
    loc = (u - pc[:, 0]) / h
    j0 = np.clip(np.floor(loc).astype(int) - 1, 0, c - 3)
    w, dw = _weights(loc - j0 - 1)
    j0, w, dw = switch(loc, j0, c, w, dw)  # C1 across switching nodes: 5 weights
    idx = (off + j0)[:, None] + np.arange(w.shape[1])[None]
    last = np.array([a.size - 1 for a in axes])[ax][:, None]
    return np.minimum(idx, last), w, dw / h[:, None]  # (a zero weight's node past the end)


def axis_lists(axis: Axis) -> tuple[list[float], list[int]]:
    """``(breaks, cells)`` of ``axis`` as plain lists (cached on the instance)."""
    br = axis.__dict__.get("_br")
    if br is None:
        br = (axis.breaks.tolist(), axis.cells.tolist())
        object.__setattr__(axis, "_br", br)
    return br


def pieces(axes: list[Axis], ax: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Pieces 0..2 (m,) of ``u`` (m,) on axes ``axes[ax]`` (:func:`piece1` for arrays)."""
    br = np.stack([a.breaks for a in axes])[ax]  # (m, 4)
    uc = np.clip(u, br[:, 0], br[:, 3])
    return (uc >= br[:, 1]).astype(int) + (uc >= br[:, 2]).astype(int)


def piece1(axis: Axis, u: float) -> int:
    """Piece 0..2 of ``u`` on ``axis`` (as :func:`stencil1` chooses it)."""
    b = axis_lists(axis)[0]
    u = min(max(u, b[0]), b[3])
    return int(u >= b[1]) + int(u >= b[2])


def stencil1(axis: Axis, u: float, piece: int = -1) -> tuple[int, list[float], list[float]]:
    """Single-point :func:`stencils`: first node index, weights, d/du weights (plain floats);
    ``piece`` >= 0 forces the piece (``u`` unclipped, as ``stencils(piece=...)``)."""
    b = axis_lists(axis)[0]
    if piece < 0:
        u = min(max(u, b[0]), b[3])
        k = (u >= b[1]) + (u >= b[2])
    else:
        k = piece
    bk, h, c, off = axis.pieces[k]
    loc = (u - bk) / h
    j0 = min(max(math.floor(loc) - 1, 0), c - 3)
    w, dw = _weights1(loc - j0 - 1)
    j0, w, dw = switch1(loc, j0, c, w, dw)  # C1 across switching nodes: 5 weights there
    return off + j0, w, [d / h for d in dw]


def _piece_cells(length: float, h: float) -> int:
    return max(3, int(np.ceil(length / h - 1e-9)))


@dataclass(frozen=True)
class BoxChart:
    """Normal coordinates of the box ``[lo, hi]`` inflated by ``rho`` (see module docstring)."""

    lo: np.ndarray
    hi: np.ndarray
    rho: float
    L: float

    @property
    def center(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)

    def axes(self, h: float, arc_cells: int) -> list[Axis]:
        """Per spatial axis: flat piece with cells of about ``h``, arcs with ``arc_cells``."""
        out = []
        a = self.L * np.pi / 4
        for j in range(3):
            lo, hi = self.lo[j], self.hi[j]
            out.append(Axis(np.array([lo - a, lo, hi, hi + a]),
                            np.array([arc_cells, _piece_cells(hi - lo, h), arc_cells])))
        return out

    def coords(self, x: np.ndarray, q: np.ndarray, axis: np.ndarray | None = None):
        """Face (m,), ``u`` (m, 2), ``grad u`` (m, 2, 3) of band points ``x`` (m, 3); ``axis``
        (m,) forces the face's normal axis (that face's chart continued past its seams, for
        the face-seam blend of :mod:`~vpf_sym.control._band_faces`)."""
        y = np.clip(x, self.lo, self.hi)
        w = x - y
        r = np.arange(len(x))
        i = np.argmax(np.abs(w), axis=1) if axis is None else np.asarray(axis, dtype=int)
        wi = w[r, i]
        sg = np.where(wi < 0, -1.0, 1.0)
        awi = np.maximum(np.abs(wi), 1e-300)
        face = 2 * i + (sg < 0)
        u = np.empty((len(x), 2))
        gu = np.zeros((len(x), 2, 3))
        for t in range(2):
            j = (i + 1 + t) % 3
            wj = w[r, j]
            clipped = wj != 0
            u[:, t] = y[r, j] + self.L * np.arctan2(wj, awi)
            den = np.where(clipped, wj**2 + awi**2, 1.0)
            gu[r, t, j] = np.where(clipped, self.L * awi / den, 1.0)
            gu[r, t, i] = np.where(clipped, -self.L * wj * sg / den, 0.0)
        return face, u, gu

    def level_normal(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``q_n`` (m,) of Gamma and its gradient ``e_n`` (m, 3) at points outside the box."""
        w = x - np.clip(x, self.lo, self.hi)
        d = np.linalg.norm(w, axis=1)
        return d - self.rho, w / np.maximum(d, 1e-300)[:, None]

    def coords1(self, x: list[float], axis: int = -1):
        """Single point: ``(q_n + rho, e, face, u_a, u_b, grad u_a, grad u_b)`` (floats/lists);
        ``axis`` >= 0 forces the normal axis (as :meth:`coords`)."""
        lo, hi = self.lo_list
        y = [min(max(x[t], lo[t]), hi[t]) for t in range(3)]
        w = [x[t] - y[t] for t in range(3)]
        aw = [abs(v) for v in w]
        if axis >= 0:
            i = axis
        else:
            i = 0 if aw[0] >= aw[1] and aw[0] >= aw[2] else (1 if aw[1] >= aw[2] else 2)
        sg = -1.0 if w[i] < 0 else 1.0
        awi = max(aw[i], 1e-300)
        dist = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
        e = [v / dist for v in w] if dist > 0 else [1.0, 0.0, 0.0]
        out = []
        for t in (1, 2):
            j = (i + t) % 3
            g = [0.0, 0.0, 0.0]
            if w[j] != 0:
                den = w[j] ** 2 + awi**2
                g[j] = self.L * awi / den
                g[i] = -self.L * w[j] * sg / den
            else:
                g[j] = 1.0
            out.append((y[j] + self.L * math.atan2(w[j], awi), g))
        return dist, e, 2 * i + (sg < 0), out[0][0], out[1][0], out[0][1], out[1][1]

    @property
    def lo_list(self) -> tuple[list[float], list[float]]:
        c = self.__dict__.get("_lists")
        if c is None:
            c = (self.lo.tolist(), self.hi.tolist())
            object.__setattr__(self, "_lists", c)
        return c

    def points(self, face: int, u: np.ndarray, q) -> np.ndarray:
        """``X(face, u, q)`` (m, 3) for chart coordinates ``u`` (m, 2) and levels ``q``
        (scalar or (m,))."""
        i, j, k = FACE_AXES[face // 2]
        sg = -1.0 if face % 2 else 1.0
        y = np.empty((len(u), 3))
        e = np.empty((len(u), 3))
        y[:, i] = self.lo[i] if sg < 0 else self.hi[i]
        e[:, i] = sg
        for t, ax in enumerate((j, k)):
            v = u[:, t]
            lo, hi = self.lo[ax], self.hi[ax]
            y[:, ax] = np.clip(v, lo, hi)
            e[:, ax] = np.tan((v - y[:, ax]) / self.L)
        e /= np.linalg.norm(e, axis=1)[:, None]
        return y + (self.rho + np.asarray(q, dtype=float).reshape(-1, 1)) * e


@dataclass(frozen=True)
class RayChart:
    """Cube-sphere chart of rays from ``c`` with scale ``s`` (ellipsoids, see module doc)."""

    region: Region
    c: np.ndarray
    s: np.ndarray

    @property
    def center(self) -> np.ndarray:
        return self.c

    def coords(self, x: np.ndarray, q: np.ndarray, axis: np.ndarray | None = None):
        """As :meth:`BoxChart.coords` (``axis`` forces the face's normal axis)."""
        z = (x - self.c) / self.s
        r = np.arange(len(z))
        i = np.argmax(np.abs(z), axis=1) if axis is None else np.asarray(axis, dtype=int)
        zi = z[r, i]
        sg = np.where(zi < 0, -1.0, 1.0)
        zi = np.where(np.abs(zi) > 1e-300, zi, 1.0)  # the centre itself (deep inside A)
        face = 2 * i + (sg < 0)
        u = np.empty((len(z), 2))
        gu = np.zeros((len(z), 2, 3))
        for t in range(2):
            j = (i + 1 + t) % 3
            u[:, t] = z[r, j] / np.abs(zi)
            # grad (z_j / |z_i|) = (e_j / |z_i| - z_j sg e_i / z_i^2) / s
            gu[r, t, j] = 1.0 / np.abs(zi) / self.s[j]
            gu[r, t, i] = -z[r, j] * sg / zi**2 / self.s[i]
        return face, u, gu

    def level_normal(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``q_n`` (m,) and ``e_n`` (m, 3) of the ellipsoid."""
        q, _, e = self.region.closest(x)
        return q, e

    def coords1(self, x: list[float], axis: int = -1):
        """Single point: ``(q_n, e_n, face, u_a, u_b, grad u_a, grad u_b)`` (floats/lists) for
        an ellipsoid: the nearest point by the scalar form of
        :func:`~vpf_sym.control._ellipsoid.ellipsoid_nearest1`; ``axis`` >= 0 forces the
        normal axis."""
        c, s = self.lists
        a = self.region.semi_axes  # type: ignore[attr-defined]
        y = [x[t] - c[t] for t in range(3)]
        q, e = ellipsoid_nearest1(y, list(a))
        return (q, e, *self.rays1(x, axis))

    def rays1(self, x: list[float], axis: int = -1):
        """The chart part of :meth:`coords1`: ``(face, u_a, u_b, grad u_a, grad u_b)``."""
        c, s = self.lists
        zs = [(x[t] - c[t]) / s[t] for t in range(3)]
        az = [abs(v) for v in zs]
        if axis >= 0:
            i = axis
        else:
            i = 0 if az[0] >= az[1] and az[0] >= az[2] else (1 if az[1] >= az[2] else 2)
        sg = -1.0 if zs[i] < 0 else 1.0
        zi = zs[i] if abs(zs[i]) > 1e-300 else 1.0
        out = []
        for t in (1, 2):
            j = (i + t) % 3
            g = [0.0, 0.0, 0.0]
            g[j] = 1.0 / abs(zi) / s[j]
            g[i] = -zs[j] * sg / zi**2 / s[i]
            out.append((zs[j] / abs(zi), g))
        return 2 * i + (sg < 0), out[0][0], out[1][0], out[0][1], out[1][1]

    @property
    def lists(self) -> tuple[list[float], list[float]]:
        cached = self.__dict__.get("_lists")
        if cached is None:
            cached = (self.c.tolist(), self.s.tolist())
            object.__setattr__(self, "_lists", cached)
        return cached

    def points(self, face: int, u: np.ndarray, q) -> np.ndarray:
        """``X(face, u, q)`` (m, 3): the point of the ray at level ``q`` (scalar or (m,)).

        ``q_n`` grows monotonically along the ray (convex body): 12 bisection halvings
        bracket the level, then safeguarded Newton steps (``d q_n / dt = e_n . d``) converge
        to rounding."""
        i, j, k = FACE_AXES[face // 2]
        z = np.empty((len(u), 3))
        z[:, i] = -1.0 if face % 2 else 1.0
        z[:, j], z[:, k] = u[:, 0], u[:, 1]
        d = self.s * z
        q = np.broadcast_to(np.asarray(q, dtype=float), (len(z),))
        lo = np.zeros(len(z))
        hi = np.ones(len(z))
        while True:  # grow until every ray is beyond the level
            out = self.region.signed_distance(self.c + hi[:, None] * d)
            if np.all(out > q):
                break
            hi = np.where(out > q, hi, 2.0 * hi)
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            above = self.region.signed_distance(self.c + mid[:, None] * d) > q
            hi, lo = np.where(above, mid, hi), np.where(above, lo, mid)
        t = 0.5 * (lo + hi)
        for _ in range(8):
            qn, _, e = self.region.closest(self.c + t[:, None] * d)
            slope = np.sum(e * d, axis=1)
            step = np.where(slope > 0, (qn - q) / np.maximum(slope, 1e-300), 0.0)
            t = np.clip(t - step, lo, hi)
            above = qn > q
            hi, lo = np.where(above, np.minimum(hi, t + step), hi), \
                np.where(above, lo, np.maximum(lo, t + step))
        return self.c + t[:, None] * d


def level_mesh(chart, axes: list[Axis], q: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed triangle mesh (vertices, faces) of the level ``q_n = q`` on the chart nodes of
    ``axes``, counter-clockwise seen from outside (the centre is inside a convex level).

    The flat triangles of a convex level lie inside it (their centroids by ``c ~ h^2 / 8R``);
    each vertex is moved out along ``e_n`` by 3/4 of the mean centroid gap of its triangles,
    which for a quadratic surface is the mean gap over a triangle: the mesh then straddles the
    level instead of cutting inside it (the P0 BEM's geometric error drops from ``O(h^2 / R)``
    one-sided to its centred residual)."""
    keys: dict = {}
    verts: list = []
    scale = float(np.max(np.abs(chart.points(0, np.zeros((1, 2)), q)))) * 4.0 + 1.0
    tris: list = []
    for f in range(6):
        _, j, k = FACE_AXES[f // 2]
        ua, ub = axes[j].nodes, axes[k].nodes
        A, B = np.meshgrid(ua, ub, indexing="ij")
        X = chart.points(f, np.stack([A.ravel(), B.ravel()], axis=1), q)
        flat = np.empty(len(X), dtype=int)
        for n, p in enumerate(np.round(X / scale * 1e9).astype(np.int64)):
            key = tuple(p)
            if key not in keys:
                keys[key] = len(verts)
                verts.append(X[n])
            flat[n] = keys[key]
        idx = flat.reshape(len(ua), len(ub))
        for a in range(len(ua) - 1):
            for b in range(len(ub) - 1):
                v00, v10, v01, v11 = idx[a, b], idx[a + 1, b], idx[a, b + 1], idx[a + 1, b + 1]
                # split along the shorter diagonal (better triangles on the graded arcs)
                d1 = np.sum((X[a * len(ub) + b] - X[(a + 1) * len(ub) + b + 1]) ** 2)
                d2 = np.sum((X[(a + 1) * len(ub) + b] - X[a * len(ub) + b + 1]) ** 2)
                tris += ([(v00, v10, v11), (v00, v11, v01)] if d1 <= d2
                         else [(v00, v10, v01), (v10, v11, v01)])
    V = np.array(verts)
    F = np.array(tris)
    gap = q - chart.level_normal(V[F].mean(axis=1))[0]  # >= 0: centroid inside the level
    acc = np.zeros(len(V))
    cnt = np.zeros(len(V))
    for k in range(3):
        np.add.at(acc, F[:, k], gap)
        np.add.at(cnt, F[:, k], 1.0)
    e = chart.level_normal(V)[1]
    V = V + (0.75 * acc / np.maximum(cnt, 1.0))[:, None] * e
    c = chart.center
    nrm = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    flip = np.sum(nrm * (V[F].mean(axis=1) - c), axis=1) < 0
    F[flip] = F[flip][:, [0, 2, 1]]
    return V, F
