"""The [GT] condition with the controller's tilted ``Q_n``, bounded per piece of ``Gamma_T``
(private; issue #5, used by :func:`vpf_sym.certify.blac.lac_conditions`).

**Rest points over Gamma_T** (2-D, task space). At rest (``v = 0``) the closed loop's
field-space acceleration is ``a = f_x + Lambda^-1 (F_n Q_n + F_t)`` (MATH.md [7], [18];
``Lambda^-1 = J D^-1 J^T``, ``f_x = f_x(q, 0)``), with the controller's
(:meth:`vpf_sym.control.steering.Steering.force`) PPC force ``F_n = alpha1' V2n >= 0`` (the
brake ``C_qdot (-Q_n . v)_+`` is 0 at rest; no clamp) and LAC force
``F_t = alpha2 w s_l R90 Q_n``: ``w = V2t (1 - chi_T)`` in ``[0, 1]`` (``V2t = clip(2 V1n / C,
0, 1)``, ``chi_T`` linear in the curve parameter ``s`` between the nodes ``chi_grid``) and
``s_l`` the smoothed sub-domain sign of :class:`~vpf_sym.control._planar.PlanarBandField`
(``|s_l| <= 1``, of the region's sense ``sigma`` away from the cut ``rho_r``). Write
``Q_n = cos(theta) e_n + sin(theta) tau`` (``tau = R90 e_n``, ``theta`` signed), so
``R90 Q_n = cos(theta) tau - sin(theta) e_n``, and let ``m = e_n^T Lambda^-1 e_n``,
``c = e_n^T Lambda^-1 tau`` (``|c| = k = |P_n Lambda^-1 e_n|`` in 2-D),
``B = tau^T Lambda^-1 tau``, ``phi0 = e_n^T f_x``, ``f_t = tau^T f_x``. Then

.. math::

    e_n^\\top a &= \\phi_0 + F_n m_Q + a_L,\\quad m_Q = m\\cos\\theta + c\\sin\\theta,\\quad
        a_L = \\alpha_2 w s_l (c\\cos\\theta - m\\sin\\theta) \\\\
    \\tau^\\top a &= f_t + F_n (c\\cos\\theta + B\\sin\\theta)
        + \\alpha_2 w s_l (B\\cos\\theta - c\\sin\\theta)

and a rest point needs both to vanish. With ``|theta| <= Theta`` and ``W >= w`` on a piece:

1. ``a_L >= -A``, ``A = alpha2 W (k + m u_in)``, ``u_in >= (sigma sin(theta))_+`` (the tilt
   that turns the LAC's pull inward; ``sin(Theta)`` where ``sigma = 0``). If
   ``phi0 - A > 0``, then ``e_n^T a > 0`` (``F_n m_Q >= 0``): no rest point.
2. Else, at a rest point ``F_n m_Q = -phi0 - a_L <= A - phi0``, so
   ``F_n <= (A - phi0)_+ / (m cos(Theta) - k sin(Theta))``, and
   ``sigma tau^T a >= sigma f_t - F_n (k + B u_out) - alpha2 W k sin(Theta)`` with
   ``u_out >= (-sigma sin(theta))_+`` (the tilt that turns the PPC's force away from
   ``xi_r``; ``B cos(theta) >= 0``). If that is ``> 0``: no rest point.

So ``max(phi0 - A, sigma f_t - F_n (k + B u_out) - alpha2 W k sin(Theta)) > 0`` on every piece
(the first term alone on the strip round ``rho_r``, ``sigma = 0``) certifies that ``Gamma_T``'s
band has no rest point. The pre-tilt form (``Theta = 0``, ``W = 1``, ``k`` one constant over
``A_delta_d``) was ``max(phi0 - alpha2 k, sigma f_t)``: it treated ``Q_t`` as orthogonal to
``e_n`` (the pull is up to ``alpha2 (k + m sin(Theta))``) and dropped the PPC's tangential
component ``F_n (c cos(theta) + B sin(theta))`` (with a tilt, up to ``(-phi0) tan(Theta)``).

*Sharpness.* ``sup |c cos(theta) - m sin(theta)|`` over ``|theta| <= Theta`` is
``k cos(Theta) + m sin(Theta)`` when ``k tan(Theta) <= m``: ``k + m sin(Theta)`` over-states
it by ``k (1 - cos(Theta))`` only (``<= 0.0016`` in the paper scene, where ``k <= 0.02`` is an
enclosure width: ``Lambda^-1 = I/M`` for the point-mass polar arm). The sense of the tilt
matters more: near a convex corner ``sin(theta)`` has one sign on each side, so one of
``u_in``, ``u_out`` is ~0 there.

**Local bound.** ``Theta``, the sense bounds and ``W`` are taken per *piece* of each region of
:func:`~vpf_sym.certify.blac.gamma_t_regions`: :func:`piece_range` maps a piece's parameter box
to an enclosing ``(s, q)`` range; :func:`piece_constants` takes, over the boxes of
:func:`~vpf_sym.certify._field_angle.planar_tan_enclosure` (``0 <= q <= delta``) that meet
it, the largest ``|tan(theta)|``, the signed ``tan(theta)`` range and the largest ``V1n``,
and the smallest node value of ``chi_T`` over the grid cells it meets; ``k(y)``, ``m(y)``,
``B(y)``, ``phi0(y)``, ``f_t(y)`` stay pointwise SX expressions (:func:`gt_function`).
:func:`gt_bound` quarters the worst piece until the bound is positive (or the tilt is gone).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import casadi as ca
import numpy as np

from vpf_sym.certify import _field_angle as _fa
from vpf_sym.certify import _planar_enclosure as _pe
from vpf_sym.certify import interval as iv
from vpf_sym.certify.interval import Interval
from vpf_sym.exceptions import CertificationError

__all__ = ["PAD", "gt_bound", "gt_function", "piece_constants", "piece_range", "split_region",
           "tilt_factors"]

PAD = 1e-9  # outward pad of a piece's (s, q) range [field units]: >> float error of project
MAX_ROUNDS = 40  # refinement rounds (each quarters the piece with the smallest bound)
FINAL_THREE_WAYS = 3  # pieces with the smallest bounds also get the sampled and IPOPT values
REFINE_MIN = 1e-3  # no split once sin(Theta) <= this (the tilt terms are then ~1e-3 of m, B)
REFINE_BELOW = 0.0  # ... nor once the smallest bound is above this (the condition holds)
RANGE_SAMPLES = 65  # checks of the monotone s(y) along a piece's free parameter
CHECK_TOL = 1e-6  # [field units] of those checks (the projection's float noise is ~1e-8 at a
#                   line-arc junction; the range is padded by the noise seen)
MQ_FLOOR = 1e-9  # floor of the m_Q bound in F_n (F_n huge, the term void, if m_Q is not > 0)
FLOAT_SLACK = 1e-12  # V1n of the controller's float evaluation vs the exact interpolant


def piece_range(cell, lo: np.ndarray, hi: np.ndarray, curve) -> tuple[float, float, float, float]:
    """``(s_lo, s_hi, q_lo, q_hi)`` enclosing the normal coordinates of every point of the
    parameter box ``[lo, hi]`` of a box obstacle's ``cell`` (``s`` unwrapped: ``s_lo`` in
    ``[0, P)``, ``s_hi`` may pass the period ``P``).

    On those cells (:mod:`~vpf_sym.certify.conditions`) ``q_n = t = y[0]`` exactly, and the
    foot point on ``Gamma`` depends on the single free parameter only: affinely on a face, by
    the polar angle of ``w = (1, p)`` or ``(p, 1)`` on a corner; so ``s`` is monotone in it
    and independent of ``t``, and the hull of the corner images, padded by ``PAD``, encloses
    the image (padded also by the float noise of the projection seen between the two ``t``
    levels). Both facts are checked at ``RANGE_SAMPLES`` points (to ``CHECK_TOL``).

    Raises:
        CertificationError: ``s`` is not monotone, or ``q`` differs from ``t``.
    """
    P = float(curve.period)
    free = [j for j in range(1, lo.size) if hi[j] > lo[j]]
    if len(free) > 1:
        raise CertificationError(f"cell '{cell.name}': expected one parameter along Gamma "
                                 "per [GT] piece (2-D)")
    y = np.tile(lo, (2 * RANGE_SAMPLES, 1)).astype(float)
    if free:
        j = free[0]
        p = np.linspace(lo[j], hi[j], RANGE_SAMPLES)
        y[:RANGE_SAMPLES, j] = y[RANGE_SAMPLES:, j] = p
    y[:RANGE_SAMPLES, 0], y[RANGE_SAMPLES:, 0] = lo[0], hi[0]
    s, q = curve.project(np.asarray(cell.x(y.T)).T)
    s0 = float(s[0])
    su = s0 + np.mod(s - s0 + 0.5 * P, P) - 0.5 * P  # unwrapped around the first foot
    d = np.diff(su[:RANGE_SAMPLES])
    drift = float(np.max(np.abs(su[:RANGE_SAMPLES] - su[RANGE_SAMPLES:])))  # float noise only
    if not (np.all(d >= -CHECK_TOL) or np.all(d <= CHECK_TOL)) or drift > CHECK_TOL or \
            np.max(np.abs(q - y[:, 0])) > CHECK_TOL:
        raise CertificationError(f"cell '{cell.name}': the curve parameter is not monotone in "
                                 "the cell parameter (or q_n != t): cannot map a [GT] piece "
                                 "to its (s, q) range")
    a, b = float(su.min()) - PAD - drift, float(su.max()) + PAD + drift
    shift = math.floor(a / P) * P
    return a - shift, b - shift, float(lo[0]) - PAD, float(hi[0]) + PAD


def split_region(lo: np.ndarray, hi: np.ndarray, n: int,
                 axis: int | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` equal slices of the box ``[lo, hi]`` along ``axis`` (default: its free parameter
    along Gamma, ``y[1:]``; ``0``: the level ``t = q_n``)."""
    if axis is None:
        free = [j for j in range(1, lo.size) if hi[j] > lo[j]]
        if not free:
            return [(lo.copy(), hi.copy())]
        axis = free[0]
    if n <= 1 or not hi[axis] > lo[axis]:
        return [(lo.copy(), hi.copy())]
    edges = np.linspace(lo[axis], hi[axis], n + 1)
    edges[0], edges[-1] = lo[axis], hi[axis]
    out = []
    for a, b in itertools.pairwise(edges):
        pl, ph = lo.copy(), hi.copy()
        pl[axis], ph[axis] = a, b
        out.append((pl, ph))
    return out


def _meets(enc: dict, s_lo: float, s_hi: float, q_lo: float, q_hi: float,
           P: float) -> np.ndarray:
    """Enclosure boxes meeting the range (``s`` periodic: the range and its shift by ``-P``)."""
    qm = (enc["q_hi"] >= q_lo) & (enc["q_lo"] <= q_hi)
    sm = np.zeros_like(qm)
    for sh in (0.0, -P):
        sm |= (enc["s_hi"] >= s_lo + sh) & (enc["s_lo"] <= s_hi + sh)
    return qm & sm


def _signed_sin(tan_lo: float, tan_hi: float) -> tuple[float, float]:
    """Outward bounds of ``sin(theta) = t / sqrt(1 + t^2)`` (increasing) for ``t`` in
    ``[tan_lo, tan_hi]`` (infinite ends give -1 / 1)."""
    def f(t: float, side: int) -> float:
        if not np.isfinite(t):
            return float(np.sign(t))
        x = Interval(np.array([t]), np.array([t]))
        r = iv.div(x, iv.sqrt(iv.add(iv.sq(x), Interval(np.ones(1), np.ones(1)))))
        return float(max(-1.0, min(1.0, r.lo[0] if side < 0 else r.hi[0])))
    return f(tan_lo, -1), f(tan_hi, 1)


def piece_constants(enc: dict, lac, period: float, rng: tuple[float, float, float, float]
                    ) -> dict:
    """Rigorous ``Theta``, the sense of the tilt and ``W`` of one piece with ``(s, q)`` range
    ``rng`` (module docstring) from the enclosure ``enc``
    (:func:`~vpf_sym.certify._field_angle.planar_tan_enclosure` with ``q_max = delta``, over
    boxes covering the range) and the field's :class:`~vpf_sym.control._planar.PlanarLac`.

    Returns:
        dict ``tan`` (upper bound of ``tan(theta)``, ``inf`` if some box has ``sup V_q >= 0``),
        ``sin`` (upper bound of ``sin(theta)``, 1 if unbounded), ``cos`` (lower bound of
        ``cos(theta)``), ``sin_lo, sin_hi`` (bounds of the signed ``sin(theta) = Q_n . tau``),
        ``v2t`` (upper bound of ``V2t``), ``off`` (upper bound of ``1 - chi_T``), ``weight``
        (``v2t * off``, rounded up), ``boxes`` (enclosure boxes used).
    """
    from vpf_sym.control.fields import C_V1N

    s_lo, s_hi, q_lo, q_hi = rng
    mask = _meets(enc, s_lo, s_hi, q_lo, q_hi, period)
    if not np.any(mask):
        raise CertificationError("a [GT] piece meets no box of the field-angle enclosure")
    tan = float(np.max(enc["tan_box"][mask]))
    _, cos, sin = _fa._from_tan(tan) if np.isfinite(tan) else (0.0, 0.0, 1.0)
    sin_lo, sin_hi = _signed_sin(float(np.min(enc["tan_lo"][mask])),
                                 float(np.max(enc["tan_hi"][mask])))
    v_hi = float(np.max(enc["V"].hi[mask])) + FLOAT_SLACK
    v2t = min(1.0, float(np.nextafter(2.0 * v_hi / C_V1N, np.inf)))
    chi = np.asarray(lac.chi_s, float)
    h = period / len(chi)  # chi_grid is uniform on [0, P) (partition.smooth_labels_periodic)
    i0, i1 = math.floor(s_lo / h) - 1, math.ceil(s_hi / h) + 1  # + one node each side: safe
    nodes = chi[np.mod(np.arange(i0, i1 + 1), len(chi))]
    # 1 - chi_T at a point is >= 0 and <= 1 - (smallest node value), up to the rounding of
    # the controller's convex combination (a few ulp; FLOAT_SLACK covers it)
    off = min(1.0, float(np.nextafter(1.0 - float(np.min(nodes)), np.inf)) + FLOAT_SLACK)
    weight = float(np.nextafter(v2t * off, np.inf))
    return {"tan": tan, "sin": sin, "cos": cos, "sin_lo": sin_lo, "sin_hi": sin_hi,
            "v2t": v2t, "off": off, "weight": weight, "boxes": int(np.sum(mask))}


def tilt_factors(sigma: float, pc: dict) -> tuple[float, float]:
    """``(u_in, u_out)``: upper bounds of ``(sigma sin(theta))_+`` (the tilt that turns the
    LAC's pull inward) and of ``(-sigma sin(theta))_+`` (the tilt that turns the PPC's force
    away from ``xi_r``) on a piece with constants ``pc``; ``sigma = 0`` (the sense of ``Q_t``
    unknown): both ``sin(Theta)``."""
    if sigma == 0.0:
        return pc["sin"], pc["sin"]
    lo, hi = (pc["sin_lo"], pc["sin_hi"]) if sigma > 0 else (-pc["sin_hi"], -pc["sin_lo"])
    return min(max(hi, 0.0), pc["sin"]), min(max(-lo, 0.0), pc["sin"])


def gt_function(cell, sigma: float, alpha2: float, weight: float, u_in: float, u_out: float,
                sin_abs: float, cos_lo: float, k_const: float | None = None) -> ca.Function:
    """``y -> max(phi0 - A, sigma f_t - F_n (k + B u_out) - alpha2 W k sin(Theta))`` on one
    piece (module docstring): ``A = alpha2 W (k + m u_in) >= -a_n``, ``F_n = (A - phi0)_+ /
    (m cos(Theta) - k sin(Theta))`` (the largest PPC force a rest point can need),
    ``B = tau^T Lambda^-1 tau``; ``phi0 = e_n^T f_x(q, 0)``, ``f_t = tau^T f_x(q, 0)`` [field
    units/s^2]; ``sigma = 0``: the first term alone. ``u_in``, ``u_out``:
    :func:`tilt_factors`; ``sin_abs = sin(Theta)``, ``cos_lo <= cos(Theta)``.

    ``k = sqrt(|P_n Lambda^-1 e_n|^2)`` at ``y``, or the constant ``k_const``: with no tilt
    (``u_in = u_out = sin_abs = 0``, ``cos_lo = 1``) and ``weight = 1`` the first term is the
    pre-tilt ``phi0 - alpha2 k``, and with ``k_const = 0`` as well the whole is the pre-tilt
    ``max(phi0 - alpha2 k, sigma f_t)``."""
    y = ca.SX.sym("y", cell.y_lower.shape[1])
    # + 1e-24 (k + 1e-12 at most): a finite gradient where P_n Lambda^-1 e_n = 0 (IPOPT)
    k = ca.sqrt(ca.fmax(cell.coupling(y), 0.0) + 1e-24) if k_const is None else ca.SX(k_const)
    m, phi0 = cell.m(y), cell.rest_phi(y)
    pull = alpha2 * weight * (k + u_in * m)
    out = phi0 - pull
    if sigma != 0.0:
        m_q = ca.fmax(cos_lo * m - sin_abs * k, MQ_FLOOR)  # <= m_Q; a tiny floor: conservative
        f_n = ca.fmax(pull - phi0, 0.0) / m_q
        tang = (sigma * cell.blac_ft(y) - f_n * (k + u_out * cell.blac_B(y))
                - alpha2 * weight * sin_abs * k)
        out = ca.fmax(out, tang)
    return ca.Function("gamma_t", [y], [out])


def _enclosure(fld, delta: float, P: float, s_ranges: list[tuple[float, float]]) -> dict:
    """The enclosure of the field's angle over ``0 <= q <= delta`` and ``s_ranges``; for a
    field without one (not a line-arc table) a single box with ``tan = inf``
    (``sin(Theta) = 1``) and ``V1n <= C``."""
    from vpf_sym.control._curve2d import ArcLineCurve
    from vpf_sym.control._grid import PiecewiseGrid
    from vpf_sym.control.fields import C_V1N

    if isinstance(fld.grid1, PiecewiseGrid) and isinstance(fld.curve, ArcLineCurve):
        return _pe.planar_tan_enclosure(fld, delta, s_ranges=s_ranges)
    one = np.ones(1)
    return {"tan_box": np.full(1, np.inf), "tan_lo": np.full(1, -np.inf),
            "tan_hi": np.full(1, np.inf), "s_lo": 0.0 * one, "s_hi": P * one,
            "q_lo": -one, "q_hi": (delta + 1.0) * one, "V": Interval(-C_V1N * one,
                                                                         C_V1N * one)}


def gt_bound(oc, fld, regions: list, alpha2: float, opts: dict,
             enc: dict | None = None) -> tuple[Any, dict]:
    """Rigorous ``inf`` of :func:`gt_function` over ``regions`` (``(cell, lo, hi, sigma)`` of
    :func:`~vpf_sym.certify.blac.gamma_t_regions`): ``> 0`` means no rest point there.

    Each region starts as one piece; then, up to ``MAX_ROUNDS`` times, the piece with the
    smallest bound is quartered (halved along Gamma and in ``q_n``; each quarter gets its own
    ``Theta`` and ``W``) while that bound is ``<= REFINE_BELOW`` and its ``sin(Theta)`` is
    ``> REFINE_MIN``. Every piece's bound holds on the whole piece, so the minimum over the
    pieces holds over the union whatever the refinement. Pieces are bounded by
    branch-and-bound alone, to the certificate's ``rel_gap``; the ``FINAL_THREE_WAYS`` pieces
    with the smallest bounds are then bounded the three ways (sampled, IPOPT, rigorous) to a
    5x tighter gap, like the other functions of ``q`` alone (the coarser bound of any other
    piece is still a lower bound there: the minimum stays rigorous).

    Returns:
        ``(bound, info)``: the merged :class:`~vpf_sym.certify.certificate.Bound` and dict
        ``pieces``, ``rounds``, ``theta_max`` (largest ``Theta`` over the pieces [rad]),
        ``theta_worst`` and ``weight_worst`` (of the piece with the smallest bound),
        ``tan_finite`` (every enclosure box met has ``sup V_q < 0``), ``enc_time`` [s].
    """
    import time

    from vpf_sym.certify.bnb import minimize
    from vpf_sym.certify.certificate import Bound
    from vpf_sym.certify.certify import _merge, _state_fns, _three_ways

    tight = dict(opts, rel_gap=opts["rel_gap"] / 5)
    quantity = ("inf max(phi0 - A, sigma f_t - F_n (k + B u_out) - alpha2 W k sin(Theta)) "
                "over the band on Gamma_T")
    t0 = time.perf_counter()
    P = float(fld.curve.period)
    if enc is None:
        enc = _enclosure(fld, oc.delta, P, [piece_range(c, lo, hi, fld.curve)[:2]
                                            for c, lo, hi, _ in regions])
    enc_time = time.perf_counter() - t0

    def piece(cell, lo, hi, sigma):
        pc = piece_constants(enc, fld.lac, P, piece_range(cell, lo, hi, fld.curve))
        fn = gt_function(cell, sigma, alpha2, pc["weight"], *tilt_factors(sigma, pc), pc["sin"],
                         pc["cos"])
        t1 = time.perf_counter()
        r = minimize(fn, lo, hi, rel_gap=opts["rel_gap"], max_time=opts["max_time"],
                     progress=False, desc=quantity)
        state = None if r.best_point is None else _state_fns(oc, cell)[1](r.best_point)
        b = Bound(quantity, "min", r.bound, r.best_value, r.best_value, r.gap, state,
                  r.converged, r.boxes_explored, time.perf_counter() - t1)
        return {"cell": cell, "lo": lo, "hi": hi, "sigma": sigma, "pc": pc, "fn": fn,
                "bound": b}

    pieces = [piece(*r) for r in regions]
    rounds = 0
    for rounds in range(1, MAX_ROUNDS + 1):  # noqa: B007 (reported)
        i = min(range(len(pieces)), key=lambda j: pieces[j]["bound"].rigorous)
        w = pieces[i]
        if not (w["bound"].rigorous <= REFINE_BELOW and w["pc"]["sin"] > REFINE_MIN):
            rounds -= 1
            break
        quarters = [q for half in split_region(w["lo"], w["hi"], 2)
                    for q in split_region(*half, 2, axis=0)]
        del pieces[i]
        pieces.extend(piece(w["cell"], lo, hi, w["sigma"]) for lo, hi in quarters)
    pieces.sort(key=lambda p: p["bound"].rigorous)
    for p in pieces[:FINAL_THREE_WAYS]:
        p["bound"] = _three_ways(p["fn"], p["lo"][None], p["hi"][None], "min", quantity,
                                 _state_fns(oc, p["cell"])[1], **tight)
    worst = min(pieces, key=lambda p: p["bound"].rigorous)
    return _merge([p["bound"] for p in pieces]), {
        "pieces": len(pieces), "rounds": rounds,
        "theta_max": max(math.asin(p["pc"]["sin"]) for p in pieces),
        "theta_worst": math.asin(worst["pc"]["sin"]), "weight_worst": worst["pc"]["weight"],
        "tan_finite": all(np.isfinite(p["pc"]["tan"]) for p in pieces), "enc_time": enc_time}
