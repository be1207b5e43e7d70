"""A manipulator's dynamics ``D(q) ddq + c(q, dq) + g(q) = u`` (MATH.md [1]) from Pinocchio.

Coordinates are natural: ``q`` has one entry per joint (an angle [rad] for revolute and
continuous joints, a length [m] for prismatic ones), so ``len(q) == nq == nv``. Pinocchio stores a
continuous joint as ``(cos, sin)``; the conversion happens inside.
"""

from __future__ import annotations

import difflib
import math
import threading
from pathlib import Path

import numpy as np
import pinocchio as pin

from vpf_sym._validate import as_vector
from vpf_sym.exceptions import InputError
from vpf_sym.robots._build import RobotSpec, build, cached_dynamics, cached_frame
from vpf_sym.robots._model import frame_index, joint_kind, joint_limits, natural_to_pinocchio
from vpf_sym.robots.symbolic import SymbolicDynamics

__all__ = ["Robot"]


def _vector(name: str, x, n: int) -> np.ndarray:
    """``as_vector`` with a fast path for a finite float (n,) array (the simulation hot path)."""
    if type(x) is np.ndarray and x.shape == (n,) and x.dtype == np.float64:
        if math.isfinite(x.sum()):  # any nan or inf makes the sum non-finite
            return x
    return as_vector(name, x, n)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


class Robot:
    """A fixed-base manipulator built from a URDF (use :func:`vpf_sym.robots.load`).

    Attributes:
        name: robot name (built-in name or URDF file stem).
        nq: number of joint coordinates (``nq == nv``).
        joint_names: (nq,) joint names in coordinate order.
        joint_types: (nq,) ``"revolute"``, ``"continuous"`` or ``"prismatic"``.
        lower, upper: (nq,) position limits [rad or m], +-inf where none.
        velocity_limit, effort_limit: (nq,) [rad/s or m/s], [N m or N], inf where none.
        ee_frame: default frame of :meth:`fk` and :meth:`jacobian`.
        frame_names: names of all frames, in model order.
        source: where the URDF comes from; ``urdf_path``: the file read.
        spec: the picklable recipe the robot is rebuilt from.

    A Robot pickles by its ``spec`` (the model is rebuilt on unpickle, so it can travel to Dask
    workers). Numeric calls are safe from several threads (one Pinocchio ``Data`` per thread).
    """

    def __init__(self, spec: RobotSpec):
        built = build(spec)
        model = built.model
        self.spec = spec
        self.name = spec.name
        self.source = built.source
        self.urdf_path: Path = built.path
        self.ee_frame = built.ee_frame
        self._model = model
        self._model0 = pin.Model(model)
        self._model0.gravity = pin.Motion.Zero()
        self._tls = threading.local()
        self.nq = int(model.nv)
        order = sorted(range(1, model.njoints), key=lambda j: model.joints[j].idx_v)
        self.joint_names = [str(model.names[j]) for j in order]
        self.joint_types = [str(joint_kind(model, j)) for j in order]
        lim = joint_limits(model)
        self.lower, self.upper = _frozen(lim["lower"]), _frozen(lim["upper"])
        self.velocity_limit, self.effort_limit = _frozen(lim["velocity"]), _frozen(lim["effort"])
        self.frame_names = list(dict.fromkeys(str(f.name) for f in model.frames))
        self._map = natural_to_pinocchio(model)
        sq, sv, rq, _ = self._map
        self._plain = rq.size == 0 and np.array_equal(sq, sv) and model.nq == self.nq
        self._lower_tri = np.tril_indices(self.nq, -1)
        self._frame_ids: dict[str, int] = {}
        self._symbolic: dict[str, SymbolicDynamics] = {}

    # -- pickling: rebuild from the recipe -------------------------------------------------
    def __reduce__(self):
        return (Robot, (self.spec,))

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.nq}, ee_frame={self.ee_frame!r})"

    @property
    def model(self) -> pin.Model:
        """The (reduced) Pinocchio model; treat as read-only."""
        return self._model

    def _data(self) -> tuple[pin.Data, pin.Data]:
        d = getattr(self._tls, "data", None)
        if d is None:
            d = self._tls.data = (self._model.createData(), self._model0.createData())
        return d

    # -- coordinates ------------------------------------------------------------------------
    def neutral(self) -> np.ndarray:
        """(nq,) neutral configuration: 0 clipped into the position limits [rad or m]."""
        return np.clip(np.zeros(self.nq), self.lower, self.upper)

    def to_pinocchio(self, q) -> np.ndarray:
        """Pinocchio configuration (model.nq,) of natural ``q`` (nq,) (continuous: cos, sin)."""
        return np.array(self._qp(q), dtype=float)  # a copy: _qp may return q itself

    def _qp(self, q) -> np.ndarray:
        q = _vector("q", q, self.nq)
        if self._plain:
            return q
        sq, sv, rq, rv = self._map
        qp = np.empty(self._model.nq)
        qp[sq] = q[sv]
        qp[rq] = np.cos(q[rv])
        qp[rq + 1] = np.sin(q[rv])
        return qp

    def _frame_id(self, frame: str | None) -> int:
        name = self.ee_frame if frame is None else frame
        fid = self._frame_ids.get(name)
        if fid is None:
            if name not in self.frame_names:
                close = difflib.get_close_matches(name, self.frame_names, n=3)
                hint = f"did you mean {', '.join(close)}?" if close else "see robot.frame_names"
                raise InputError(f"'{self.name}' has no frame '{name}': {hint}")
            fid = self._frame_ids[name] = frame_index(self._model, name)
        return fid

    # -- dynamics (MATH.md [1]) -------------------------------------------------------------
    def D(self, q) -> np.ndarray:
        """(nq, nq) joint-space inertia matrix ``D(q)`` (Pinocchio CRBA, symmetrised)."""
        M = pin.crba(self._model, self._data()[0], self._qp(q)).copy()
        M[self._lower_tri] = M.T[self._lower_tri]  # crba fills the upper triangle only
        return M

    def c(self, q, dq) -> np.ndarray:
        """(nq,) Coriolis and centrifugal forces ``c = C(q, dq) dq`` [N m or N].

        Pinocchio's nonlinear effects of the gravity-free model, so no ``g`` is subtracted.
        """
        dq = _vector("dq", dq, self.nq)
        return pin.nonLinearEffects(self._model0, self._data()[1], self._qp(q), dq).copy()

    def g(self, q) -> np.ndarray:
        """(nq,) gravity forces ``g(q)`` [N m or N]."""
        return pin.computeGeneralizedGravity(
            self._model, self._data()[0], self._qp(q)
        ).copy()

    def forward_dynamics(self, q, dq, u) -> np.ndarray:
        """(nq,) accelerations ``ddq = D^-1 (u - c - g)`` by the articulated-body algorithm."""
        dq = _vector("dq", dq, self.nq)
        u = _vector("u", u, self.nq)
        return pin.aba(self._model, self._data()[0], self._qp(q), dq, u).copy()

    # -- kinematics -------------------------------------------------------------------------
    def fk(self, q, frame: str | None = None) -> np.ndarray:
        """(3,) world position [m] of ``frame`` (default ``ee_frame``)."""
        fid = self._frame_id(frame)
        data = self._data()[0]
        pin.forwardKinematics(self._model, data, self._qp(q))
        return pin.updateFramePlacement(self._model, data, fid).translation.copy()

    def jacobian(self, q, frame: str | None = None) -> np.ndarray:
        """(3, nq) translational Jacobian of ``frame``, world-aligned (``dx/dt = J dq``)."""
        fid = self._frame_id(frame)
        J = pin.computeFrameJacobian(
            self._model, self._data()[0], self._qp(q), fid, pin.LOCAL_WORLD_ALIGNED
        )
        return J[:3].copy()

    def jacobian_dot_dq(self, q, dq, frame: str | None = None) -> np.ndarray:
        """(3,) ``Jdot(q, dq) dq`` [m/s^2] of ``frame``: its world-aligned classical
        acceleration at ``ddq = 0`` (second-order kinematics, exact; no differencing)."""
        fid = self._frame_id(frame)
        dq = _vector("dq", dq, self.nq)
        data = self._data()[0]
        pin.forwardKinematics(self._model, data, self._qp(q), dq, np.zeros(self.nq))
        return pin.getFrameClassicalAcceleration(self._model, data, fid,
                                                 pin.LOCAL_WORLD_ALIGNED).linear.copy()

    # -- symbolic twin ----------------------------------------------------------------------
    def symbolic(self, frame: str | None = None) -> SymbolicDynamics:
        """CasADi SX twin of the dynamics and of the kinematics of ``frame`` (cached).

        See :class:`vpf_sym.robots.symbolic.SymbolicDynamics`; the functions agree with the
        numeric methods to rounding (tests/validation/robots).
        """
        name = self.ee_frame if frame is None else frame
        sym = self._symbolic.get(name)
        if sym is None:
            self._frame_id(name)
            dyn = cached_dynamics(self.spec, self._model)
            kin = cached_frame(self.spec, self._model, name)
            funcs = {**dyn, **kin}
            sym = SymbolicDynamics(
                nq=self.nq,
                frame=name,
                n_instructions={k: int(f.n_instructions()) for k, f in funcs.items()},
                **funcs,
            )
            self._symbolic[name] = sym
        return sym
