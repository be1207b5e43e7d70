"""Spatial algebra on a kinematic tree in CasADi SX: RNEA, CRBA and frame kinematics (private).

Conventions follow Featherstone and Pinocchio. Every body carries the frame of the joint that
moves it; a motion is ``(v, w)`` (linear velocity of the frame origin, angular velocity) and a
force is ``(f, n)`` (force, moment about the frame origin), both in body coordinates. A joint
transform ``(R, p)`` maps child coordinates to parent coordinates, ``x_parent = R x_child + p``.

A spatial inertia is kept as ``(m, h, Io)``: mass [kg], first mass moment ``h = m c`` [kg m] and
rotational inertia about the frame origin ``Io = Ic - m [c]x^2`` [kg m^2]. This form is linear
under summation, which the composite-rigid-body algorithm needs, and acts on a motion by
``(f, n) = (m v - h x w, Io w + h x v)``.

Constant data are numpy arrays; CasADi drops the products with structural zeros and ones, so
expressions stay small (UR5: a few hundred to a few thousand instructions per function).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

_SX = ca.SX


@dataclass(frozen=True)
class Body:
    """One 1-dof joint and the rigid body it carries (everything in the joint frame).

    Attributes:
        name: joint name.
        revolute: True for a revolute (or continuous) joint, False for a prismatic one.
        axis: (3,) unit joint axis in the joint frame.
        parent: index of the parent body in the tree, -1 for the world.
        index: index of the joint coordinate in ``q``.
        R0: (3, 3) rotation of the joint frame in the parent frame at zero displacement.
        p0: (3,) position of the joint frame origin in the parent frame [m].
        mass: body mass [kg].
        h: (3,) first mass moment ``m c`` in the joint frame [kg m].
        Io: (3, 3) rotational inertia about the joint frame origin [kg m^2].
    """

    name: str
    revolute: bool
    axis: np.ndarray
    parent: int
    index: int
    R0: np.ndarray
    p0: np.ndarray
    mass: float
    h: np.ndarray
    Io: np.ndarray


def _dm(a: np.ndarray) -> ca.DM:
    return ca.sparsify(ca.DM(a))


def _axis_rotation(axis: np.ndarray, q) -> _SX:
    """Rotation by angle ``q`` about the unit ``axis``; exact short form for +-x, +-y, +-z."""
    k = int(np.argmax(np.abs(axis)))
    if abs(abs(axis[k]) - 1.0) == 0.0:
        c = ca.cos(q)
        s = ca.sin(q) if axis[k] > 0 else -ca.sin(q)
        i, j = (k + 1) % 3, (k + 2) % 3
        R = _SX.eye(3)
        R[i, i], R[j, j], R[j, i], R[i, j] = c, c, s, -s
        return R
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return _SX.eye(3) + ca.sin(q) * _dm(K) + (1.0 - ca.cos(q)) * _dm(K @ K)


def joint_transforms(bodies: Sequence[Body], q: _SX) -> list[tuple[_SX, _SX]]:
    """Parent-from-child transforms ``(R, p)`` of every body at configuration ``q`` (nq,)."""
    out = []
    for b in bodies:
        R0, p0 = _dm(b.R0), _dm(b.p0)
        qi = q[b.index]
        if b.revolute:
            out.append((ca.mtimes(R0, _axis_rotation(b.axis, qi)), _SX(p0)))
        else:
            out.append((_SX(R0), p0 + ca.mtimes(R0, _dm(b.axis)) * qi))
    return out


def _motion_to_child(R: _SX, p: _SX, v: _SX, w: _SX) -> tuple[_SX, _SX]:
    return ca.mtimes(R.T, v - ca.cross(p, w)), ca.mtimes(R.T, w)


def _force_to_parent(R: _SX, p: _SX, f: _SX, n: _SX) -> tuple[_SX, _SX]:
    fp = ca.mtimes(R, f)
    return fp, ca.mtimes(R, n) + ca.cross(p, fp)


def _inertia_times(m, h, Io, v: _SX, w: _SX) -> tuple[_SX, _SX]:
    return m * v - ca.cross(h, w), ca.mtimes(Io, w) + ca.cross(h, v)


def rnea(
    bodies: Sequence[Body], q: _SX, dq: _SX, ddq: _SX, gravity: np.ndarray
) -> _SX:
    """Inverse dynamics ``tau = D(q) ddq + c(q, dq) + g(q)`` by the recursive Newton-Euler method.

    Args:
        bodies: the tree, parents before children.
        q, dq, ddq: (nq,) SX (use zeros to drop terms: CasADi simplifies them away).
        gravity: (3,) gravity acceleration in the world frame [m/s^2]; zeros drops ``g``.

    Returns:
        (nq,) SX generalised forces [N m or N].
    """
    X = joint_transforms(bodies, q)
    zero = _SX.zeros(3)
    a_world = _SX(_dm(-np.asarray(gravity, dtype=float)))
    vel: list[tuple[_SX, _SX]] = []
    forces: list[list[_SX]] = []
    acc: list[tuple[_SX, _SX]] = []
    for b, (R, p) in zip(bodies, X, strict=True):
        vp, wp = (zero, zero) if b.parent < 0 else vel[b.parent]
        ap, alp = (a_world, zero) if b.parent < 0 else acc[b.parent]
        v, w = _motion_to_child(R, p, vp, wp)
        a, al = _motion_to_child(R, p, ap, alp)
        s = _dm(b.axis)
        sdq, sddq = s * dq[b.index], s * ddq[b.index]
        if b.revolute:
            w = w + sdq
            a, al = a + ca.cross(v, sdq), al + ca.cross(w, sdq) + sddq
        else:
            v = v + sdq
            a = a + ca.cross(w, sdq) + sddq
        vel.append((v, w))
        acc.append((a, al))
        f, n = _inertia_times(b.mass, _dm(b.h), _dm(b.Io), a, al)
        hv, hw = _inertia_times(b.mass, _dm(b.h), _dm(b.Io), v, w)
        forces.append([f + ca.cross(w, hv), n + ca.cross(w, hw) + ca.cross(v, hv)])
    tau = [_SX(0)] * len(bodies)
    for k in range(len(bodies) - 1, -1, -1):
        b = bodies[k]
        f, n = forces[k]
        tau[b.index] = ca.dot(_dm(b.axis), n if b.revolute else f)
        if b.parent >= 0:
            fp, np_ = _force_to_parent(*X[k], f, n)
            forces[b.parent][0] += fp
            forces[b.parent][1] += np_
    return ca.vertcat(*tau)


def _inertia_to_parent(m, h: _SX, Io: _SX, R: _SX, p: _SX) -> tuple[_SX, _SX]:
    """``(h, Io)`` of a body inertia expressed in the parent frame (the mass is unchanged)."""
    hr = ca.mtimes(R, h)
    cross_terms = ca.mtimes(p, hr.T) + ca.mtimes(hr, p.T) - 2.0 * ca.dot(hr, p) * _SX.eye(3)
    parallel = m * (ca.mtimes(p, p.T) - ca.dot(p, p) * _SX.eye(3))
    return hr + m * p, ca.mtimes(ca.mtimes(R, Io), R.T) - cross_terms - parallel


def crba(bodies: Sequence[Body], q: _SX) -> _SX:
    """Joint-space inertia matrix ``D(q)`` (nq, nq) by the composite-rigid-body algorithm."""
    nq = len(bodies)
    X = joint_transforms(bodies, q)
    mass = [b.mass for b in bodies]
    h = [_SX(_dm(b.h)) for b in bodies]
    Io = [_SX(_dm(b.Io)) for b in bodies]
    for k in range(nq - 1, -1, -1):
        par = bodies[k].parent
        if par >= 0:
            hk, Ik = _inertia_to_parent(mass[k], h[k], Io[k], *X[k])
            mass[par] += mass[k]
            h[par] += hk
            Io[par] += Ik
    D = _SX.zeros(nq, nq)
    for k in range(nq):
        b = bodies[k]
        s = _dm(b.axis)
        if b.revolute:
            f, n = -ca.cross(h[k], s), ca.mtimes(Io[k], s)
        else:
            f, n = _SX(mass[k] * s), ca.cross(h[k], s)
        D[b.index, b.index] = ca.dot(s, n if b.revolute else f)
        j = k
        while bodies[j].parent >= 0:
            f, n = _force_to_parent(*X[j], f, n)
            j = bodies[j].parent
            bj = bodies[j]
            Dij = ca.dot(_dm(bj.axis), n if bj.revolute else f)
            D[b.index, bj.index] = Dij
            D[bj.index, b.index] = Dij
    return D


def frame_kinematics(
    bodies: Sequence[Body], q: _SX, body: int, p_f: np.ndarray
) -> tuple[_SX, _SX]:
    """World position (3,) and translational world-aligned Jacobian (3, nq) of a frame point.

    The point is fixed to ``body`` (-1: the world) at ``p_f`` (3,) [m] in that body's frame.
    Column k of the Jacobian is ``z_k x (x - o_k)`` for a revolute joint k on the chain
    (axis ``z_k`` and origin ``o_k`` in the world), ``z_k`` for a prismatic one, 0 off the chain.
    """
    nq = len(bodies)
    chain = []
    j = body
    while j >= 0:
        chain.append(j)
        j = bodies[j].parent
    chain.reverse()
    X = joint_transforms([bodies[j] for j in chain], q) if chain else []
    oR, op = _SX.eye(3), _SX.zeros(3)
    axes, origins = [], []
    for (R, p), j in zip(X, chain, strict=True):
        op = op + ca.mtimes(oR, p)
        oR = ca.mtimes(oR, R)
        axes.append(ca.mtimes(oR, _dm(bodies[j].axis)))
        origins.append(op)
    x = op + ca.mtimes(oR, _dm(p_f))
    J = _SX.zeros(3, nq)
    for j, z, o in zip(chain, axes, origins, strict=True):
        J[:, bodies[j].index] = ca.cross(z, x - o) if bodies[j].revolute else z
    return x, J


def ldl_solve(D: _SX, b: _SX) -> _SX:
    """Solve ``D x = b`` for a symmetric positive definite SX ``D`` by LDL^T without pivoting."""
    n = D.shape[0]
    L = [[_SX(0)] * n for _ in range(n)]
    d = [_SX(0)] * n
    for i in range(n):
        for j in range(i):
            L[i][j] = (D[i, j] - sum((L[i][k] * L[j][k] * d[k] for k in range(j)), _SX(0))) / d[j]
        d[i] = D[i, i] - sum((L[i][k] ** 2 * d[k] for k in range(i)), _SX(0))
    y = [_SX(0)] * n
    for i in range(n):
        y[i] = b[i] - sum((L[i][k] * y[k] for k in range(i)), _SX(0))
    x = [_SX(0)] * n
    for i in range(n - 1, -1, -1):
        x[i] = y[i] / d[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), _SX(0))
    return ca.vertcat(*x)
