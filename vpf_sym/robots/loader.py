"""``load(name_or_urdf_path)``: the front door of the robot layer."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from vpf_sym.exceptions import InputError
from vpf_sym.robots import catalog
from vpf_sym.robots._build import Locks, RobotSpec
from vpf_sym.robots.robot import Robot

__all__ = ["load"]


def _looks_like_path(name: str) -> bool:
    return name.lower().endswith(".urdf") or os.sep in name or "/" in name


def _locks(locked_joints: Mapping[str, float | None] | Sequence[str] | None) -> Locks | None:
    if locked_joints is None:
        return None
    if isinstance(locked_joints, str):
        raise InputError(
            f"locked_joints must be a list of joint names or a mapping name -> value, "
            f"got the string {locked_joints!r} (write [{locked_joints!r}])"
        )
    if isinstance(locked_joints, Mapping):
        items = list(locked_joints.items())
    else:
        items = [(name, None) for name in locked_joints]
    out = []
    for name, value in items:
        if value is not None:
            try:
                value = float(value)
            except (TypeError, ValueError) as e:
                raise InputError(
                    f"locked joint '{name}' value must be a number, got {value!r}"
                ) from e
        out.append((str(name), value))
    return tuple(out)


def _options(name: str, allowed: tuple[str, ...], options: dict) -> tuple[tuple[str, float], ...]:
    out = []
    for key, value in sorted(options.items()):
        if key not in allowed:
            valid = ", ".join(allowed) if allowed else "none"
            raise InputError(f"robot '{name}' has no option '{key}': valid options: {valid}")
        try:
            x = float(value)
        except (TypeError, ValueError) as e:
            raise InputError(f"option {key} of '{name}' must be a number, got {value!r}") from e
        if key == "mass" and not (math.isfinite(x) and x > 0):
            raise InputError(f"mass of '{name}' must be a finite number > 0 [kg], got {value!r}")
        out.append((key, x))
    return tuple(out)


def load(
    name_or_urdf_path: str | os.PathLike,
    locked_joints: Mapping[str, float | None] | Sequence[str] | None = None,
    **options: float,
) -> Robot:
    """Load a built-in robot by name, or any fixed-base arm from a URDF file.

    Args:
        name_or_urdf_path: a built-in name (``available_robots()``: ``ur5``, ``ur10``, ``panda``,
            ``talos_arm``, ``z1``, ``kinova``, ``double_pendulum``, ``polar``) or a path to a
            ``.urdf`` file.
        locked_joints: joints to fix: names (locked at 0 clipped into their limits) or a
            mapping name -> value [rad or m]. None keeps the robot's default (``panda``: both
            finger joints locked); ``[]`` locks nothing.
        **options: robot options; ``polar`` takes ``mass`` [kg] (default 1).

    Returns:
        The :class:`Robot`.

    Raises:
        UnknownRobotError: not a built-in name nor a path (the message lists close matches).
        UrdfError: the URDF file is missing or malformed (path and parser reason).
        UnsupportedJointError: a joint that is not revolute, continuous, prismatic or fixed
            (lock it with ``locked_joints``).
        InputError: an unknown locked joint or option, or a bad value.
    """
    raw = os.fspath(name_or_urdf_path)
    locks = _locks(locked_joints)
    if raw in catalog.builtin_names():
        entry = catalog.builtin(raw)
        return Robot(RobotSpec(raw, None, locks, _options(raw, entry.options, options)))
    if isinstance(name_or_urdf_path, os.PathLike) or _looks_like_path(raw) or Path(raw).is_file():
        path = Path(raw).expanduser().resolve()
        return Robot(RobotSpec(path.stem, str(path), locks, _options(path.stem, (), options)))
    raise catalog.unknown_robot(raw)
