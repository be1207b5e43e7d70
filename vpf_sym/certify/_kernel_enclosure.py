r"""Tight enclosure of a Gaussian-kernel sum over a sphere, in charts of the ball (MATH.md §5, §6).

The N-D switch-off ``chi_T`` of the LAC (:func:`vpf_sym.control.fields._kernel_chi`) is a
smoothed average of the partition labels ``l_i`` over Gaussians centred at the samples ``p_i``
of ``Gamma``, evaluated at the foot ``c + R u`` of the field point (``u`` a unit direction:
``u = w / |w|``, ``w`` on a face of the cube, the certifier's chart of the ball, or the polar
chart about a direction, :class:`PolarChart`). Its level sets are those of the linear kernel
sum

.. math::
    K(u) = \sum_i \lambda_i\, G_i(u),\qquad
    G_i = \exp\!\Big(-\frac{|c + R u - p_i|^2}{s^2}\Big)
        = \exp\!\Big(-\frac{R^2 + \rho_i^2 - 2 R \rho_i \cos\theta_i}{s^2}\Big),

``rho_i = |p_i - c|``, ``theta_i`` the angle between ``u`` and ``p_i - c``, ``s`` the kernel
width, ``lambda_i = l_i - avg0`` (``K >= 0`` iff the kernel average is ``>= avg0``).

Interval arithmetic on the SX expression of ``K`` is hopeless on boxes wider than ~0.01 rad: each
exponent ``-|c + R u - p_i|^2 / s^2`` spans ``~2 R |p_i - c| |u - u_c| / s^2`` (53 x the box's
angle here) once the coordinates of ``u`` are enclosed independently. This enclosure works on
the sphere instead: every ``G_i`` is a decreasing function of the single angle ``theta_i``, and
on a chart box whose image lies in the spherical cap of angular radius ``r`` about its centre
direction ``u_c`` the triangle inequality on the sphere gives ``|theta_i - theta_i(u_c)| <= r``.
So each Gaussian is enclosed by its exact range over the cap, and the sum (a) by the signed
sum of those ranges and (b) by a second-order form along the cap's geodesics ``u(tau) =
cos(tau) u_c + sin(tau) e`` (``e`` unit, orthogonal to ``u_c``, ``0 <= tau <= r``): with
``G_i = C_i exp(kappa_i u . v_i)``, ``kappa_i = 2 R rho_i / s^2``, ``v_i`` the unit direction
of ``p_i - c``,

.. math::
    K(u(\tau)) \in K(u_c) \pm r\,|P_{u_c} \nabla K(u_c)|
        + \tfrac12 r^2\,[\min(H_-, 0), \max(H_+, 0)],\qquad
    \frac{d^2 K}{d\tau^2} = \sum_i \lambda_i G_i\,
        \big(\kappa_i^2 (u' \cdot v_i)^2 - \kappa_i\, u \cdot v_i\big) \in [H_-, H_+],

``(u' . v_i)^2 <= sin^2(theta_i)`` and the ranges of ``G_i``, ``theta_i`` over the cap giving
``H_-, H_+``. The result is the intersection of (a) and (b); (b) is first-order tight (width
``2 r |grad K|`` + O(r^2)), where (a) loses the cancellation between the Gaussians.

The cap radius is exact: the cone ``{w: angle(w, w_c) <= r}`` is convex for ``r < pi/2``, so the
angle to ``w_c`` is largest at a vertex of the box (the box's vertices, 2^d of them, are
enumerated); ``r >= pi/2`` (a box about the origin) falls back to the trivial cap ``r = pi``.
Rounding: angles come from chord lengths (``2 asin(|a - b| / 2)`` of unit vectors, well
conditioned), padded by ``ANGLE_PAD``; every Gaussian range by the relative ``REL_PAD``; both
exceed the floating-point error of the few operations involved by orders of magnitude.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from vpf_sym.certify.interval import Interval
from vpf_sym.certify.sx_interval import IntervalFunction
from vpf_sym.exceptions import InputError

__all__ = ["ANGLE_PAD", "REL_PAD", "FaceChart", "PolarChart", "SphereKernelSum", "cap_radius"]

ANGLE_PAD = 1e-12  # [rad] added to every angle: the chord -> angle error is ~1e-16 rad
REL_PAD = 1e-12  # relative widening of each Gaussian range and of the sum (rounding ~1e-14)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit vectors (broadcast over leading axes), from the chord."""
    chord = np.linalg.norm(a - b, axis=-1)
    return 2.0 * np.arcsin(np.minimum(0.5 * chord, 1.0))


def cap_radius(w_lo: np.ndarray, w_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre directions (nb, d) and angular radii (nb,) [rad] of caps containing the images
    ``w / |w|`` of the boxes ``w_lo <= w <= w_hi`` (nb, d); radius ``pi`` when the box meets
    or surrounds the origin (module docstring)."""
    nb, d = w_lo.shape
    u0 = _unit(0.5 * w_lo + 0.5 * w_hi)
    bits = ((np.arange(2**d)[:, None] >> np.arange(d)[None, :]) & 1).astype(bool)
    verts = np.where(bits[None], w_hi[:, None, :], w_lo[:, None, :])  # (nb, 2^d, d)
    vn = np.linalg.norm(verts, axis=2)
    ang = _angle(_unit(verts), u0[:, None, :]).max(axis=1)
    r = ang + ANGLE_PAD
    bad = ~np.isfinite(r) | (r >= 0.5 * np.pi) | np.any(vn == 0.0, axis=1)
    bad |= ~np.all(np.isfinite(u0), axis=1)
    return u0, np.where(bad, np.pi, r)


class FaceChart:
    """The ball chart ``u = w / |w|``, ``y = (t, w)``, ``w`` on a face of the cube."""

    def __init__(self, dim: int):
        self.dim = dim

    def direction(self, y):
        """``u(y)`` (SX)."""
        return y[1:] / ca.norm_2(y[1:])

    def caps(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centre directions (nb, dim) and radii (nb,) of caps containing the boxes' images."""
        return cap_radius(lo[:, 1:], hi[:, 1:])

    def speed(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Bounds (nb, n) on ``|du/dy_j|`` over each box (``|du/dw_j| <= 1 / |w|``)."""
        near = np.where((lo[:, 1:] <= 0) & (hi[:, 1:] >= 0), 0.0,
                        np.minimum(np.abs(lo[:, 1:]), np.abs(hi[:, 1:])))
        with np.errstate(divide="ignore"):
            inv = 1.0 / np.linalg.norm(near, axis=1)
        out = np.repeat(inv[:, None], lo.shape[1], axis=1)
        out[:, 0] = 0.0
        return out


class PolarChart:
    """Polar coordinates about the unit vector ``gh``: ``y = (t, theta, v)``,
    ``u = cos(theta) gh + sin(theta) E v / |v|`` (``E``: an orthonormal basis (dim, dim - 1) of
    ``gh``'s complement, ``v`` on a face of the cube, ``0 <= theta <= pi``)."""

    def __init__(self, gh):
        gh = np.asarray(gh, dtype=float)
        self.gh = gh / np.linalg.norm(gh)
        self.dim = gh.size
        # complement basis: the last dim - 1 left singular vectors of gh
        uu, _, _ = np.linalg.svd(self.gh[:, None])
        self.E = uu[:, 1:]

    def direction(self, y):
        """``u(y)`` (SX)."""
        v = y[2:]
        e = ca.mtimes(ca.DM(self.E), v / ca.norm_2(v))
        return ca.cos(y[1]) * ca.DM(self.gh) + ca.sin(y[1]) * e

    def caps(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Caps containing the boxes' images: from the centre, ``|theta - theta_c|`` along
        the meridian, then ``2 asin(sin(theta_c) sin(r_e / 2))`` along the parallel (``r_e``:
        the cap radius of the ``v``-box, :func:`cap_radius`; ``E`` is an isometry)."""
        ec, re = cap_radius(lo[:, 2:], hi[:, 2:])
        thc = 0.5 * lo[:, 1] + 0.5 * hi[:, 1]
        u0 = np.cos(thc)[:, None] * self.gh + np.sin(thc)[:, None] * (ec @ self.E.T)
        u0 = _unit(u0)
        par = 2.0 * np.arcsin(np.minimum(np.abs(np.sin(thc)) * np.sin(0.5 * np.minimum(re, np.pi)),
                                         1.0))
        r = np.maximum(hi[:, 1] - thc, thc - lo[:, 1]) + par + 2.0 * ANGLE_PAD
        bad = ~np.all(np.isfinite(u0), axis=1) | ~np.isfinite(r) | (r >= np.pi)
        return np.where(bad[:, None], 0.0, u0), np.where(bad, np.pi, r)

    def speed(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Bounds (nb, n) on ``|du/dy_j|``: 1 for ``theta``, ``1 / |v|`` for ``v_j``."""
        near = np.where((lo[:, 2:] <= 0) & (hi[:, 2:] >= 0), 0.0,
                        np.minimum(np.abs(lo[:, 2:]), np.abs(hi[:, 2:])))
        with np.errstate(divide="ignore"):
            inv = 1.0 / np.linalg.norm(near, axis=1)
        out = np.repeat(inv[:, None], lo.shape[1], axis=1)
        out[:, 0], out[:, 1] = 0.0, 1.0
        return out


class SphereKernelSum(IntervalFunction):
    """``K(y) = sum_i lambda_i exp(-|c + R u(y) - p_i|^2 / s^2)`` for a chart ``u(y)`` of the
    sphere (:class:`FaceChart`, :class:`PolarChart`; ``y[0] = t`` does not enter), with the cap
    enclosure of the module docstring.

    Args:
        center: sphere centre ``c`` (d,); radius: ``R`` > 0 [field units].
        points: kernel centres ``p_i`` (k, d); weights: ``lambda_i`` (k,); width: ``s`` > 0.
        chart: the chart (default :class:`FaceChart`).

    The float evaluation (``evaluate``, ``__call__``) is the SX expression; :meth:`enclose`
    is the cap enclosure (the interval extension of the SX expression is not used).
    """

    def __init__(self, center, radius: float, points, weights, width: float, chart=None):
        c = np.asarray(center, dtype=float)
        p = np.atleast_2d(np.asarray(points, dtype=float))
        lam = np.asarray(weights, dtype=float).ravel()
        if p.shape[1] != c.size or lam.size != p.shape[0]:
            raise InputError(f"kernel points must be (k, {c.size}) with k weights, got "
                             f"{p.shape} and {lam.size}")
        if not (radius > 0 and width > 0):
            raise InputError(f"radius and width must be > 0, got {radius} and {width}")
        self.chart = FaceChart(c.size) if chart is None else chart
        self.c, self.R, self.s2 = c, float(radius), float(width) ** 2
        self.lam = lam
        self.rho = np.linalg.norm(p - c, axis=1)
        self.dirs = np.where(self.rho[:, None] > 0, _unit(p - c), 0.0)
        y = ca.SX.sym("y", c.size + 1)  # both charts: (t, dim coordinates)
        foot = ca.DM(c) + self.R * self.chart.direction(y)
        terms = [ca.exp(-ca.sumsqr(foot - ca.DM(pi)) / self.s2) for pi in p]
        super().__init__(ca.Function("kernel_sum", [y], [ca.dot(ca.vertcat(*terms),
                                                                 ca.DM(lam))]),
                         continuous=True)

    def _gauss_ranges(self, box: Interval):
        """Per-box, per-kernel ranges ``[G_min, G_max]`` (nb, k), ``sin(theta)`` maxima and
        the angle bounds ``theta_min``, ``theta_max`` (nb, k)."""
        lo, hi = np.asarray(box.lo, dtype=float), np.asarray(box.hi, dtype=float)
        u0, r = self.chart.caps(lo, hi)
        th0 = _angle(u0[:, None, :], self.dirs[None])  # (nb, k)
        th0 = np.where(np.isfinite(th0), th0, 0.0)
        r = r[:, None]
        tmin = np.where(r >= np.pi, 0.0, np.clip(th0 - r - ANGLE_PAD, 0.0, np.pi))
        tmax = np.where(r >= np.pi, np.pi, np.clip(th0 + r + ANGLE_PAD, 0.0, np.pi))
        a = self.R**2 + self.rho**2
        b = 2.0 * self.R * self.rho
        g_max = np.exp(-(a - b * np.cos(tmin)) / self.s2) * (1.0 + REL_PAD)
        g_min = np.exp(-(a - b * np.cos(tmax)) / self.s2) * (1.0 - REL_PAD)
        s_max = np.where((tmin <= 0.5 * np.pi) & (tmax >= 0.5 * np.pi), 1.0,
                         np.maximum(np.sin(tmin), np.sin(tmax)))
        return g_min, g_max, np.minimum(s_max * (1.0 + REL_PAD), 1.0), tmin, tmax

    def natural(self, box: Interval) -> Interval:
        """The cap enclosure (nb, 1) (module docstring): the intersection of the sum of the
        Gaussians' ranges and the second-order form along the cap's geodesics."""
        lo_b, hi_b = np.asarray(box.lo, dtype=float), np.asarray(box.hi, dtype=float)
        g_min, g_max, s_max, tmin, tmax = self._gauss_ranges(box)
        pos = self.lam > 0
        lam_p, lam_n = np.where(pos, self.lam, 0.0), np.where(pos, 0.0, self.lam)
        lo = g_min @ lam_p + g_max @ lam_n
        hi = g_max @ lam_p + g_min @ lam_n
        pad = REL_PAD * (g_max @ np.abs(self.lam)) + 1e-300
        # Taylor along the geodesic u(tau) = cos(tau) u0 + sin(tau) e, 0 <= tau <= r:
        # G_i = C_i exp(kappa_i u . v_i), f'(0) = e . P g0, g0 = sum lam_i G_i(u0) kappa_i v_i,
        # f'' = sum lam_i G_i (kappa_i^2 (u' . v_i)^2 - kappa_i u . v_i), (u' . v_i)^2 <= sin^2
        u0, r = self.chart.caps(lo_b, hi_b)
        cos0 = np.clip(u0 @ self.dirs.T, -1.0, 1.0)  # (nb, k)
        g0i = np.exp(-(self.R**2 + self.rho**2 - 2.0 * self.R * self.rho * cos0) / self.s2)
        k0 = g0i @ self.lam  # K(u0)
        kap = 2.0 * self.R * self.rho / self.s2
        grad = (g0i * (self.lam * kap)) @ self.dirs  # (nb, d)
        tang = np.linalg.norm(grad - np.sum(grad * u0, axis=1, keepdims=True) * u0, axis=1)
        c_lo, c_hi = np.cos(tmax), np.cos(tmin)
        t_hi = kap**2 * s_max**2 - kap * c_lo  # bracket of each term's second factor
        t_lo = -kap * c_hi
        a_hi = np.maximum(g_max * t_hi, g_min * t_hi)
        a_lo = np.minimum(g_max * t_lo, g_min * t_lo)
        h_hi = a_hi @ lam_p + a_lo @ lam_n
        h_lo = a_lo @ lam_p + a_hi @ lam_n
        h_abs = np.maximum(np.abs(a_hi), np.abs(a_lo)) @ np.abs(self.lam)
        lin = r * tang
        q2 = 0.5 * r * r
        tl = k0 - lin + q2 * np.minimum(h_lo, 0.0)
        th = k0 + lin + q2 * np.maximum(h_hi, 0.0)
        tpad = REL_PAD * (np.abs(k0) + lin + q2 * h_abs + g0i @ np.abs(self.lam)) + 1e-300
        ok = r < np.pi
        lo = np.where(ok, np.maximum(lo - pad, tl - tpad), lo - pad)
        hi = np.where(ok, np.minimum(hi + pad, th + tpad), hi + pad)
        return Interval(lo[:, None], hi[:, None])

    def jacobian_enclosure(self, box: Interval) -> Interval:
        """``|dK/dy_j| <= sum_i |lambda_i| G_i,max (2 R rho_i / s^2) sin(theta_i)_max
        |du/dy_j|_max`` (``d(u . v) = (v - (u . v) u) . du``, ``|v - (u . v) u| = sin(theta)``;
        the chart's ``speed``). Shape (nb, 1, n)."""
        lo, hi = np.asarray(box.lo, dtype=float), np.asarray(box.hi, dtype=float)
        _, g_max, s_max, _, _ = self._gauss_ranges(box)
        bnd = ((g_max * s_max) @ (np.abs(self.lam) * 2.0 * self.R * self.rho / self.s2))
        with np.errstate(invalid="ignore"):
            jb = bnd[:, None] * self.chart.speed(lo, hi) * (1.0 + REL_PAD)
        jb = np.where(np.isnan(jb), np.inf, jb)
        return Interval(-jb[:, None, :], jb[:, None, :])

    def enclose(self, box: Interval, with_jacobian: bool = False):
        """The cap enclosure of ``K`` (nb, 1), and the Jacobian enclosure if asked."""
        lo, hi = np.asarray(box.lo, dtype=float), np.asarray(box.hi, dtype=float)
        if lo.ndim == 1:
            lo, hi = lo[None], hi[None]
        if lo.shape != hi.shape or lo.shape[1] != self.n:
            raise InputError(f"boxes must have bounds of shape (nboxes, {self.n}), got "
                             f"{lo.shape}")
        b = Interval(lo, hi)
        enc = self.natural(b)
        return (enc, self.jacobian_enclosure(b)) if with_jacobian else enc

    def negated(self) -> IntervalFunction:
        """``-K`` with the same enclosure."""
        return SphereKernelSum(self.c, self.R, self.c + self.rho[:, None] * self.dirs,
                               -self.lam, float(np.sqrt(self.s2)), self.chart)
