"""Pinocchio model building: URDF reading with one-line errors, joint kinds, locking (private)."""

from __future__ import annotations

import contextlib
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from vpf_sym.exceptions import InputError, UnsupportedJointError, UrdfError

# Pinocchio joint models with one degree of freedom and natural coordinate q (angle or length).
REVOLUTE = frozenset(f"JointModel{s}" for s in ("RX", "RY", "RZ", "RevoluteUnaligned"))
CONTINUOUS = frozenset(
    f"JointModel{s}" for s in ("RUBX", "RUBY", "RUBZ", "RevoluteUnboundedUnaligned")
)
PRISMATIC = frozenset(f"JointModel{s}" for s in ("PX", "PY", "PZ", "PrismaticUnaligned"))

# |limit| at or above this is Pinocchio's "no limit" (it stores +-max double).
_NO_LIMIT = 1e300


def joint_kind(model: pin.Model, j: int) -> str | None:
    """'revolute', 'continuous', 'prismatic', or None (unsupported) for joint ``j`` of ``model``."""
    short = model.joints[j].shortname()
    if short in REVOLUTE:
        return "revolute"
    if short in CONTINUOUS:
        return "continuous"
    if short in PRISMATIC:
        return "prismatic"
    return None


@contextlib.contextmanager
def _captured_c_stderr() -> Iterator[list[str]]:
    """Capture what C++ code writes on file descriptor 2 (urdfdom prints its errors there)."""
    lines: list[str] = []
    try:
        fd = 2
        saved = os.dup(fd)
    except OSError:  # no usable stderr: nothing to capture
        yield lines
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield lines
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode(errors="replace").splitlines())


def read_urdf(path: str | os.PathLike) -> tuple[pin.Model, dict[str, str]]:
    """Build the Pinocchio model of a URDF file (fixed base).

    Returns:
        The model and the URDF type of every joint (``{"joint": "revolute", ...}``).

    Raises:
        UrdfError: the file is missing, is not XML, is not a URDF ``<robot>``, or Pinocchio
            rejects it; the message holds the path and the parser's reason on one line.
    """
    p = Path(path)
    if not p.is_file():
        raise UrdfError(str(path), "no such file" if not p.exists() else "not a file")
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as e:
        raise UrdfError(str(path), f"not valid XML ({e})") from e
    except OSError as e:
        raise UrdfError(str(path), e.strerror or str(e)) from e
    if root.tag != "robot":
        raise UrdfError(str(path), f"root element is <{root.tag}>, a URDF needs <robot>")
    types = {j.get("name", ""): j.get("type", "?") for j in root.iter("joint")}
    error: Exception | None = None
    with _captured_c_stderr() as messages:
        try:
            model = pin.buildModelFromUrdf(str(p))
        except (ValueError, RuntimeError) as e:
            error = e
    if error is not None:
        reasons = [m.split("Error:", 1)[1].strip() for m in messages if "Error:" in m]
        reason = reasons[0] if reasons else str(error).splitlines()[0]
        raise UrdfError(str(path), reason) from error
    return model, types


def joint_limits(model: pin.Model) -> dict[str, np.ndarray]:
    """Natural-coordinate limits of every 1-dof joint: ``lower, upper, velocity, effort`` (nv,).

    Absent limits are +-inf: continuous joints, degenerate position ranges (upper <= lower,
    e.g. the all-zero ``<limit>`` of example-robot-data's double pendulum) and velocity or
    effort limits <= 0 (URDF writes 0 for "unspecified").
    """
    nv = model.nv
    lower, upper = np.full(nv, -np.inf), np.full(nv, np.inf)
    vel, eff = np.full(nv, np.inf), np.full(nv, np.inf)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nv != 1:
            continue
        iv, iq = jm.idx_v, jm.idx_q
        if joint_kind(model, j) != "continuous":
            lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            if hi > lo:
                lower[iv] = lo if lo > -_NO_LIMIT else -np.inf
                upper[iv] = hi if hi < _NO_LIMIT else np.inf
        v, f = model.velocityLimit[iv], model.effortLimit[iv]
        vel[iv] = v if 0 < v < _NO_LIMIT else np.inf
        eff[iv] = f if 0 < f < _NO_LIMIT else np.inf
    return {"lower": lower, "upper": upper, "velocity": vel, "effort": eff}


def natural_to_pinocchio(model: pin.Model) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Index maps from natural q (nv,) to Pinocchio's configuration (nq,).

    Returns:
        ``(simple_q, simple_v, rub_q, rub_v)``: ``qp[simple_q] = q[simple_v]``,
        ``qp[rub_q] = cos(q[rub_v])`` and ``qp[rub_q + 1] = sin(q[rub_v])``.
    """
    sq, sv, rq, rv = [], [], [], []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nq == 1 and jm.nv == 1:
            sq.append(jm.idx_q)
            sv.append(jm.idx_v)
        elif jm.nq == 2 and jm.nv == 1:
            rq.append(jm.idx_q)
            rv.append(jm.idx_v)
    return tuple(np.asarray(a, dtype=int) for a in (sq, sv, rq, rv))  # type: ignore[return-value]


def lock_joints(
    model: pin.Model, locked: Mapping[str, float | None] | Sequence[str]
) -> pin.Model:
    """Reduced model with the named joints fixed.

    Args:
        model: full model.
        locked: joint names (locked at their neutral value, 0 clipped into the limits) or a
            mapping name -> natural coordinate [rad or m] (None: neutral).

    Raises:
        InputError: unknown joint name (the message lists the valid ones), a value given for a
            joint with more than one coordinate, or a value outside the joint's limits.
    """
    values = dict(locked) if isinstance(locked, Mapping) else dict.fromkeys(locked)
    if not values:
        return model
    names = list(model.names)[1:]
    lim = joint_limits(model)
    qref = pin.neutral(model)
    ids = []
    for name, value in values.items():
        if name not in names:
            raise InputError(
                f"locked joint '{name}' is not a joint of '{model.name}': valid names are "
                f"{', '.join(names)}"
            )
        j = model.getJointId(name)
        jm = model.joints[j]
        ids.append(j)
        if jm.nv != 1:
            if value is not None:
                raise InputError(
                    f"locked joint '{name}' has {jm.nq} coordinates: give it without a value"
                )
            continue
        iv = jm.idx_v
        lo, hi = lim["lower"][iv], lim["upper"][iv]
        x = float(np.clip(0.0, lo, hi)) if value is None else float(value)
        if not (np.isfinite(x) and lo <= x <= hi):
            raise InputError(
                f"locked joint '{name}' value {x} must be finite and within [{lo}, {hi}]"
            )
        if jm.nq == 2:
            qref[jm.idx_q : jm.idx_q + 2] = np.cos(x), np.sin(x)
        else:
            qref[jm.idx_q] = x
    return pin.buildReducedModel(model, sorted(ids), qref)


def frame_index(model: pin.Model, name: str) -> int:
    """Index of frame ``name``: its BODY frame if several share the name (z1 has a fixed joint
    and a link both called ``gripperStator``, at the same place), else the first; -1 if none."""
    found = [i for i, f in enumerate(model.frames) if f.name == name]
    bodies = [i for i in found if model.frames[i].type == pin.FrameType.BODY]
    return (bodies or found or [-1])[0]


def check_supported(model: pin.Model, urdf_types: Mapping[str, str]) -> None:
    """Raise UnsupportedJointError for the first joint that is not revolute/continuous/prismatic."""
    for j in range(1, model.njoints):
        if joint_kind(model, j) is None:
            name = model.names[j]
            short = model.joints[j].shortname()
            utype = urdf_types.get(name)
            raise UnsupportedJointError(
                name, f"{utype} ({short})" if utype else short.removeprefix("JointModel")
            )
