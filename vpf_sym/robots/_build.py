"""A robot's recipe (picklable spec) and how to cook it into a Pinocchio model (private)."""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import pinocchio as pin

from vpf_sym.exceptions import InputError
from vpf_sym.robots import catalog
from vpf_sym.robots._model import check_supported, lock_joints, read_urdf

Locks = tuple[tuple[str, float | None], ...]


@dataclass(frozen=True)
class RobotSpec:
    """Everything needed to rebuild a robot on any machine (it is what a Robot pickles).

    Attributes:
        name: built-in name, or the file stem of a custom URDF.
        urdf: absolute path of a custom URDF; None for built-in robots (found again on unpickle,
            so a worker with another site-packages still finds the file).
        locked: ``((joint, value or None), ...)``; None means the robot's default locks.
        options: ``((key, value), ...)`` robot options, e.g. ``(("mass", 2.0),)`` for polar.
    """

    name: str
    urdf: str | None = None
    locked: Locks | None = None
    options: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class Built:
    """A cooked spec: the reduced Pinocchio model and where it came from."""

    model: pin.Model
    path: Path
    source: str
    ee_frame: str


def build(spec: RobotSpec) -> Built:
    """Read, configure and reduce the model of ``spec``.

    Raises:
        UnknownRobotError, UrdfError, UnsupportedJointError, InputError: see ``load``.
    """
    if spec.urdf is None:
        entry = catalog.builtin(spec.name)
        path = catalog.resolve_path(entry)
        source = catalog.source_label(entry)
        default_locks: Locks = tuple((j, None) for j in entry.locked)
        ee_frame = entry.ee_frame
        configure = entry.configure
    else:
        path = Path(spec.urdf)
        source = str(path)
        default_locks = ()
        ee_frame = ""
        configure = None
    model, urdf_types = read_urdf(path)
    if configure is not None:
        configure(model, **dict(spec.options))
    model = lock_joints(model, dict(spec.locked if spec.locked is not None else default_locks))
    check_supported(model, urdf_types)
    if model.nv == 0:
        raise InputError(f"robot '{spec.name}' has no moving joint left: lock fewer joints")
    if not ee_frame:
        bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        ee_frame = bodies[-1] if bodies else model.frames[len(model.frames) - 1].name
    return Built(model=model, path=path, source=source, ee_frame=ee_frame)


def _cache_key(spec: RobotSpec) -> tuple:
    if spec.urdf is None:
        return (spec,)
    st = os.stat(spec.urdf)
    return (spec, st.st_mtime_ns, st.st_size)


_LOCK = threading.Lock()
_DYNAMICS: dict[tuple, dict[str, ca.Function]] = {}
_FRAMES: dict[tuple, dict[str, ca.Function]] = {}


def cached_dynamics(spec: RobotSpec, model: pin.Model) -> dict[str, ca.Function]:
    """Symbolic D, c, g, forward_dynamics of ``spec``, built once per process."""
    from vpf_sym.robots.symbolic import build_dynamics

    key = _cache_key(spec)
    with _LOCK:
        if key not in _DYNAMICS:
            _DYNAMICS[key] = build_dynamics(model)
        return _DYNAMICS[key]


def cached_frame(spec: RobotSpec, model: pin.Model, frame: str) -> dict[str, ca.Function]:
    """Symbolic fk and jacobian of ``frame`` of ``spec``, built once per process."""
    from vpf_sym.robots.symbolic import build_frame

    key = (*_cache_key(spec), frame)
    with _LOCK:
        if key not in _FRAMES:
            _FRAMES[key] = build_frame(model, frame)
        return _FRAMES[key]
