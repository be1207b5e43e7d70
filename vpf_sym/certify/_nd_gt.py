"""Rigorous N-D [GT]: no rest point where the LAC is switched off (MATH.md §6, [GT]).

The condition (:mod:`~vpf_sym.certify._nd_blac`): ``a = Q_t . F0 > 0`` at every rest level
(``|h| <= tau``) of the band outside the caps where the LAC is off, ``chi_T >= 1 - THETA``,
i.e. where the kernel sum ``K >= 0`` (:class:`~vpf_sym.certify._kernel_enclosure.SphereKernelSum`).
Two facts make it provable where the generic branch-and-bound stalls:

- ``K`` depends on the direction ``u`` only and is enclosed on the sphere (cap enclosure,
  first-order tight), not by interval arithmetic on its 66 Gaussians;
- a rest level needs ``P = -Q_n . F0 >= 0`` (``h = 0`` gives ``P = alpha1' V2n >= 0``), so
  boxes where ``P < 0`` throughout (the PD sweeps the arm out, e.g. next to ``xi_r``) hold no
  rest level, whatever ``h``'s enclosure says.

The chart is polar about ``g`` (:class:`~vpf_sym.certify._kernel_enclosure.PolarChart`,
:func:`polar_rest_problem`): the caps round ``xi_r`` and its source are the root boxes'
``theta`` bounds, and ``P_n g = |g| sin(theta) (sin(theta) gh - cos(theta) e)`` has no
cancellation next to ``xi_r``, where the face chart's enclosures of ``Q_t`` blow up (``Q_t``
turns round ``xi_r`` at a rate ``1/theta`` per unit of the face coordinates).

The search (:func:`gt_search`) bisects boxes ``y = (t, theta, v)``, depth first. A box is
dropped when an enclosure proves it empty (``K < 0``, ``P < 0`` or ``|h| > tau`` throughout),
and certified when ``a >= target`` on it; else it is split along the coordinate of the
largest sum of the normalised ``width x |gradient|`` of ``a`` and of the undecided ``K``,
``h``, ``P`` (the rule of :mod:`~vpf_sym.certify.bnb`). With a gravity-compensated PD
(``t_monotone``) ``F0`` is affine in ``q``, so along every ray ``P`` increases (``dP/dt = u .
K_p u > 0``), ``h = alpha1'(P) V2n(t) - P`` decreases (``alpha1'`` has slope 0 or 1 in
``P``, ``V2n`` in [0, 1] decreases) and ``a`` is affine in ``t``: each test then uses the
enclosure on one ``t``-face of the box (``P``'s max and ``h``'s min at the top, ``h``'s max
at the bottom, ``a``'s min at either), which carries no ``t``-width.
Soundness: a box is dropped only when proven empty, or certified with its own lower enclosure
of ``a``; the bound is the smallest lower enclosure over certified, final (no midpoint left)
and still pending boxes (children inherit the parent's), so it holds for every point of the
set when the search stops, converged or not.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from vpf_sym.certify._kernel_enclosure import PolarChart, SphereKernelSum
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.sx_interval import IntervalFunction

__all__ = ["GT_TARGET", "GtResult", "PolarRestProblem", "gt_bound", "gt_search",
           "polar_rest_problem"]

BATCH = 4096  # boxes bounded per vectorised step
GT_TARGET = 0.01  # certify a box once a >= 1 % of the best value found (only > 0 matters)
_WIDTH_WEIGHT = 1e-3  # relative-width tie-breaker of the split score (as bnb)


@dataclass(frozen=True)
class GtResult:
    """Outcome of :func:`gt_search`.

    Attributes:
        bound: rigorous lower bound of ``a`` over the set (``inf`` if the set is empty).
        best_value: smallest ``a`` at a feasible box centre (float evaluation), or ``inf``.
        best_point: that centre (n,), or None.
        boxes: boxes bounded; pending: boxes still open at the stop.
        converged: every box was dropped or certified with ``a >= target``.
        time: wall time [s].
    """

    bound: float
    best_value: float
    best_point: np.ndarray | None
    boxes: int
    pending: int
    converged: bool
    time: float


def _enc(f: IntervalFunction, lo, hi, jac: bool = False):
    return f.enclose(Interval(lo, hi), with_jacobian=jac)


def _share(jac: Interval, width: np.ndarray) -> np.ndarray:
    """Row-normalised ``width x |df/dy_j|`` (nb, n); non-finite rows count as uniform."""
    mag = np.maximum(np.abs(jac.lo[:, 0, :]), np.abs(jac.hi[:, 0, :]))
    with np.errstate(invalid="ignore"):
        c = width * mag
    c = np.where(np.isnan(c), 0.0, c)
    s = c.sum(axis=1, keepdims=True)
    ok = np.isfinite(s) & (s > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ok, c / np.where(ok, s, 1.0), 0.0)


def _bound(fa, fh, fP, fcap, K, blo, bhi, tau: float, cap_cos: float, t_monotone: bool):
    """Tests of :func:`gt_search` on boxes (k, n), each on the survivors of the previous one.

    Returns ``keep`` (not proven empty), the lower enclosure of ``a`` (``inf`` where dropped),
    the undecided flags of ``K``, ``P``, ``h`` and their Jacobian enclosures (and ``a``'s),
    zero where not computed."""
    k, n = blo.shape
    keep = np.ones(k, dtype=bool)
    alo = np.full(k, np.inf)
    opened = [np.zeros(k, dtype=bool) for _ in range(3)]
    jacs = [Interval(np.zeros((k, 1, n)), np.zeros((k, 1, n))) for _ in range(4)]

    def put(slot, idx, jac):
        jacs[slot].lo[idx], jacs[slot].hi[idx] = jac.lo, jac.hi

    idx = np.arange(k)
    if fcap is not None:
        e = _enc(fcap, blo, bhi)
        keep &= ~((e.hi[:, 0] < -cap_cos) | (e.lo[:, 0] > cap_cos))
        idx = np.flatnonzero(keep)
    eK, jK = _enc(K, blo[idx], bhi[idx], True)
    drop = eK.hi[:, 0] < 0.0
    opened[0][idx] = eK.lo[:, 0] < 0.0
    put(0, idx, jK)
    keep[idx[drop]] = False
    idx = idx[~drop]
    lo_, hi_ = blo[idx], bhi[idx]
    if t_monotone:  # bound on the two t-faces (module docstring)
        f0_hi, f1_lo = hi_.copy(), lo_.copy()
        f0_hi[:, 0], f1_lo[:, 0] = lo_[:, 0], hi_[:, 0]
        faces = ((f1_lo, hi_), (lo_, f0_hi))  # P's max and h's min at t1, h's max at t0
    else:
        faces = ((lo_, hi_), (lo_, hi_))
    eP, jP = _enc(fP, *faces[0], True)
    drop = eP.hi[:, 0] < 0.0
    put(1, idx, jP)
    eP0 = _enc(fP, *faces[1]) if t_monotone else eP
    opened[1][idx] = eP0.lo[:, 0] < 0.0
    keep[idx[drop]] = False
    sel = ~drop
    idx, faces = idx[sel], ((faces[0][0][sel], faces[0][1][sel]),
                            (faces[1][0][sel], faces[1][1][sel]))
    eh1, jh = _enc(fh, *faces[0], True)
    eh0 = _enc(fh, *faces[1]) if t_monotone else eh1
    put(2, idx, jh)
    drop = (eh1.lo[:, 0] > tau) | (eh0.hi[:, 0] < -tau)
    opened[2][idx] = (eh1.lo[:, 0] < -tau) | (eh0.hi[:, 0] > tau)
    keep[idx[drop]] = False
    sel = ~drop
    idx, faces = idx[sel], ((faces[0][0][sel], faces[0][1][sel]),
                            (faces[1][0][sel], faces[1][1][sel]))
    ea1, ja = _enc(fa, *faces[0], True)  # a affine in t: its min is on a t-face
    put(3, idx, ja)
    a_lo = ea1.lo[:, 0]
    if t_monotone:
        a_lo = np.minimum(a_lo, _enc(fa, *faces[1]).lo[:, 0])
    alo[idx] = a_lo
    return keep, alo, opened, jacs


def gt_search(fa: IntervalFunction, fh: IntervalFunction, fP: IntervalFunction,
              fcap: IntervalFunction | None, K: IntervalFunction, lower: np.ndarray,
              upper: np.ndarray, tau: float, cap_cos: float, target: float,
              max_time: float, max_boxes: int = 50_000_000, progress: bool | None = None,
              desc: str = "[GT] LAC off", t_monotone: bool = False) -> GtResult:
    """Rigorous ``inf a`` over ``{|cap| <= cap_cos, K >= 0, P >= 0, |h| <= tau}`` in the root
    boxes ``lower, upper`` (k, n) of ``y = (t, w)`` (module docstring).

    Args:
        fa, fh, fP, fcap: interval functions of ``y`` of ``a``, ``h``, ``P``, ``Q_n . g``
            (``fcap`` None: the root boxes exclude the caps already).
        K: the kernel sum (``K >= 0``: the LAC is off), independent of ``t = y[0]``.
        tau: rest shell half-width; cap_cos: bound on ``|Q_n . g|`` off the caps.
        target: a box is certified once ``a >= target`` on it (> 0: the condition).
        max_time: [s]; max_boxes: limits (the bound stays valid when one stops the search).
        progress: tqdm bar (None: only on a terminal).
        t_monotone: the caller guarantees, for every fixed ``w``, ``P`` increasing, ``h``
            decreasing and ``a`` affine in ``t`` (module docstring): each box is then bounded
            on its two ``t``-faces (tighter: no ``t``-width in the enclosures).

    Returns:
        :class:`GtResult`.
    """
    t0 = time.perf_counter()
    lo, hi = np.atleast_2d(lower).astype(float), np.atleast_2d(upper).astype(float)
    plo = np.full(lo.shape[0], -np.inf)  # inherited lower bounds of a
    w0 = np.where(hi.max(axis=0) > lo.min(axis=0), hi.max(axis=0) - lo.min(axis=0), 1.0)
    certified = np.inf
    best, best_pt = np.inf, None
    boxes = 0
    bar = _progress_bar(progress, desc)
    try:
        while lo.shape[0]:
            if time.perf_counter() - t0 > max_time or boxes >= max_boxes:
                break
            k = min(BATCH, lo.shape[0])
            blo, bhi, bplo = lo[-k:], hi[-k:], plo[-k:]  # depth first: memory stays small
            lo, hi, plo = lo[:-k], hi[:-k], plo[:-k]
            boxes += k
            keep, alo, opened, jacs = _bound(fa, fh, fP, fcap, K, blo, bhi, tau, cap_cos,
                                             t_monotone)
            alo = np.maximum(alo, bplo)
            k_open, p_open, h_open = opened
            jK, jP, jh, ja = jacs
            # feasible centres: the upper estimate of the inf
            mid = np.clip(0.5 * blo + 0.5 * bhi, blo, bhi)
            cand = np.flatnonzero(keep)
            if cand.size:
                m = mid[cand]
                ok = (np.ones(len(m), dtype=bool) if fcap is None
                      else np.abs(fcap.evaluate(m)[:, 0]) <= cap_cos)
                ok &= (K.evaluate(m)[:, 0] >= 0.0) & (fP.evaluate(m)[:, 0] >= 0.0)
                ok &= np.abs(fh.evaluate(m)[:, 0]) <= tau
                if np.any(ok):
                    v = fa.evaluate(m[ok])[:, 0]
                    i = int(np.argmin(v))
                    if v[i] < best:
                        best, best_pt = float(v[i]), m[ok][i].copy()
            done = keep & (alo >= target)
            if np.any(done):
                certified = min(certified, float(alo[done].min()))
            split = np.flatnonzero(keep & ~done)
            if split.size:
                slo, shi, salo = blo[split], bhi[split], alo[split]
                width = shi - slo
                smid = 0.5 * slo + 0.5 * shi
                free = (smid > slo) & (smid < shi)
                score = _share(Interval(ja.lo[split], ja.hi[split]), width)
                score += h_open[split, None] * _share(Interval(jh.lo[split], jh.hi[split]), width)
                score += p_open[split, None] * _share(Interval(jP.lo[split], jP.hi[split]), width)
                score += _WIDTH_WEIGHT * width / w0
                score += k_open[split, None] * _share(Interval(jK.lo[split], jK.hi[split]),
                                                      width)
                score = np.where(free, score, -1.0)
                dim = np.argmax(score, axis=1)
                final = ~np.any(free, axis=1)
                if np.any(final):  # no midpoint left: can only stay in the bound
                    certified = min(certified, float(salo[final].min()))
                s = ~final
                slo, shi, salo, dim = slo[s], shi[s], salo[s], dim[s]
                rows = np.arange(slo.shape[0])
                cut = 0.5 * slo[rows, dim] + 0.5 * shi[rows, dim]
                l_hi, r_lo = shi.copy(), slo.copy()
                l_hi[rows, dim] = cut
                r_lo[rows, dim] = cut
                lo = np.concatenate([lo, slo, r_lo])
                hi = np.concatenate([hi, l_hi, shi])
                plo = np.concatenate([plo, salo, salo])
            if bar is not None:
                bar.update(k)
                bar.set_postfix(pending=lo.shape[0], best=f"{best:.4g}", refresh=False)
    finally:
        if bar is not None:
            bar.close()
    converged = lo.shape[0] == 0
    bound = certified if converged else min(certified, float(plo.min()))
    return GtResult(float(bound), best, best_pt, boxes, int(lo.shape[0]), converged,
                    time.perf_counter() - t0)


def _progress_bar(progress: bool | None, desc: str):
    if progress is False or (progress is None and not sys.stderr.isatty()):
        return None
    from tqdm.auto import tqdm

    return tqdm(desc=desc, unit="box", leave=False, disable=None if progress is None else False)


def gt_bound(pp: PolarRestProblem, target: float, max_time: float,
             progress: bool | None = None) -> GtResult:
    """The [GT] search over a :class:`PolarRestProblem` (the caps are its root boxes'
    ``theta`` bounds): :func:`gt_search` with ``t_monotone`` when ``F0`` is affine."""
    fa, fh, fP = (IntervalFunction(f, continuous=True) for f in (pp.a, pp.h, pp.P))
    return gt_search(fa, fh, fP, None, pp.kernel, pp.lower, pp.upper, pp.tau, 1.0, target,
                     max_time, progress=progress, t_monotone=pp.t_monotone)


@dataclass
class PolarRestProblem:
    """[GT]'s functions of ``y = (t, theta, v)`` in the polar chart about ``g``
    (:class:`~vpf_sym.certify._kernel_enclosure.PolarChart`): ``q = c + (R + t) u``.

    Attributes:
        a, h, P: SX functions (``Q_t . F0``, the normal balance, ``-Q_n . F0``).
        kernel: the kernel sum ``K`` (``K >= 0``: ``chi_T >= 1 - THETA``).
        q: ``y -> q``; lower, upper: root boxes (k, n); tau: rest shell half-width.
        t_monotone: ``F0`` is affine in ``q`` (gravity compensated PD): ``P`` increasing,
            ``h`` decreasing, ``a`` affine in ``t`` along every ray.
    """

    a: ca.Function
    h: ca.Function
    P: ca.Function
    kernel: SphereKernelSum
    q: ca.Function
    lower: np.ndarray
    upper: np.ndarray
    tau: float
    t_monotone: bool


def polar_rest_problem(scenario, robot, oc, fld, gains: dict, nd) -> PolarRestProblem:
    """The [GT] functions of one obstacle in the polar chart about ``g`` (the rest problem
    ``nd`` of :func:`~vpf_sym.certify._nd_blac.nd_rest_problem` gives ``tau`` and the caps:
    ``|Q_n . g| <= cap_cos`` is ``theta`` in ``[theta_c, pi - theta_c]``, exactly, so the caps
    are the root boxes' ``theta`` bounds).

    With ``u = cos(theta) gh + sin(theta) e`` (``gh = g / |g|``): ``s = Q_n . g = |g|
    cos(theta)``, ``P_n g = |g| sin(theta) (sin(theta) gh - cos(theta) e)``, ``|P_n g| = |g|
    sin(theta)``: the controller's ``Q_t = P_n g / sqrt(|P_n g|^2 + eps^2)`` without the
    cancellation of ``g - s u`` next to ``xi_r`` (where the face chart's enclosures fail)."""
    from vpf_sym.certify import _nd_blac as nb
    from vpf_sym.control._sx_fields import _shell

    lac = fld.lac
    n = fld.dim
    g = np.asarray(lac.g, dtype=float)
    gn = float(np.linalg.norm(g))
    chart = PolarChart(g)
    y = ca.SX.sym("y", n + 1)
    t, th = y[0], y[1]
    v = y[2:]
    e = ca.mtimes(ca.DM(chart.E), v / ca.norm_2(v))
    u = ca.cos(th) * ca.DM(chart.gh) + ca.sin(th) * e
    R, delta = float(fld.region.radius), float(fld.delta)
    c = np.asarray(fld.region.center, dtype=float)
    q = ca.DM(c) + (R + t) * u
    nq = robot.nq
    sym = robot.symbolic(scenario.frame)
    kp = np.broadcast_to(np.asarray(scenario.pd.kp, dtype=float), (nq,))
    qd = np.asarray(scenario.target, dtype=float)
    grav = sym.g(q)
    gc = bool(scenario.pd.gravity_compensation)
    F0 = -ca.DM(kp) * (q - ca.DM(qd)) + (grav if gc else 0) - grav
    tang = ca.sin(th) * ca.DM(chart.gh) - ca.cos(th) * e  # unit, P_n g = |g| sin(theta) tang
    den = ca.sqrt((gn * ca.sin(th)) ** 2 + float(lac.eps) ** 2)
    a = gn * ca.sin(th) * ca.dot(tang, F0) / den
    P = -ca.dot(u, F0)
    a_ = R + float(fld.delta_d)
    v2 = _shell(n, nb._max(R + t, a_), a_, R + delta)
    eps = gains.get(nb.EPS_KEY)
    alpha1 = float(gains["alpha1"])
    a1 = alpha1 if eps is None else nb._min(alpha1, nb._max(P, 0.0) + float(eps))
    h = a1 * v2 - P
    kern = SphereKernelSum(c, R, lac.samples,
                           np.asarray(lac.labels, dtype=float) - nb._avg_threshold(1.0 - nb.THETA),
                           float(lac.width), chart)
    th_c = float(np.arccos(min(nd.cap_cos / gn, 1.0)))
    m = n - 1
    lo_l, hi_l = [], []
    for j in range(m):  # faces v_j = -1, +1 of [-1, 1]^(n-1)
        for sgn in (-1.0, 1.0):
            lo_v, hi_v = -np.ones(m), np.ones(m)
            lo_v[j] = hi_v[j] = sgn
            lo_l.append(np.concatenate([[0.0, max(th_c - 1e-12, 0.0)], lo_v]))
            hi_l.append(np.concatenate([[delta, min(np.pi - th_c + 1e-12, np.pi)], hi_v]))
    fn = lambda name, ex: ca.Function(name, [y], [ex])  # noqa: E731
    linear = gc and bool(np.all(kp > 0))
    return PolarRestProblem(fn("a", a), fn("h", h), fn("P", P), kern, fn("q", q),
                            np.array(lo_l), np.array(hi_l), float(nd.tau), linear)
