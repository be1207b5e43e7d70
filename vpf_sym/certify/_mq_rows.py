"""Certificate rows of the controller's ``Q_n`` (private; issue #5, used by
:func:`vpf_sym.certify.certify`): ``theta`` (the angle of ``Q_n`` to ``e_n`` over
``A_delta_d``), ``m_Q`` (``inf e_n^T Lambda^-1 Q_n``), ``coupling_Q`` (the LAC coupling with
``Q_t`` orthogonal to ``Q_n``) and, with a tilted ``Q_n`` and a LAC, ``m_sup``; the bounds are
those of :mod:`~vpf_sym.certify._field_angle`."""

from __future__ import annotations

import dataclasses
import time

from vpf_sym.certify import _field_angle as _fa
from vpf_sym.certify.certificate import Bound

__all__ = ["angle_rows"]


def angle_rows(scenario, robot, obstacle, oc, b: dict, opts, lac: bool) -> _fa.FieldAngle:
    """Bound the angle of the controller's ``Q_n`` to ``e_n`` over ``A_delta_d`` and add to ``b``
    the rows ``theta`` (sup angle [rad]), ``m_Q`` (``inf e_n^T Lambda^-1 Q_n``) and
    ``coupling_Q`` (``sup |e_n^T Lambda^-1 Q_t|``, ``|Q_t| <= 1``, ``Q_t . Q_n = 0``), from
    :mod:`~vpf_sym.certify._field_angle`; with ``Q_n = e_n`` (balls, distance fields) they
    are the ``m`` and ``coupling`` rows. Returns the :class:`FieldAngle`."""
    from vpf_sym.certify.certify import _merge, _state_fns, _three_ways
    from vpf_sym.control.bands import band_field

    fld = band_field(obstacle, oc.dim, getattr(scenario.steering, "fields", "harmonic"))
    angle = _fa.field_angle(fld, oc)
    label = "" if angle.rigorous else " (sampled, not rigorous)"
    b["theta"] = Bound(f"sup angle(Q_n, e_n) [rad]{label}", "max", angle.theta_max,
                       angle.sampled, angle.sampled,
                       0.0 if angle.theta_max == 0 else
                       abs(angle.theta_max - angle.sampled) / angle.theta_max,
                       None, True, angle.boxes, angle.time)
    if angle.zero:
        b["m_Q"] = dataclasses.replace(b["m"], quantity="inf m_Q (= inf m: Q_n = e_n)")
        b["coupling_Q"] = dataclasses.replace(b["coupling"],
                                              quantity="sup abs(e_n^T Lambda^-1 Q_t) (= k)")
        return angle
    t0 = time.perf_counter()
    m_rig, k_rig = b["m"].rigorous, b["coupling"].rigorous
    mq = _fa.mq_lower_bound(m_rig, k_rig, angle)
    seen, state, coup_seen = _fa.sampled_mq(fld, oc, robot, scenario)
    gap = 0.0 if mq == seen else abs(seen - mq) / max(abs(seen), abs(mq), 1e-300)
    b["m_Q"] = Bound(f"inf m_Q = inf e_n^T Lambda^-1 Q_n{label}", "min", mq, seen, seen, gap,
                     state, b["m"].converged, b["m"].boxes + angle.boxes,
                     b["m"].time + angle.time + time.perf_counter() - t0)
    if lac:  # |e_n^T Lambda^-1 Q_t| <= sin(theta) sup m + k: sup m needed
        tight = dict(opts, rel_gap=opts["rel_gap"] / 5)
        parts = []
        for cell in oc.cells:
            _, y_state = _state_fns(oc, cell)
            yl, yh = cell.roots(oc.delta_d)
            parts.append(_three_ways(cell.m, yl, yh, "max", "sup m", y_state, **tight))
        b["m_sup"] = _merge(parts)
        kq = _fa.lac_coupling_bound(b["m_sup"].rigorous, k_rig, angle)
        best = max(b["coupling"].optimized, coup_seen)
        b["coupling_Q"] = Bound(f"sup abs(e_n^T Lambda^-1 Q_t) <= sin(theta_max) sup m + k"
                                f"{label}", "max", kq, best, best,
                                0.0 if kq == best else abs(kq - best) / max(kq, best, 1e-300),
                                b["m_sup"].worst_state, b["m_sup"].converged,
                                b["m_sup"].boxes, b["m_sup"].time)
    else:
        b["coupling_Q"] = dataclasses.replace(b["coupling"])
    return angle
