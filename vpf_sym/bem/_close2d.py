"""Close evaluation of [15]-[16] near a smooth 2-D curve (targets within a few node spacings).

For a target x, Newton's method finds the parameter ``t*`` of the closest curve point and its
parameter distance ``tau = |x - y(t*)| / |y'(t*)|``. The periodic integral is then done with
16-point Gauss-Legendre panels: fixed panels four node spacings wide (nodes, geometry, densities
computed once per call), except the panel holding ``t*`` and its two neighbours, replaced by panels
graded geometrically toward ``t*`` (``[tau 2^j, tau 2^(j+1)]`` on both sides, ``[0, tau]``).
Each panel then sees the complex singularity of the kernel at relative distance >= 1, so the
Gauss error is ~ (1 + sqrt 2)^-32 ~ 1e-12 whatever the distance. Geometry comes from the
exact parametrisation, densities from their trigonometric interpolant (FFT of the node values),
and the double-layer density has ``V(t*)`` subtracted (``-int_c d_nu Phi = 1`` for the outer
curve, ``0`` for a hole), which removes its near singularity.
"""

from __future__ import annotations

import numpy as np

from vpf_sym.bem import _fareval
from vpf_sym.bem.boundary import Boundary

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_NEWTON_STEPS = 12
_MAX_LEVELS = 45  # grading levels: tau down to 2^-45 of the window
_WORK = 3_000_000  # entries per work chunk
_UPSAMPLE = 16  # density interpolation: FFT upsampling factor ...
_HALF_STENCIL = 5  # ... then local Lagrange interpolation on 10 fine nodes
_PANEL_SPACINGS = 4  # far panels are this many node spacings wide (16 Gauss nodes each)


def _closest_parameter(b: Boundary, xs: np.ndarray, nearest: np.ndarray) -> np.ndarray:
    n = b.size
    t = 2 * np.pi * nearest / n
    step_max = 2 * np.pi / n
    for _ in range(_NEWTON_STEPS):
        y, d1, d2 = b.region.curve(t)  # type: ignore[attr-defined]
        r = y - xs
        f = np.einsum("ij,ij->i", r, d1)
        fp = np.einsum("ij,ij->i", d1, d1) + np.einsum("ij,ij->i", r, d2)
        fp = np.where(fp > 0, fp, np.einsum("ij,ij->i", d1, d1))
        t = t - np.clip(f / fp, -step_max, step_max)
    return np.mod(t, 2 * np.pi)


class _Interpolant:
    """Trigonometric interpolant of node values, evaluated fast at many parameters.

    The values are upsampled by FFT to ``_UPSAMPLE`` times the nodes (exact for the interpolant),
    then interpolated locally with degree ``2 _HALF_STENCIL - 1`` Lagrange polynomials: for a
    band-limited function sampled 16x finer than its Nyquist spacing the error is
    ~ (pi/16)^10 / 10! ~ 1e-14 relative.
    """

    def __init__(self, values: np.ndarray):
        n = values.shape[0]
        fine = _UPSAMPLE * n
        coef = np.fft.fft(values, axis=0)
        pad = np.zeros((fine, values.shape[1]), dtype=complex)
        half = n // 2
        pad[:half] = coef[:half]
        pad[fine - half + 1 :] = coef[half + 1 :]
        pad[half] = pad[fine - half] = coef[half] / 2
        self.fine = np.fft.ifft(pad, axis=0).real * _UPSAMPLE
        self.step = 2 * np.pi / fine

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Values ``(len(t), c)`` at parameters ``t`` (any real numbers)."""
        k = _HALF_STENCIL
        jit = _fareval.kernels("_jit2d")
        if jit is not None:
            offs = np.arange(-k + 1, k + 1)
            den = np.array([np.prod([o - q for q in offs if q != o]) for o in offs], dtype=float)
            tt = np.ascontiguousarray(t, dtype=float).ravel()
            res = np.empty((tt.size, self.fine.shape[1]))
            jit.lagrange(self.fine, self.step, tt, offs.astype(float), den, res)
            return res
        u = np.asarray(t, dtype=float).ravel() / self.step
        base = np.floor(u).astype(int)
        frac = u - base  # in [0, 1)
        offs = np.arange(-k + 1, k + 1)  # stencil nodes base + offs
        x = frac[:, None] - offs[None, :]  # distance to each stencil node (in steps)
        # Lagrange weights on equispaced nodes: w_j = prod_{i != j} x_i / (o_j - o_i)
        den = np.array([np.prod([o - q for q in offs if q != o]) for o in offs], dtype=float)
        prod_all = np.prod(x, axis=1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = prod_all / (x * den[None, :])
        exact = np.abs(x) < 1e-14
        if exact.any():
            rows = exact.any(axis=1)
            w[rows] = exact[rows].astype(float)
        idx = (base[:, None] + offs[None, :]) % self.fine.shape[0]
        return np.einsum("mk,mkc->mc", w, self.fine[idx])


def _sums(xs, y, nu, w, fl, dv, log_scale, gradient):
    """Per-target quadrature sums; all arrays ``(m, q, ...)``; dv = V - V(t*)."""
    d = xs[:, None, :] - y
    r2 = np.einsum("mqi,mqi->mq", d, d)
    nd = np.einsum("mqi,mqi->mq", d, nu)
    with np.errstate(divide="ignore", invalid="ignore"):
        dl = np.where(w != 0, nd / (2 * np.pi * r2), 0.0)
        phi = np.where(w != 0, -(np.log(r2) - 2 * np.log(log_scale)) / (4 * np.pi), 0.0)
    val = np.sum(w * (phi * fl - dl * dv), axis=1)
    if not gradient:
        return val, None
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(w != 0, 1 / (2 * np.pi * r2), 0.0)
        dl2 = np.where(w != 0, 2 * dl / r2, 0.0)
    gr = -np.einsum("mq,mqi->mi", inv * w * fl, d)
    gr -= np.einsum("mq,mqi->mi", inv * w * dv, nu)
    gr += np.einsum("mq,mqi->mi", dl2 * w * dv, d)
    return val, gr


def _graded(tau: np.ndarray, reach: np.ndarray, levels: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets/weights ``(m, q)`` of panels graded from 0 to ``reach`` (per target, > 0)."""
    edges = np.minimum(tau[:, None] * 2.0 ** np.arange(levels + 1), reach[:, None])
    edges = np.concatenate([np.zeros((tau.size, 1)), edges], axis=1)
    edges[:, -1] = reach
    a, b = edges[:, :-1, None], edges[:, 1:, None]
    pts = (a + b) / 2 + (b - a) / 2 * _GL_X
    wts = (b - a) / 2 * _GL_W
    return pts.reshape(tau.size, -1), wts.reshape(tau.size, -1)


def close_sums(
    b: Boundary,
    sign: float,
    xs: np.ndarray,
    nearest: np.ndarray,
    flux: np.ndarray,
    value: np.ndarray,
    log_scale: float,
    gradient: bool,
    is_outer: bool,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Curve ``b``'s part of V (and grad V) at near targets ``xs (m, 2)``.

    The fixed panels go through the compiled point-rule kernel of :mod:`._fareval` when it is
    available (one fused pass per target, the three local panels left out), else through
    NumPy; the graded panels are built per target with its own depth
    ``ceil(log2(2 width / tau))`` (deeper levels would be empty panels), grouped by depth.
    """
    n = b.size
    m = xs.shape[0]
    # fixed global panels (PANEL_SPACINGS node spacings wide): nodes, geometry, densities once
    n_pan = max(4, n // _PANEL_SPACINGS)
    width = 2 * np.pi / n_pan
    gt = (np.arange(n_pan)[:, None] + (1 + _GL_X) / 2) * width
    gw = np.broadcast_to(width / 2 * _GL_W, gt.shape)
    gy, gd1, _ = b.region.curve(gt.ravel())  # type: ignore[attr-defined]
    gs = np.linalg.norm(gd1, axis=1)
    gnu = sign * np.stack([gd1[:, 1], -gd1[:, 0]], axis=1) / gs[:, None]
    interp = _Interpolant(np.stack([flux, value], axis=1))
    gdens = interp(gt)
    t_star = _closest_parameter(b, xs, nearest)
    y_star, d1_star, _ = b.region.curve(t_star)  # type: ignore[attr-defined]
    dist = np.linalg.norm(xs - y_star, axis=1)
    tau = np.maximum(dist / np.linalg.norm(d1_star, axis=1), width * 2.0**-_MAX_LEVELS)
    v_star = interp(t_star)[:, 1]
    # exclude the panel holding t* and its neighbours: [left, right] is done by grading
    k0 = np.floor(t_star / width).astype(int)
    left = (k0 - 1) * width
    right = (k0 + 2) * width
    keep = np.ones((m, n_pan), dtype=bool)
    for dk in (-1, 0, 1):
        keep[np.arange(m), (k0 + dk) % n_pan] = False
    # -int_c d_nu Phi: 1 inside the outer curve, -1 inside a hole curve, 0 outside either
    enclosed = b.level(xs) < 0
    jump = np.where(enclosed, 1.0 if is_outer else -1.0, 0.0)
    val = v_star * jump
    grad = np.zeros((m, 2)) if gradient else None
    gws = gw.ravel() * gs
    fast = _fareval.point_sums_2d(
        xs, gy, gnu, gws * gdens[:, 0], gws * gdens[:, 1], log_scale, wdl=gws, vstar=v_star,
        skip=(((k0 - 1) % n_pan) * _GL_X.size, np.full(m, 3 * _GL_X.size)),
    )  # fmt: skip
    if fast is not None:  # compiled: fixed panels fused per target, the graded ones below
        val += fast[0]
        if grad is not None:
            grad += fast[1]
    # per-target grading depth (deeper levels would be empty panels): group equal depths
    depth = np.clip(np.ceil(np.log2(2 * width / tau)), 1, _MAX_LEVELS).astype(int)
    for levels in np.unique(depth):
        sel = np.nonzero(depth == levels)[0]
        q_est = 2 * 16 * (levels + 1) + (0 if fast is not None else gt.size)
        step = max(1, _WORK // (q_est * 8))
        for s in range(0, sel.size, step):
            g = sel[s : s + step]
            if fast is None:
                wk = (keep[g][:, :, None] * gw[None]).reshape(g.size, -1)
                fl = np.broadcast_to(gdens[:, 0], wk.shape)
                dv = gdens[None, :, 1] - v_star[g, None]
                v1, g1 = _sums(
                    xs[g], np.broadcast_to(gy, (g.size, *gy.shape)),
                    np.broadcast_to(gnu, (g.size, *gnu.shape)), wk * gs, fl, dv, log_scale,
                    gradient,
                )  # fmt: skip
                val[g] += v1
                if grad is not None and g1 is not None:
                    grad[g] += g1
            pr, wr = _graded(tau[g], right[g] - t_star[g], int(levels))
            pl, wl = _graded(tau[g], t_star[g] - left[g], int(levels))
            t = np.concatenate([t_star[g, None] + pr, t_star[g, None] - pl], axis=1)
            w = np.concatenate([wr, wl], axis=1)
            y, d1, _ = b.region.curve(t.ravel())  # type: ignore[attr-defined]
            speed = np.linalg.norm(d1, axis=1)
            nu = sign * np.stack([d1[:, 1], -d1[:, 0]], axis=1) / speed[:, None]
            dens = interp(t).reshape(*t.shape, 2)
            v2, g2 = _sums(
                xs[g], y.reshape(*t.shape, 2), nu.reshape(*t.shape, 2),
                w * speed.reshape(t.shape), dens[..., 0], dens[..., 1] - v_star[g, None],
                log_scale, gradient,
            )  # fmt: skip
            val[g] += v2
            if grad is not None and g2 is not None:
                grad[g] += g2
    return val, grad
