"""Closed C^1 curves ``Gamma`` in the plane with normal coordinates ``(s, q)`` (private).

A point of the band is ``X(s, q) = gamma(s) + q n(s)``: ``s`` a periodic parameter along
``Gamma``, ``q`` the signed distance to ``Gamma`` (``n`` outward). Two kinds:

* :class:`ArcLineCurve`: lines and circular arcs. Built from a circle, or from a polygon
  inflated by ``rho`` (convex corners become arcs of radius ``rho``) with reentrant corners
  filleted by arcs of radius ``fillet`` (> band width, so the normal chart covers the band).
  ``s`` is the arclength of the parallel curve at offset ``q_ref`` (arcs are stretched, so a
  uniform ``s`` grid resolves the corners of the band).
* :class:`EllipseCurve`: ``gamma(t) = c + (a cos t, b sin t)``, ``s = t``.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from vpf_sym.control._ellipsoid import ellipsoid_nearest
from vpf_sym.exceptions import GeometryError

_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class ArcLineCurve:
    """Counter-clockwise closed curve of line and arc pieces.

    Attributes:
        kinds: per piece 0 = line, 1 = arc.
        a: line start point or arc centre (k, 2).
        b: line end point (k, 2) (unused for arcs).
        radius: arc radius (k,) (0 for lines).
        phi0, sweep: arc start angle and signed sweep [rad] (> 0 convex, < 0 concave).
        q_ref: offset at which ``s`` measures arclength.
    """

    kinds: np.ndarray
    a: np.ndarray
    b: np.ndarray
    radius: np.ndarray
    phi0: np.ndarray
    sweep: np.ndarray
    q_ref: float

    def __post_init__(self):
        line = np.linalg.norm(self.b - self.a, axis=1)
        arc = np.abs(self.sweep) * (self.radius + np.sign(self.sweep) * self.q_ref)
        lens = np.where(self.kinds == 0, line, arc)
        br = np.concatenate([[0.0], np.cumsum(lens)])
        ab = self.b - self.a
        object.__setattr__(self, "_breaks", br)
        object.__setattr__(self, "_ab", ab)
        object.__setattr__(self, "_ll", np.maximum(np.sum(ab * ab, axis=1), 1e-300))
        tl = ab / np.maximum(line, 1e-300)[:, None]
        object.__setattr__(self, "_nl", np.stack([tl[:, 1], -tl[:, 0]], axis=1))
        object.__setattr__(self, "_line", self.kinds == 0)
        object.__setattr__(self, "_sg", np.where(self.sweep >= 0, 1.0, -1.0))
        object.__setattr__(self, "_kap", np.where(
            self.kinds == 1, np.sign(self.sweep) / np.maximum(self.radius, 1e-300), 0.0))
        object.__setattr__(self, "_kap_list", self._kap.tolist())  # type: ignore[attr-defined]
        object.__setattr__(self, "_breaks_list", br.tolist())
        nl = self._nl  # type: ignore[attr-defined]
        object.__setattr__(self, "_pieces", [
            (int(self.kinds[k]), float(self.a[k, 0]), float(self.a[k, 1]), float(ab[k, 0]),
             float(ab[k, 1]), float(self._ll[k]), float(self.radius[k]),  # type: ignore[attr-defined]
             float(self.phi0[k]), float(self.sweep[k]), float(br[k]), float(br[k + 1]),
             float(nl[k, 0]), float(nl[k, 1]))
            for k in range(len(self.kinds))
        ])

    # ---- construction -------------------------------------------------------------------
    @staticmethod
    def circle(center, radius: float, q_ref: float = 0.0) -> ArcLineCurve:
        c = np.asarray(center, dtype=float)[None]
        return ArcLineCurve(
            np.array([1]), c, c, np.array([radius]), np.array([0.0]), np.array([_TWO_PI]),
            q_ref,
        )

    @staticmethod
    def rounded_polygon(
        vertices: np.ndarray, rho: float, fillet: float, q_ref: float = 0.0, name: str = ""
    ) -> ArcLineCurve:
        """Boundary of the polygon (ccw ``vertices`` (n, 2)) inflated by ``rho`` > 0, with
        reentrant corners filleted by radius ``fillet``.

        Raises:
            GeometryError: an edge is too short for the rounding/fillet.
        """
        v = np.asarray(vertices, dtype=float)
        n = len(v)
        t = np.roll(v, -1, axis=0) - v
        t = t / np.linalg.norm(t, axis=1)[:, None]
        nrm = np.stack([t[:, 1], -t[:, 0]], axis=1)
        starts = np.empty((n, 2))  # start of offset edge i
        ends = np.empty((n, 2))  # end of offset edge i-1 (at vertex i)
        corner = []
        for i in range(n):
            tp, tn = t[i - 1], t[i]
            np_, nn = nrm[i - 1], nrm[i]
            cross = tp[0] * tn[1] - tp[1] * tn[0]
            theta = float(np.arctan2(cross, float(tp @ tn)))  # turning angle
            if theta >= 0:  # convex (or straight): arc about the vertex
                starts[i] = v[i] + rho * nn
                ends[i] = v[i] + rho * np_
                corner.append((1, v[i], rho, np.arctan2(np_[1], np_[0]), theta))
            else:
                p = v[i] + rho * (np_ + nn) / (1.0 + float(np_ @ nn))
                tau = fillet * np.tan(-theta / 2.0)
                starts[i] = p + tau * tn
                ends[i] = p - tau * tp
                bis = (np_ + nn) / np.linalg.norm(np_ + nn)
                centre = p + fillet / np.cos(theta / 2.0) * bis
                # curve point = centre - fillet * n; angle of (point - centre) = angle of -n
                corner.append((1, centre, fillet, np.arctan2(-np_[1], -np_[0]), theta))
        kinds, a, b, rad, phi0, sweep = [], [], [], [], [], []
        for i in range(n):
            k, c, r, ph, th = corner[i]
            if abs(th) > 1e-12:
                kinds.append(1)
                a.append(c)
                b.append(c)
                rad.append(r)
                phi0.append(ph)
                sweep.append(th)
            s0, s1 = starts[i], ends[(i + 1) % n]
            if float((s1 - s0) @ t[i]) <= 0:
                raise GeometryError(
                    f"obstacle '{name}': edge {i} is too short for corner rounding {rho:g} and "
                    f"fillet {fillet:g}: lengthen it or narrow the band"
                )
            kinds.append(0)
            a.append(s0)
            b.append(s1)
            rad.append(0.0)
            phi0.append(0.0)
            sweep.append(0.0)
        return ArcLineCurve(
            np.array(kinds), np.array(a), np.array(b), np.array(rad), np.array(phi0),
            np.array(sweep), q_ref,
        )

    # ---- parameter bookkeeping ----------------------------------------------------------
    def piece_lengths(self, q: float) -> np.ndarray:
        """Arclength of each piece of the parallel curve at offset ``q``."""
        line = np.linalg.norm(self.b - self.a, axis=1)
        arc = np.abs(self.sweep) * (self.radius + np.sign(self.sweep) * q)
        return np.where(self.kinds == 0, line, arc)

    @property
    def breaks(self) -> np.ndarray:
        """Parameter value at the start of each piece, plus the period at the end."""
        return self._breaks  # type: ignore[attr-defined]

    @property
    def period(self) -> float:
        return float(self._breaks[-1])  # type: ignore[attr-defined]

    # ---- evaluation -----------------------------------------------------------------------
    def frame(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Point ``gamma(s)`` (m, 2) and outward normal ``n(s)`` (m, 2)."""
        br = self._breaks  # type: ignore[attr-defined]
        s = np.mod(np.asarray(s, dtype=float).ravel(), br[-1])
        k = np.clip(np.searchsorted(br, s, side="right") - 1, 0, len(self.kinds) - 1)
        u = (s - br[k]) / np.maximum(br[k + 1] - br[k], 1e-300)
        a = self.a[k]
        pl = a + u[:, None] * self._ab[k]  # type: ignore[attr-defined]
        ph = self.phi0[k] + u * self.sweep[k]
        radial = np.empty((len(s), 2))
        radial[:, 0] = np.cos(ph)
        radial[:, 1] = np.sin(ph)
        pa = a + self.radius[k][:, None] * radial
        na = self._sg[k][:, None] * radial  # type: ignore[attr-defined]
        line = self._line[k][:, None]  # type: ignore[attr-defined]
        nl = self._nl[k]  # type: ignore[attr-defined]
        return np.where(line, pl, pa), np.where(line, nl, na)

    def point(self, s, q) -> np.ndarray:
        """``X(s, q) = gamma(s) + q n(s)`` (m, 2)."""
        p, n = self.frame(s)
        return p + np.asarray(q, dtype=float).reshape(-1, 1) * n

    def project(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normal coordinates ``(s, q)`` of points ``x`` (m, 2): nearest point parameter and
        signed distance (negative inside)."""
        s, q, _ = self.project_full(x)
        return s, q

    def project_full(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(s, q, n(s))`` of points ``x`` (m, 2)."""
        x = np.atleast_2d(x)
        br = self._breaks  # type: ignore[attr-defined]
        rel = x[:, None] - self.a[None]  # (m, k, 2)
        ab = self._ab  # type: ignore[attr-defined]
        ul = np.clip((rel[..., 0] * ab[:, 0] + rel[..., 1] * ab[:, 1]) / self._ll, 0.0, 1.0)  # type: ignore[attr-defined]
        dlx = rel[..., 0] - ul * ab[:, 0]
        dly = rel[..., 1] - ul * ab[:, 1]
        dl = np.sqrt(dlx * dlx + dly * dly)
        ang = np.arctan2(rel[..., 1], rel[..., 0])
        sg = self._sg  # type: ignore[attr-defined]
        dph = np.mod(sg * (ang - self.phi0), _TWO_PI)
        sw = np.abs(self.sweep)
        over = dph > sw
        dph = np.where(over & (dph - sw > 0.5 * (_TWO_PI - sw)), 0.0, np.minimum(dph, sw))
        ua = dph / np.maximum(sw, 1e-300)
        ph = self.phi0 + sg * dph
        dax = rel[..., 0] - self.radius * np.cos(ph)
        day = rel[..., 1] - self.radius * np.sin(ph)
        da = np.sqrt(dax * dax + day * day)
        line = self._line  # type: ignore[attr-defined]
        d = np.where(line, dl, da)
        u = np.where(line, ul, ua)
        k = np.argmin(d, axis=1)
        idx = np.arange(len(x))
        s = br[k] + u[idx, k] * (br[k + 1] - br[k])
        p, n = self.frame(s)
        sign = np.where(np.sum((x - p) * n, axis=1) < 0, -1.0, 1.0)
        return np.mod(s, br[-1]), sign * d[idx, k], n

    def project1(self, x0: float, x1: float) -> tuple[float, float, float, float, float]:
        """Single point fast path: ``(s, q, n_x, n_y, metric_factor_curvature)``; the last is
        the signed curvature ``kappa`` of the nearest piece (0 on lines)."""
        best = (math.inf, 0.0, 0.0, 0.0, 0.0, 0.0)
        for kind, ax, ay, bx, by, ll, r, ph0, sw, b0, b1, nx, ny in self._pieces:  # type: ignore[attr-defined]
            rx, ry = x0 - ax, x1 - ay
            if kind == 0:
                u = min(max((rx * bx + ry * by) / ll, 0.0), 1.0)
                dx, dy = rx - u * bx, ry - u * by
                d = math.hypot(dx, dy)
                if d < best[0]:
                    best = (d, b0 + u * (b1 - b0), nx, ny, 0.0, dx * nx + dy * ny)
            else:
                sg = 1.0 if sw >= 0 else -1.0
                asw = abs(sw)
                dph = (sg * (math.atan2(ry, rx) - ph0)) % _TWO_PI
                if dph > asw:
                    dph = 0.0 if dph - asw > 0.5 * (_TWO_PI - asw) else asw
                ph = ph0 + sg * dph
                c, si = math.cos(ph), math.sin(ph)
                dx, dy = rx - r * c, ry - r * si
                d = math.hypot(dx, dy)
                if d < best[0]:
                    best = (d, b0 + dph / asw * (b1 - b0), sg * c, sg * si, sg / r,
                            dx * sg * c + dy * sg * si)
        d, s, nx, ny, kap, side = best
        return s % self.period, (d if side >= 0 else -d), nx, ny, kap

    def piece_curvatures(self) -> np.ndarray:
        """Signed curvature of each piece (k,): ``sign(sweep) / radius`` on arcs, 0 on lines."""
        return self._kap  # type: ignore[attr-defined]

    def kappa1(self, s: float) -> float:
        """Curvature of the piece that owns ``s`` in ``[0, period)``, breaks to the right (the
        piece the tables' :class:`~vpf_sym.control._grid.PiecewiseGrid` uses there)."""
        k = bisect.bisect_right(self._breaks_list, s) - 1  # type: ignore[attr-defined]
        kaps = self._kap_list  # type: ignore[attr-defined]
        return kaps[min(max(k, 0), len(kaps) - 1)]

    def metric(self, s, q) -> np.ndarray:
        """``|grad s|`` at ``X(s, q)`` (m,): ``grad s = metric * t`` with ``t = R90 n``."""
        s = np.mod(np.asarray(s, dtype=float), self.period)
        k = np.clip(np.searchsorted(self.breaks, s, side="right") - 1, 0, len(self.kinds) - 1)
        kap = self.piece_curvatures()[k]
        return (1.0 + kap * self.q_ref) / (1.0 + kap * np.asarray(q, dtype=float))

    def parameter_nodes(self, q: float, h: float, max_angle: float = np.pi / 36) -> np.ndarray:
        """Increasing parameters in [0, period) spacing the curve at offset ``q`` by <= ``h``
        (and arcs by <= ``max_angle``), including every piece start."""
        br = self.breaks
        lens = self.piece_lengths(q)
        out = []
        for k in range(len(self.kinds)):
            m = int(np.ceil(lens[k] / h))
            if self.kinds[k] == 1:
                m = max(m, int(np.ceil(abs(self.sweep[k]) / max_angle)))
            out.append(br[k] + (br[k + 1] - br[k]) * np.arange(max(m, 1)) / max(m, 1))
        return np.concatenate(out)

    def min_concave_radius(self) -> float:
        conc = (self.kinds == 1) & (self.sweep < 0)
        return float(self.radius[conc].min()) if np.any(conc) else np.inf


@dataclass(frozen=True)
class EllipseCurve:
    """Ellipse ``c + (a cos t, b sin t)``; parameter ``s = t`` in [0, 2 pi)."""

    center: tuple[float, float]
    axes: tuple[float, float]

    @property
    def period(self) -> float:
        return _TWO_PI

    def frame(self, s) -> tuple[np.ndarray, np.ndarray]:
        s = np.asarray(s, dtype=float).ravel()
        a, b = self.axes
        p = np.asarray(self.center) + np.stack([a * np.cos(s), b * np.sin(s)], axis=1)
        n = np.stack([np.cos(s) / a, np.sin(s) / b], axis=1)
        return p, n / np.linalg.norm(n, axis=1)[:, None]

    def point(self, s, q) -> np.ndarray:
        p, n = self.frame(s)
        return p + np.asarray(q, dtype=float).reshape(-1, 1) * n

    def project(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.atleast_2d(x)
        ax = np.asarray(self.axes, dtype=float)
        y = x - np.asarray(self.center)
        p, inside = ellipsoid_nearest(y, ax)
        s = np.mod(np.arctan2(p[:, 1] / ax[1], p[:, 0] / ax[0]), _TWO_PI)
        d = np.linalg.norm(y - p, axis=1)
        return s, np.where(inside, -d, d)

    def project_full(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, q = self.project(x)
        return s, q, self.frame(s)[1]

    def metric(self, s, q) -> np.ndarray:
        """``|grad s|`` at ``X(s, q)``: ``1/(|gamma'(t)| (1 + kappa q))``."""
        s = np.asarray(s, dtype=float)
        a, b = self.axes
        speed = np.sqrt((a * np.sin(s)) ** 2 + (b * np.cos(s)) ** 2)
        kap = a * b / speed**3
        return 1.0 / (speed * (1.0 + kap * np.asarray(q, dtype=float)))

    def parameter_nodes(self, q: float, h: float, max_angle: float = np.pi / 36) -> np.ndarray:
        a, b = self.axes
        length = np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b))) + _TWO_PI * q
        m = max(int(np.ceil(length / h)), int(np.ceil(_TWO_PI / max_angle)))
        # equal arclength spacing at offset q (speed-weighted parameter)
        t = np.linspace(0.0, _TWO_PI, 8 * m, endpoint=False)
        pts = self.point(t, np.full(t.shape, q))
        seg = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        target = np.linspace(0.0, cum[-1], m, endpoint=False)
        return np.interp(target, cum, np.append(t, _TWO_PI))

    def min_concave_radius(self) -> float:
        return np.inf


Curve = ArcLineCurve | EllipseCurve
