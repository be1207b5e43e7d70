"""Upper bound of the angle ``theta`` between the controller's ``Q_n`` and ``e_n`` over
``A_delta_d`` (private; issue #5, MATH.md §4 with ``m`` replaced by ``m_Q``).

The PPC pushes along ``Q_n = -grad V1n / |grad V1n|`` ([13]) of the field *as implemented*,
so its normal acceleration is ``alpha1 m_Q``, ``m_Q = e_n^T Lambda^-1 Q_n``. Writing
``Q_n = cos(theta) e_n + sin(theta) t`` (``t`` a unit tangent) and using ``Lambda^-1``
symmetric, ``e_n^T Lambda^-1 t = (P_n Lambda^-1 e_n)^T t``, so

.. math::

    m_Q \\ge \\cos\\theta\\, m - \\sin\\theta\\, |P_n \\Lambda^{-1} e_n|
        \\ge \\cos\\theta_{\\max} \\inf m - \\sin\\theta_{\\max} \\sup |P_n\\Lambda^{-1}e_n|

(for fixed ``m, k >= 0`` the middle form decreases in ``theta`` on ``[0, pi/2]``). Likewise a
LAC direction ``Q_t`` (``|Q_t| <= 1``, ``Q_t . Q_n = 0``) has ``|e_n . Q_t| <= sin(theta)``,
so ``|e_n^T Lambda^-1 Q_t| <= sin(theta_max) sup m + sup |P_n Lambda^-1 e_n|``.

How ``theta_max`` is obtained, by field type:

- :class:`~vpf_sym.control.fields.RadialBandField` (balls) and
  :class:`~vpf_sym.control.fields.OffsetBandField` (distance fields): ``Q_n = e_n`` exactly,
  ``theta = 0``.
- :class:`~vpf_sym.control._planar.PlanarBandField` on a line-arc curve (2-D boxes):
  **rigorous**. In normal coordinates ``grad V1n = V_q n + V_s |grad s| t`` (``t = R90 n``,
  ``n = e_n``), so ``tan(theta) = |V_s| |grad s| / (-V_q)`` where ``V_q < 0``. On every grid
  cell the controller's interpolant is one tensor-product cubic (:mod:`~vpf_sym.control._grid`);
  each cell is split into ``sub x sub`` boxes, on which ``V_s`` and ``V_q`` are enclosed by
  their tensor Bernstein coefficients (exact rational basis matrices, products and sums in
  outward-rounded interval arithmetic, :mod:`~vpf_sym.certify.interval`), and the chart factor
  ``|grad s| = (1 + kappa q_ref) / (1 + kappa q)`` (lines: 1) in interval arithmetic. What is
  enclosed is the interpolant as a function of exact normal coordinates; the float rounding of
  the controller's own evaluation (~1e-16 relative) is not (:mod:`._planar_enclosure`).
- Other tabulated fields (3-D/N-D box tables): **sampled** (the largest angle at random
  points of the inner band; a lower estimate, never called rigorous).

The brake ``alpha1'' = C_qdot (-Q_n . v)_+`` also sees ``Q_n``, not ``q_n' = e_n . v``: a
tangential velocity can hide inward motion from it (deficit ``C_qdot sin(theta) |P_n v|``), so
[8b]'s stopping argument is redone in ``psi = V1n``: ``-Q_n . v = psi' / |grad psi|``, and
:func:`level_depth` gives the depth ``D`` that replaces ``delta_d`` (``D = delta_d`` when
``Q_n = e_n``, or for ``V1n`` linear in ``q_n``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from vpf_sym.certify import interval as iv
from vpf_sym.certify._planar_enclosure import SUBDIVISIONS, level_depth, planar_tan_enclosure
from vpf_sym.certify.interval import Interval

__all__ = ["FieldAngle", "field_angle", "lac_coupling_bound", "mq_lower_bound", "sampled_mq"]

N_SAMPLES = 4096  # points of the sampled estimate (fields without a rigorous enclosure)


@dataclass(frozen=True)
class FieldAngle:
    """Bound of the angle between ``Q_n`` and ``e_n`` over ``A_delta_d`` (or over
    ``0 <= q_n <= q_max``, :func:`field_angle`).

    Attributes:
        theta_max: upper bound (``rigorous``) or sampled maximum of ``theta`` [rad].
        cos_lo: lower bound of ``cos(theta)``; sin_hi: upper bound of ``sin(theta)``.
        rigorous: the bound holds at every point of the set.
        method: how it was obtained (for the certificate).
        sampled: largest angle measured at sample points [rad] (diagnostic; ``theta_max``
            itself when sampled).
        boxes: boxes enclosed (rigorous) or points sampled; time: wall time [s].
        depth: rigorous lower bound of the depth of ``A_delta_d`` seen by the controller's
            brake (:func:`level_depth`; ``delta_d`` when ``Q_n = e_n``), or None (sampled
            fields: [8b] then needs the ``cos(theta)`` form and the slack condition [8c]).
    """

    theta_max: float
    cos_lo: float
    sin_hi: float
    rigorous: bool
    method: str
    sampled: float
    boxes: int
    time: float
    depth: float | None = None

    @property
    def zero(self) -> bool:
        """``Q_n = e_n`` exactly on ``A_delta_d``."""
        return self.sin_hi == 0.0


def _from_tan(tan_hi: float) -> tuple[float, float, float]:
    """``(theta_max, cos_lo, sin_hi)`` from an upper bound of ``tan(theta)``, outward."""
    if tan_hi == 0.0:
        return 0.0, 1.0, 0.0
    t = Interval(np.array([tan_hi]), np.array([tan_hi]))
    root = iv.sqrt(iv.add(iv.sq(t), Interval(np.ones(1), np.ones(1))))
    cos_lo = float(iv.inv(root).lo[0])
    sin_hi = min(1.0, float(iv.div(t, root).hi[0]))
    return float(np.nextafter(math.atan(tan_hi), np.inf)) * (1 + 1e-15), cos_lo, sin_hi


def mq_lower_bound(m_min: float, k_max: float, angle: FieldAngle) -> float:
    """Rigorous ``inf m_Q >= cos(theta_max) inf m - sin(theta_max) sup |P_n Lambda^-1 e_n|``
    (module docstring); ``inf m`` itself when ``theta = 0``."""
    if angle.zero:
        return float(m_min)
    one = np.ones(1)
    r = iv.sub(iv.mul(Interval(angle.cos_lo * one, angle.cos_lo * one), Interval(m_min * one,
                                                                                  m_min * one)),
               iv.mul(Interval(angle.sin_hi * one, angle.sin_hi * one), Interval(k_max * one,
                                                                                 k_max * one)))
    return float(r.lo[0])


def lac_coupling_bound(m_max: float, k_max: float, angle: FieldAngle) -> float:
    """Rigorous ``sup |e_n^T Lambda^-1 Q_t| <= sin(theta_max) sup m + sup |P_n Lambda^-1 e_n|``
    for a LAC direction ``|Q_t| <= 1`` orthogonal to ``Q_n``; ``sup |P_n Lambda^-1 e_n|``
    itself when ``theta = 0``."""
    if angle.zero:
        return float(k_max)
    one = np.ones(1)
    r = iv.add(iv.mul(Interval(angle.sin_hi * one, angle.sin_hi * one),
                      Interval(m_max * one, m_max * one)), Interval(k_max * one, k_max * one))
    return float(r.hi[0])


def _sampled_angle(field, oc, n: int, seed: int = 0, q_max: float | None = None) -> float:
    """Largest ``theta`` at ``n`` random points of ``0 <= q_n <= q_max`` (default
    ``delta_d``: the inner band) of ``oc``'s cells [rad]."""
    from vpf_sym.control._pointwise import normal_hessian

    rng = np.random.default_rng(seed)
    worst = 0.0
    per = max(1, n // max(1, len(oc.cells)))
    for cell in oc.cells:
        lo, hi = cell.roots(oc.delta_d if q_max is None else q_max)
        k = rng.integers(0, lo.shape[0], per)
        y = lo[k] + rng.random((per, lo.shape[1])) * (hi[k] - lo[k])
        x = np.array([np.asarray(cell.x(yi)).ravel() for yi in y])
        Qn = field.Qn(x)
        e = np.array([normal_hessian(field.region, xi)[0] for xi in x])
        c = np.clip(np.sum(Qn * e, axis=1), -1.0, 1.0)
        worst = max(worst, float(np.max(np.arccos(c))))
    return worst


def field_angle(field, oc, *, sub: int = SUBDIVISIONS, n_samples: int = N_SAMPLES,
                q_max: float | None = None) -> FieldAngle:
    """``theta_max`` of ``field`` over ``0 <= q_n <= q_max`` (module docstring, by field type;
    default ``q_max = delta_d``: ``A_delta_d``; ``q_max = delta``: the whole band, for [GT]).

    Args:
        field: the obstacle's :class:`~vpf_sym.control.fields.BandField` (as the controller
            builds it).
        oc: its :class:`~vpf_sym.certify.conditions.ObstacleConditions` (``delta_d`` and, for
            the sampled estimate, the cells).
        sub: sub-boxes per grid cell and axis of the rigorous planar enclosure.
        n_samples: points of the sampled estimate.
        q_max: outer level of the set [field units], ``<= delta`` (the interpolant of ``V1n``
            is tabulated on ``[0, delta]``); None: ``delta_d``. The level-set ``depth`` is
            computed for ``A_delta_d`` only (None otherwise).
    """
    from vpf_sym.control._curve2d import ArcLineCurve
    from vpf_sym.control._grid import PiecewiseGrid
    from vpf_sym.control._planar import PlanarBandField
    from vpf_sym.control.fields import OffsetBandField, RadialBandField

    t0 = time.perf_counter()
    inner = q_max is None
    q_top = float(oc.delta_d) if q_max is None else float(q_max)
    if isinstance(field, RadialBandField | OffsetBandField):
        kind = "radial" if isinstance(field, RadialBandField) else "distance"
        return FieldAngle(0.0, 1.0, 0.0, True, f"exact: Q_n = e_n ({kind} field)", 0.0, 0,
                          time.perf_counter() - t0, float(oc.delta_d) if inner else None)
    if isinstance(field, PlanarBandField) and isinstance(field.grid1, PiecewiseGrid) \
            and isinstance(field.curve, ArcLineCurve):
        enc = planar_tan_enclosure(field, q_top, sub)
        theta, cos_lo, sin_hi = _from_tan(enc["tan"]) if np.isfinite(enc["tan"]) else (
            0.5 * math.pi, 0.0, 1.0)
        seen = _sampled_angle(field, oc, 512, q_max=q_top)
        depth = level_depth(field, q_top, sub, enc=enc) if inner else None
        return FieldAngle(theta, cos_lo, sin_hi, True,
                          f"interval Bernstein enclosure of the interpolant's V_s, V_q and "
                          f"|grad s| on {enc['boxes']} boxes", seen, enc["boxes"],
                          time.perf_counter() - t0, depth)
    seen = _sampled_angle(field, oc, n_samples, q_max=q_top)
    return FieldAngle(seen, math.cos(seen), math.sin(seen), False,
                      f"sampled at {n_samples} points (not rigorous)", seen, n_samples,
                      time.perf_counter() - t0)


def sampled_mq(field, oc, robot, scenario, n: int = 512, seed: int = 1,
               q_max: float | None = None) -> tuple[float, dict, float]:
    """Smallest ``m_Q = e_n^T Lambda^-1 Q_n`` at ``n`` random points of ``0 <= q_n <= q_max``
    (default ``delta_d``: the inner band; a feasible value: the "best found" of the
    ``inf m_Q`` row), its state ``{"q", "v"}``, and the largest LAC coupling there,
    ``max |e_n^T Lambda^-1 Q_t|`` over unit ``Q_t`` orthogonal to ``Q_n``
    (``= |(I - Q_n Q_n^T) Lambda^-1 e_n|``)."""
    from vpf_sym.control._pointwise import normal_hessian

    rng = np.random.default_rng(seed)
    best, state, coup = np.inf, None, 0.0
    per = max(1, n // max(1, len(oc.cells)))
    for cell in oc.cells:
        lo, hi = cell.roots(oc.delta_d if q_max is None else q_max)
        k = rng.integers(0, lo.shape[0], per)
        y = lo[k] + rng.random((per, lo.shape[1])) * (hi[k] - lo[k])
        for yi in y:
            q = np.asarray(cell.q(yi)).ravel()
            x = np.asarray(cell.x(yi)).ravel()
            J = np.eye(oc.nq) if oc.space == "joint" else robot.jacobian(
                q, scenario.frame)[: oc.dim]
            li = J @ np.linalg.solve(robot.D(q), J.T)
            e = normal_hessian(field.region, x)[0]
            Qn = field.Qn(x[None])[0]
            le = li @ e
            mq = float(le @ Qn)
            coup = max(coup, float(np.linalg.norm(le - (le @ Qn) * Qn)))
            if mq < best:
                best, state = mq, {"q": q.tolist(), "v": [0.0] * oc.dim}
    return best, state or {}, coup
