"""CasADi symbolic twin of a Pinocchio model: ``D(q)``, ``c(q, dq)``, ``g(q)``, kinematics.

The twin walks the Pinocchio model (joint placements, axes from the motion subspaces, parents,
inertias) and writes the recursive Newton-Euler and composite-rigid-body algorithms in CasADi SX
(:mod:`vpf_sym.robots._spatial`), so the expressions are exact copies of the numeric dynamics
``D(q) ddq + c(q, dq) + g(q) = u`` (MATH.md [1]) that can be differentiated, compiled, or read
instruction by instruction (interval certification).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

from vpf_sym.exceptions import InputError
from vpf_sym.robots import _spatial
from vpf_sym.robots._model import check_supported, frame_index, joint_kind

__all__ = ["SymbolicDynamics", "bodies_from_model", "build_dynamics", "build_frame"]


@dataclass(frozen=True)
class SymbolicDynamics:
    """CasADi SX Functions of one robot (inputs named ``q``, ``dq``, ``u``; shapes (nq,)).

    Attributes:
        nq: number of joint coordinates.
        frame: name of the frame of ``fk`` and ``jacobian``.
        D: ``q -> D`` (nq, nq) joint-space inertia [kg m^2, kg m, kg].
        c: ``(q, dq) -> c`` (nq,) Coriolis and centrifugal forces ``C(q, dq) dq`` [N m or N].
        g: ``q -> g`` (nq,) gravity forces [N m or N].
        fk: ``q -> p`` (3,) world position of ``frame`` [m].
        jacobian: ``q -> J`` (3, nq) translational world-aligned Jacobian of ``frame``.
        forward_dynamics: ``(q, dq, u) -> ddq`` (nq,), ``D^-1 (u - c - g)`` (MATH.md [1]).
    """

    nq: int
    frame: str
    D: ca.Function
    c: ca.Function
    g: ca.Function
    fk: ca.Function
    jacobian: ca.Function
    forward_dynamics: ca.Function
    n_instructions: dict[str, int] = field(default_factory=dict)


def bodies_from_model(model: pin.Model) -> list[_spatial.Body]:
    """The tree of 1-dof bodies of ``model`` (parents first), coordinates ``q`` of length nv.

    Raises:
        UnsupportedJointError: a joint is neither revolute, continuous nor prismatic.
    """
    check_supported(model, {})
    q0 = pin.neutral(model)
    bodies = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        jd = jm.createData()
        jm.calc(jd, q0)
        S = np.asarray(jd.S).reshape(6)
        revolute = joint_kind(model, j) != "prismatic"
        axis = S[3:] if revolute else S[:3]
        M = model.jointPlacements[j]
        I = model.inertias[j]
        m, c = float(I.mass), np.asarray(I.lever, dtype=float)
        Io = np.asarray(I.inertia, dtype=float) + m * (c @ c * np.eye(3) - np.outer(c, c))
        bodies.append(
            _spatial.Body(
                name=model.names[j],
                revolute=revolute,
                axis=axis / np.linalg.norm(axis),
                parent=model.parents[j] - 1,
                index=jm.idx_v,
                R0=np.array(M.rotation),
                p0=np.array(M.translation),
                mass=m,
                h=m * c,
                Io=Io,
            )
        )
    return bodies


def build_dynamics(model: pin.Model) -> dict[str, ca.Function]:
    """SX Functions ``D``, ``c``, ``g`` and ``forward_dynamics`` of ``model``."""
    bodies = bodies_from_model(model)
    nq = model.nv
    q, dq, u = ca.SX.sym("q", nq), ca.SX.sym("dq", nq), ca.SX.sym("u", nq)
    zero = ca.SX.zeros(nq)
    gravity = np.asarray(model.gravity.linear, dtype=float)
    D = _spatial.crba(bodies, q)
    c = _spatial.rnea(bodies, q, dq, zero, np.zeros(3))
    g = _spatial.rnea(bodies, q, zero, zero, gravity)
    nle = _spatial.rnea(bodies, q, dq, zero, gravity)
    ddq = _spatial.ldl_solve(D, u - nle)
    return {
        "D": ca.Function("D", [q], [D], ["q"], ["D"]),
        "c": ca.Function("c", [q, dq], [c], ["q", "dq"], ["c"]),
        "g": ca.Function("g", [q], [g], ["q"], ["g"]),
        "forward_dynamics": ca.Function(
            "forward_dynamics", [q, dq, u], [ddq], ["q", "dq", "u"], ["ddq"]
        ),
    }


def build_frame(model: pin.Model, frame: str) -> dict[str, ca.Function]:
    """SX Functions ``fk`` (q -> p, (3,)) and ``jacobian`` (q -> J, (3, nq)) of a frame."""
    index = frame_index(model, frame)
    if index < 0:
        raise InputError(f"'{model.name}' has no frame '{frame}'")
    bodies = bodies_from_model(model)
    fr = model.frames[index]
    q = ca.SX.sym("q", model.nv)
    x, J = _spatial.frame_kinematics(
        bodies, q, fr.parentJoint - 1, np.array(fr.placement.translation)
    )
    return {
        "fk": ca.Function("fk", [q], [x], ["q"], ["p"]),
        "jacobian": ca.Function("jacobian", [q], [J], ["q"], ["J"]),
    }
