"""Steering control of one obstacle: PPC, LAC, blind LAC, clamp (MATH.md §4-§7, [6], [9], [18]).

Field-space force at a point ``x`` with velocity ``v`` (task space: ``v = J dq``):

.. math::

    F = \\alpha_1 V_{2n} Q_n + \\alpha_2 V_{2t} (1-\\chi_T) Q_t,\\qquad
    \\alpha_1 = \\alpha_1' + C_{\\dot q}\\, \\min(|Q_n^\\top v|, v_{sat})

(``a(q_n) = 1``; with constant ``alpha_1'`` and ``a`` the freezing of ``alpha_1`` outside
``A_delta_d`` (MATH.md §7) only concerns the normal used in ``q_n'``, taken as ``Q_n``.)
Gains with ``alpha1_eps`` select the pointwise ``alpha_1'(q, dq)`` of MATH.md §4
(:mod:`~vpf_sym.control._pointwise`, capped at ``alpha1``); it needs the drift ``f_x`` and
``Lambda^-1`` at the state, which the controller passes as ``drift``; without it (field-only
calls such as plots) the cap is used.
Clamp ([9], over ``Gamma_0``): the normal term becomes
``alpha_1 V2n (1 - 2 eta h(q_n)) - eta d_c q_n'``. Blind LAC: ``Q_t`` = one circulation sense,
no partition. SPF: the PPC only. ``F = 0`` for ``q_n >= delta`` and, because ``V2n = V2t = 0``
on ``Gamma_delta``, continuous there; ``|F| <= max_force``. Joints: ``u_l = J^T F`` (task) or
``F`` (joint space).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpf_sym.control import _smooth
from vpf_sym.control._pointwise import EPS_KEY, normal_hessian, pointwise_alpha1
from vpf_sym.control.fields import BandField, blind_direction

__all__ = ["ObstacleSteering", "band_bbox"]


def band_bbox(field: BandField) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box (lower, upper) of ``{q_n <= delta}`` with a 1 % margin."""
    reg = field.region
    pad = 1.01 * (field.delta + field.rho) + 1e-9
    if hasattr(field, "curve"):
        crv = field.curve  # type: ignore[attr-defined]
        s = crv.parameter_nodes(field.delta, field.delta / 4)
        pts = crv.point(s, np.full(s.shape, field.delta))
        return pts.min(axis=0) - 0.02 * field.delta, pts.max(axis=0) + 0.02 * field.delta
    if hasattr(reg, "lower"):
        return np.asarray(reg.lower) - pad, np.asarray(reg.upper) + pad  # type: ignore[attr-defined]
    ext = np.asarray(getattr(reg, "semi_axes", None) or [reg.radius] * reg.dim)  # type: ignore[attr-defined]
    c = np.asarray(reg.center)  # type: ignore[attr-defined]
    return c - ext - pad, c + ext + pad


@dataclass(frozen=True)
class ObstacleSteering:
    """Steering of one obstacle; see the module docstring.

    Attributes:
        obstacle: the scenario obstacle.
        field: its :class:`BandField` (with the LAC for mode "vpf").
        mode: "spf" | "vpf" | "blind".
        gains: ``alpha1`` (alpha_1'), ``c_qdot``, ``alpha2``, ``v_sat`` [field units/s],
            ``d_c`` (clamp damping), and whatever the gain policy recorded.
        clamp: apply [9] over Gamma_0.
        sense: blind-LAC circulation sense (+1 ccw / -1 cw).
        plane: (2, dim) orthonormal pair of the N-D blind circulation, or None.
        robot, space, dim, frame: how to map joints to the field space.
    """

    obstacle: object
    field: BandField
    mode: str
    gains: dict
    robot: object
    space: str
    dim: int
    frame: str | None = None
    clamp: bool = False
    sense: float = 1.0
    plane: np.ndarray | None = None

    @property
    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box containing the closed band (field units)."""
        bb = self.__dict__.get("_bbox")
        if bb is None:
            bb = band_bbox(self.field)
            object.__setattr__(self, "_bbox", bb)
        return bb

    @property
    def max_force(self) -> float:
        """Bound on ``|F|`` over the band [field-space force units]."""
        g = self.gains
        a1 = g["alpha1"] + g["c_qdot"] * g["v_sat"]
        if self.clamp:
            a1 += g.get("d_c", 0.0) * g["v_sat"]
        a2 = g["alpha2"] if self.mode in ("vpf", "blind") else 0.0
        return float(np.hypot(a1, a2))

    def force(self, x, v, drift=None) -> np.ndarray:
        """Field-space force ``F`` (m, dim) at points ``x`` (m, dim) with velocities ``v``.

        ``drift``: for one point, a callable returning ``(f_x (dim,), Lambda^-1 (dim, dim))``
        at the state (used by the pointwise ``alpha1'`` only, called only inside the band)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if len(x) == 1:  # fast exits: outside the band's bounding box (or ball)
            lo, hi = self.bbox
            if np.any(x[0] < lo) or np.any(x[0] > hi):
                return np.zeros_like(x)
            out = getattr(self.field, "outside", None)
            if out is not None and out(x[0]):
                return np.zeros_like(x)
        v = np.broadcast_to(np.atleast_2d(np.asarray(v, dtype=float)), x.shape)
        smp = self.field.sample(x)
        if len(x) == 1 and x.shape[1] == 2:
            return self._force1(smp, v[0], x[0], drift)
        g = self.gains
        delta = self.field.delta
        Qn = smp.Qn
        vn = np.sum(Qn * v, axis=1)
        Ft = None
        if self.mode == "vpf" and smp.Qt is not None:
            Ft = (g["alpha2"] * smp.V2t * (1.0 - smp.chi_T))[:, None] * smp.Qt
        elif self.mode == "blind":
            Ft = (g["alpha2"] * smp.V2t)[:, None] * blind_direction(Qn, self.sense, self.plane)
        a1p = np.full(len(x), float(g["alpha1"]))
        if drift is not None and g.get(EPS_KEY) is not None and len(x) == 1 \
                and smp.q[0] < delta:
            a1p[0] = self._pointwise(x[0], v[0], Qn[0], None if Ft is None else Ft[0], drift)
        # pointwise policy: the brake acts on inward motion only (outward |q_n'| would be
        # anti-damping once alpha1' cancels the PD's own damping of the normal motion)
        vb = np.maximum(-vn, 0.0) if g.get(EPS_KEY) is not None else np.abs(vn)
        a1 = a1p + g["c_qdot"] * np.minimum(vb, g["v_sat"])
        fn = a1 * smp.V2n
        if self.clamp:
            dd = self.field.delta_d
            w = 0.125 * (delta - dd)
            dc = 0.5 * (dd + delta)
            h = _smooth.step(smp.q, dc, w)
            fn = fn * (1.0 - 2.0 * smp.eta * h) - smp.eta * g.get("d_c", 0.0) * np.clip(
                vn, -g["v_sat"], g["v_sat"]) * smp.V2n
        F = fn[:, None] * Qn
        if Ft is not None:
            F = F + Ft
        return np.where((smp.q < delta)[:, None], F, 0.0)

    def _pointwise(self, x, v, Qn, Ft, drift) -> float:
        """Pointwise ``alpha1'`` at one state (``_pointwise.pointwise_alpha1``)."""
        e_n, hess = normal_hessian(self.field.region, x)
        f_x, lam_inv = drift()
        return pointwise_alpha1(e_n, Qn, hess, f_x, lam_inv, v, Ft, float(self.gains[EPS_KEY]),
                                float(self.gains["alpha1"]))

    def _force1(self, smp, v, x=None, drift=None) -> np.ndarray:
        """Single 2-D point: same law as :meth:`force` with scalar arithmetic."""
        g = self.gains
        q = float(smp.q[0])
        if q >= self.field.delta:
            return np.zeros((1, 2))
        nx, ny = float(smp.Qn[0, 0]), float(smp.Qn[0, 1])
        vn = nx * float(v[0]) + ny * float(v[1])
        vs = g["v_sat"]
        v2n = float(smp.V2n[0])
        mt = 0.0
        Ft = None
        if self.mode == "vpf" and smp.Qt is not None:
            mt = g["alpha2"] * float(smp.V2t[0]) * (1.0 - float(smp.chi_T[0]))
            Ft = mt * smp.Qt[0]
        elif self.mode == "blind":
            mt = g["alpha2"] * float(smp.V2t[0]) * self.sense
            Ft = np.array([-mt * ny, mt * nx])
        a1p = g["alpha1"]
        if drift is not None and x is not None and g.get(EPS_KEY) is not None:
            a1p = self._pointwise(np.asarray(x, dtype=float), np.asarray(v, dtype=float),
                                  smp.Qn[0], Ft, drift)
        vb = max(-vn, 0.0) if g.get(EPS_KEY) is not None else abs(vn)
        fn = (a1p + g["c_qdot"] * min(vb, vs)) * v2n
        if self.clamp:
            dd, delta = self.field.delta_d, self.field.delta
            w = 0.125 * (delta - dd)
            h = float(_smooth.step(q, 0.5 * (dd + delta), w))
            eta = float(smp.eta[0])
            fn = fn * (1.0 - 2.0 * eta * h) - eta * g.get("d_c", 0.0) * min(max(vn, -vs), vs) * v2n
        fx, fy = fn * nx, fn * ny
        if self.mode == "vpf" and smp.Qt is not None:
            fx += mt * float(smp.Qt[0, 0])
            fy += mt * float(smp.Qt[0, 1])
        elif self.mode == "blind":
            fx -= mt * ny
            fy += mt * nx
        return np.array([[fx, fy]])

    def point_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Field point (dim,) and its Jacobian (dim, nq) (None in joint space)."""
        if self.space == "joint":
            return q, None
        return (self.robot.fk(q, self.frame)[: self.dim],  # type: ignore[attr-defined]
                self.robot.jacobian(q, self.frame)[: self.dim])  # type: ignore[attr-defined]

    def u(self, q, dq, drift=None) -> np.ndarray:
        """Contribution ``u_l,i`` (nq,) = ``J^T F`` (task, MATH.md [18]) or ``F`` (joint).

        ``drift``: as in :meth:`force` (needed by the pointwise ``alpha1'``; the controller
        passes it)."""
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        x, J = self.point_and_jacobian(q)
        if J is None:
            return self.force(x, dq, drift)[0]
        return J.T @ self.force(x, J @ dq, drift)[0]
