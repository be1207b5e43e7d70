"""CasADi twin of the navigation controller ``u(q, dq)`` and its C code generation.

:func:`build_symbolic_controller` writes ``u = u_g + sum_i u_l,i`` (MATH.md [2], [6], [9], [18])
in CasADi SX with the same formulas, switches and gains as the numeric
:class:`~vpf_sym.control.Controller` for one state (the code path of ``ctrl(q, dq)``):

.. math::

    u = -K_p (q - q_d) - K_d \\dot q\\,(+ g(q)) + J(q)^\\top \\sum_i F_i(x, J \\dot q),\\qquad
    F = \\alpha_1 V_{2n} Q_n + \\alpha_2 V_{2t} (1 - \\chi_T) Q_t

(joint space: ``J = I``, ``x = q``). Every ``np.clip``, ``min``, ``max`` and branch of the
numeric code is an exact ``fmin``/``fmax``/``if_else`` here, so the two agree to rounding
(differences come only from the order of floating-point operations, e.g. Pinocchio's
kinematics versus the SX twin). :func:`export_controller` generates library C code (no
``main``) with a header, plus ``controller.json`` and ``README.md`` stating the scenario, the
gains and the C signature.

Supported: modes ``free``, ``spf``, ``vpf``, ``blind``; balls in any dimension (exact shell
fields), N-D boxes and ellipsoids (offset fields), with the N-D LAC (projected or skew); 2-D
boxes, polygons and ellipses (BEM tables); 3-D harmonic boxes and ellipsoids (the tabulated
BEM fields of :mod:`~vpf_sym.control._spatial`, twinned by :mod:`~vpf_sym.control._sx_spatial`);
4-D, 5-D and 6-D harmonic boxes and ellipsoids (the folded orthant tables of
:mod:`~vpf_sym.control._spatial_nd`, twinned by :mod:`~vpf_sym.control._sx_spatial_nd`; the
C export of N >= 5 tables reads them from a data file, :mod:`~vpf_sym.control._lean_export`,
instead of embedding 10^5 - 10^6 constants). The
ellipse/ellipsoid nearest point is the numeric code's Newton solve unrolled for its full
iteration budget (the same stopping rule freezes it).
Gains with ``alpha1_eps`` (the pointwise ``alpha_1'(q, dq)`` of MATH.md §4,
:mod:`~vpf_sym.control._pointwise`) are twinned as the numeric ``Controller.drift`` computes
them: ``f_x = J D^-1 (u_g - c - g) + Jdot dq`` with the PD (and gravity compensation) as
``u_g``, no steering forces, and ``Jdot dq`` exact, ``ca.jtimes(J(q) dq, q, dq)`` (the numeric
code takes it from Pinocchio's second-order kinematics); ``Lambda^-1 = J D^-1 J^T`` (joint space:
``D^-1``) by ``ca.solve``; ``e_n``, ``grad^2 q_n`` of the region by the closed forms of
``_pointwise.normal_hessian`` (boxes and balls); the cap, the ``m_Q <= 0`` branch and the
inward-only brake as ``if_else``/``fmin``/``fmax``.
Not supported (raises :class:`SymbolicUnsupportedError`): peer control methods; pointwise
gains on regions other than boxes and balls (their ``grad^2 q_n`` is a finite difference of
the numeric nearest-point solve).
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from vpf_sym.control._pointwise import EPS_KEY, is_pointwise
from vpf_sym.control._spatial import SpatialBandField
from vpf_sym.control._spatial_nd import NdSpatialBandField
from vpf_sym.control._sx_drift import drift_sx, normal_hessian_sx, pd_sx
from vpf_sym.control._sx_fields import (
    SymbolicUnsupportedError,
    clip,
    offset_sample,
    planar_sample,
    radial_sample,
    smoothstep,
)
from vpf_sym.control._sx_spatial import spatial_sample
from vpf_sym.control._sx_spatial_nd import nd_spatial_sample
from vpf_sym.control.controller import Controller
from vpf_sym.control.fields import OffsetBandField, RadialBandField
from vpf_sym.control.steering import ObstacleSteering

__all__ = ["SymbolicUnsupportedError", "build_symbolic_controller", "export_controller"]

FUNCTION_NAME = "u"
C_PREFIX = "vpf_"  # C symbols: vpf_u, vpf_u_work, ... (a bare "u" would clash in user code)


def _sample(steer: ObstacleSteering, x, tag: str):
    fld = steer.field
    if isinstance(fld, RadialBandField):
        return radial_sample(fld, x)
    if hasattr(fld, "curve") and fld.dim == 2:
        return planar_sample(fld, x, tag)
    if isinstance(fld, OffsetBandField):
        return offset_sample(fld, x)
    if isinstance(fld, SpatialBandField):
        return spatial_sample(fld, x, tag)
    if isinstance(fld, NdSpatialBandField):
        return nd_spatial_sample(fld, x, tag)
    raise SymbolicUnsupportedError(
        f"obstacle '{fld.region.name}': {type(fld).__name__} ({type(fld.region).__name__}, "
        f"{fld.dim}-D) has no CasADi twin")


def _force2(steer: ObstacleSteering, smp, x, v, drift):
    """``ObstacleSteering._force1``: single 2-D point, scalar arithmetic."""
    g = _scalar_gains(steer.gains)
    nx, ny = smp.Qn[0], smp.Qn[1]
    vn = nx * v[0] + ny * v[1]
    vs = g["v_sat"]
    Ft = None
    if steer.mode == "vpf" and smp.Qt is not None:
        mt = g["alpha2"] * smp.V2t * (1.0 - smp.chi_T)
        Ft = mt * smp.Qt
    elif steer.mode == "blind":
        mt = g["alpha2"] * smp.V2t * float(steer.sense)
        Ft = ca.vertcat(-mt * ny, mt * nx)
    a1p, vb = _alpha1p(steer, g, x, v, smp.Qn, Ft, drift, vn)
    fn = (a1p + g["c_qdot"] * ca.fmin(vb, vs)) * smp.V2n
    if steer.clamp:
        fn = _clamp(steer, smp, fn, vn, g)
    fx, fy = fn * nx, fn * ny
    if Ft is not None:  # fx + (-mt ny) is fx - mt ny bit for bit
        fx = fx + Ft[0]
        fy = fy + Ft[1]
    F = ca.vertcat(fx, fy)
    return ca.if_else(smp.q >= float(steer.field.delta), ca.DM.zeros(2), F)


def _clamp(steer, smp, fn, vn, g):
    """The clamp [9] over Gamma_0 (same expression as the numeric law)."""
    dd, delta = float(steer.field.delta_d), float(steer.field.delta)
    w = 0.125 * (delta - dd)
    h = smoothstep((smp.q - 0.5 * (dd + delta) + w) / (2.0 * w))
    vs = g["v_sat"]
    damp = smp.eta * g.get("d_c", 0.0) * clip(vn, -vs, vs) * smp.V2n
    return fn * (1.0 - 2.0 * smp.eta * h) - damp


def _forcen(steer: ObstacleSteering, smp, x, v, drift):
    """``ObstacleSteering.force`` vector path (N-D) at one point."""
    g = _scalar_gains(steer.gains)
    Qn = smp.Qn
    vn = ca.dot(Qn, v)
    Ft = None
    if steer.mode == "vpf" and smp.Qt is not None:
        Ft = (g["alpha2"] * smp.V2t * (1.0 - smp.chi_T)) * smp.Qt
    elif steer.mode == "blind":
        if steer.plane is None:
            raise SymbolicUnsupportedError("N-D blind LAC without a circulation plane")
        a, b = (np.asarray(p, dtype=float) for p in steer.plane)
        wq = b * ca.dot(Qn, a) - a * ca.dot(Qn, b)
        nrm = ca.sqrt(ca.dot(wq, wq))
        Qt = float(steer.sense) * wq / ca.sqrt(nrm**2 + 1e-4)
        Ft = (g["alpha2"] * smp.V2t) * Qt
    a1p, vb = _alpha1p(steer, g, x, v, Qn, Ft, drift, vn)
    fn = (a1p + g["c_qdot"] * ca.fmin(vb, g["v_sat"])) * smp.V2n
    if steer.clamp:
        fn = _clamp(steer, smp, fn, vn, g)
    F = fn * Qn
    if Ft is not None:
        F = F + Ft
    return ca.if_else(smp.q < float(steer.field.delta), F, ca.DM.zeros(steer.dim))


def _alpha1p(steer: ObstacleSteering, g: dict, x, v, Qn, Ft, drift, vn):
    """``alpha1'`` and the brake speed of ``ObstacleSteering.force``: the constant ``alpha1``
    and ``|v_n|`` (uniform law), or ``_pointwise.pointwise_alpha1`` and ``(-v_n)_+``."""
    if not is_pointwise(steer.gains):
        return g["alpha1"], ca.fabs(vn)
    if drift is None:
        raise SymbolicUnsupportedError(
            f"obstacle '{steer.field.region.name}': pointwise alpha1' needs the drift f_x, "
            "Lambda^-1 of the controller (call local_force, not steering_force alone)")
    e_n, hess = normal_hessian_sx(steer.field.region, x)
    f_x, lam_inv = drift
    li_e = ca.mtimes(lam_inv, e_n)
    phi = ca.dot(e_n, f_x) + ca.dot(v, ca.mtimes(hess, v))
    if Ft is not None:
        phi = phi + ca.dot(li_e, Ft)
    m_q = ca.dot(li_e, Qn)
    cap = g["alpha1"]
    law = ca.fmin(cap, ca.fmax(-phi, 0.0) / m_q + g[EPS_KEY])
    return ca.if_else(m_q > 0, law, cap), ca.fmax(-vn, 0.0)


def steering_force(steer: ObstacleSteering, x, v, tag: str = "obs", drift=None) -> ca.SX:
    """Field-space force ``F`` (dim,) SX of one obstacle at point ``x`` with velocity ``v``
    (``ObstacleSteering.force`` for one point, including its bounding-box fast exits).

    ``drift``: ``(f_x, Lambda^-1)`` SX of :func:`drift_sx` (needed by pointwise gains only)."""
    if steer.mode not in ("spf", "vpf", "blind"):
        raise SymbolicUnsupportedError(f"steering mode '{steer.mode}' has no CasADi twin")
    lo, hi = (np.asarray(b, dtype=float) for b in steer.bbox)
    inside = ca.SX(1.0)
    for k in range(steer.dim):
        inside = ca.logic_and(inside, ca.logic_and(x[k] >= lo[k], x[k] <= hi[k]))
    fld = steer.field
    if isinstance(fld, RadialBandField):
        d = x - np.asarray(fld.region.center, dtype=float)
        far = ca.dot(d, d) >= (float(fld.region.radius) + float(fld.delta)) ** 2
        inside = ca.logic_and(inside, ca.logic_not(far))
    smp = _sample(steer, x, tag)
    F = (_force2(steer, smp, x, v, drift) if steer.dim == 2
         else _forcen(steer, smp, x, v, drift))
    return ca.if_else(inside, F, ca.DM.zeros(steer.dim))


def build_symbolic_controller(ctrl: Controller) -> ca.Function:
    """``ca.Function("u", [q, dq], [u], ["q", "dq"], ["u"])`` reproducing ``ctrl(q, dq)``.

    Args:
        ctrl: a numeric controller from :func:`~vpf_sym.control.build_controller`.

    Returns:
        SX Function ``(q (nq,), dq (nq,)) -> u (nq,)`` [generalised forces].

    Raises:
        SymbolicUnsupportedError: a part of the controller has no CasADi twin (named).
    """
    q, dq, u = _controller_expr(ctrl)
    return ca.Function(FUNCTION_NAME, [q, dq], [u], ["q", "dq"], ["u"])


def _controller_expr(ctrl: Controller) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Symbols ``q``, ``dq`` and the SX expression of ``u`` (free of other symbols except
    the gathered table values inside ``_sx_nd_tables.gather_tables``)."""
    if not isinstance(ctrl, Controller) or ctrl.mode not in ("free", "spf", "vpf", "blind"):
        raise SymbolicUnsupportedError(
            f"control method '{getattr(ctrl, 'mode', type(ctrl).__name__)}' has no CasADi twin "
            "(supported modes: free, spf, vpf, blind)")
    n = int(ctrl.robot.nq)  # type: ignore[attr-defined]
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    need_sym = ctrl.space != "joint" or ctrl.pd.robot is not None \
        or any(is_pointwise(s.gains) for s in ctrl.steering)
    sym = ctrl.robot.symbolic(ctrl.frame) if need_sym else None  # type: ignore[attr-defined]
    u = pd_sx(ctrl, q, dq, sym) + local_force(ctrl, q, dq, sym)
    return q, dq, u


def local_force(ctrl: Controller, q, dq, sym=None) -> ca.SX:
    """``sum_i u_l,i`` (nq,) SX: ``Controller.local`` (``J^T F`` in task space, [18])."""
    n = q.shape[0]
    u = ca.SX.zeros(n)
    if not ctrl.steering:
        return u
    pointwise = any(is_pointwise(s.gains) for s in ctrl.steering)
    if sym is None and (pointwise or ctrl.space != "joint"):
        sym = ctrl.robot.symbolic(ctrl.frame)  # type: ignore[attr-defined]
    if ctrl.space == "joint":
        drift = drift_sx(ctrl, q, dq, sym) if pointwise else None
        for i, s in enumerate(ctrl.steering):
            u = u + steering_force(s, q, dq, f"obs{i}", drift)
        return u
    x = sym.fk(q)[: ctrl.dim]
    J = sym.jacobian(q)[: ctrl.dim, :]
    v = ca.mtimes(J, dq)
    drift = drift_sx(ctrl, q, dq, sym, J) if pointwise else None
    F = ca.SX.zeros(ctrl.dim)
    for i, s in enumerate(ctrl.steering):
        F = F + steering_force(s, x, v, f"obs{i}", drift)
    return ca.mtimes(J.T, F)


def _scalar_gains(gains: dict) -> dict[str, float]:
    """The numeric entries of a gains dict as floats (policies may record strings too)."""
    return {k: float(v) for k, v in gains.items()
            if isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)}


def export_controller(scenario_or_ctrl, out_dir, *, gains: str | None = None,
                      name: str | None = None) -> Path:
    """Generate C code of the controller ``u(q, dq)`` in ``out_dir``; return the C file.

    Args:
        scenario_or_ctrl: a :class:`~vpf_sym.scenario.Scenario`, a built-in scenario name or
            path, or a numeric :class:`~vpf_sym.control.Controller`.
        out_dir: output folder (created).
        gains: for a scenario only: ``None`` (the scenario's gains), ``"default"`` or
            ``"certified"`` (gains of :func:`vpf_sym.certify.certify`).
        name: scenario name recorded in the metadata (default: the scenario's).

    Writes ``vpf_controller.c``, ``vpf_controller.h``, ``controller.json``, ``README.md``;
    with N >= 5 table fields also ``vpf_controller_tables.bin``, the tables as data, which
    the C code loads with ``int vpf_init(const char* path)`` (0 = loaded; before that
    ``vpf_u`` returns 1; :mod:`~vpf_sym.control._lean_export`).

    Raises:
        SymbolicUnsupportedError: the controller has no CasADi twin; ScenarioError and others
            from loading and building the scenario.
    """
    from vpf_sym.control._export import export

    return export(scenario_or_ctrl, out_dir, gains=gains, name=name)
